"""A floor: corridors (polylines in floor coordinates, each with its own cells and signature) joined at
junctions.

Frames and conventions (extending :mod:`sessions.model`):

* **floor frame** ``floor``: x and y in metres on the floor plan, z up.  Every corridor's polyline and its
  signature (:attr:`Corridor.signature_floor`) are expressed in it, so that corridors share one
  navigation frame and the field is the same vector where two corridors meet.
* **corridor frame**: the single-corridor navigation frame of :mod:`sessions.model` at a cell: x along
  the corridor (increasing cells), z up.  :meth:`Corridor.survey` rotates the floor-frame signature into
  it cell by cell (about z, by the polyline's heading at the cell centre), which is what the localizer
  matches walks against.
* a position on the floor is ``(corridor index, s)``: ``s`` metres along the corridor's polyline from its
  first vertex; cell ``m`` (1-based) spans ``[(m - 1) G, m G)`` of it.
* a single-corridor :class:`~sessions.model.Survey` is a floor with one corridor whose polyline runs from
  (0, 0) along +x (:meth:`Floor.from_survey`); its floor and corridor frames coincide.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .model import Survey, check_unit

JUNCTION_TOLERANCE_M = 1.0
"""Default distance (m) within which two corridors' lines count as meeting (:func:`find_junctions`)."""


def _polyline(name: str, value: object) -> np.ndarray:
    xy = np.asarray(value, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 2:
        raise ValueError(f"corridor {name!r}: polyline must have shape (K >= 2, 2), got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise ValueError(f"corridor {name!r}: polyline has non-finite vertices")
    if np.any(np.linalg.norm(np.diff(xy, axis=0), axis=1) <= 0):
        raise ValueError(f"corridor {name!r}: polyline repeats a vertex")
    return xy


def polyline_knots(xy: np.ndarray) -> np.ndarray:
    """Arc length (m) at each vertex of a polyline, from its first vertex."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])


def polyline_point(xy: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Points (…, 2) at arc lengths ``s`` along the polyline (clamped to its ends)."""
    knots = polyline_knots(xy)
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, knots[-1])
    return np.stack([np.interp(s, knots, xy[:, 0]), np.interp(s, knots, xy[:, 1])], axis=-1)


def polyline_heading(xy: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Heading (rad, from floor +x towards +y) of the polyline's piece at arc lengths ``s``."""
    knots = polyline_knots(xy)
    d = np.diff(xy, axis=0)
    piece_heading = np.arctan2(d[:, 1], d[:, 0])
    s = np.asarray(s, dtype=np.float64)
    piece = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, len(piece_heading) - 1)
    return piece_heading[piece]


def rotation_z(heading_rad: np.ndarray) -> np.ndarray:
    """(…, 3, 3) rotations about z by ``heading_rad``: corridor frame → floor frame."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    r = np.zeros(np.shape(heading_rad) + (3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


@dataclass(frozen=True, eq=False)
class Corridor:
    """One corridor of a floor.

    Attributes
    ----------
    name : str
        Unique within the floor.
    polyline_xy : ndarray, shape (K, 2)
        The corridor's centre line on the floor plan, metres; cells run along it from its first vertex.
    signature_floor : ndarray, shape (N_cell, 3)
        z_sig,m at each cell centre, floor frame; NaN for a cell never surveyed.
    std_floor : ndarray, shape (N_cell, 3)
        Per-axis standard deviation of the samples averaged into each cell (floor frame).
    count : ndarray of int, shape (N_cell,)
        Samples averaged into each cell (0 = missing).
    """

    name: str
    polyline_xy: np.ndarray
    signature_floor: np.ndarray
    std_floor: np.ndarray
    count: np.ndarray

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a corridor needs a name")
        object.__setattr__(self, "polyline_xy", _polyline(self.name, self.polyline_xy))
        z = np.asarray(self.signature_floor, dtype=np.float64)
        if z.ndim != 2 or z.shape[1] != 3 or z.shape[0] < 1:
            raise ValueError(f"corridor {self.name!r}: signature must have shape (N >= 1, 3), got {z.shape}")
        std = np.asarray(self.std_floor, dtype=np.float64)
        count = np.asarray(self.count, dtype=np.int64)
        if std.shape != z.shape or count.shape != (z.shape[0],):
            raise ValueError(f"corridor {self.name!r}: std/count shapes do not match {z.shape[0]} cells")
        object.__setattr__(self, "signature_floor", z)
        object.__setattr__(self, "std_floor", std)
        object.__setattr__(self, "count", count)

    @property
    def n_cells(self) -> int:
        return int(self.signature_floor.shape[0])

    @property
    def line_length_m(self) -> float:
        return float(polyline_knots(self.polyline_xy)[-1])

    def cell_centres_s(self, cell_length_m: float) -> np.ndarray:
        return (np.arange(self.n_cells) + 0.5) * cell_length_m

    def xy_at(self, s: np.ndarray | float) -> np.ndarray:
        return polyline_point(self.polyline_xy, s)

    def heading_at(self, s: np.ndarray | float) -> np.ndarray:
        return polyline_heading(self.polyline_xy, s)

    def to_corridor_frame(self, vectors_floor: np.ndarray, cell_length_m: float) -> np.ndarray:
        """Cell vectors (N_cell, 3) in the floor frame → the corridor frame of each cell."""
        r = rotation_z(self.heading_at(self.cell_centres_s(cell_length_m)))
        return np.einsum("nji,nj->ni", r, vectors_floor)  # Rᵀ v

    def survey(self, floor: Floor) -> Survey:
        """This corridor as a single-corridor :class:`Survey` (signature in the corridor frame)."""
        g = floor.cell_length_m
        z = self.to_corridor_frame(self.signature_floor, g)
        std = np.abs(self.to_corridor_frame(self.std_floor, g))  # per-axis spread, rotated (approximate)
        return Survey(
            corridor=self.name,
            cell_length_m=g,
            signature_nav=z,
            std_nav=std,
            count=self.count,
            unit=floor.unit,
            device=floor.device,
            created=floor.created,
            metadata=dict(floor.metadata),
        )


@dataclass(frozen=True)
class Junction:
    """Where corridors meet: a point on the floor and, for each corridor through it, the distance along
    that corridor (metres from its first vertex)."""

    xy: tuple[float, float]
    members: tuple[tuple[int, float], ...]

    def at(self, corridor: int) -> float | None:
        for c, s in self.members:
            if c == corridor:
                return s
        return None


@dataclass(frozen=True, eq=False)
class Floor:
    """Corridors in one floor frame with one cell length, and the junctions joining them."""

    name: str
    cell_length_m: float
    corridors: tuple[Corridor, ...]
    junctions: tuple[Junction, ...] = ()
    unit: str = "a.u."
    device: str = ""
    created: str = ""
    metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "corridors", tuple(self.corridors))
        object.__setattr__(self, "junctions", tuple(self.junctions))
        check_unit(self.unit)
        if not (self.cell_length_m > 0):
            raise ValueError(f"cell length must be positive, got {self.cell_length_m}")
        if not self.corridors:
            raise ValueError("a floor needs at least one corridor")
        names = [c.name for c in self.corridors]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"corridor names must be unique; repeated: {', '.join(dup)}")
        for j in self.junctions:
            for c, s in j.members:
                if not 0 <= c < len(self.corridors):
                    raise ValueError(f"junction at {j.xy} names corridor index {c} of {len(self.corridors)}")
                if not -self.cell_length_m <= s <= self.corridors[c].line_length_m + self.cell_length_m:
                    raise ValueError(
                        f"junction at {j.xy}: {s:.2f} m is off corridor {self.corridors[c].name!r}"
                    )

    # -- lookup --------------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.corridors]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no corridor {name!r} on this floor (it has {', '.join(self.names)})") from None

    @property
    def n_cells(self) -> int:
        return sum(c.n_cells for c in self.corridors)

    @property
    def length_m(self) -> float:
        return self.n_cells * self.cell_length_m

    def junctions_of(self, corridor: int) -> list[tuple[int, float]]:
        """(junction index, distance along ``corridor``) for every junction on it, in order along it."""
        out = [(k, s) for k, j in enumerate(self.junctions) for c, s in j.members if c == corridor]
        return sorted(out, key=lambda t: t[1])

    def xy(self, corridor: int, s: np.ndarray | float) -> np.ndarray:
        return self.corridors[corridor].xy_at(s)

    def survey(self, corridor: int | str = 0) -> Survey:
        """One corridor as a single-corridor survey (signature in its corridor frame)."""
        i = self.index(corridor) if isinstance(corridor, str) else corridor
        return self.corridors[i].survey(self)

    # -- building --------------------------------------------------------------------------------------

    @classmethod
    def from_survey(cls, survey: Survey) -> Floor:
        """A single-corridor survey as a floor of one corridor from (0, 0) along +x."""
        corridor = Corridor(
            name=survey.corridor or "corridor",
            polyline_xy=np.array([[0.0, 0.0], [survey.length_m, 0.0]]),
            signature_floor=survey.signature_nav,
            std_floor=survey.std_nav,
            count=survey.count,
        )
        return cls(
            name=survey.corridor or "corridor",
            cell_length_m=survey.cell_length_m,
            corridors=(corridor,),
            unit=survey.unit,
            device=survey.device,
            created=survey.created,
            metadata=dict(survey.metadata),
        )

    @classmethod
    def from_corridor_surveys(
        cls,
        name: str,
        surveys: Sequence[Survey],
        polylines: Sequence[np.ndarray],
        *,
        junction_tolerance_m: float = JUNCTION_TOLERANCE_M,
        metadata: dict[str, str] | None = None,
    ) -> Floor:
        """Corridors from single-corridor surveys (signature in each corridor's own frame) laid along
        ``polylines``; junctions found where the lines meet (:func:`find_junctions`)."""
        if len(surveys) != len(polylines) or not surveys:
            raise ValueError("one polyline per survey, at least one")
        g = surveys[0].cell_length_m
        unit = surveys[0].unit
        corridors = []
        for sv, line in zip(surveys, polylines, strict=True):
            if not np.isclose(sv.cell_length_m, g) or sv.unit != unit:
                raise ValueError("every corridor of a floor must share one cell length and unit")
            c = Corridor(sv.corridor, line, np.zeros((sv.n_cells, 3)), np.zeros((sv.n_cells, 3)), sv.count)
            r = rotation_z(c.heading_at(c.cell_centres_s(g)))
            corridors.append(
                dataclasses.replace(
                    c,
                    signature_floor=np.einsum("nij,nj->ni", r, sv.signature_nav),
                    std_floor=np.abs(np.einsum("nij,nj->ni", r, sv.std_nav)),
                )
            )
        lines = [c.polyline_xy for c in corridors]
        return cls(
            name=name,
            cell_length_m=g,
            corridors=tuple(corridors),
            junctions=tuple(find_junctions(lines, junction_tolerance_m)),
            unit=unit,
            device=surveys[0].device,
            created=surveys[0].created,
            metadata=dict(metadata or {}),
        )

    def with_junctions(self, tolerance_m: float = JUNCTION_TOLERANCE_M) -> Floor:
        """A copy with its junctions found again from the corridors' lines."""
        lines = [c.polyline_xy for c in self.corridors]
        return dataclasses.replace(self, junctions=tuple(find_junctions(lines, tolerance_m)))


# ---------------------------------------------------------------------------------------------- junctions


def _closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    d = b - a
    t = float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0))
    return t, a + t * d


def _segment_intersection(
    a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray
) -> tuple[float, float] | None:
    """Parameters (t, u) in [0, 1]² where segments a and b cross, or None (parallel or apart)."""
    da, db = a1 - a0, b1 - b0
    den = da[0] * db[1] - da[1] * db[0]
    if abs(den) < 1e-12:
        return None
    w = b0 - a0
    t = (w[0] * db[1] - w[1] * db[0]) / den
    u = (w[0] * da[1] - w[1] * da[0]) / den
    if -1e-9 <= t <= 1 + 1e-9 and -1e-9 <= u <= 1 + 1e-9:
        return float(t), float(u)
    return None


def _meetings(a: np.ndarray, b: np.ndarray, tol: float) -> list[tuple[np.ndarray, float, float]]:
    """Points where polylines a and b meet within ``tol``: (xy, s along a, s along b)."""
    ka, kb = polyline_knots(a), polyline_knots(b)
    found: list[tuple[np.ndarray, float, float]] = []
    for i in range(len(a) - 1):
        for j in range(len(b) - 1):
            hit = _segment_intersection(a[i], a[i + 1], b[j], b[j + 1])
            if hit is not None:
                t, u = hit
                xy = a[i] + t * (a[i + 1] - a[i])
                found.append((xy, ka[i] + t * (ka[i + 1] - ka[i]), kb[j] + u * (kb[j + 1] - kb[j])))
    # an end of one line that stops short of (or just past) the other: a T or an L junction
    for p_line, q_line, kp, kq, flip in ((a, b, ka, kb, False), (b, a, kb, ka, True)):
        for end, s_end in ((p_line[0], 0.0), (p_line[-1], kp[-1])):
            best: tuple[float, np.ndarray, float] | None = None
            for j in range(len(q_line) - 1):
                t, q = _closest_on_segment(end, q_line[j], q_line[j + 1])
                d = float(np.linalg.norm(end - q))
                if d <= tol and (best is None or d < best[0]):
                    best = (d, q, kq[j] + t * (kq[j + 1] - kq[j]))
            if best is not None:
                _, q, s_q = best
                xy = 0.5 * (end + q)
                found.append((xy, s_q, s_end) if flip else (xy, s_end, s_q))
    # merge meetings closer than tol (a crossing found both ways)
    merged: list[tuple[np.ndarray, float, float]] = []
    for m in found:
        if all(np.linalg.norm(m[0] - n[0]) > tol for n in merged):
            merged.append(m)
    return merged


def find_junctions(lines: Sequence[np.ndarray], tolerance_m: float = JUNCTION_TOLERANCE_M) -> list[Junction]:
    """Junctions where corridor lines meet (cross, or one's end lies within ``tolerance_m`` of the other);
    meetings of several corridors at one point (within the tolerance) become one junction."""
    points: list[tuple[np.ndarray, dict[int, float]]] = []
    for ia in range(len(lines)):
        for ib in range(ia + 1, len(lines)):
            for xy, sa, sb in _meetings(lines[ia], lines[ib], tolerance_m):
                for p in points:
                    if np.linalg.norm(p[0] - xy) <= tolerance_m:
                        p[1].setdefault(ia, sa)
                        p[1].setdefault(ib, sb)
                        break
                else:
                    points.append((xy, {ia: sa, ib: sb}))
    return [
        Junction(xy=(float(xy[0]), float(xy[1])), members=tuple(sorted((c, float(s)) for c, s in m.items())))
        for xy, m in points
    ]


def corridor_names(floor: Floor, indices: Iterable[int]) -> list[str]:
    return [floor.corridors[i].name for i in indices]
