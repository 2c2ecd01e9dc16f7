"""The synthetic world: corridor field, bar survey, walker, route parsing and the ``simulate`` CLI.

Run ``python3 tests/test_synthetic.py`` for the speed figures (bench functions, not tests).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sessions import SessionError, Survey, load_survey, load_walk, save_walk
from sessions.sim.seeds import TAG_SURVEY
from sessions.synthetic import (
    GRAVITY,
    Person,
    bar_samples,
    check_route,
    corridor_from_json,
    corridor_from_survey,
    leg_endpoints_m,
    make_corridor,
    mount_rotation,
    paper_persons,
    parse_route,
    random_person,
    simulate_survey,
    simulate_walk,
)

G = 1.495
N_CELLS = 60


@pytest.fixture(scope="module")
def corridor():
    return make_corridor(N_CELLS * G, seed=11)


@pytest.fixture(scope="module")
def person():
    return random_person(5, "T")


@pytest.fixture(scope="module")
def round_trip(corridor, person):
    """1→60 and back, no accelerometer noise (peaks exactly checkable)."""
    return simulate_walk(corridor, person, route=[(1, 60), (60, 1)], cell_length_m=G, seed=3, acc_noise=0.0)


def _strike_windows(walk):
    """Sample index of each heel strike and the window [mid-before, mid-after) around it."""
    k = np.round(walk.truth.step_times_s * walk.sample_rate_hz).astype(int)
    mids = np.concatenate([[0], (k[:-1] + k[1:]) // 2, [walk.n_samples]])
    return k, mids


# ------------------------------------------------------------------------------------------ corridor


def test_corridor_is_reproducible_from_its_seed():
    x = np.random.default_rng(0).uniform(0, 89.7, 500)
    a, b = make_corridor(89.7, seed=4), make_corridor(89.7, seed=4)
    np.testing.assert_array_equal(a.field_nav(x), b.field_nav(x))
    assert np.max(np.abs(a.field_nav(x) - make_corridor(89.7, seed=5).field_nav(x))) > 0.01


def test_earth_field_alone_has_the_set_magnitude_dip_and_azimuth():
    f = make_corridor(
        30.0, seed=1, earth_magnitude=0.8, inclination_deg=60.0, azimuth_deg=30.0, anomaly_scale=0
    )
    z = f.field_nav(np.linspace(0, 30, 7))
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 0.8, atol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arctan2(-z[:, 2], np.hypot(z[:, 0], z[:, 1]))), 60.0, atol=1e-9)
    # Magnetic north lies 30° counter-clockwise from the corridor axis (the axis is 30° east of north).
    np.testing.assert_allclose(np.degrees(np.arctan2(z[:, 1], z[:, 0])), 30.0, atol=1e-9)


def test_anomaly_decorrelates_over_one_to_three_metres():
    f = make_corridor(1500.0, seed=2)
    step = 0.1
    a = f.anomaly_nav(np.arange(0.0, 1500.0, step))
    a = a - a.mean(axis=0)

    def acf(lag_m: float) -> np.ndarray:
        k = int(round(lag_m / step))
        return (a[:-k] * a[k:]).sum(axis=0) / (a * a).sum(axis=0)

    assert np.all(acf(0.5) > 0.65), acf(0.5)
    assert np.all(acf(2.0) < 0.5), acf(2.0)
    assert np.all(np.abs(acf(5.0)) < 0.25), acf(5.0)


def test_cell_to_cell_variation_is_like_the_papers_fig8():
    centres = (np.arange(N_CELLS) + 0.5) * G
    stds, means, angles = [], [], []
    for seed in range(8):
        f = make_corridor(N_CELLS * G, seed=seed)
        z = f.field_nav(centres)
        norm = np.linalg.norm(z, axis=1)
        means.append(norm.mean())
        stds.append(norm.std())
        cos = (z / norm[:, None]) @ f.earth_nav / np.linalg.norm(f.earth_nav)
        angles.append(np.degrees(np.median(np.arccos(np.clip(cos, -1, 1)))))
    assert 0.63 < np.mean(means) < 0.70
    assert 0.025 < np.mean(stds) < 0.08  # |z| ranges about ±0.1 around its mean over 60 cells
    assert 1.0 < np.mean(angles) < 10.0  # the direction moves by a few degrees


def test_field_is_smooth_between_samples(corridor):
    x = np.arange(0.0, corridor.length_m, 0.005)
    z = corridor.field_nav(x)
    # The sharpest feature is a dipole 0.3 m away or a door edge of 0.08 m: per 5 mm, a few 0.01 a.u.
    assert np.max(np.abs(np.diff(z, axis=0))) < 0.05


def test_field_json_rebuilds_the_same_field_and_detects_a_changed_generator(corridor):
    x = np.linspace(0, corridor.length_m, 301)
    text = corridor.to_json()
    np.testing.assert_array_equal(corridor_from_json(text).field_nav(x), corridor.field_nav(x))
    data = json.loads(text)
    data["check"]["field_nav"][2][0] += 1e-3
    with pytest.raises(ValueError, match="differs"):
        corridor_from_json(json.dumps(data))
    with pytest.raises(ValueError, match="generator"):
        corridor_from_json(json.dumps({**data, "generator": "other/9"}))


def test_bad_positions_and_parameters_are_refused(corridor):
    with pytest.raises(ValueError, match="NaN"):
        corridor.field_nav(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="length"):
        make_corridor(-1.0, seed=0)


# -------------------------------------------------------------------------------------------- survey


def test_survey_means_match_the_field_within_the_noise(corridor):
    noise, samples = 0.004, 1000
    survey = simulate_survey(
        corridor, n_cells=N_CELLS, cell_length_m=G, samples=samples, noise_au=noise, seed=7
    )
    assert survey.n_cells == N_CELLS and survey.unit == "a.u." and np.all(survey.count == samples)
    err = survey.signature_nav - corridor.field_nav(survey.cell_centres_m())
    sem = noise / np.sqrt(samples)
    assert np.max(np.abs(err)) < 4.5 * sem  # 180 values: 4.5 sigma is exceeded with p ≈ 1e-3
    assert abs(np.sqrt(np.mean(err**2)) / sem - 1.0) < 0.2
    # std = white noise plus the zero-mean linear drift (sd 0.0005 end to end: var d²/12).
    expected_std = np.sqrt(noise**2 + 0.0005**2 / 12)
    assert abs(np.mean(survey.std_nav) / expected_std - 1.0) < 0.05


def test_survey_is_reproducible_and_rebuilds_its_corridor(corridor):
    a = simulate_survey(corridor, n_cells=10, cell_length_m=G, seed=1)
    b = simulate_survey(corridor, n_cells=10, cell_length_m=G, seed=1)
    np.testing.assert_array_equal(a.signature_nav, b.signature_nav)
    rebuilt = corridor_from_survey(a)
    x = np.linspace(0, 15, 50)
    np.testing.assert_array_equal(rebuilt.field_nav(x), corridor.field_nav(x))


def test_field_nav_each_is_field_nav_at_one_position_at_a_time(corridor):
    x = np.linspace(0.0, corridor.length_m, 97)
    alone = np.array([corridor.field_nav(np.array([v]))[0] for v in x])
    np.testing.assert_array_equal(corridor.field_nav_each(x), alone)


def test_survey_is_the_bar_read_cell_by_cell(corridor):
    """Oracle: bar_samples at each centre in turn, from the survey's one stream (the old loop)."""
    survey = simulate_survey(corridor, n_cells=12, cell_length_m=G, samples=50, seed=4)
    rng = np.random.default_rng([4, TAG_SURVEY])
    for i, x in enumerate(survey.cell_centres_m()):
        _, _, mag = bar_samples(corridor, float(x), 50, rate_hz=100.0, noise_au=0.004, rng=rng)
        np.testing.assert_array_equal(survey.signature_nav[i], mag.mean(axis=0))
        np.testing.assert_array_equal(survey.std_nav[i], mag.std(axis=0, ddof=1))


def test_a_survey_not_made_by_the_simulator_is_refused():
    real = Survey(
        corridor="hall",
        cell_length_m=1.0,
        signature_nav=np.ones((4, 3)),
        std_nav=np.zeros((4, 3)),
        count=np.ones(4),
    )
    with pytest.raises(SessionError, match="not made by the simulator"):
        corridor_from_survey(real, source="hall.h5")


def test_survey_longer_than_the_field_is_refused(corridor):
    with pytest.raises(ValueError, match="exceed"):
        simulate_survey(corridor, n_cells=N_CELLS + 1, cell_length_m=G, seed=1)


def test_the_synthetic_facade_re_exports_the_sim_modules():
    import sessions.synthetic as facade
    from sessions.sim.corridor import make_corridor as corridor_maker
    from sessions.sim.walk import simulate_walk as walker

    assert all(hasattr(facade, name) for name in facade.__all__)
    assert facade.simulate_walk is walker and facade.make_corridor is corridor_maker


# -------------------------------------------------------------------------------------------- person


def test_random_persons_stay_in_the_documented_ranges():
    for seed in range(40):
        p = random_person(seed)
        assert 0.035 <= p.alpha <= 0.047
        assert np.linalg.norm(p.hard_iron_body) <= 0.8
        assert 0.58 <= p.step_length_m <= 0.82 and 1.7 <= p.cadence_hz <= 2.1
        # Belt: the body x axis is within 5° of up.
        assert np.degrees(np.arccos(p.b_z_body[0])) <= 5.0 + 1e-9


def test_paper_persons_follow_table_3():
    persons = paper_persons(0)
    assert [p.label for p in persons] == list("ABCDEFGHI")
    assert [p.alpha for p in persons] == [0.042, 0.042, 0.047, 0.042, 0.047, 0.046, 0.040, 0.035, 0.042]
    h = {p.label: p.hard_iron_body for p in persons}
    # B–F share a belt: their h are close; A (trousers) is far from them.
    assert max(np.linalg.norm(h[a] - h[b]) for a in "BCDEF" for b in "BCDEF") < 0.2
    assert min(np.linalg.norm(h["A"] - h[b]) for b in "BCDEFGH") > 0.6


def test_mount_rotation_puts_body_x_up():
    r = mount_rotation(40.0)
    np.testing.assert_allclose(r @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    # Walking direction (nav x) is 40° from the belt's outward axis (body z) about the vertical.
    assert np.isclose(np.degrees(np.arctan2(-(r @ [1, 0, 0])[1], (r @ [1, 0, 0])[2])), -40.0)
    with pytest.raises(ValueError, match="rotation"):
        Person("X", 0.04, np.zeros(3), 2 * np.eye(3))


# --------------------------------------------------------------------------------------------- route


def test_parse_route_reads_legs_and_rejects_bad_ones():
    assert parse_route("1-60,60-1, 1-60") == [(1, 60), (60, 1), (1, 60)]
    for bad in ("", "1-", "1-2-3", "a-b", "0-5", "5-5"):
        with pytest.raises(ValueError):
            parse_route(bad)


def test_legs_go_from_outer_edge_to_outer_edge():
    assert leg_endpoints_m((1, 60), G) == (0.0, 60 * G)
    assert leg_endpoints_m((60, 1), G) == (60 * G, 0.0)
    assert leg_endpoints_m((10, 30), G) == (9 * G, 30 * G)
    check_route([(1, 30), (31, 60)], 60, G)  # 30 G = (31 − 1) G: connected, same direction
    with pytest.raises(ValueError, match="connect"):
        check_route([(1, 30), (40, 1)], 60, G)
    with pytest.raises(ValueError, match="outside"):
        check_route([(1, 61)], 60, G)


# ---------------------------------------------------------------------------------------------- walk


def test_walk_samples_are_float64_on_an_exact_clock(round_trip):
    w = round_trip
    assert w.time_s.dtype == w.acc_body.dtype == w.mag_body.dtype == w.gyr_body.dtype == np.float64
    np.testing.assert_allclose(np.diff(w.time_s), 1.0 / w.sample_rate_hz, rtol=1e-9)
    assert w.labels == {"person": "T", "route": "1-60,60-1", "source": "simulator", "seed": "3"}
    assert w.mag_unit == "a.u." and w.device == "simulated MTi"


def test_walk_is_reproducible_from_its_seed(corridor, person):
    a = simulate_walk(corridor, person, route=[(1, 10)], cell_length_m=G, seed=8)
    b = simulate_walk(corridor, person, route=[(1, 10)], cell_length_m=G, seed=8)
    c = simulate_walk(corridor, person, route=[(1, 10)], cell_length_m=G, seed=9)
    np.testing.assert_array_equal(a.mag_body, b.mag_body)
    np.testing.assert_array_equal(a.acc_body, b.acc_body)
    assert a.n_samples != c.n_samples or np.any(a.mag_body != c.mag_body)


STEP_EXTRA = (
    "step_peak_acc",
    "step_residual_m",
    "step_is_turn",
    "step_leg",
    "heading_rad",
    "attitude_quat_xyzw",
)


def test_walk_truth_round_trips_through_hdf5_in_the_extra_group(tmp_path, round_trip):
    import h5py

    path = tmp_path / "w.h5"
    save_walk(round_trip, path)
    with h5py.File(path, "r") as f:  # the layout of docs/formats.md: /truth/extra/<name>, 0/1 turns
        extra = f["truth/extra"]
        assert sorted(extra) == sorted(STEP_EXTRA)
        assert extra["step_is_turn"].dtype == np.int64 and extra["step_leg"].dtype == np.int64
        assert set(np.unique(extra["step_is_turn"][()])) == {0, 1}
        assert extra["attitude_quat_xyzw"].shape == (round_trip.n_samples, 4)
    back = load_walk(path).truth
    assert back is not None and back.step_is_turn is not None and back.step_is_turn.dtype == bool
    for name in STEP_EXTRA:
        np.testing.assert_array_equal(getattr(back, name), getattr(round_trip.truth, name))


def test_a_walk_file_with_other_extra_datasets_still_loads(tmp_path, round_trip):
    """A file whose /truth/extra has a dataset magloc does not know: the known ones load, it is skipped."""
    import h5py

    path = tmp_path / "w.h5"
    save_walk(round_trip, path)
    with h5py.File(path, "r+") as f:
        f["truth/extra"].create_dataset("note_per_step", data=np.zeros(3))
        del f["truth/extra/heading_rad"]
    back = load_walk(path).truth
    assert back is not None and back.heading_rad is None
    np.testing.assert_array_equal(back.step_leg, round_trip.truth.step_leg)


def test_each_leg_covers_exactly_its_cells(round_trip):
    tr = round_trip.truth
    x = tr.position_m
    assert x[0] == 0.0 and abs(x[-1]) < 1e-9
    assert abs(x.max() - 60 * G) < 1e-9
    leg = tr.step_leg
    walking = ~tr.step_is_turn
    for i in (0, 1):
        assert abs(tr.step_lengths_m[walking & (leg == i)].sum() - 60 * G) < 0.03
    # x(t) moves smoothly: no jump larger than the top walking speed allows.
    assert np.max(np.abs(np.diff(x))) * round_trip.sample_rate_hz < 2.6
    # Standing still at the start: stand_s = 1.5 s.
    assert np.all(x[: int(1.4 * round_trip.sample_rate_hz)] == 0.0)


def test_peak_of_the_acceleration_norm_is_the_step_model(round_trip, person):
    tr = round_trip.truth
    norm = np.linalg.norm(round_trip.acc_body, axis=1)
    k, mids = _strike_windows(round_trip)
    window_max = np.array([norm[mids[j] : mids[j + 1]].max() for j in range(k.size)])
    peaks = tr.step_peak_acc
    # the shock makes ‖f‖ reach y_a,max,j at the strike; a leg's soft first step may be topped, by at
    # most 0.1 m/s², by the trunk's oscillation rising into the next step
    assert np.all(window_max >= peaks - 1e-9) and np.all(window_max - peaks < 0.1)
    assert np.mean(np.abs(window_max - peaks) < 1e-9) > 0.95
    residual = tr.step_residual_m
    walking = ~tr.step_is_turn
    # the walk's α is measured from its gait: Σ L / Σ y_a,max, and r_j = L_j − α y_a,max,j
    assert tr.alpha == pytest.approx(tr.step_lengths_m[walking].sum() / peaks[walking].sum(), rel=1e-12)
    np.testing.assert_allclose(residual[walking], tr.step_lengths_m[walking] - tr.alpha * peaks[walking])
    assert abs(tr.alpha / person.alpha - 1.0) < 0.03  # the nominal α sets the heel gain
    # Cruising steps (not a leg's first or last): eq. (10) is an approximation with a 4-10 % error
    leg = tr.step_leg
    first_or_last = np.zeros_like(walking)
    for i in np.unique(leg):
        idx = np.flatnonzero(walking & (leg == i))
        first_or_last[[idx[0], idx[-1]]] = True
    cruise = walking & ~first_or_last
    rel = residual[cruise] / tr.step_lengths_m[cruise]
    assert 0.03 < rel.std() < 0.12
    assert 13.0 < np.median(peaks[walking]) < 22.0


def test_alpha_times_the_peaks_gives_the_distance_within_two_percent(round_trip, person):
    tr = round_trip.truth
    walking = ~tr.step_is_turn
    for i in (0, 1):
        sel = walking & (tr.step_leg == i)
        estimate = person.alpha * tr.step_peak_acc[sel].sum()
        assert abs(estimate / (60 * G) - 1.0) < 0.02


def test_noisy_peaks_stay_within_the_noise(corridor, person):
    noise = 0.15
    w = simulate_walk(corridor, person, route=[(1, 20)], cell_length_m=G, seed=4, acc_noise=noise)
    norm = np.linalg.norm(w.acc_body, axis=1)
    k, mids = _strike_windows(w)
    window_max = np.array([norm[mids[j] : mids[j + 1]].max() for j in range(k.size)])
    assert np.max(np.abs(window_max - w.truth.step_peak_acc)) < 5 * noise


def test_magnetometer_is_rotated_field_plus_hard_iron_plus_noise(corridor, person):
    noise = 0.005
    w = simulate_walk(corridor, person, route=[(1, 60), (60, 1)], cell_length_m=G, seed=5, mag_noise_au=noise)
    tr = w.truth
    attitude = Rotation.from_quat(tr.attitude_quat_xyzw)
    residual = w.mag_body - attitude.apply(corridor.field_nav(tr.position_m)) - person.hard_iron_body
    np.testing.assert_allclose(residual.std(axis=0), noise, rtol=0.05)
    assert np.all(np.abs(residual.mean(axis=0)) < 4 * noise / np.sqrt(w.n_samples))
    # Attitude = sway · yaw · R_mount: while walking right it stays within the sway of R_mount, and after
    # the turn within the sway of C(b_z, π) · R_mount (eq. (17)).
    heading = tr.heading_rad
    k_mid1, k_mid2 = np.searchsorted(tr.position_m[: w.n_samples // 2], 45.0), None
    k_mid2 = w.n_samples // 2 + int(np.argmin(np.abs(tr.position_m[w.n_samples // 2 :] - 45.0)))
    flip = Rotation.from_rotvec(np.pi * person.b_z_body)
    mount = Rotation.from_matrix(person.R_mount)
    bound = np.radians(1.5 * person.sway_deg + 6.0)
    assert (attitude[k_mid1] * mount.inv()).magnitude() < bound
    assert (attitude[k_mid2] * (flip * mount).inv()).magnitude() < bound
    assert abs(abs(heading[k_mid2] - heading[k_mid1]) - np.pi) < np.radians(8.0)


def test_standing_accelerometer_is_gravity_along_b_z(round_trip, person):
    acc = round_trip.acc_body[: int(1.0 * round_trip.sample_rate_hz)]
    np.testing.assert_allclose(acc, GRAVITY * person.b_z_body[None, :] * np.ones_like(acc), atol=1e-9)


def test_gyroscope_is_the_rate_of_the_attitude(corridor, person):
    noise = 0.01
    w = simulate_walk(corridor, person, route=[(1, 20), (20, 1)], cell_length_m=G, seed=6, gyr_noise=noise)
    attitude = Rotation.from_quat(w.truth.attitude_quat_xyzw)
    dt = 1.0 / w.sample_rate_hz
    rate = -(attitude[1:] * attitude[:-1].inv()).as_rotvec() / dt  # Ċ = −[ω×] C
    mean_gyro = 0.5 * (w.gyr_body[1:] + w.gyr_body[:-1])
    rms = np.sqrt(np.mean((rate - mean_gyro) ** 2))
    # Averaging two noisy samples leaves noise/√2, plus a discretisation error well below it.
    assert abs(rms / (noise / np.sqrt(2)) - 1.0) < 0.15


def test_turning_around_turns_the_heading_by_pi_in_the_gyro(round_trip, person):
    tr = round_trip.truth
    turn = tr.step_is_turn
    assert 3 <= turn.sum() <= 5
    k = np.round(tr.step_times_s[turn] * round_trip.sample_rate_hz).astype(int)
    rate = round_trip.sample_rate_hz
    a, b = k[0] - int(2.5 * rate), k[-1] + int(1.0 * rate)
    turned = np.sum(round_trip.gyr_body[a:b] @ person.b_z_body) / rate
    assert abs(abs(turned) - np.pi) < np.radians(10.0)
    # The turn happens in place, over 1–2 s.
    assert np.ptp(tr.position_m[k[0] : k[-1]]) == 0.0
    assert 0.6 <= tr.step_times_s[turn][-1] - tr.step_times_s[turn][0] <= 2.0


def test_bad_walk_options_are_refused(corridor, person):
    with pytest.raises(ValueError, match="outside"):
        simulate_walk(corridor, person, route=[(1, 61)], cell_length_m=G, seed=1)
    import dataclasses

    with pytest.raises(ValueError, match="too close to gravity"):
        simulate_walk(
            corridor, dataclasses.replace(person, alpha=0.08), route=[(1, 5)], cell_length_m=G, seed=1
        )


# ----------------------------------------------------------------------------------------------- CLI


@pytest.fixture
def magloc(monkeypatch):
    """magloc_cli.main with only the simulate subcommand registered (other packages may be in progress)."""
    import magloc_cli
    import sessions.cli

    monkeypatch.setattr(magloc_cli, "_PACKAGES", ("sessions",))
    monkeypatch.setattr(sessions.cli, "_MODULES", ("simulate_cli",))
    return magloc_cli.main


def test_cli_survey_and_walk_round_trip(tmp_path, magloc, capsys):
    s, w = tmp_path / "s.h5", tmp_path / "w.h5"
    assert magloc(["simulate", "survey", "--out", str(s), "--cells", "20", "--seed", "3"]) == 0
    assert "20 cells of 1.495 m" in capsys.readouterr().out
    survey = load_survey(s)
    assert survey.n_cells == 20 and "simulator" in survey.metadata
    argv = [
        "simulate",
        "walk",
        "--survey",
        str(s),
        "--out",
        str(w),
        "--route",
        "1-20,20-1",
        "--alpha",
        "0.04",
        "--hard-iron",
        "0.1,0.2,-0.3",
        "--person",
        "Q",
        "--seed",
        "4",
    ]
    assert magloc(argv) == 0
    line = capsys.readouterr().out
    assert "person Q alpha 0.0400" in line and "59.80 m" in line
    walk = load_walk(w)
    assert walk.truth is not None and walk.truth.alpha == pytest.approx(0.04, rel=0.03)  # measured
    np.testing.assert_array_equal(walk.truth.hard_iron_body, [0.1, 0.2, -0.3])
    assert walk.labels["route"] == "1-20,20-1"
    np.testing.assert_allclose(walk.truth.position_m.max(), 20 * 1.495)
    field = corridor_from_survey(survey)
    attitude = Rotation.from_quat(walk.truth.attitude_quat_xyzw)
    residual = walk.mag_body - attitude.apply(field.field_nav(walk.truth.position_m)) - [0.1, 0.2, -0.3]
    assert np.all(residual.std(axis=0) < 0.006)


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--route", "1-21"], "cell 21 is outside"),
        (["--route", "1-10,12-1"], "must connect"),
        (["--route", "one-ten"], "not FROM-TO"),
        (["--alpha", "0.09"], "too close to gravity"),
        (["--paper-person", "Z"], "--paper-person"),
    ],
)
def test_cli_bad_walk_options_give_one_line(tmp_path, magloc, capsys, extra, expected):
    s = tmp_path / "s.h5"
    assert magloc(["simulate", "survey", "--out", str(s), "--cells", "20"]) == 0
    capsys.readouterr()
    code = magloc(["simulate", "walk", "--survey", str(s), "--out", str(tmp_path / "w.h5"), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("magloc simulate: error: ") and err.count("\n") == 1 and expected in err
    assert not (tmp_path / "w.h5").exists()


@pytest.mark.parametrize("text", ["0.1,0.2", "a,b,c", "0.1,0.2,0.3,0.4"])
def test_cli_hard_iron_not_three_numbers_is_a_usage_error(tmp_path, magloc, capsys, text):
    s = tmp_path / "s.h5"
    assert magloc(["simulate", "survey", "--out", str(s), "--cells", "20"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        magloc(["simulate", "walk", "--survey", str(s), "--out", str(tmp_path / "w.h5"), "--hard-iron", text])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1
    assert err.startswith(
        f"magloc simulate walk: error: argument --hard-iron: expected three numbers X,Y,Z, got {text!r} "
    )
    assert not (tmp_path / "w.h5").exists()


def test_cli_negative_vectors_follow_their_option(tmp_path, magloc, capsys):
    """``--hard-iron -0.3,0.7,-0.2`` as two words (argparse alone takes '-0.3,...' for an option)."""
    s, w = tmp_path / "s.h5", tmp_path / "w.h5"
    assert magloc(["simulate", "survey", "--out", str(s), "--cells", "20"]) == 0
    argv = ["simulate", "walk", "--survey", str(s), "--out", str(w), "--route", "1-5"]
    assert magloc([*argv, "--hard-iron", "-0.3,0.7,-0.2"]) == 0
    assert "h [-0.300, 0.700, -0.200] a.u." in capsys.readouterr().out
    truth = load_walk(w).truth
    assert truth is not None
    np.testing.assert_array_equal(truth.hard_iron_body, [-0.3, 0.7, -0.2])
    assert magloc([*argv, "--overwrite", "--hard-iron=-.1,-2e-1,-0.3"]) == 0
    truth = load_walk(w).truth
    assert truth is not None
    np.testing.assert_array_equal(truth.hard_iron_body, [-0.1, -0.2, -0.3])


def test_cli_refuses_a_survey_that_was_not_simulated(tmp_path, magloc, capsys):
    from sessions import save_survey

    real = tmp_path / "real.h5"
    save_survey(
        Survey(
            corridor="hall",
            cell_length_m=1.0,
            signature_nav=np.ones((4, 3)),
            std_nav=np.zeros((4, 3)),
            count=np.ones(4),
        ),
        real,
    )
    code = magloc(["simulate", "walk", "--survey", str(real), "--out", str(tmp_path / "w.h5")])
    err = capsys.readouterr().err
    assert code == 2 and "not made by the simulator" in err and err.count("\n") == 1


def test_cli_bad_survey_options_give_one_line(tmp_path, magloc, capsys):
    code = magloc(["simulate", "survey", "--out", str(tmp_path / "s.h5"), "--cells", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--cells must be at least 1" in err and err.count("\n") == 1


# ---------------------------------------------------------------------------------------------- bench


def bench_walk_speed() -> None:
    """Print how long a one-hour walk at 100 Hz takes to simulate (target: well under 10 s)."""
    corridor = make_corridor(N_CELLS * G, seed=1)
    person = random_person(1)
    route = [(1, 60), (60, 1)] * 22
    t0 = time.perf_counter()
    walk = simulate_walk(corridor, person, route=route, cell_length_m=G, seed=1)
    elapsed = time.perf_counter() - t0
    print(
        f"simulate_walk: {walk.duration_s / 60:.1f} min of walk at {walk.sample_rate_hz:.0f} Hz "
        f"({walk.n_samples} samples, {len(route)} legs) in {elapsed:.2f} s"
    )
    t0 = time.perf_counter()
    simulate_survey(corridor, n_cells=N_CELLS, cell_length_m=G, seed=1)
    print(f"simulate_survey: {N_CELLS} cells x 1000 samples in {time.perf_counter() - t0:.3f} s")
    for cells in (1000, 2000, 20000):
        long_corridor = make_corridor(cells * G, seed=1)
        t0 = time.perf_counter()
        simulate_survey(long_corridor, n_cells=cells, cell_length_m=G, seed=1)
        print(f"simulate_survey: {cells} cells x 1000 samples in {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    bench_walk_speed()
    sys.exit(0)
