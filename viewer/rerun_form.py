"""The *Re-run the localizer* form: a profile, the settings worth trying, *re-run* and a line saying what
was last done."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .errors import ViewerError

if TYPE_CHECKING:
    import viser

    from localizer.settings import LocalizerSettings

log = logging.getLogger(__name__)


class RerunForm:
    """``page_settings()`` gives the page's own settings, their ``profile`` the one they came from (the
    form starts from them, and re-running that profile keeps every setting the form lacks); *re-run*
    calls ``on_rerun(settings)``.  Picking a profile only fills the form."""

    def __init__(
        self,
        gui: viser.GuiApi,
        page_settings: Callable[[], LocalizerSettings],
        on_rerun: Callable[[LocalizerSettings], object],
    ) -> None:
        from localizer.settings import PROFILES

        self._page_settings = page_settings
        self._on_rerun = on_rerun
        s = page_settings()
        with gui.add_folder("Re-run the localizer"):
            self.profile_dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "Profile", PROFILES, initial_value=s.profile.value
            )

            @self.profile_dropdown.on_update
            def _(_: viser.GuiEvent) -> None:
                self.show_profile()

            self.g_number: viser.GuiNumberHandle[float] = gui.add_number(
                "G (m, 0 = survey)", initial_value=float(s.matching.cell_length_m or 0.0), min=0.0, step=0.001
            )
            self.alpha_min_number: viser.GuiNumberHandle[float] = gui.add_number(
                "α min", initial_value=s.matching.alpha_min, step=0.001
            )
            self.alpha_max_number: viser.GuiNumberHandle[float] = gui.add_number(
                "α max", initial_value=s.matching.alpha_max, step=0.001
            )
            self.gamma1_number: viser.GuiNumberHandle[float] = gui.add_number(
                "γ1", initial_value=s.matching.gamma1, step=0.01
            )
            self.gamma2_number: viser.GuiNumberHandle[float] = gui.add_number(
                "γ2 (a.u.)", initial_value=s.segmentation.gamma2, step=0.01
            )
            self.gamma4_number: viser.GuiNumberHandle[float] = gui.add_number(
                "γ4", initial_value=s.matching.gamma4, step=0.01
            )
            self.segment_number: viser.GuiNumberHandle[float] = gui.add_number(
                "segment length (m, 0 = γ3)",
                initial_value=float(s.segmentation.segment_length_m or 0.0),
                min=0.0,
                step=0.5,
            )
            self.track_checkbox: viser.GuiCheckboxHandle = gui.add_checkbox(
                "track", initial_value=s.tracking.track
            )
            self.button: viser.GuiButtonHandle = gui.add_button("re-run")

            @self.button.on_click
            def _(_: viser.GuiEvent) -> None:
                self.submit()

            self.md: viser.GuiMarkdownHandle = gui.add_markdown("")

    def settings(self) -> LocalizerSettings:
        """The settings the form describes, of the profile picked (raises ViewerError for invalid values)."""
        from localizer.errors import LocalizerError
        from localizer.settings import LocalizerSettings

        own = self._page_settings()
        profile = str(self.profile_dropdown.value)
        G = float(self.g_number.value)
        length = float(self.segment_number.value)
        overrides: dict[str, Any] = {
            "cell_length_m": G if G > 0 else None,
            "alpha_min": float(self.alpha_min_number.value),
            "alpha_max": float(self.alpha_max_number.value),
            "gamma1": float(self.gamma1_number.value),
            "gamma2": float(self.gamma2_number.value),
            "gamma4": float(self.gamma4_number.value),
            "segment_length_m": length if length > 0 else None,
            "track": bool(self.track_checkbox.value),
        }
        try:
            if profile == own.profile:  # the page's own settings (command line, --config) with the form's
                return own.replace(**overrides)
            return LocalizerSettings.for_profile(profile, **overrides)
        except LocalizerError as exc:
            raise ViewerError(f"invalid settings: {exc}") from None

    def show_profile(self) -> None:
        """The profile picked: its values in the form's fields (the page's own when it is the page's), and
        the line under the button says that nothing re-ran."""
        from localizer.settings import LocalizerSettings

        own = self._page_settings()
        profile = str(self.profile_dropdown.value)
        s = own if profile == own.profile else LocalizerSettings.for_profile(profile)
        self.g_number.value = float(s.matching.cell_length_m or 0.0)  # type: ignore[misc]
        self.alpha_min_number.value = s.matching.alpha_min  # type: ignore[misc]
        self.alpha_max_number.value = s.matching.alpha_max  # type: ignore[misc]
        self.gamma1_number.value = s.matching.gamma1  # type: ignore[misc]
        self.gamma2_number.value = s.segmentation.gamma2  # type: ignore[misc]
        self.gamma4_number.value = s.matching.gamma4  # type: ignore[misc]
        self.segment_number.value = float(s.segmentation.segment_length_m or 0.0)  # type: ignore[misc]
        self.track_checkbox.value = s.tracking.track  # type: ignore[misc]
        self.say(
            f"profile {profile}: its settings are in the form; *re-run* applies them (nothing re-ran yet)"
        )

    def submit(self) -> None:
        """*re-run*: the form's settings, or the reason they are invalid (nothing changes then)."""
        try:
            settings = self.settings()
        except ViewerError as exc:
            self.say(f"**⚠ {exc}**")
            log.error("%s", exc)
            return
        self.say("running…")
        self._on_rerun(settings)

    def say(self, text: str) -> None:
        """The line under the button: the last thing done (a re-run, an invalid value, a profile picked)."""
        self.md.content = text
