"""A walk on a floor in 3-D: its located segments on their corridors, its reconstructed route through the
turns, the true path (simulated walks), the walker at the timeline's time, and the selected segment
(highlight, caption, fit).

Each is one scene node whatever the walk's length: the segments one line-segments node (blue = walked
towards increasing cells, orange = the other way; each keeps to the right-hand side of its corridor as
walked), their clickable bars one batched mesh, the route one line-segments node and its turns one
point cloud.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from sessions.floor import rotation_z

from . import floor_model, layout, model
from .floor_model import LANE_OFFSET_M
from .segments import LEFT_RGB, RIGHT_RGB
from .selection import HIGHLIGHT_RGB, fit_arrows, selection_caption
from .shapes import ARROW_BASE_EM, CORRIDOR_WIDTH_M, WALKER_EM, hidden_segment, unit_box
from .timeline import TRUTH_RGB, WALKER_RGB

if TYPE_CHECKING:
    import viser

    from localizer.results import SegmentResult
    from sessions import Floor

    from .model import WalkEntry

ROUTE_RGB = (110, 40, 150)
"""The reconstructed route (purple) and its turns; the true path (green) is drawn wider below it, so
that where the two agree the route is a purple line with green edges."""
SEGMENT_Z_M = 0.04
ROUTE_Z_M = 0.08
TRUTH_Z_M = 0.02
PICK_WIDTH_M = 0.45 * CORRIDOR_WIDTH_M
"""The clickable bar over a segment's line: as wide as its half of the corridor."""
PICK_OPACITY = 0.35


def _pieces(pts: np.ndarray, z: float) -> np.ndarray:
    """Line pieces (K - 1, 2, 3) joining the points (K, 2) at height ``z``."""
    p3 = np.column_stack([pts, np.full(len(pts), z)])
    return np.stack([p3[:-1], p3[1:]], axis=1)


class RouteLayer:
    """The shown walk over the floor; a click on a segment's bar calls ``on_pick(segment index)``."""

    def __init__(
        self,
        server: viser.ViserServer,
        floor: Floor,
        em_m: float,
        arrow_m_per_au: float,
        on_pick: Callable[[int], object] | None = None,
    ) -> None:
        scene = server.scene
        self._scene = scene
        self.floor = floor
        self.em_m = em_m
        self.arrow_m_per_au = arrow_m_per_au
        self._on_pick = on_pick
        self.path: floor_model.RoutePath | None = None
        """The shown walk's route on the plan (None: no walk, or nothing located)."""
        self.segment_pieces: dict[int, np.ndarray] = {}
        """Segment index → its line pieces (K, 2, 3) in the scene."""
        self._pick_segments: list[int] = []
        self.pick_node: viser.BatchedMeshHandle | None = None
        self.segments: viser.LineSegmentsHandle = scene.add_line_segments(
            "/route/segments",
            hidden_segment(),
            RIGHT_RGB,
            thickness=6.0,
            thickness_units="screen",
            visible=False,
        )
        self.route: viser.LineSegmentsHandle = scene.add_line_segments(
            "/route/path", hidden_segment(), ROUTE_RGB, thickness=3.0, thickness_units="screen", visible=False
        )
        self.turns: viser.PointCloudHandle = scene.add_point_cloud(
            "/route/turns",
            np.zeros((1, 3)),
            ROUTE_RGB,
            point_size=0.45 * CORRIDOR_WIDTH_M,
            point_shape="diamond",
            visible=False,
        )
        self.truth_path: viser.LineSegmentsHandle = scene.add_line_segments(
            "/route/truth",
            hidden_segment(),
            TRUTH_RGB,
            thickness=7.0,
            thickness_units="screen",
            visible=False,
        )
        r = WALKER_EM * em_m
        self.radius_m = r
        self.estimate: viser.IcosphereHandle = scene.add_icosphere(
            "/walker/estimate", radius=r, color=WALKER_RGB, visible=False
        )
        self.truth: viser.IcosphereHandle = scene.add_icosphere(
            "/walker/truth", radius=0.75 * r, color=TRUTH_RGB, visible=False
        )
        self.selected: viser.LineSegmentsHandle = scene.add_line_segments(
            "/route/selected",
            hidden_segment(),
            HIGHLIGHT_RGB,
            thickness=12.0,
            thickness_units="screen",
            visible=False,
        )
        self.caption: viser.LabelHandle = scene.add_label(
            "/route/caption",
            "",
            anchor="center-center",
            font_size_mode="scene",
            font_scene_height=em_m,
            visible=False,
        )
        self.fit_measured, self.fit_matched = fit_arrows(scene, "/route", em_m)
        self._extent = np.zeros((0, 3))
        lines = np.concatenate([c.polyline_xy for c in floor.corridors])
        self._middle = 0.5 * (lines.min(axis=0) + lines.max(axis=0))

    # ------------------------------------------------------------------------------------------ a walk

    def draw(self, entry: WalkEntry | None) -> None:
        """Walk ``entry``'s located segments, route and true path (nothing when it has none)."""
        loc = entry.loc if entry is not None else None
        self.segment_pieces = {}
        pieces, colors, extent = [], [], []
        if loc is not None:
            by_index = {s.index: s for s in loc.segments}
            for index, pts in floor_model.segment_paths(self.floor, loc):
                p = _pieces(floor_model.offset_path(pts, LANE_OFFSET_M), SEGMENT_Z_M)
                self.segment_pieces[index] = p
                rgb = RIGHT_RGB if by_index[index].direction == "right" else LEFT_RGB
                pieces.append(p)
                colors.append(np.full((len(p), 2, 3), rgb, dtype=np.uint8))
        if pieces:
            self.segments.points = np.concatenate(pieces)
            self.segments.colors = np.concatenate(colors)
            extent.append(self.segments.points.reshape(-1, 3))
        self.segments.visible = bool(pieces)
        self.path = floor_model.route_path(self.floor, floor_model.route_of(loc)) if loc is not None else None
        if self.path is not None and len(self.path.xy) > 1:
            self.route.points = _pieces(self.path.xy, ROUTE_Z_M)
            self.route.visible = True
        else:
            self.route.visible = False
        turns = self.path.turns if self.path is not None else np.zeros((0, 2))
        if len(turns):
            self.turns.points = np.column_stack([turns, np.full(len(turns), ROUTE_Z_M)]).astype(np.float32)
        self.turns.visible = bool(len(turns))
        walk = entry.walk if entry is not None else None
        truth = None
        if walk is not None and walk.truth is not None and walk.truth.time_s is not None:
            truth = floor_model.true_xy(walk, np.asarray(walk.truth.time_s))
        if truth is not None and len(truth) > 1:
            self.truth_path.points = _pieces(truth, TRUTH_Z_M)
            self.truth_path.visible = True
            extent.append(self.truth_path.points.reshape(-1, 3))
        else:
            self.truth_path.visible = False
        self._extent = np.concatenate(extent) if extent else np.zeros((0, 3))

    def draw_pick_bars(self) -> None:
        """One batched mesh of flat bars over the segments' lines, one instance per line piece; a click
        selects the piece's segment (made outside ``server.atomic()``, as the corridor view's bars)."""
        if self.pick_node is not None:
            self.pick_node.remove()
            self.pick_node = None
        owners = [i for i, p in self.segment_pieces.items() for _ in range(len(p))]
        if not owners:
            self._pick_segments = []
            return
        p = np.concatenate(list(self.segment_pieces.values()))
        a, b = p[:, 0], p[:, 1]
        d = b - a
        heading = np.arctan2(d[:, 1], d[:, 0])
        length = np.maximum(np.linalg.norm(d[:, :2], axis=1), 1e-3)
        vertices, faces = unit_box()
        rgb = self.segments.colors[:, 0] if self.segments.visible else np.zeros((len(p), 3), np.uint8)
        self.pick_node = self._scene.add_batched_meshes_simple(
            "/route/pick",
            vertices,
            faces,
            batched_wxyzs=floor_model.tile_wxyz(heading),
            batched_positions=0.5 * (a + b),
            batched_scales=np.column_stack([length, np.full(len(p), PICK_WIDTH_M), np.full(len(p), 0.1)]),
            batched_colors=np.asarray(rgb, dtype=np.uint8),
            opacity=PICK_OPACITY,
            lod="off",
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        self._pick_segments = owners

        @self.pick_node.on_click
        def _(event: viser.SceneNodePointerEvent[viser.BatchedMeshHandle]) -> None:
            i = event.instance_index
            if self._on_pick is not None and i is not None and 0 <= i < len(self._pick_segments):
                self._on_pick(self._pick_segments[i])

    def pick_segment(self, instance: int) -> int | None:
        """The segment of pick-bar ``instance`` (None: no such bar)."""
        return self._pick_segments[instance] if 0 <= instance < len(self._pick_segments) else None

    # ------------------------------------------------------------------------------------------ walker

    def show_xy(self, estimate_xy: np.ndarray | None, truth_xy: np.ndarray | None) -> None:
        """The walker's ball at ``estimate_xy`` and the truth's at ``truth_xy`` on the plan (None: hidden)."""
        r = self.radius_m
        if estimate_xy is not None:
            self.estimate.position = (float(estimate_xy[0]), float(estimate_xy[1]), r)
        self.estimate.visible = estimate_xy is not None
        if truth_xy is not None:
            self.truth.position = (float(truth_xy[0]), float(truth_xy[1]), 0.75 * r)
        self.truth.visible = truth_xy is not None

    # --------------------------------------------------------------------------------------- selection

    def hide_selection(self) -> None:
        self.selected.visible = self.caption.visible = False
        self.fit_measured.visible = self.fit_matched.visible = False

    def select(self, seg: SegmentResult, gamma4: float) -> None:
        """Highlight segment ``seg`` (its line, a caption beside it, its fit over its corridor)."""
        pieces = self.segment_pieces.get(seg.index)
        if pieces is None or seg.corridor is None or seg.start_m is None or seg.end_m is None:
            self.hide_selection()
            return
        self.selected.points = pieces + np.array([0.0, 0.0, 0.01])
        self.selected.visible = True
        c = self.floor.corridors[seg.corridor]
        mid = 0.5 * (seg.start_m + seg.end_m)
        heading = float(c.heading_at(mid))
        normal = np.array([-np.sin(heading), np.cos(heading)])
        text = f"{c.name} · " + selection_caption(seg, gamma4)
        # beside the segment, on the side of the floor's middle (a corridor on the floor's edge keeps its
        # caption over the floor, inside the first view)
        here = c.xy_at(mid)
        if float(np.dot(self._middle - here, normal)) < 0:
            normal = -normal
        w, _ = layout.label_size_m(text, self.em_m)
        reach = CORRIDOR_WIDTH_M / 2 + self.em_m + 0.5 * (abs(normal[0]) * w + abs(normal[1]) * self.em_m)
        where = here + reach * normal
        self.caption.text = text
        self.caption.position = (float(where[0]), float(where[1]), 0.0)
        self.caption.visible = True
        match = seg.match
        if not seg.located or match is None:
            self.fit_measured.visible = self.fit_matched.visible = False
            return
        y_nav, z_nav = model.fit_overlay_nav(match)  # corridor frame at each point
        s = model.segment_point_positions_m(seg, y_nav.shape[0])
        r = rotation_z(c.heading_at(s))
        y_floor, z_floor = np.einsum("nij,nj->ni", r, y_nav), np.einsum("nij,nj->ni", r, z_nav)
        xy = c.xy_at(s)
        n = np.stack([-np.sin(c.heading_at(s)), np.cos(c.heading_at(s))], axis=1)
        side = 0.3 * self.em_m
        base = np.full(len(s), ARROW_BASE_EM * self.em_m)
        measured = np.column_stack([xy + side * n, base])
        matched = np.column_stack([xy - side * n, base])
        k = self.arrow_m_per_au
        self.fit_measured.points = np.stack([measured, measured + k * y_floor], axis=1)
        ok = np.all(np.isfinite(z_floor), axis=1)
        self.fit_matched.points = np.stack([matched[ok], matched[ok] + k * z_floor[ok]], axis=1)
        self.fit_measured.visible = self.fit_matched.visible = True

    def points(self) -> np.ndarray:
        """The drawn walk's points (its segments' lines and its true path), for the camera's framing."""
        return self._extent

    def node_names(self) -> list[str]:
        handles = (self.segments, self.route, self.turns, self.truth_path, self.selected, self.caption)
        return [h.name for h in handles] + ([self.pick_node.name] if self.pick_node is not None else [])
