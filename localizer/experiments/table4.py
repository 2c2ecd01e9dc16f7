"""``magloc experiment table4``: the paper's Table 4 (three round trips) replayed on a simulated person."""

from __future__ import annotations

from ..estimator import localize
from ..evaluation import evaluate
from ..settings import LocalizerSettings
from .common import CELL_LENGTH_M, N_CELLS, ExperimentResult, paper_world

PAPER_TABLE4_TOTAL_M = 538.2


def table4(settings: LocalizerSettings, seed: int) -> ExperimentResult:
    """Person A walks three round trips between cells 1 and 60."""
    from sessions import synthetic

    field, survey = paper_world(seed)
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
    moved = [s for s in located if s.true_direction is not None]  # (a segment standing still has none)
    right_dir = sum(1 for s in moved if s.direction == s.true_direction)
    true_total = N_CELLS * CELL_LENGTH_M * 6
    err = 100.0 * (ev.total_distance_m - true_total) / true_total
    lines.append(
        f"directions right in {right_dir}/{len(moved)} located segments (paper: all); total distance "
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
