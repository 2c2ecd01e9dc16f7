"""The viewer's page: a :class:`ViewerState` holds what one server shows (the survey, the walks and their
localization, the selection, the settings) and puts it on its layers and panels.

Layers (3-D, metres, nav frame: x along the corridor, z up) and panels (the GUI), each a class that owns
its handles and callbacks:

* :class:`~viewer.signature.SignatureLayer` — the floor, the matching grid's cell lines and numbers, one
  arrow per surveyed cell, flagged cells; :class:`~viewer.signature.SignaturePanel` — flags, Fig. 8, the
  components, Fig. 9, camera buttons;
* :class:`~viewer.segments.SegmentsLayer` — the walks' rows behind and above the corridor
  (:mod:`viewer.layout`), each segment's line and clickable bar, the labels that fit;
* :class:`~viewer.selection.SelectionLayer` — the selected segment's cells, bar, caption and fit;
* :class:`~viewer.timeline.WalkerLayer` — the walker's and the truth's balls at the timeline's time;
* :class:`~viewer.walk_panel.WalkPanel` — walk and segment pickers, summaries, the fit plot, the table;
* :class:`~viewer.timeline.Timeline` — time slider, Play, the traces (it moves the walker);
* :class:`~viewer.convergence.ConvergencePanel` — α and ĥ per segment (Fig. 12);
* :class:`~viewer.rerun_form.RerunForm` — re-run the localizer with other settings;
* :class:`~viewer.file_picker.FilePicker` — open a session file of the folder.

Text is drawn in scene units (``em_m`` metres high), so the layout's boxes are what the browser shows.
Redraws are grouped (``server.atomic()``) so that the browser applies each as one.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import camera, layout, model
from .convergence import ConvergencePanel
from .errors import ViewerError
from .file_picker import FilePicker
from .rerun_form import RerunForm
from .segments import PickTarget, SegmentsLayer
from .selection import SelectionLayer
from .signature import SignatureLayer, SignaturePanel
from .timeline import Timeline, WalkerLayer
from .walk_panel import WalkPanel

if TYPE_CHECKING:
    import viser

    from localizer.results import Localization, SegmentResult
    from localizer.settings import LocalizerSettings
    from sessions import Survey, Walk

log = logging.getLogger(__name__)


class ViewerState:
    """Everything one viewer page shows, and its layers and panels.

    Parameters
    ----------
    server : viser.ViserServer
    survey_path : Path
        The survey (HDF5).  A bad one raises :class:`ViewerError`.
    walk_paths : list of Path
        Walks (HDF5 or MCAP); a bad one is listed with its error on the page.
    folder : Path
        The folder the file picker lists (and the only place it reads from).
    settings : LocalizerSettings or None
        Initial localizer settings (default: the belt profile's); their ``profile`` is the page's.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        survey_path: Path,
        walk_paths: list[Path] | None = None,
        *,
        folder: Path | None = None,
        settings: LocalizerSettings | None = None,
        errors: list[str] | None = None,
    ) -> None:
        from localizer.settings import LocalizerSettings

        self.server = server
        self.lock = threading.RLock()
        self.folder = folder if folder is not None else model.recordings_folder()
        self.errors: list[str] = list(errors or [])
        self.status = ""
        """A passing state shown above the errors (e.g. the live follower's), replaced, not kept."""
        self.settings = settings or LocalizerSettings.belt()
        self.survey_path = Path(survey_path)
        self.survey: Survey = self._load_survey(self.survey_path)
        self.replace_page: Callable[[Path], object] | None = None
        """Set by :func:`viewer.app.build_page`: opens a survey of the other kind (a floor on a corridor's
        page, a corridor on a floor's) as a new page in this one's place."""
        self.walks: list[model.WalkEntry] = []
        self.selected_walk = 0
        self.selected_segment: int | None = None
        self.last_run_s = 0.0

        self._build_layers()
        gui = server.gui
        gui.configure_theme(show_share_button=False, control_width="medium")
        self.title_md: viser.GuiMarkdownHandle = gui.add_markdown(self._title_text())
        self.notice_md: viser.GuiMarkdownHandle = gui.add_markdown("")
        self.walk_panel = WalkPanel(gui, on_walk=self.select_walk, on_segment=self.select_segment)
        self.timeline = self._make_timeline()
        self._add_survey_panel()
        self.signature_panel = SignaturePanel(
            gui, self.survey, self._survey_flags(), on_camera=self.set_camera
        )
        self.convergence = ConvergencePanel(gui)
        self.rerun_form = RerunForm(gui, page_settings=lambda: self.settings, on_rerun=self.rerun)
        self.files = FilePicker(
            gui,
            self.folder,
            open_survey=self.set_survey,
            open_walk=self.open_walk,
            report_error=self.report_error,
        )

        for p in walk_paths or []:
            self.add_walk_path(Path(p), refresh=False)
        self.selected_walk = self.first_good_walk()
        self.refresh()

    # -- what a floor's page (viewer.floor_page.FloorViewerState) does its own way -----------------------

    def _load_survey(self, path: Path) -> Survey:
        """Read the survey at ``path`` (ViewerError when it cannot be read)."""
        return model.load_survey_checked(path)

    def _make_timeline(self) -> Timeline:
        return Timeline(
            self.server,
            self.walker,
            self.lock,
            entry=self.entry,
            cell_length_m=lambda: self.grid_cell_length_m,
        )

    def _add_survey_panel(self) -> None:
        """A panel above *Signature* (none on a corridor's page)."""

    def _survey_flags(self) -> list[model.CellFlag]:
        """The flagged cells the *Signature* panel lists."""
        return self.signature.flags

    def _localize(self, entry: model.WalkEntry) -> None:
        """Localize ``entry`` in place with the page's settings."""
        model.localize_entry(self.survey, self.survey_path.name, entry, self.settings)

    def _other_kind(self, path: Path) -> bool:
        """Whether ``path`` is a survey this page cannot show (a floor of several corridors)."""
        return model.is_floor(path)

    def _draw_scene(self) -> None:
        """Redraw the 3-D layers that depend on the walks (inside the redraw's batch)."""
        self.signature.draw_cells(self.n_grid_cells, self.grid_cell_length_m)
        self.segments.draw(self.walks)

    def _after_batch(self) -> None:
        """What a redraw makes after its batch (the clickable bars: see there)."""
        self.segments.draw_pick_bars()

    def _build_layers(self) -> None:
        """The 3-D layers for the survey (again after :meth:`set_survey` cleared the scene)."""
        em = self.em_m
        self.signature = SignatureLayer(self.server, self.survey, em)
        plane = self.signature.plane
        self.segments = SegmentsLayer(self.server, plane, em, self.corridor_length_m, on_pick=self.pick)
        self.selection = SelectionLayer(self.server, plane, em)
        self.walker = WalkerLayer(self.server, em)

    # ------------------------------------------------------------------------------------ properties

    @property
    def corridor_length_m(self) -> float:
        return self.survey.length_m

    @property
    def em_m(self) -> float:
        """Height of the scene's text, metres: in proportion to the corridor (`layout.em_for_length`)."""
        return layout.em_for_length(self.corridor_length_m)

    @property
    def grid_cell_length_m(self) -> float:
        """G of the matching grid: the settings' cell length, else the survey's."""
        return float(self.settings.matching.cell_length_m or self.survey.cell_length_m)

    @property
    def n_grid_cells(self) -> int:
        """Cells of the matching grid drawn on the floor (the localizer's ``n_cells`` when it ran)."""
        for e in self.walks:
            if e.loc is not None:
                return int(e.loc.n_cells)
        return int(math.floor(self.corridor_length_m / self.grid_cell_length_m + 1e-9))

    @property
    def time_s(self) -> float:
        """The timeline's time, seconds from the shown walk's first sample."""
        return self.timeline.time_s

    def first_good_walk(self) -> int:
        """The first walk that was read and localized (0 when none was)."""
        return next((i for i, e in enumerate(self.walks) if e.loc is not None), 0)

    def entry(self) -> model.WalkEntry | None:
        if 0 <= self.selected_walk < len(self.walks):
            return self.walks[self.selected_walk]
        return None

    def localization(self) -> Localization | None:
        e = self.entry()
        return e.loc if e is not None else None

    def segment(self) -> SegmentResult | None:
        loc = self.localization()
        if loc is None or self.selected_segment is None:
            return None
        for s in loc.segments:
            if s.index == self.selected_segment:
                return s
        return None

    # ------------------------------------------------------------------------------------------ camera

    def scene_points(self) -> np.ndarray:
        """Points (N, 3) whose bounding box holds everything drawn: the floor and its numbers, the arrows,
        the walker, the rows and their labels (a header line as long as the corridor for the caption)."""
        return np.concatenate(
            [self.signature.points(self.n_grid_cells, self.grid_cell_length_m), self.segments.points()]
        )

    def camera_pose(
        self, view: camera.View, width_px: float | None = None, height_px: float | None = None
    ) -> camera.CameraPose:
        """``view`` framed on :meth:`scene_points` for a window of that size (default: the first view's)."""
        w, h = camera.WINDOW_PX
        return camera.frame(self.scene_points(), view, width_px=width_px or w, height_px=height_px or h)

    def _frame_initial_camera(self) -> None:
        camera.apply(self.camera_pose("overview"), self.server.initial_camera)

    def set_camera(self, client: viser.ClientHandle | None, view: camera.View) -> None:
        """Point ``client``'s camera along ``view``, framed on the scene for its window's size."""
        if client is None:
            return
        cam = client.camera
        pose = self.camera_pose(view, getattr(cam, "image_width", 0), getattr(cam, "image_height", 0))
        with self.server.atomic():
            camera.apply(pose, cam)

    # ------------------------------------------------------------------------------------------ texts

    def _title_text(self) -> str:
        s = self.survey
        return (
            f"### magloc view\n**survey** `{self.survey_path.name}`: {s.corridor or 'corridor'}, "
            f"{s.n_cells} cells of {s.cell_length_m:g} m ({s.length_m:.1f} m), {s.unit}"
        )

    def _notice_text(self) -> str:
        errs = self.errors + [e.message for e in self.walks if e.error]
        lines = [f"*{self.status}*  "] if self.status else []
        lines += [f"**⚠ {e}**  " for e in errs]
        return "\n".join(lines)

    def set_status(self, text: str) -> None:
        """Show ``text`` (one line, e.g. "following W.mcap: waiting for the file") on the page."""
        with self.lock:
            if text != self.status:
                self.status = text
                self.notice_md.content = self._notice_text()

    def report_error(self, message: str) -> None:
        """Show ``message`` on the page and log it (one line on stderr)."""
        with self.lock:
            log.error("%s", message)
            self.errors.append(message)
            self.notice_md.content = self._notice_text()

    # ------------------------------------------------------------------------------------------ walks

    def add_walk_path(
        self, path: Path, *, refresh: bool = True, walk: Walk | None = None, live: bool = False
    ) -> model.WalkEntry:
        """Read (or take ``walk``, already read) and localize a walk file; a bad file becomes an entry with
        its error shown. ``live``: a walk being recorded, whose early errors (no steps yet) are only shown
        on the page, not logged."""
        with self.lock:
            if walk is not None:
                entry = model.WalkEntry(name=path.name, path=path, walk=walk)
            else:
                entry = model.load_walk_entry(path)
            if not entry.error:
                self._localize(entry)
            if entry.error:
                log.log(logging.DEBUG if live else logging.ERROR, "%s", entry.message)
            existing = [i for i, e in enumerate(self.walks) if e.path == entry.path]
            if existing:
                self.walks[existing[0]] = entry
            else:
                self.walks.append(entry)
            if refresh:
                self.refresh()
            return entry

    def open_walk(self, path: Path) -> model.WalkEntry:
        """Add the walk at ``path`` and show it."""
        with self.lock:
            entry = self.add_walk_path(path, refresh=False)
            self.selected_walk = self.walks.index(entry)
            self.refresh()
            return entry

    def replace_walk(self, index: int, walk: Walk) -> None:
        """Put a new reading of walk ``index`` (a growing file) in place, re-localize, redraw."""
        with self.lock:
            entry = self.walks[index]
            entry.walk, entry.error = walk, ""
            self._localize(entry)
            self.refresh(keep_time=True)

    @property
    def profile(self) -> str:
        """The profile the page's settings came from; re-running it keeps every setting the form lacks."""
        return self.settings.profile.value

    def rerun(self, settings: LocalizerSettings) -> float:
        """Localize every walk again with ``settings``; returns the seconds it took."""
        with self.lock:
            t0 = time.monotonic()
            self.settings = settings
            for e in self.walks:
                if e.walk is not None:
                    self._localize(e)
            self.last_run_s = time.monotonic() - t0
            self.refresh(keep_time=True)
            # whatever the form said before (an invalid value, a profile picked) no longer holds
            self.rerun_form.say(
                f"re-ran {len(self.walks)} walk(s) with profile {self.profile} in {self.last_run_s:.2f} s"
            )
            return self.last_run_s

    def set_survey(self, path: Path) -> None:
        """Replace the survey (rebuilds the scene) and re-localize every walk on it; a survey of the other
        kind (a floor of several corridors) replaces the page (:attr:`replace_page`)."""
        with self.lock:
            if self.replace_page is not None and self._other_kind(Path(path)):
                self.replace_page(Path(path))
                return
            survey = model.load_survey_checked(path)
            with self.server.atomic():
                self.survey, self.survey_path = survey, Path(path)
                self.server.scene.reset()
                self._build_layers()
                self.timeline.walker = self.walker
                self.title_md.content = self._title_text()
                self.signature_panel.show(survey, self.signature.flags)
            for e in self.walks:
                if e.walk is not None:
                    self._localize(e)
            self.refresh()

    # ------------------------------------------------------------------------------------------ redraw

    def refresh(self, *, keep_time: bool = False) -> None:
        """Redraw everything that depends on the walks and their localization."""
        with self.lock:
            with self.server.atomic():
                self._draw_scene()
                self._frame_initial_camera()
                if self.selected_walk >= len(self.walks):
                    self.selected_walk = self.first_good_walk()
                self.walk_panel.show_walks([e.name for e in self.walks], self.selected_walk)
                self.notice_md.content = self._notice_text()
                self._show_walk(keep_time=keep_time)
            self._after_batch()  # after the batch (see there)

    def _show_walk(self, *, keep_time: bool) -> None:
        """The selected walk on the panels and the timeline, and its selected segment (if it still has it)."""
        e = self.entry()
        loc = e.loc if e is not None else None
        if loc is None or self.selected_segment not in {s.index for s in loc.segments}:
            self.selected_segment = None
        self.walk_panel.show_walk(e, self.selected_segment)
        self.convergence.show(e)
        self.timeline.show_walk(e, keep_time=keep_time)
        self._show_selection()

    def _show_selection(self) -> None:
        s, loc = self.segment(), self.localization()
        self.walk_panel.show_segment(s, loc)
        if s is None or loc is None:
            self.selection.hide()
        else:
            self.selection.draw(
                self.selected_walk, s, loc.cell_length_m, loc.settings.matching.gamma4, self.segments
            )

    # -------------------------------------------------------------------------------------- selection

    def select_walk(self, index: int) -> None:
        """Show walk ``index`` (no segment selected, the time back at 0)."""
        with self.lock, self.server.atomic():
            if not 0 <= index < len(self.walks):
                raise ViewerError(f"walk {index} does not exist (have {len(self.walks)})")
            self.selected_walk = index
            self.selected_segment = None
            self._show_walk(keep_time=False)

    def select_segment(self, index: int | None) -> None:
        """Highlight segment ``index`` of the selected walk (None = no selection) and show its fit."""
        with self.lock, self.server.atomic():
            loc = self.localization()
            if index is not None and (loc is None or index not in {s.index for s in loc.segments}):
                raise ViewerError(f"segment {index} does not exist in this walk")
            self.selected_segment = index
            self._show_selection()

    def pick_target(self, walk: int, segment: int) -> PickTarget | None:
        """The clickable bar of segment ``segment`` of walk ``walk`` (None if it is not drawn)."""
        return self.segments.target(walk, segment)

    def pick(self, instance: int | None) -> PickTarget | None:
        """Select the segment of pick-bar ``instance`` (what a click in the 3-D view does).

        Switches to the segment's walk when it is not the selected one; an unknown instance (a click
        that raced a redraw) is ignored and returns None.
        """
        with self.lock:
            targets = self.segments.pick_targets
            if instance is None or not 0 <= instance < len(targets):
                return None
            target = targets[instance]
            if target.walk != self.selected_walk:
                self.select_walk(target.walk)
            self.select_segment(target.segment)
            return target

    # ----------------------------------------------------------------------------------------- timeline

    def set_time(self, t_s: float) -> None:
        """Move the timeline to ``t_s`` seconds: the walker, the truth marker and the trace cursor."""
        self.timeline.set_time(t_s)

    def toggle_play(self) -> bool:
        """Start or stop replaying the selected walk; returns whether it now plays."""
        return self.timeline.toggle_play()

    def close(self) -> None:
        self.timeline.close()
