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

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sessions.floor import Floor, Junction
from sessions.landmarks import SAME_LANDMARK_M, local_xy_m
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


# ------------------------------------------------------------------------------------------ routes → floor

ROUTE_TO_CORRIDOR = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""The route frame (+y along the route, z up) → the corridor frame of :mod:`sessions.floor` (+x along)."""


@dataclass(frozen=True, eq=False)
class RouteFloorReport:
    """How a floor was joined from routes, and how well its walks agree."""

    corridors: list[str]
    routes: list[RouteMapReport]
    """Per corridor: its route map's report (passes, cells, disagreement between passes)."""
    junctions: list[str]
    """Per junction: its corridors, the distance along each and how far their cells there disagree."""
    junction_disagreement: np.ndarray = field(repr=False)
    """(J,) RMS over a junction's pairs of corridors of ‖z_a − z_b‖ (floor frame) at its cells."""
    disagreement_rms: float = math.nan
    """RMS over every cell of every corridor covered by two passes or more."""
    unjoined: str = ""
    """The routes sharing no landmark with another, with the distance to the nearest other landmark."""
    unit: str = "uT"

    def lines(self) -> list[str]:
        out = [f"floor: {len(self.corridors)} corridors (one per route), {len(self.junctions)} junctions"]
        for name, r in zip(self.corridors, self.routes, strict=True):
            out.append(f"corridor {name!r}: " + r.lines()[0].removeprefix("map: "))
            out += [f"  {line}" for line in r.lines()[1:]]
        out += [f"junction {j}" for j in self.junctions]
        if self.unjoined:
            out.append(self.unjoined)
        rms = f"{self.disagreement_rms:.2f} {self.unit}" if math.isfinite(self.disagreement_rms) else "-"
        out.append(f"disagreement between passes over the floor: {rms} RMS over cells")
        return out

    def to_json(self) -> dict[str, object]:
        return {
            "corridors": self.corridors,
            "routes": [r.to_json() for r in self.routes],
            "junctions": self.junctions,
            "junction_disagreement": [_num(v) for v in self.junction_disagreement],
            "disagreement_rms": _num(self.disagreement_rms),
            "unjoined": self.unjoined,
            "unit": self.unit,
        }


@dataclass
class _Route:
    landmarks: list[int]
    walks: list[int] = field(default_factory=list)


def _landmark_fixes(name: str, walk: Walk) -> tuple[np.ndarray, np.ndarray]:
    truth = walk.truth
    if truth is None or truth.kind != "fixes" or truth.time_s is None:
        raise LocalizerError(f"{name}: the walk has no landmark fixes")
    lat, lon = truth.fix_latitude_deg, truth.fix_longitude_deg
    if lat is None or lon is None or not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise LocalizerError(
            f"{name}: its fixes have no latitude and longitude (a floor of routes is placed from its "
            "landmarks'; a GetSensorData log's POSI lines carry them)"
        )
    return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)


def build_route_floor(
    walks: list[tuple[str, Walk]],
    cell_length_m: float,
    *,
    settings: LocalizerSettings | None = None,
    name: str = "",
    landmark_tolerance_m: float = SAME_LANDMARK_M,
) -> tuple[Floor, RouteFloorReport]:
    """Routes walked with landmark fixes joined into one floor at the landmarks they share.

    Every fix's landmark is placed on a common plan (metres east and north of the first walk's first
    landmark, from its latitude and longitude); fixes closer than ``landmark_tolerance_m`` are one
    landmark.  Walks through the same landmarks in the same or the reverse order are one **route**; each
    route becomes a corridor: its polyline runs through its landmarks in the order its first walk reached
    them, its signature is :func:`build_route_map` of its walks (fix positions measured along that
    polyline), turned from the route frame (+y along) into the corridor frame (+x along) and so into the
    floor frame.  A landmark on two routes or more is a junction.
    """
    if not walks:
        raise LocalizerError("no walk to map")
    if not landmark_tolerance_m > 0:
        raise LocalizerError(f"the landmark tolerance must be positive, got {landmark_tolerance_m}")
    fixes = [_landmark_fixes(n, w) for n, w in walks]
    xy = local_xy_m(np.concatenate([f[0] for f in fixes]), np.concatenate([f[1] for f in fixes]))
    landmarks: list[np.ndarray] = []
    fix_landmark: list[np.ndarray] = []
    start = 0
    for lat, _ in fixes:
        ids = []
        for p in xy[start : start + lat.size]:
            near = [k for k, q in enumerate(landmarks) if np.hypot(*(p - q)) < landmark_tolerance_m]
            if not near:
                landmarks.append(p)
            ids.append(near[0] if near else len(landmarks) - 1)
        fix_landmark.append(np.array(ids, dtype=np.int64))
        start += lat.size
    routes: list[_Route] = []
    for i, fix_ids in enumerate(fix_landmark):
        seq = list(dict.fromkeys(fix_ids.tolist()))  # in the order first reached
        if len(seq) < 2:
            raise LocalizerError(f"{walks[i][0]}: its fixes are all at one landmark (a route needs two)")
        for r in routes:
            if seq in (r.landmarks, r.landmarks[::-1]):
                r.walks.append(i)
                break
        else:
            routes.append(_Route(seq, [i]))
    pts = np.asarray(landmarks)
    surveys: list[Survey] = []
    polylines: list[np.ndarray] = []
    reports: list[RouteMapReport] = []
    names = [f"route-{k + 1}" for k in range(len(routes))]
    along: list[dict[int, float]] = []
    for r, corridor in zip(routes, names, strict=True):
        line = pts[r.landmarks]
        knots = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
        at = dict(zip(r.landmarks, knots.tolist(), strict=True))
        placed = []
        for i in r.walks:
            n, w = walks[i]
            position = np.array([at[k] for k in fix_landmark[i]])
            assert w.truth is not None  # walks without fixes were refused above
            placed.append(
                (n, dataclasses.replace(w, truth=dataclasses.replace(w.truth, position_m=position)))
            )
        sv, rep = build_route_map(placed, cell_length_m, settings=settings, route_name=corridor)
        surveys.append(
            dataclasses.replace(
                sv,
                signature_nav=sv.signature_nav @ ROUTE_TO_CORRIDOR.T,
                std_nav=np.abs(sv.std_nav @ ROUTE_TO_CORRIDOR.T),
            )
        )
        polylines.append(line)
        reports.append(rep)
        along.append(at)
    units = {s.unit for s in surveys}
    if len(units) > 1:
        raise LocalizerError(
            f"the routes' walks have different magnetometer units: {', '.join(sorted(units))}"
        )
    floor = Floor.from_corridor_surveys(
        name or "routes",
        surveys,
        polylines,
        metadata={
            "source": "magloc map --floor (survey by walking: routes joined at shared landmarks)",
            "walks": ", ".join(n for n, _ in walks),
            "routes": "; ".join(
                f"{c}: " + ", ".join(walks[i][0] for i in r.walks) for c, r in zip(names, routes, strict=True)
            ),
            "frame": "floor: metres east (x) and north (y) of the first landmark, z up",
            "landmark_tolerance_m": f"{landmark_tolerance_m:g}",
        },
    )
    junctions = [
        Junction(
            xy=(float(pts[k][0]), float(pts[k][1])),
            members=tuple((c, at[k]) for c, at in enumerate(along) if k in at),
        )
        for k in range(len(pts))
        if sum(k in at for at in along) >= 2
    ]
    floor = dataclasses.replace(floor, junctions=tuple(junctions))
    g = floor.cell_length_m
    junction_lines, junction_rms = [], []
    for j in junctions:
        cells = [(c, min(int(s / g), floor.corridors[c].n_cells - 1)) for c, s in j.members]
        z = [floor.corridors[c].signature_floor[m] for c, m in cells]
        d = [float(np.linalg.norm(a - b)) for ia, a in enumerate(z) for b in z[ia + 1 :]]
        rms = float(np.sqrt(np.nanmean(np.square(d))))
        junction_rms.append(rms)
        members = ", ".join(
            f"{names[c]!r} at {s:.2f} m (cell {m + 1})"
            for (c, s), (_, m) in zip(j.members, cells, strict=True)
        )
        junction_lines.append(
            f"at ({j.xy[0]:.2f}, {j.xy[1]:.2f}) m: {members}; cells disagree by {rms:.2f} {floor.unit}"
        )
    lonely = []
    for a, r in enumerate(routes):
        if len(routes) > 1 and not any(a in dict(j.members) for j in junctions):
            others = [k for b, q in enumerate(routes) if b != a for k in q.landmarks]
            d = np.hypot(*(pts[r.landmarks][:, None] - pts[others][None]).transpose(2, 0, 1))
            lonely.append(f"{names[a]} ({float(d.min()):.1f} m from another route's landmark)")
    unjoined = (
        f"not joined (no landmark shared within {landmark_tolerance_m:g} m): " + ", ".join(lonely)
        if lonely
        else ""
    )
    by_cell = np.concatenate([r.disagreement_by_cell for r in reports])
    overall = float(np.sqrt(np.nanmean(by_cell**2))) if np.isfinite(by_cell).any() else math.nan
    report = RouteFloorReport(
        corridors=names,
        routes=reports,
        junctions=junction_lines,
        junction_disagreement=np.array(junction_rms),
        disagreement_rms=overall,
        unjoined=unjoined,
        unit=floor.unit,
    )
    return floor, report


__all__ = [
    "ROUTE_TO_CORRIDOR",
    "RouteFloorReport",
    "RouteMapReport",
    "build_route_floor",
    "build_route_map",
    "read_fixes_csv",
    "read_mapping_walk",
    "walk_positions",
]
