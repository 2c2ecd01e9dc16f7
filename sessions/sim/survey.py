"""The simulated survey: the sensor on the plastic bar at each cell centre (``docs/simulator.md``)."""

from __future__ import annotations

import json

import numpy as np

from ..model import Survey
from .corridor import CorridorField
from .physics import GRAVITY
from .seeds import TAG_SURVEY, rng_for

BAR_ACC_NOISE = 0.02  # m/s², the bar's accelerometer noise (sd per axis)
BAR_GYR_NOISE = 0.003  # rad/s, the bar's gyroscope noise


def bar_samples(
    field: CorridorField,
    x_m: float,
    n: int,
    *,
    rate_hz: float,
    noise_au: float,
    rng: np.random.Generator,
    drift_au: float = 0.0005,
    acc_noise: float = BAR_ACC_NOISE,
    gyr_noise: float = BAR_GYR_NOISE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the sensor on the plastic bar reads standing at ``x_m`` (axes = navigation frame).

    Parameters
    ----------
    field : CorridorField
    x_m : float
        Position along the corridor, m.
    n : int
        Number of samples.
    rate_hz : float
        Sample rate (sets the drift's time base).
    noise_au : float
        White magnetometer noise, sd per axis, a.u.
    rng : numpy.random.Generator
    drift_au : float
        Sd per axis of a slow linear drift's end-to-end change over the record (zero-mean over it).
    acc_noise, gyr_noise : float
        White accelerometer (m/s²) and gyroscope (rad/s) noise, sd per axis.

    Returns
    -------
    acc : ndarray, shape (n, 3)
        (0, 0, g) + noise, m/s².
    gyr : ndarray, shape (n, 3)
        Noise, rad/s.
    mag : ndarray, shape (n, 3)
        field_nav(x) + drift + noise, a.u.
    """
    if n < 1:
        raise ValueError(f"need at least one sample, got n={n}")
    if not (rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    z = field.field_nav(np.array([float(x_m)]))[0]
    return bar_readings(
        z, n, noise_au=noise_au, rng=rng, drift_au=drift_au, acc_noise=acc_noise, gyr_noise=gyr_noise
    )


def bar_readings(
    z_nav: np.ndarray,
    n: int,
    *,
    noise_au: float,
    rng: np.random.Generator,
    drift_au: float,
    acc_noise: float,
    gyr_noise: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bar_samples` for a known field value ``z_nav`` (3,), a.u.: (acc, gyr, mag), each (n, 3)."""
    ramp = (np.arange(n) - 0.5 * (n - 1)) / max(n - 1, 1)  # −0.5 … 0.5, mean zero
    drift = ramp[:, None] * rng.normal(0.0, drift_au, 3)[None, :]
    mag = z_nav[None, :] + drift + rng.normal(0.0, noise_au, (n, 3))
    acc = np.array([0.0, 0.0, GRAVITY])[None, :] + rng.normal(0.0, acc_noise, (n, 3))
    gyr = rng.normal(0.0, gyr_noise, (n, 3))
    return acc, gyr, mag


def simulate_survey(
    field: CorridorField,
    *,
    n_cells: int,
    cell_length_m: float,
    samples: int = 1000,
    noise_au: float = 0.004,
    rate_hz: float = 100.0,
    seed: int,
    corridor: str = "simulated",
    drift_au: float = 0.0005,
) -> Survey:
    """Survey the simulated corridor: ``samples`` bar readings at each cell centre, averaged.

    Parameters
    ----------
    field : CorridorField
        Must be at least ``n_cells · cell_length_m`` long.
    n_cells : int
    cell_length_m : float
        G, m.
    samples : int
        Readings per cell (1000 = 10 s at 100 Hz, as in the paper).
    noise_au, rate_hz, drift_au : float
        See :func:`bar_samples`.
    seed : int
        The noise stream (independent of the corridor's, even for the same number).
    corridor : str
        Name stored in the survey.

    Returns
    -------
    Survey
        signature = per-cell mean, std = per-axis sample std (ddof=1), count = samples; metadata
        ``simulator`` = :meth:`CorridorField.to_json`, ``simulator_survey`` = these options as JSON.
    """
    if n_cells < 1:
        raise ValueError(f"need at least one cell, got {n_cells}")
    if not (cell_length_m > 0):
        raise ValueError(f"cell length must be positive, got {cell_length_m}")
    if samples < 2:
        raise ValueError(f"need at least 2 samples per cell, got {samples}")
    if n_cells * cell_length_m > field.length_m + 1e-6:
        raise ValueError(
            f"{n_cells} cells of {cell_length_m} m ({n_cells * cell_length_m:.3f} m) exceed the "
            f"corridor field's {field.length_m:.3f} m"
        )
    rng = rng_for(seed, TAG_SURVEY)
    if not (rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    centres = (np.arange(n_cells) + 0.5) * cell_length_m
    # The field at all centres in one pass (the same numbers as cell by cell), then the readings of
    # each cell in order from the one random stream.
    z_cells = field.field_nav_each(centres)
    mean = np.empty((n_cells, 3))
    std = np.empty((n_cells, 3))
    for i in range(n_cells):
        _, _, mag = bar_readings(
            z_cells[i],
            samples,
            noise_au=noise_au,
            rng=rng,
            drift_au=drift_au,
            acc_noise=BAR_ACC_NOISE,
            gyr_noise=BAR_GYR_NOISE,
        )
        mean[i] = mag.mean(axis=0)
        std[i] = mag.std(axis=0, ddof=1)
    options = {
        "seed": int(seed),
        "samples": int(samples),
        "noise_au": float(noise_au),
        "rate_hz": float(rate_hz),
        "drift_au": float(drift_au),
    }
    return Survey(
        corridor=corridor,
        cell_length_m=float(cell_length_m),
        signature_nav=mean,
        std_nav=std,
        count=np.full(n_cells, samples, dtype=np.int64),
        unit="a.u.",
        device="simulated MTi",
        metadata={
            "simulator": field.to_json(),
            "simulator_survey": json.dumps(options),
            "source": "simulator",
        },
    )


__all__ = ["BAR_ACC_NOISE", "BAR_GYR_NOISE", "bar_readings", "bar_samples", "simulate_survey"]
