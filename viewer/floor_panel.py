"""The *Floor* panel of a floor's page: the floor in one line, a corridor picker (the *Signature* panel
shows the picked corridor: Fig. 8, Fig. 9), and the picked corridor's cells, length and junctions."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import viser

    from sessions import Floor

    from .model import CellFlag


def floor_text(floor: Floor) -> str:
    """The floor in one line: corridors, junctions, cells, length."""
    return (
        f"**{floor.name or 'floor'}**: {len(floor.corridors)} corridors, {len(floor.junctions)} junctions, "
        f"{floor.n_cells} cells of {floor.cell_length_m:g} m ({floor.length_m:.1f} m), {floor.unit}.  \n"
        "Click a cell (or pick below) to show its corridor's signature; dark cell = each corridor's cell 1."
    )


def corridor_text(floor: Floor, index: int, flags: list[CellFlag]) -> str:
    """Corridor ``index``: cells, length, where it meets the others, flagged cells."""
    c = floor.corridors[index]
    lines = [f"**{c.name}** (corridor {index + 1} of {len(floor.corridors)}): {c.n_cells} cells, "
             f"line {c.line_length_m:.1f} m"]  # fmt: skip
    meets = []
    for k, s in floor.junctions_of(index):
        others = [
            f"{floor.corridors[o].name} at {so:.1f} m" for o, so in floor.junctions[k].members if o != index
        ]
        meets.append(f"- {s:.1f} m (cell {int(s // floor.cell_length_m) + 1}): {', '.join(others)}")
    lines.append(f"{len(meets)} junction(s)" + (":" if meets else ""))
    lines += meets[:30]
    if len(meets) > 30:
        lines.append(f"- … and {len(meets) - 30} more")
    if flags:
        lines.append(f"{len(flags)} flagged cell(s), listed under *Signature*")
    return "  \n".join(lines[:2]) + ("\n" + "\n".join(lines[2:]) if len(lines) > 2 else "")


class FloorPanel:
    """Picking a corridor calls ``on_corridor(index)``; :meth:`show` shows one (without calling back)."""

    def __init__(self, gui: viser.GuiApi, floor: Floor, on_corridor: Callable[[int], None]) -> None:
        self._setting = False
        self._names: list[str] = []
        with gui.add_folder("Floor"):
            self.md: viser.GuiMarkdownHandle = gui.add_markdown("")
            self.dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "Corridor", ["—"], initial_value="—"
            )

            @self.dropdown.on_update
            def _(_: viser.GuiEvent) -> None:
                value = str(self.dropdown.value)
                if not self._setting and value in self._names:
                    on_corridor(self._names.index(value))

            self.corridor_md: viser.GuiMarkdownHandle = gui.add_markdown("")
        self.show_floor(floor)

    @contextlib.contextmanager
    def _set(self) -> Iterator[None]:
        self._setting = True
        try:
            yield
        finally:
            self._setting = False

    def show_floor(self, floor: Floor) -> None:
        """Another floor: its line and its corridors in the picker."""
        self.md.content = floor_text(floor)
        self._names = floor.names
        with self._set():
            self.dropdown.options = self._names
            self.dropdown.value = self._names[0]  # type: ignore[misc]

    def show(self, floor: Floor, index: int, flags: list[CellFlag]) -> None:
        """Corridor ``index`` picked: the dropdown and its text."""
        with self._set():
            self.dropdown.value = self._names[index]  # type: ignore[misc]
        self.corridor_md.content = corridor_text(floor, index, flags)
