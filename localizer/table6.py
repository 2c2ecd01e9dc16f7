"""``magloc experiment table6``: the paper's success-rate table (Table 6) replayed with its protocol."""

from __future__ import annotations

import math
import time

import numpy as np

from .experiments import ExperimentResult

PAPER_TABLE6 = [  # rows N_seg = 1..10; columns G = 0.5, 1.0, 1.5 m
    [28.90, 33.10, 40.59],
    [39.90, 47.75, 60.29],
    [51.02, 60.65, 74.42],
    [61.32, 71.40, 85.46],
    [69.08, 80.39, 91.80],
    [76.39, 87.33, 95.74],
    [82.12, 92.18, 97.91],
    [86.65, 95.06, 99.00],
    [89.96, 96.87, 99.57],
    [92.87, 98.14, 99.76],
]


TABLE6_LENGTH_M = 88.5
TABLE6_CELLS_M = (0.5, 1.0, 1.5)


def _table6_base(seed: int) -> np.ndarray:
    """The 1.5 m signature the paper interpolates from: our simulated corridor sampled every 1.5 m."""
    from sessions import synthetic

    field = synthetic.make_corridor(TABLE6_LENGTH_M, seed=seed)
    x = np.arange(0.0, TABLE6_LENGTH_M + 1e-9, 1.5)
    return np.asarray(field.field_nav(x))


def table6_success(
    base: np.ndarray, G: float, n_seg: int, noise: float, runs: int, rng: np.random.Generator
) -> float:
    """Success rate (%) of locating a segment of n_seg points with α, h, C known (the paper's protocol).

    The fine field is the 1.5 m signature interpolated linearly; the signature for cell length G is that
    field at 0, G, 2G, … 88.5 m; a segment starting at every cell position is the field there plus white
    noise of ``noise`` a.u. per axis; the estimate is the start minimising Σ‖y_i − z_{m+i−1}‖²; success
    is an error below 1 m.  Averaged over ``runs`` noise draws.
    """
    x_base = np.arange(base.shape[0]) * 1.5
    x = np.arange(0.0, TABLE6_LENGTH_M + 1e-9, G)
    z = np.stack([np.interp(x, x_base, base[:, i]) for i in range(3)], axis=1)  # (N, 3)
    N = z.shape[0]
    M = N - n_seg + 1
    if M <= 0:
        return math.nan
    windows = np.stack([z[i : i + M] for i in range(n_seg)], axis=1)  # (M, n, 3)
    wz2 = np.sum(windows**2, axis=(1, 2))  # (M,)
    W = windows.reshape(M, -1)  # (M, 3n)
    starts = np.arange(M)
    success = 0
    for _ in range(runs):
        y = windows + rng.normal(0.0, noise, size=windows.shape)  # one segment per true start
        cost = wz2[None, :] - 2.0 * y.reshape(M, -1) @ W.T  # ‖y‖² is constant per row
        est = np.argmin(cost, axis=1)
        success += int(np.sum(np.abs(est - starts) * G < 1.0 - 1e-9))
    return 100.0 * success / (runs * M)


def calibrate_table6_noise(base: np.ndarray, target: float = 40.59, runs: int = 100, seed: int = 0) -> float:
    """The noise (a.u.) at which (G = 1.5 m, N_seg = 1) succeeds ``target`` % of the time (bisection)."""
    lo, hi = 1e-4, 1.0
    for _ in range(30):
        mid = math.sqrt(lo * hi)
        rate = table6_success(base, 1.5, 1, mid, runs, np.random.default_rng(seed))
        if rate > target:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def table6(seed: int, *, runs: int = 100, noise: float | None = None) -> ExperimentResult:
    t0 = time.perf_counter()
    base = _table6_base(seed)
    if noise is None:
        noise = calibrate_table6_noise(base, runs=runs, seed=seed)
    rng = np.random.default_rng(seed + 6)
    table = [[table6_success(base, G, n, noise, runs, rng) for G in TABLE6_CELLS_M] for n in range(1, 11)]
    seconds = time.perf_counter() - t0
    diffs = np.abs(np.array(table) - np.array(PAPER_TABLE6))
    lines = [
        f"Table 6 replica: success rate (%) of locating a segment, alpha/h/C known, "
        f"{TABLE6_LENGTH_M} m corridor, {runs} runs, noise {noise:.4f} a.u. per axis "
        "(calibrated so G = 1.5 m, N_seg = 1 gives 40.59 %)",
        f"{'N_seg':>5} " + " ".join(f"{f'G={G} m ours':>13} {'paper':>6}" for G in TABLE6_CELLS_M),
    ]
    for n, (row, prow) in enumerate(zip(table, PAPER_TABLE6, strict=True), start=1):
        lines.append(f"{n:>5} " + " ".join(f"{v:13.2f} {p:6.2f}" for v, p in zip(row, prow, strict=True)))
    worst = np.unravel_index(int(np.argmax(diffs)), diffs.shape)
    lines.append(
        f"largest difference {diffs.max():.2f} points (N_seg = {worst[0] + 1}, "
        f"G = {TABLE6_CELLS_M[worst[1]]} m); mean {diffs.mean():.2f}; {seconds:.1f} s"
    )
    return ExperimentResult(
        "\n".join(lines),
        {
            "noise": noise,
            "cell_lengths_m": list(TABLE6_CELLS_M),
            "n_seg": list(range(1, 11)),
            "success_pct": table,
            "paper_success_pct": PAPER_TABLE6,
            "max_difference_pct": float(diffs.max()),
            "seconds": seconds,
        },
    )
