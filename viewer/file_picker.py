"""The *Session files* panel: the session files of one folder, and *open* (a walk is added, a survey
replaces the survey).  The browser sends a name from the list, never a path: a name is opened only if a
fresh listing of the folder has it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from . import model
from .errors import ViewerError

if TYPE_CHECKING:
    import viser

NONE_FILE = "(choose a file)"


class FilePicker:
    """``open_survey(path)`` replaces the survey (raises ViewerError for a bad one), ``open_walk(path)``
    adds a walk and returns its entry; ``report_error(message)`` shows a file that is neither."""

    def __init__(
        self,
        gui: viser.GuiApi,
        folder: Path,
        *,
        open_survey: Callable[[Path], None],
        open_walk: Callable[[Path], model.WalkEntry],
        report_error: Callable[[str], None],
    ) -> None:
        self.folder = folder
        self._open_survey = open_survey
        self._open_walk = open_walk
        self._report_error = report_error
        with gui.add_folder("Session files"):
            self.md: viser.GuiMarkdownHandle = gui.add_markdown("")
            self.dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "File", [NONE_FILE], initial_value=NONE_FILE
            )
            self.open_button: viser.GuiButtonHandle = gui.add_button("open")

            @self.open_button.on_click
            def _(_: viser.GuiEvent) -> None:
                self.open()

            self.refresh_button: viser.GuiButtonHandle = gui.add_button("refresh list")

            @self.refresh_button.on_click
            def _(_: viser.GuiEvent) -> None:
                self.refresh()

        self.refresh()

    def refresh(self) -> list[str]:
        """List the folder again; returns the names listed."""
        names = [p.name for p in model.list_sessions(self.folder)]
        self.dropdown.options = [NONE_FILE, *names]
        self.dropdown.value = NONE_FILE  # type: ignore[misc]
        where = f"`{self.folder}`"
        self.md.content = (
            f"{len(names)} session file(s) in {where}"
            if self.folder.is_dir()
            else f"folder {where} not found"
        )
        return names

    def open(self, name: str | None = None) -> str:
        """Open ``name`` (default: the one picked) if the folder lists it: a walk is added, a survey
        replaces the survey.  Returns a one-line status, also shown on the page."""
        from sessions import session_kind
        from sessions.errors import MaglocError

        name = str(self.dropdown.value) if name is None else name
        listed = {p.name: p for p in model.list_sessions(self.folder)}
        if name not in listed:
            status = f"{name!r} is not a session file in {self.folder}"
            self.md.content = f"**⚠ {status}**"
            return status
        path = listed[name]
        try:
            kind = session_kind(path)
        except MaglocError as exc:
            self._report_error(str(exc))
            return str(exc)
        if kind == "survey":
            try:
                self._open_survey(path)
            except ViewerError as exc:
                self._report_error(str(exc))
                return str(exc)
            status = f"survey {name} opened"
        else:
            entry = self._open_walk(path)
            status = f"walk {name} opened" + (f" with an error: {entry.error}" if entry.error else "")
        self.md.content = status
        return status
