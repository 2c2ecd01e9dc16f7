"""The page of a floor survey (several corridors joined at junctions): :class:`FloorViewerState`.

It is the corridor page (:class:`viewer.scene.ViewerState`: walks, segments, timeline, convergence, re-run,
files) with the floor's own scene and one panel more:

* :class:`~viewer.floor_layer.FloorLayer` — every corridor's cells on the plan, the signature arrows, the
  junctions, the names that fit;
* :class:`~viewer.route_layer.RouteLayer` — the shown walk's segments on their corridors, its route
  through the turns, its true path, the walker, the selected segment;
* :class:`~viewer.floor_panel.FloorPanel` — the floor, a corridor picker; the *Signature* panel shows the
  picked corridor (Fig. 8, Fig. 9), and selecting a segment picks its corridor;
* :class:`FloorTimeline` — the timeline moving the walker along the route.

A floor of one corridor is shown by the corridor page (:func:`viewer.model.is_floor`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import camera, floor_model, model
from .errors import ViewerError
from .floor_layer import FloorLayer
from .floor_panel import FloorPanel
from .route_layer import RouteLayer
from .scene import ViewerState
from .timeline import Timeline

if TYPE_CHECKING:
    from collections.abc import Callable

    from sessions import Floor, Survey

FIRST_VIEW: camera.View = "top"
"""A floor opens on its plan."""


class FloorTimeline(Timeline):
    """The timeline of a floor's page: the walker moves along the shown walk's route (``route()``), through
    its turns; the truth is the walk's ``floor_xy``."""

    def __init__(
        self, *args: object, route: Callable[[], floor_model.RoutePath | None], **kw: object
    ) -> None:
        self._route = route
        super().__init__(*args, **kw)  # type: ignore[arg-type]

    def walker_xy(self) -> tuple[tuple[int, float, np.ndarray] | None, np.ndarray | None]:
        """((leg, metres along its corridor, xy) of the estimate, true xy) at the time (None: unknown)."""
        e, path = self._entry(), self._route()
        if e is None or e.walk is None:
            return None, None
        est = None
        if e.loc is not None and path is not None:
            arc = float(floor_model.route_arc_m(e.loc, path, np.array([self.time_s]))[0])
            if math.isfinite(arc):
                leg, s = path.place_at(arc)
                est = (leg, s, path.at(np.array([arc]))[0])
        tru = floor_model.true_xy(e.walk, np.array([self.time_s]))
        return est, (tru[0] if tru is not None else None)

    def _draw_walker(self) -> str:
        est, tru = self.walker_xy()
        self.walker.show_xy(est[2] if est is not None else None, tru)  # type: ignore[attr-defined]
        path, G = self._route(), self._cell_length_m()
        parts = [f"t = {self.time_s:.1f} s"]
        if est is not None and path is not None:
            leg, s, _ = est
            parts.append(f"estimate {path.legs[leg].name} {s:.1f} m (cell {int(s // G) + 1})")
        else:
            parts.append("no estimate yet")
        if tru is not None:
            parts.append(f"truth ({tru[0]:.1f}, {tru[1]:.1f}) m")
        return " · ".join(parts)


class FloorViewerState(ViewerState):
    """The page of a floor: ``survey_path`` is a floor survey (``sessions.load_floor``); the rest as
    :class:`~viewer.scene.ViewerState`."""

    floor: Floor
    corridor: int
    """The corridor shown in the *Signature* and *Floor* panels."""

    # -- the corridor page's hooks ---------------------------------------------------------------------

    def _load_survey(self, path: Path) -> Survey:
        self.floor = model.load_floor_checked(path)
        self.corridor = 0
        return self.floor.survey(0)

    def _build_layers(self) -> None:
        em = self.em_m
        self.floor_layer = FloorLayer(self.server, self.floor, em, on_corridor=self.select_corridor)
        self.route = RouteLayer(
            self.server, self.floor, em, self.floor_layer.arrow_m_per_au, on_pick=self.pick_segment
        )
        self.walker = self.route  # type: ignore[assignment]  # the timeline's walker: RouteLayer.show_xy

    def _make_timeline(self) -> Timeline:
        return FloorTimeline(
            self.server,
            self.walker,
            self.lock,
            entry=self.entry,
            cell_length_m=lambda: self.grid_cell_length_m,
            route=lambda: self.route.path,
        )

    def _add_survey_panel(self) -> None:
        self.floor_panel = FloorPanel(self.server.gui, self.floor, on_corridor=self.select_corridor)
        self.floor_panel.show(self.floor, self.corridor, self._survey_flags())
        self.floor_layer.select(self.corridor)

    def _survey_flags(self) -> list[model.CellFlag]:
        return self.floor_layer.flags[self.corridor]

    def _localize(self, entry: model.WalkEntry) -> None:
        model.localize_floor_entry(self.floor, self.survey_path.name, entry, self.settings)

    def _other_kind(self, path: Path) -> bool:
        return not model.is_floor(path)

    def _draw_scene(self) -> None:
        """Nothing: the shown walk is drawn with it (:meth:`_show_walk`)."""

    def _after_batch(self) -> None:
        self.route.draw_pick_bars()

    def _show_walk(self, *, keep_time: bool) -> None:
        self.route.draw(self.entry())
        super()._show_walk(keep_time=keep_time)

    def _show_selection(self) -> None:
        s, loc = self.segment(), self.localization()
        self.walk_panel.show_segment(s, loc)
        if s is None or loc is None:
            self.route.hide_selection()
            return
        if s.corridor is not None:
            self._show_corridor(s.corridor)
        self.route.select(s, loc.settings.matching.gamma4)

    def _frame_initial_camera(self) -> None:
        camera.apply(self.camera_pose(FIRST_VIEW), self.server.initial_camera)

    def _title_text(self) -> str:
        f = self.floor
        return (
            f"### magloc view\n**floor** `{self.survey_path.name}`: {f.name or 'floor'}, {len(f.corridors)} "
            f"corridors, {f.n_cells} cells of {f.cell_length_m:g} m ({f.length_m:.1f} m), {f.unit}"
        )

    # -- sizes -----------------------------------------------------------------------------------------

    @property
    def corridor_length_m(self) -> float:
        """The floor's larger side on the plan: what the text height is in proportion to."""
        return floor_model.extent_m(self.floor)

    def scene_points(self) -> np.ndarray:
        return np.concatenate([self.floor_layer.points(), self.route.points()])

    # -- the floor's own ---------------------------------------------------------------------------------

    def _show_corridor(self, index: int) -> None:
        if not 0 <= index < len(self.floor.corridors):
            raise ViewerError(f"corridor {index} does not exist (the floor has {len(self.floor.corridors)})")
        self.corridor = index
        self.survey = self.floor.survey(index)
        flags = self._survey_flags()
        self.floor_layer.select(index)
        self.floor_panel.show(self.floor, index, flags)
        self.signature_panel.show(self.survey, flags)

    def select_corridor(self, index: int) -> None:
        """Show corridor ``index`` in the *Floor* and *Signature* panels and tint its cells."""
        with self.lock, self.server.atomic():
            self._show_corridor(index)

    def select_walk(self, index: int) -> None:
        super().select_walk(index)
        self.route.draw_pick_bars()

    def pick_segment(self, index: int) -> None:
        """Select segment ``index`` of the shown walk (a click on its bar); a stale one is ignored."""
        with self.lock:
            loc = self.localization()
            if loc is not None and index in {s.index for s in loc.segments}:
                self.select_segment(index)

    def set_survey(self, path: Path) -> None:
        """Replace the floor (rebuilds the scene) and re-localize every walk on it; a single-corridor survey
        replaces the page (:attr:`replace_page`)."""
        with self.lock:
            if self.replace_page is not None and self._other_kind(Path(path)):
                self.replace_page(Path(path))
                return
            floor = model.load_floor_checked(path)
            with self.server.atomic():
                self.floor, self.corridor, self.survey_path = floor, 0, Path(path)
                self.survey = floor.survey(0)
                self.server.scene.reset()
                self._build_layers()
                self.timeline.walker = self.walker
                self.title_md.content = self._title_text()
                self.floor_panel.show_floor(floor)
                self._show_corridor(0)
            for e in self.walks:
                if e.walk is not None:
                    self._localize(e)
            self.refresh()

    def scene_node_names(self) -> list[str]:
        """The scene nodes the floor and the shown walk are drawn with."""
        return self.floor_layer.node_names() + self.route.node_names()


def page_class(path: Path) -> type[ViewerState]:
    """The page that shows the survey at ``path``: a floor's for a floor of several corridors, else the
    corridor page.  A file that cannot be read raises :class:`ViewerError`."""
    return FloorViewerState if model.is_floor(path) else ViewerState
