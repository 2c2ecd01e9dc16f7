"""Rule (13) balanced for a replay: the fewest pieces no longer than gamma3, of about equal length."""

from __future__ import annotations

import numpy as np

from localizer.segments import cut_segments
from localizer.settings import LocalizerSettings
from localizer.steps import Steps


def _steps(n: int, peak: float = 15.0) -> Steps:
    t = 1.0 + 0.5 * np.arange(n)
    return Steps(np.arange(n) * 50, t, np.full(n, peak), t - 0.5, np.zeros(n, dtype=np.int64))


def test_balanced_pieces_are_equal_and_short_enough() -> None:
    steps = _steps(53)
    mag = np.tile([0.3, 0.0, -0.5], (3000, 1))
    time_s = np.arange(3000) * 0.01
    s = LocalizerSettings.paper(gamma3=15.0 * 20)  # 20 steps per segment at most
    plain = cut_segments(time_s, mag, steps, s)
    assert [g.n_steps for g in plain] == [19, 19, 15]  # gamma3 reached at the 20th step; a short rest
    balanced = cut_segments(time_s, mag, steps, LocalizerSettings.paper(gamma3=300.0, balance_length=True))
    sizes = [g.n_steps for g in balanced]
    assert sum(sizes) == 53 and len(balanced) == 3
    assert max(sizes) - min(sizes) <= 1
    assert all(g.peak_sum <= 300.0 for g in balanced)
    assert [g.index for g in balanced] == [1, 2, 3]
    assert balanced[-1].cut_reason == "end" and balanced[0].cut_reason == "length (13)"
