"""What the floor view shows, computed without a browser: every corridor's cells on the plan, their
signature arrows, the junctions, the corridors' names where they fit, a walk's segments and route, and
where the walker is at a time.

Nothing here imports viser (:mod:`viewer.floor_layer` and :mod:`viewer.route_layer` draw these arrays).
Positions are metres in the floor frame (x, y on the plan, z up, :mod:`sessions.floor`); a position on a
corridor is ``(corridor index, s)``, ``s`` metres along its polyline from its first vertex.  Fields are in
the localizer's a.u. (:func:`viewer.model.unit_scale`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sessions.floor import polyline_knots

from . import layout, model
from .shapes import ARROW_EM_PER_AU, CORRIDOR_WIDTH_M

LANE_OFFSET_M = -0.25 * CORRIDOR_WIDTH_M
"""A segment's line lies this far left of its direction of travel (negative: on the right), so that the
two directions of a corridor keep to their own sides."""

if TYPE_CHECKING:
    from localizer.results import Localization, RouteLeg, SegmentResult
    from sessions import Corridor, Floor, Walk

ARROW_MAX_CELLS = 3.0
"""A typical arrow (the median field) is at most this many cells long on the plan, so that arrows of
neighbouring corridors stay apart however large the floor (the text's em grows with the floor)."""
NAME_GAP_EM = 0.3
"""Space between a corridor's name and what it must not touch, em."""


@dataclass(frozen=True)
class FloorCells:
    """Every surveyed-or-not cell of every corridor, in one set of arrays (corridor by corridor).

    Attributes
    ----------
    corridor : ndarray of int, shape (N,)
        0-based corridor of each cell.
    cell : ndarray of int, shape (N,)
        1-based cell number along its corridor.
    s_m : ndarray, shape (N,)
        The cell centre, metres along its corridor.
    xy : ndarray, shape (N, 2)
        The cell centre on the plan, floor frame (``floor.xy(corridor, s_m)``).
    heading_rad : ndarray, shape (N,)
        The corridor's heading at the centre (from +x towards +y).
    z_au : ndarray, shape (N, 3)
        z_sig,m in the floor frame, a.u. (NaN rows: cells never surveyed).
    """

    corridor: np.ndarray
    cell: np.ndarray
    s_m: np.ndarray
    xy: np.ndarray
    heading_rad: np.ndarray
    z_au: np.ndarray

    @property
    def n(self) -> int:
        return int(self.corridor.shape[0])


def floor_cells(floor: Floor) -> FloorCells:
    """The cells of every corridor of ``floor`` (see :class:`FloorCells`)."""
    G = floor.cell_length_m
    scale = model.unit_scale(floor.unit)
    parts = []
    for i, c in enumerate(floor.corridors):
        s = c.cell_centres_s(G)
        parts.append(
            (
                np.full(c.n_cells, i),
                np.arange(1, c.n_cells + 1),
                s,
                c.xy_at(s),
                c.heading_at(s),
                c.signature_floor / scale,
            )
        )
    cols = list(zip(*parts, strict=True))
    return FloorCells(*(np.concatenate(col) for col in cols))


def extent_m(floor: Floor) -> float:
    """The floor's larger side on the plan (metres): what its text height is in proportion to."""
    xy = np.concatenate([c.polyline_xy for c in floor.corridors])
    return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), floor.cell_length_m))


def em_for_floor(floor: Floor) -> float:
    """The floor view's text height (metres): as for a corridor of the floor's larger side."""
    return layout.em_for_length(extent_m(floor))


def arrow_m_per_au(z_au: np.ndarray, em_m: float, cell_length_m: float) -> float:
    """Arrow length per a.u. on the floor: the corridor view's (``ARROW_EM_PER_AU`` em), shortened so that
    the median field is at most ``ARROW_MAX_CELLS`` cells long."""
    norms = np.linalg.norm(z_au, axis=1)
    norms = norms[np.isfinite(norms) & (norms > 0)]
    per_au = ARROW_EM_PER_AU * em_m
    if norms.size:
        per_au = min(per_au, ARROW_MAX_CELLS * cell_length_m / float(np.median(norms)))
    return per_au


def tile_wxyz(heading_rad: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4), w x y z, turning +x to each heading about +z (the segments' pick bars)."""
    h = np.asarray(heading_rad, dtype=np.float64) / 2
    return np.stack([np.cos(h), np.zeros_like(h), np.zeros_like(h), np.sin(h)], axis=1)


def tile_mesh(xy: np.ndarray, heading_rad: np.ndarray, length_m: float, width_m: float, z_m: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """One mesh of flat tiles: a ``length_m`` × ``width_m`` rectangle centred at each of ``xy`` (N, 2),
    its length along ``heading_rad`` (N,), at height ``z_m``.

    Returns vertices (4 N, 3) float32 (tile k's are 4k … 4k + 3) and triangles (2 N, 3) uint32.  One
    plain mesh draws far faster than as many instances of a batched one (measured in Chromium's software
    renderer: 10 000 tiles at 22 frames/s against 1.5–2.6), hence meshes, not instances, on a floor."""
    h = np.asarray(heading_rad, dtype=np.float64)
    along = np.column_stack([np.cos(h), np.sin(h)]) * (length_m / 2)
    across = np.column_stack([-np.sin(h), np.cos(h)]) * (width_m / 2)
    corners = [xy - along - across, xy + along - across, xy + along + across, xy - along + across]
    v2 = np.stack(corners, axis=1).reshape(-1, 2)
    vertices = np.column_stack([v2, np.full(len(v2), z_m)]).astype(np.float32)
    base = (np.arange(len(xy)) * 4)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]]).astype(np.uint32)
    return vertices, faces


def arrow_mesh(segments: np.ndarray, shaft_m: float, head_m: float, head_length_m: float
               ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """One mesh of arrows (N, 2, 3) from start to tip, each drawn as two flat arrows crossed at right
    angles along it (a shaft ``shaft_m`` wide, a head ``head_m`` wide and at most ``head_length_m`` long
    — half the arrow when shorter): visible from any side, 6 triangles an arrow.

    Returns vertices (14 N, 3) float32 and triangles (6 N, 3) uint32."""
    a, b = segments[:, 0].astype(np.float64), segments[:, 1].astype(np.float64)
    d = b - a
    length = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    u = d / length
    helper = np.where(np.abs(u[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    p1 = np.cross(u, helper)
    p1 /= np.linalg.norm(p1, axis=1, keepdims=True)
    p2 = np.cross(u, p1)
    head = np.minimum(head_length_m, 0.5 * length)
    neck = b - head * u
    verts = []
    for p in (p1, p2):
        s, hw = 0.5 * shaft_m * p, 0.5 * head_m * p
        verts += [a - s, a + s, neck + s, neck - s, neck - hw, neck + hw, b]
    vertices = np.stack(verts, axis=1).reshape(-1, 3).astype(np.float32)
    base = (np.arange(len(a)) * 14)[:, None]
    tri = []
    for o in (0, 7):
        tri += [base + [o, o + 1, o + 2], base + [o, o + 2, o + 3], base + [o + 4, o + 5, o + 6]]
    return vertices, np.concatenate(tri).astype(np.uint32)


def cell_hit(cells: FloorCells, origin: np.ndarray, direction: np.ndarray, half_width_m: float,
             cell_length_m: float) -> int | None:  # fmt: skip
    """The cell (index into ``cells``) whose tile a ray from ``origin`` along ``direction`` (a click)
    meets on the floor (z = 0), or None."""
    o, d = np.asarray(origin, dtype=np.float64), np.asarray(direction, dtype=np.float64)
    if abs(d[2]) < 1e-12 or -o[2] / d[2] < 0:
        return None
    hit = (o + (-o[2] / d[2]) * d)[:2]
    rel = hit - cells.xy
    h = cells.heading_rad
    along = rel[:, 0] * np.cos(h) + rel[:, 1] * np.sin(h)
    across = -rel[:, 0] * np.sin(h) + rel[:, 1] * np.cos(h)
    inside = (np.abs(along) <= cell_length_m / 2) & (np.abs(across) <= half_width_m)
    if not inside.any():
        return None
    candidates = np.flatnonzero(inside)
    return int(candidates[np.argmin(np.hypot(along, across)[candidates])])


def cell_flags(floor: Floor) -> list[list[model.CellFlag]]:
    """Each corridor's suspicious cells (:func:`viewer.model.cell_flags` of its survey)."""
    return [model.cell_flags(floor.survey(i)) for i in range(len(floor.corridors))]


def junction_points(floor: Floor) -> np.ndarray:
    """Junctions (J, 2) on the plan."""
    return np.array([j.xy for j in floor.junctions], dtype=np.float64).reshape(-1, 2)


# ------------------------------------------------------------------------------------------ names


@dataclass(frozen=True)
class NameLabel:
    """A corridor's name: centred at ``xy`` on the plan, its box ``box`` (x0, x1, y0, y1) in the top view."""

    corridor: int
    text: str
    xy: tuple[float, float]
    box: tuple[float, float, float, float]


def _box_hits_points(box: tuple[float, float, float, float], pts: np.ndarray, pad: float) -> bool:
    x0, x1, y0, y1 = box
    inside = (pts[:, 0] > x0 - pad) & (pts[:, 0] < x1 + pad) & (pts[:, 1] > y0 - pad) & (pts[:, 1] < y1 + pad)
    return bool(inside.any())


def name_labels(floor: Floor, em_m: float, clear_m: float) -> list[NameLabel]:
    """The corridors' names that fit, longest corridor first.

    A name is a billboard ``em_m`` high beside the middle of its corridor, ``clear_m`` (the corridor's
    half-width and its arrows' reach) off its centre line, on whichever side is free.  It fits when, in the
    top view, its box touches no corridor (any corridor's line, sampled every half cell, kept
    ``clear_m`` off), no junction and no name placed before it; a name that fits nowhere is left out.
    """
    step = 0.5 * floor.cell_length_m
    lines = []
    for c in floor.corridors:
        knots = polyline_knots(c.polyline_xy)
        s = np.concatenate([np.arange(0.0, knots[-1], step), knots])
        lines.append(c.xy_at(np.sort(s)))
    line_pts = np.concatenate(lines)
    junctions = junction_points(floor)
    gap = NAME_GAP_EM * em_m
    placed: list[NameLabel] = []
    order = sorted(range(len(floor.corridors)), key=lambda i: -floor.corridors[i].line_length_m)
    for i in order:
        c = floor.corridors[i]
        w, h = layout.label_size_m(c.name, em_m)
        for p in _name_candidates(c, w, h, clear_m + gap):
            box = (p[0] - w / 2, p[0] + w / 2, p[1] - h / 2, p[1] + h / 2)
            if _box_hits_points(box, line_pts, clear_m) or _box_hits_points(box, junctions, clear_m):
                continue
            if any(_boxes_overlap(box, q.box, gap) for q in placed):
                continue
            placed.append(NameLabel(i, c.name, (float(p[0]), float(p[1])), box))
            break
    return sorted(placed, key=lambda n: n.corridor)


def _name_candidates(c: Corridor, w: float, h: float, clear_m: float) -> list[np.ndarray]:
    """Where a name (box ``w`` × ``h``) may stand, best first: beside the corridor's middle (either side,
    then a quarter of the way either way), then just past its first vertex (cell 1's end), then past
    its last."""

    def off(direction: np.ndarray) -> float:  # box centre to line, for the box to clear it by clear_m
        return clear_m + 0.5 * (abs(direction[0]) * w + abs(direction[1]) * h)

    out = []
    L = c.line_length_m
    for along in (0.5, 0.25, 0.75):
        heading = float(c.heading_at(along * L))
        normal = np.array([-math.sin(heading), math.cos(heading)])
        for side in (1.0, -1.0):
            out.append(c.xy_at(along * L) + side * off(normal) * normal)
    for s, sign in ((0.0, -1.0), (L, 1.0)):
        heading = float(c.heading_at(min(max(s, 1e-9), L - 1e-9)))
        along_dir = sign * np.array([math.cos(heading), math.sin(heading)])
        out.append(c.xy_at(s) + off(along_dir) * along_dir)
    return out


def _boxes_overlap(a: tuple[float, ...], b: tuple[float, ...], gap: float) -> bool:
    return a[0] < b[1] + gap and b[0] < a[1] + gap and a[2] < b[3] + gap and b[2] < a[3] + gap


# ------------------------------------------------------------------------------------------ paths


def corridor_path(floor: Floor, corridor: int, s0: float, s1: float) -> np.ndarray:
    """Points (K >= 2, 2) along ``corridor`` from ``s0`` to ``s1`` metres (either way), through its bends."""
    c = floor.corridors[corridor]
    knots = polyline_knots(c.polyline_xy)
    lo, hi = sorted((float(s0), float(s1)))
    inner = knots[(knots > lo) & (knots < hi)]
    s = np.concatenate([[lo], inner, [hi]])
    if s0 > s1:
        s = s[::-1]
    return c.xy_at(s)


def _path_length(pts: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def route_of(loc: Localization) -> tuple[RouteLeg, ...]:
    """The walk's route: ``loc.route``, or (a result without one) one leg per run of located segments on
    one corridor in one direction, in time order (a leg's ``segments`` are 0-based places in
    ``loc.segments``, as :class:`~localizer.results.RouteLeg` says)."""
    from localizer.results import RouteLeg

    if loc.route:
        return tuple(loc.route)
    legs: list[RouteLeg] = []
    for i, s in enumerate(loc.segments):
        if not s.located or s.corridor is None or s.start_m is None or s.end_m is None or s.direction is None:
            continue
        last = legs[-1] if legs else None
        if last is not None and last.corridor == s.corridor and last.direction == s.direction:
            legs[-1] = RouteLeg(
                last.corridor,
                last.name,
                last.direction,
                last.from_m,
                float(s.end_m),
                (*last.segments, i),
            )
        else:
            name = s.corridor_name or (loc.floor.corridors[s.corridor].name if loc.floor is not None else "")
            legs.append(RouteLeg(s.corridor, name, s.direction, float(s.start_m), float(s.end_m), (i,)))
    return tuple(legs)


def _turn_point(floor: Floor, a: int, b: int, end_a: np.ndarray, start_b: np.ndarray) -> np.ndarray | None:
    """The junction of corridors ``a`` and ``b`` nearest the two legs' ends, or None (none joins them)."""
    best, best_d = None, math.inf
    for j in floor.junctions:
        if j.at(a) is not None and j.at(b) is not None:
            p = np.asarray(j.xy, dtype=np.float64)
            d = float(np.linalg.norm(p - end_a) + np.linalg.norm(p - start_b))
            if d < best_d:
                best, best_d = p, d
    return best


@dataclass(frozen=True)
class RoutePath:
    """A walk's route on the plan: the polyline ``xy`` (P, 2) with its arc length ``arc_m`` (P,), and
    where each leg starts on it (``leg_arc_m``, one per leg); ``turns`` (T, 2) are the junctions it turns
    at (between two legs on different corridors)."""

    legs: tuple[RouteLeg, ...]
    xy: np.ndarray
    arc_m: np.ndarray
    leg_arc_m: np.ndarray
    turns: np.ndarray

    def at(self, arc_m: np.ndarray) -> np.ndarray:
        """Points (…, 2) at arc lengths ``arc_m`` along the route (clamped to its ends)."""
        a = np.asarray(arc_m, dtype=np.float64)
        return np.stack(
            [np.interp(a, self.arc_m, self.xy[:, 0]), np.interp(a, self.arc_m, self.xy[:, 1])], -1
        )

    def place_at(self, arc_m: float) -> tuple[int, float]:
        """(leg, metres along its corridor) at arc length ``arc_m`` of the route: the last leg started by
        then, at most at its end (between two legs, on the way to the next one's corridor, the first
        leg's end)."""
        k = int(np.clip(np.searchsorted(self.leg_arc_m, arc_m, side="right") - 1, 0, len(self.legs) - 1))
        leg = self.legs[k]
        run = min(max(float(arc_m) - float(self.leg_arc_m[k]), 0.0), abs(leg.to_m - leg.from_m))
        return k, leg.from_m + math.copysign(run, leg.to_m - leg.from_m)

    def arc_of(self, leg: int, s_m: float) -> float:
        """The route's arc length at ``s_m`` metres along leg ``leg``'s corridor."""
        return float(self.leg_arc_m[leg] + abs(float(s_m) - self.legs[leg].from_m))


def route_path(floor: Floor, legs: tuple[RouteLeg, ...]) -> RoutePath | None:
    """The polyline of ``legs``: each along its corridor, joined from one to the next through the junction
    of their corridors when there is one (else straight).  None when there are no legs."""
    if not legs:
        return None
    pieces: list[np.ndarray] = []
    turns: list[np.ndarray] = []
    starts: list[float] = []
    total = 0.0
    previous_end: np.ndarray | None = None
    for k, leg in enumerate(legs):
        pts = corridor_path(floor, leg.corridor, leg.from_m, leg.to_m)
        if previous_end is not None:
            link = [previous_end]
            if legs[k - 1].corridor != leg.corridor:
                turn = _turn_point(floor, legs[k - 1].corridor, leg.corridor, previous_end, pts[0])
                if turn is not None:
                    link.append(turn)
                    turns.append(turn)
            link.append(pts[0])
            total += _path_length(np.array(link))
            pieces.append(np.array(link[1:]))
        starts.append(total)
        pieces.append(pts if previous_end is None else pts[1:])
        total += _path_length(pts)
        previous_end = pts[-1]
    xy = np.concatenate([p for p in pieces if len(p)])
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])  # interp needs increasing arc lengths
    xy = xy[keep]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    return RoutePath(legs, xy, arc, np.array(starts), np.array(turns, dtype=np.float64).reshape(-1, 2))


def route_arc_m(loc: Localization, path: RoutePath, times_s: np.ndarray) -> np.ndarray:
    """How far along the route (metres of :attr:`RoutePath.arc_m`) the walker was at ``times_s`` (T,):
    moving inside a located segment of the route in proportion to its steps' lengths, between fixes in
    time, so through the turns (:func:`viewer.model.position_knots`); NaN when nothing is located."""
    leg_of = {loc.segments[i].index: k for k, leg in enumerate(path.legs) for i in leg.segments}

    def place(seg: SegmentResult) -> tuple[float, float] | None:
        k = leg_of.get(seg.index)
        if k is None or seg.start_m is None or seg.end_m is None:
            return None
        return path.arc_of(k, seg.start_m), path.arc_of(k, seg.end_m)

    knots_t, knots_a = model.position_knots(loc, place)
    times_s = np.asarray(times_s, dtype=np.float64)
    if not knots_t:
        return np.full(times_s.shape, np.nan)
    # a corridor inferred before the first fix or after the last one (route_of's end legs): the walker
    # moves along it from the walk's start, or on to the walk's end
    first, last = path.legs[0], path.legs[-1]
    if first.inferred and not first.segments and loc.segments and loc.segments[0].t_start_s < knots_t[0]:
        knots_t.insert(0, float(loc.segments[0].t_start_s))
        knots_a.insert(0, 0.0)
    if last.inferred and not last.segments and loc.segments and loc.segments[-1].t_end_s > knots_t[-1]:
        knots_t.append(float(loc.segments[-1].t_end_s))
        knots_a.append(float(path.arc_m[-1]))
    return np.interp(times_s, np.array(knots_t), np.array(knots_a))


def segment_paths(floor: Floor, loc: Localization) -> list[tuple[int, np.ndarray]]:
    """(segment index, its points (K, 2) on the plan) for every located segment with a corridor."""
    out = []
    for s in loc.segments:
        if s.located and s.corridor is not None and s.start_m is not None and s.end_m is not None:
            out.append((s.index, corridor_path(floor, s.corridor, s.start_m, s.end_m)))
    return out


def offset_path(pts: np.ndarray, offset_m: float) -> np.ndarray:
    """``pts`` (K, 2) moved ``offset_m`` to the left of its direction of travel (per piece)."""
    d = np.diff(pts, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    normal = np.concatenate([n[:1], 0.5 * (n[:-1] + n[1:]), n[-1:]]) if len(n) > 1 else np.vstack([n, n])
    return pts + offset_m * normal


def true_xy(walk: Walk, times_s: np.ndarray) -> np.ndarray | None:
    """The walker's true position on the plan at ``times_s`` (T, 2) (a floor walk's truth), else None."""
    truth = walk.truth
    if truth is None or truth.time_s is None or truth.floor_xy is None:
        return None
    xy = np.asarray(truth.floor_xy, dtype=np.float64)
    t = np.asarray(truth.time_s, dtype=np.float64)
    if xy.shape != (t.size, 2) or not np.all(np.isfinite(xy)):
        return None
    times_s = np.asarray(times_s, dtype=np.float64)
    return np.stack([np.interp(times_s, t, xy[:, 0]), np.interp(times_s, t, xy[:, 1])], axis=-1)
