"""Section 5 for one segment: the initialisation (14), the direction test (19)–(20) and the search (21),
then the threshold γ4 — and the types a segment's placement is told in (:class:`Placement`, :class:`Method`).

:func:`place` is what the estimator (:mod:`localizer.estimator`), the joins (:mod:`localizer.joins`) and
tracking (:mod:`localizer.tracking`) call; :func:`run_search` is the α-grid search under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np

from .prepare import PreparedWalk, resample_segment
from .search import DIRECTIONS, Direction, Match, Signature, levelling_rotation, rotation_about, search
from .segments import Segment
from .settings import DirectionReference, Fit, LocalizerSettings

if TYPE_CHECKING:  # results.py imports Method from here
    from .results import EstimatorState, SegmentResult


class Method(StrEnum):
    """How a segment's fix was found (the value is its display text)."""

    NONE = ""
    """Not searched (too short)."""
    INIT = "init (14)"
    """Before the first fix: both directions, the whole α grid (eq. (14))."""
    DIRECTION = "direction (19)/(20) + (21)"
    """The direction from eqs. (19)–(20), then the search (21) in it."""
    FALLBACK = "fallback (14)"
    """The direction test was undecided: eq. (14) again."""
    TRACK_BACKWARD = "tracking backwards"
    """Placed again by tracking's backward pass, its end at the next fix's start."""
    TRACK_CONTINUITY = "tracking backwards (continuity: the field does not fit there)"
    """Placed by the walk's continuity alone (dead reckoning back from a confirmed fix), no fit."""


class Prior(NamedTuple):
    """Tracking: a Gaussian prior on where the segment starts (``at='start'``) or ends ('end'), metres."""

    mu: float
    sigma: float
    at: Literal["start", "end"] = "start"
    corridor: int | None = None
    """On a floor: the corridor μ is on (μ dead-reckoned from a fix may lie just past its corridor's end,
    where the global line is already the next corridor's); None: the corridor at μ."""
    ahead: int | None = None
    """On a floor: +1 (−1) where the walker heads towards increasing (decreasing) metres along μ's
    corridor and has not turned round: distances are measured only ahead of μ
    (:meth:`FloorGraph.distance_ahead_m`), and at most ``behind_m`` back; None: either way."""
    behind_m: float = 0.0


@dataclass(frozen=True, eq=False)
class Placement:
    """Where one segment was placed and how: the match (None if none fits), why it is not located (None
    if it is), N_seg at the α checked, and magloc's additions (the join and a lost track)."""

    match: Match | None
    method: Method
    reason: str | None
    n_points: int
    joined_to: int | None = None
    """The neighbour (segment number) it was matched joined to (:mod:`localizer.joins`), or None."""
    track_lost: bool = False
    """Tracking's prediction was contradicted by the field and this, the segment's own fix, taken."""

    @property
    def located(self) -> bool:
        return self.match is not None and self.reason is None


def method_text(method: Method, joined_to: int | None, track_lost: bool) -> str:
    """How a segment was placed, as printed: ``direction (19)/(20) + (21), joined to segment 4, track lost``
    (``SegmentResult.method_text``)."""
    return (
        method.value
        + (f", joined to segment {joined_to}" if joined_to is not None else "")
        + (", track lost" if track_lost else "")
    )


@dataclass(frozen=True, eq=False)
class Context:
    """What placing a segment needs besides the segment: the signature, the prepared walk, the α grid,
    the mean signature of (19)–(20), the estimator's state and settings, and the results so far."""

    sig: Signature
    prep: PreparedWalk
    grid: np.ndarray
    z_mean: np.ndarray
    state: EstimatorState
    settings: LocalizerSettings
    results: list[SegmentResult]


def run_search(
    sig: Signature,
    prep: PreparedWalk,
    seg: Segment,
    alphas: np.ndarray,
    bz: np.ndarray,
    settings: LocalizerSettings,
    directions: tuple[Direction, ...],
    track: Prior | None,
    allowed: np.ndarray | None = None,
    min_points: int = 2,
) -> Match | None:
    """Eq. (14) (both directions) or (21) (one) over ``alphas`` for one segment: resampled every G per α,
    levelled for the yaw-only fit, with the tracking prior, refined between grid points when asked;
    on a floor only over the (corridor, direction) pairs ``allowed`` (None: all); α rows of fewer than
    ``min_points`` points are not matched."""
    ms = settings.matching
    ys = resample_segment(prep, seg, alphas, sig.cell_length_m)
    R = np.eye(3)
    bz_fit = bz
    yaw = ms.fit == Fit.YAW and not prep.levelled
    if yaw:
        R = levelling_rotation(bz)
        ys = [y @ R.T for y in ys]
        bz_fit = np.array([0.0, 0.0, 1.0])
    prior = None if track is None else _track_prior(sig, track)
    at = "start" if track is None else track.at
    independence = settings.tracking.track_independence
    m = search(sig, ys, alphas, bz_fit, ms, directions, prior, at, independence, allowed, min_points)
    if m is None:
        return None
    if ms.refine_alpha:
        fine = m.alpha + ms.alpha_step * np.linspace(-1.0, 1.0, 21)
        fine = fine[(fine >= ms.alpha_min - 1e-12) & (fine <= ms.alpha_max + 1e-12)]
        ys_f = [y @ R.T for y in resample_segment(prep, seg, fine, sig.cell_length_m)]
        one = None if allowed is None else allowed[:, [directions.index(m.direction)]]
        m2 = search(sig, ys_f, fine, bz_fit, ms, (m.direction,), prior, at, independence, one, min_points)
        if m2 is not None and m2.f1 <= m.f1:
            m = m2
    if yaw:  # back from the levelled frame to the body frame
        m = replace(m, C=R.T @ m.C, h=R.T @ m.h, y_body=m.y_body @ R)
    return m


def _track_prior(sig: Signature, track: Prior) -> np.ndarray:
    """Quadratic penalty over walking-start (or end) positions: ((x − μ) / σ)², scaled inside the search.
    On a floor x − μ is the walking distance from μ: along μ's corridor, or through a junction onto
    another (and ∞ on corridors not reached through one); with ``track.ahead``, only forward."""
    x = sig.position_m(np.arange(sig.z_nav.shape[0]))
    if sig.graph is None or sig.part is None:
        return ((x - track.mu) / track.sigma) ** 2
    corridor, along = floor_position(sig, track.mu, track.corridor)
    if track.ahead is not None:
        d = sig.graph.distance_ahead_m(sig, corridor, along, track.ahead, track.behind_m)
    else:
        d = sig.graph.distance_m(sig, corridor, along)
    return (d / track.sigma) ** 2


def floor_position(sig: Signature, x_m: float, corridor: int | None = None) -> tuple[int, float]:
    """A global position on a floor signature's line as (corridor, metres along it); on ``corridor``
    when given (clamped to its ends)."""
    assert sig.graph is not None and sig.part is not None
    if corridor is None:
        k = round(float((x_m / sig.cell_length_m - 0.5) * sig.subcell + sig.lead))
        corridor = int(sig.part[int(np.clip(k, 0, len(sig.part) - 1))])
    along = float(np.clip(x_m - sig.graph.offset_m[corridor], 0.0, sig.graph.length_m[corridor]))
    return corridor, along


def corridor_of(sig: Signature, match: Match) -> int | None:
    """On a floor: the corridor a match lies on (None for a single corridor)."""
    return None if sig.part is None else int(sig.part[match.first_index])


FLOOR_HEADING_TOLERANCE_DEG = 45.0
"""On a floor, how far (degrees) a segment's heading on the plan may be from the heading the gyroscope
carries over from the last fix (:func:`heading_allowed`): half the right angle between the corridors of
an orthogonal floor.  Chosen on the simulated floors of ``magloc experiment floor``."""


def gyro_turned_since_fix(state: EstimatorState, prep: PreparedWalk, t_s: float) -> float | None:
    """On a floor: how far (rad, unwrapped: a loop round a block is 2π, not 0) the gyroscope's heading
    has turned at ``t_s`` since the last fix; None without a gyroscope or a fix with a gyroscope heading."""
    if state.gyro_heading_rad is None or prep.heading_rad is None:
        return None
    return float(np.interp(t_s, prep.time_s, prep.heading_rad)) - state.gyro_heading_rad


def heading_allowed(ctx: Context, seg: Segment) -> np.ndarray | None:
    """On a floor: the (first index, RIGHT/LEFT) pairs whose heading on the plan is within
    :data:`FLOOR_HEADING_TOLERANCE_DEG` of the last fix's heading turned by what the gyroscope turned
    since (the walker turned at a junction onto a corridor at that angle); None without a gyroscope, a
    fix with a known heading or corridor headings."""
    state, graph, heading = ctx.state, ctx.sig.graph, ctx.prep.heading_rad
    if graph is None or graph.heading_rad is None or heading is None or state.heading_rad is None:
        return None
    turned = gyro_turned_since_fix(state, ctx.prep, 0.5 * (seg.t_start_s + seg.t_end_s))
    assert turned is not None
    expected = state.heading_rad + turned
    tol = math.radians(FLOOR_HEADING_TOLERANCE_DEG)
    out = np.empty((len(graph.heading_rad), 2), dtype=bool)
    for k, offset in enumerate((0.0, math.pi)):  # walking right, walking left
        diff = np.angle(np.exp(1j * (graph.heading_rad + offset - expected)))
        out[:, k] = np.abs(diff) <= tol
    return out


def floor_directions(
    m_y: np.ndarray, z_means: np.ndarray, C_right: np.ndarray, h: np.ndarray, bz: np.ndarray, gamma5: float
) -> np.ndarray | None:
    """The direction test (19)–(20) on a floor: for each corridor c, e_right and e_left of (19)–(20) with
    that corridor's mean signature (its own frame, so Ĉ of walking right holds on every corridor); the
    corridor's direction is the smaller when it is within γ5.  Returns the (n_corridors, 2) mask of
    (corridor, RIGHT/LEFT) pairs allowed — the determined directions of the corridors that have one — or
    None when no corridor's direction is determined (search all, eq. (14))."""
    turn = rotation_about(bz, math.pi)
    pred_r = z_means @ C_right.T + h  # (n_c, 3): eq. (15) per corridor
    pred_l = z_means @ (turn @ C_right).T + h  # eq. (18)
    e = np.stack([np.linalg.norm(m_y - pred_r, axis=1), np.linalg.norm(m_y - pred_l, axis=1)], axis=1)
    e = np.where(np.isfinite(e), e, np.inf)
    best = np.argmin(e, axis=1)
    determined = e[np.arange(len(e)), best] <= gamma5
    if not determined.any():
        return None
    allowed = np.zeros(e.shape, dtype=bool)
    allowed[np.flatnonzero(determined), best[determined]] = True
    return allowed


def direction_test(
    m_y: np.ndarray, z_mean: np.ndarray, C_right: np.ndarray, h: np.ndarray, bz: np.ndarray, gamma5: float
) -> Direction | None:
    """Eqs. (19)–(20) (with the sign of ĥ corrected): RIGHT, LEFT or None (undetermined)."""
    turn = rotation_about(
        bz, math.pi
    )  # C(b_z, π), eq. (17); eq. (15) right and eq. (18) left hypotheses with z_mean, y_mean
    e_right = float(np.linalg.norm(m_y - C_right @ z_mean - h))  # eq. (19)
    e_left = float(np.linalg.norm(m_y - turn @ C_right @ z_mean - h))  # eq. (20)
    if e_right <= min(gamma5, e_left):
        return Direction.RIGHT
    if e_left <= min(gamma5, e_right):
        return Direction.LEFT
    return None


def _doubtful_direction(
    ctx: Context, seg: Segment, bz: np.ndarray, track: Prior | None, match: Match, need: int
) -> str | None:
    """Why the match's direction is in doubt (the other way, at its own best α of the grid and with as
    many points as the match needed, fits within ``direction_margin`` of f̄₁), or None.  Judged at the
    match's α only, the other way is held to an α that suits this way: the walk's length, not the field,
    then decides the direction (docs/algorithm.md, "Doubtful directions").  ``need``: the fewest points
    an α row must keep (:func:`place`'s)."""
    margin = ctx.settings.matching.direction_margin
    assert margin is not None
    other = Direction.LEFT if match.direction == Direction.RIGHT else Direction.RIGHT
    same_corridor = None
    if ctx.sig.part is not None and ctx.sig.graph is not None:  # a floor: the other way, same corridor
        same_corridor = np.zeros((len(ctx.sig.graph.length_m), 1), dtype=np.bool_)
        same_corridor[int(ctx.sig.part[match.first_index]), 0] = True
    rival = run_search(
        ctx.sig,
        ctx.prep,
        seg,
        ctx.grid,
        bz,
        ctx.settings.replace(refine_alpha=False),
        (other,),
        track,
        same_corridor,
        need,
    )
    if rival is None or rival.f1 > margin * match.f1:
        return None
    return (
        f"direction doubtful: walking {other.value} fits almost as well "
        f"(f1 {rival.f1:.2e} vs {match.f1:.2e}, margin {margin:g})"
    )


def place(ctx: Context, seg: Segment, bz: np.ndarray, track: Prior | None) -> Placement:
    """Section 5 for one segment: '?' if too short; else the initialisation (14) before the first fix, or
    the direction test (19)–(20) and the search (21) after it (back to (14) when undetermined); then γ4."""
    sig, prep, grid, z_mean, state, s = ctx.sig, ctx.prep, ctx.grid, ctx.z_mean, ctx.state, ctx.settings
    ms = s.matching
    G = sig.cell_length_m
    alpha_check = state.alpha_hat if state.initialized else ms.alpha_max
    n_points = int(math.floor(seg.length_m(alpha_check) / G + 1e-9)) + 1
    if n_points < ms.min_points:
        return Placement(
            None, Method.NONE, f"too short: {n_points} points < min_points {ms.min_points}", n_points
        )
    told = False  # the gyroscope's heading chose the direction (a floor), not the field alone
    # after the first fix the segment is long enough at α̂ (above); at the α rows it is matched on it
    # must still have min_points points, or a short segment squeezed to 5 points fits anywhere
    need = ms.min_points if state.initialized and ms.min_points_every_alpha else 2
    if not state.initialized:
        method = Method.INIT
        # eq. (14).  On a floor the segment, long enough at α_max, is matched only at the α where it still
        # has min_points points: over many corridors a few points at a low α fit somewhere by chance (on a
        # corridor, the IPIN routes' first fixes moved and one direction went wrong: docs/algorithm.md)
        few = ms.min_points if sig.part is not None else 2
        match = run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track, min_points=few)
    else:
        last = ms.direction_reference == DirectionReference.LAST
        C_ref = state.C_right if last else state.C_right_first
        h_ref = state.h_hat if last else state.h_first
        y_mean = resample_segment(prep, seg, np.array([state.alpha_hat]), G)[0].mean(axis=0)
        if sig.part is not None:  # a floor: each corridor's direction from its own mean signature
            allowed = floor_directions(y_mean, z_mean, C_ref, h_ref, bz, ms.gamma5)
            turned = heading_allowed(ctx, seg)  # and the heading the gyroscope carries over
            mean_field = allowed
            if turned is not None:
                both = turned if allowed is None else turned & allowed[sig.part]
                allowed = both if both.any() else turned
            method = Method.FALLBACK if allowed is None else Method.DIRECTION
            match = run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track, allowed, need)  # (21) or (14)
            told = turned is not None
            if turned is not None and (match is None or match.g > ms.gamma4):
                # the heading carried over may be wrong (a wrong fix before): the mean field's test alone,
                # its fix taken only if clearly confident (g below γ4 by the lost margin), as it contradicts
                # the gyroscope
                rival = run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track, mean_field, need)
                if rival is not None and rival.g + s.tracking.track_lost_margin <= ms.gamma4:
                    method = Method.FALLBACK if mean_field is None else Method.DIRECTION
                    match, told = rival, False
        else:
            direction = direction_test(y_mean, z_mean, C_ref, h_ref, bz, ms.gamma5)
            if direction is not None:
                method = Method.DIRECTION
                match = run_search(sig, prep, seg, grid, bz, s, (direction,), track, None, need)  # eq. (21)
            else:
                method = Method.FALLBACK
                match = run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track, None, need)  # (14) again
    reason = None
    if match is None:
        reason = "no candidate passes the attitude gate (7)" if ms.fit == Fit.FULL else "no candidate fits"
        edge = ms.edge_cells if ms.subcell > 1 else 0.0
        n_longest = sig.n_cells if sig.graph is None else int(round(sig.graph.length_m.max() / G))
        shortest, corridor = seg.length_m(ms.alpha_min), (n_longest - 1 + 2 * edge) * G
        if shortest > corridor + 1e-9:  # no placement exists at all: say why, not just "no candidate"
            reason = (
                f"longer than the surveyed corridor: {shortest:.1f} m at alpha_min > {corridor:.1f} m "
                "it offers between its end cells"
            )
    elif match.g > ms.gamma4:
        reason = f"g = {match.g:.3f} > gamma4 = {ms.gamma4}"
    elif ms.direction_margin is not None and not told:
        # where the gyroscope's heading told the direction, the other way on the same corridor is 180° off
        # it: the field's doubt about it is no doubt (on a floor it left fixes '?' that the route needed)
        reason = _doubtful_direction(ctx, seg, bz, track, match, need)
    return Placement(match, method, reason, n_points)
