"""``magloc experiment steps``: step detection on simulated normal, brisk, slow and gait-impaired walkers,
belt and hand-held, over a fixed range of seeds — the step count's error, the heel strikes' timing
error, and steps reported while the walker stands (before, between and after the legs)."""

from __future__ import annotations

import numpy as np

from ..settings import LocalizerSettings
from ..steps import detect_steps
from .common import CELL_LENGTH_M, ExperimentResult

GAITS = ("normal", "brisk", "slow", "impaired")
ROUTE = "1-20,21-40,40-1"
"""Two legs with a stop between them, a turn on the spot, and a leg back: 59.8 + 59.8 m."""
MATCH_S = 0.15
"""A detected step within this of a true heel strike is that strike (the issue's timing target)."""


def _walk(gait: str, seed: int, handheld: bool):  # type: ignore[no-untyped-def]
    from sessions import synthetic

    field = synthetic.make_corridor(40 * CELL_LENGTH_M, seed=1000 + seed)
    person = synthetic.random_person(seed, f"{gait}-{seed}", gait=gait)
    # hand-held: the phone's noisier accelerometer and a longer stand at the start and the end
    return synthetic.simulate_walk(
        field,
        person,
        route=synthetic.parse_route(ROUTE),
        cell_length_m=CELL_LENGTH_M,
        seed=seed,
        acc_noise=0.25 if handheld else 0.15,
        stand_s=5.0,
        end_stand_s=5.0,
    )


STANDING_S = 1.0
"""A detected step farther than this from every true strike was taken while standing (a step period)."""


def step_figures(times: np.ndarray, truth_times: np.ndarray) -> dict[str, float]:
    """Count error (%), median |timing error| of matched strikes (s), detected steps while standing
    (farther than :data:`STANDING_S` from every true strike)."""
    if truth_times.size == 0:
        return {"count_error_pct": float("nan"), "median_timing_s": float("nan"), "standing": 0.0}
    err = float(100.0 * (times.size - truth_times.size) / truth_times.size)
    if times.size:
        apart = np.abs(times[:, None] - truth_times[None, :])
        timing = float(np.median(np.min(apart, axis=0)))
        standing = float(np.sum(np.min(apart, axis=1) > STANDING_S))
    else:
        timing, standing = float("inf"), 0.0
    return {"count_error_pct": err, "median_timing_s": timing, "standing": standing}


def steps_experiment(settings: LocalizerSettings | None, seed: int, runs: int = 8) -> ExperimentResult:
    """Seeds ``seed`` … ``seed + runs − 1`` for each gait, belt (belt profile) and hand-held (hand-held
    profile); ``settings`` (if given) replaces both profiles."""
    rows = []
    data: dict[str, list[dict[str, float]]] = {}
    for mount in ("belt", "handheld"):
        s = settings if settings is not None else LocalizerSettings.for_profile(mount)
        for gait in GAITS:
            figs = []
            for k in range(runs):
                w = _walk(gait, seed + k, mount == "handheld")
                # every step found, the soft ones at the bouts' ends too (they are steps, not distance)
                found = detect_steps(w.time_s, w.acc_body, s).every_peak_time_s
                figs.append(step_figures(found, w.truth.step_times_s))
            data[f"{mount}/{gait}"] = figs
            cnt = np.array([f["count_error_pct"] for f in figs])
            tim = np.array([f["median_timing_s"] for f in figs])
            std = np.array([f["standing"] for f in figs])
            ok = int(np.sum((np.abs(cnt) <= 5.0) & (tim <= MATCH_S) & (std == 0)))
            rows.append(
                f"{mount:9s} {gait:9s} {runs:4d}  {np.mean(np.abs(cnt)):6.2f} {np.max(np.abs(cnt)):6.2f}"
                f"  {np.median(tim):6.3f} {np.max(tim):6.3f}  {int(std.sum()):5d}  {ok:3d}/{runs}"
            )
    head = (
        f"step detection, simulated walkers, route {ROUTE} with 5 s standing at each end, seeds "
        f"{seed}..{seed + runs - 1}\n"
        "mount     gait      runs  |count err| % mean max  timing s median max  standing  all targets"
    )
    foot = "targets: step count within 5 %, median heel-strike timing within 0.15 s, no steps while standing"
    return ExperimentResult("\n".join([head, *rows, foot]), {"runs": data, "seed": seed})


__all__ = ["steps_experiment", "step_figures"]
