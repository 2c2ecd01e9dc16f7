"""The simulated world beside the emulated MTi: the survey bar on a corridor, or a walker on it.

``World(settings)`` builds the corridor field (``sessions.synthetic.make_corridor``); the bar's samples
come from ``bar_samples`` (with a carry between places), the walker's from ``simulate_walk`` of
``random_person``. The device model (``recorder.emulator_device``) asks it for samples; it knows nothing
of Xbus.

On a floor (``settings.floor_path``, a simulated floor survey) the field is the floor field stored with
it (``floor_field_from_survey``): the bar stands at (corridor, metres along it) with its x axis along the
corridor there, so it reads the floor field rotated into that corridor's frame; the walker's samples come
from ``simulate_floor_walk`` along the floor route.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .emulator_settings import EmulatorError

if TYPE_CHECKING:
    from sessions import Walk
    from sessions.floor import Floor
    from sessions.sim.floor_field import FieldOnFloor

    from .emulator_settings import EmulatorSettings

log = logging.getLogger(__name__)


class World:
    """The simulated world the emulated MTi senses: the survey bar on the corridor, or a walker.

    ``samples(n, rate_hz)`` hands out the next ``n`` samples (acc m/s², gyr rad/s, mag a.u., each
    ``(n, 3)``, sensor frame = navigation frame for the bar) from blocks generated ahead; ``discard()``
    drops what was generated ahead (after a move or a rate change). Sensor noise is seeded by
    ``settings.seed``.
    """

    def __init__(self, settings: EmulatorSettings) -> None:
        from sessions import synthetic

        self._syn = synthetic
        self.settings = settings
        self.floor: Floor | None = None
        self.corridor = 0  # on a floor: the corridor the bar stands on (index)
        self.field: Any  # a FieldOnFloor on a floor, else the corridor's CorridorField
        if settings.floor_path:
            self.floor, self.field = load_floor_world(settings.floor_path)
            self.corridor = self.corridor_index(settings.start_corridor) if settings.start_corridor else 0
            n = self.floor.corridors[self.corridor].n_cells
            if not 1 <= settings.start_cell <= n:
                raise EmulatorError(
                    f"start cell {settings.start_cell} is outside 1..{n} of corridor "
                    f"{self.floor.corridors[self.corridor].name!r}"
                )
        else:
            self.field = synthetic.make_corridor(
                settings.cells * settings.cell_length_m,
                seed=settings.corridor_seed,
                earth_magnitude=settings.earth_magnitude,
            )
        self.rng = np.random.default_rng(settings.seed)
        self.x = (settings.start_cell - 0.5) * self.cell_length_m
        self._carry: tuple[float, float, int, int] | None = None  # (x from, x to, sample index, samples)
        self._carry_corridors = (self.corridor, self.corridor)  # on a floor: (from, to)
        self._walk_arrays: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.walking = False
        self.walk: Walk | None = None  # the last walk simulated (its truth: where the walker was)
        self.walk_index = 0
        self.walk_done = False
        self._ahead: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # generated, not yet taken
        self._ahead_pos = 0

    def samples(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The next ``n`` samples at ``rate_hz`` (fewer, or None, once a walk with ``after_walk="stop"``
        has ended)."""
        parts = []
        need = n
        while need > 0:
            if self._ahead is None or self._ahead_pos >= self._ahead[0].shape[0]:
                block = self._block(max(need, int(rate_hz // 4) or 1), rate_hz)
                if block is None:
                    break
                self._ahead, self._ahead_pos = block, 0
            a, g, m = self._ahead
            take = min(need, a.shape[0] - self._ahead_pos)
            sl = slice(self._ahead_pos, self._ahead_pos + take)
            parts.append((a[sl], g[sl], m[sl]))
            self._ahead_pos += take
            need -= take
        if not parts:
            return None
        return (
            np.vstack([p[0] for p in parts]),
            np.vstack([p[1] for p in parts]),
            np.vstack([p[2] for p in parts]),
        )

    def discard(self) -> None:
        """Forget the samples generated ahead: the next ones come from the world as it is now."""
        self._ahead = None

    # --- survey bar

    @property
    def cell_length_m(self) -> float:
        return self.floor.cell_length_m if self.floor is not None else self.settings.cell_length_m

    def n_cells(self, corridor: int | None = None) -> int:
        """Cells of ``corridor`` (default: the one the bar is on); the corridor's cells off a floor."""
        if self.floor is None:
            return self.settings.cells
        return self.floor.corridors[self.corridor if corridor is None else corridor].n_cells

    def corridor_index(self, name: str) -> int:
        """The index of the floor's corridor ``name``; EmulatorError when there is no such corridor."""
        if self.floor is None:
            raise EmulatorError(f"no floor: corridor {name!r} names nothing (give a floor to emulate)")
        try:
            return self.floor.index(name)
        except KeyError:
            raise EmulatorError(
                f"no corridor {name!r} on floor {self.floor.name!r} (it has {', '.join(self.floor.names)})"
            ) from None

    def move_to_x(self, x_m: float, rate_hz: float, corridor: int | None = None) -> None:
        """Carry the bar to ``x_m`` (metres from the edge of cell 1; on a floor along ``corridor``, by
        default the corridor it is on) in ``carry_s`` seconds."""
        target = self.corridor if corridor is None else int(corridor)
        length = self.n_cells(target) * self.cell_length_m
        if not 0.0 <= x_m <= length:
            where = (
                "the corridor" if self.floor is None else f"corridor {self.floor.corridors[target].name!r}"
            )
            raise EmulatorError(f"position {x_m} m is outside {where} 0..{length:.3f} m")
        n = int(round(self.settings.carry_s * rate_hz))
        self._carry_corridors = (self.corridor, target)
        if n <= 0:
            self.x = x_m
            self.corridor = target
            self._carry = None
        else:
            self._carry = (self.x, x_m, 0, n)
        self.discard()  # samples generated for the old position are not sent

    def bar_field(self, corridor: int, s_m: np.ndarray) -> np.ndarray:
        """The floor field at ``s_m`` (N,) metres along ``corridor``, in the bar's frame there (x along
        the corridor, z up), (N, 3) a.u."""
        assert self.floor is not None  # noqa: S101 - internal: only called on a floor
        c = self.floor.corridors[corridor]
        return self._in_bar_frame(self.field.field_floor(c.xy_at(s_m)), c.heading_at(s_m))

    @staticmethod
    def _in_bar_frame(z_floor: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
        from sessions.floor import rotation_z

        return np.einsum("nji,nj->ni", rotation_z(heading_rad), z_floor)  # Rᵀ z: floor → bar

    def _bar_block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.floor is not None:
            return self._floor_bar_block(n, rate_hz)
        if self._carry is None:
            return self._syn.bar_samples(
                self.field, self.x, n, rate_hz=rate_hz, noise_au=self.settings.noise_au, rng=self.rng
            )
        x0, x1, done, total = self._carry
        m = min(n, total - done)
        s = (done + np.arange(m)) / total
        frac = 0.5 - 0.5 * np.cos(np.pi * s)  # smooth carry from x0 to x1
        xs = x0 + (x1 - x0) * frac
        t = (done + np.arange(m)) / rate_hz
        mag = self.field.field_nav(xs) + self.rng.normal(0.0, self.settings.noise_au, (m, 3))
        wobble = np.stack(
            [np.sin(2 * np.pi * 1.7 * t), np.cos(2 * np.pi * 2.3 * t), np.sin(2 * np.pi * 3.1 * t)], 1
        )
        acc = np.array([0.0, 0.0, self._syn.GRAVITY]) + 1.5 * wobble + self.rng.normal(0.0, 0.05, (m, 3))
        gyr = 0.4 * wobble[:, ::-1] + self.rng.normal(0.0, 0.005, (m, 3))
        if done + m >= total:
            self.x = x1
            self._carry = None
        else:
            self._carry = (x0, x1, done + m, total)
        if m < n:
            a2, g2, m2 = self._bar_block(n - m, rate_hz)
            return np.vstack([acc, a2]), np.vstack([gyr, g2]), np.vstack([mag, m2])
        return acc, gyr, mag

    def _floor_bar_block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_bar_block` on a floor: at rest the bar reads the field at its cell in its corridor's
        frame; carried, it moves in a straight line across the plan, turning from one heading to the
        other."""
        assert self.floor is not None  # noqa: S101 - internal
        from sessions.sim.survey import BAR_ACC_NOISE, BAR_GYR_NOISE, bar_readings

        if self._carry is None:
            z = self.bar_field(self.corridor, np.array([self.x]))[0]
            return bar_readings(
                z,
                n,
                noise_au=self.settings.noise_au,
                rng=self.rng,
                drift_au=0.0005,
                acc_noise=BAR_ACC_NOISE,
                gyr_noise=BAR_GYR_NOISE,
            )
        x0, x1, done, total = self._carry
        c0, c1 = (self.floor.corridors[i] for i in self._carry_corridors)
        m = min(n, total - done)
        s = (done + np.arange(m)) / total
        frac = 0.5 - 0.5 * np.cos(np.pi * s)  # smooth carry from (c0, x0) to (c1, x1)
        xy0, xy1 = c0.xy_at(x0), c1.xy_at(x1)
        h0, h1 = float(c0.heading_at(x0)), float(c1.heading_at(x1))
        turn = (h1 - h0 + np.pi) % (2 * np.pi) - np.pi
        xy = xy0[None, :] + frac[:, None] * (xy1 - xy0)[None, :]
        z = self._in_bar_frame(self.field.field_floor(xy), h0 + frac * turn)
        mag = z + self.rng.normal(0.0, self.settings.noise_au, (m, 3))
        t = (done + np.arange(m)) / rate_hz
        wobble = np.stack(
            [np.sin(2 * np.pi * 1.7 * t), np.cos(2 * np.pi * 2.3 * t), np.sin(2 * np.pi * 3.1 * t)], 1
        )
        acc = np.array([0.0, 0.0, self._syn.GRAVITY]) + 1.5 * wobble + self.rng.normal(0.0, 0.05, (m, 3))
        gyr = 0.4 * wobble[:, ::-1] + self.rng.normal(0.0, 0.005, (m, 3))
        if done + m >= total:
            self.x, self.corridor = x1, self._carry_corridors[1]
            self._carry = None
        else:
            self._carry = (x0, x1, done + m, total)
        if m < n:
            a2, g2, m2 = self._floor_bar_block(n - m, rate_hz)
            return np.vstack([acc, a2]), np.vstack([gyr, g2]), np.vstack([mag, m2])
        return acc, gyr, mag

    # --- walker

    def start_walk(self) -> None:
        """The walker sets off (the first GoToMeasurement): samples come from the walk from now on."""
        self.walking = True
        self.discard()

    def walk_arrays(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The whole walk at ``rate_hz`` (simulated once per rate); EmulatorError for a bad route."""
        key = float(rate_hz)
        if key not in self._walk_arrays:
            syn = self._syn
            s = self.settings
            person = syn.random_person(s.person_seed, f"person-{s.person_seed}")
            if s.alpha is not None:
                person = replace(person, alpha=float(s.alpha))
            if s.hard_iron is not None:
                person = replace(person, hard_iron_body=np.asarray(s.hard_iron, dtype=np.float64))
            try:
                if self.floor is not None:
                    from sessions.sim.floor_walk import simulate_floor_walk

                    walk = simulate_floor_walk(
                        self.floor, s.route, person, s.person_seed, field=self.field, rate_hz=rate_hz
                    )
                else:
                    route = syn.parse_route(s.route or f"1-{s.cells}")
                    walk = syn.simulate_walk(
                        self.field,
                        person,
                        route=route,
                        cell_length_m=s.cell_length_m,
                        rate_hz=rate_hz,
                        seed=s.person_seed,
                    )
                self.walk = walk
            except ValueError as exc:
                raise EmulatorError(f"cannot simulate the walk {s.route!r}: {exc}") from None
            gyr = walk.gyr_body if walk.gyr_body is not None else np.zeros_like(walk.acc_body)
            self._walk_arrays[key] = (walk.acc_body, gyr, walk.mag_body)
            log.info("walk simulated: %d samples (%.1f s) at %g Hz", walk.n_samples, walk.duration_s, rate_hz)
        return self._walk_arrays[key]

    def _block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``n`` new samples (acc m/s², gyr rad/s, mag a.u., each (n, 3)); None = nothing to send."""
        if not (self.settings.walk and self.walking):
            return self._bar_block(n, rate_hz)
        acc, gyr, mag = self.walk_arrays(rate_hz)
        i = self.walk_index
        take = min(n, acc.shape[0] - i)
        parts = [(acc[i : i + take], gyr[i : i + take], mag[i : i + take])] if take > 0 else []
        self.walk_index += max(take, 0)
        rest = n - max(take, 0)
        if rest > 0:
            self.walk_done = True
            if self.settings.after_walk == "stop":
                if not parts:
                    return None
            else:
                k = min(20, acc.shape[0])
                a0, g0, m0 = acc[-k:].mean(0), np.zeros(3), mag[-k:].mean(0)
                parts.append(
                    (
                        a0 + self.rng.normal(0.0, 0.05, (rest, 3)),
                        g0 + self.rng.normal(0.0, 0.005, (rest, 3)),
                        m0 + self.rng.normal(0.0, self.settings.noise_au, (rest, 3)),
                    )
                )
        return (
            np.vstack([p[0] for p in parts]),
            np.vstack([p[1] for p in parts]),
            np.vstack([p[2] for p in parts]),
        )


def load_floor_world(path: str) -> tuple[Floor, FieldOnFloor]:
    """The floor survey at ``path`` and the field it was simulated from; one SessionError (naming the
    file) when it is not a simulated floor, or EmulatorError when its field is not in a.u. (what an MTi
    reports)."""
    from sessions import load_floor
    from sessions.sim.floor_field import floor_field_from_survey

    floor = load_floor(path)
    field = floor_field_from_survey(floor, source=path)
    if field.unit != "a.u.":
        raise EmulatorError(f"{path}: its field is in {field.unit}; an emulated MTi reports a.u.")
    return floor, field
