"""``magloc experiment table3|table4|table6|kaist``: the paper's experiments replayed on the simulator
(and on the KAIST recordings), our figures printed beside the paper's."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import LocalizerError
from .estimator import localize
from .evaluation import evaluate
from .settings import LocalizerSettings

N_CELLS = 60
CELL_LENGTH_M = 1.495  # the paper's corridor: 60 cells, 89.7 m

# Table 3 of the paper: person -> (cells, estimated distance m, error %, alpha^, h^)
PAPER_TABLE3 = {
    "A": ("1, 15, 29, 43", 91.3, 1.8, 0.042, (0.12, -0.14, 0.06)),
    "B": ("1, 14, 28, 42, (?)", 88.4, -1.4, 0.042, (-0.37, 0.47, -0.33)),
    "C": ("1, 17, 34, (?)", 84.0, -6.3, 0.047, (-0.30, 0.48, -0.38)),
    "D": ("1, 15, 29, 44, (?)", 85.4, -4.8, 0.042, (-0.34, 0.44, -0.39)),
    "E": ("1, 17, 33, 49", 85.1, -5.1, 0.047, (-0.28, 0.50, -0.44)),
    "F": ("1, 17, 32, 47", 91.6, 2.1, 0.046, (-0.26, 0.59, -0.38)),
    "G": ("1, 15, 29, 42, (?)", 90.3, 0.7, 0.040, (-0.26, 0.45, -0.72)),
    "H": ("1, 13, 25, 37, 50", 85.2, -5.1, 0.035, (-0.21, 0.49, -0.67)),
    "I": ("1, 15, 28, 42", 88.3, -1.0, 0.042, (0.20, -0.12, 0.09)),
}
PAPER_TABLE3_MEAN_ABS_ERROR = 3.1
PAPER_TABLE4_TOTAL_M = 538.2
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


@dataclass(frozen=True)
class ExperimentResult:
    text: str
    data: dict[str, Any]


def run(
    name: str,
    *,
    settings: LocalizerSettings,
    seed: int = 2014,
    runs: int = 100,
    noise: float | None = None,
    data: str | None = None,
) -> ExperimentResult:
    if name == "table3":
        return table3(settings, seed)
    if name == "table4":
        return table4(settings, seed)
    if name == "table6":
        return table6(seed, runs=runs, noise=noise)
    if name == "kaist":
        from .kaist import kaist_experiment

        return kaist_experiment(data)
    raise LocalizerError(f"unknown experiment {name!r}")


def _paper_world(seed: int) -> tuple[Any, Any]:
    from sessions import synthetic

    field = synthetic.make_corridor(N_CELLS * CELL_LENGTH_M, seed=seed)
    survey = synthetic.simulate_survey(field, n_cells=N_CELLS, cell_length_m=CELL_LENGTH_M, seed=seed + 1)
    return field, survey


def _fmt_h(h: Any) -> str:
    if h is None:
        return "-"
    return "[" + " ".join(f"{v:+.2f}" for v in h) + "]"


def table3(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Nine simulated persons walk from the edge of cell 1 to the end of cell 60 (89.7 m)."""
    from sessions import synthetic

    field, survey = _paper_world(seed)
    persons = synthetic.paper_persons(seed)
    rows: list[dict[str, Any]] = []
    lines = [
        f"Table 3 replica: {len(persons)} simulated persons, 60 cells x {CELL_LENGTH_M} m = "
        f"{N_CELLS * CELL_LENGTH_M:.1f} m, walked 1 -> 60 (seed {seed})",
        f"{'':3} {'ours: cells (true)':44} {'dist':>6} {'err%':>6} {'a_true':>6} {'a^':>6} "
        f"{'h_true':>20} {'h^':>20} | paper: cells, dist, err%, a^",
    ]
    for i, person in enumerate(persons):
        walk = synthetic.simulate_walk(
            field, person, route=[(1, N_CELLS)], cell_length_m=CELL_LENGTH_M, seed=seed + 100 + i
        )
        loc = localize(survey, walk, settings)
        ev = evaluate(walk, loc, person.label)
        sm = ev.summary()
        cells = ", ".join(f"{s.start_cell}({s.true_start_cell})" if s.located else "?" for s in ev.segments)
        err = float(sm["distance_error_pct"]) if sm["distance_error_pct"] is not None else math.nan
        paper = PAPER_TABLE3.get(person.label)
        lines.append(
            f"{person.label:3} {cells:44} {ev.total_distance_m:6.1f} {err:+6.2f} {person.alpha:6.4f} "
            f"{(ev.alpha_hat or math.nan):6.4f} {_fmt_h(person.hard_iron_body):>20} {_fmt_h(ev.h_hat):>20} | "
            + (f"{paper[0]}, {paper[1]}, {paper[2]:+.1f}, {paper[3]}" if paper else "")
        )
        rows.append(
            {
                "label": person.label,
                "alpha_true": person.alpha,
                "alpha_hat": ev.alpha_hat,
                "h_true": [float(v) for v in person.hard_iron_body],
                "h_hat": ev.h_hat,
                "distance_true_m": ev.true_total_distance_m,
                "distance_m": ev.total_distance_m,
                "error_pct": err,
                "segments": [
                    {"located": s.located, "start_cell": s.start_cell, "true_start_cell": s.true_start_cell}
                    for s in ev.segments
                ],
                "within_1_cell": sm["within_1_cell"],
                "located": sm["located"],
                "alpha_error": sm["alpha_error"],
                "h_error": sm["h_error"],
            }
        )
    mean_abs = float(np.mean([abs(r["error_pct"]) for r in rows]))
    located = sum(r["located"] for r in rows)
    within = sum(r["within_1_cell"] for r in rows)
    a_err = max(r["alpha_error"] for r in rows if r["alpha_error"] is not None)
    h_err = max(r["h_error"] for r in rows if r["h_error"] is not None)
    lines.append(
        f"mean |distance error| {mean_abs:.2f} % (paper {PAPER_TABLE3_MEAN_ABS_ERROR} %); "
        f"located segments within one cell: {within}/{located}; max |a^ - a| {a_err:.4f}; "
        f"max |h^ - h| {h_err:.3f} a.u."
    )
    return ExperimentResult(
        "\n".join(lines),
        {
            "persons": rows,
            "mean_abs_error_pct": mean_abs,
            "within_1_cell": within,
            "located": located,
            "max_alpha_error": a_err,
            "max_h_error": h_err,
        },
    )


def table4(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Person A walks three round trips between cells 1 and 60."""
    from sessions import synthetic

    field, survey = _paper_world(seed)
    person = synthetic.paper_persons(seed)[0]
    route = [(1, N_CELLS), (N_CELLS, 1)] * 3
    walk = synthetic.simulate_walk(field, person, route=route, cell_length_m=CELL_LENGTH_M, seed=seed + 200)
    loc = localize(survey, walk, settings)
    ev = evaluate(walk, loc, person.label)
    segs = []
    lines = [
        f"Table 4 replica: person {person.label} (alpha {person.alpha}), three round trips 1 <-> 60 "
        f"(seed {seed})",
        f"{'seg':>3} {'cell':>5} {'true':>5} {'dir':>6} {'true':>6} {'dist m':>7}",
    ]
    for s in ev.segments:
        segs.append(
            {
                "located": s.located,
                "start_cell": s.start_cell,
                "true_start_cell": s.true_start_cell,
                "direction": s.direction,
                "true_direction": s.true_direction,
                "distance_m": s.distance_m,
            }
        )
        lines.append(
            f"{s.index:>3} {s.start_cell if s.located else '?':>5} {s.true_start_cell or '-':>5} "
            f"{s.direction or '-':>6} {s.true_direction or '-':>6} {s.distance_m:7.1f}"
        )
    located = [s for s in ev.segments if s.located]
    right_dir = sum(1 for s in located if s.direction == s.true_direction)
    true_total = N_CELLS * CELL_LENGTH_M * 6
    err = 100.0 * (ev.total_distance_m - true_total) / true_total
    lines.append(
        f"directions right in {right_dir}/{len(located)} located segments (paper: all); total distance "
        f"{ev.total_distance_m:.1f} m vs {true_total:.1f} m ({err:+.2f} %; paper {PAPER_TABLE4_TOTAL_M} m)"
    )
    return ExperimentResult(
        "\n".join(lines),
        {
            "segments": segs,
            "total_distance_m": ev.total_distance_m,
            "true_total_distance_m": true_total,
            "distance_error_pct": err,
            "direction_correct": right_dir,
            "located": len(located),
        },
    )


# --------------------------------------------------------------------------------------------- table 6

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


def data_dir(explicit: str | None) -> Path:
    """The folder of the shared real recordings: --data, else ../shared/data beside the project."""
    if explicit:
        return Path(explicit)
    here = Path(__file__).resolve().parents[1]
    return here.parent / "shared" / "data"
