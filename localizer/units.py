"""How magnetic values in µT, nT or a.u. meet the a.u. thresholds of the paper."""

from __future__ import annotations

import numpy as np

from sessions.model import Survey, Walk

from .errors import LocalizerError

_TO_UT = {"uT": 1.0, "nT": 1e-3}


def field_scale(survey: Survey, walk: Walk) -> tuple[float, float]:
    """The divisors that turn the survey and the walk into a.u.: (survey_scale, walk_scale).

    * a.u. survey and a.u. walk: 1 (an Xsens MTi's a.u. is already the field over the earth-field
      strength at calibration).
    * µT/nT survey and µT/nT walk: the walk is first converted to the survey's unit (the returned
      scale includes that factor); then both are divided by the survey's mean ‖z_sig,m‖, so that 1 a.u.
      is the local mean field.
    * a.u. against µT/nT: refused — a.u. has no fixed physical size.
    """
    if survey.unit == "a.u." and walk.mag_unit == "a.u.":
        return 1.0, 1.0
    if survey.unit in _TO_UT and walk.mag_unit in _TO_UT:
        norms = np.linalg.norm(survey.signature_nav, axis=1)
        mean = float(np.nanmean(norms)) if np.isfinite(norms).any() else float("nan")
        if not np.isfinite(mean) or mean <= 0:
            raise LocalizerError("the survey's field magnitude is zero or undefined")
        # walk values in walk units → survey units → a.u.
        return mean, mean * _TO_UT[survey.unit] / _TO_UT[walk.mag_unit]
    raise LocalizerError(
        f"mismatched units: the survey is in {survey.unit} and the walk in {walk.mag_unit}; "
        "a.u. cannot be converted to a physical unit"
    )
