"""The walks' rows in 3-D: each segment's line and clickable bar, the walks' names, the labels that fit
(placed by :func:`viewer.layout.layout_rows`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import layout
from .shapes import hidden_segment, unit_box

if TYPE_CHECKING:
    import viser

    from localizer.results import SegmentResult

    from .model import WalkEntry

RIGHT_RGB = (31, 119, 180)
"""Colour of segments walked right (towards increasing cells)."""
LEFT_RGB = (255, 127, 14)
"""Colour of segments walked left."""
UNKNOWN_RGB = (150, 150, 150)
"""Colour of '?' (not located) segments."""
PICK_OPACITY = 0.45


@dataclass(frozen=True)
class PickTarget:
    """One clickable segment bar: instance ``i`` of the pick node is segment ``segment`` of walk ``walk``.

    ``start``/``end`` are the bar's ends in the scene (nav frame, metres).
    """

    walk: int
    segment: int
    start: tuple[float, float, float]
    end: tuple[float, float, float]


def walk_specs(walks: Sequence[WalkEntry], length_m: float) -> list[layout.WalkSpec]:
    """What the rows' layout needs of each walk: its name, and each segment's bar and label texts (a '?'
    segment's bar runs at x = t / duration · corridor length)."""
    specs = []
    for e in walks:
        segments = []
        if e.loc is not None and e.walk is not None:
            duration = max(e.walk.duration_s, 1e-9)
            for s in e.loc.segments:
                if s.located and s.start_m is not None and s.end_m is not None:
                    text = f"{s.index}: {s.distance_m:.1f} m g {s.g:.2f}" if s.g is not None else str(s.index)
                    segments.append(
                        layout.SegmentSpec(
                            s.index, True, float(s.start_m), float(s.end_m), text, str(s.index)
                        )
                    )
                else:
                    x0, x1 = s.t_start_s / duration * length_m, s.t_end_s / duration * length_m
                    segments.append(layout.SegmentSpec(s.index, False, x0, x1, f"{s.index}: ?", str(s.index)))
        specs.append(layout.WalkSpec(e.name + (" (error)" if e.error else ""), segments))
    return specs


class SegmentsLayer:
    """Every walk's band of rows on :attr:`plane`; a click on a segment's bar calls ``on_pick(instance)``
    (the index into :attr:`pick_targets`, None when the browser reports none)."""

    def __init__(
        self,
        server: viser.ViserServer,
        plane: layout.RowsPlane,
        em_m: float,
        length_m: float,
        on_pick: Callable[[int | None], object],
    ) -> None:
        self._scene = server.scene
        self.plane = plane
        self.em_m = em_m
        self.length_m = length_m
        self._on_pick = on_pick
        self.lines: viser.LineSegmentsHandle = self._scene.add_line_segments(
            "/segments/located", hidden_segment(), RIGHT_RGB, thickness=6.0, thickness_units="screen"
        )
        self.unknown_lines: viser.LineSegmentsHandle = self._scene.add_line_segments(
            "/segments/unknown", hidden_segment(), UNKNOWN_RGB, thickness=6.0, thickness_units="screen"
        )
        self.rows = layout.RowsLayout(length_m=length_m, em_m=em_m)
        """Where the bands, bars and labels are (the layout plane of :mod:`viewer.layout`)."""
        self.row_labels: list[viser.LabelHandle] = []
        """The walks' names, one per band."""
        self.segment_labels: list[viser.LabelHandle] = []
        self.pick_targets: list[PickTarget] = []
        self._pick_rgb: list[tuple[int, int, int]] = []
        self.pick_node: viser.BatchedMeshHandle | None = None

    def _add_label(self, name: str, label: layout.Label) -> viser.LabelHandle:
        return self._scene.add_label(
            name,
            label.text,
            position=self.plane.to_scene(label.x, label.u),
            anchor=label.anchor,
            font_size_mode="scene",
            font_scene_height=label.em_m,
        )

    def draw(self, walks: Sequence[WalkEntry]) -> None:
        """The walks' rows: lines and the labels that fit, and where the clickable bars go (drawn by
        :meth:`draw_pick_bars`)."""
        for h in self.segment_labels + self.row_labels:
            h.remove()
        self.rows = layout.layout_rows(walk_specs(walks, self.length_m), self.length_m, self.em_m)
        self.row_labels = [self._add_label(f"/segments/rows/{b.walk}", b.name) for b in self.rows.bands]
        self.segment_labels = [
            self._add_label(f"/segments/labels/{p.walk}_{p.index}", p.label)
            for p in self.rows.segments
            if p.label is not None
        ]
        results: dict[tuple[int, int], SegmentResult] = {
            (wi, s.index): s for wi, e in enumerate(walks) if e.loc is not None for s in e.loc.segments
        }
        located: list[tuple[np.ndarray, tuple[int, int, int]]] = []
        unknown: list[np.ndarray] = []
        targets: list[PickTarget] = []
        target_rgb: list[tuple[int, int, int]] = []
        for p in self.rows.segments:
            start, end = self.plane.to_scene(p.x_start, p.u), self.plane.to_scene(p.x_end, p.u)
            pts = np.array([start, end])
            if p.located:
                seg = results.get((p.walk, p.index))
                rgb = RIGHT_RGB if seg is not None and seg.direction == "right" else LEFT_RGB
                located.append((pts, rgb))
            else:
                rgb = UNKNOWN_RGB
                unknown.append(pts)
            targets.append(PickTarget(p.walk, p.index, start, end))
            target_rgb.append(rgb)
        self.pick_targets, self._pick_rgb = targets, target_rgb
        if located:
            self.lines.points = np.stack([p for p, _ in located])
            self.lines.colors = np.stack([np.array([c, c], dtype=np.uint8) for _, c in located]).astype(
                np.uint8
            )
            self.lines.visible = True
        else:
            self.lines.points = hidden_segment()
            self.lines.visible = False
        if unknown:
            self.unknown_lines.points = np.stack(unknown)
            self.unknown_lines.colors = np.full((len(unknown), 2, 3), UNKNOWN_RGB, dtype=np.uint8)
            self.unknown_lines.visible = True
        else:
            self.unknown_lines.points = hidden_segment()
            self.unknown_lines.visible = False

    def draw_pick_bars(self) -> None:
        """One batched-mesh node of thin boxes, one instance per segment of :attr:`pick_targets`, whose
        click selects it (call it outside ``server.atomic()``: made in the same batch as the rest of a
        redraw, viser's client draws the bars without their colours over the lines).

        A single node keeps walks with hundreds of segments light; the browser reports which instance
        was clicked (``instance_index``), which :attr:`pick_targets` maps back to (walk, segment).
        """
        if self.pick_node is not None:
            self.pick_node.remove()
            self.pick_node = None
        targets, rgb = self.pick_targets, self._pick_rgb
        if not targets:
            return
        a = np.array([t.start for t in targets], dtype=np.float64)
        b = np.array([t.end for t in targets], dtype=np.float64)
        bar = layout.BAR_EM * self.em_m  # as thick along y as along z: the rows climb at 45°
        scales = np.stack(
            [np.maximum(np.abs(b[:, 0] - a[:, 0]), bar), np.full(len(a), bar), np.full(len(a), bar)], axis=1
        )
        vertices, faces = unit_box()
        self.pick_node = self._scene.add_batched_meshes_simple(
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

        @self.pick_node.on_click
        def _(event: viser.SceneNodePointerEvent[viser.BatchedMeshHandle]) -> None:
            self._on_pick(event.instance_index)

    def target(self, walk: int, segment: int) -> PickTarget | None:
        """The clickable bar of segment ``segment`` of walk ``walk`` (None if it is not drawn)."""
        for t in self.pick_targets:
            if t.walk == walk and t.segment == segment:
                return t
        return None

    def points(self) -> np.ndarray:
        """The corners (4, 3) of the rows' extent in the scene (bars, labels, a corridor-long header line)."""
        box = self.rows.extent()
        return np.array([self.plane.to_scene(x, u) for x in (box.x0, box.x1) for u in (box.u0, box.u1)])
