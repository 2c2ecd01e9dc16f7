"""The proposed localization algorithm, Section 5: initialisation (14), direction determination
(16)–(20), the per-segment search (21) and the fusion of α and h (22) — plus magloc's joins and tracking.

Entry point: :func:`localize`.  Settings (:class:`~localizer.settings.LocalizerSettings`), the walk's
preparation (:mod:`localizer.prepare`) and the results (:mod:`localizer.results`: the estimator's state
:class:`EstimatorState`, per-segment diagnostics :class:`SegmentResult`) live in their own modules.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from sessions.model import Survey, Walk

from .errors import LocalizerError
from .prepare import PreparedWalk, prepare_walk, resample_segment, resample_signature, segment_bz
from .results import EstimatorState, Localization, SegmentResult
from .search import (
    DIRECTIONS,
    Match,
    Signature,
    levelling_rotation,
    prepare_signature,
    rotation_about,
    search,
)
from .segments import Segment, span
from .settings import LocalizerSettings
from .units import field_scale

__all__ = ["EstimatorState", "Localization", "SegmentResult", "localize", "prepare_walk"]

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------------------- the algorithm


class Prior(NamedTuple):
    """Tracking: a Gaussian prior on where the segment starts (``at='start'``) or ends ('end'), metres."""

    mu: float
    sigma: float
    at: str = "start"


def _run_search(
    sig: Signature,
    prep: PreparedWalk,
    seg: Segment,
    alphas: np.ndarray,
    bz: np.ndarray,
    settings: LocalizerSettings,
    directions: tuple[str, ...],
    track: Prior | None,
) -> Match | None:
    ys = resample_segment(prep, seg, alphas, sig.cell_length_m)
    R = np.eye(3)
    bz_fit = bz
    if settings.fit == "yaw" and not prep.levelled:
        R = levelling_rotation(bz)
        ys = [y @ R.T for y in ys]
        bz_fit = np.array([0.0, 0.0, 1.0])
    prior = None if track is None else _track_prior(sig, track)
    at = "start" if track is None else track.at
    m = search(sig, ys, alphas, bz_fit, settings, directions, prior=prior, prior_at=at)
    if m is None:
        return None
    if settings.refine_alpha:
        step = settings.alpha_step
        fine = m.alpha + step * np.linspace(-1.0, 1.0, 21)
        fine = fine[(fine >= settings.alpha_min - 1e-12) & (fine <= settings.alpha_max + 1e-12)]
        ys_f = [y @ R.T for y in resample_segment(prep, seg, fine, sig.cell_length_m)]
        m2 = search(sig, ys_f, fine, bz_fit, settings, (m.direction,), prior=prior, prior_at=at)
        if m2 is not None and m2.f1 <= m.f1:
            m = m2
    if settings.fit == "yaw" and not prep.levelled:  # back from the levelled frame to the body frame
        m = Match(
            m.alpha,
            m.direction,
            m.first_index,
            m.start_m,
            m.end_m,
            m.n_points,
            m.f1,
            m.f2,
            m.g,
            R.T @ m.C,
            R.T @ m.h,
            m.y_body @ R,
            m.z_nav,
            m.cost_by_position,
        )
    return m


def _track_prior(sig: Signature, track: Prior) -> np.ndarray:
    """Quadratic penalty over walking-start (or end) positions: ((x − μ) / σ)², scaled inside the search."""
    x = sig.position_m(np.arange(sig.z_nav.shape[0]))
    return ((x - track.mu) / track.sigma) ** 2


def _direction_test(
    m_y: np.ndarray, z_mean: np.ndarray, C_right: np.ndarray, h: np.ndarray, bz: np.ndarray, gamma5: float
) -> str | None:
    """Eqs. (19)–(20) (with the sign of ĥ corrected): 'right', 'left' or None (undetermined)."""
    turn = rotation_about(
        bz, math.pi
    )  # C(b_z, π), eq. (17); eq. (15) right and eq. (18) left hypotheses with z_mean, y_mean
    e_right = float(np.linalg.norm(m_y - C_right @ z_mean - h))  # eq. (19)
    e_left = float(np.linalg.norm(m_y - turn @ C_right @ z_mean - h))  # eq. (20)
    if e_right <= min(gamma5, e_left):
        return "right"
    if e_left <= min(gamma5, e_right):
        return "left"
    return None


@dataclass(frozen=True, eq=False)
class _Run:
    """What placing a segment needs besides the segment: the signature, the prepared walk, the α grid,
    the mean signature of (19)–(20), the estimator's state and settings, and the results so far."""

    sig: Signature
    prep: PreparedWalk
    grid: np.ndarray
    z_mean: np.ndarray
    state: EstimatorState
    settings: LocalizerSettings
    results: list[SegmentResult]


def localize(
    survey: Survey,
    walk: Walk,
    settings: LocalizerSettings | None = None,
    *,
    survey_name: str = "",
    walk_name: str = "",
) -> Localization:
    """Run the paper's algorithm on one walk against one survey."""
    s = (settings or LocalizerSettings.belt()).validate()
    survey_scale, scale = field_scale(survey, walk)
    unit = walk.mag_unit
    z = survey.signature_nav / survey_scale
    if np.all(~np.isfinite(z)):
        raise LocalizerError("the survey has no surveyed cell")
    missing = survey.missing_cells
    if missing:
        if s.missing_cells == "mask":
            log.warning(
                "survey cells %s are missing: segments over them are matched on the other cells", missing
            )
        else:
            log.warning(
                "survey cells %s are missing: segments are never matched over them%s",
                missing,
                " (tracking may still place one there by the walk's continuity)" if s.track else "",
            )
    G = s.cell_length_m or survey.cell_length_m
    if not math.isclose(G, survey.cell_length_m):
        z = resample_signature(z, survey.cell_length_m, G)
    sig = prepare_signature(z, G, s.subcell, s.edge_cells)
    z_mean = np.nanmean(z, axis=0)
    prep = prepare_walk(walk, scale, s)
    shortest = s.resolved_gamma3() * s.alpha_min  # a full-length segment walked at α_min, metres
    if math.floor(shortest / G + 1e-9) + 1 < s.min_points:
        log.warning(
            "segments of %.1f m (γ3 at α_min) give fewer than min_points = %d points of %.2f m: with a low α̂ "
            "every segment may be '?'; use a longer --segment-length",
            shortest,
            s.min_points,
            G,
        )
    corridor_m = (sig.n_cells - 1) * G
    default_length = s.segment_length_m is None and s.gamma3 is None  # Table 2's γ3, not chosen by the user
    if default_length and corridor_m > 0 and shortest > 0.5 * corridor_m:
        log.warning(
            "segments of %.1f m or more (Table 2's γ3 at α_min) on a corridor of %.1f m between its end "
            "cells: few windows to tell apart, so many segments may be '?' or misplaced; "
            "--segment-length of about a quarter of the corridor with --track usually places more",
            shortest,
            corridor_m,
        )
    grid = np.array(s.alpha_grid())
    state = EstimatorState()
    results: list[SegmentResult] = []
    run = _Run(sig, prep, grid, z_mean, state, s, results)
    pending_alpha: list[int] = []  # segments whose distance waits for the first α̂

    for seg in prep.segments:
        bz = segment_bz(prep, seg, s)
        prior = _state_prior(state, results, s)
        match, method, reason, n_points = _placed(run, seg, bz, prior)
        if prior is not None:  # tracking: does the field alone contradict the prediction?
            free, free_method, free_reason, _ = _placed(run, seg, bz, None)
            if _track_lost(match, reason, free, free_reason, prior, s.track_lost_margin):
                match, method, reason = free, f"{free_method}, track lost", None
                state.initialized = False  # the fixes before were wrong: start again from this one (5.1)
        located = match is not None and reason is None
        if located and match is not None:
            if not state.initialized:
                for i in pending_alpha:
                    results[i] = _with_distance(results[i], match.alpha)
                pending_alpha.clear()
            _fuse(state, match, bz)
        elif state.initialized:
            state.since_fix_m += seg.length_m(state.alpha_hat)
        results.append(
            _segment_result(seg, prep, sig, s, state, match, located, method, reason, n_points, bz, scale)
        )
        if not state.initialized:
            pending_alpha.append(len(results) - 1)

    if s.track and state.initialized:
        results = _backward_pass(results, prep, sig, s, state, scale)
    state.alpha_final = state.alpha_hat
    if s.baseline_alpha and state.initialized:
        alpha_b, length = baseline_alpha(results, state.alpha_hat)
        if alpha_b is not None and length >= 20.0:
            state.alpha_final, state.alpha_baseline_m = alpha_b, length
    if s.run_alpha and state.initialized:
        alpha_r, length = run_alpha(results, prep, sig, s, state)
        if alpha_r is not None:
            state.alpha_final, state.alpha_baseline_m = alpha_r, length
    state.h_final = state.h_hat.copy()
    if s.joint_hard_iron and state.initialized:
        joint = joint_hard_iron(results, min_points=s.min_points)
        if joint is not None:
            state.h_final = joint
    if s.distance_alpha == "final" and state.initialized:
        results = [_with_distance(r, state.alpha_final) for r in results]
    return Localization(
        survey_name, walk_name, sig.n_cells, G, s, unit, scale, results, prep.steps, state, sig
    )


def _track_lost(
    tracked: Match | None,
    reason: str | None,
    free: Match | None,
    free_reason: str | None,
    prior: Prior,
    margin: float,
) -> bool:
    """Tracking has lost the walker when the segment's own fix (no prior) is located and either the fix
    under the prior is not, or the two are more than 3 σ apart and the own fix is clearly the more
    confident (g lower by ``margin``; the prior lowers g, so the field contradicts the prediction)."""
    if free is None or free_reason is not None:
        return False
    if tracked is None or reason is not None:
        return True
    return abs(free.start_m - tracked.start_m) > 3.0 * prior.sigma and free.g + margin < tracked.g


def _state_prior(state: EstimatorState, results: list[SegmentResult], s: LocalizerSettings) -> Prior | None:
    """Tracking: the next segment starts where the last fix ended, ± σ growing with the distance since."""
    if not (s.track and state.initialized and state.last_end_m is not None):
        return None
    sigma = s.track_sigma_m + 0.05 * state.since_fix_m
    return Prior(state.last_end_m, sigma + _unplaced_spread(results))


def _place(
    run: _Run, seg: Segment, bz: np.ndarray, track: Prior | None
) -> tuple[Match | None, str, str | None, int]:
    """Section 5 for one segment: '?' if too short; else the initialisation (14) before the first fix, or
    the direction test (19)–(20) and the search (21) after it (back to (14) when undetermined); then γ4.
    Returns (match, method, why it is not located or None, N_seg at the α checked)."""
    sig, prep, grid, z_mean, state, s = run.sig, run.prep, run.grid, run.z_mean, run.state, run.settings
    G = sig.cell_length_m
    alpha_check = state.alpha_hat if state.initialized else s.alpha_max
    n_points = int(math.floor(seg.length_m(alpha_check) / G + 1e-9)) + 1
    if n_points < s.min_points:
        return None, "", f"too short: {n_points} points < min_points {s.min_points}", n_points
    if not state.initialized:
        method = "init (14)"
        match = _run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track)  # eq. (14)
    else:
        C_ref = state.C_right if s.direction_reference == "last" else state.C_right_first
        h_ref = state.h_hat if s.direction_reference == "last" else state.h_first
        y_mean = resample_segment(prep, seg, np.array([state.alpha_hat]), G)[0].mean(axis=0)
        direction = _direction_test(y_mean, z_mean, C_ref, h_ref, bz, s.gamma5)
        if direction is not None:
            method = "direction (19)/(20) + (21)"
            match = _run_search(sig, prep, seg, grid, bz, s, (direction,), track)  # eq. (21)
        else:
            method = "fallback (14)"
            match = _run_search(sig, prep, seg, grid, bz, s, DIRECTIONS, track)  # eq. (14) again
    reason = None
    if match is None:
        reason = "no candidate passes the attitude gate (7)" if s.fit == "full" else "no candidate fits"
        edge = s.edge_cells if s.subcell > 1 else 0.0
        shortest, corridor = seg.length_m(s.alpha_min), (sig.n_cells - 1 + 2 * edge) * G
        if shortest > corridor + 1e-9:  # no placement exists at all: say why, not just "no candidate"
            reason = (
                f"longer than the surveyed corridor: {shortest:.1f} m at alpha_min > {corridor:.1f} m "
                "it offers between its end cells"
            )
    elif match.g > s.gamma4:
        reason = f"g = {match.g:.3f} > gamma4 = {s.gamma4}"
    return match, method, reason, n_points


def _placed(
    run: _Run, seg: Segment, bz: np.ndarray, prior: Prior | None
) -> tuple[Match | None, str, str | None, int]:
    """:func:`_place`, then — with ``join_doubtful_g`` set — a doubtful, rejected or short segment
    matched again joined to its neighbour (:func:`_joined`)."""
    s = run.settings
    match, method, reason, n_points = _place(run, seg, bz, prior)
    if s.join_doubtful_g is None:
        return match, method, reason, n_points
    short = seg.peak_sum < s.join_short_fraction * s.resolved_gamma3()  # too short alone may still join
    if short or match is None or reason is not None or match.g > s.join_doubtful_g:
        doubted = None if short or reason is not None else match
        joined = _joined(run, seg, bz, doubted, prior)
        if joined is not None:
            (match, method), reason = joined, None
    return match, method, reason, n_points


def _joined(
    run: _Run, seg: Segment, bz: np.ndarray, match: Match | None, prior: Prior | None
) -> tuple[Match, str] | None:
    """A doubtful or short segment matched again joined to its straight neighbour — the next segment
    when the walk goes on straight after it, else the previous one — since a longer stretch of field is
    more distinctive.  The segment's own placement is read off the joined fix: it starts where the join
    starts (or ends where the join ends), at the joined fix's α and direction.  Returns (match, method)
    when the joined fix is located and, for a doubtful one, more confident than ``match``; else None."""
    s = run.settings
    k = seg.index - 1
    segs = run.prep.segments
    steps = run.prep.steps
    if seg.cut_reason == "length (13)" and k + 1 < len(segs):
        nb, forward = segs[k + 1], True
        union = span(steps, seg, nb)
    elif k > 0 and segs[k - 1].cut_reason == "length (13)":
        nb, forward = segs[k - 1], False
        union = span(steps, nb, seg)
    else:
        return None
    if not forward and prior is not None:  # the join starts where the previous segment did
        prev = run.results[k - 1]
        prior = Prior(prev.start_m, s.track_sigma_m) if prev.start_m is not None else None
    joint, method, reason, _ = _place(run, union, bz, prior)
    if joint is None or reason is not None or (match is not None and joint.g >= match.g):
        return None
    sign = 1.0 if joint.direction == "right" else -1.0
    start = joint.start_m if forward else joint.end_m - sign * seg.length_m(joint.alpha)
    own = _run_search(
        run.sig, run.prep, seg, np.array([joint.alpha]), bz, s, (joint.direction,), Prior(start, 0.25)
    )
    if own is None:  # a single point: nothing to fit, so the joined fix's point at its place stands for it
        own = _one_point(run.sig, joint, start, seg.length_m(joint.alpha), 0 if forward else -1)
    # its own points place it; α, C and h are the joined fix's (far better determined over the join)
    own = replace(own, g=joint.g, f1=joint.f1, f2=joint.f2, C=joint.C, h=joint.h)
    return own, f"{method}, joined to segment {nb.index}"


def _one_point(sig: Signature, joint: Match, start_m: float, length_m: float, i: int) -> Match:
    """The placement of a one-point segment read off a joined fix: its point is the join's point ``i``
    (first or last in walking order); α, C, h, f̄ and g are the join's."""
    sign = 1.0 if joint.direction == "right" else -1.0
    k = int(round((start_m / sig.cell_length_m - 0.5) * sig.subcell + sig.lead))
    return replace(
        joint,
        first_index=k,
        start_m=start_m,
        end_m=start_m + sign * length_m,
        n_points=1,
        y_body=joint.y_body[[i]],
        z_nav=joint.z_nav[[i]],
    )


def _fuse(state: EstimatorState, match: Match, bz: np.ndarray) -> None:
    """Initialise (Section 5.1) or fuse (eq. (22)) the estimator's state with a located segment."""
    # eq. (16) keeps Ĉ for walking right; eq. (17): a leftward fix is C(b_z, π) Ĉ
    C_right = match.C if match.direction == "right" else rotation_about(bz, math.pi) @ match.C
    if not state.initialized:
        state.initialized = True
        state.alpha_hat, state.h_hat, state.P = match.alpha, match.h.copy(), match.g  # Section 5.1
        state.C_right_first, state.h_first = C_right, match.h.copy()
    else:
        g, P = match.g, state.P  # eq. (22): α̂, ĥ weighted by the other's confidence, P as in a filter
        state.alpha_hat = (g * state.alpha_hat + P * match.alpha) / (P + g)
        state.h_hat = (g * state.h_hat + P * match.h) / (P + g)
        state.P = P * g / (P + g)
    state.C_right = C_right
    state.last_end_m = match.end_m
    state.since_fix_m = 0.0


def _segment_result(
    seg: Segment,
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    match: Match | None,
    located: bool,
    method: str,
    reason: str | None,
    n_points: int,
    bz: np.ndarray,
    scale: float,
) -> SegmentResult:
    """One row of Tables 3/4 from a segment's placement and the state after it."""
    alpha_for_distance = state.alpha_hat if state.initialized else 0.5 * (s.alpha_min + s.alpha_max)
    fix = match if located else None
    turning = prep.steps.turning
    return SegmentResult(
        index=seg.index,
        t_start_s=seg.t_start_s,
        t_end_s=seg.t_end_s,
        steps=seg.n_steps,
        distance_m=seg.length_m(alpha_for_distance),
        located=located,
        start_cell=int(sig.cell_of(fix.start_m)) if fix is not None else None,
        end_cell=int(sig.cell_of(fix.end_m)) if fix is not None else None,
        start_m=fix.start_m if fix is not None else None,
        end_m=fix.end_m if fix is not None else None,
        direction=fix.direction if fix is not None else None,
        alpha=match.alpha if match is not None else None,
        alpha_hat=state.alpha_hat,
        h=match.h * scale if match is not None else None,
        h_hat=state.h_hat * scale,
        g=match.g if match is not None else None,
        P=state.P if state.initialized else None,
        rejected_because=reason,
        direction_change=seg.cut_reason in ("direction (12)", "turn (gyro)")
        or bool(turning is not None and turning[seg.first_step : seg.stop_step].any()),
        method=method,
        cut_reason=seg.cut_reason,
        peak_sum=seg.peak_sum,
        f1=match.f1 if match is not None else None,
        f2=match.f2 if match is not None else None,
        n_points=match.n_points if match is not None else n_points,
        C=match.C if match is not None else None,
        match=match,
        bz=bz,
    )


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
    turns = [np.eye(3) if r.direction == "right" else rotation_about(r.bz, math.pi) for r in fixes]  # type: ignore[arg-type]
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
        sign = 1.0 if r.direction == "right" else -1.0
        current.append((float(cum[i]), sign * r.start_m))
        last_dir, turned = r.direction, r.direction_change
    if len(current) >= 2:
        runs.append(current)
    alpha = None
    for _ in range(3):
        if not runs:
            return None, 0.0
        num = den = 0.0
        for run in runs:
            c = np.array([p[0] for p in run])
            x = np.array([p[1] for p in run])
            num += float(np.sum((c - c.mean()) * (x - x.mean())))
            den += float(np.sum((c - c.mean()) ** 2))
        if den <= 0:
            return None, 0.0
        alpha = num / den
        if not (0.5 * alpha_hat < alpha < 1.5 * alpha_hat):
            return None, 0.0
        kept = []
        for run in runs:
            c = np.array([p[0] for p in run])
            x = np.array([p[1] for p in run])
            resid = x - x.mean() - alpha * (c - c.mean())
            good = [p for p, e in zip(run, resid, strict=True) if abs(e) <= tolerance_m]
            if len(good) >= 2:
                kept.append(good)
        if kept == runs:
            break
        runs = kept
    if alpha is None or not runs:
        return None, 0.0
    length = sum(alpha * (run[-1][0] - run[0][0]) for run in runs)
    return alpha, float(length)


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
    Returns (length-weighted mean α or None, total run length in metres)."""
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
    step = s.alpha_step / 10.0
    alphas = np.arange(state.alpha_hat * 0.8, state.alpha_hat * 1.2 + step / 2, step)
    alphas = alphas[(alphas >= s.alpha_min - 1e-12) & (alphas <= s.alpha_max + 1e-12)]
    num = den = 0.0
    for run in runs:
        first, last = results[run[0]], results[run[-1]]
        if len(run) < 2 or first.start_m is None or first.direction is None:
            continue
        seg = span(prep.steps, prep.segments[run[0]], prep.segments[run[-1]])
        length = seg.length_m(state.alpha_hat)
        if length < min_length_m:
            continue
        bz = first.bz if first.bz is not None else np.array([0.0, 0.0, 1.0])
        prior = Prior(first.start_m, s.track_sigma_m)
        m = _run_search(sig, prep, seg, alphas, bz, s, (first.direction,), prior)
        if m is None or m.g > s.gamma4:
            continue
        num += m.alpha * length
        den += length
        del last
    if den <= 0:
        return None, 0.0
    return num / den, den


def _backward_pass(
    results: list[SegmentResult],
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    scale: float,
) -> list[SegmentResult]:
    """Tracking, backwards: a segment followed by a fix, with no turn between them, that was rejected for
    its confidence — or located where it does not end near that fix's start (more than 3 σ away: a wrong
    fix) — is searched again in the fix's direction with a prior placing its end at the fix's start (the
    filter run backwards over the cells).  The new placement replaces the old one if its g passes γ4."""
    out = list(results)
    for i in range(len(out) - 2, -1, -1):
        r = out[i]
        nxt = out[i + 1]
        if r.match is None or not nxt.located or nxt.start_m is None or nxt.direction is None:
            continue
        if r.direction_change:
            continue
        if r.located:
            if r.end_m is None or r.direction != nxt.direction:
                continue
            if abs(r.end_m - nxt.start_m) <= 3.0 * s.track_sigma_m:
                continue  # consistent with the next fix
        seg = prep.segments[i]
        bz = r.bz if r.bz is not None else np.array([0.0, 0.0, 1.0])
        # its length is known too: α within ±5 % of α̂ (a free α lets a wrong stretch of field fit)
        grid = np.array(s.alpha_grid())
        alphas = grid[np.abs(grid - state.alpha_hat) <= 0.05 * state.alpha_hat + 1e-12]
        if alphas.size == 0:
            alphas = np.array([state.alpha_hat])
        end_prior = Prior(nxt.start_m, s.track_sigma_m, "end")  # it ends where the next fix starts
        match = _run_search(sig, prep, seg, alphas, bz, s, (nxt.direction,), end_prior)
        if match is None or match.g > s.gamma4 or abs(match.end_m - nxt.start_m) > s.track_sigma_m:
            # the field will not meet the next fix; if that fix is confirmed by its own successor, the
            # walk's continuity places the segment (dead reckoning back from it), else it keeps its own
            if _anchored(out, i + 1, s.track_sigma_m):
                sign = 1.0 if nxt.direction == "right" else -1.0
                start = nxt.start_m - sign * seg.length_m(state.alpha_hat)
                length = sig.n_cells * sig.cell_length_m
                if -sig.cell_length_m <= start <= length + sig.cell_length_m:  # α̂ may be a little off
                    start = min(max(start, 0.0), length)
                    out[i] = _relocated(
                        r,
                        sig,
                        start,
                        nxt.start_m,
                        nxt.direction,
                        "tracking backwards (continuity: the field does not fit there)",
                        None,
                        scale,
                    )
            continue
        out[i] = _relocated(
            r, sig, match.start_m, match.end_m, match.direction, "tracking backwards", match, scale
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
    direction: str,
    method: str,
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


def _with_distance(r: SegmentResult, alpha: float) -> SegmentResult:
    return replace(r, distance_m=float(alpha * r.peak_sum))
