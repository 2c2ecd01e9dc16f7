"""The selected segment in 3-D: a box over its cells, its bar in magenta, its caption on its walk's header
line with a leader down to it, and its fit over the corridor (measured points mapped back through Ĉ and ĥ
against the signature points they were matched to)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import layout, model
from .shapes import ARROW_BASE_EM, ARROW_SHAFT_EM, CORRIDOR_WIDTH_M, arrow_points, hidden_segment

if TYPE_CHECKING:
    import viser

    from localizer.results import SegmentResult

    from .segments import SegmentsLayer

HIGHLIGHT_RGB = (214, 0, 200)
"""Magenta: the selected segment's cells and its matched signature points."""
MEASURED_RGB = (214, 39, 40)


def selection_caption(seg: SegmentResult, gamma4: float) -> str:
    """The selected segment's one-line caption in the 3-D view: where, g vs γ4, the verdict."""
    g = "—" if seg.g is None else f"{seg.g:.2f}"
    if seg.located and seg.g is None:  # tracking placed it by continuity, with no magnetic fit
        return f"▶ {seg.index}: cells {seg.start_cell}→{seg.end_cell} · placed by continuity (no fit)"
    if seg.located:
        return f"▶ {seg.index}: cells {seg.start_cell}→{seg.end_cell} · g {g} vs γ4 {gamma4:g} → accepted"
    why = f": {seg.rejected_because}" if seg.rejected_because else ""
    return f"▶ {seg.index}: ? · g {g} vs γ4 {gamma4:g} → rejected{why}"


def fit_arrows(
    scene: viser.SceneApi, prefix: str, em_m: float
) -> tuple[viser.ArrowsHandle, viser.ArrowsHandle]:
    """The selected segment's fit arrows, hidden: the measured field mapped back (``MEASURED_RGB``) and
    the signature it was matched to (``HIGHLIGHT_RGB``), named
    ``prefix/fit_measured`` and ``prefix/fit_matched``."""
    shaft = 0.8 * ARROW_SHAFT_EM * em_m

    def arrows(name: str, rgb: tuple[int, int, int]) -> viser.ArrowsHandle:
        return scene.add_arrows(
            f"{prefix}/{name}",
            hidden_segment(),
            rgb,
            shaft_radius=shaft,
            head_radius=3 * shaft,
            head_length=5 * shaft,
            visible=False,
        )

    return arrows("fit_measured", MEASURED_RGB), arrows("fit_matched", HIGHLIGHT_RGB)


class SelectionLayer:
    """What the scene shows of the selected segment (nothing when none is)."""

    def __init__(self, server: viser.ViserServer, plane: layout.RowsPlane, em_m: float) -> None:
        scene = server.scene
        self.plane = plane
        self.em_m = em_m
        self.box: viser.BoxHandle = scene.add_box(
            "/selection/cells",
            color=HIGHLIGHT_RGB,
            dimensions=(1.0, CORRIDOR_WIDTH_M, 0.12),
            opacity=0.55,
            visible=False,
        )
        self.bar: viser.LineSegmentsHandle = scene.add_line_segments(
            "/selection/line", hidden_segment(), HIGHLIGHT_RGB, thickness=12.0, thickness_units="screen"
        )
        self.bar.visible = False
        self.leader: viser.LineSegmentsHandle = scene.add_line_segments(
            "/selection/leader", hidden_segment(), HIGHLIGHT_RGB, thickness=2.5, thickness_units="screen"
        )
        self.leader.visible = False
        self.label: viser.LabelHandle = scene.add_label(
            "/selection/label",
            "",
            position=plane.to_scene(0.0, 0.0),
            anchor="bottom-center",
            font_size_mode="scene",
            font_scene_height=em_m,
            visible=False,
        )
        self.caption: layout.Label | None = None
        """The caption as placed on its walk's header line (None: nothing selected)."""
        self.fit_measured, self.fit_matched = fit_arrows(scene, "/selection", em_m)

    def hide(self) -> None:
        self.box.visible = self.bar.visible = self.leader.visible = self.label.visible = False
        self.fit_measured.visible = self.fit_matched.visible = False
        self.caption = None

    def draw(
        self, walk: int, seg: SegmentResult, cell_length_m: float, gamma4: float, rows: SegmentsLayer
    ) -> None:
        """Show segment ``seg`` of walk ``walk`` (``rows``: where its bar and its walk's header line are)."""
        if seg.located and seg.start_cell is not None and seg.end_cell is not None:
            G = cell_length_m
            lo, hi = min(seg.start_cell, seg.end_cell), max(seg.start_cell, seg.end_cell)
            self.box.dimensions = ((hi - lo + 1) * G, CORRIDOR_WIDTH_M + 0.2, 0.12)
            self.box.position = (0.5 * (lo - 1 + hi) * G, 0.0, 0.06)
            self.box.visible = True
        else:
            self.box.visible = False
        target = rows.target(walk, seg.index)
        place = rows.rows.place(walk, seg.index)
        caption = rows.rows.caption(walk, seg.index, selection_caption(seg, gamma4))
        if target is not None and place is not None and caption is not None:
            mid = 0.5 * (place.x_start + place.x_end)
            box = caption.box
            own = place.label
            foot = (
                own.box.u1
                if own is not None and own.anchor == "bottom-center"
                else place.u + layout.BAR_EM * self.em_m / 2
            )
            leader = (  # from above the segment's own label (or its bar) up to the caption
                self.plane.to_scene(mid, foot),
                self.plane.to_scene(min(max(mid, box.x0), box.x1), caption.u),
            )
            self.bar.points = np.array([[target.start, target.end]], dtype=np.float64)
            self.leader.points = np.array([leader], dtype=np.float64)
            self.bar.visible = self.leader.visible = True
            self.label.text = caption.text
            self.label.font_scene_height = caption.em_m
            self.label.position = self.plane.to_scene(caption.x, caption.u)
            self.label.visible = True
            self.caption = caption
        else:
            self.bar.visible = self.leader.visible = self.label.visible = False
            self.caption = None
        match = seg.match
        if seg.located and match is not None:
            y_nav, z_nav = model.fit_overlay_nav(match)
            xs = model.segment_point_positions_m(seg, y_nav.shape[0])
            side = 0.3 * self.em_m  # the measured arrows just behind the signature's, the matched in front
            starts = np.stack(
                [xs, np.full_like(xs, side), np.full_like(xs, ARROW_BASE_EM * self.em_m)], axis=1
            )
            self.fit_measured.points = arrow_points(starts, y_nav, self.em_m)
            matched_starts = starts.copy()
            matched_starts[:, 1] = -side
            surveyed = np.all(np.isfinite(z_nav), axis=1)  # a masked window's missing cells drawn as nothing
            self.fit_matched.points = arrow_points(matched_starts[surveyed], z_nav[surveyed], self.em_m)
            self.fit_measured.visible = self.fit_matched.visible = True
        else:
            self.fit_measured.visible = self.fit_matched.visible = False
