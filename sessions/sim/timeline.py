"""Walk phase 1, the schedule: heel strikes, legs and turns, and the knots of speed, phase and envelope.

All of it is drawn before any sample is made (``docs/simulator.md``, "Timeline").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .gait import GAIT_RAMP, LEG_HEADING_SD_DEG, RAMP_LOST_STEPS, TURN_ENVELOPE
from .person import Person
from .route import leg_endpoints_m


class Knots:
    """Piecewise-linear knots (time, value) with strictly increasing times."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.v: list[float] = []

    def add(self, t: float, v: float) -> int:
        """Append a knot (or overwrite the last one's value if ``t`` is not later); returns its index."""
        if self.t and t <= self.t[-1] + 1e-9:
            self.v[-1] = v
        else:
            self.t.append(t)
            self.v.append(v)
        return len(self.t) - 1

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, np.asarray(self.t), np.asarray(self.v))

    def with_values(self, slots: list[int], values: np.ndarray) -> Knots:
        """A copy with the knots at the indices ``slots`` set to ``values`` (same times)."""
        out = Knots()
        out.t = list(self.t)
        out.v = list(self.v)
        for slot, value in zip(slots, values, strict=True):
            out.v[slot] = float(value)
        return out


@dataclass
class Timeline:
    """The walk's schedule, built before any sample is made."""

    speed: Knots = field(default_factory=Knots)  # walking speed knots, m/s (PCHIP)
    phase: Knots = field(default_factory=Knots)  # step phase φ: integer at each strike
    env: Knots = field(default_factory=Knots)  # vertical-oscillation envelope (1 = walking)
    strike_k: list[int] = field(default_factory=list)  # sample index of each heel strike
    strike_turn: list[bool] = field(default_factory=list)
    strike_ramp: list[bool] = field(default_factory=list)  # the first or last step of a leg
    strike_leg: list[int] = field(default_factory=list)
    strike_env_knot: list[int] = field(default_factory=list)  # index of each strike's knot in ``env``
    leg_k: list[tuple[int, int]] = field(default_factory=list)  # (start sample, last-strike sample)
    leg_x: list[tuple[float, float]] = field(default_factory=list)
    turns: list[tuple[float, float, float]] = field(default_factory=list)  # (start s, end s, Δheading)
    heading0: float = 0.0
    t_end: float = 0.0
    rate_hz: float = 100.0


def build_timeline(
    person: Person,
    route: list[tuple[int, int]],
    cell_length_m: float,
    rate_hz: float,
    stand_s: float,
    end_stand_s: float,
    rng: np.random.Generator,
    *,
    leg_x_m: Sequence[tuple[float, float]] | None = None,
    leg_heading_rad: Sequence[tuple[float, float]] | None = None,
) -> Timeline:
    """The walk's schedule: heel strikes, legs and turns, and the speed, phase and envelope knots.

    Draws from ``rng`` in this order, leg by leg: the first heading offset, then per leg the step lengths
    and periods, and after it the pause, or the turn (start, duration, new heading offset, direction).
    The envelope's strike knots hold placeholders (1 walking, ``TURN_ENVELOPE`` turning) until the
    step peaks are known (:func:`sessions.sim.steps.strike_truth`).

    A walk on a floor (:mod:`sessions.sim.floor_walk`) gives ``leg_x_m``, each leg's (start, end) along
    its 2-D path (increasing), and ``leg_heading_rad``, the path's heading (floor frame) at each leg's
    start and end; ``route`` then only counts the legs.  A turn in place joins two legs whose headings
    differ by 10° or more (about ±90° at a junction, 180° for a reversal), its duration scaled by the
    angle; otherwise the walker stops between them.
    """
    tl = Timeline(rate_hz=float(rate_hz))

    def snap(time_s: float) -> int:
        return int(round(time_s * rate_hz))

    ends = [leg_endpoints_m(leg, cell_length_m) for leg in route] if leg_x_m is None else list(leg_x_m)
    if leg_heading_rad is None:
        direction = 1.0 if route[0][1] > route[0][0] else -1.0
        heading = (0.0 if direction > 0 else np.pi) + np.radians(rng.normal(0.0, LEG_HEADING_SD_DEG))
    else:
        heading = leg_heading_rad[0][0] + np.radians(rng.normal(0.0, LEG_HEADING_SD_DEG))
    tl.heading0 = heading
    t = snap(stand_s) / rate_hz
    count = 0
    for t_knot in (0.0, t):
        tl.speed.add(t_knot, 0.0)
        tl.phase.add(t_knot, 0.0)
        tl.env.add(t_knot, 0.0)
    for i, (xa, xb) in enumerate(ends):
        dist = abs(xb - xa)
        # The speed ramps from and to rest lose about RAMP_LOST_STEPS steps of distance: add them.
        m = max(3, int(round(dist / person.step_length_m + RAMP_LOST_STEPS)))
        lengths = np.clip(
            rng.normal(person.step_length_m, person.step_length_sd_m, m),
            0.5 * person.step_length_m,
            1.5 * person.step_length_m,
        )
        lengths *= dist / lengths.sum() * m / (m - RAMP_LOST_STEPS)
        periods = np.clip(1.0 + person.cadence_sd * rng.normal(size=m), 0.7, 1.3) / person.cadence_hz
        sign = 1.0 if xb > xa else -1.0
        ka = snap(t)
        tl.speed.add(ka / rate_hz, 0.0)
        tl.phase.add(ka / rate_hz, float(count))
        tl.env.add(ka / rate_hz, 0.0)
        k = ka
        step_speed = lengths / periods
        for j in range(m):
            k = max(k + 2, snap(k / rate_hz + periods[j]))
            # Speed at a strike: the mean of the two steps around it; reached over two steps from rest
            # and lost over two steps to rest (zero at the leg's last strike).
            ramp = GAIT_RAMP if (j == 0 or j == m - 2) else 1.0
            tl.speed.add(k / rate_hz, ramp * 0.5 * (step_speed[j] + step_speed[j + 1]) if j + 1 < m else 0.0)
            count += 1
            tl.phase.add(k / rate_hz, float(count))
            tl.strike_env_knot.append(tl.env.add(k / rate_hz, 1.0))  # set from the peak later
            tl.strike_k.append(k)
            tl.strike_turn.append(False)
            tl.strike_ramp.append(j == 0 or j == m - 1)
            tl.strike_leg.append(i)
        tl.leg_k.append((ka, k))
        tl.leg_x.append((xa, xb))
        t = k / rate_hz
        tl.env.add(t + 0.2, 0.0)
        if i + 1 == len(route):
            break
        if leg_heading_rad is None:
            nxt = route[i + 1]
            next_dir = 1.0 if nxt[1] > nxt[0] else -1.0
            if next_dir == sign:
                t += rng.uniform(person.stop_s[0], person.stop_s[1])
                continue
            # Turn in place: 3–5 short steps while the heading turns ~180° with a smooth profile.
            t_turn0 = t + rng.uniform(0.25, 0.45)
            duration = rng.uniform(1.0, 2.0)
            n_turn = int(np.clip(round(duration / 0.4), 3, 5))
            new_heading = (0.0 if next_dir > 0 else np.pi) + np.radians(rng.normal(0.0, LEG_HEADING_SD_DEG))
            delta = (new_heading - heading) % (2.0 * np.pi)
            if rng.uniform() < 0.5:
                delta -= 2.0 * np.pi
        else:
            # On a floor: the heading at the leg's end includes the bends walked along it.
            heading += leg_heading_rad[i][1] - leg_heading_rad[i][0]
            change = _wrap(leg_heading_rad[i + 1][0] - leg_heading_rad[i][1])
            if abs(change) < np.radians(10.0):
                t += rng.uniform(person.stop_s[0], person.stop_s[1])
                continue
            t_turn0 = t + rng.uniform(0.25, 0.45)
            duration = rng.uniform(1.0, 2.0) * (0.5 + 0.5 * abs(change) / np.pi)
            n_turn = int(np.clip(round(duration / 0.4), 3, 5))
            new_heading = leg_heading_rad[i + 1][0] + np.radians(rng.normal(0.0, LEG_HEADING_SD_DEG))
            delta = _wrap(new_heading - heading)
            if abs(change) > np.radians(170.0) and rng.uniform() < 0.5:  # a reversal: either way round
                delta = delta - 2.0 * np.pi if delta > 0 else delta + 2.0 * np.pi
        tl.turns.append((t_turn0, t_turn0 + duration, float(delta)))
        heading += delta
        tl.env.add(t_turn0, 0.0)
        tl.phase.add(t_turn0, float(count))
        for q in range(1, n_turn + 1):
            kq = snap(t_turn0 + q * duration / n_turn)
            count += 1
            tl.phase.add(kq / rate_hz, float(count))
            tl.strike_env_knot.append(tl.env.add(kq / rate_hz, TURN_ENVELOPE))
            tl.strike_k.append(kq)
            tl.strike_turn.append(True)
            tl.strike_ramp.append(False)
            tl.strike_leg.append(i)
        t = tl.strike_k[-1] / rate_hz
        tl.env.add(t + 0.15, 0.0)
        t += rng.uniform(0.2, 0.4)
    tl.t_end = t + end_stand_s
    tl.speed.add(tl.t_end + 1.0, 0.0)
    tl.phase.add(tl.t_end + 1.0, float(count))
    tl.env.add(tl.t_end + 1.0, 0.0)
    return tl


def _wrap(angle: float) -> float:
    """``angle`` (rad) wrapped into [−π, π)."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


__all__ = ["Knots", "Timeline", "build_timeline"]
