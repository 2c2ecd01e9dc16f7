"""magloc's tracking (not in the paper; ``track``): the last fix predicts where the next segment starts,
the field may contradict the prediction (the track is lost), and a backward pass places segments before
a fix by the walk's continuity."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .placement import Method, Placement, Prior, floor_position, run_search
from .prepare import PreparedWalk
from .results import EstimatorState, SegmentResult
from .search import Direction, Match, Signature
from .settings import LocalizerSettings

TURNED_ROUND_DEG = 135.0
"""On a floor, a walker whose gyroscope has turned more than this since the last fix (net, unwrapped: a
walk round a block back onto the fix's corridor has turned 360°) may be back on the fix's corridor, behind
the fix; below it, tracking's prior looks only ahead of the fix (``Prior.ahead``).  A priori, between a
junction's 90° and a turn round's 180°; the rule was made for seed 31 of ``magloc experiment floor`` and
checked on seeds 2014, 7, 11, 23 and 47."""


def state_prior(
    state: EstimatorState, results: list[SegmentResult], s: LocalizerSettings, turned_rad: float | None = None
) -> Prior | None:
    """The next segment starts where the last fix ended, ± σ growing with the distance since.

    On a floor, with the gyroscope's net turn since the fix (``turned_rad``, unwrapped) short of
    :data:`TURNED_ROUND_DEG`, the walker
    is still heading the fix's way: the prior covers only what lies ahead — along the fix's corridor in
    its direction (or up to the fix's own uncertainty behind it), and the corridors leaving the junctions
    ahead — not a parallel corridor reached only by walking back the way the fix went."""
    if not (s.tracking.track and state.initialized and state.last_end_m is not None):
        return None
    sigma = s.tracking.track_sigma_m + 0.05 * state.since_fix_m
    ahead = None
    if turned_rad is not None and state.last_direction is not None:
        if abs(turned_rad) < math.radians(TURNED_ROUND_DEG):
            ahead = 1 if state.last_direction == Direction.RIGHT else -1
    return Prior(state.last_end_m, sigma + _unplaced_spread(results), ahead=ahead, behind_m=sigma)


def apart_m(sig: Signature | None, a: Match, b: Match) -> float:
    """How far apart two fixes start: along the corridor, or on a floor over its graph (the floor's
    corridors lie back to back on one line, where a difference of positions means nothing)."""
    if sig is None or sig.graph is None or sig.part is None:
        return abs(a.start_m - b.start_m)
    ends = []
    for m in (a, b):
        c = int(sig.part[m.first_index])
        ends.append(floor_position(sig, m.start_m, c))
    return sig.graph.between_m(ends[0], ends[1])


def track_lost(
    tracked: Placement,
    free: Placement,
    prior: Prior,
    margin: float,
    sure_below: float | None = None,
    sig: Signature | None = None,
) -> bool:
    """Tracking has lost the walker when the segment's own fix (no prior) is located and either the fix
    under the prior is not, or the two are more than 3 σ apart and the own fix is clearly the more
    confident (g lower by ``margin``; the prior lowers g, so the field contradicts the prediction).

    ``sure_below`` (on a floor: γ4): where the fix under the prior is not located, the own fix must also
    be clearly confident, g at most ``sure_below − margin`` — a floor's parallel corridors offer the field
    look-alikes far from the walker along the graph."""
    if not free.located or free.match is None:
        return False
    if not tracked.located or tracked.match is None:
        return sure_below is None or free.match.g + margin <= sure_below
    t, f = tracked.match, free.match
    return apart_m(sig, f, t) > 3.0 * prior.sigma and f.g + margin < t.g


def own_fix_better(
    tracked: Placement, free: Placement, prior: Prior, margin: float, sig: Signature | None = None
) -> bool:
    """The segment's own fix agrees with the prediction (within 3 σ, the same direction) and is clearly
    the more confident (g lower by ``margin``): the prior only pulled the fit off the field's best, so the
    own fix is taken (the track is kept; the pulled fit would bring a wrong ĥ into eq. (22))."""
    if not (free.located and tracked.located and free.match is not None and tracked.match is not None):
        return False
    t, f = tracked.match, free.match
    return f.direction == t.direction and apart_m(sig, f, t) <= 3.0 * prior.sigma and f.g + margin < t.g


def backward_pass(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    scale: float,
) -> list[SegmentResult]:
    """Tracking, backwards: a segment followed by a fix, with no turn between them, that was rejected for
    its confidence — or located where it does not end near that fix's start (more than 3 σ away), or in
    the other direction (with no turn between them: a wrong fix) — is searched again in the fix's
    direction with a prior placing its end at the fix's start (the filter run backwards over the cells).
    The new placement replaces the old one if its g passes γ4."""
    out = list(results)
    for i in range(len(out) - 2, -1, -1):
        r = out[i]
        nxt = out[i + 1]
        if r.match is None or not nxt.located or nxt.start_m is None or nxt.direction is None:
            continue
        if r.direction_change:
            continue
        if r.located:
            if r.end_m is None:
                continue
            same_way = r.direction == nxt.direction
            if same_way and abs(r.end_m - nxt.start_m) <= 3.0 * s.tracking.track_sigma_m:
                continue  # consistent with the next fix
            # else: it ends far from the next fix, or walks the other way with no turn between them —
            # either contradicts the walk's continuity, so it is searched again in the fix's direction
        seg = prep.segments[i]
        bz = r.bz if r.bz is not None else np.array([0.0, 0.0, 1.0])
        # its length is known too: α within ±5 % of α̂ (a free α lets a wrong stretch of field fit)
        grid = np.array(s.alpha_grid())
        alphas = grid[np.abs(grid - state.alpha_hat) <= 0.05 * state.alpha_hat + 1e-12]
        if alphas.size == 0:
            alphas = np.array([state.alpha_hat])
        end_prior = Prior(nxt.start_m, s.tracking.track_sigma_m, "end")  # it ends where the next fix starts
        match = run_search(sig, prep, seg, alphas, bz, s, (nxt.direction,), end_prior)
        if (
            match is None
            or match.g > s.matching.gamma4
            or abs(match.end_m - nxt.start_m) > s.tracking.track_sigma_m
        ):
            # the field will not meet the next fix; if that fix is confirmed by its own successor, the
            # walk's continuity places the segment (dead reckoning back from it), else it keeps its own
            if _anchored(out, i + 1, s.tracking.track_sigma_m):
                start = nxt.start_m - nxt.direction.sign * seg.length_m(state.alpha_hat)
                length = sig.n_cells * sig.cell_length_m
                if -sig.cell_length_m <= start <= length + sig.cell_length_m:  # α̂ may be a little off
                    start = min(max(start, 0.0), length)
                    out[i] = _relocated(
                        r, sig, start, nxt.start_m, nxt.direction, Method.TRACK_CONTINUITY, None, scale
                    )
            continue
        out[i] = _relocated(
            r, sig, match.start_m, match.end_m, match.direction, Method.TRACK_BACKWARD, match, scale
        )
    return out


def _anchored(results: list[SegmentResult], j: int, sigma: float) -> bool:
    """Fix j is confirmed: its successor is a fix in the same direction, with no turn between them,
    starting within σ of where fix j ends."""
    if j + 1 >= len(results):
        return False
    a, b = results[j], results[j + 1]
    return bool(
        a.located
        and b.located
        and not a.direction_change
        and a.direction == b.direction
        and a.end_m is not None
        and b.start_m is not None
        and abs(a.end_m - b.start_m) <= sigma
    )


def _relocated(
    r: SegmentResult,
    sig: Signature,
    start_m: float,
    end_m: float,
    direction: Direction,
    method: Method,
    match: Match | None,
    scale: float,
) -> SegmentResult:
    """``r`` placed again by the backward pass: from ``match``, or (``match`` None) by the walk's
    continuity alone, with no magnetic fit (α*, h*, g, f̄ and C dropped)."""
    return replace(
        r,
        located=True,
        start_cell=int(sig.cell_of(start_m)),
        end_cell=int(sig.cell_of(end_m)),
        start_m=start_m,
        end_m=end_m,
        direction=direction,
        alpha=None if match is None else match.alpha,
        h=None if match is None else match.h * scale,
        g=None if match is None else match.g,
        rejected_because=None,
        method=method,
        joined_to=None,
        track_lost=False,
        f1=None if match is None else match.f1,
        f2=None if match is None else match.f2,
        n_points=r.n_points if match is None else match.n_points,
        C=None if match is None else match.C,
        match=match,
    )


def _unplaced_spread(results: list[SegmentResult]) -> float:
    """Distance walked in the unplaced segments since the last located one (its direction is unknown)."""
    total = 0.0
    for r in reversed(results):
        if r.located:
            break
        total += r.distance_m
    return total
