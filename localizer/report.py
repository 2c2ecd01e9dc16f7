"""Plain-text tables in the manner of the paper's Tables 3 and 4."""

from __future__ import annotations

import math

import numpy as np

from .evaluation import WalkEvaluation
from .floor_evaluation import FloorWalkEvaluation
from .results import Localization


def _f(x: object, fmt: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, fmt)


def _vec(v: np.ndarray | None) -> str:
    if v is None or not np.all(np.isfinite(v)):
        return "-"
    return "[" + " ".join(f"{a:+.2f}" for a in v) + "]"


def localization_table(loc: Localization) -> str:
    lines = [
        f"survey {loc.survey_name}: {loc.n_cells} cells of {loc.cell_length_m:.3f} m; walk {loc.walk_name}; "
        f"magnetometer in {loc.unit}",
        f"{'seg':>3} {'t (s)':>11} {'steps':>5} {'cells':>9} {'dist m':>7} {'dir':>5} {'alpha*':>7} "
        f"{'alpha^':>7} {'h* ':>22} {'h^ ':>22} {'g':>6} {'P':>6}  note",
    ]
    if loc.floor is not None:
        fl = loc.floor
        lines[0] = (
            f"floor {loc.survey_name}: {len(fl.corridors)} corridors, {fl.n_cells} cells of "
            f"{loc.cell_length_m:.3f} m, {len(fl.junctions)} junctions; walk {loc.walk_name}; "
            f"magnetometer in {loc.unit}"
        )
        lines[1] = lines[1].replace(f"{'cells':>9}", f"{'corridor: cells':>22}")
    for s in loc.segments:
        cells = f"{s.start_cell}->{s.end_cell}" if s.located else "?"
        if loc.floor is not None:
            cells = f"{s.corridor_name}: {cells}" if s.located else cells
            cells = f"{cells:>22}"
        note = s.method_text if s.located else (s.rejected_because or "")
        lines.append(
            f"{s.index:>3} {s.t_start_s:5.1f}-{s.t_end_s:5.1f} {s.steps:>5} {cells:>9} {s.distance_m:7.1f} "
            f"{(s.direction or '-'):>5} {_f(s.alpha, '.4f'):>7} {_f(s.alpha_hat, '.4f'):>7} "
            f"{_vec(s.h):>22} {_vec(s.h_hat):>22} {_f(s.g, '.3f'):>6} {_f(s.P, '.3f'):>6}  {note}"
        )
    compact = ", ".join(
        f"{s.start_cell}({s.distance_m:.1f})" if s.located else f"?({s.distance_m:.1f})" for s in loc.segments
    )
    st = loc.state
    lines.append(f"cells (distance): {compact}")
    if loc.floor is not None:
        legs = "; ".join(
            f"{leg.name} {leg.direction.value} {leg.from_m:.1f}->{leg.to_m:.1f} m" for leg in loc.route
        )
        lines.append(f"route: {legs or '-'}")
    lines.append(
        f"total distance {loc.total_distance_m:.1f} m; located {sum(s.located for s in loc.segments)} of "
        f"{len(loc.segments)} segments; final alpha^ {_f(st.alpha_hat, '.4f')}, "
        f"h^ {_vec(st.h_hat * loc.scale)} {loc.unit}; {loc.steps.describe()}"
    )
    return "\n".join(lines)


def evaluation_table(ev: WalkEvaluation) -> str:
    lines = [
        f"walk {ev.walk}: {ev.note}",
        f"{'seg':>3} {'loc':>3} {'cell':>5} {'true':>5} {'err m':>7} {'dir':>5} {'true':>5} "
        f"{'dist m':>7} {'true m':>7}",
    ]
    for s in ev.segments:
        lines.append(
            f"{s.index:>3} {'yes' if s.located else 'no':>3} {_f(s.start_cell, 'd'):>5} "
            f"{_f(s.true_start_cell, 'd'):>5} {_f(s.start_error_m, '+.2f'):>7} {(s.direction or '-'):>5} "
            f"{(s.true_direction or '-'):>5} {s.distance_m:7.1f} {_f(s.true_distance_m, '.1f'):>7}"
        )
    sm = ev.summary()
    lines.append(
        f"summary: {sm['located']}/{sm['segments']} located, {_f(sm['within_1_cell'], 'd')} within one "
        f"cell, {_f(sm['within_2_m'], 'd')} within 2 m, {_f(sm['direction_correct'], 'd')} directions right; "
        "distance "
        f"{ev.total_distance_m:.1f} m vs {_f(ev.true_total_distance_m, '.1f')} m "
        f"({_f(sm['distance_error_pct'], '+.2f')} %); |alpha^ - alpha| {_f(sm['alpha_error'], '.4f')}; "
        f"|h^ - h| {_f(sm['h_error'], '.3f')}"
    )
    return "\n".join(lines)


def floor_evaluation_table(ev: FloorWalkEvaluation) -> str:
    lines = [
        f"walk {ev.walk} on a floor",
        f"{'seg':>3} {'loc':>3} {'corridor':>12} {'true':>12} {'start m':>8} {'true m':>8} {'err m':>7} "
        f"{'dir':>5} {'true':>5} {'dist m':>7} {'true m':>7}",
    ]
    for s in ev.segments:
        lines.append(
            f"{s.index:>3} {'yes' if s.located else 'no':>3} {(s.corridor or '-'):>12} "
            f"{(s.true_corridor or '-'):>12} "
            f"{_f(s.start_m, '.1f'):>8} {_f(s.true_start_m, '.1f'):>8} {_f(s.start_error_m, '+.2f'):>7} "
            f"{(s.direction or '-'):>5} {(s.true_direction or '-'):>5} {s.distance_m:7.1f} "
            f"{_f(s.true_distance_m, '.1f'):>7}"
        )
    sm = ev.summary()
    lines.append(f"route {' > '.join(ev.route) or '-'}; true {' > '.join(ev.true_route) or '-'}")
    lines.append(
        f"summary: {sm['located']}/{sm['segments']} located, {sm['right_corridor']} on the right corridor, "
        f"{sm['within_2_m']} within 2 m, {sm['direction_correct']} directions right; route "
        f"{'right' if sm['route_right'] else 'wrong'}; "
        f"{sm['turns_within_2_m']}/{sm['turns']} turns within 2 m "
        f"of their junction; distance {ev.total_distance_m:.1f} m vs {_f(ev.true_total_distance_m, '.1f')} m "
        f"({_f(sm['distance_error_pct'], '+.2f')} %)"
    )
    return "\n".join(lines)
