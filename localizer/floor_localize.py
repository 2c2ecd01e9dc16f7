"""Localizing a walk on a floor: corridors joined at junctions (magloc's extension of the paper, which
matches one corridor).

Every corridor's signature is rotated into its own corridor frame (:meth:`sessions.floor.Floor.survey`)
and the corridors are laid back to back on one line (:func:`localizer.search.floor_signature`), so that
each segment is searched on every corridor, in both directions, in one batch — no window runs across a
corridor's end.  Ĉ for walking right is the same on every corridor (the sensor's mount relative to the
walking direction), so the estimator's state carries over from one corridor to the next; the direction
test (19)–(20) is made per corridor with its own mean signature
(:func:`localizer.placement.floor_directions`).
Tracking measures its prior through junctions (:meth:`localizer.search.FloorGraph.distance_m`): after
a turn, the next segment's start is expected at the junction, on any corridor leaving it.

The result's positions are per corridor (``SegmentResult.corridor``, ``start_m`` along it), and the walk's
route is the sequence of (corridor, direction, from–to) legs of its located segments.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from sessions.floor import Floor
from sessions.model import Walk

from .errors import LocalizerError
from .estimator import run_walk
from .hard_iron import survey_field_shape
from .placement import floor_position
from .results import Localization, RouteLeg, SegmentResult
from .search import Direction, LinkPaths, Signature, floor_signature
from .segments import Cut
from .settings import LocalizerSettings
from .units import field_scale

__all__ = ["floor_links", "localize_floor", "route_of"]

VIA_TOLERANCE_M = 5.0
VIA_TOLERANCE = 0.15
"""A corridor no segment was located on is put into the route only where the walk between the legs
around it matches the path over it within the larger of 5 m and 15 % (the distance walked comes from
α̂, a few per cent off, and the unlocated segments' ends are unknown).  Chosen on the simulated floors
of ``magloc experiment floor``."""


def floor_links(floor: Floor) -> tuple[tuple[tuple[float, int, float], ...], ...]:
    """For each corridor, its junctions as (metres along it, other corridor, metres along the other)."""
    links: list[list[tuple[float, int, float]]] = [[] for _ in floor.corridors]
    for j in floor.junctions:
        for c, s in j.members:
            for c2, s2 in j.members:
                if c2 != c:
                    links[c].append((float(s), int(c2), float(s2)))
    return tuple(tuple(sorted(x)) for x in links)


def floor_heading(floor: Floor) -> Callable[[int, np.ndarray], np.ndarray]:
    """(corridor, metres along it) → the corridor's heading on the plan there (rad)."""

    def heading(c: int, s: np.ndarray) -> np.ndarray:
        return np.asarray(floor.corridors[c].heading_at(s), dtype=np.float64)

    return heading


def localize_floor(
    floor: Floor,
    walk: Walk,
    settings: LocalizerSettings | None = None,
    *,
    survey_name: str = "",
    walk_name: str = "",
) -> Localization:
    """Section 5 over a walk on a floor: each segment searched on every corridor in both directions;
    returns positions per corridor and the walk's route."""
    s = (settings or LocalizerSettings.belt()).validate()
    G = floor.cell_length_m
    if s.matching.cell_length_m is not None and not np.isclose(s.matching.cell_length_m, G):
        raise LocalizerError(
            f"a floor is matched at its own cell length ({G:g} m); "
            f"--cell-length {s.matching.cell_length_m:g} "
            "is for single-corridor surveys"
        )
    surveys = [floor.survey(i) for i in range(len(floor.corridors))]
    survey_scale, scale = field_scale(surveys[0], walk)
    z_by = [sv.signature_nav / survey_scale for sv in surveys]
    if all(np.all(~np.isfinite(z)) for z in z_by):
        raise LocalizerError("the floor has no surveyed cell")
    sig = floor_signature(
        z_by, G, s.matching.subcell, s.matching.edge_cells, floor_links(floor), floor_heading(floor)
    )
    with np.errstate(all="ignore"):
        z_means = np.array(
            [np.nanmean(z, axis=0) if np.isfinite(z).any() else np.full(3, np.nan) for z in z_by]
        )
    z_all = np.vstack(z_by)
    loc = run_walk(
        sig, z_means, survey_field_shape(z_all), walk, s, scale, survey_name or floor.name, walk_name
    )
    segments = [_on_corridor(r, sig, floor) for r in loc.segments]
    segments = off_the_graph(segments, floor)
    heading = None if loc.heading_rad is None else (walk.time_s, loc.heading_rad)  # the walk's, as prepared
    route = route_of(segments, floor, heading)
    return dataclasses.replace(loc, segments=segments, floor=floor, route=route)


def off_the_graph(segments: list[SegmentResult], floor: Floor) -> list[SegmentResult]:
    """Located segments the floor's graph rules out made '?': a fix that neither the fix before nor the
    fix after can reach over the floor in the distance walked between them (within the larger of
    ``VIA_TOLERANCE_M`` and ``VIA_TOLERANCE``), while those two reach each other — a look-alike field on
    another corridor.  The walk's first (last) fix, with a neighbour on one side only, is ruled out the
    same way by the next (previous) two: when it cannot reach the nearer of them while they reach each
    other."""
    if len(floor.corridors) < 2:
        return segments
    paths = LinkPaths.of(floor_links(floor))
    located = [i for i, r in enumerate(segments) if r.located and r.corridor is not None]

    def fits(i: int, j: int) -> bool:
        a, b = segments[i], segments[j]
        assert (
            a.end_m is not None
            and b.start_m is not None
            and a.corridor is not None
            and b.corridor is not None
        )
        walked = sum(r.distance_m for r in segments[i + 1 : j])
        apart = paths.between_m((a.corridor, a.end_m), (b.corridor, b.start_m))
        return apart <= walked + max(VIA_TOLERANCE_M, VIA_TOLERANCE * walked)

    out = list(segments)
    odd: list[tuple[int, int, int]] = []  # (the fix ruled out, the two that outvote it)
    for k in range(1, len(located) - 1):
        p, i, n = located[k - 1], located[k], located[k + 1]
        if not fits(p, i) and not fits(i, n) and fits(p, n):
            odd.append((i, p, n))
    if len(located) >= 3:  # the first and the last fix have a neighbour on one side only: the next two
        f, n, nn = located[:3]
        if not fits(f, n) and fits(n, nn):
            odd.append((f, n, nn))
        pp, p, last = located[-3:]
        if not fits(p, last) and fits(pp, p):
            odd.append((last, pp, p))
    for i, p, n in odd:
        r = segments[i]
        if p < i < n:
            why = (
                f"neither segment {segments[p].index} before nor segment {segments[n].index} after can "
                "reach it in the distance walked"
            )
        else:
            near = p if i < p else n
            why = (
                f"segments {segments[p].index} and {segments[n].index} reach each other, but segment "
                f"{segments[near].index} cannot reach it in the distance walked"
            )
        out[i] = dataclasses.replace(
            r,
            located=False,
            start_cell=None,
            end_cell=None,
            start_m=None,
            end_m=None,
            direction=None,
            corridor=None,
            corridor_name=None,
            rejected_because=(f"off the floor's graph: on {r.corridor_name}, {why}"),
        )
    return out


def _on_corridor(r: SegmentResult, sig: Signature, floor: Floor) -> SegmentResult:
    """A result with global positions on the floor signature's line turned into (corridor, metres along)."""
    if not r.located or r.start_m is None or r.end_m is None:
        return r
    if r.match is not None:
        c = int(sig.part[r.match.first_index])  # type: ignore[index]
        offset = float(sig.graph.offset_m[c])  # type: ignore[union-attr]
    else:  # placed by continuity: the corridor its middle lies on
        c, _ = floor_position(sig, 0.5 * (r.start_m + r.end_m))
        offset = float(sig.graph.offset_m[c])  # type: ignore[union-attr]
    n = floor.corridors[c].n_cells
    G = floor.cell_length_m
    start, end = r.start_m - offset, r.end_m - offset

    def cell(x: float) -> int:
        return int(np.clip(np.floor(x / G) + 1, 1, n))

    return dataclasses.replace(
        r,
        start_m=start,
        end_m=end,
        start_cell=cell(start),
        end_cell=cell(end),
        corridor=c,
        corridor_name=floor.corridors[c].name,
    )


def route_of(
    segments: list[SegmentResult], floor: Floor, heading: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[RouteLeg, ...]:
    """The walk's route: consecutive located segments on the same corridor in the same direction make
    one leg, from the first one's start to the last one's end; then each turn between two corridors is
    put at the junction joining them (a walk turns at junctions), and a corridor no segment was located
    on is inferred where the legs before and after it do not meet but one corridor joins them.  With the
    gyroscope's ``heading`` (times, rad), a corridor walked before the first fix or after the last one
    is inferred too (:func:`_end_leg`)."""
    legs: list[RouteLeg] = []
    for i, r in enumerate(segments):
        if not r.located or r.corridor is None or r.direction is None:
            continue
        assert r.start_m is not None and r.end_m is not None
        last = legs[-1] if legs else None
        if last is not None and last.corridor == r.corridor and last.direction == r.direction:
            legs[-1] = dataclasses.replace(last, to_m=r.end_m, segments=last.segments + (i,))
        else:
            name = floor.corridors[r.corridor].name
            legs.append(RouteLeg(r.corridor, name, Direction(r.direction), r.start_m, r.end_m, (i,)))
    out: list[RouteLeg] = []
    for k, leg in enumerate(legs):
        leg = dataclasses.replace(leg, last_fix_m=leg.to_m)
        if out and out[-1].end_junction is not None:  # the previous turn's junction starts this leg
            at = floor.junctions[out[-1].end_junction].at(leg.corridor)
            if at is not None:
                leg = dataclasses.replace(leg, from_m=at)
        nxt = legs[k + 1] if k + 1 < len(legs) else None
        if nxt is None or nxt.corridor == leg.corridor:
            out.append(leg)
            continue
        j = _joining(floor, leg.corridor, leg.to_m, nxt.corridor, nxt.from_m)
        if j is not None:
            at = floor.junctions[j].at(leg.corridor)
            assert at is not None
            out.append(dataclasses.replace(leg, to_m=at, end_junction=j))
            continue
        walked = sum(r.distance_m for r in segments[leg.segments[-1] + 1 : nxt.segments[0]])
        via = _via(floor, leg, nxt, walked)
        if via is None:
            out.append(leg)
            continue
        c, j1, j2 = via
        a1, a2 = floor.junctions[j1].at(leg.corridor), floor.junctions[j1].at(c)
        b1 = floor.junctions[j2].at(c)
        assert a1 is not None and a2 is not None and b1 is not None
        out.append(dataclasses.replace(leg, to_m=a1, end_junction=j1))
        way = Direction.RIGHT if b1 >= a2 else Direction.LEFT
        out.append(RouteLeg(c, floor.corridors[c].name, way, a2, b1, (), j2, None, True))
    if out and heading is not None:
        first, last = out[0], out[-1]
        lead = _end_leg(floor, first, segments, heading, before=True)
        if lead is not None:
            j, extra = lead
            at = floor.junctions[j].at(first.corridor)
            assert at is not None
            out[0] = dataclasses.replace(first, from_m=at)
            out.insert(0, extra)
        trail = _end_leg(floor, last, segments, heading, before=False)
        if trail is not None:
            j, extra = trail
            to = floor.junctions[j].at(last.corridor)
            assert to is not None  # _end_leg's junction is on the leg's corridor
            out[-1] = dataclasses.replace(out[-1], to_m=to, end_junction=j)
            out.append(extra)
    return tuple(out)


MIN_END_LEG_M = 5.0
"""The shortest walk before the first fix or after the last one (after or before a turn) that
:func:`_end_leg` puts on a corridor of its own."""
END_LEG_HEADING_TOLERANCE_DEG = 30.0
"""How far the gyroscope's turn may differ from the plan's angle between the two corridors for
:func:`_end_leg` (over a few seconds the gyroscope drifts by a degree or two; the tracking prior's
``FLOOR_HEADING_TOLERANCE_DEG`` of 45° spans the whole time since the last fix).  Chosen a priori, checked
on ``magloc experiment floor``."""


def _end_leg(
    floor: Floor,
    leg: RouteLeg,
    segments: list[SegmentResult],
    heading: tuple[np.ndarray, np.ndarray],
    *,
    before: bool,
) -> tuple[int, RouteLeg] | None:
    """A corridor walked after the route's last leg (``before``: before its first), where no segment
    was located: the walk's tail turns (a gyroscope cut) at a junction of the leg's corridor that the
    distance walked since the last fix reaches within ``VIA_TOLERANCE``, onto the one corridor leaving it
    whose angle on the plan is what the gyroscope turned (within ``END_LEG_HEADING_TOLERANCE_DEG``) and
    which is long enough for the rest of the tail.  Returns (junction, the inferred leg) or None."""
    if not leg.segments:
        return None
    edge = leg.segments[0] if before else leg.segments[-1]
    tail = segments[:edge] if before else segments[edge + 1 :]
    if not tail or any(r.located for r in tail):
        return None
    # walking order away from the leg: after the last fix forwards, before the first one backwards
    seq = [segments[edge]] + (tail[::-1] if before else tail)
    cuts = [(seq[i + 1] if before else seq[i]).cut_reason == Cut.TURN for i in range(len(seq) - 1)]
    k = next((i for i, turn in enumerate(cuts) if turn), None)
    if k is None:
        return None
    near = sum(r.distance_m for r in seq[1 : k + 1])  # walked on the leg's corridor beyond the fix
    far = sum(r.distance_m for r in seq[k + 1 :])  # walked on the other corridor
    if far < MIN_END_LEG_M:
        return None
    t, psi = heading
    psi_leg = float(np.interp(0.5 * (seq[0].t_start_s + seq[0].t_end_s), t, psi))
    psi_far = float(np.interp(0.5 * (seq[k + 1].t_start_s + seq[k + 1].t_end_s), t, psi))
    turned = psi_leg - psi_far if before else psi_far - psi_leg  # in walking order
    sign = leg.direction.sign
    fix_at = leg.from_m if before else leg.to_m
    expected_at = fix_at - sign * near if before else fix_at + sign * near
    tol_m = max(VIA_TOLERANCE_M, VIA_TOLERANCE * near)
    found: dict[tuple[int, Direction], tuple[float, int, float, float]] = {}
    for j, jn in enumerate(floor.junctions):
        a = jn.at(leg.corridor)
        if a is None or abs(a - expected_at) > tol_m:
            continue
        h_leg = float(floor.corridors[leg.corridor].heading_at(a)) + (np.pi if sign < 0 else 0.0)
        for c, ac in jn.members:
            if c == leg.corridor:
                continue
            length = floor.corridors[c].n_cells * floor.cell_length_m
            for way in (Direction.RIGHT, Direction.LEFT):
                # the room along c on the far side: walking away from the junction (after the leg) or
                # towards it (before the leg), so beyond it walking right after, or before it walking left
                away = way == Direction.RIGHT
                room = length - ac if away != before else ac
                if room < far * (1.0 - VIA_TOLERANCE) - VIA_TOLERANCE_M:
                    continue
                h_c = float(floor.corridors[c].heading_at(ac)) + (0.0 if away else np.pi)
                angle = (h_c - h_leg) if not before else (h_leg - h_c)
                if abs(np.angle(np.exp(1j * (turned - angle)))) > np.deg2rad(END_LEG_HEADING_TOLERANCE_DEG):
                    continue
                d = abs(a - expected_at)
                if (c, way) not in found or d < found[(c, way)][0]:
                    found[(c, way)] = (d, j, ac, length)
    if len(found) != 1:
        return None  # nothing fits, or more than one corridor does: left out rather than guessed
    ((c, way), (_, j, ac, length)) = next(iter(found.items()))
    step = way.sign * far
    if before:
        start = float(np.clip(ac - step, 0.0, length))
        return j, RouteLeg(c, floor.corridors[c].name, way, start, ac, (), j, None, True)
    end = float(np.clip(ac + step, 0.0, length))
    return j, RouteLeg(c, floor.corridors[c].name, way, ac, end, (), None, None, True)


def _joining(floor: Floor, a: int, a_at: float | None, b: int, b_at: float | None) -> int | None:
    """The junction joining corridors a and b nearest to the walker's end on a and start on b (a place
    given as None does not count)."""
    best, best_d = None, np.inf
    for k, j in enumerate(floor.junctions):
        sa, sb = j.at(a), j.at(b)
        if sa is None or sb is None:
            continue
        d = (0.0 if a_at is None else abs(sa - a_at)) + (0.0 if b_at is None else abs(sb - b_at))
        if d < best_d:
            best, best_d = k, d
    return best


def _via(floor: Floor, leg: RouteLeg, nxt: RouteLeg, walked_m: float) -> tuple[int, int, int] | None:
    """A corridor c joining ``leg``'s corridor (junction j1) and ``nxt``'s (junction j2) over which the
    walk from ``leg``'s last fix to ``nxt``'s first is ``walked_m`` long within ``VIA_TOLERANCE`` (the
    closest such one), as (c, j1, j2); None if no corridor fits."""
    best, best_d = None, np.inf
    for c in range(len(floor.corridors)):
        if c in (leg.corridor, nxt.corridor):
            continue
        for j1, ja in enumerate(floor.junctions):
            s1, c1 = ja.at(leg.corridor), ja.at(c)
            if s1 is None or c1 is None:
                continue
            for j2, jb in enumerate(floor.junctions):
                c2, s2 = jb.at(c), jb.at(nxt.corridor)
                if j2 == j1 or c2 is None or s2 is None:
                    continue
                path = abs(s1 - leg.to_m) + abs(c2 - c1) + abs(s2 - nxt.from_m)
                d = abs(path - walked_m)
                if d < best_d:
                    best, best_d = (c, j1, j2), d
    if best is None or best_d > max(VIA_TOLERANCE_M, VIA_TOLERANCE * walked_m):
        return None
    return best
