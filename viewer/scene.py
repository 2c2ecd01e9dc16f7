"""The viewer's page: a :class:`ViewerState` that owns every scene node and GUI handle of one server.

Scene layout (metres, nav frame: x along the corridor, z up):

* the corridor floor at z = 0, cell boundaries of the matching grid, a number every few cells;
* the survey signature as one arrow per cell starting ``ARROW_BASE_EM`` above the floor (``ARROW_EM_PER_AU``
  em per a.u.), flagged cells marked red on the floor;
* the walks' rows behind and above it (:mod:`viewer.layout`): per walk, its '?' segments (grey, placed by
  time: x = t / duration · corridor length), its located segments on lanes (blue right, orange left; a
  round trip's legs on lanes of their own) and a header line with its name and the selected segment's
  caption; labels only where they fit;
* segments are clickable (one batched-mesh node of thin bars; the instance clicked selects the segment);
* the selected segment: a magenta box over its cells, and its fit (measured points mapped back through Ĉ
  and ĥ, red arrows, against the matched signature points, magenta arrows) above the corridor;
* the walker (red ball) at the estimated position of the timeline's time, the truth (green) beside it.

Every collection is one node (one ``add_arrows`` / ``add_line_segments``); updates go through handles.
Text is drawn in scene units (``em_m`` metres high), so the layout's boxes are what the browser shows.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sessions import Survey

from . import camera, layout, model
from .errors import ViewerError

if TYPE_CHECKING:
    import viser

    from localizer.results import Localization, SegmentResult
    from localizer.settings import LocalizerSettings

log = logging.getLogger(__name__)

RIGHT_RGB = (31, 119, 180)
"""Colour of segments walked right (towards increasing cells)."""
LEFT_RGB = (255, 127, 14)
"""Colour of segments walked left."""
UNKNOWN_RGB = (150, 150, 150)
"""Colour of '?' (not located) segments."""
HIGHLIGHT_RGB = (214, 0, 200)
"""Magenta: the selected segment's cells and its matched signature points."""
FLAG_RGB = (214, 39, 40)
SIGNATURE_RGB = (23, 190, 207)
MEASURED_RGB = (214, 39, 40)
WALKER_RGB = (220, 20, 60)
TRUTH_RGB = (44, 160, 44)

ARROW_EM_PER_AU = 5.0
"""Arrow length per a.u. of field, in the scene's em (so the arrows keep their size beside the text)."""
ARROW_BASE_EM = 2.0
"""Height of the arrows' feet above the floor, em."""
ARROW_SHAFT_EM = 0.05
WALKER_EM = 0.5
"""Radius of the walker's ball, em (the truth's is three quarters of it)."""
CORRIDOR_WIDTH_M = 2.0
CELL_LABEL_EM = 0.8
"""The floor's cell numbers, in the scene's em."""
PICK_OPACITY = 0.45
TRACE_WINDOW_S = 10.0
"""Half-width of the timeline's trace window."""
PLAY_TICK_S = 0.1
PLOT_PADDING = (14, 24, 0, 0)
"""uPlot padding (top, right, bottom, left), pixels: room above the plot for its top tick label."""
PLOT_MARGIN = 0.1
"""Space left above and below a plot's values, as a fraction of their range (markers are not cut)."""
SPEEDS = ("1x", "2x", "5x", "10x", "30x")

_NO_WALK = "(no walk)"
_NONE_FILE = "(choose a file)"


FIT_TITLE = "fit: measured mapped back (Ĉᵀ(y−ĥ)) vs signature, a.u."


def _x_scale() -> dict[str, Any]:
    return {"x": {"time": False}}


def y_range(*series: np.ndarray) -> tuple[float, float]:
    """A y range holding every finite value of ``series`` with ``PLOT_MARGIN`` of their span to spare."""
    ys = [np.asarray(y, dtype=np.float64).ravel() for y in series]
    values = np.concatenate(ys) if ys else np.zeros(0)
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    pad = PLOT_MARGIN * (hi - lo) if hi > lo else max(abs(hi) * PLOT_MARGIN, 1e-3)
    return lo - pad, hi + pad


def _set_options(handle: Any, **options: Any) -> None:
    """Assign uPlot options (``series``, ``scales``, ``title``) that differ from the handle's.

    Every assignment is a message that makes the browser's uPlot apply its options again; done between
    the data pushes of Play, it loses the x scale (nothing drawn, then a stale x window): only data may
    change on every tick."""
    for name, value in options.items():
        if getattr(handle, name) != value:
            setattr(handle, name, value)


def _set_plot(handle: Any, data: tuple[np.ndarray, ...]) -> None:
    """Put ``data`` (x, then the series) on a uPlot with its y range fixed from the finite values.

    uPlot's automatic range turns NaN (a series' gaps: steps marked at a few samples, a truth that is not
    known) into an empty plot; with the range given, NaN points are simply not drawn."""
    lo, hi = y_range(*data[1:])
    handle.data = data
    _set_options(handle, scales={"x": {"time": False}, "y": {"auto": False, "range": [lo, hi]}})


def _padded_x(k: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(k, *ys)`` with a NaN point half a step before the first and after the last ``k``: uPlot's x range
    then leaves room for the markers at both ends."""
    step = float(np.min(np.diff(k))) if k.size > 1 else 1.0
    x = np.concatenate([[k[0] - step / 2], k, [k[-1] + step / 2]])
    return (x, *(np.concatenate([[np.nan], np.asarray(y, dtype=np.float64), [np.nan]]) for y in ys))


def _discard(value: object) -> None:
    """Button callbacks must return None."""


def _xyz_series(x_label: str, solid: str, dashed: str) -> tuple[Any, ...]:
    """uPlot series: x, then x/y/z solid (``solid.format(axis)``), then x/y/z dashed, same colours."""
    colors = ("#1f77b4", "#2ca02c", "#d62728")
    out: list[dict[str, Any]] = [{"label": x_label}]
    out += [{"label": solid.format(a), "stroke": c, "width": 2} for a, c in zip("xyz", colors, strict=True)]
    out += [
        {"label": dashed.format(a), "stroke": c, "dash": (6.0, 4.0)}
        for a, c in zip("xyz", colors, strict=True)
    ]
    return tuple(out)


def _ramp(f: float) -> str:
    """A CSS colour from blue (f = 0) to red (f = 1)."""
    f = min(max(f, 0.0), 1.0)
    r, g, b = (31 + f * (214 - 31), 119 + f * (39 - 119), 180 + f * (40 - 180))
    return f"rgb({r:.0f},{g:.0f},{b:.0f})"


def _arrow_points(start: np.ndarray, vec: np.ndarray, em_m: float) -> np.ndarray:
    """Arrows (N, 2, 3) from ``start`` (N, 3) along the field ``vec`` (N, 3, a.u.)."""
    return np.stack([start, start + ARROW_EM_PER_AU * em_m * vec], axis=1)


def _hidden_segment() -> np.ndarray:
    return np.zeros((1, 2, 3), dtype=np.float64)


def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8, 3) and triangles (12, 3) of the cube [-0.5, 0.5]³ (scaled per instance)."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.uint32)
    return v, faces


@dataclasses.dataclass(frozen=True)
class PickTarget:
    """One clickable segment bar: instance ``i`` of the pick node is segment ``segment`` of walk ``walk``.

    ``start``/``end`` are the bar's ends in the scene (nav frame, metres).
    """

    walk: int
    segment: int
    start: tuple[float, float, float]
    end: tuple[float, float, float]


class ViewerState:
    """Everything one viewer page shows, and the handles to update it.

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
        Initial localizer settings (default: the belt profile).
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
        profile: str = "belt",
    ) -> None:
        from localizer.settings import LocalizerSettings

        self.server = server
        self.lock = threading.RLock()
        self.folder = folder if folder is not None else model.recordings_folder()
        self.errors: list[str] = list(errors or [])
        self.status = ""
        """A passing state shown above the errors (e.g. the live follower's), replaced, not kept."""
        self.settings = settings or LocalizerSettings.for_profile(profile)
        self.profile = profile
        """The profile the page's settings came from; re-running it keeps every setting the form lacks."""
        self.survey_path = Path(survey_path)
        self.survey: Survey = model.load_survey_checked(self.survey_path)
        self.walks: list[model.WalkEntry] = []
        self.selected_walk = 0
        self.selected_segment: int | None = None
        self.time_s = 0.0
        self.playing = False
        self._player: threading.Thread | None = None
        self._stop = threading.Event()
        self.last_run_s = 0.0
        self._segment_labels: list[Any] = []
        self._row_labels: list[Any] = []
        self._cell_labels: list[Any] = []
        self.rows = layout.RowsLayout(length_m=self.corridor_length_m, em_m=self.em_m)
        """Where the rows, bars and labels are (the layout plane of :mod:`viewer.layout`)."""
        self.pick_targets: list[PickTarget] = []
        self.pick_node: Any = None
        self._suppress = False
        self.selection_caption: layout.Label | None = None
        """The selected segment's caption as placed on its walk's header line (None: nothing selected)."""
        self._build_static_scene()
        self._build_gui()
        for p in walk_paths or []:
            self.add_walk_path(Path(p), refresh=False)
        self.selected_walk = self.first_good_walk()
        self.refresh()

    # ------------------------------------------------------------------------------------ properties

    @property
    def corridor_length_m(self) -> float:
        return self.survey.length_m

    @property
    def em_m(self) -> float:
        """Height of the scene's text, metres: in proportion to the corridor (`layout.em_for_length`)."""
        return layout.em_for_length(self.corridor_length_m)

    @property
    def arrow_base_z_m(self) -> float:
        """Height of the signature arrows' feet (and the fit's), metres."""
        return ARROW_BASE_EM * self.em_m

    def to_scene(self, x: float, u: float) -> tuple[float, float, float]:
        """The scene point (nav frame, metres) of the rows' layout point ``(x, u)``."""
        return (float(x), self.rows_y0 + float(u), self.rows_z0 + float(u))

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

    # ------------------------------------------------------------------------------------ static scene

    def _build_static_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        L = self.corridor_length_m
        self.floor = scene.add_box(
            "/corridor/floor",
            color=(215, 215, 215),
            dimensions=(L, CORRIDOR_WIDTH_M, 0.05),
            position=(L / 2, 0.0, -0.025),
        )
        self.cell_lines = scene.add_line_segments(
            "/corridor/cells", _hidden_segment(), (90, 90, 90), thickness=1.5, thickness_units="screen"
        )
        z, _, _ = model.signature_au(self.survey)
        ok = np.all(np.isfinite(z), axis=1)
        centres = self.survey.cell_centres_m()
        self.arrow_cells = np.flatnonzero(ok) + 1
        em = self.em_m
        starts = np.stack([centres[ok], np.zeros(ok.sum()), np.full(ok.sum(), self.arrow_base_z_m)], axis=1)
        self.flags = model.cell_flags(self.survey)
        flagged = {f.cell for f in self.flags}
        colors = np.array([FLAG_RGB if m in flagged else SIGNATURE_RGB for m in self.arrow_cells], np.uint8)
        arrow_points = _arrow_points(starts, z[ok], em) if ok.any() else _hidden_segment()
        self.arrow_extent = arrow_points.reshape(-1, 3)
        """Every arrow's start and tip: what the rows stand behind and above."""
        self.rows_y0 = max(CORRIDOR_WIDTH_M / 2, float(np.max(np.abs(self.arrow_extent[:, 1])))) + em
        self.rows_z0 = float(np.max(self.arrow_extent[:, 2])) + em
        self.signature_arrows = scene.add_arrows(
            "/signature/arrows",
            arrow_points,
            colors.reshape(-1, 3) if ok.any() else SIGNATURE_RGB,
            shaft_radius=ARROW_SHAFT_EM * em,
            head_radius=3 * ARROW_SHAFT_EM * em,
            head_length=5 * ARROW_SHAFT_EM * em,
        )
        flag_x = np.array([(f.cell - 0.5) * self.survey.cell_length_m for f in self.flags])
        self.flag_points = scene.add_point_cloud(
            "/signature/flags",
            np.stack([flag_x, np.zeros_like(flag_x), np.full_like(flag_x, 0.05)], 1)
            if flag_x.size
            else np.zeros((1, 3)),
            FLAG_RGB,
            point_size=0.4,
            point_shape="diamond",
            visible=bool(flag_x.size),
        )
        self.segment_lines = scene.add_line_segments(
            "/segments/located", _hidden_segment(), RIGHT_RGB, thickness=6.0, thickness_units="screen"
        )
        self.unknown_lines = scene.add_line_segments(
            "/segments/unknown", _hidden_segment(), UNKNOWN_RGB, thickness=6.0, thickness_units="screen"
        )
        self.highlight_box = scene.add_box(
            "/selection/cells",
            color=HIGHLIGHT_RGB,
            dimensions=(1.0, CORRIDOR_WIDTH_M, 0.12),
            opacity=0.55,
            visible=False,
        )
        self.highlight_line = scene.add_line_segments(
            "/selection/line", _hidden_segment(), HIGHLIGHT_RGB, thickness=12.0, thickness_units="screen"
        )
        self.highlight_line.visible = False
        self.leader_line = scene.add_line_segments(
            "/selection/leader", _hidden_segment(), HIGHLIGHT_RGB, thickness=2.5, thickness_units="screen"
        )
        self.leader_line.visible = False
        self.selection_label = scene.add_label(
            "/selection/label",
            "",
            position=self.to_scene(0.0, 0.0),
            anchor="bottom-center",
            font_size_mode="scene",
            font_scene_height=em,
            visible=False,
        )
        self.fit_measured = scene.add_arrows(
            "/selection/fit_measured",
            _hidden_segment(),
            MEASURED_RGB,
            shaft_radius=0.8 * ARROW_SHAFT_EM * em,
            head_radius=2.4 * ARROW_SHAFT_EM * em,
            head_length=4 * ARROW_SHAFT_EM * em,
            visible=False,
        )
        self.fit_matched = scene.add_arrows(
            "/selection/fit_matched",
            _hidden_segment(),
            HIGHLIGHT_RGB,
            shaft_radius=0.8 * ARROW_SHAFT_EM * em,
            head_radius=2.4 * ARROW_SHAFT_EM * em,
            head_length=4 * ARROW_SHAFT_EM * em,
            visible=False,
        )
        r = WALKER_EM * em
        self.walker = scene.add_icosphere("/walker/estimate", radius=r, color=WALKER_RGB, visible=False)
        self.truth_marker = scene.add_icosphere(
            "/walker/truth", radius=0.75 * r, color=TRUTH_RGB, visible=False
        )

    @property
    def cell_label_em_m(self) -> float:
        return CELL_LABEL_EM * self.em_m

    def cell_label_anchor(self, cell: int) -> tuple[float, float, float]:
        """Where cell ``cell``'s number hangs: in front of the floor (top-centre anchored, so it reads below
        the floor from the front and in front of it from above)."""
        return ((cell - 0.5) * self.grid_cell_length_m, -CORRIDOR_WIDTH_M / 2 - 0.15 * self.em_m, 0.0)

    def _draw_cells(self) -> None:
        n = self.n_grid_cells
        G = self.grid_cell_length_m
        xs = np.arange(n + 1) * G
        pts = np.zeros((n + 1, 2, 3))
        pts[:, 0, 0] = pts[:, 1, 0] = xs
        pts[:, 0, 1], pts[:, 1, 1] = -CORRIDOR_WIDTH_M / 2, CORRIDOR_WIDTH_M / 2
        pts[:, :, 2] = 0.01
        self.cell_lines.points = pts.astype(np.float32)
        for h in self._cell_labels:
            h.remove()
        numbers = layout.cell_label_numbers(n, G, self.cell_label_em_m)
        self._cell_labels = [
            self.server.scene.add_label(
                f"/corridor/labels/{m}",
                str(m),
                position=self.cell_label_anchor(m),
                anchor="top-center",
                font_size_mode="scene",
                font_scene_height=self.cell_label_em_m,
            )
            for m in numbers
        ]
        self.cell_label_numbers = numbers

    def scene_points(self) -> np.ndarray:
        """Points (N, 3) whose bounding box holds everything drawn: the floor and its numbers, the arrows,
        the walker, the rows and their labels (a header line as long as the corridor for the caption)."""
        L, W = self.corridor_length_m, CORRIDOR_WIDTH_M
        em_c = self.cell_label_em_m
        numbers_depth = 0.15 * self.em_m + layout.BOX_EM * em_c
        widest, _ = layout.label_size_m(str(self.n_grid_cells), em_c)
        lo, hi = -widest / 2, max(L, self.n_grid_cells * self.grid_cell_length_m) + widest / 2
        r = WALKER_EM * self.em_m  # the walker's ball and the truth's beside the floor
        corners = [
            (x, y, z)
            for x in (lo, hi)
            for y in (-W / 2 - numbers_depth, W / 2 + r)
            for z in (-numbers_depth, 2 * r)
        ]
        box = self.rows.extent()
        rows = [self.to_scene(x, u) for x in (box.x0, box.x1) for u in (box.u0, box.u1)]
        return np.concatenate([np.array(corners), self.arrow_extent, np.array(rows)])

    def camera_pose(
        self, view: camera.View, width_px: float | None = None, height_px: float | None = None
    ) -> camera.CameraPose:
        """``view`` framed on :meth:`scene_points` for a window of that size (default: the first view's)."""
        w, h = camera.WINDOW_PX
        return camera.frame(self.scene_points(), view, width_px=width_px or w, height_px=height_px or h)

    def _frame_initial_camera(self) -> None:
        pose = self.camera_pose("overview")
        cam = self.server.initial_camera
        cam.fov, cam.near, cam.far = pose.fov_y_rad, pose.near_m, pose.far_m
        cam.position = pose.position
        cam.look_at = pose.look_at

    # ------------------------------------------------------------------------------------------- GUI

    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.configure_theme(show_share_button=False, control_width="medium")
        self.title_md = gui.add_markdown(self._title_text())
        self.notice_md = gui.add_markdown("")

        with gui.add_folder("Walk and segment"):
            self.walk_dropdown = gui.add_dropdown("Walk", [_NO_WALK], initial_value=_NO_WALK)
            self.walk_md = gui.add_markdown("")
            self.segment_dropdown = gui.add_dropdown("Segment", ["(none)"], initial_value="(none)")
            self.segment_md = gui.add_markdown("Select a segment to see its fit and diagnostics.")
            self.fit_plot = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2)),
                series=({"label": "point"}, {"label": "—"}),
                scales=_x_scale(),
                title=FIT_TITLE,
                aspect=2.0,
                padding=PLOT_PADDING,
            )
            self.segments_md = gui.add_markdown("")

        with gui.add_folder("Timeline"):
            self.time_slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.1, initial_value=0.0)
            self.play_button = gui.add_button("Play")
            self.speed_dropdown = gui.add_dropdown("Speed", SPEEDS, initial_value="5x")
            self.time_md = gui.add_markdown("")
            self.acc_plot = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)),
                series=({"label": "t (s)"}, {"label": "‖acc‖"}, {"label": "steps"}, {"label": "now"}),
                scales=_x_scale(),
                title="accelerometer norm, m/s² (steps marked)",
                aspect=2.0,
                padding=PLOT_PADDING,
            )
            self.mag_plot = gui.add_uplot(
                data=(np.zeros(2),) * 5,
                series=({"label": "t (s)"}, {"label": "x"}, {"label": "y"}, {"label": "z"}, {"label": "now"}),
                scales=_x_scale(),
                title="magnetometer (body frame)",
                aspect=2.0,
                padding=PLOT_PADDING,
            )

        self.signature_folder = gui.add_folder("Signature")
        with self.signature_folder:
            self.signature_md = gui.add_markdown(self._signature_text())
            self._build_signature_plots()
            self.view_top = gui.add_button("Camera: top view (x–y)")
            self.view_side = gui.add_button("Camera: side view (x–z)")
            self.view_reset = gui.add_button("Camera: overview")

        with gui.add_folder("Convergence"):
            self.alpha_plot = gui.add_uplot(
                data=(np.zeros(2),) * 4,
                series=({"label": "segment"}, {"label": "α*_k"}, {"label": "α̂_k"}, {"label": "α true"}),
                scales=_x_scale(),
                title="α*_k and α̂_k (Fig. 12)",
                aspect=2.0,
                padding=PLOT_PADDING,
            )
            self.h_plot = gui.add_uplot(
                data=(np.zeros(2),) * 7,
                series=(
                    {"label": "segment"},
                    {"label": "ĥx"},
                    {"label": "ĥy"},
                    {"label": "ĥz"},
                    {"label": "hx true"},
                    {"label": "hy true"},
                    {"label": "hz true"},
                ),
                scales=_x_scale(),
                title="ĥ_k components",
                aspect=2.0,
                padding=PLOT_PADDING,
            )

        with gui.add_folder("Re-run the localizer"):
            from localizer.settings import PROFILES

            s = self.settings
            self.profile_dropdown = gui.add_dropdown("Profile", PROFILES, initial_value=self.profile)
            self.g_number = gui.add_number(
                "G (m, 0 = survey)", initial_value=float(s.matching.cell_length_m or 0.0), min=0.0, step=0.001
            )
            self.alpha_min_number = gui.add_number("α min", initial_value=s.matching.alpha_min, step=0.001)
            self.alpha_max_number = gui.add_number("α max", initial_value=s.matching.alpha_max, step=0.001)
            self.gamma1_number = gui.add_number("γ1", initial_value=s.matching.gamma1, step=0.01)
            self.gamma2_number = gui.add_number("γ2 (a.u.)", initial_value=s.segmentation.gamma2, step=0.01)
            self.gamma4_number = gui.add_number("γ4", initial_value=s.matching.gamma4, step=0.01)
            self.segment_number = gui.add_number(
                "segment length (m, 0 = γ3)",
                initial_value=float(s.segmentation.segment_length_m or 0.0),
                min=0.0,
                step=0.5,
            )
            self.track_checkbox = gui.add_checkbox("track", initial_value=s.tracking.track)
            self.rerun_button = gui.add_button("re-run")
            self.rerun_md = gui.add_markdown("")

        with gui.add_folder("Session files"):
            self.folder_md = gui.add_markdown("")
            self.file_dropdown = gui.add_dropdown("File", [_NONE_FILE], initial_value=_NONE_FILE)
            self.load_button = gui.add_button("open")
            self.refresh_button = gui.add_button("refresh list")

        self.walk_dropdown.on_update(lambda _: self._on_walk_chosen())
        self.segment_dropdown.on_update(lambda _: self._on_segment_chosen())
        self.time_slider.on_update(lambda _: self._on_slider())
        self.play_button.on_click(lambda _: _discard(self.toggle_play()))
        self.rerun_button.on_click(lambda _: self.rerun_from_gui())
        self.profile_dropdown.on_update(lambda _: self._show_profile_defaults())
        self.load_button.on_click(lambda _: _discard(self.open_from_picker()))
        self.refresh_button.on_click(lambda _: _discard(self.refresh_file_list()))
        self.view_top.on_click(lambda ev: self._set_camera(ev.client, "top"))
        self.view_side.on_click(lambda ev: self._set_camera(ev.client, "side"))
        self.view_reset.on_click(lambda ev: self._set_camera(ev.client, "overview"))
        self.refresh_file_list()

    def _build_signature_plots(self) -> None:
        gui = self.server.gui
        z, std, _ = model.signature_au(self.survey)
        ok = np.all(np.isfinite(z), axis=1)
        cells = (np.arange(self.survey.n_cells) + 1.0)[ok]
        zz, ss = z[ok], std[ok]
        norm = np.linalg.norm(zz, axis=1)
        sigma = np.linalg.norm(ss, axis=1)
        if cells.size < 2:
            cells, zz, norm, sigma = np.arange(2.0), np.zeros((2, 3)), np.zeros(2), np.zeros(2)
        self.norm_plot = gui.add_uplot(
            data=(cells, norm, norm + sigma, norm - sigma),
            series=(
                {"label": "cell"},
                {"label": "‖z_sig‖", "stroke": "black", "width": 2},
                {"label": "+σ", "stroke": "rgba(23,190,207,0.8)"},
                {"label": "−σ", "stroke": "rgba(23,190,207,0.8)"},
            ),
            bands=({"series": (2, 3), "fill": "rgba(23,190,207,0.25)"},),
            scales=_x_scale(),
            title="‖z_sig,m‖ with ±‖σ‖ (Fig. 8), a.u.",
            aspect=2.0,
            padding=PLOT_PADDING,
        )
        self.xy_plot = gui.add_uplot(
            data=(cells, zz[:, 0], zz[:, 1]),
            series=(
                {"label": "cell"},
                {"label": "z_x", "stroke": "#1f77b4"},
                {"label": "z_y", "stroke": "#2ca02c"},
            ),
            scales=_x_scale(),
            title="x and y of z_sig per cell, a.u.",
            aspect=2.0,
            padding=PLOT_PADDING,
        )
        self.xz_plot = gui.add_uplot(
            data=(cells, zz[:, 0], zz[:, 2]),
            series=(
                {"label": "cell"},
                {"label": "z_x", "stroke": "#1f77b4"},
                {"label": "z_z", "stroke": "#d62728"},
            ),
            scales=_x_scale(),
            title="x and z of z_sig per cell, a.u.",
            aspect=2.0,
            padding=PLOT_PADDING,
        )
        self.fig9_plots = self._add_fig9_plots()

    def _add_fig9_plots(self) -> tuple[Any, Any]:
        """Fig. 9 of the paper: every cell's vector from the origin in the x–y and in the x–z plane.

        One line per cell, coloured from blue (cell 1) to red (the last cell); both axes share one
        range so the planes are drawn to scale.
        """
        z, _, _ = model.signature_au(self.survey)
        finite = z[np.all(np.isfinite(z), axis=1)]
        out = []
        for axes, name, side in (((0, 1), "x–y", "left"), ((0, 2), "x–z", "right")):
            x, y, cells = model.fig9_vectors(z, axes)
            r = 1.1 * float(np.max(np.abs(finite[:, list(axes)]))) if finite.size else 1.0
            n = max(self.survey.n_cells - 1, 1)
            series: list[Any] = [{"label": f"z_{'xyz'[axes[0]]}"}]
            series += [
                {"label": f"cell {m}", "stroke": _ramp((m - 1) / n), "width": 1.5, "spanGaps": True}
                for m in cells
            ]
            if y.shape[0] == 0:
                x, y = np.array([0.0, 1.0]), np.full((1, 2), np.nan)
                series.append({"label": "—"})
            out.append(
                self.server.gui.add_uplot(
                    data=(x, *y),
                    series=tuple(series),
                    scales={"x": {"time": False, "range": (-r, r)}, "y": {"range": (-r, r)}},
                    legend={"show": False},
                    title=f"z_sig,m as vectors, {name} plane (Fig. 9 {side}), a.u.; cell 1 blue → red",
                    aspect=1.0,
                    padding=PLOT_PADDING,
                )
            )
        return out[0], out[1]

    def _set_camera(self, client: Any, view: camera.View) -> None:
        """Point ``client``'s camera along ``view``, framed on the scene for its window's size."""
        if client is None:
            return
        cam = client.camera
        pose = self.camera_pose(view, getattr(cam, "image_width", 0), getattr(cam, "image_height", 0))
        with self.server.atomic():
            cam.fov, cam.near, cam.far = pose.fov_y_rad, pose.near_m, pose.far_m
            cam.position = pose.position
            cam.look_at = pose.look_at

    # ------------------------------------------------------------------------------------------ texts

    def _title_text(self) -> str:
        s = self.survey
        return (
            f"### magloc view\n**survey** `{self.survey_path.name}`: {s.corridor or 'corridor'}, "
            f"{s.n_cells} cells of {s.cell_length_m:g} m ({s.length_m:.1f} m), {s.unit}"
        )

    def _signature_text(self) -> str:
        unit = self.survey.unit
        note = (
            ""
            if unit == "a.u."
            else f"Surveyed in {unit}; plotted in a.u. (1 a.u. = 49 µT, as the localizer).  \n"
        )
        if not self.flags:
            return note + "No suspicious cells (none missing, std and counts near the median)."
        lines = [note + f"**{len(self.flags)} flagged cell(s)** (red):"]
        lines += [f"- cell {f.cell}: {f.reason}" for f in self.flags[:20]]
        if len(self.flags) > 20:
            lines.append(f"- … and {len(self.flags) - 20} more")
        return "\n".join(lines)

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
        self, path: Path, *, refresh: bool = True, walk: Any = None, live: bool = False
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
                model.localize_entry(self.survey, self.survey_path.name, entry, self.settings)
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

    def replace_walk(self, index: int, walk: Any) -> None:
        """Put a new reading of walk ``index`` (a growing file) in place, re-localize, redraw."""
        with self.lock:
            entry = self.walks[index]
            entry.walk, entry.error = walk, ""
            model.localize_entry(self.survey, self.survey_path.name, entry, self.settings)
            self.refresh(keep_time=True)

    def rerun(self, settings: LocalizerSettings, profile: str | None = None) -> float:
        """Localize every walk again with ``settings``; returns the seconds it took."""
        with self.lock:
            t0 = time.monotonic()
            self.settings = settings
            if profile:
                self.profile = profile
            for e in self.walks:
                if e.walk is not None:
                    model.localize_entry(self.survey, self.survey_path.name, e, settings)
            self.last_run_s = time.monotonic() - t0
            self.refresh(keep_time=True)
            # whatever the form said before (an invalid value, a profile picked) no longer holds
            self.rerun_md.content = (
                f"re-ran {len(self.walks)} walk(s) with profile {self.profile} in {self.last_run_s:.2f} s"
            )
            return self.last_run_s

    def settings_from_gui(self) -> tuple[LocalizerSettings, str]:
        """The settings the re-run form describes (raises ViewerError for invalid values)."""
        from localizer.errors import LocalizerError
        from localizer.settings import LocalizerSettings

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
            if profile == self.profile:  # the page's own settings (command line, --config) with the form's
                return self.settings.replace(**overrides), profile
            return LocalizerSettings.for_profile(profile, **overrides), profile
        except LocalizerError as exc:
            raise ViewerError(f"invalid settings: {exc}") from None

    def _show_profile_defaults(self) -> None:
        """A profile picked in the form: its values in the form fields (the page's own when it is that)."""
        from localizer.settings import LocalizerSettings

        profile = str(self.profile_dropdown.value)
        s = self.settings if profile == self.profile else LocalizerSettings.for_profile(profile)
        self.g_number.value = float(s.matching.cell_length_m or 0.0)  # type: ignore[misc]
        self.alpha_min_number.value = s.matching.alpha_min  # type: ignore[misc]
        self.alpha_max_number.value = s.matching.alpha_max  # type: ignore[misc]
        self.gamma1_number.value = s.matching.gamma1  # type: ignore[misc]
        self.gamma2_number.value = s.segmentation.gamma2  # type: ignore[misc]
        self.gamma4_number.value = s.matching.gamma4  # type: ignore[misc]
        self.segment_number.value = float(s.segmentation.segment_length_m or 0.0)  # type: ignore[misc]
        self.track_checkbox.value = s.tracking.track  # type: ignore[misc]
        self.rerun_md.content = (
            f"profile {profile}: its settings are in the form; *re-run* applies them (nothing re-ran yet)"
        )

    def rerun_from_gui(self) -> None:
        try:
            settings, profile = self.settings_from_gui()
        except ViewerError as exc:
            self.rerun_md.content = f"**⚠ {exc}**"
            log.error("%s", exc)
            return
        self.rerun_md.content = "running…"
        self.rerun(settings, profile)

    # ------------------------------------------------------------------------------------ file picker

    def refresh_file_list(self) -> list[str]:
        names = [p.name for p in model.list_sessions(self.folder)]
        self.file_dropdown.options = [_NONE_FILE, *names]
        self.file_dropdown.value = _NONE_FILE  # type: ignore[misc]
        where = f"`{self.folder}`"
        self.folder_md.content = (
            f"{len(names)} session file(s) in {where}"
            if self.folder.is_dir()
            else f"folder {where} not found"
        )
        return names

    def open_from_picker(self, name: str | None = None) -> str:
        """Open the picked file of the folder: a walk is added, a survey replaces the survey.

        Only names listed in the folder right now are accepted (the browser never sends a path).
        Returns a one-line status, also shown on the page.
        """
        from sessions import session_kind
        from sessions.errors import MaglocError

        name = str(self.file_dropdown.value) if name is None else name
        listed = {p.name: p for p in model.list_sessions(self.folder)}
        if name not in listed:
            status = f"{name!r} is not a session file in {self.folder}"
            self.folder_md.content = f"**⚠ {status}**"
            return status
        path = listed[name]
        try:
            kind = session_kind(path)
        except MaglocError as exc:
            self.report_error(str(exc))
            return str(exc)
        if kind == "survey":
            try:
                self.set_survey(path)
            except ViewerError as exc:
                self.report_error(str(exc))
                return str(exc)
            status = f"survey {name} opened"
        else:
            entry = self.add_walk_path(path)
            self.selected_walk = self.walks.index(entry)
            self.refresh()
            status = f"walk {name} opened" + (f" with an error: {entry.error}" if entry.error else "")
        self.folder_md.content = status
        return status

    def set_survey(self, path: Path) -> None:
        """Replace the survey (rebuilds the scene) and re-localize every walk on it."""
        with self.lock:
            survey = model.load_survey_checked(path)
            self.survey, self.survey_path = survey, Path(path)
            self.server.scene.reset()
            self._cell_labels, self._segment_labels, self._row_labels = [], [], []
            self.pick_node, self.pick_targets = None, []
            self._build_static_scene()
            self.title_md.content = self._title_text()
            self.signature_md.content = self._signature_text()
            self._rebuild_signature_plot_data()
            orders = [h.order for h in self.fig9_plots]
            for h in self.fig9_plots:
                h.remove()
            with self.signature_folder:
                self.fig9_plots = self._add_fig9_plots()
            for h, order in zip(self.fig9_plots, orders, strict=True):
                h.order = order
            for e in self.walks:
                if e.walk is not None:
                    model.localize_entry(survey, path.name, e, self.settings)
            self.refresh()

    def _rebuild_signature_plot_data(self) -> None:
        z, std, _ = model.signature_au(self.survey)
        ok = np.all(np.isfinite(z), axis=1)
        cells = (np.arange(self.survey.n_cells) + 1.0)[ok]
        norm = np.linalg.norm(z[ok], axis=1)
        sigma = np.linalg.norm(std[ok], axis=1)
        if cells.size >= 2:
            self.norm_plot = self._replot(self.norm_plot, (cells, norm, norm + sigma, norm - sigma))
            self.xy_plot = self._replot(self.xy_plot, (cells, z[ok][:, 0], z[ok][:, 1]))
            self.xz_plot = self._replot(self.xz_plot, (cells, z[ok][:, 0], z[ok][:, 2]))

    @staticmethod
    def _replot(handle: Any, data: tuple[np.ndarray, ...]) -> Any:
        _set_plot(handle, data)
        handle.visible = True
        return handle

    # ------------------------------------------------------------------------------------------ redraw

    def refresh(self, *, keep_time: bool = False) -> None:
        """Redraw everything that depends on the walks and their localization."""
        with self.lock:
            self._suppress = True
            try:
                self._draw_cells()
                self._draw_segments()
                self._frame_initial_camera()
                names = [e.name for e in self.walks] or [_NO_WALK]
                self.walk_dropdown.options = names
                if self.selected_walk >= len(self.walks):
                    self.selected_walk = self.first_good_walk()
                self.walk_dropdown.value = names[self.selected_walk] if self.walks else _NO_WALK  # type: ignore[misc]
                self.notice_md.content = self._notice_text()
                self._refresh_walk(keep_time=keep_time)
            finally:
                self._suppress = False

    def _walk_specs(self) -> list[layout.WalkSpec]:
        """What the rows' layout needs of each walk: its name, and each segment's bar and label texts."""
        L = self.corridor_length_m
        specs = []
        for e in self.walks:
            segments = []
            loc = e.loc
            if loc is not None and e.walk is not None:
                duration = max(e.walk.duration_s, 1e-9)
                for s in loc.segments:
                    if s.located and s.start_m is not None and s.end_m is not None:
                        text = (
                            f"{s.index}: {s.distance_m:.1f} m g {s.g:.2f}"
                            if s.g is not None
                            else str(s.index)
                        )
                        x0, x1 = float(s.start_m), float(s.end_m)
                        segments.append(layout.SegmentSpec(s.index, True, x0, x1, text, str(s.index)))
                    else:
                        x0, x1 = s.t_start_s / duration * L, s.t_end_s / duration * L
                        segments.append(
                            layout.SegmentSpec(s.index, False, x0, x1, f"{s.index}: ?", str(s.index))
                        )
            specs.append(layout.WalkSpec(e.name + (" (error)" if e.error else ""), segments))
        return specs

    def _add_label(self, name: str, label: layout.Label) -> Any:
        return self.server.scene.add_label(
            name,
            label.text,
            position=self.to_scene(label.x, label.u),
            anchor=label.anchor,
            font_size_mode="scene",
            font_scene_height=label.em_m,
        )

    def _draw_segments(self) -> None:
        """The walks' rows: lines, clickable bars and the labels that fit (:func:`layout.layout_rows`)."""
        for h in self._segment_labels + self._row_labels:
            h.remove()
        self.rows = layout.layout_rows(self._walk_specs(), self.corridor_length_m, self.em_m)
        self._row_labels = [self._add_label(f"/segments/rows/{b.walk}", b.name) for b in self.rows.bands]
        self._segment_labels = [
            self._add_label(f"/segments/labels/{p.walk}_{p.index}", p.label)
            for p in self.rows.segments
            if p.label is not None
        ]
        located: list[tuple[np.ndarray, tuple[int, int, int]]] = []
        unknown: list[np.ndarray] = []
        targets: list[PickTarget] = []
        target_rgb: list[tuple[int, int, int]] = []
        for p in self.rows.segments:
            start, end = self.to_scene(p.x_start, p.u), self.to_scene(p.x_end, p.u)
            pts = np.array([start, end])
            if p.located:
                seg = self._segment_of(p.walk, p.index)
                rgb = RIGHT_RGB if seg is not None and seg.direction == "right" else LEFT_RGB
                located.append((pts, rgb))
            else:
                rgb = UNKNOWN_RGB
                unknown.append(pts)
            targets.append(PickTarget(p.walk, p.index, start, end))
            target_rgb.append(rgb)
        if located:
            self.segment_lines.points = np.stack([p for p, _ in located])
            self.segment_lines.colors = np.stack(
                [np.array([c, c], dtype=np.uint8) for _, c in located]
            ).astype(np.uint8)
            self.segment_lines.visible = True
        else:
            self.segment_lines.points = _hidden_segment()
            self.segment_lines.visible = False
        if unknown:
            self.unknown_lines.points = np.stack(unknown)
            self.unknown_lines.colors = np.full((len(unknown), 2, 3), UNKNOWN_RGB, dtype=np.uint8)
            self.unknown_lines.visible = True
        else:
            self.unknown_lines.points = _hidden_segment()
            self.unknown_lines.visible = False

        self._draw_pick_bars(targets, target_rgb)

    def _segment_of(self, walk: int, index: int) -> SegmentResult | None:
        loc = self.walks[walk].loc if 0 <= walk < len(self.walks) else None
        if loc is None:
            return None
        return next((s for s in loc.segments if s.index == index), None)

    def _draw_pick_bars(self, targets: list[PickTarget], rgb: list[tuple[int, int, int]]) -> None:
        """One batched-mesh node of thin boxes, one instance per segment, whose click selects it.

        A single node keeps walks with hundreds of segments light; the browser reports which instance
        was clicked (``instance_index``), which :attr:`pick_targets` maps back to (walk, segment).
        """
        if self.pick_node is not None:
            self.pick_node.remove()
            self.pick_node = None
        self.pick_targets = targets
        if not targets:
            return
        a = np.array([t.start for t in targets], dtype=np.float64)
        b = np.array([t.end for t in targets], dtype=np.float64)
        bar = layout.BAR_EM * self.em_m  # as thick along y as along z: the rows climb at 45°
        scales = np.stack(
            [np.maximum(np.abs(b[:, 0] - a[:, 0]), bar), np.full(len(a), bar), np.full(len(a), bar)], axis=1
        )
        vertices, faces = _unit_box()
        self.pick_node = self.server.scene.add_batched_meshes_simple(
            "/segments/pick",
            vertices,
            faces,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(a), 1)),
            batched_positions=0.5 * (a + b),
            batched_scales=scales,
            batched_colors=np.array(rgb, dtype=np.uint8),
            opacity=PICK_OPACITY,
            lod="off",
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        self.pick_node.on_click(self._on_pick)

    def _on_pick(self, event: Any) -> None:
        self.pick(event.instance_index)

    def pick_target(self, walk: int, segment: int) -> PickTarget | None:
        """The clickable bar of segment ``segment`` of walk ``walk`` (None if it is not drawn)."""
        for t in self.pick_targets:
            if t.walk == walk and t.segment == segment:
                return t
        return None

    def pick(self, instance: int | None) -> PickTarget | None:
        """Select the segment of pick-bar ``instance`` (what a click in the 3-D view does).

        Switches to the segment's walk when it is not the selected one; an unknown instance (a click
        that raced a redraw) is ignored and returns None.
        """
        with self.lock:
            if instance is None or not 0 <= instance < len(self.pick_targets):
                return None
            target = self.pick_targets[instance]
            if target.walk != self.selected_walk:
                self.select_walk(target.walk)
            self.select_segment(target.segment)
            return target

    def _refresh_walk(self, *, keep_time: bool) -> None:
        e = self.entry()
        loc = e.loc if e is not None else None
        options = ["(none)"]
        if loc is not None:
            options += [self._segment_option(loc, s.index) for s in loc.segments]
        self.segment_dropdown.options = options
        if loc is None or self.selected_segment not in {s.index for s in loc.segments}:
            self.selected_segment = None
        self.segment_dropdown.value = self._segment_option(loc, self.selected_segment)  # type: ignore[misc]
        self.walk_md.content = self._walk_text(e)
        self.segments_md.content = self._segments_table(loc)
        self._draw_convergence(e)
        self._configure_traces(e)
        duration = e.walk.duration_s if e is not None and e.walk is not None else 1.0
        self.time_slider.max = max(duration, 0.1)
        if not keep_time:
            self.time_s = 0.0
        self.time_s = min(self.time_s, duration)
        self.time_slider.value = round(self.time_s, 1)  # type: ignore[misc]
        self._draw_selection()
        self._draw_time()

    def _walk_text(self, e: model.WalkEntry | None) -> str:
        if e is None:
            return "No walk loaded: add walk files on the command line or open one under *Session files*."
        if e.walk is None or e.loc is None:
            return f"**{e.name}**: {e.error or 'not localized'}"
        w, loc = e.walk, e.loc
        located = sum(1 for s in loc.segments if s.located)
        h = np.asarray(loc.h_final, dtype=np.float64) * loc.scale
        alpha = model.finite_or_nan(loc.alpha_final)
        alpha_text = f"{alpha:.4f}" if math.isfinite(alpha) else "— (nothing located)"
        h_text = f"[{h[0]:+.3f} {h[1]:+.3f} {h[2]:+.3f}] {loc.unit}" if np.all(np.isfinite(h)) else "—"
        text = (
            f"**{e.name}**: {w.n_samples} samples, {w.duration_s:.1f} s at {w.sample_rate_hz:.4g} Hz; "
            f"{loc.steps.count} steps; {located}/{len(loc.segments)} segments located; "
            f"distance {loc.total_distance_m:.1f} m; α̂ {alpha_text}; ĥ {h_text}; grid {loc.n_cells} cells of "
            f"{loc.cell_length_m:g} m"
        )
        ev = e.evaluation
        if ev is not None:
            summ = ev.summary()
            true_d = ev.true_total_distance_m
            text += (
                f"  \ntruth: distance {true_d:.1f} m; within 1 cell {summ['within_1_cell']}/{summ['located']}"
                if true_d is not None
                else ""
            )
            if ev.alpha_true is not None:
                text += f"; α true {ev.alpha_true:.4f}"
        return text

    @staticmethod
    def _segments_table(loc: Localization | None) -> str:
        if loc is None:
            return ""
        rows = ["| # | cells | dir | dist m | g | P |", "|---|---|---|---|---|---|"]
        for s in loc.segments:
            cells = f"{s.start_cell}→{s.end_cell}" if s.located else "?"
            g = "—" if s.g is None else f"{s.g:.2f}"
            P = "—" if s.P is None else f"{s.P:.2f}"
            rows.append(f"| {s.index} | {cells} | {s.direction or '—'} | {s.distance_m:.1f} | {g} | {P} |")
        return "\n".join(rows)

    def _draw_convergence(self, e: model.WalkEntry | None) -> None:
        loc = e.loc if e is not None else None
        if loc is None or not loc.segments:
            return
        k = np.array([s.index for s in loc.segments], dtype=np.float64)
        a_star = np.array([model.finite_or_nan(s.alpha) for s in loc.segments])
        a_hat = np.array([model.finite_or_nan(s.alpha_hat) for s in loc.segments])
        truth = e.walk.truth if e is not None and e.walk is not None else None
        a_true = np.full(k.shape, truth.alpha if truth is not None and truth.alpha is not None else np.nan)
        _set_plot(self.alpha_plot, _padded_x(k, a_star, a_hat, a_true))
        _set_options(
            self.alpha_plot,
            series=(
                {"label": "segment"},
                {"label": "α*_k", "stroke": "#1f77b4", "points": {"show": True, "size": 8}, "width": 0},
                {"label": "α̂_k", "stroke": "#d62728", "width": 2},
                {"label": "α true", "stroke": "#2ca02c", "dash": (6.0, 4.0)},
            ),
        )
        h_hat = np.array([s.h_hat for s in loc.segments], dtype=np.float64)
        h_true = (
            np.asarray(truth.hard_iron_body, dtype=np.float64)
            if truth is not None and truth.hard_iron_body is not None
            else np.full(3, np.nan)
        )
        _set_plot(
            self.h_plot,
            _padded_x(k, *(h_hat[:, i] for i in range(3)), *(np.full(k.shape, h_true[i]) for i in range(3))),
        )
        _set_options(
            self.h_plot,
            series=_xyz_series("segment", "ĥ{}", "h{} true"),
            title=f"ĥ_k components, {loc.unit} (truth dashed)",
        )

    # -------------------------------------------------------------------------------------- selection

    def _on_walk_chosen(self) -> None:
        if self._suppress:
            return
        names = [e.name for e in self.walks]
        value = str(self.walk_dropdown.value)
        if value in names:
            self.select_walk(names.index(value))

    def select_walk(self, index: int) -> None:
        with self.lock:
            if not 0 <= index < len(self.walks):
                raise ViewerError(f"walk {index} does not exist (have {len(self.walks)})")
            self.selected_walk = index
            self.selected_segment = None
            self._suppress = True
            try:
                self.walk_dropdown.value = self.walks[index].name  # type: ignore[misc]
                self._refresh_walk(keep_time=False)
            finally:
                self._suppress = False

    def _on_segment_chosen(self) -> None:
        if self._suppress:
            return
        value = str(self.segment_dropdown.value)
        index = None if value == "(none)" else int(value.split(":", 1)[0])
        self.select_segment(index)

    def select_segment(self, index: int | None) -> None:
        """Highlight segment ``index`` of the selected walk (None = no selection) and show its fit."""
        with self.lock:
            loc = self.localization()
            if index is not None and (loc is None or index not in {s.index for s in loc.segments}):
                raise ViewerError(f"segment {index} does not exist in this walk")
            self.selected_segment = index
            self._suppress = True
            try:
                self.segment_dropdown.value = self._segment_option(loc, index)  # type: ignore[misc]
            finally:
                self._suppress = False
            self._draw_selection()

    @staticmethod
    def _segment_option(loc: Localization | None, index: int | None) -> str:
        """The segment dropdown's entry for segment ``index`` ("(none)" for no selection)."""
        if loc is None or index is None:
            return "(none)"
        for s in loc.segments:
            if s.index == index:
                where = f"cells {s.start_cell}→{s.end_cell} {s.direction}" if s.located else "?"
                return f"{s.index}: {where}"
        return "(none)"

    def _draw_selection(self) -> None:
        s = self.segment()
        loc = self.localization()
        if s is None or loc is None:
            self.highlight_box.visible = False
            self.highlight_line.visible = self.leader_line.visible = self.selection_label.visible = False
            self.selection_caption = None
            self.fit_measured.visible = self.fit_matched.visible = False
            self.segment_md.content = "Select a segment to see its fit and diagnostics."
            return
        self.segment_md.content = model.describe_segment(s, loc.settings.matching.gamma4)
        if s.located and s.start_cell is not None and s.end_cell is not None:
            G = loc.cell_length_m
            lo, hi = min(s.start_cell, s.end_cell), max(s.start_cell, s.end_cell)
            self.highlight_box.dimensions = ((hi - lo + 1) * G, CORRIDOR_WIDTH_M + 0.2, 0.12)
            self.highlight_box.position = (0.5 * (lo - 1 + hi) * G, 0.0, 0.06)
            self.highlight_box.visible = True
        else:
            self.highlight_box.visible = False
        target = self.pick_target(self.selected_walk, s.index)
        place = self.rows.place(self.selected_walk, s.index)
        caption = self.rows.caption(
            self.selected_walk, s.index, _selection_caption(s, loc.settings.matching.gamma4)
        )
        if target is not None and place is not None and caption is not None:
            # the bar, and a leader from the bar up to the caption on the walk's header line
            mid = 0.5 * (place.x_start + place.x_end)
            box = caption.box
            below = (
                place.label.box.u1
                if place.label is not None and place.label.anchor == "bottom-center"
                else None
            )
            leader = (  # from above the segment's own label (or its bar) to the caption
                self.to_scene(mid, below if below is not None else place.u + layout.BAR_EM * self.em_m / 2),
                self.to_scene(min(max(mid, box.x0), box.x1), caption.u),
            )
            self.highlight_line.points = np.array([[target.start, target.end]], dtype=np.float64)
            self.leader_line.points = np.array([leader], dtype=np.float64)
            self.highlight_line.visible = self.leader_line.visible = True
            self.selection_label.text = caption.text
            self.selection_label.font_scene_height = caption.em_m
            self.selection_label.position = self.to_scene(caption.x, caption.u)
            self.selection_label.visible = True
            self.selection_caption = caption
        else:
            self.highlight_line.visible = self.leader_line.visible = self.selection_label.visible = False
            self.selection_caption = None
        match = s.match
        if s.located and match is not None:
            y_nav, z_nav = model.fit_overlay_nav(match)
            xs = model.segment_point_positions_m(s, y_nav.shape[0])
            side = 0.3 * self.em_m  # the measured arrows just behind the signature's, the matched in front
            starts = np.stack([xs, np.full_like(xs, side), np.full_like(xs, self.arrow_base_z_m)], axis=1)
            self.fit_measured.points = _arrow_points(starts, y_nav, self.em_m)
            matched_starts = starts.copy()
            matched_starts[:, 1] = -side
            surveyed = np.all(np.isfinite(z_nav), axis=1)  # a masked window's missing cells drawn as nothing
            self.fit_matched.points = _arrow_points(matched_starts[surveyed], z_nav[surveyed], self.em_m)
            self.fit_measured.visible = self.fit_matched.visible = True
            idx = np.arange(1.0, y_nav.shape[0] + 1)
            _set_plot(
                self.fit_plot, (idx, *(y_nav[:, i] for i in range(3)), *(z_nav[:, i] for i in range(3)))
            )
            _set_options(self.fit_plot, series=_xyz_series("point", "meas {}", "sig {}"), title=FIT_TITLE)
        else:
            self.fit_measured.visible = self.fit_matched.visible = False
            _set_plot(self.fit_plot, (np.array([1.0, 2.0]), *(np.full(2, np.nan) for _ in range(6))))
            _set_options(
                self.fit_plot,
                series=_xyz_series("point", "meas {}", "sig {}"),
                title=f"segment {s.index}: no fit to show (not located)",
            )

    # ----------------------------------------------------------------------------------------- timeline

    def _on_slider(self) -> None:
        if self._suppress:
            return
        self.set_time(float(self.time_slider.value), from_slider=True)

    def set_time(self, t_s: float, *, from_slider: bool = False) -> None:
        """Move the timeline to ``t_s`` seconds: the walker, the truth marker and the trace cursor."""
        with self.lock:
            e = self.entry()
            duration = e.walk.duration_s if e is not None and e.walk is not None else 0.0
            self.time_s = float(min(max(t_s, 0.0), duration))
            if not from_slider:
                self._suppress = True
                try:
                    self.time_slider.value = round(self.time_s, 1)  # type: ignore[misc]
                finally:
                    self._suppress = False
            self._draw_time()

    def walker_position_m(self) -> tuple[float | None, float | None]:
        """(estimated, true) position at the timeline's time, metres (None when unknown)."""
        e = self.entry()
        if e is None or e.walk is None:
            return None, None
        est = None
        if e.loc is not None:
            x = float(model.estimated_position_m(e.loc, np.array([self.time_s]))[0])
            est = x if math.isfinite(x) else None
        tru = model.true_position_m(e.walk, np.array([self.time_s]))
        return est, (float(tru[0]) if tru is not None else None)

    def _draw_time(self) -> None:
        e = self.entry()
        est, tru = self.walker_position_m()
        r = WALKER_EM * self.em_m
        if est is not None:
            self.walker.position = (est, 0.0, r)
        self.walker.visible = est is not None
        if tru is not None:
            self.truth_marker.position = (tru, CORRIDOR_WIDTH_M / 2 + 0.2 * r, 0.75 * r)
        self.truth_marker.visible = tru is not None
        G = self.grid_cell_length_m
        parts = [f"t = {self.time_s:.1f} s"]
        if est is not None:
            parts.append(f"estimate {est:.1f} m (cell {int(est // G) + 1})")
        else:
            parts.append("no estimate yet")
        if tru is not None:
            parts.append(f"truth {tru:.1f} m (cell {int(tru // G) + 1})")
        self.time_md.content = " · ".join(parts)
        if e is None or e.walk is None:
            return
        self._draw_traces(e)

    def _draw_traces(self, e: model.WalkEntry) -> None:
        from localizer.steps import acc_norm

        w = e.walk
        assert w is not None
        t = w.time_s - w.time_s[0]
        lo, hi = np.searchsorted(t, [self.time_s - TRACE_WINDOW_S, self.time_s + TRACE_WINDOW_S])
        stride = max(1, int((hi - lo) // 1500))
        sl = slice(lo, max(hi, lo + 2), stride)
        tt = t[sl]
        if tt.size < 2:
            return
        norm = acc_norm(w.acc_body[sl])
        steps = np.full(tt.shape, np.nan)
        if e.loc is not None and e.loc.steps.count:
            pt = np.asarray(e.loc.steps.peak_time_s)
            inside = pt[(pt >= tt[0]) & (pt <= tt[-1])]
            j = np.clip(np.searchsorted(tt, inside), 0, tt.size - 1)
            steps[j] = norm[j]
        now = np.full(tt.shape, np.nan)
        jn = int(np.clip(np.searchsorted(tt, self.time_s), 0, tt.size - 1))
        now[jn] = norm[jn]
        mag = w.mag_body[sl]
        now_m = np.full(tt.shape, np.nan)
        now_m[jn] = mag[jn, 0]
        # data only: the options were set for this walk (``_configure_traces``); re-sending them on every
        # tick of Play blanks the plots in the browser
        self.acc_plot.data = (tt, norm, steps, now)
        self.mag_plot.data = (tt, mag[:, 0], mag[:, 1], mag[:, 2], now_m)

    def _configure_traces(self, e: model.WalkEntry | None) -> None:
        """The trace plots' series, title and y range for walk ``e`` (its whole recording, so the range
        holds while the window moves)."""
        from localizer.steps import acc_norm

        w = e.walk if e is not None else None
        acc_range = y_range(acc_norm(w.acc_body)) if w is not None else (0.0, 1.0)
        mag_range = y_range(w.mag_body) if w is not None else (0.0, 1.0)
        _set_options(
            self.acc_plot,
            series=(
                {"label": "t (s)"},
                {"label": "‖acc‖", "stroke": "#555555"},
                {"label": "steps", "stroke": "#1f77b4", "width": 0, "points": {"show": True, "size": 7}},
                {"label": "now", "stroke": "#d62728", "width": 0, "points": {"show": True, "size": 12}},
            ),
            scales={"x": {"time": False}, "y": {"auto": False, "range": list(acc_range)}},
        )
        _set_options(
            self.mag_plot,
            series=(
                {"label": "t (s)"},
                {"label": "x", "stroke": "#1f77b4"},
                {"label": "y", "stroke": "#2ca02c"},
                {"label": "z", "stroke": "#d62728"},
                {"label": "now", "stroke": "#000000", "width": 0, "points": {"show": True, "size": 12}},
            ),
            scales={"x": {"time": False}, "y": {"auto": False, "range": list(mag_range)}},
            title=f"magnetometer (body frame), {w.mag_unit}"
            if w is not None
            else "magnetometer (body frame)",
        )

    def toggle_play(self) -> bool:
        """Start or stop replaying the selected walk; returns whether it now plays."""
        with self.lock:
            self.playing = not self.playing
            self.play_button.label = "Pause" if self.playing else "Play"
            if self.playing and (self._player is None or not self._player.is_alive()):
                e = self.entry()
                if e is not None and e.walk is not None and self.time_s >= e.walk.duration_s - 1e-6:
                    self.set_time(0.0)
                self._player = threading.Thread(target=self._play_loop, name="viewer-player", daemon=True)
                self._player.start()
            return self.playing

    def _play_loop(self) -> None:
        last = time.monotonic()
        while self.playing and not self._stop.is_set():
            time.sleep(PLAY_TICK_S)
            now = time.monotonic()
            speed = float(str(self.speed_dropdown.value).rstrip("x"))
            e = self.entry()
            if e is None or e.walk is None:
                break
            self.set_time(self.time_s + speed * (now - last))
            last = now
            if self.time_s >= e.walk.duration_s:
                break
        with self.lock:
            self.playing = False
            self.play_button.label = "Play"

    def close(self) -> None:
        self._stop.set()
        self.playing = False


def _selection_caption(seg: SegmentResult, gamma4: float) -> str:
    """The selected segment's one-line caption in the 3-D view: where, g vs γ4, the verdict."""
    g = "—" if seg.g is None else f"{seg.g:.2f}"
    if seg.located and seg.g is None:  # tracking placed it by continuity, with no magnetic fit
        return f"▶ {seg.index}: cells {seg.start_cell}→{seg.end_cell} · placed by continuity (no fit)"
    if seg.located:
        return f"▶ {seg.index}: cells {seg.start_cell}→{seg.end_cell} · g {g} vs γ4 {gamma4:g} → accepted"
    why = f": {seg.rejected_because}" if seg.rejected_because else ""
    return f"▶ {seg.index}: ? · g {g} vs γ4 {gamma4:g} → rejected{why}"


def settings_summary(settings: LocalizerSettings) -> str:
    d = dataclasses.asdict(settings)
    keys = ("cell_length_m", "alpha_min", "alpha_max", "gamma1", "gamma2", "gamma4", "track")
    return ", ".join(f"{k}={d[k]}" for k in keys)
