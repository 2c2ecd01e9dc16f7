"""Comparing a localization with the truth stored in a walk (``magloc evaluate``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sessions.model import Walk

from .results import Localization


@dataclass(frozen=True)
class SegmentTruth:
    index: int
    located: bool
    start_cell: int | None
    true_start_cell: int | None
    start_error_m: float | None
    direction: str | None
    true_direction: str | None
    distance_m: float
    true_distance_m: float | None
    locatable: bool = True
    """False for a '?' segment too short to be located (fewer than min_points points)."""


@dataclass(frozen=True)
class WalkEvaluation:
    walk: str
    truth_kind: str
    note: str
    segments: list[SegmentTruth]
    true_total_distance_m: float | None
    total_distance_m: float
    alpha_hat: float | None
    alpha_true: float | None
    h_hat: list[float] | None
    h_true: list[float] | None

    def summary(self) -> dict[str, Any]:
        located = [s for s in self.segments if s.located]
        with_truth = [s for s in located if s.true_start_cell is not None]
        within_1 = sum(
            1 for s in with_truth if abs(int(s.start_cell or 0) - int(s.true_start_cell or 0)) <= 1
        )
        within_2m = sum(1 for s in with_truth if s.start_error_m is not None and abs(s.start_error_m) <= 2.0)
        dir_known = [s for s in located if s.true_direction is not None]
        dist_err = None
        if self.true_total_distance_m:
            dist_err = (
                100.0 * (self.total_distance_m - self.true_total_distance_m) / self.true_total_distance_m
            )
        alpha_err = None
        if self.alpha_true is not None and self.alpha_hat is not None and math.isfinite(self.alpha_hat):
            alpha_err = abs(self.alpha_hat - self.alpha_true)
        h_err = None
        if self.h_true is not None and self.h_hat is not None:
            h_err = float(np.linalg.norm(np.subtract(self.h_hat, self.h_true)))
        has_truth = any(s.true_start_cell is not None for s in self.segments)  # else: None, not 0
        return {
            "segments": len(self.segments),
            "locatable": sum(1 for s in self.segments if s.locatable),
            "located": len(located),
            "within_1_cell": within_1 if has_truth else None,
            "within_2_m": within_2m if has_truth else None,
            "direction_correct": (
                sum(1 for s in dir_known if s.direction == s.true_direction) if has_truth else None
            ),
            "distance_error_pct": dist_err,
            "alpha_error": alpha_err,
            "h_error": h_err,
        }

    def to_json(self) -> dict[str, object]:
        return {
            "walk": self.walk,
            "truth": self.truth_kind,
            "note": self.note,
            "segments": [s.__dict__ for s in self.segments],
            "summary": self.summary(),
            "total_distance_m": self.total_distance_m,
            "true_total_distance_m": self.true_total_distance_m,
        }


def true_positions(walk: Walk, loc: Localization, times_s: np.ndarray) -> tuple[np.ndarray | None, str, str]:
    """The true position at the given times, how it was obtained, and a note for the output."""
    truth = walk.truth
    if truth is None or truth.time_s is None or truth.position_m is None:
        return None, "none", "the walk stores no truth"
    if truth.kind == "endpoints" and len(truth.position_m) >= 2:
        # Interpolate linearly in step count between the known start and end.
        steps = loc.steps
        k = np.interp(times_s, steps.peak_time_s, np.arange(1, steps.count + 1), left=0.0, right=steps.count)
        start, end = float(truth.position_m[0]), float(truth.position_m[-1])
        pos = start + (end - start) * k / max(steps.count, 1)
        return pos, "endpoints", "truth between the known start and end interpolated linearly in step count"
    if not np.all(np.isfinite(truth.position_m)):
        return None, truth.kind, "the walk's truth has no positions"
    return truth.position_at(times_s), truth.kind, "truth: the stored trajectory"


def evaluate(walk: Walk, loc: Localization, name: str = "") -> WalkEvaluation:
    """Per segment: start-cell error, direction, distance against the walk's truth."""
    segs = loc.segments
    starts = np.array([s.t_start_s for s in segs]) if segs else np.zeros(0)
    ends = np.array([s.t_end_s for s in segs]) if segs else np.zeros(0)
    pos_start, kind, note = true_positions(walk, loc, starts)
    pos_end, _, _ = true_positions(walk, loc, ends)
    G = loc.cell_length_m
    out: list[SegmentTruth] = []
    true_total = None
    if pos_start is not None and pos_end is not None:
        true_total = 0.0
    for i, s in enumerate(segs):
        t_cell = t_dir = t_dist = err = None
        if pos_start is not None and pos_end is not None:
            p0, p1 = float(pos_start[i]), float(pos_end[i])
            t_cell = int(np.clip(math.floor(p0 / G) + 1, 1, loc.n_cells))
            t_dir = None if p1 == p0 else ("right" if p1 > p0 else "left")  # standing still: none
            t_dist = _path_length(walk, loc, s.t_start_s, s.t_end_s, p0, p1, kind)
            assert true_total is not None
            true_total += t_dist
            if s.located and s.start_m is not None:
                err = float(s.start_m - p0)
        too_short = bool(s.rejected_because and s.rejected_because.startswith("too short"))
        out.append(
            SegmentTruth(
                s.index,
                s.located,
                s.start_cell,
                t_cell,
                err,
                s.direction,
                t_dir,
                s.distance_m,
                t_dist,
                not too_short,
            )
        )
    truth = walk.truth
    return WalkEvaluation(
        walk=name,
        truth_kind=kind,
        note=note,
        segments=out,
        true_total_distance_m=true_total,
        total_distance_m=loc.total_distance_m,
        alpha_hat=loc.alpha_final if loc.state.initialized else None,
        alpha_true=truth.alpha if truth is not None else None,
        h_hat=[float(v) for v in loc.h_final * loc.scale] if loc.state.initialized else None,
        h_true=[float(v) for v in truth.hard_iron_body]
        if truth is not None and truth.hard_iron_body is not None
        else None,
    )


def _path_length(
    walk: Walk, loc: Localization, t0: float, t1: float, p0: float, p1: float, kind: str
) -> float:
    """Distance really walked between two times (turns in place included), metres."""
    truth = walk.truth
    if (
        kind == "trajectory"
        and truth is not None
        and truth.time_s is not None
        and truth.position_m is not None
    ):
        t = truth.time_s
        mask = (t > t0) & (t < t1)
        x = np.concatenate([[p0], truth.position_m[mask], [p1]])
        return float(np.sum(np.abs(np.diff(x))))
    return abs(p1 - p0)
