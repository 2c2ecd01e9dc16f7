"""A leg's length with α free to change along it: its steps warped onto the signature (magloc, not in
the paper).

Eq. (10) gives every step the length α · y_a,max with one α per walker, and ``alpha_refit = legs`` matches
each leg (the stretch between two turn-rounds) again as one segment at one α.  On the IPIN walks α changes
along a leg: between the landmarks of trial23-rep04's way back it runs from 0.034 (the slow steps after
the turn-round) to 0.052, so the leg's best single α (0.0385, pulled by its first metres) put its end 3.5 m
short of where the walker stopped.  A walk's distance is what the legs really span, not α at their
best-fitting stretch times Σ y_a,max.

:func:`warped_leg_length` cuts the leg into pieces of :data:`PIECE_M` (at α̂) and lets each piece have its
own α = r · α̂.  The ratios follow a random walk (σ = ``RefinementSettings.warp_sigma`` from one piece to
the next), the first one a weak prior round 1 (:data:`FIRST_SIGMA`), all within :data:`SPAN` of 1.  The
field decides between them: the leg's rotation C and offset h are held at its one-α match, each resampled
point's residual ‖y − (C z + h)‖² counts with Huber's loss (quadratic up to :data:`HUBER_K` times the one-α
match's RMS residual, linear beyond: a stretch where map and walk disagree does not bend the path), and
only a fraction ``TrackingSettings.track_independence`` of the points counts as independent, as in the
tracking prior.  The most likely path over the signature, found by dynamic programming over (position,
ratio) piece by piece, gives the leg's length: where it ends less where it starts.

Every constant here but ``warp_sigma`` was set a priori (the reasons are beside each); ``warp_sigma`` is
chosen by ``magloc experiment realdata`` (docs/algorithm.md, "How settings were chosen").
"""

from __future__ import annotations

import numpy as np

from .kabsch import compiled
from .prepare import PreparedWalk, segment_samples
from .search import Direction, Match, Signature
from .segments import Segment, distance_knots, sample_field
from .settings import LocalizerSettings

PIECE_M = 5.0
"""Length of a piece with its own α, metres at α̂: half a ~10 m segment, a few steps more than the slow
start or stop of a walking bout (3–5 steps)."""

SPAN = 0.35
"""A piece's α lies within ±35 % of α̂: the landmark legs of one IPIN walk range over 0.66–1.34 of its
mean α (0.034–0.052 about 0.044)."""

RATIO_STEP = 0.01
"""Spacing of the ratio grid (1 %, half the 2 % distance target)."""

FIRST_SIGMA = 0.2
"""σ of the prior on the first piece's ratio round 1 (weak: the field places the first piece)."""

FREE_START_M = 2.0
"""The path may start this far either side of the one-α match's start (no cost)."""

HUBER_K = 2.0
"""Huber's threshold, in units of the one-α match's RMS residual √f̄₁."""


@compiled
def _random_walk_step(
    cost: np.ndarray, origin: np.ndarray, move: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """For every position and ratio of the next piece, the best ratio of the previous one: (cost, the
    path's starting position) after the move's cost ``move[from, to]``; positions with no finite cost
    stay unreachable.  Ties go to the lowest ratio (as ``np.argmin``)."""
    n_pos, n_r = cost.shape
    reach = np.full((n_pos, n_r), np.inf)
    reach_origin = np.full((n_pos, n_r), -1, dtype=np.int64)
    for row in range(n_pos):
        alive = False
        for f in range(n_r):
            if np.isfinite(cost[row, f]):
                alive = True
                break
        if not alive:
            continue
        for t in range(n_r):
            best = cost[row, 0] + move[0, t]
            at = 0
            for f in range(1, n_r):
                v = cost[row, f] + move[f, t]
                if v < best:
                    best = v
                    at = f
            reach[row, t] = best
            reach_origin[row, t] = origin[row, at]
    return reach, reach_origin


@compiled
def _piece(
    reach: np.ndarray,
    reach_origin: np.ndarray,
    y: np.ndarray,
    first: np.ndarray,
    count: np.ndarray,
    shift: np.ndarray,
    pred: np.ndarray,
    sign: int,
    weight: float,
    delta2: float,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """One piece of the dynamic programme: for ratio j its ``count[j]`` resampled points
    ``y[first[j]:first[j] + count[j]]`` laid from every reachable start i along ``sign`` against the
    predicted field ``pred``, each point's squared residual under Huber's loss (threshold² ``delta2``),
    ``weight`` of them independent; the piece ends ``shift[j]`` fine samples on.  Returns the best cost
    and path origin per (end position, ratio); a window over a missing cell (NaN) does not fit."""
    n_pos, n_r = reach.shape
    new = np.full((n_pos, n_r), np.inf)
    new_origin = np.full((n_pos, n_r), -1, dtype=np.int64)
    d = np.sqrt(delta2)
    for j in range(n_r):
        n, sh, o = count[j], shift[j], first[j]
        span = max(n - 1, sh)
        for i in range(n_pos):
            rc = reach[i, j]
            if not np.isfinite(rc):
                continue
            far = i + sign * span
            if far < 0 or far >= n_pos:
                continue
            total = 0.0
            for k in range(n):
                p = i + sign * k
                q = 0.0
                for a in range(3):
                    e = y[o + k, a] - pred[p, a]
                    q += e * e
                r = np.sqrt(q)
                total += q if r <= d else 2.0 * d * r - delta2
            c = rc + weight * total
            if not np.isfinite(c):
                continue
            end = i + sign * sh
            if c < new[end, j]:
                new[end, j] = c
                new_origin[end, j] = reach_origin[i, j]
    return new, new_origin


def warped_leg_length(
    sig: Signature,
    prep: PreparedWalk,
    leg: Segment,
    match: Match,
    alpha_hat: float,
    s: LocalizerSettings,
) -> float | None:
    """Metres the leg spans along the signature on its most likely warped path (see the module
    docstring), or None when no path fits (the leg longer than the signature at every α, or only
    across missing cells).  ``match`` is the leg's one-α match in its direction (its start, C, h, f̄₁)."""
    t_k, d_k = distance_knots(leg, prep.steps)
    own = segment_samples(prep, leg)  # the leg's own samples, not the whole walk's, for every resampling
    t_own, mag_own = prep.time_s[own], np.ascontiguousarray(prep.mag[own])
    total = float(d_k[-1])
    if total <= 0 or alpha_hat <= 0:
        return None
    pieces = max(1, int(round(alpha_hat * total / PIECE_M)))
    edges = np.linspace(0.0, total, pieces + 1)
    step = sig.cell_length_m / sig.subcell
    n_pos = sig.z_nav.shape[0]
    x = sig.position_m(np.arange(n_pos))
    pred = sig.z_nav @ match.C.T + match.h  # y ≈ C z + h (eq. (1)) at every fine sample
    sign = 1 if match.direction == Direction.RIGHT else -1
    ratios = np.arange(1.0 - SPAN, 1.0 + SPAN + RATIO_STEP / 2, RATIO_STEP)
    n_r = ratios.size
    f_scale = max(float(match.f1), 1e-12)
    delta2 = HUBER_K**2 * f_scale
    weight = s.tracking.track_independence
    # costs in units of ‖r‖²: −log L ≈ 3 ‖r‖² / (2 f̄₁) per independent point, ½ z² per prior term
    lam = f_scale / 3.0
    move = lam * ((ratios[:, None] - ratios[None, :]) / s.refinement.warp_sigma) ** 2  # (from, to)
    cost = np.full((n_pos, n_r), np.inf)
    near = np.abs(x - match.start_m) <= FREE_START_M + 1e-9
    cost[near] = lam * ((ratios - 1.0) / FIRST_SIGMA) ** 2
    origin = np.broadcast_to(np.arange(n_pos)[:, None], (n_pos, n_r)).copy()
    pred = np.ascontiguousarray(pred)
    for p in range(pieces):
        if p:
            reach, reach_origin = _random_walk_step(cost, origin, move)
        else:
            reach, reach_origin = cost, origin
        # every ratio's points of this piece resampled at once (one interpolation, not one per ratio)
        d_piece = edges[p + 1] - edges[p]
        a = alpha_hat * ratios
        count = (np.floor(a * d_piece / step + 1e-9) + 1).astype(np.int64)
        shift = np.round(a * d_piece / step).astype(np.int64)
        first = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
        at = np.concatenate([edges[p] + np.arange(c) * step / aj for c, aj in zip(count, a, strict=True)])
        y = sample_field(t_own, mag_own, np.interp(at, d_k, t_k))
        cost, origin = _piece(reach, reach_origin, y, first, count, shift, pred, sign, weight, delta2)
    if not np.isfinite(cost).any():
        return None
    end_at, ratio_at = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return float(abs(x[end_at] - x[origin[end_at, ratio_at]]))
