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
from localizer.steps import _track, detect_steps, motion_ratio
from sessions.model import Walk

SEEDS = range(8)
"""The fixed seeds per gait and mount (the experiment's own walks at ``--seed 0``)."""


@functools.cache
def _sim(gait: str, seed: int, handheld: bool) -> Walk:
    return _walk(gait, seed, handheld)


def _figures(gait: str, seed: int, mount: str) -> dict[str, float]:
    w = _sim(gait, seed, mount == "handheld")
    found = detect_steps(w.time_s, w.acc_body, LocalizerSettings.for_profile(mount)).every_peak_time_s
    assert w.truth is not None and w.truth.step_times_s is not None
    return step_figures(found, w.truth.step_times_s)


# Measured with each profile's own detector since 2026-12-24 (session 10: the belt with the motion rule, the
# hand-held profile with the motion rule and the cadence rule inside gaps;
# `magloc experiment steps --seed 0`): every walk met all three targets — 32/32 per mount on seeds 0..7 and
# on 2014..2021 (used while developing), 64/64 on seeds 100..115; worst count errors 2.45 % (belt) and
# 4.96 % (hand-held, seeds 0..7), no step while standing.  The detector before (no cadence tracking, no
# motion rule) met them in 6/8 and 7/8 hand-held slow / impaired walks of seeds 0..7, one walk missing 44 %
# of its steps.  Asserted with a margin of one walk per gait and mount: >= 7 of 8; a worst walk beyond 10 %
# fails outright.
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


def test_the_cadence_rule_fills_gaps_and_never_walks_on_past_a_bout() -> None:
    """Found steps every 1 s with one missing; weak peaks in the gap, before the first and after the last
    step at the same cadence: only the gap's is a step (past a bout's ends the candidates were a stand's
    shuffles on the real walks), and none where the sensor stood still in the gap."""
    t = np.arange(0.0, 16.0, 0.01)
    at = lambda x: np.searchsorted(t, np.asarray(x, dtype=float))  # noqa: E731
    found = at([2, 3, 4, 5, 7, 8, 9, 10])
    weak = at([1, 6, 11, 12, 13])
    smooth = np.zeros_like(t)
    smooth[weak] = 1.0
    moving = np.ones(t.shape, dtype=bool)
    added = _track(t, found, weak, moving, smooth, 2.0, 0.3)
    np.testing.assert_array_equal(t[added], [6.0])
    moving[at(6.3) : at(6.6)] = False  # stood still for a moment in the gap: a pause, not a missed step
    assert _track(t, found, weak, moving, smooth, 2.0, 0.3).size == 0
