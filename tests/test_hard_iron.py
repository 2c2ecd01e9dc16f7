"""Uncalibrated magnetometers: the body-frame hard-iron offset estimated from the walk and the survey's
field shape (localizer.hard_iron), and localization that reaches the same rates with and without one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROUND_TRIP
from scipy.spatial.transform import Rotation

from localizer.estimator import localize
from localizer.evaluation import evaluate
from localizer.hard_iron import MIN_OFFSET_FRACTION, estimate_hard_iron, survey_field_shape
from localizer.settings import LocalizerSettings


def _phone_samples(seed: int, h: np.ndarray, n: int = 3000):
    """A phone carried level-ish (tilt up to 25°) through every heading, in a field of vertical −0.8 and
    horizontal 0.6 with ±10 % anomalies: body-frame samples m = Rᵀ b + h and their levelling rotations."""
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(0, 2 * np.pi, n)
    tilt = rng.uniform(0, np.radians(25), n)
    tilt_dir = rng.uniform(0, 2 * np.pi, n)
    body_to_level = Rotation.from_rotvec(
        np.column_stack([np.cos(tilt_dir) * tilt, np.sin(tilt_dir) * tilt, np.zeros(n)])
    ) * Rotation.from_euler("z", yaw[:, None])
    b_level = np.column_stack(
        [0.6 * (1 + 0.1 * rng.standard_normal(n)), np.zeros(n), -0.8 + 0.08 * rng.standard_normal(n)]
    )
    m = body_to_level.inv().apply(b_level) + h
    return m, body_to_level.as_matrix()


@pytest.mark.parametrize("seed", range(5))
def test_a_large_offset_is_recovered_from_the_walk_and_the_surveys_field(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    d = rng.normal(size=3)
    h = d / np.linalg.norm(d) * rng.uniform(1.0, 6.0)  # 50-300 µT in a.u. of 49 µT
    m, L = _phone_samples(seed, h)
    fit = estimate_hard_iron(m, L, -0.8, 0.6)
    assert fit.used
    assert np.linalg.norm(fit.offset - h) < 0.05 * np.linalg.norm(h) + 0.02, (fit.offset, h)


def test_a_calibrated_sensors_residual_is_left_alone() -> None:
    h = np.array([0.05, -0.1, 0.08])  # ~7 µT: below MIN_OFFSET_FRACTION of the field
    m, L = _phone_samples(1, h)
    fit = estimate_hard_iron(m, L, -0.8, 0.6)
    assert np.linalg.norm(fit.fitted - h) < 0.05 and np.linalg.norm(h) < MIN_OFFSET_FRACTION
    assert not fit.used and np.all(fit.offset == 0)


def test_an_uncalibrated_walk_is_localized_as_well_as_a_calibrated_one(world, walk_factory) -> None:
    """Simulated walkers with the magnetometer levelled sample by sample (as for a phone): with a
    4 a.u. (~200 µT) offset and no estimate, fixes are lost; with the estimate, as many start within one
    cell as without any offset (over five walkers)."""
    settings = LocalizerSettings.belt(level_magnetometer=True, estimate_hard_iron=True)
    raw = settings.replace(estimate_hard_iron=False)
    rng = np.random.default_rng(7)
    counts = {"clean": 0, "offset": 0, "offset, no estimate": 0}
    for seed in range(5):
        walk = walk_factory(seed, ROUND_TRIP)
        d = rng.normal(size=3)
        shifted = dataclasses.replace(walk, mag_body=walk.mag_body + 4.0 * d / np.linalg.norm(d))
        for name, w, s in (
            ("clean", walk, settings),
            ("offset", shifted, settings),
            ("offset, no estimate", shifted, raw),
        ):
            loc = localize(world.survey, w, s)
            ev = evaluate(w, loc)
            counts[name] += sum(
                1
                for t in ev.segments
                if t.located
                and t.start_cell is not None
                and t.true_start_cell is not None
                and abs(t.start_cell - t.true_start_cell) <= 1
                and t.direction == t.true_direction
            )
            if name == "offset":
                assert loc.hard_iron_body is not None
    assert counts["offset"] >= counts["clean"] - 1, counts
    assert counts["offset, no estimate"] < counts["offset"], counts


def test_the_surveys_field_shape_is_its_median_vertical_and_horizontal() -> None:
    z = np.array([[0.3, 0.4, -0.8], [0.6, 0.0, -0.6], [np.nan, 0.0, 0.0], [0.0, 0.5, -0.7]])
    v, rho = survey_field_shape(z)
    assert v == pytest.approx(-0.7) and rho == pytest.approx(0.5)
