"""Survey by walking: a route's 1-D signature from walks that carry landmark fixes (``magloc map``).

For each walk with fixes (time and position along the route, ``WalkTruth.kind == "fixes"``):

1. **Where the walker was between fixes**, from the walk's own steps: the distance walked between two fixes
   is shared out in proportion to Σ y_a,max of the steps taken (eq. (10) with the α that makes the two
   fixes meet), so a walker who slows down between two landmarks is placed right; with no step between
   two fixes the position is interpolated in time.  Samples before the first fix, after the last, and
   between two fixes at the same landmark (a standstill, or a turn on the spot) are left out.
2. **The magnetometer in a frame tied to the route**: each sample levelled with the low-passed gravity
   (z up, x and y the phone's own axes turned level), then turned by π about z on the way back, so that
   +y points along the route towards increasing position whichever way the walker goes — for a phone
   held in front, pointing where it walks.  The holding (a yaw between the phone and the walking
   direction) and each phone's residual offset are then fitted per pass (one walk, one direction): a
   rotation about z and an offset that bring the pass onto the others (twice, onto their mean).
3. **Cells**: every sample of every pass averaged into cells of G metres along the route, with the
   per-cell spread, the sample count, the passes that cover the cell and the disagreement between passes
   (RMS over passes of the distance of a pass's cell mean from the map's, µT per cell and overall: the
   map's quality in one number).

The result is an ordinary :class:`~sessions.model.Survey` in the walks' unit; ``localize``, ``evaluate``
and ``view`` take it as any other.  A route with corners is mapped in its own bent frame (the phone
turns with the route), so the localizer sees it as one straight corridor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sessions.model import Survey, Walk

from .errors import LocalizerError
from .kabsch import yaw_fit
from .prepare import level_field
from .segments import distance_knots, whole_walk
from .settings import LocalizerSettings
from .steps import Steps, detect_steps

TURN_ROUND = np.diag([-1.0, -1.0, 1.0])
"""C(e_z, π): the levelled field of a walker going back, expressed in the route's frame."""

ALIGN_ROUNDS = 2
"""Rounds of fitting each pass onto the mean of the others (the first onto the longest pass)."""


@dataclass(frozen=True, eq=False)
class Pass:
    """One walk's samples in one direction, placed on the route, in the route frame."""

    walk: str
    direction: int
    """+1 walking towards increasing position, −1 back."""
    position_m: np.ndarray
    field_route: np.ndarray
    """(n, 3), the walk's unit; after alignment, in the map's frame."""


@dataclass(frozen=True, eq=False)
class RouteMapReport:
    """How the map was made and how well its walks agree."""

    walks: list[str]
    passes: list[str]
    """``walk (out)`` / ``walk (back)`` with the fitted yaw (degrees) and offset norm."""
    cells: int
    cells_covered: int
    route_length_m: float
    disagreement_rms: float
    """RMS over cells (covered by two passes or more) of each cell's disagreement, in the map's unit."""
    disagreement_by_cell: np.ndarray = field(repr=False)
    """(N,) RMS over the passes covering each cell of ‖pass mean − map mean‖ (NaN: fewer than two)."""
    passes_by_cell: np.ndarray = field(repr=False)
    unit: str = "uT"

    def lines(self) -> list[str]:
        return [
            f"map: {len(self.walks)} walk(s), {len(self.passes)} passes, route {self.route_length_m:.1f} m, "
            f"{self.cells_covered}/{self.cells} cells covered",
            *[f"  pass {p}" for p in self.passes],
            f"disagreement between passes: {self.disagreement_rms:.2f} {self.unit} RMS over cells "
            f"(worst cell {np.nanmax(self.disagreement_by_cell):.2f} {self.unit})"
            if np.isfinite(self.disagreement_by_cell).any()
            else "disagreement between passes: - (no cell is covered twice)",
        ]

    def to_json(self) -> dict[str, object]:
        return {
            "walks": self.walks,
            "passes": self.passes,
            "cells": self.cells,
            "cells_covered": self.cells_covered,
            "route_length_m": self.route_length_m,
            "disagreement_rms": _num(self.disagreement_rms),
            "disagreement_by_cell": [_num(v) for v in self.disagreement_by_cell],
            "passes_by_cell": [int(v) for v in self.passes_by_cell],
            "unit": self.unit,
        }


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _cumulative_steps(time_s: np.ndarray, steps: Steps) -> np.ndarray:
    """Σ y_a,max walked by each sample time: the walk's distance knots (each step's share growing
    linearly from its start to its heel strike, flat while standing) interpolated."""
    if steps.count == 0:
        return np.zeros_like(time_s)
    return np.interp(time_s, *distance_knots(whole_walk(steps), steps))


def walk_positions(walk: Walk, steps: Steps) -> tuple[np.ndarray, np.ndarray]:
    """Position along the route (m) and walking direction (+1, −1; 0 where left out) of each sample."""
    truth = walk.truth
    if truth is None or truth.kind != "fixes" or truth.position_m is None:
        raise LocalizerError("the walk has no landmark fixes (time and position along the route)")
    ft = np.asarray(truth.time_s, dtype=np.float64)
    fp = np.asarray(truth.position_m, dtype=np.float64)
    keep = np.isfinite(ft) & np.isfinite(fp)
    ft, fp = ft[keep], fp[keep]
    if ft.size < 2:
        raise LocalizerError("the walk has fewer than two fixes with a position along the route")
    order = np.argsort(ft, kind="stable")
    ft, fp = ft[order], fp[order]
    t = walk.time_s
    c = _cumulative_steps(t, steps)
    c_fix = np.interp(ft, t, c)
    pos = np.full(t.shape, np.nan)
    direction = np.zeros(t.shape, dtype=np.int64)
    for i in range(ft.size - 1):
        inside = (t >= ft[i]) & (t < ft[i + 1])
        dp = fp[i + 1] - fp[i]
        if abs(dp) < 1e-6:
            continue  # a standstill (or a turn on the spot) at one landmark: left out
        dc = c_fix[i + 1] - c_fix[i]
        if dc > 1e-9:  # steps between the fixes: distance in proportion to Σ y_a,max
            share = (c[inside] - c_fix[i]) / dc
        else:  # no step detected: constant speed
            share = (t[inside] - ft[i]) / (ft[i + 1] - ft[i])
        pos[inside] = fp[i] + dp * np.clip(share, 0.0, 1.0)
        direction[inside] = 1 if dp > 0 else -1
    return pos, direction


def _passes(name: str, walk: Walk, settings: LocalizerSettings, scale: float) -> list[Pass]:
    """The walk cut into passes (runs of one direction) in the route frame, values divided by ``scale``
    (the map's unit)."""
    steps = detect_steps(walk.time_s, walk.acc_body, settings)
    pos, direction = walk_positions(walk, steps)
    level = level_field(walk.time_s, walk.acc_body, walk.mag_body, window_s=1.0)
    route = np.where((direction < 0)[:, None], level @ TURN_ROUND.T, level) / scale
    out: list[Pass] = []
    edges = np.flatnonzero(np.diff(direction) != 0) + 1
    for run in np.split(np.arange(len(direction)), edges):
        if run.size and direction[run[0]] != 0:
            ok = np.isfinite(pos[run]) & np.all(np.isfinite(route[run]), axis=1)
            if ok.sum() >= 2:
                out.append(Pass(name, int(direction[run[0]]), pos[run][ok], route[run][ok]))
    return out


def _bin(p: Pass, n_cells: int, G: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell mean (NaN where empty) and count of one pass."""
    mean, _, count = _cell_means([p], n_cells, G)
    return mean, count


def _aligned(p: Pass, C: np.ndarray, h: np.ndarray) -> Pass:
    """The pass brought onto the map: its field a ≈ C b + h, so b = Cᵀ (a − h)."""
    return Pass(p.walk, p.direction, p.position_m, (p.field_route - h) @ C)


def build_route_map(
    walks: list[tuple[str, Walk]],
    cell_length_m: float,
    *,
    settings: LocalizerSettings | None = None,
    route_name: str = "",
) -> tuple[Survey, RouteMapReport]:
    """The route's survey from ``(name, walk)`` pairs with landmark fixes (see the module docstring).

    ``settings``' step detection finds the steps (default: the hand-held profile's).  The map is in the
    first walk's magnetometer unit; every walk must share it.
    """
    if not walks:
        raise LocalizerError("no walk to map")
    if not cell_length_m > 0:
        raise LocalizerError(f"the cell length must be positive, got {cell_length_m}")
    s = settings or LocalizerSettings.handheld()
    unit = walks[0][1].mag_unit
    for name, w in walks:
        if w.mag_unit != unit:
            raise LocalizerError(f"{name}: magnetometer in {w.mag_unit}, the first walk's is in {unit}")
    passes = [p for name, w in walks for p in _passes(name, w, s, 1.0)]
    if not passes:
        raise LocalizerError("no walk has samples between two fixes at different places")
    length = max(float(np.max(p.position_m)) for p in passes)
    G = float(cell_length_m)
    n = max(1, int(math.ceil(length / G - 1e-9)))
    # fit every pass onto the others: first onto the pass covering most cells, then onto the mean
    binned = [_bin(p, n, G) for p in passes]
    ref = max(range(len(passes)), key=lambda i: int((binned[i][1] > 0).sum()))
    target = binned[ref][0]
    fits: list[tuple[np.ndarray, np.ndarray]] = [(np.eye(3), np.zeros(3))] * len(passes)
    for _ in range(ALIGN_ROUNDS):
        fits = [_fit_onto(mean, target) for mean, _ in binned]
        aligned = [_aligned(p, C, h) for p, (C, h) in zip(passes, fits, strict=True)]
        target = _cell_means(aligned, n, G)[0]
    aligned = [_aligned(p, C, h) for p, (C, h) in zip(passes, fits, strict=True)]
    mean, std, count = _cell_means(aligned, n, G)
    pass_means = np.stack([_bin(p, n, G)[0] for p in aligned])  # (P, N, 3)
    covered = np.all(np.isfinite(pass_means), axis=2)
    n_passes = covered.sum(axis=0)
    dist2 = np.where(covered, np.sum((pass_means - mean[None]) ** 2, axis=2), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        by_cell = np.where(n_passes >= 2, np.sqrt(dist2.sum(axis=0) / np.maximum(n_passes, 1)), np.nan)
    rms = float(np.sqrt(np.nanmean(by_cell**2))) if np.isfinite(by_cell).any() else math.nan
    names = [name for name, _ in walks]
    labels = [
        f"{p.walk} ({'out' if p.direction > 0 else 'back'}): yaw {_yaw_deg(C):+.1f} deg, "
        f"offset {float(np.linalg.norm(h)):.1f} {unit}"
        for p, (C, h) in zip(passes, fits, strict=True)
    ]
    report = RouteMapReport(
        walks=names,
        passes=labels,
        cells=n,
        cells_covered=int((count > 0).sum()),
        route_length_m=length,
        disagreement_rms=rms,
        disagreement_by_cell=by_cell,
        passes_by_cell=n_passes,
        unit=unit,
    )
    survey = Survey(
        corridor=route_name or "route",
        cell_length_m=G,
        signature_nav=mean,
        std_nav=std,
        count=count,
        unit=unit,
        device=walks[0][1].device,
        metadata={
            "source": "magloc map (survey by walking: landmark-tagged walks)",
            "walks": ", ".join(names),
            "frame": "route: levelled, +y along the route towards increasing position, z up",
            "disagreement_rms": f"{rms:.3f} {unit}",
            "passes": "; ".join(labels),
        },
    )
    return survey, report


def _yaw_deg(C: np.ndarray) -> float:
    return math.degrees(math.atan2(C[1, 0], C[0, 0]))


def _fit_onto(pass_mean: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation about z and offset with pass ≈ C target + h over the cells both cover (identity, zero
    when they share fewer than three)."""
    both = np.all(np.isfinite(pass_mean), axis=1) & np.all(np.isfinite(target), axis=1)
    if both.sum() < 3:
        return np.eye(3), np.zeros(3)
    C, h, _ = yaw_fit(pass_mean[both], target[both])
    return C, h


def _cell_means(passes: list[Pass], n: int, G: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, per-axis std (NaN where empty) and sample count per cell over every sample of ``passes``."""
    pos = np.concatenate([p.position_m for p in passes])
    f = np.concatenate([p.field_route for p in passes])
    k = np.clip((pos / G).astype(np.int64), 0, n - 1)
    count = np.bincount(k, minlength=n)
    sums = np.stack([np.bincount(k, weights=f[:, j], minlength=n) for j in range(3)], 1)
    sq = np.stack([np.bincount(k, weights=f[:, j] ** 2, minlength=n) for j in range(3)], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / count[:, None]
        var = np.maximum(sq / count[:, None] - mean**2, 0.0) * (count / np.maximum(count - 1, 1))[:, None]
    empty = count == 0
    mean[empty] = np.nan
    std = np.sqrt(var)
    std[empty] = np.nan
    return mean, std, count


def read_fixes_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    """``time_s,position_m`` rows (a header line naming them; seconds from the walk's first sample and
    metres along the route)."""
    from sessions.errors import SessionError
    from sessions.import_report import ImportReport
    from sessions.table_reading import named_columns, numeric_rows, read_table

    report = ImportReport(path)
    table = read_table(Path(path), report, what="fixes")
    cols = named_columns(table, ["time_s", "position_m"])
    rows, _ = numeric_rows(table, cols, report)
    if rows.shape[0] < 2:
        raise SessionError(path, "fewer than two fixes (time_s, position_m)")
    return rows[:, 0], rows[:, 1]


def read_mapping_walk(path: str, fixes: tuple[np.ndarray, np.ndarray] | None = None) -> Walk:
    """A walk to map from: a GetSensorData log (its POSI fixes placed along the route through their
    landmarks) or a walk file; ``fixes`` (times, positions) replace the walk's own."""
    import dataclasses

    from sessions import load_walk
    from sessions.importers import import_walk_getsensordata
    from sessions.magic import sniff
    from sessions.model import WalkTruth

    p = Path(path)
    if p.is_file() and sniff(p) in ("hdf5", "mcap", "mcap-cut"):
        walk = load_walk(p)
    else:
        walk = import_walk_getsensordata(p, fix_positions_m=None if fixes else "route")[0]
    if fixes is not None:
        truth = WalkTruth(time_s=fixes[0], position_m=fixes[1], kind="fixes")
        walk = dataclasses.replace(walk, truth=truth)
    return walk


__all__ = ["RouteMapReport", "build_route_map", "read_fixes_csv", "read_mapping_walk", "walk_positions"]
