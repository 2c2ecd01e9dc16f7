"""The simulated world beside the emulated MTi: the survey bar on a corridor, or a walker on it.

``World(settings)`` builds the corridor field (``sessions.synthetic.make_corridor``); the bar's samples
come from ``bar_samples`` (with a carry between places), the walker's from ``simulate_walk`` of
``random_person``. The device model (``recorder.emulator_device``) asks it for samples; it knows nothing
of Xbus.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .emulator_settings import EmulatorError

if TYPE_CHECKING:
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
        self.field = synthetic.make_corridor(
            settings.cells * settings.cell_length_m,
            seed=settings.corridor_seed,
            earth_magnitude=settings.earth_magnitude,
        )
        self.rng = np.random.default_rng(settings.seed)
        self.x = (settings.start_cell - 0.5) * settings.cell_length_m
        self._carry: tuple[float, float, int, int] | None = None  # (x from, x to, sample index, samples)
        self._walk_arrays: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.walking = False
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

    def move_to_x(self, x_m: float, rate_hz: float) -> None:
        """Carry the bar to ``x_m`` (metres from the edge of cell 1) in ``carry_s`` seconds."""
        length = self.settings.cells * self.settings.cell_length_m
        if not 0.0 <= x_m <= length:
            raise EmulatorError(f"position {x_m} m is outside the corridor 0..{length:.3f} m")
        n = int(round(self.settings.carry_s * rate_hz))
        if n <= 0:
            self.x = x_m
            self._carry = None
        else:
            self._carry = (self.x, x_m, 0, n)
        self.discard()  # samples generated for the old position are not sent

    def _bar_block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
                route = syn.parse_route(s.route or f"1-{s.cells}")
                walk = syn.simulate_walk(
                    self.field,
                    person,
                    route=route,
                    cell_length_m=s.cell_length_m,
                    rate_hz=rate_hz,
                    seed=s.person_seed,
                )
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
