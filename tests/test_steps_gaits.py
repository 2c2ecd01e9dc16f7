"""Steps for every walker (issue 9 item 6): the adaptive detector on the simulated gaits of
``magloc experiment steps`` — normal, brisk, slow and gait-impaired (short shuffling steps, an irregular
cadence), each walk with a stop between two legs, a turn on the spot and 5 s standing at either end —
belt (0.15 m/s² accelerometer noise) and hand-held (0.25 m/s²), over a fixed range of seeds.

Oracle: the simulator's heel strikes.  Per walk: step count within 5 %, median timing error of the
strikes within 0.15 s, no step farther than 1 s from every strike (standing).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from localizer.experiments.steps import GAITS, _walk, step_figures
from localizer.settings import LocalizerSettings
from localizer.steps import detect_steps, motion_ratio
from sessions.model import Walk

SEEDS = range(8)
"""The fixed seeds per gait and mount (the experiment's own walks at ``--seed 0``)."""

CADENCE = {"step_track_k": 2.0, "step_min_motion": 3.0, "step_min_window_fill": 0.75}
"""The cadence and motion rules, off by default until they hold on the real walks (the belt profile has the
motion rule on; docs/algorithm.md, "Steps"): `magloc experiment steps --step-track-k 2 --step-min-motion 3
--step-min-window-fill 0.75`."""


@functools.cache
def _sim(gait: str, seed: int, handheld: bool) -> Walk:
    return _walk(gait, seed, handheld)


def _figures(gait: str, seed: int, mount: str) -> dict[str, float]:
    w = _sim(gait, seed, mount == "handheld")
    steps = detect_steps(w.time_s, w.acc_body, LocalizerSettings.for_profile(mount, **CADENCE))
    assert w.truth is not None and w.truth.step_times_s is not None
    truth = w.truth.step_times_s
    if steps.count:
        gap = np.min(np.abs(steps.peak_time_s[:, None] - truth[None, :]), axis=1)
    else:
        gap = np.zeros(0)
    return step_figures(steps.peak_time_s, truth, gap > 1.0)


# Measured with the CADENCE rules (the experiment's walks and figures): every walk met all three targets —
# 16/16 per gait and mount on seeds 0..7 + 2014..2021 (used while developing) and 16/16 on seeds 100..115
# (not looked at before); worst count errors -1.6 % (belt) and -4.5 % (hand-held slow / impaired), no step
# while standing.  The detector before (no cadence tracking, no motion rule) met them in 6/8 and 7/8
# hand-held slow / impaired walks of seeds 0..7, one walk missing 44 % of its steps.  Asserted with a
# margin of one walk per gait and mount: >= 7 of 8; a worst walk beyond 10 % fails outright.
@pytest.mark.parametrize("mount", ["belt", "handheld"])
@pytest.mark.parametrize("gait", GAITS)
def test_every_gait_meets_the_step_targets_walk_by_walk(gait: str, mount: str) -> None:
    figs = [_figures(gait, seed, mount) for seed in SEEDS]
    ok = [
        abs(f["count_error_pct"]) <= 5.0 and f["median_timing_s"] <= 0.15 and f["standing"] == 0 for f in figs
    ]
    worst = max(abs(f["count_error_pct"]) for f in figs)
    assert sum(ok) >= len(SEEDS) - 1, (gait, mount, figs)
    assert worst <= 10.0, (gait, mount, worst)


@pytest.mark.parametrize("mount", ["belt", "handheld"])
def test_no_steps_while_the_slow_and_impaired_walkers_stand(mount: str) -> None:
    """Standing (5 s at each end, the stops of 1-5 s between legs): measured 0 steps over the 16 walks
    (and over 32 more of seeds 2014..2021 and 100..115 each); asserted at most one."""
    standing = sum(_figures(g, seed, mount)["standing"] for g in ("slow", "impaired") for seed in SEEDS)
    assert standing <= 1


def test_motion_ratio_separates_walking_from_standing() -> None:
    """The motion rule's own quantity: about 1 while standing (white noise), above 3 at the strikes of a
    slow hand-held walker (measured: 1st percentile 3.8; standing at most 2.9 on seeds 0..7)."""
    w = _sim("slow", 0, True)
    assert w.truth is not None and w.truth.step_times_s is not None
    dt = 1.0 / w.sample_rate_hz
    ratio = motion_ratio(w.acc_body, dt)
    t = w.time_s
    truth = w.truth.step_times_s
    walking = ~np.asarray(w.truth.step_is_turn, dtype=bool)
    at = np.searchsorted(t, truth[walking])
    far = np.min(np.abs(t[::10, None] - truth[None, :]), axis=1) > 1.5
    assert np.percentile(ratio[at], 5) > 3.0
    assert np.percentile(ratio[::10][far], 99) < 3.0
