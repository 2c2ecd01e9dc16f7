"""``magloc experiment floor``: walks through junctions localized on floors (issue 11's targets).

Three kinds of data, each localized independently and with tracking, the walker's α and h unknown:

* **simulated floors** — a ladder (2 rails × 160 m, 4 rungs of 20 m: 6 corridors, 400 m) and a grid
  (3 rows × 90 m, 4 columns of 40 m: 7 corridors, 430 m), each with its own simulated field
  (:mod:`sessions.sim.floor_field`) and bar survey; walkers on random routes through 3 junctions
  (:func:`sessions.sim.floor_walk.random_floor_route`), half on the belt, half hand-held;
* **the real KAIST 7th-floor field** — the floor imported from the KAIST grid along
  ``docs/examples/kaist-n1-7f-corridors.geojson`` (6 corridors), simulated walkers walking through the
  grid's field interpolated over the plan (:class:`sessions.sim.floor_field.GridField`);
* **the two real KAIST walks** on that floor survey (all six corridors), compared along their corridor.

Per dataset: segments located, on the right corridor with their start within 2 m (share of located),
located directions wrong, walks whose route (corridor sequence) is right, turns placed within 2 m of their
junction, and the largest distance error per walk.  Every constant here is an experiment choice (sizes,
seeds, 10 m segments, 15 m minimum legs), not a localizer setting: the localizer runs its belt and
hand-held profiles as chosen on the development data (docs/algorithm.md, "How settings were chosen").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..floor_evaluation import FloorWalkEvaluation, evaluate_floor
from ..floor_localize import localize_floor
from ..settings import LocalizerSettings
from .common import ExperimentResult, quiet

SEGMENT_M = 10.0
MIN_LEG_M = 15.0
JUNCTIONS = 3
KAIST_MIN_LEG_M = 10.0  # the KAIST floor's links are 13.1 m long
TARGET_WITHIN_2M = 0.95
TARGET_ROUTES = 0.90


@dataclass
class _Tally:
    walks: int = 0
    segments: int = 0
    located: int = 0
    right_within_2m: int = 0
    direction_wrong: int = 0
    routes_right: int = 0
    turns: int = 0
    turns_within_2m: int = 0
    last_fix_turns_within_2m: int = 0
    distance_errors: list[float] = field(default_factory=list)
    seconds: float = 0.0

    def add(self, ev: FloorWalkEvaluation) -> None:
        sm = ev.summary()
        self.walks += 1
        self.segments += sm["segments"]
        self.located += sm["located"]
        self.right_within_2m += sm["within_2_m"]
        self.direction_wrong += sm["direction_wrong"]
        self.routes_right += int(sm["route_right"])
        self.turns += sm["turns"]
        self.turns_within_2m += sm["turns_within_2_m"]
        self.last_fix_turns_within_2m += sm["last_fix_turns_within_2_m"]
        if sm["distance_error_pct"] is not None:
            self.distance_errors.append(float(sm["distance_error_pct"]))

    def row(self) -> dict[str, Any]:
        share = self.right_within_2m / self.located if self.located else math.nan
        return {
            "walks": self.walks,
            "segments": self.segments,
            "located": self.located,
            "right_corridor_within_2_m": self.right_within_2m,
            "share_within_2_m": share,
            "directions_wrong": self.direction_wrong,
            "routes_right": self.routes_right,
            "turns": self.turns,
            "turns_within_2_m": self.turns_within_2m,
            "last_fix_turns_within_2_m": self.last_fix_turns_within_2m,
            "max_abs_distance_error_pct": max((abs(e) for e in self.distance_errors), default=math.nan),
            "seconds": self.seconds,
        }


def _profiles(settings: LocalizerSettings | None, handheld: bool, track: bool) -> LocalizerSettings:
    if settings is not None:
        return settings.replace(track=track)
    make = LocalizerSettings.handheld if handheld else LocalizerSettings.belt
    return make(segment_length_m=SEGMENT_M, track=track)


def _simulated_floor(layout: str, seed: int) -> tuple[Any, Any]:
    from sessions.sim.floor_field import make_floor_field
    from sessions.sim.floor_layouts import layout_lines, simulate_floor_survey

    sizes = {
        "ladder": dict(rows=2, cols=4, row_cells=160, col_cells=20),
        "grid": dict(rows=3, cols=4, row_cells=90, col_cells=40),
    }
    lines = layout_lines(layout, 1.0, **sizes[layout])
    fld = make_floor_field(lines.lines, seed=seed)
    floor = simulate_floor_survey(
        fld, lines, cell_length_m=1.0, seed=seed, samples=200, name=f"{layout} {seed}"
    )
    return floor, fld


def _walkers(floor: Any, fld: Any, n: int, seed: int, min_leg_m: float = MIN_LEG_M) -> list[tuple[bool, Any]]:
    from sessions.sim.floor_walk import random_floor_route, simulate_floor_walk
    from sessions.sim.person import random_person

    rng = np.random.default_rng([seed, 11])
    out = []
    for k in range(n):
        handheld = k % 2 == 1
        route = random_floor_route(floor, rng, JUNCTIONS, min_leg_m)
        person = random_person(rng, f"P{k + 1}")
        out.append(
            (
                handheld,
                simulate_floor_walk(floor, route, person, seed=seed * 100 + k, handheld=handheld, field=fld),
            )
        )
    return out


def _run(
    name: str,
    floor: Any,
    walks: list[tuple[bool, Any]],
    settings: LocalizerSettings | None,
    corridor: str | None = None,
) -> dict[str, Any]:
    import time

    rows: dict[str, Any] = {}
    for track in (False, True):
        for handheld in (False, True):
            chosen = [w for h, w in walks if h == handheld]
            if not chosen:
                continue
            tally = _Tally()
            t0 = time.perf_counter()
            for w in chosen:
                loc = localize_floor(floor, w, _profiles(settings, handheld, track))
                tally.add(evaluate_floor(w, loc, walk_corridor=corridor))
            tally.seconds = time.perf_counter() - t0
            rows[f"{'hand-held' if handheld else 'belt'} {'tracking' if track else 'independent'}"] = (
                tally.row()
            )
    return {
        "dataset": name,
        "corridors": len(floor.corridors),
        "length_m": floor.length_m,
        "junctions": len(floor.junctions),
        "rows": rows,
    }


def floor_experiment(
    data: str | None, settings: LocalizerSettings | None = None, seed: int = 2014, walks: int = 10
) -> ExperimentResult:
    """The floor experiment; ``walks`` simulated walkers per floor (half belt, half hand-held)."""
    from sessions.sim.floor_field import grid_field_from_csv

    from .kaist import KAIST_WALK_CORRIDOR, MAPS, kaist_floor, kaist_folder, kaist_walks

    datasets = []
    with quiet("localizer"):
        for layout in ("ladder", "grid"):
            floor, fld = _simulated_floor(layout, seed)
            datasets.append(_run(f"simulated {layout}", floor, _walkers(floor, fld, walks, seed), settings))
        root = kaist_folder(data)
        kfloor = kaist_floor(root)
        kfield = grid_field_from_csv(str(Path(root) / MAPS["grid 0.5 m"][0]), unit="uT")
        datasets.append(
            _run(
                "KAIST 7F field, simulated walkers",
                kfloor,
                _walkers(kfloor, kfield, walks, seed + 1, KAIST_MIN_LEG_M),
                settings,
            )
        )
        real = [(True, w) for _, w in kaist_walks(root)]
        datasets.append(_run("KAIST 7F, the two real walks", kfloor, real, settings, KAIST_WALK_CORRIDOR))
    return ExperimentResult(_text(datasets), {"datasets": datasets, "targets": _targets()})


def _targets() -> dict[str, float]:
    return {"share_within_2_m": TARGET_WITHIN_2M, "routes_right": TARGET_ROUTES, "directions_wrong": 0}


def _text(datasets: list[dict[str, Any]]) -> str:
    lines = [
        f"Walks through junctions on floors, ~{SEGMENT_M:g} m segments, alpha and h unknown; routes through "
        f"{JUNCTIONS} junctions (legs >= {MIN_LEG_M:g} m) for the simulated walkers.",
        "targets: >= 95 % of located segments on the right corridor with their start within 2 m; every "
        "located direction right; >= 90 % of routes right; turns within 2 m of their junction.",
        "",
        f"{'dataset / profile':<46} {'walks':>5} {'segs':>5} {'loc':>4} {'<=2m':>5} {'share':>6} "
        f"{'dir x':>5} {'routes':>7} {'turns<=2m':>10} {'|dist| %':>8} {'s':>5}",
    ]
    for d in datasets:
        lines.append(
            f"{d['dataset']} ({d['corridors']} corridors, {d['length_m']:.0f} m, {d['junctions']} junctions)"
        )
        for name, r in d["rows"].items():
            lines.append(
                f"  {name:<44} {r['walks']:>5} {r['segments']:>5} {r['located']:>4} "
                f"{r['right_corridor_within_2_m']:>5} {100 * r['share_within_2_m']:>5.1f}% "
                f"{r['directions_wrong']:>5} "
                f"{r['routes_right']:>3}/{r['walks']:<3} {r['turns_within_2_m']:>4}/{r['turns']:<5} "
                f"{r['max_abs_distance_error_pct']:>8.1f} {r['seconds']:>5.1f}"
            )
    return "\n".join(lines)
