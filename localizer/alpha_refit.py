"""α over the whole walk from the chain of located segments (magloc, not in the paper).

The paper's α̂ (eq. (22)) is a confidence-weighted mean of each segment's own α*, found over ~10 m: on
the IPIN walks those scatter by about ±15 % about the α of the landmark legs and lean low (many at the
grid's floor α_min), and a walk's distance, α̂ · Σ y_a,max, inherits the error.
``refits.run_alpha`` already matches runs of consecutive fixes again as one long segment, but ends a run
at every turn: on a route map (``magloc map``) the route's corners are turns that keep the walking
direction along the route, so every run there is one segment long and the refit never happens.

This module refits α once the walk is located and tracked:

- :func:`route_runs`: runs of consecutive fixes walked in one direction on one corridor; with
  ``through_turns`` a turn inside a run does not end it (a turn-round shows as the next fix's direction,
  a change of corridor as its corridor).
- :func:`run_alpha_through_turns`: each such run of at least 20 m matched again as one segment (eq. (21)
  over the run's steps, α every Δα/10 within ±20 % of α̂, a prior at the run's first start), the
  length-weighted mean of the runs' α* — ``refits.run_alpha`` over these runs, less an end segment that
  may hold the turn-round.
- :func:`track_alpha`: a least-squares α from the track: the start of fix k lies at
  ``x₀,run + s α c_k`` (c_k the Σ y_a,max walked before it, s = ±1 the direction), one intercept per
  run, one slope for all; fixes more than ``tolerance_m`` off the line are dropped and the fit redone.

- :func:`run_alpha_legs` (``alpha_refit = legs``): each leg of :func:`legs` — the stretch between two
  turn-rounds, '?' segments included — matched again as one segment over :func:`edge_signature`, the
  signature held half a cell past its end cells (a leg from one end of a route map to the other spans
  all of it); a corridor only, else as ``through-turns+track``.  With ``alpha_refit = legs-warped`` a
  leg counts the metres it spans on its most likely path with α free to change along it
  (:func:`leg_warp.warped_leg_length`) instead of its one α* times Σ y_a,max.

:func:`run_alpha_routed` is what ``refits.run_alpha`` hands over to when ``RefinementSettings.alpha_refit``
is not ``straight``.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Iterable, Iterator

import numpy as np

from .leg_warp import warped_leg_length
from .placement import Method, Prior, run_search
from .prepare import PreparedWalk, segment_bz
from .results import EstimatorState, SegmentResult
from .search import Direction, Signature, prepare_signature
from .segments import Cut, Segment, span
from .settings import AlphaRefit, LocalizerSettings
from .tracking import TURNED_ROUND_DEG

MIN_RUN_M = 20.0
"""The shortest run used, metres: ``refits.run_alpha``'s and ``refits.baseline_alpha``'s 20 m."""


def is_fix(r: SegmentResult) -> bool:
    """A located segment whose start the field placed (not dead reckoning from its neighbour)."""
    return (
        r.located
        and r.match is not None
        and r.start_m is not None
        and r.direction is not None
        and r.method != Method.TRACK_CONTINUITY
    )


def route_runs(results: list[SegmentResult], *, through_turns: bool) -> list[list[int]]:
    """Indices of runs of consecutive fixes (no '?' between) walked in one direction on one corridor.

    Without ``through_turns`` a fix that holds a turn ends its run (``refits.run_alpha``'s rule)."""
    runs: list[list[int]] = []
    for i, r in enumerate(results):
        if not is_fix(r):
            continue
        prev = results[i - 1] if i else None
        joins = (
            prev is not None
            and runs
            and runs[-1][-1] == i - 1
            and prev.direction == r.direction
            and prev.corridor == r.corridor
            and (through_turns or not prev.direction_change)
        )
        if joins:
            runs[-1].append(i)
        else:
            runs.append([i])
    return runs


def _fix_before(results: list[SegmentResult], i: int) -> int | None:
    """The last fix before segment i, or None."""
    return next((j for j in range(i - 1, -1, -1) if is_fix(results[j])), None)


def _fix_after(results: list[SegmentResult], i: int) -> int | None:
    return next((j for j in range(i + 1, len(results)) if is_fix(results[j])), None)


def _turns_on_the_spot(prep: PreparedWalk, i: int) -> bool:
    """Segment i holds steps turned on the spot (``Steps.turning``, a heading change above
    ``turn_step_deg`` within one step)."""
    turning = prep.steps.turning
    seg = prep.segments[i]
    return turning is not None and bool(turning[seg.first_step : seg.stop_step].any())


def run_alpha_through_turns(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float = MIN_RUN_M,
) -> tuple[float | None, float]:
    """Each run of :func:`route_runs` (through turns) of at least ``min_length_m`` matched again as one
    segment; returns (the length-weighted mean α* or None, the runs' total length in metres).

    A run's first segment is left out when it holds steps turned on the spot and a fix precedes the run,
    and its last one likewise when a fix follows: the turn may be the turn-round between them, where
    the field is sampled turned and, at a corridor's end, the search places the walker up to half a cell
    short (on simulated round trips such runs made α̂ 1-4 % low).  A turn inside a run stays in it."""
    trimmed = []
    for run in route_runs(results, through_turns=True):
        before, after = _fix_before(results, run[0]), _fix_after(results, run[-1])
        if before is not None and _turns_on_the_spot(prep, run[0]):
            run = run[1:]  # the walk turned round into this run: it starts after the turn-round
        if run and after is not None and _turns_on_the_spot(prep, run[-1]):
            run = run[:-1]  # ... or out of it
        trimmed.append(run)
    return rematch_runs(trimmed, results, prep, sig, s, state, min_length_m)


def fine_alphas(s: LocalizerSettings, alpha_hat: float) -> np.ndarray:
    """The α grid of a refit's match again: every Δα/10 within ±20 % of α̂, inside the profile's range."""
    step = s.matching.alpha_step / 10.0
    alphas = np.arange(alpha_hat * 0.8, alpha_hat * 1.2 + step / 2, step)
    return alphas[(alphas >= s.matching.alpha_min - 1e-12) & (alphas <= s.matching.alpha_max + 1e-12)]


def rematch_runs(
    runs: list[list[int]],
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float = MIN_RUN_M,
) -> tuple[float | None, float]:
    """Each run (segment indices) of two or more segments and at least ``min_length_m`` matched again as
    one segment (eq. (21) over the run's steps, α on a grid of Δα/10 within ±20 % of α̂, a prior at the
    run's first start); returns (the length-weighted mean α* or None, the runs' total length in metres)."""

    def spans() -> Iterator[tuple[int, int, Direction, np.ndarray, Prior]]:
        for run in runs:
            if len(run) < 2:
                continue
            first = results[run[0]]
            if first.start_m is None or first.direction is None:
                continue
            bz = first.bz if first.bz is not None else np.array([0.0, 0.0, 1.0])
            yield run[0], run[-1], first.direction, bz, Prior(first.start_m, s.tracking.track_sigma_m)

    return matched_again(spans(), prep, sig, s, state, min_length_m)


def matched_again(
    spans: Iterable[tuple[int, int, Direction, np.ndarray | None, Prior | None]],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float,
    warped: bool = False,
) -> tuple[float | None, float]:
    """Each span (first segment, last segment, direction, b_z — None: the span's own — and prior) of at
    least ``min_length_m`` matched again as one segment (eq. (21) over its steps, α on
    :func:`fine_alphas`); returns (the length-weighted mean α* of those with g ≤ γ4, or None; their total
    length in metres).  With ``warped`` a span's α is the metres it spans on its warped path
    (:func:`leg_warp.warped_leg_length`) over its Σ y_a,max, its α* where no path fits."""
    alphas = fine_alphas(s, state.alpha_hat)
    if alphas.size == 0:
        return None, 0.0
    num = den = 0.0
    for first, last, direction, bz, prior in spans:
        seg = span(prep.steps, prep.segments[first], prep.segments[last])
        length = seg.length_m(state.alpha_hat)
        if length < min_length_m:
            continue
        b = segment_bz(prep, seg, s) if bz is None else bz
        m = run_search(sig, prep, seg, alphas, b, s, (direction,), prior)
        if m is None or m.g > s.matching.gamma4:
            continue
        alpha = m.alpha
        if warped:  # the metres the leg spans with α free along it, over its Σ y_a,max (> 0: length)
            spanned = warped_leg_length(sig, prep, seg, m, state.alpha_hat, s)
            if spanned is not None:
                alpha = spanned / seg.peak_sum
        num += alpha * length
        den += length
    if den <= 0:
        return None, 0.0
    return num / den, den


def pooled_slope(runs: list[list[tuple[float, float]]]) -> float | None:
    """The least-squares slope shared by the runs' lines x = x₀,run + α c (one intercept per run), for runs
    of (c, x) points; None when the c do not vary."""
    num = den = 0.0
    for run in runs:
        c, x = np.array(run).T
        num += float(np.sum((c - c.mean()) * (x - x.mean())))
        den += float(np.sum((c - c.mean()) ** 2))
    return num / den if den > 0 else None


def on_the_line(
    runs: list[list[tuple[float, float]]], alpha: float, tolerance_m: float
) -> list[list[tuple[float, float]]]:
    """Each run's points within ``tolerance_m`` of its line of slope ``alpha`` (through the run's mean),
    the runs left with two or more."""
    kept = []
    for run in runs:
        c, x = np.array(run).T
        resid = x - x.mean() - alpha * (c - c.mean())
        good = [p for p, e in zip(run, resid, strict=True) if abs(e) <= tolerance_m]
        if len(good) >= 2:
            kept.append(good)
    return kept


def track_alpha(
    results: list[SegmentResult],
    alpha_hat: float,
    *,
    tolerance_m: float = 2.0,
    min_length_m: float = MIN_RUN_M,
) -> tuple[float | None, float]:
    """α by least squares from the starts of the fixes along runs (see the module docstring).

    A run here may have '?' segments inside it (the fixes on either side keep one direction on one
    corridor).  Returns (α or None, the runs' total length in metres); None when the runs add up to less
    than ``min_length_m`` or the fit lands outside 0.5–1.5 α̂ (a wrong fix the trimming did not catch)."""
    cum = np.concatenate([[0.0], np.cumsum([r.peak_sum for r in results])])
    runs: list[list[tuple[float, float]]] = []
    key: tuple[object, object] | None = None
    for i, r in enumerate(results):
        if not is_fix(r):
            continue
        k = (r.direction, r.corridor)
        if k != key:
            runs.append([])
            key = k
        assert r.direction is not None and r.start_m is not None  # a fix
        runs[-1].append((float(cum[i]), r.direction.sign * float(r.start_m)))
    runs = [run for run in runs if len(run) >= 2]
    alpha: float | None = None
    for _ in range(4):
        if not runs:
            return None, 0.0
        alpha = pooled_slope(runs)
        if alpha is None:
            return None, 0.0
        kept = on_the_line(runs, alpha, tolerance_m)
        if kept == runs:
            break
        runs = kept
    if alpha is None or not runs or not (0.5 * alpha_hat < alpha < 1.5 * alpha_hat):
        return None, 0.0
    length = float(sum(alpha * (run[-1][0] - run[0][0]) for run in runs))
    if length < min_length_m:
        return None, 0.0
    return alpha, length


def run_alpha_routed(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float = MIN_RUN_M,
) -> tuple[float | None, float]:
    """``refits.run_alpha`` when ``RefinementSettings.alpha_refit`` is not ``straight``: the runs through
    turns matched again, and with ``through-turns+track`` the track's least-squares α when no run is long
    enough.  Returns (α or None, metres it rests on)."""
    if s.refinement.alpha_refit in (AlphaRefit.LEGS, AlphaRefit.LEGS_WARPED) and sig.part is None:
        found = run_alpha_legs(results, prep, sig, s, state, min_length_m)
        if found[0] is not None:
            return found
    found = run_alpha_through_turns(results, prep, sig, s, state, min_length_m)
    if found[0] is None and s.refinement.alpha_refit in (
        AlphaRefit.THROUGH_TURNS_TRACK,
        AlphaRefit.LEGS,
        AlphaRefit.LEGS_WARPED,
    ):
        found = track_alpha(results, state.alpha_hat, min_length_m=min_length_m)
    return found


def legs(results: list[SegmentResult], prep: PreparedWalk) -> list[tuple[list[int], Direction]]:
    """The walk's legs: runs of segments, '?' ones included, whose fixes all keep one direction, each with
    that direction.  A leg ends at a pause cut (``Cut.PAUSE``: a stand, where a walk turns round on the
    spot), where the gyroscope turned round between two segments (:func:`turned_round_after`), and where
    the next fix has the other direction; the '?' segments between those two fixes, where the walker
    turned round somewhere, belong to neither leg.  Legs without a fix are left out."""
    round_after = turned_round_after(prep)
    out: list[tuple[list[int], Direction]] = []
    leg: list[int] = []
    heading: Direction | None = None
    last_fix = -1

    def close(upto: int) -> None:
        nonlocal leg, heading
        kept = [i for i in leg if i <= upto]
        if kept and heading is not None:
            out.append((kept, heading))
        leg, heading = [], None

    for i, r in enumerate(results):
        if is_fix(r):
            assert r.direction is not None
            if heading is not None and r.direction != heading:
                close(last_fix)
            heading, last_fix = r.direction, i
        leg.append(i)
        if prep.segments[i].cut_reason == Cut.PAUSE or i in round_after:
            close(len(results))
    close(len(results))
    return out


def turned_round_after(prep: PreparedWalk) -> set[int]:
    """Indices k of the segments after which the gyroscope's heading turned round: segment k was cut at a
    gyroscope turn (``Cut.TURN``: the turn lies between the two) and the circular mean heading of
    segment k + 1 is more than ``tracking.TURNED_ROUND_DEG`` from that of segment k (empty without a
    gyroscope).  A turn-round there, with no pause cut (the hand-held profile cuts at a gyroscope turn
    instead), ends a leg as a pause does: the '?' segments after it belong to the next leg.  A segment
    cut for another reason may hold the turn-round itself (walked partly each way), so it ends no leg."""
    heading = prep.heading_rad
    if heading is None or len(prep.segments) < 2:
        return set()

    def mean_heading(seg: Segment) -> complex:
        lo = int(np.searchsorted(prep.time_s, seg.t_start_s, side="left"))  # t_start <= t <= t_end
        hi = int(np.searchsorted(prep.time_s, seg.t_end_s, side="right"))
        unit = np.exp(1j * heading[lo:hi])
        return complex(np.mean(unit)) if unit.size else complex("nan")

    limit = math.radians(TURNED_ROUND_DEG)
    out = set()
    for k in range(len(prep.segments) - 1):
        if prep.segments[k].cut_reason != Cut.TURN:
            continue
        a, b = mean_heading(prep.segments[k]), mean_heading(prep.segments[k + 1])
        if cmath.isfinite(a) and cmath.isfinite(b) and abs(a) > 0 and abs(b) > 0:
            if abs(cmath.phase(b / a)) > limit:
                out.add(k)
    return out


def edge_signature(sig: Signature) -> Signature:
    """The corridor's signature held over half a cell beyond its first and last centre (``edge_cells``
    0.5): a leg walked from one end of a route map to the other spans all of it, and windows confined
    to the centres would cap its α at (L − G) / Σ y_a,max."""
    u = max(sig.subcell, 2)
    cells = sig.z_nav[sig.lead :: sig.subcell][: sig.n_cells]
    return prepare_signature(cells, sig.cell_length_m, u, 0.5)


def run_alpha_legs(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float = MIN_RUN_M,
) -> tuple[float | None, float]:
    """Each leg of :func:`legs` of two segments or more and at least ``min_length_m`` matched again as one
    segment in its direction (eq. (21) over its steps, α every Δα/10 within ±20 % of α̂, no prior: a leg
    this long places itself) over :func:`edge_signature`; returns (the length-weighted mean α* of those
    with g ≤ γ4, or None; the legs' total length in metres).  A corridor only (a floor's legs change
    corridor)."""
    # a one-segment leg is left out: its own match already says what a match of it can
    picked = ((leg[0], leg[-1], d, None, None) for leg, d in legs(results, prep) if len(leg) >= 2)
    warped = s.refinement.alpha_refit == AlphaRefit.LEGS_WARPED
    return matched_again(picked, prep, edge_signature(sig), s, state, min_length_m, warped)
