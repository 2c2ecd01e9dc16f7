"""Walk phase 3, the steps' truth: true lengths, and the heel-strike peaks y_a,max,j from a gait model
that does not assume eq. (10); the envelope they set.

The gait model (``docs/simulator.md``, "The gait model"): the trunk vaults over the stance leg as an
inverted pendulum of length ℓ; a step of length L_j and period T_j swings the leg through ±θ_j,
sin θ_j = L_j / (2ℓ), lifting the centre of mass by d_j = ``COM_FACTOR`` · ℓ (1 − cos θ_j) (the
determinants of gait flatten the arc); that is a vertical oscillation of amplitude a_j = ½ d_j (2π/T_j)².
At heel strike the centre of mass comes down at w_j = (L_j / T_j) sin θ_j; the collision takes the
fraction κ (the person's heel gain) of it at the belt within the shock's width σ_j, an impulse of
amplitude A_j = κ w_j s_j / (σ_j √(2π)), s_j log-normal (``heel_sd``).  So

    y_a,max,j = g + a_j + A_j          (≈; the shock is solved to make ‖f‖ reach it exactly)

which is neither linear in L_j nor independent of the cadence: α · y_a,max,j is only an approximation of
L_j, and the walk's α is measured (:func:`measured_alpha`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import MIN_SHOCK, SHOCK_SIGMA_S, TURN_ENVELOPE, TURN_PEAK_FRACTION
from .pendulum import SIGMA_MEAN_S, heel_gain, heel_gain_alpha, mean_peak, pendulum, shock_amplitude
from .person import Person
from .physics import GRAVITY
from .timeline import Timeline

__all__ = ["SIGMA_MEAN_S", "heel_gain", "heel_gain_alpha", "mean_peak", "pendulum", "shock_amplitude"]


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
        r_j = L_j − α · y_a,max,j, m, with α the walk's measured α: what eq. (10) misses.
    peak_acc : ndarray, shape (J,)
        y_a,max,j, the peak of ‖acc‖ around the strike without noise, m/s².
    vertical_acc : ndarray, shape (J,)
        a_j, the amplitude of the smooth vertical oscillation of step j, m/s².
    sigma_s : ndarray, shape (J,)
        The shock's width σ_j, s.
    alpha : float
        The walk's α: Σ L_j / Σ y_a,max,j over its walking steps (:func:`measured_alpha`).
    """

    sample: np.ndarray
    is_turn: np.ndarray
    leg: np.ndarray
    length_m: np.ndarray
    residual_m: np.ndarray
    peak_acc: np.ndarray
    vertical_acc: np.ndarray
    sigma_s: np.ndarray
    alpha: float


def measured_alpha(lengths_m: np.ndarray, peaks: np.ndarray) -> float:
    """The α that makes Σ α · y_a,max,j the distance walked: Σ L_j / Σ y_a,max,j (the least-squares α of
    L ≈ α · y_a,max weighted by 1 / y_a,max)."""
    return float(np.sum(lengths_m) / np.sum(peaks))


def strike_truth(tl: Timeline, position_m: np.ndarray, person: Person, rng: np.random.Generator) -> Strikes:
    """True lengths from the trajectory; peaks from the gait model (module docstring).

    Draws from ``rng``: the shock widths σ_j, the heel-strike factors s_j, the turning steps' peaks.
    """
    strike_k = np.asarray(tl.strike_k, dtype=np.int64)
    is_turn = np.asarray(tl.strike_turn, dtype=bool)
    step_leg = np.asarray(tl.strike_leg, dtype=np.int64)
    n = strike_k.shape[0]
    lengths = np.zeros(n)
    periods = np.zeros(n)
    for j in range(n):
        first = j == 0 or is_turn[j - 1] or step_leg[j - 1] != step_leg[j]
        start_k = tl.leg_k[step_leg[j]][0] if first and not is_turn[j] else strike_k[j - 1]
        periods[j] = max(strike_k[j] - start_k, 1) / tl.rate_hz
        if not is_turn[j]:
            lengths[j] = abs(position_m[strike_k[j]] - position_m[start_k])
    sigma = np.asarray(rng.uniform(SHOCK_SIGMA_S[0], SHOCK_SIGMA_S[1], size=n))
    heel = np.exp(person.heel_sd * rng.normal(size=n) - 0.5 * person.heel_sd**2)
    turn_fraction = rng.uniform(TURN_PEAK_FRACTION[0], TURN_PEAK_FRACTION[1], size=n)
    gain = heel_gain(person)
    a, w = pendulum(lengths, np.maximum(periods, 0.2), person.leg_m)
    shock = np.maximum(shock_amplitude(w, gain, sigma) * heel, MIN_SHOCK)
    peaks = GRAVITY + a + shock
    # In-place turning steps: a fraction of a mean step's rise above gravity, the trunk barely moving.
    rise = mean_peak(person.step_length_m, person.cadence_hz, person.leg_m, gain) - GRAVITY
    turn_peaks = GRAVITY + np.maximum(turn_fraction * rise, MIN_SHOCK)
    peaks = np.where(is_turn, turn_peaks, peaks)
    a = np.where(is_turn, 0.0, a)
    walking = ~is_turn
    alpha = measured_alpha(lengths[walking], peaks[walking]) if walking.any() else float(person.alpha)
    residual = np.where(is_turn, 0.0, lengths - alpha * peaks)
    return Strikes(
        sample=strike_k,
        is_turn=is_turn,
        leg=step_leg,
        length_m=lengths,
        residual_m=residual,
        peak_acc=peaks,
        vertical_acc=a,
        sigma_s=sigma,
        alpha=alpha,
    )


def envelope(tl: Timeline, strikes: Strikes, vertical_acc: float, time_s: np.ndarray) -> np.ndarray:
    """The vertical-oscillation envelope E(t) at ``time_s``, (N,): at each strike a_j / ``vertical_acc``
    (the step's own oscillation relative to the person's mean one), ``TURN_ENVELOPE`` times the mean turning.

    ``vertical_acc`` is the mean step's a, m/s² (:func:`pendulum`).
    """
    env_strike = np.where(strikes.is_turn, TURN_ENVELOPE, strikes.vertical_acc / vertical_acc)
    return tl.env.with_values(tl.strike_env_knot, np.clip(env_strike, 0.0, 2.0))(time_s)


__all__ = [
    "Strikes",
    "envelope",
    "heel_gain",
    "heel_gain_alpha",
    "mean_peak",
    "measured_alpha",
    "pendulum",
    "shock_amplitude",
    "strike_truth",
]
