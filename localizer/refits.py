"""magloc's refits after the last segment (not in the paper): α from the baselines between fixes
(``baseline_alpha``) or from whole straight runs matched again (``run_alpha``), and one hard-iron offset
fitted to every located segment together (``joint_hard_iron``)."""

from __future__ import annotations

import math

import numpy as np

from . import alpha_refit
from .prepare import PreparedWalk
from .results import EstimatorState, SegmentResult
from .search import Direction, Signature, rotation_about
from .settings import AlphaRefit, LocalizerSettings
from .tracking import apart_m


def joint_hard_iron(
    results: list[SegmentResult], iterations: int = 20, min_points: int = 2
) -> np.ndarray | None:
    """One C_right and one h fitted to every located segment's points (a.u.): y = C z + h walking right,
    y = C(b_z, π) C z + h walking left (eqs. (1), (17)); alternating Kabsch (no offset) and the mean
    residual.  Returns h (a.u.) or None when fewer than two segments are located."""
    fixes = [
        r
        for r in results
        if r.located and r.match is not None and r.bz is not None and len(r.match.y_body) >= min_points
    ]
    if len(fixes) < 2:
        return None
    turns = [np.eye(3) if r.direction == Direction.RIGHT else rotation_about(r.bz, math.pi) for r in fixes]  # type: ignore[arg-type]
    surveyed = [np.all(np.isfinite(r.match.z_nav), axis=1) for r in fixes]  # type: ignore[union-attr]
    ys = [r.match.y_body[k] for r, k in zip(fixes, surveyed, strict=True)]  # type: ignore[union-attr]
    zs = [r.match.z_nav[k] for r, k in zip(fixes, surveyed, strict=True)]  # type: ignore[union-attr]
    w = [np.full(len(y), 1.0 / len(y)) for y in ys]  # every segment counts alike
    h = np.mean([r.match.h for r in fixes], axis=0)  # type: ignore[union-attr]
    C = np.eye(3)
    for _ in range(iterations):
        a = np.vstack([(T @ (y - h).T).T for T, y in zip(turns, ys, strict=True)])  # = C z
        b = np.vstack(zs)
        ww = np.concatenate(w)
        S = (a * ww[:, None]).T @ b
        U, _, Vt = np.linalg.svd(S)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
        C = U @ D @ Vt
        res = np.vstack([y - (T @ C @ z.T).T for T, y, z in zip(turns, ys, zs, strict=True)])
        h_new = (res * ww[:, None]).sum(axis=0) / ww.sum()
        if np.linalg.norm(h_new - h) < 1e-7:
            h = h_new
            break
        h = h_new
    return h


def baseline_alpha(
    results: list[SegmentResult], alpha_hat: float, tolerance_m: float = 2.0
) -> tuple[float | None, float]:
    """α from the positions of the fixes along runs walked in one direction.

    Within a run of consecutive located segments in the same direction (no turn between them), the
    start of fix k lies at x₀ + s α c_k, with c_k the Σ y_a,max walked before it (eq. (10) summed) and
    s = ±1 the direction: one straight line per run, one slope α shared by all runs, fitted by least
    squares; fixes more than ``tolerance_m`` off the line are dropped (a wrong fix) and the fit redone.
    Returns (α or None, the total length of the runs used, metres).
    """
    cum = np.concatenate([[0.0], np.cumsum([r.peak_sum for r in results])])
    runs: list[list[tuple[float, float]]] = []
    current: list[tuple[float, float]] = []
    last_dir: str | None = None
    turned = False
    for i, r in enumerate(results):
        if not r.located or r.start_m is None:
            turned = turned or r.direction_change
            continue
        if r.direction != last_dir or turned:
            if len(current) >= 2:
                runs.append(current)
            current = []
        current.append((float(cum[i]), r.direction.sign * r.start_m))  # type: ignore[union-attr]
        last_dir, turned = r.direction, r.direction_change
    if len(current) >= 2:
        runs.append(current)
    alpha = None
    for _ in range(3):
        if not runs:
            return None, 0.0
        alpha = alpha_refit.pooled_slope(runs)
        if alpha is None or not (0.5 * alpha_hat < alpha < 1.5 * alpha_hat):
            return None, 0.0
        kept = alpha_refit.on_the_line(runs, alpha, tolerance_m)
        if kept == runs:
            break
        runs = kept
    if alpha is None or not runs:
        return None, 0.0
    length = sum(alpha * (run[-1][0] - run[0][0]) for run in runs)
    return alpha, float(length)


def route_alpha(
    results: list[SegmentResult],
    sig: Signature,
    alpha_hat: float,
    *,
    tolerance: float = 0.25,
    min_length_m: float = 20.0,
) -> tuple[float | None, float]:
    """On a floor: α from the distances over the floor's graph between consecutive fixes.

    Between the starts of two consecutive fixes the walker covered α times the Σ y_a,max of the segments
    from the first to the second, and — walking on, ~10 m apart — the shortest way between them over the
    graph (through junctions: ``tracking.apart_m``).  Pairs across a turn-round on one corridor (their
    directions differ: the walk went further than the graph distance) are left out, and so is every
    pair whose graph distance lies more than ``tolerance`` off α times its Σ y_a,max (a wrong fix, a
    detour); α is the ratio of the kept pairs' sums, starting from α̂ and found again from the pairs it
    keeps (up to four times).  Returns (α or None, metres it rests on): None below
    ``min_length_m`` or outside 0.5–1.5 α̂."""
    if sig.graph is None or sig.part is None:
        return None, 0.0
    cum = np.concatenate([[0.0], np.cumsum([r.peak_sum for r in results])])
    fixes = [i for i, r in enumerate(results) if alpha_refit.is_fix(r)]
    pairs = []
    for i, j in zip(fixes[:-1], fixes[1:], strict=True):
        a, b = results[i].match, results[j].match
        assert a is not None and b is not None  # fixes
        if sig.part[a.first_index] == sig.part[b.first_index] and a.direction != b.direction:
            continue  # a turn-round between them
        walked = float(cum[j] - cum[i])
        d = apart_m(sig, a, b)
        if walked > 0 and math.isfinite(d):
            pairs.append((d, walked))
    if not pairs:
        return None, 0.0
    d, walked = np.array(pairs).T
    alpha = alpha_hat
    keep = np.ones(d.size, dtype=bool)
    for _ in range(4):  # the pairs that α (first α̂) explains within the tolerance, α from them again
        kept = np.abs(d - alpha * walked) <= tolerance * alpha * walked
        if not kept.any():
            return None, 0.0
        alpha = float(d[kept].sum() / walked[kept].sum())
        if np.array_equal(kept, keep):
            break
        keep = kept
    length = float(d[keep].sum())
    if length < min_length_m or not (0.5 * alpha_hat < alpha < 1.5 * alpha_hat):
        return None, 0.0
    return alpha, length


def run_alpha(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    min_length_m: float = 20.0,
) -> tuple[float | None, float]:
    """α from runs of consecutive fixes in one direction, each re-matched as one long segment (eq. (21)
    over the run's steps, α on a grid of Δα/10 within ±20 % of α̂, a prior at the run's first start).
    Returns (length-weighted mean α or None, total run length in metres).  ``alpha_refit`` other than
    ``straight`` forms the runs through turns instead (:func:`localizer.alpha_refit.run_alpha_routed`)."""
    if s.refinement.alpha_refit != AlphaRefit.STRAIGHT:
        return alpha_refit.run_alpha_routed(results, prep, sig, s, state, min_length_m)
    runs: list[list[int]] = []
    for i, r in enumerate(results):
        prev = results[i - 1] if i else None
        joins = (
            r.located
            and prev is not None
            and prev.located
            and prev.direction == r.direction
            and not prev.direction_change
            and runs
            and runs[-1][-1] == i - 1
        )
        if joins:
            runs[-1].append(i)
        elif r.located:
            runs.append([i])
    return alpha_refit.rematch_runs(runs, results, prep, sig, s, state, min_length_m)
