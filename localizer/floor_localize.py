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
from .search import Direction, Signature, floor_signature
from .settings import LocalizerSettings
from .units import field_scale

__all__ = ["floor_links", "localize_floor", "route_of"]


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
    return dataclasses.replace(loc, segments=segments, floor=floor, route=route_of(segments, floor))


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


def route_of(segments: list[SegmentResult], floor: Floor) -> tuple[RouteLeg, ...]:
    """The walk's route: consecutive located segments on the same corridor in the same direction make
    one leg, from the first one's start to the last one's end."""
    legs: list[RouteLeg] = []
    for i, r in enumerate(segments):
        if not r.located or r.corridor is None or r.direction is None:
            continue
        assert r.start_m is not None and r.end_m is not None
        last = legs[-1] if legs else None
        if last is not None and last.corridor == r.corridor and last.direction == r.direction:
            legs[-1] = dataclasses.replace(last, to_m=r.end_m, segments=last.segments + (i,))
        else:
            legs.append(
                RouteLeg(
                    r.corridor,
                    floor.corridors[r.corridor].name,
                    Direction(r.direction),
                    r.start_m,
                    r.end_m,
                    (i,),
                )
            )
    return tuple(legs)
