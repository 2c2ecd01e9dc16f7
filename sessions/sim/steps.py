"""Walk phase 3, the steps' truth: true lengths, peaks y_a,max,j of eq. (10), and the envelope they set."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import PEAK_HEADROOM, SHORT_STEP_PEAK, TURN_ENVELOPE, TURN_PEAK_RANGE
from .person import Person
from .physics import GRAVITY
from .timeline import Timeline


@dataclass(frozen=True, eq=False)
class Strikes:
    """Every heel strike of the walk (walking and in-place turning steps), in time order.

    Attributes
    ----------
    sample : ndarray of int, shape (J,)
        Sample index of the strike.
    is_turn : ndarray of bool, shape (J,)
        An in-place step while turning (true length 0).
    leg : ndarray of int, shape (J,)
        0-based leg; turning steps belong to the leg before the turn.
    length_m : ndarray, shape (J,)
        True step length, m: the distance x moved since the previous strike (or the leg's start).
    residual_m : ndarray, shape (J,)
        r_j = L_j − α · y_a,max,j, m: what eq. (10) misses.
    peak_acc : ndarray, shape (J,)
        y_a,max,j, the peak of ‖acc‖ around the strike without noise, m/s².
    """

    sample: np.ndarray
    is_turn: np.ndarray
    leg: np.ndarray
    length_m: np.ndarray
    residual_m: np.ndarray
    peak_acc: np.ndarray


def strike_truth(tl: Timeline, position_m: np.ndarray, person: Person, rng: np.random.Generator) -> Strikes:
    """True lengths from the trajectory and the peaks y_a,max,j = (L_j − r_j) / α (eq. (10)).

    Draws from ``rng``: the residuals r_j, the turning steps' peaks, the floors of short steps' peaks.
    """
    strike_k = np.asarray(tl.strike_k, dtype=np.int64)
    is_turn = np.asarray(tl.strike_turn, dtype=bool)
    step_leg = np.asarray(tl.strike_leg, dtype=np.int64)
    lengths = np.zeros(strike_k.shape[0])
    for j in np.flatnonzero(~is_turn):
        first = j == 0 or is_turn[j - 1] or step_leg[j - 1] != step_leg[j]
        start_k = tl.leg_k[step_leg[j]][0] if first else strike_k[j - 1]
        lengths[j] = abs(position_m[strike_k[j]] - position_m[start_k])
    residual = np.where(is_turn, 0.0, rng.normal(0.0, person.step_residual_m, strike_k.shape[0]))
    turn_peaks = rng.uniform(TURN_PEAK_RANGE[0], TURN_PEAK_RANGE[1], size=strike_k.shape[0])
    peaks = np.where(is_turn, turn_peaks, (lengths - residual) / person.alpha)  # eq. (10)
    # A step too short for eq. (10) (from or to rest) cannot peak below gravity: floor it, and record
    # the residual the α-model then really makes.  Cruising steps are floored (rarely) closer to gravity.
    ramp = np.asarray(tl.strike_ramp, dtype=bool)
    lift = rng.uniform(SHORT_STEP_PEAK[0], SHORT_STEP_PEAK[1], size=strike_k.shape[0])
    floor = GRAVITY + np.where(ramp, lift, lift - 0.5 * SHORT_STEP_PEAK[1])
    short = ~is_turn & (peaks < floor)
    peaks = np.where(short, floor, peaks)
    residual = np.where(short, lengths - person.alpha * peaks, residual)
    return Strikes(
        sample=strike_k,
        is_turn=is_turn,
        leg=step_leg,
        length_m=lengths,
        residual_m=residual,
        peak_acc=peaks,
    )


def envelope(tl: Timeline, strikes: Strikes, vertical_acc: float, time_s: np.ndarray) -> np.ndarray:
    """The vertical-oscillation envelope E(t) at ``time_s``, (N,): at each strike the value that keeps the
    smooth part of ‖acc‖ ``PEAK_HEADROOM`` below its peak (0.5 m/s² and at most ``TURN_ENVELOPE`` turning).

    ``vertical_acc`` is a_v, m/s² (:func:`sessions.sim.gait.vertical_acc_amplitude`).
    """
    cap = np.where(strikes.is_turn, TURN_ENVELOPE, 1.0)
    headroom = np.where(strikes.is_turn, 0.5, PEAK_HEADROOM)
    env_strike = np.clip((strikes.peak_acc - GRAVITY - headroom) / vertical_acc, 0.0, cap)
    return tl.env.with_values(tl.strike_env_knot, env_strike)(time_s)


__all__ = ["Strikes", "envelope", "strike_truth"]
