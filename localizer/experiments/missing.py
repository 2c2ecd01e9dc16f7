"""``magloc experiment missing``: surveys with cells left out, windows over them excluded or masked."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..estimator import localize
from ..evaluation import evaluate
from ..settings import LocalizerSettings
from .common import CELL_LENGTH_M, N_CELLS, ExperimentResult, paper_world, quiet

MISSING_SETS = ((10,), (30,), (10, 11), (29, 30, 31), (5, 40), (20, 21, 22, 23))
"""Cells left out of the survey by ``magloc experiment missing`` (1-based), one survey each."""


def _missing_line(label: str, row: dict[str, Any]) -> str:
    return (
        f"{label:>16} {row['mode']:>8} {row['segments']:>8} {row['located']:>7} {row['within_1_cell']:>9} "
        f"{row['direction_correct']:>9} {row['mean_abs_distance_error_pct']:>12.2f}"
    )


def missing_cells(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Surveys with cells left out: the Table 4 round trips of persons A–C against each, with windows over
    a missing cell excluded (the paper) and masked (matched on their surveyed points)."""
    from sessions import synthetic

    field, survey = paper_world(seed)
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
    with quiet("localizer.estimator"):  # one "cells are missing" warning per walk would drown the table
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
