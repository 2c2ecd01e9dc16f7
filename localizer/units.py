"""How magnetic values in µT, nT or a.u. meet the a.u. thresholds of the paper."""

from __future__ import annotations

import numpy as np

from sessions.model import Survey, Walk

from .errors import LocalizerError

UT_PER_AU = 49.0
"""Xsens: "one a.u. is the magnetic field strength during calibration at Xsens' calibration lab. This is
approximately 49 µT" (MTi 10/100-series user manual)."""

_TO_UT = {"uT": 1.0, "nT": 1e-3}


def field_scale(survey: Survey, walk: Walk) -> tuple[float, float]:
    """The divisors that turn the survey and the walk into a.u.: (survey_scale, walk_scale).

    * a.u. (an Xsens MTi) is used as it is.
    * µT and nT are converted with Xsens' own definition, 1 a.u. = 49 µT, so the paper's thresholds
      (γ2, γ5, the f-scale b₁ of g) mean the same physical field whatever the unit, and a survey and walk in
      µT localize exactly as the same data in a.u. would.  Survey and walk may use different physical
      units (µT / nT).
    * a.u. against µT/nT is refused: a device's a.u. is calibrated at its own lab, not a fixed size.
    """
    units = (survey.unit, walk.mag_unit)
    if units == ("a.u.", "a.u."):
        return 1.0, 1.0
    if survey.unit in _TO_UT and walk.mag_unit in _TO_UT:
        norms = np.linalg.norm(survey.signature_nav, axis=1)
        if not np.isfinite(norms).any() or np.nanmax(norms) <= 0:
            raise LocalizerError("the survey's field magnitude is zero or undefined")
        return UT_PER_AU / _TO_UT[survey.unit], UT_PER_AU / _TO_UT[walk.mag_unit]
    raise LocalizerError(
        f"mismatched units: the survey is in {survey.unit} and the walk in {walk.mag_unit}; "
        "a.u. cannot be converted to a physical unit"
    )
