"""Comparing a localization on a floor with the truth of a walk on it (``magloc evaluate`` on a floor,
``magloc experiment floor``): per segment the corridor and the start error along it, the route's corridor
sequence, and how far each turn of the route is from the junction the walker really turned at."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sessions.model import Walk

from .results import Localization


@dataclass(frozen=True)
class FloorSegmentTruth:
    index: int
    located: bool
    corridor: str | None
    true_corridor: str | None
    start_m: float | None
    true_start_m: float | None
    start_error_m: float | None
    """Start error along the corridor; None when not located or on the wrong corridor."""
    direction: str | None
    true_direction: str | None
    distance_m: float
    true_distance_m: float | None
    locatable: bool = True


@dataclass(frozen=True)
class FloorWalkEvaluation:
    walk: str
    segments: list[FloorSegmentTruth]
    route: list[str]
    true_route: list[str]
    turn_errors_m: list[float] = field(default_factory=list)
    """For each turn of the estimated route between two corridors the walker really turned between:
    distance (m, on the plan) from the estimated turn to the junction where the walker turned."""
    last_fix_turn_errors_m: list[float] = field(default_factory=list)
    """The same from where the leg's last located segment ended (the localizer's own placement)."""
    true_total_distance_m: float | None = None
    total_distance_m: float = 0.0
    alpha_hat: float | None = None
    alpha_true: float | None = None

    def summary(self) -> dict[str, Any]:
        located = [s for s in self.segments if s.located]
        right = [s for s in located if s.corridor is not None and s.corridor == s.true_corridor]
        within_2m = [s for s in right if s.start_error_m is not None and abs(s.start_error_m) <= 2.0]
        dir_right = [s for s in right if s.direction == s.true_direction]
        dist_err = None
        if self.true_total_distance_m:
            dist_err = (
                100.0 * (self.total_distance_m - self.true_total_distance_m) / self.true_total_distance_m
            )
        return {
            "segments": len(self.segments),
            "locatable": sum(1 for s in self.segments if s.locatable),
            "located": len(located),
            "right_corridor": len(right),
            "within_2_m": len(within_2m),
            "direction_correct": len(dir_right),
            "direction_wrong": sum(
                1 for s in located if s.true_direction is not None and s.direction != s.true_direction
            ),
            "route_right": self.route == self.true_route,
            "turns": len(self.turn_errors_m),
            "turns_within_2_m": sum(1 for e in self.turn_errors_m if e <= 2.0),
            "max_turn_error_m": max(self.turn_errors_m) if self.turn_errors_m else None,
            "last_fix_turns_within_2_m": sum(1 for e in self.last_fix_turn_errors_m if e <= 2.0),
            "distance_error_pct": dist_err,
        }

    def to_json(self) -> dict[str, object]:
        return {
            "walk": self.walk,
            "segments": [s.__dict__ for s in self.segments],
            "route": self.route,
            "true_route": self.true_route,
            "turn_errors_m": self.turn_errors_m,
            "last_fix_turn_errors_m": self.last_fix_turn_errors_m,
            "summary": self.summary(),
            "total_distance_m": self.total_distance_m,
            "true_total_distance_m": self.true_total_distance_m,
        }


def _compress(seq: list[str]) -> list[str]:
    out: list[str] = []
    for x in seq:
        if not out or out[-1] != x:
            out.append(x)
    return out


def true_route(walk: Walk, names: list[str], min_leg_m: float = 1.0) -> list[str]:
    """The corridors the walker walked along, in order (stretches shorter than ``min_leg_m`` — crossing
    a corridor at a junction — left out)."""
    truth = walk.truth
    if truth is None or truth.corridor_index is None or truth.floor_xy is None:
        return []
    c = truth.corridor_index
    xy = truth.floor_xy
    step = np.concatenate([[0.0], np.linalg.norm(np.diff(xy, axis=0), axis=1)])
    legs: list[tuple[int, float]] = []
    for k in range(len(c)):
        if legs and legs[-1][0] == c[k]:
            legs[-1] = (legs[-1][0], legs[-1][1] + step[k])
        else:
            legs.append((int(c[k]), 0.0))
    return _compress([names[i] for i, length in legs if length >= min_leg_m and i >= 0])


def evaluate_floor(
    walk: Walk, loc: Localization, name: str = "", walk_corridor: str | None = None
) -> FloorWalkEvaluation:
    """Per segment: corridor, start error along it and direction against the walk's floor truth; the
    route's corridor sequence against the true one; the turns against the junctions turned at.

    A walk whose truth is along one corridor (imported with its ends, ``--start-at``/``--end-at``) is
    compared on ``walk_corridor``, the corridor it was walked in."""
    floor = loc.floor
    if floor is None:
        raise ValueError("not a localization on a floor")
    if walk_corridor is not None:
        return _along_one(walk, loc, name, floor.index(walk_corridor))
    truth = walk.truth
    names = floor.names
    have = truth is not None and truth.corridor_index is not None and truth.time_s is not None
    out: list[FloorSegmentTruth] = []
    true_total = 0.0 if have else None
    for s in loc.segments:
        t_corr = t_start = t_dir = t_dist = err = None
        if have:
            assert truth is not None and truth.time_s is not None and truth.corridor_index is not None
            assert truth.position_m is not None
            t = truth.time_s
            i0 = int(np.clip(np.searchsorted(t, s.t_start_s), 0, len(t) - 1))
            i1 = int(np.clip(np.searchsorted(t, s.t_end_s), 0, len(t) - 1))
            mid = int(np.clip(np.searchsorted(t, 0.5 * (s.t_start_s + s.t_end_s)), 0, len(t) - 1))
            c_mid = int(truth.corridor_index[mid])
            t_corr = names[c_mid] if c_mid >= 0 else None
            # along the corridor walked in the segment's middle: its first and last samples on it
            on = np.flatnonzero(truth.corridor_index[i0 : i1 + 1] == c_mid) + i0
            a, b = (int(on[0]), int(on[-1])) if on.size else (i0, i1)
            t_start = float(truth.position_m[a])
            p_a, p_b = float(truth.position_m[a]), float(truth.position_m[b])
            t_dir = None if p_b == p_a else ("right" if p_b > p_a else "left")  # standing still: none
            if truth.floor_xy is not None:
                xy = truth.floor_xy[i0 : i1 + 1]
                t_dist = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
            else:
                t_dist = abs(float(truth.position_m[i1] - truth.position_m[i0]))
            assert true_total is not None
            true_total += t_dist
            if s.located and s.start_m is not None and s.corridor_name == t_corr:
                err = float(s.start_m - t_start)
        too_short = bool(s.rejected_because and s.rejected_because.startswith("too short"))
        out.append(
            FloorSegmentTruth(
                s.index,
                s.located,
                s.corridor_name,
                t_corr,
                s.start_m,
                t_start,
                err,
                None if s.direction is None else str(s.direction),
                t_dir,
                s.distance_m,
                t_dist,
                not too_short,
            )
        )
    route = [leg.name for leg in loc.route]
    return FloorWalkEvaluation(
        walk=name,
        segments=out,
        route=_compress(route),
        true_route=true_route(walk, names) if have else [],
        turn_errors_m=_turn_errors(walk, loc) if have else [],
        last_fix_turn_errors_m=_turn_errors(walk, loc, last_fix=True) if have else [],
        true_total_distance_m=true_total,
        total_distance_m=loc.total_distance_m,
        alpha_hat=loc.alpha_final if loc.state.initialized else None,
        alpha_true=truth.alpha if truth is not None else None,
    )


def _along_one(walk: Walk, loc: Localization, name: str, corridor: int) -> FloorWalkEvaluation:
    """:func:`evaluate_floor` for a walk whose truth lies along one corridor of the floor."""
    from .evaluation import evaluate

    assert loc.floor is not None
    one = evaluate(walk, loc, name)  # positions along the corridor, as on a single-corridor survey
    cname = loc.floor.corridors[corridor].name
    out = []
    for s, t in zip(loc.segments, one.segments, strict=True):
        true_start = None
        if t.true_start_cell is not None and t.start_error_m is not None and s.start_m is not None:
            true_start = s.start_m - t.start_error_m
        right = s.located and s.corridor_name == cname
        out.append(
            FloorSegmentTruth(
                s.index,
                s.located,
                s.corridor_name,
                cname if t.true_start_cell is not None else None,
                s.start_m,
                true_start,
                t.start_error_m if right else None,
                None if s.direction is None else str(s.direction),
                t.true_direction,
                s.distance_m,
                t.true_distance_m,
                t.locatable,
            )
        )
    has_truth = one.true_total_distance_m is not None
    return FloorWalkEvaluation(
        walk=name,
        segments=out,
        route=_compress([leg.name for leg in loc.route]),
        true_route=[cname] if has_truth else [],
        true_total_distance_m=one.true_total_distance_m,
        total_distance_m=loc.total_distance_m,
        alpha_hat=one.alpha_hat,
        alpha_true=one.alpha_true,
    )


def _turn_errors(walk: Walk, loc: Localization, last_fix: bool = False) -> list[float]:
    """For each pair of consecutive route legs on different corridors: the distance from the route's turn
    (the first leg's end; ``last_fix``: where its last located segment ended, before the turn was put at
    a junction) to the junction of those corridors nearest the true position at that time."""
    floor, truth = loc.floor, walk.truth
    assert floor is not None and truth is not None
    if truth.floor_xy is None or truth.time_s is None:
        return []
    errors: list[float] = []
    for a, b in zip(loc.route, loc.route[1:], strict=False):
        if a.corridor == b.corridor or not a.segments:
            continue  # a U-turn, or an inferred leg (no time known for its turn)
        joins = [j for j in floor.junctions if j.at(a.corridor) is not None and j.at(b.corridor) is not None]
        if not joins:
            continue
        end_seg = loc.segments[a.segments[-1]]
        t_turn = end_seg.t_end_s
        true_xy = truth.floor_xy[
            int(np.clip(np.searchsorted(truth.time_s, t_turn), 0, len(truth.time_s) - 1))
        ]
        junction = min(joins, key=lambda j: float(np.hypot(j.xy[0] - true_xy[0], j.xy[1] - true_xy[1])))
        if math.hypot(junction.xy[0] - true_xy[0], junction.xy[1] - true_xy[1]) > 5.0:
            continue  # the walker did not turn at a junction of these two corridors then
        est = floor.xy(
            a.corridor, a.to_m if not last_fix else (a.last_fix_m if a.last_fix_m is not None else a.to_m)
        )
        errors.append(float(np.hypot(est[0] - junction.xy[0], est[1] - junction.xy[1])))
    return errors
