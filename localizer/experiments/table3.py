"""``magloc experiment table3``: the paper's Table 3 replayed on simulated persons."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..estimator import localize
from ..evaluation import evaluate
from ..settings import LocalizerSettings
from .common import CELL_LENGTH_M, N_CELLS, ExperimentResult, fmt_h, paper_world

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


def table3(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Nine simulated persons walk from the edge of cell 1 to the end of cell 60 (89.7 m)."""
    from sessions import synthetic

    field, survey = paper_world(seed)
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
            f"{(ev.alpha_hat or math.nan):6.4f} {fmt_h(person.hard_iron_body):>20} {fmt_h(ev.h_hat):>20} | "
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
