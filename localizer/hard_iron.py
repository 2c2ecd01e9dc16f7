"""An uncalibrated magnetometer's hard-iron offset, estimated from the walk and the survey (no calibration
step, nothing per person).

The paper fits a hard-iron offset h per segment in the frame the segment is matched in (eq. (1)); that
absorbs a constant offset as long as the frame is the sensor's own.  A hand-held phone's field is levelled
sample by sample first (``level_magnetometer``), and a body-frame offset then turns with the phone's
attitude: an uncalibrated phone (Android's ``TYPE_MAGNETIC_FIELD_UNCALIBRATED``, offsets of 50–300 µT
against the earth's ~50 µT) leaves a large, attitude-dependent error in every levelled sample.  So the
offset is estimated in the body frame and removed before levelling.

A sphere fit |m − h| = r cannot do it from a walk: a phone held in front turns mostly about the vertical,
its samples lie near one circle, and a small sphere through that circle fits as well as the right one
(measured on the KAIST and IPIN walks: radii of 17–33 µT for a 35–48 µT field).  The survey knows what the
levelled field should look like: its vertical component v and its horizontal magnitude ρ (medians over
the cells, in the survey's own frame, z up).  h is the offset that makes the walk's levelled samples agree
with them,

    min_h  Σ_i  ψ( (L_i (m_i − h))_z − v ) + ψ( ‖(L_i (m_i − h))_xy‖ − ρ ),

L_i the levelling rotation of sample i (from the low-passed gravity), ψ a robust loss (the building's
anomalies make both vary along the corridor).  The vertical term fixes h along the vertical, the
horizontal one the circle's centre; the offset found is relative to the survey's own (a map made with an
uncalibrated phone carries that phone's offset, and the walk is then expressed like the map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

MAX_SAMPLES = 4000
"""The fit uses at most this many samples, evenly spread over the walk."""

MIN_OFFSET_FRACTION = 0.5
"""An offset is removed only when it exceeds this fraction of the survey's field magnitude: a calibrated
sensor's residual offset (1-12 µT on the IPIN phones against a 37-44 µT field) is left to the per-segment
fit, an uncalibrated one (50-300 µT) is removed.  Chosen on the KAIST and IPIN walks with and without added
offsets (`magloc experiment realdata`, the uncalibrated rows)."""


@dataclass(frozen=True)
class HardIronFit:
    """The body-frame offset estimated from a walk, in the walk's unit (after ``scale``).

    Attributes
    ----------
    offset : ndarray, shape (3,)
        h, body frame (zeros unless ``used``).
    fitted : ndarray, shape (3,)
        The h the fit found.
    used : bool
        Whether it is removed (larger than ``MIN_OFFSET_FRACTION`` of the survey's field).
    vertical, horizontal : float
        The survey's v and ρ the walk was fitted to.
    residual_rms : float
        RMS of the two residuals at the fitted h (how well the levelled walk matches v and ρ).
    """

    offset: np.ndarray
    fitted: np.ndarray
    used: bool
    vertical: float
    horizontal: float
    residual_rms: float


def survey_field_shape(z_nav: np.ndarray) -> tuple[float, float]:
    """(v, ρ): the median vertical component and horizontal magnitude of a survey's cells (frame z up)."""
    z = z_nav[np.all(np.isfinite(z_nav), axis=1)]
    return float(np.median(z[:, 2])), float(np.median(np.linalg.norm(z[:, :2], axis=1)))


def estimate_hard_iron(
    mag_body: np.ndarray, levelling: np.ndarray, vertical: float, horizontal: float
) -> HardIronFit:
    """Fit h (module docstring) to samples ``mag_body`` (N, 3) with their levelling rotations
    ``levelling`` (N, 3, 3), against the survey's ``vertical`` and ``horizontal`` field."""
    ok = np.all(np.isfinite(mag_body), axis=1)
    m, L = mag_body[ok], levelling[ok]
    if len(m) > MAX_SAMPLES:
        pick = np.linspace(0, len(m) - 1, MAX_SAMPLES).astype(np.int64)
        m, L = m[pick], L[pick]
    scale = max(abs(vertical), horizontal, 1e-9)

    def residuals(h: np.ndarray) -> np.ndarray:
        lev = np.einsum("nij,nj->ni", L, m - h)
        return np.concatenate([lev[:, 2] - vertical, np.linalg.norm(lev[:, :2], axis=1) - horizontal]) / scale

    fit = least_squares(residuals, np.zeros(3), loss="soft_l1", f_scale=0.1, x_scale=scale)
    rms = float(np.sqrt(np.mean(residuals(fit.x) ** 2))) * scale
    h = np.asarray(fit.x)
    used = float(np.linalg.norm(h)) > MIN_OFFSET_FRACTION * math.hypot(vertical, horizontal)
    return HardIronFit(h if used else np.zeros(3), h, used, vertical, horizontal, rms)


__all__ = ["HardIronFit", "estimate_hard_iron", "survey_field_shape"]
