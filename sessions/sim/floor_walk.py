"""Walks through a floor: routes of corridor legs joined at junctions (:func:`parse_floor_route`,
:func:`random_floor_route`) and the walker along them (:func:`simulate_floor_walk`).

Route syntax (``docs/simulator.md``, "Walks through a floor"): ``NAME:FROM-TO,NAME:FROM-TO,...``, each leg
a corridor and a range of its cells walked as on a single corridor (FROM's outer edge to TO's outer edge).
Two legs on different corridors must meet at a junction of both: the first's end and the second's start
each within ``JUNCTION_SNAP_CELLS`` cells of it; the walker then walks to the junction exactly and turns
there.  Two legs on one corridor must connect as on a single corridor (a reversal is a 180° turn).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..floor import Floor, polyline_knots, polyline_point
from ..model import Walk, WalkTruth
from .floor_field import FieldOnFloor, floor_field_from_survey
from .floor_layouts import unit_scale
from .person import Person
from .route import leg_endpoints_m
from .seeds import TAG_WALK, rng_for
from .timeline import Timeline
from .walk import MIN_RATE_HZ, check_person, run_walk_phases

JUNCTION_SNAP_CELLS = 2.0
"""A leg's end (or the next leg's start) within this many cells of a junction turns at that junction."""
BEND_SMOOTH_M = 0.5
"""Along a polyline's bend the heading turns linearly over ±0.5 m (or half the shorter piece)."""
TAG_HANDHELD = 0x68616E  # default_rng([seed, TAG_HANDHELD]): the phone's orientation in the hand


@dataclass(frozen=True)
class FloorLeg:
    """One leg of a floor route: a corridor, the cells as written, and where it starts and ends (m along
    the corridor's line) after snapping its ends to the junctions it turns at."""

    corridor: int
    first_cell: int
    last_cell: int
    start_m: float
    end_m: float

    @property
    def direction(self) -> float:
        return 1.0 if self.end_m > self.start_m else -1.0

    @property
    def length_m(self) -> float:
        return abs(self.end_m - self.start_m)


def format_floor_route(floor: Floor, route: Sequence[FloorLeg]) -> str:
    """``[FloorLeg(0, 1, 40, ...), ...]`` → ``"A:1-40,..."``."""
    return ",".join(f"{floor.corridors[leg.corridor].name}:{leg.first_cell}-{leg.last_cell}" for leg in route)


def _parse_legs(text: str, floor: Floor) -> list[tuple[int, int, int, str]]:
    if not text.strip():
        raise ValueError("empty route; expected legs like 'A:1-40,B:1-20'")
    legs = []
    for part in text.split(","):
        item = part.strip()
        name, sep, cells = item.rpartition(":")
        if not sep or not name:
            raise ValueError(f"route leg {item!r} is not CORRIDOR:FROM-TO, e.g. 'A:1-40'")
        try:
            c = floor.index(name)
        except KeyError:
            raise ValueError(
                f"route leg {item!r}: no corridor {name!r} on this floor (it has {', '.join(floor.names)})"
            ) from None
        bits = cells.split("-")
        try:
            if len(bits) != 2:
                raise ValueError
            a, b = int(bits[0]), int(bits[1])
        except ValueError:
            raise ValueError(f"route leg {item!r}: FROM-TO must be two cell numbers, e.g. 'A:1-40'") from None
        n = floor.corridors[c].n_cells
        for cell in (a, b):
            if not 1 <= cell <= n:
                raise ValueError(f"route leg {item!r}: cell {cell} is outside corridor {name}'s cells 1..{n}")
        if a == b:
            raise ValueError(f"route leg {item!r} goes nowhere (from and to are the same cell)")
        legs.append((c, a, b, item))
    return legs


def parse_floor_route(text: str, floor: Floor, *, snap_cells: float = JUNCTION_SNAP_CELLS) -> list[FloorLeg]:
    """Parse and check a route on ``floor`` (module docstring); ValueError naming the leg(s) at fault."""
    return _connect(floor, _parse_legs(text, floor), snap_cells)


def _connect(floor: Floor, legs: list[tuple[int, int, int, str]], snap_cells: float) -> list[FloorLeg]:
    g = floor.cell_length_m
    ends = [list(leg_endpoints_m((a, b), g)) for _, a, b, _ in legs]
    tol = snap_cells * g
    for i in range(len(legs) - 1):
        (c1, _, _, t1), (c2, _, _, t2) = legs[i], legs[i + 1]
        end, start = ends[i][1], ends[i + 1][0]
        if c1 == c2:
            if abs(end - start) > 1e-9:
                raise ValueError(
                    f"route legs {t1} and {t2} are on one corridor but do not connect: the first ends at "
                    f"{end:.2f} m, the second starts at {start:.2f} m (e.g. A:1-40,A:40-1)"
                )
            continue
        best: tuple[float, float, float] | None = None
        for j in floor.junctions:
            s1, s2 = j.at(c1), j.at(c2)
            if s1 is None or s2 is None:
                continue
            miss = max(abs(s1 - end), abs(s2 - start))
            if miss <= tol + 1e-9 and (best is None or miss < best[0]):
                best = (miss, s1, s2)
        if best is None:
            shared = [
                f"{j.at(c1):.2f} m along {floor.names[c1]} / {j.at(c2):.2f} m along {floor.names[c2]}"
                for j in floor.junctions
                if j.at(c1) is not None and j.at(c2) is not None
            ]
            where = (
                "; junctions of the two: " + ", ".join(shared) if shared else "; the two corridors never meet"
            )
            raise ValueError(
                f"route legs {t1} and {t2} do not meet at a junction (within {snap_cells:g} cells): "
                f"{t1} ends at {end:.2f} m, {t2} starts at {start:.2f} m{where}"
            )
        ends[i][1], ends[i + 1][0] = best[1], best[2]
    out = []
    for (c, a, b, item), (s0, s1) in zip(legs, ends, strict=True):
        line_end = floor.corridors[c].line_length_m
        s0, s1 = float(np.clip(s0, 0.0, line_end)), float(np.clip(s1, 0.0, line_end))
        walked = (s1 - s0) * (1.0 if b > a else -1.0)
        if walked < 0.5 * floor.cell_length_m:
            how = f"{-walked:.2f} m backwards" if walked < 0 else f"only {walked:.2f} m"
            raise ValueError(
                f"route leg {item}: between the junctions it turns at it walks {how}; give it more cells"
            )
        out.append(FloorLeg(corridor=c, first_cell=a, last_cell=b, start_m=s0, end_m=s1))
    return out


def random_floor_route(
    floor: Floor, rng: np.random.Generator, n_junctions: int, min_leg_m: float = 10.0
) -> list[FloorLeg]:
    """A random route turning at ``n_junctions`` junctions, every leg at least ``min_leg_m`` long.

    Starts on a random corridor ``min_leg_m`` or more before a junction, walks to one of the next two
    junctions at least ``min_leg_m`` ahead, turns onto another corridor of it in a direction with room,
    and so on; the last leg walks ``min_leg_m`` or more towards the corridor's end.  ValueError if the
    floor has no such route (tried 200 times).
    """
    if n_junctions < 0:
        raise ValueError(f"n_junctions must be >= 0, got {n_junctions}")
    if not (min_leg_m > 0):
        raise ValueError(f"min_leg_m must be positive, got {min_leg_m}")
    g = floor.cell_length_m
    span = [c.n_cells * g for c in floor.corridors]
    on = [
        [(k, s) for k, s in floor.junctions_of(c) if -1e-9 <= s <= span[c] + 1e-9]
        for c in range(len(floor.corridors))
    ]
    for _ in range(200):
        legs = _try_route(floor, rng, n_junctions, min_leg_m, span, on)
        if legs is not None:
            try:
                return _connect(floor, legs, JUNCTION_SNAP_CELLS)
            except ValueError:
                continue
    raise ValueError(
        f"no route through {n_junctions} junctions with legs of at least {min_leg_m:g} m on this floor"
    )


def _cell_leg(c: int, s0: float, s1: float, g: float, n: int) -> tuple[int, int]:
    """Cell numbers of a leg from s0 to s1 (m) whose outer edges are nearest to them."""
    if s1 > s0:
        a, b = int(round(s0 / g)) + 1, int(round(s1 / g))
    else:
        a, b = int(round(s0 / g)), int(round(s1 / g)) + 1
    return int(np.clip(a, 1, n)), int(np.clip(b, 1, n))


def _nearest_two(ahead: list[tuple[int, float]], s: float) -> list[tuple[int, float]]:
    """The (up to) two junctions of ``ahead`` nearest to ``s``."""
    return sorted(ahead, key=lambda kt: abs(kt[1] - s))[:2]


def _try_route(
    floor: Floor,
    rng: np.random.Generator,
    n_junctions: int,
    min_leg_m: float,
    span: list[float],
    on: list[list[tuple[int, float]]],
) -> list[tuple[int, int, int, str]] | None:
    g = floor.cell_length_m
    names = floor.names
    starts = [(c, k, s) for c in range(len(on)) for k, s in on[c]]
    if n_junctions == 0:
        c = int(rng.integers(len(span)))
        if span[c] < min_leg_m + g:
            return None
        d = 1.0 if rng.uniform() < 0.5 else -1.0
        length = rng.uniform(min_leg_m, span[c])
        s0 = float(rng.uniform(0.0, span[c] - length))
        s0, s1 = (s0, s0 + length) if d > 0 else (s0 + length, s0)
        a, b = _cell_leg(c, s0, s1, g, floor.corridors[c].n_cells)
        return [(c, a, b, f"{names[c]}:{a}-{b}")] if a != b else None
    if not starts:
        return None
    c, k, s_j = starts[int(rng.integers(len(starts)))]
    # direction towards the junction, with min_leg_m of room behind it
    options = [d for d in (1.0, -1.0) if (s_j if d > 0 else span[c] - s_j) >= min_leg_m]
    if not options:
        return None
    d = options[int(rng.integers(len(options)))]
    room = s_j if d > 0 else span[c] - s_j
    s0 = s_j - d * rng.uniform(min_leg_m, min(room, min_leg_m + 30.0))
    pieces: list[tuple[int, float, float]] = [(c, s0, s_j)]
    junction = k
    for turn in range(n_junctions):
        here = floor.junctions[junction]
        choices = []
        for c2, s2 in here.members:
            if c2 == c:
                continue
            for d2 in (1.0, -1.0):
                ahead = [(k2, t) for k2, t in on[c2] if (t - s2) * d2 >= min_leg_m and k2 != junction]
                room2 = span[c2] - s2 if d2 > 0 else s2
                last = turn + 1 == n_junctions
                if (last and room2 >= min_leg_m) or (not last and ahead):
                    choices.append((c2, s2, d2, _nearest_two(ahead, s2), room2))
        if not choices:
            return None
        c, s_start, d, ahead, room2 = choices[int(rng.integers(len(choices)))]
        if turn + 1 == n_junctions:
            end = s_start + d * rng.uniform(min_leg_m, min(room2, min_leg_m + 30.0))
            pieces.append((c, s_start, end))
        else:
            junction, s_end = ahead[int(rng.integers(len(ahead)))]
            pieces.append((c, s_start, s_end))
    legs = []
    for c_, s_a, s_b in pieces:
        a, b = _cell_leg(c_, s_a, s_b, g, floor.corridors[c_].n_cells)
        if a == b:
            return None
        legs.append((c_, a, b, f"{names[c_]}:{a}-{b}"))
    return legs


# ------------------------------------------------------------------------------------------ the 2-D path


class _FloorPath:
    """The route as one 2-D path: its arc length S is the walk's position; legs are ranges of S."""

    def __init__(self, floor: Floor, route: Sequence[FloorLeg]) -> None:
        self.floor = floor
        self.route = list(route)
        verts: list[np.ndarray] = []
        self.leg_x_m: list[tuple[float, float]] = []
        self.leg_heading_rad: list[tuple[float, float]] = []
        self.leg_gap_m: list[float] = []
        self._heading_knots: list[tuple[np.ndarray, np.ndarray]] = []
        s_total = 0.0
        for leg in self.route:
            line = floor.corridors[leg.corridor].polyline_xy
            knots = polyline_knots(line)
            lo, hi = sorted((leg.start_m, leg.end_m))
            inner = [s for s in knots[1:-1] if lo + 1e-9 < s < hi - 1e-9]
            s_pts = np.array([leg.start_m, *(inner if leg.direction > 0 else inner[::-1]), leg.end_m])
            pts = polyline_point(line, s_pts)
            gap = float(np.linalg.norm(pts[0] - verts[-1])) if verts else 0.0
            start_s = s_total + gap
            if verts and gap > 1e-9:
                verts.append(pts[0])
            verts.extend(pts if not verts or gap > 1e-9 else pts[1:])
            along = np.abs(s_pts - s_pts[0])
            d = np.diff(pts, axis=0)
            piece_heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
            # heading knots (S, θ): piecewise constant, turning linearly over ±BEND_SMOOTH_M at bends
            piece_len = np.diff(along)
            ks, hs = [start_s], [piece_heading[0]]
            for v in range(1, piece_heading.size):
                w = min(BEND_SMOOTH_M, 0.5 * piece_len[v - 1], 0.5 * piece_len[v])
                ks += [start_s + along[v] - w, start_s + along[v] + w]
                hs += [piece_heading[v - 1], piece_heading[v]]
            ks.append(start_s + along[-1])
            hs.append(piece_heading[-1])
            self._heading_knots.append((np.array(ks), np.array(hs)))
            self.leg_gap_m.append(gap)
            self.leg_x_m.append((s_total, start_s + along[-1]))
            self.leg_heading_rad.append((float(piece_heading[0]), float(piece_heading[-1])))
            s_total = start_s + along[-1]
        self.xy = np.array(verts)
        self.knots = polyline_knots(self.xy)

    def leg_of_samples(self, tl: Timeline, n: int) -> np.ndarray:
        """The leg (0-based) of each sample: a leg runs from its first sample to the next leg's first."""
        starts = np.array([ka for ka, _ in tl.leg_k])
        return np.clip(np.searchsorted(starts, np.arange(n), side="right") - 1, 0, len(starts) - 1)

    def heading_along(self, leg: np.ndarray, s_path: np.ndarray) -> np.ndarray:
        out = np.empty(s_path.shape[0])
        for i, (ks, hs) in enumerate(self._heading_knots):
            sel = leg == i
            out[sel] = np.interp(s_path[sel], ks, hs)
        return out

    def bends_and_tangent(self, tl: Timeline, position_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        leg = self.leg_of_samples(tl, position_m.shape[0])
        h = self.heading_along(leg, position_m)
        start = np.array([hs[0] for _, hs in self._heading_knots])
        bend_total = np.array([hs[-1] - hs[0] for _, hs in self._heading_knots])
        before = np.concatenate([[0.0], np.cumsum(bend_total)[:-1]])
        bends = h - start[leg] + before[leg]
        tangent = np.stack([np.cos(h), np.sin(h), np.zeros_like(h)], axis=1)
        return bends, tangent

    def floor_xy(self, position_m: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                np.interp(position_m, self.knots, self.xy[:, 0]),
                np.interp(position_m, self.knots, self.xy[:, 1]),
            ],
            axis=1,
        )

    def on_corridor(self, leg: np.ndarray, position_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(corridor index, metres along it) per sample."""
        corridor = np.array([lg.corridor for lg in self.route])[leg]
        s0 = np.array([lg.start_m for lg in self.route])[leg]
        d = np.array([lg.direction for lg in self.route])[leg]
        p0 = np.array([x0 for x0, _ in self.leg_x_m])[leg] + np.array(self.leg_gap_m)[leg]
        length = np.array([lg.length_m for lg in self.route])[leg]
        return corridor, s0 + d * np.clip(position_m - p0, 0.0, length)


class _FieldAlongFloorPath:
    """The floor field along the path, for :func:`sessions.sim.sensors.sensor_readings`."""

    def __init__(self, field: FieldOnFloor, path: _FloorPath) -> None:
        self.field = field
        self.path = path

    def field_nav(self, x_m: np.ndarray) -> np.ndarray:
        xy = self.path.floor_xy(np.asarray(x_m, dtype=np.float64))
        # standing and turning repeat positions: evaluate each distinct point once
        unique, inverse = np.unique(xy, axis=0, return_inverse=True)
        return self.field.field_floor(unique)[inverse.ravel()]


def handheld_mount(rng: np.random.Generator) -> tuple[np.ndarray, str]:
    """R_mount (nav → body, walking towards nav +x) of a phone held flat in front: body x to the walker's
    right, y forward, z up; then pitched up 10–30° (its top raised), rolled ±5° and yawed ±10°."""
    yaw, pitch, roll = rng.uniform(-10.0, 10.0), rng.uniform(10.0, 30.0), rng.uniform(-5.0, 5.0)
    base = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    tilt = Rotation.from_euler("yx", [roll, pitch], degrees=True).as_matrix().T
    mounting = (
        f"hand-held phone, flat, y forward, pitch {pitch:.1f} deg, roll {roll:.1f} deg, yaw {yaw:.1f} deg"
    )
    return tilt @ base @ rz.T, mounting


def simulate_floor_walk(
    floor: Floor,
    route: str | Sequence[FloorLeg],
    person: Person,
    seed: int,
    *,
    handheld: bool = False,
    field: FieldOnFloor | None = None,
    rate_hz: float = 100.0,
    mag_noise_au: float = 0.005,
    acc_noise: float | None = None,
    gyr_noise: float = 0.01,
    stand_s: float = 1.5,
    end_stand_s: float = 1.0,
) -> Walk:
    """Simulate ``person`` walking ``route`` through ``floor``, turning at its junctions.

    Parameters
    ----------
    floor : Floor
        A simulated floor (its ``metadata["simulator"]`` rebuilds the field) unless ``field`` is given.
    route : str or sequence of FloorLeg
        ``"A:1-40,B:1-20"`` (:func:`parse_floor_route`) or legs (:func:`random_floor_route`).
    person : Person
        The walker (gait, α, h, belt mounting); ``handheld`` replaces the mounting.
    seed : int
        The walk's stream (as :func:`sessions.sim.walk.simulate_walk`) and the phone's orientation.
    handheld : bool
        A phone held flat in front (:func:`handheld_mount`) instead of the belt; ``acc_noise`` then
        defaults to 0.25 m/s² (0.15 on the belt).
    field : FieldOnFloor, optional
        The field to walk through; default :func:`floor_field_from_survey` of ``floor``.
    rate_hz, mag_noise_au, acc_noise, gyr_noise, stand_s, end_stand_s
        As :func:`sessions.sim.walk.simulate_walk`; ``mag_noise_au`` and the person's hard iron (a.u.)
        are scaled to the floor's unit (:func:`sessions.sim.floor_layouts.unit_scale`).

    Returns
    -------
    Walk
        ``mag_unit`` the floor's; ``truth`` as a corridor walk's (the attitude floor frame → body) plus
        per sample ``corridor_index``, ``position_m`` (metres along that corridor), ``floor_xy`` and
        ``heading_rad`` (floor frame); ``step_leg`` is the route's leg.
    """
    legs = parse_floor_route(route, floor) if isinstance(route, str) else list(route)
    if not legs:
        raise ValueError("the route has no legs")
    if not (rate_hz >= MIN_RATE_HZ):
        raise ValueError(f"rate must be at least {MIN_RATE_HZ} Hz, got {rate_hz}")
    world: FieldOnFloor = floor_field_from_survey(floor) if field is None else field
    scale = unit_scale(floor.unit)
    if handheld:
        r_mount, mounting = handheld_mount(rng_for(seed, TAG_HANDHELD))
        person = dataclasses.replace(person, R_mount=r_mount, mounting=mounting)
    if acc_noise is None:
        acc_noise = 0.25 if handheld else 0.15
    path = _FloorPath(floor, legs)
    counting = [(1, 2)] * len(legs)  # run_walk_phases counts legs; the path gives them in metres
    if stand_s < 0 or end_stand_s < 0:
        raise ValueError(f"standing times must be >= 0, got {stand_s} and {end_stand_s}")
    check_person(person)
    g = floor.cell_length_m
    hard_iron = person.hard_iron_body * scale
    rng = rng_for(seed, TAG_WALK)
    tl, motion, strikes, pose, (acc_body, mag_body, gyr_body) = run_walk_phases(
        _FieldAlongFloorPath(world, path),
        person,
        counting,
        g,
        rate_hz=rate_hz,
        acc_noise=acc_noise,
        mag_noise_au=mag_noise_au * scale,
        gyr_noise=gyr_noise,
        stand_s=stand_s,
        end_stand_s=end_stand_s,
        rng=rng,
        hard_iron_body=hard_iron,
        path=path,
    )
    leg = path.leg_of_samples(tl, motion.time_s.shape[0])
    corridor, along = path.on_corridor(leg, motion.position_m)
    truth = WalkTruth(
        time_s=motion.time_s.copy(),
        position_m=along,
        kind="trajectory",
        alpha=strikes.alpha,
        hard_iron_body=hard_iron.copy(),
        R_body_nav=person.R_mount.copy(),
        mounting=person.mounting,
        step_times_s=strikes.sample * (1.0 / rate_hz),
        step_lengths_m=strikes.length_m,
        step_peak_acc=strikes.peak_acc,
        step_residual_m=strikes.residual_m,
        step_is_turn=strikes.is_turn,
        step_leg=strikes.leg,
        heading_rad=pose.heading_rad,
        attitude_quat_xyzw=pose.body_nav.as_quat(),
        corridor_index=corridor.astype(np.int64),
        floor_xy=path.floor_xy(motion.position_m),
    )
    return Walk(
        time_s=motion.time_s,
        acc_body=acc_body,
        mag_body=mag_body,
        gyr_body=gyr_body,
        mag_unit=floor.unit,
        sample_rate_hz=float(rate_hz),
        labels={
            "person": person.label,
            "route": format_floor_route(floor, legs),
            "floor": floor.name,
            "source": "simulator",
            "seed": str(seed),
            "mounting": "handheld" if handheld else "belt",
        },
        device="simulated MTi",
        truth=truth,
    )


__all__ = [
    "JUNCTION_SNAP_CELLS",
    "FloorLeg",
    "format_floor_route",
    "handheld_mount",
    "parse_floor_route",
    "random_floor_route",
    "simulate_floor_walk",
]
