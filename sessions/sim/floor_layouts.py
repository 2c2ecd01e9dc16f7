"""Simulated floors: corridor layouts (a loop, a ladder, a grid, or lines from a GeoJSON file) and their
bar survey over a floor field (``docs/simulator.md``, "A floor").
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..floor import JUNCTION_TOLERANCE_M, Corridor, Floor, find_junctions, polyline_knots, polyline_point
from .floor_field import FieldOnFloor
from .seeds import TAG_SURVEY, rng_for
from .survey import BAR_ACC_NOISE, BAR_GYR_NOISE, bar_readings

LAYOUTS = ("loop", "ladder", "grid")
"""The built-in layouts of :func:`layout_lines`."""

UT_PER_AU = 50.0
"""µT per a.u. used to scale noise and hard-iron values given in a.u. to a floor in µT (the Xsens a.u.
is normalised to the earth's field where the sensor was calibrated, roughly 50 µT)."""


def unit_scale(unit: str) -> float:
    """How many of ``unit`` make one a.u. (1, 50 µT, 50 000 nT)."""
    return {"a.u.": 1.0, "uT": UT_PER_AU, "nT": 1000.0 * UT_PER_AU}[unit]


@dataclass(frozen=True)
class LayoutLines:
    """Corridor names and centre lines (m, floor frame) of a layout, and how it was made."""

    names: tuple[str, ...]
    lines: tuple[np.ndarray, ...]
    description: str


def _snap(values: np.ndarray, cell_length_m: float) -> np.ndarray:
    return np.round(values / cell_length_m) * cell_length_m


def loop_lines(cell_length_m: float, *, long_cells: int = 40, short_cells: int = 20) -> LayoutLines:
    """Four corridors round a rectangle, each starting where the previous ends (A east, B north, C west,
    D south): ``long_cells`` along x, ``short_cells`` along y."""
    w, h = long_cells * cell_length_m, short_cells * cell_length_m
    corners = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h], [0.0, 0.0]])
    lines = tuple(corners[i : i + 2].copy() for i in range(4))
    return LayoutLines(("A", "B", "C", "D"), lines, f"loop {long_cells}x{short_cells} cells")


def ladder_lines(
    cell_length_m: float, *, rails: int = 2, rungs: int = 4, rail_cells: int = 100, rung_cells: int = 20
) -> LayoutLines:
    """``rails`` parallel corridors along x (R1 at y = 0, R2 ``rung_cells`` above, …) and ``rungs`` cross
    corridors along y (X1 … at evenly spaced cell boundaries of the rails, the first and last at their
    ends) from the lowest rail to the highest."""
    if rails < 2 or rungs < 1:
        raise ValueError(f"a ladder needs at least 2 rails and 1 rung, got {rails} and {rungs}")
    w, gap = rail_cells * cell_length_m, rung_cells * cell_length_m
    xs = _snap(np.linspace(0.0, w, rungs) if rungs > 1 else np.array([0.5 * w]), cell_length_m)
    names, lines = [], []
    for r in range(rails):
        names.append(f"R{r + 1}")
        lines.append(np.array([[0.0, r * gap], [w, r * gap]]))
    for k, x in enumerate(xs):
        names.append(f"X{k + 1}")
        lines.append(np.array([[x, 0.0], [x, (rails - 1) * gap]]))
    return LayoutLines(
        tuple(names), tuple(lines), f"ladder of {rails} rails x {rail_cells} cells, {rungs} rungs"
    )


def grid_lines(
    cell_length_m: float, *, rows: int = 3, cols: int = 4, row_cells: int = 60, col_cells: int = 30
) -> LayoutLines:
    """``rows`` corridors along x (H1 at y = 0 …) of ``row_cells`` cells and ``cols`` corridors along y
    (V1 at x = 0 …) of ``col_cells`` cells crossing them, evenly spaced at cell boundaries."""
    if rows < 1 or cols < 1 or rows + cols < 2:
        raise ValueError(f"a grid needs at least 1 row and 1 column, got {rows} and {cols}")
    w, h = row_cells * cell_length_m, col_cells * cell_length_m
    ys = _snap(np.linspace(0.0, h, rows) if rows > 1 else np.array([0.5 * h]), cell_length_m)
    xs = _snap(np.linspace(0.0, w, cols) if cols > 1 else np.array([0.5 * w]), cell_length_m)
    names = [f"H{i + 1}" for i in range(rows)] + [f"V{j + 1}" for j in range(cols)]
    lines = [np.array([[0.0, y], [w, y]]) for y in ys] + [np.array([[x, 0.0], [x, h]]) for x in xs]
    return LayoutLines(
        tuple(names), tuple(lines), f"grid of {rows} rows x {row_cells} cells, {cols} columns x {col_cells}"
    )


def read_geojson_lines(path: str | os.PathLike[str]) -> LayoutLines:
    """Corridors from a GeoJSON FeatureCollection of named LineStrings in metres
    (:func:`sessions.floor_geojson.read_corridor_lines`; SessionError naming the file and feature)."""
    from ..floor_geojson import read_corridor_lines

    found = read_corridor_lines(path)
    return LayoutLines(
        tuple(c.name for c in found),
        tuple(np.asarray(c.xy, dtype=np.float64) for c in found),
        f"lines from {os.path.basename(os.fspath(path))}",
    )


def layout_lines(layout: str, cell_length_m: float, **sizes: int) -> LayoutLines:
    """A built-in layout by name (``loop``, ``ladder``, ``grid``) with its size options, or a GeoJSON path.

    Sizes (all optional): ``rows``, ``cols``, ``row_cells``, ``col_cells`` — the loop's long and short
    sides are ``row_cells`` and ``col_cells``; a ladder's rails are its rows, its rungs its columns.
    """
    given = {k: int(v) for k, v in sizes.items() if v is not None}
    if layout == "loop":
        extra = sorted(set(given) - {"row_cells", "col_cells"})
        if extra:
            named = ", ".join("--" + e.replace("_", "-") for e in extra)
            raise ValueError(f"a loop has no {named} (its sides are --row-cells and --col-cells)")
        return loop_lines(
            cell_length_m, long_cells=given.get("row_cells", 40), short_cells=given.get("col_cells", 20)
        )
    if layout == "ladder":
        return ladder_lines(
            cell_length_m,
            rails=given.get("rows", 2),
            rungs=given.get("cols", 4),
            rail_cells=given.get("row_cells", 100),
            rung_cells=given.get("col_cells", 20),
        )
    if layout == "grid":
        return grid_lines(
            cell_length_m,
            rows=given.get("rows", 3),
            cols=given.get("cols", 4),
            row_cells=given.get("row_cells", 60),
            col_cells=given.get("col_cells", 30),
        )
    if given:
        raise ValueError(f"--rows/--cols/--row-cells/--col-cells are for the built-in layouts, not {layout}")
    return read_geojson_lines(layout)


def simulate_floor_survey(
    field: FieldOnFloor,
    layout: LayoutLines,
    *,
    cell_length_m: float,
    seed: int,
    samples: int = 1000,
    noise_au: float = 0.004,
    rate_hz: float = 100.0,
    drift_au: float = 0.0005,
    name: str = "simulated floor",
    junction_tolerance_m: float = JUNCTION_TOLERANCE_M,
) -> Floor:
    """Survey every corridor of ``layout`` with the bar at each cell centre over ``field``.

    Each corridor gets ``ceil(line length / G)`` cells along its line (as ``import survey --floor`` and
    ``survey --floor`` count them; the last may be short, its centre held at the line's end); each cell
    ``samples`` readings
    at its centre (floor frame) with the corridor simulator's bar noise (:func:`sessions.sim.survey.
    bar_readings`; ``noise_au`` and ``drift_au`` are scaled to the field's unit by :func:`unit_scale`),
    corridor by corridor, cell by cell, from one stream ``default_rng([seed, TAG_SURVEY])``.  Junctions:
    :func:`sessions.floor.find_junctions`.

    Returns
    -------
    Floor
        metadata ``simulator`` = ``field.to_json()``, ``simulator_survey`` (the options as JSON),
        ``simulator_layout`` (the layout's description), ``source = "simulator"``.
    """
    if not (cell_length_m > 0):
        raise ValueError(f"cell length must be positive, got {cell_length_m}")
    if samples < 2:
        raise ValueError(f"need at least 2 samples per cell, got {samples}")
    if not (rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    scale = unit_scale(field.unit)
    rng = rng_for(seed, TAG_SURVEY)
    corridors = []
    for name_c, line in zip(layout.names, layout.lines, strict=True):
        length = float(polyline_knots(line)[-1])
        n = max(1, int(np.ceil(length / cell_length_m - 1e-6)))  # as import and the bar survey count them
        xy = polyline_point(line, (np.arange(n) + 0.5) * cell_length_m)
        z = field.field_floor(xy)
        mean, std = np.empty((n, 3)), np.empty((n, 3))
        for i in range(n):
            _, _, mag = bar_readings(
                z[i],
                samples,
                noise_au=noise_au * scale,
                rng=rng,
                drift_au=drift_au * scale,
                acc_noise=BAR_ACC_NOISE,
                gyr_noise=BAR_GYR_NOISE,
            )
            mean[i] = mag.mean(axis=0)
            std[i] = mag.std(axis=0, ddof=1)
        corridors.append(Corridor(name_c, line, mean, std, np.full(n, samples, dtype=np.int64)))
    options = {
        "seed": int(seed),
        "samples": int(samples),
        "noise_au": float(noise_au),
        "rate_hz": float(rate_hz),
        "drift_au": float(drift_au),
        "cell_length_m": float(cell_length_m),
    }
    return Floor(
        name=name,
        cell_length_m=float(cell_length_m),
        corridors=tuple(corridors),
        junctions=tuple(find_junctions([c.polyline_xy for c in corridors], junction_tolerance_m)),
        unit=field.unit,
        device="simulated MTi",
        metadata={
            "simulator": field.to_json(),
            "simulator_survey": json.dumps(options),
            "simulator_layout": layout.description,
            "source": "simulator",
        },
    )


def layout_of(names: Sequence[str], lines: Sequence[np.ndarray], description: str) -> LayoutLines:
    """A :class:`LayoutLines` from names and lines (e.g. a floor's own corridors)."""
    return LayoutLines(tuple(names), tuple(np.asarray(x, dtype=np.float64) for x in lines), description)


__all__ = [
    "LAYOUTS",
    "UT_PER_AU",
    "LayoutLines",
    "grid_lines",
    "ladder_lines",
    "layout_lines",
    "layout_of",
    "loop_lines",
    "read_geojson_lines",
    "simulate_floor_survey",
    "unit_scale",
]
