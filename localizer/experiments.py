"""``magloc experiment table3|table4|table6|kaist``: the paper's experiments replayed on the simulator
(and on the KAIST recordings), our figures printed beside the paper's."""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass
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
        from .table6 import table6

        return table6(seed, runs=runs, noise=noise)
    if name == "kaist":
        from .kaist import kaist_experiment

        return kaist_experiment(data)
    if name == "missing":
        return missing_cells(settings, seed)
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


MISSING_SETS = ((10,), (30,), (10, 11), (29, 30, 31), (5, 40), (20, 21, 22, 23))
"""Cells left out of the survey by ``magloc experiment missing`` (1-based), one survey each."""


@contextlib.contextmanager
def _quiet(name: str) -> Iterator[None]:
    """Log only errors from logger ``name`` inside the block."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _missing_line(label: str, row: dict[str, Any]) -> str:
    return (
        f"{label:>16} {row['mode']:>8} {row['segments']:>8} {row['located']:>7} {row['within_1_cell']:>9} "
        f"{row['direction_correct']:>9} {row['mean_abs_distance_error_pct']:>12.2f}"
    )


def missing_cells(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Surveys with cells left out: the Table 4 round trips of persons A–C against each, with windows over
    a missing cell excluded (the paper) and masked (matched on their surveyed points)."""
    from sessions import synthetic

    field, survey = _paper_world(seed)
    persons = synthetic.paper_persons(seed)[:3]
    route = [(1, N_CELLS), (N_CELLS, 1)] * 3
    walks = [
        synthetic.simulate_walk(field, p, route=route, cell_length_m=CELL_LENGTH_M, seed=seed + 200 + i)
        for i, p in enumerate(persons)
    ]
    lines = [
        f"Missing cells: {len(MISSING_SETS)} surveys with cells left out x persons A-C, three round trips "
        f"1 <-> 60 each (seed {seed}); profile settings as given, missing_cells exclude vs mask",
        f"{'missing cells':>16} {'mode':>8} {'segments':>8} {'located':>7} {'in 1 cell':>9} "
        f"{'dir right':>9} {'|dist err| %':>12}",
    ]
    rows: list[dict[str, Any]] = []
    with _quiet("localizer.estimator"):  # one "cells are missing" warning per walk would drown the table
        for cells in MISSING_SETS:
            holed = survey.without_cells(cells)
            for mode in ("exclude", "mask"):
                s = settings.replace(missing_cells=mode)
                sms = [
                    evaluate(walk, localize(holed, walk, s), person.label).summary()
                    for walk, person in zip(walks, persons, strict=True)
                ]
                row: dict[str, Any] = {"missing": list(cells), "mode": mode}
                for key in ("segments", "located", "within_1_cell", "direction_correct"):
                    row[key] = sum(int(sm[key]) for sm in sms)
                row["mean_abs_distance_error_pct"] = float(
                    np.mean([abs(float(sm["distance_error_pct"] or 0.0)) for sm in sms])
                )
                rows.append(row)
                lines.append(_missing_line(",".join(str(c) for c in cells), row))
    for mode in ("exclude", "mask"):  # every row has the same number of walks: the mean of the means
        mine = [r for r in rows if r["mode"] == mode]
        total = {
            k: sum(r[k] for r in mine) for k in ("segments", "located", "within_1_cell", "direction_correct")
        }
        total["mode"] = mode
        total["mean_abs_distance_error_pct"] = float(
            np.mean([r["mean_abs_distance_error_pct"] for r in mine])
        )
        lines.append(_missing_line("all", total))
    return ExperimentResult("\n".join(lines), {"runs": rows})
