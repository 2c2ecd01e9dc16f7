"""The proposed localization algorithm, Section 5, over a whole walk: each segment placed in turn
(:func:`localizer.placement.place`: the initialisation (14), the direction test (19)–(20) and the search
(21), γ4), the estimator's state initialised (Section 5.1) and fused (eq. (22)) with each fix.

Entry point: :func:`localize`.  magloc's additions live in their own modules and are switched on by the
settings: joins (:mod:`localizer.joins`), tracking (:mod:`localizer.tracking`), the refits after the
last segment (:mod:`localizer.refits`).  Settings (:class:`~localizer.settings.LocalizerSettings`), the
walk's preparation (:mod:`localizer.prepare`) and the results (:mod:`localizer.results`) too.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from sessions.model import Survey, Walk

from . import refits, tracking
from .errors import LocalizerError
from .hard_iron import survey_field_shape
from .joins import with_joins
from .placement import Context, Placement, gyro_turned_since_fix
from .prepare import PreparedWalk, prepare_walk, resample_signature, segment_bz
from .results import EstimatorState, Localization, SegmentResult
from .search import Direction, Match, Signature, prepare_signature, rotation_about
from .segments import Segment
from .settings import DistanceAlpha, LocalizerSettings, MissingCells
from .units import field_scale

__all__ = ["EstimatorState", "Localization", "SegmentResult", "localize", "prepare_walk"]

log = logging.getLogger(__name__)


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
    z = survey.signature_nav / survey_scale
    if np.all(~np.isfinite(z)):
        raise LocalizerError("the survey has no surveyed cell")
    missing = survey.missing_cells
    if missing:
        if s.matching.missing_cells == MissingCells.MASK:
            log.warning(
                "survey cells %s are missing: segments over them are matched on the other cells", missing
            )
        else:
            log.warning(
                "survey cells %s are missing: segments are never matched over them%s",
                missing,
                " (tracking may still place one there by the walk's continuity)" if s.tracking.track else "",
            )
    G = s.matching.cell_length_m or survey.cell_length_m
    if not math.isclose(G, survey.cell_length_m):
        z = resample_signature(z, survey.cell_length_m, G)
    sig = prepare_signature(z, G, s.matching.subcell, s.matching.edge_cells)
    z_mean = np.nanmean(z, axis=0)
    return run_walk(sig, z_mean, survey_field_shape(z), walk, s, scale, survey_name, walk_name)


def run_walk(
    sig: Signature,
    z_mean: np.ndarray,
    field_shape: tuple[float, float],
    walk: Walk,
    s: LocalizerSettings,
    scale: float,
    survey_name: str,
    walk_name: str,
) -> Localization:
    """Section 5 over a walk against a prepared signature (one corridor, or a floor's corridors back to
    back with :func:`localizer.search.floor_signature`); ``z_mean`` is the mean signature of (19)–(20)
    (one row per corridor on a floor)."""
    G = sig.cell_length_m
    unit = walk.mag_unit
    prep = prepare_walk(walk, scale, s, field_shape)
    shortest = s.resolved_gamma3() * s.matching.alpha_min  # a full-length segment walked at α_min, metres
    if math.floor(shortest / G + 1e-9) + 1 < s.matching.min_points:
        log.warning(
            "segments of %.1f m (γ3 at α_min) give fewer than min_points = %d points of %.2f m: with a low α̂ "
            "every segment may be '?'; use a longer --segment-length",
            shortest,
            s.matching.min_points,
            G,
        )
    corridor_m = (sig.n_cells - 1) * G if sig.graph is None else (float(sig.graph.length_m.max()) - G)
    default_length = (
        s.segmentation.segment_length_m is None and s.segmentation.gamma3 is None
    )  # Table 2's γ3, not chosen by the user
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
    ctx = Context(sig, prep, grid, z_mean, state, s, results)
    pending_alpha: list[int] = []  # segments whose distance waits for the first α̂

    sure_below = s.matching.gamma4 if sig.graph is not None else None  # losing the track: stricter on a floor
    for seg in prep.segments:
        bz = segment_bz(prep, seg, s)
        prior = tracking.state_prior(state, results, s, gyro_turned_since_fix(state, prep, seg.t_start_s))
        placed = with_joins(ctx, seg, bz, prior)
        if prior is not None:  # tracking: does the field alone contradict the prediction?
            free = with_joins(ctx, seg, bz, None)
            if tracking.track_lost(placed, free, prior, s.tracking.track_lost_margin, sure_below, sig):
                placed = replace(free, track_lost=True)
                state.initialized = False  # the fixes before were wrong: start again from this one (5.1)
            elif tracking.own_fix_better(placed, free, prior, s.tracking.track_lost_margin, sig):
                placed = free
        if placed.located and placed.match is not None:
            if not state.initialized:
                for i in pending_alpha:
                    results[i] = _with_distance(results[i], placed.match.alpha)
                pending_alpha.clear()
            _fuse(state, placed.match, bz)
            _heading(state, placed.match, sig, prep, seg)
        elif state.initialized:
            state.since_fix_m += seg.length_m(state.alpha_hat)
        results.append(_segment_result(seg, prep, sig, s, state, placed, bz, scale))
        if not state.initialized:
            pending_alpha.append(len(results) - 1)

    if s.tracking.track and state.initialized:
        results = tracking.backward_pass(results, prep, sig, s, state, scale)
    alpha_final, alpha_baseline_m = state.alpha_hat, 0.0
    if s.refinement.baseline_alpha and state.initialized:
        alpha_b, length = refits.baseline_alpha(results, state.alpha_hat)
        if alpha_b is not None and length >= 20.0:
            alpha_final, alpha_baseline_m = alpha_b, length
    if s.refinement.run_alpha and state.initialized:
        alpha_r, length = refits.run_alpha(results, prep, sig, s, state)
        if alpha_r is not None:
            alpha_final, alpha_baseline_m = alpha_r, length
    if s.refinement.route_alpha and sig.graph is not None and state.initialized:
        alpha_g, length = refits.route_alpha(results, sig, state.alpha_hat)
        if alpha_g is not None:
            alpha_final, alpha_baseline_m = alpha_g, length
    h_final = state.h_hat.copy()
    if s.refinement.joint_hard_iron and state.initialized:
        joint = refits.joint_hard_iron(results, min_points=s.matching.min_points)
        if joint is not None:
            h_final = joint
    if s.refinement.distance_alpha == DistanceAlpha.FINAL and state.initialized:
        results = [_with_distance(r, alpha_final) for r in results]
    return Localization(
        survey_name,
        walk_name,
        sig.n_cells,
        G,
        s,
        unit,
        scale,
        results,
        prep.steps,
        state,
        sig,
        alpha_final=alpha_final,
        alpha_baseline_m=alpha_baseline_m,
        h_final=h_final,
        hard_iron_body=None if prep.hard_iron_body is None else prep.hard_iron_body * scale,
        heading_rad=prep.heading_rad,
    )


def _fuse(state: EstimatorState, match: Match, bz: np.ndarray) -> None:
    """Initialise (Section 5.1) or fuse (eq. (22)) the estimator's state with a located segment."""
    # eq. (16) keeps Ĉ for walking right; eq. (17): a leftward fix is C(b_z, π) Ĉ
    C_right = match.C if match.direction == Direction.RIGHT else rotation_about(bz, math.pi) @ match.C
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
    state.last_direction = match.direction
    state.since_fix_m = 0.0


def _heading(state: EstimatorState, match: Match, sig: Signature, prep: PreparedWalk, seg: Segment) -> None:
    """On a floor: the walker's heading on the plan in a located segment, and the gyroscope's then."""
    graph = sig.graph
    if graph is None or graph.heading_rad is None or prep.heading_rad is None:
        return
    left = match.direction == Direction.LEFT
    state.heading_rad = float(graph.heading_rad[match.first_index]) + (math.pi if left else 0.0)
    mid = 0.5 * (seg.t_start_s + seg.t_end_s)
    state.gyro_heading_rad = float(np.interp(mid, prep.time_s, prep.heading_rad))


def _segment_result(
    seg: Segment,
    prep: PreparedWalk,
    sig: Signature,
    s: LocalizerSettings,
    state: EstimatorState,
    placed: Placement,
    bz: np.ndarray,
    scale: float,
) -> SegmentResult:
    """One row of Tables 3/4 from a segment's placement and the state after it."""
    alpha_for_distance = (
        state.alpha_hat if state.initialized else 0.5 * (s.matching.alpha_min + s.matching.alpha_max)
    )
    match = placed.match
    fix = match if placed.located else None
    turning = prep.steps.turning
    return SegmentResult(
        index=seg.index,
        t_start_s=seg.t_start_s,
        t_end_s=seg.t_end_s,
        steps=seg.n_steps,
        distance_m=seg.length_m(alpha_for_distance),
        located=placed.located,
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
        rejected_because=placed.reason,
        direction_change=seg.cut_reason.is_turn
        or bool(turning is not None and turning[seg.first_step : seg.stop_step].any()),
        method=placed.method,
        joined_to=placed.joined_to,
        track_lost=placed.track_lost,
        cut_reason=seg.cut_reason,
        peak_sum=seg.peak_sum,
        f1=match.f1 if match is not None else None,
        f2=match.f2 if match is not None else None,
        n_points=match.n_points if match is not None else placed.n_points,
        C=match.C if match is not None else None,
        match=match,
        bz=bz,
    )


def _with_distance(r: SegmentResult, alpha: float) -> SegmentResult:
    return replace(r, distance_m=float(alpha * r.peak_sum))
