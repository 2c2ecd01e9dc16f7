"""The segment search: f of eq. (3) over cells × α × direction, the gate (7), g (8), (14) and (21).

Segments are cut from the simulated corridor's own field (rotated by a known C, offset by h, plus a
little noise) and resampled for every α of the grid as the walker's step model would: with α̂ the true
α times a factor, every distance is misjudged by that factor.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import G
from scipy.spatial.transform import Rotation

from localizer.kabsch import kabsch
from localizer.search import (
    Signature,
    confidence,
    levelling_rotation,
    prepare_signature,
    search,
)
from localizer.settings import LocalizerSettings

PAPER = LocalizerSettings.paper()
GRID = np.array(PAPER.alpha_grid())
ALPHA_INDEX = 5
ALPHA_TRUE = float(GRID[ALPHA_INDEX])  # 0.040, on the grid
NOISE = 0.002  # a.u. per axis on the walk's samples
E_Z = np.array([0.0, 0.0, 1.0])


def _attitude(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random C (nav → body) and h (a.u.)."""
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=rng).as_matrix(), rng.normal(0.0, 0.3, 3)


def _segment(
    world,
    start_cell: int,
    n_points: int,
    direction: str,
    C: np.ndarray,
    h: np.ndarray,
    seed: int,
    noise: float = NOISE,
) -> list[np.ndarray]:
    """y_seg for every α of GRID: a walk starting at the centre of ``start_cell`` and covering
    (n_points − 1)·G in ``direction``; with α the distance walked is judged α / α_true of the truth."""
    rng = np.random.default_rng(seed)
    sign = 1.0 if direction == "right" else -1.0
    x0 = (start_cell - 0.5) * G
    length = (n_points - 1) * G
    out = []
    for alpha in GRID:
        n = int(np.floor(length * alpha / ALPHA_TRUE / G + 1e-9)) + 1
        x = x0 + sign * np.arange(n) * G * ALPHA_TRUE / alpha
        z = world.corridor.field_nav(np.clip(x, 0.0, world.corridor.length_m))
        out.append(z @ C.T + h + rng.normal(0.0, noise, (n, 3)))
    return out


def _signature(world, subcell: int = 1) -> Signature:
    return prepare_signature(world.survey.signature_nav, G, subcell)


@pytest.mark.parametrize("direction", ["right", "left"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_cut_from_the_signature_is_found(world, direction: str, seed: int) -> None:
    C, h = _attitude(seed)
    start = 6 if direction == "right" else 25
    ys = _segment(world, start, 10, direction, C, h, seed)
    m = search(_signature(world), ys, GRID, C @ E_Z, PAPER)
    assert m is not None
    assert m.direction == direction
    assert m.alpha == pytest.approx(ALPHA_TRUE)
    assert m.n_points == 10
    left_cell = start if direction == "right" else start - 9
    assert m.first_index == left_cell - 1
    assert m.start_m == pytest.approx((start - 0.5) * G)
    assert m.end_m == pytest.approx((start - 0.5 + (9 if direction == "right" else -9)) * G)
    assert m.g < PAPER.gamma4
    # the fit: C and h within the noise (10 points: ~σ/(spread √N) rad, ~σ·|z|/spread a.u.)
    assert Rotation.from_matrix(m.C @ C.T).magnitude() < 0.1
    assert np.linalg.norm(m.h - h) < 0.05
    # the match's points are the segment's (walking order) and the signature under them
    np.testing.assert_allclose(m.y_body, ys[ALPHA_INDEX])
    z_walk = world.survey.signature_nav[left_cell - 1 : left_cell + 9]
    np.testing.assert_allclose(m.z_nav, z_walk if direction == "right" else z_walk[::-1])


def _brute_costs(sig: Signature, y_walk: np.ndarray, direction: str, bz: np.ndarray, gamma1: float):
    """f̄(m) of eq. (7) for one α and direction by Lemma 1 on each window (SVD), ∞ where gated."""
    y = y_walk if direction == "right" else y_walk[::-1]
    n = len(y)
    f = np.full(sig.z_nav.shape[0], np.inf)
    for first in range(sig.z_nav.shape[0] - (n - 1) * sig.subcell):
        z = sig.z_nav[first + np.arange(n) * sig.subcell]
        if not np.all(np.isfinite(z)):
            continue
        C, _, cost = kabsch(y, z)
        if bz @ C @ E_Z > gamma1:
            f[first] = cost
    return f


@pytest.mark.parametrize("exclusion_m", [3.0, 6.0])
@pytest.mark.parametrize("gamma1", [-1.0, 0.8], ids=["gate open", "gate (7)"])
def test_f1_and_f2_match_a_brute_force_search(world, exclusion_m: float, gamma1: float) -> None:
    """f̄₁ is the least gated cost; f̄₂ the least one more than exclusion_m from it (same α and
    direction), and g = a₁ e^{b₁ f̄₁} + a₂ e^{b₂ f̄₁/f̄₂}."""
    C, h = _attitude(3)
    s = LocalizerSettings.paper(exclusion_m=exclusion_m, gamma1=gamma1)
    ys = _segment(world, 8, 9, "right", C, h, 3)
    bz = C @ E_Z
    sig = _signature(world)
    m = search(sig, ys, GRID, bz, s)
    assert m is not None
    f = _brute_costs(sig, ys[ALPHA_INDEX], "right", bz, s.gamma1)
    best = int(np.argmin(f))
    assert best == m.first_index == 7
    assert m.f1 == pytest.approx(f[best], rel=1e-4, abs=1e-9)
    excl = int(np.ceil(exclusion_m / G))
    far = np.abs(np.arange(f.size) - best) > excl
    second = int(np.argmin(np.where(far, f, np.inf)))
    if np.isfinite(f[second]):
        assert abs(second - best) * G >= exclusion_m
        assert m.f2 == pytest.approx(f[second], rel=1e-4)
    else:
        assert m.f2 == np.inf  # every far candidate gated out
    assert m.g == pytest.approx(float(confidence(m.f1, m.f2, s)))
    ratio = m.f1 / m.f2 if np.isfinite(m.f2) else 0.0
    assert m.g == pytest.approx(0.5 * np.exp(m.f1) + 0.5 * np.exp(ratio))


def test_confidence_formula() -> None:
    s = LocalizerSettings(a1=0.3, a2=0.7, b1=2.0, b2=0.5)
    assert float(confidence(0.01, 0.04, s)) == pytest.approx(0.3 * np.exp(0.02) + 0.7 * np.exp(0.125))
    # No competitor at all (f̄₂ = ∞): the ratio is 0, the most confident value for this f̄₁.
    assert float(confidence(0.01, np.inf, s)) == pytest.approx(0.3 * np.exp(0.02) + 0.7)
    np.testing.assert_allclose(confidence(np.array([0.0, 0.01]), np.array([0.02, 0.02]), s).shape, (2,))


def test_gate_rejects_an_upside_down_attitude(world) -> None:
    """The segment's true C turns nav up into −b_z: eq. (7) must refuse it (b_zᵀ C e_z = −1 < γ1);
    whatever is returned instead passes the gate and fits far worse."""
    C, h = _attitude(4)
    ys = _segment(world, 6, 10, "right", C, h, 4)
    sig = _signature(world)
    upright = search(sig, ys, GRID, C @ E_Z, PAPER)
    flipped_bz = -(C @ E_Z)
    m = search(sig, ys, GRID, flipped_bz, PAPER)
    assert upright is not None
    if m is not None:
        assert flipped_bz @ m.C @ E_Z > PAPER.gamma1
        assert m.f1 > 10 * upright.f1
    # with the gate opened (γ1 = −1) the true placement comes back
    opened = search(sig, ys, GRID, flipped_bz, LocalizerSettings.paper(gamma1=-1.0))
    assert opened is not None and opened.first_index == upright.first_index == 5


def test_one_direction_only(world) -> None:
    """Eq. (21): with the direction given, the search keeps to it."""
    C, h = _attitude(5)
    ys = _segment(world, 6, 10, "right", C, h, 5)
    sig = _signature(world)
    m = search(sig, ys, GRID, C @ E_Z, PAPER, directions=("left",))
    assert m is None or m.direction == "left"
    right = search(sig, ys, GRID, C @ E_Z, PAPER, directions=("right",))
    assert right is not None and right.first_index == 5 and (m is None or m.f1 > right.f1)


def _twin_signature(world) -> tuple[np.ndarray, int, int]:
    """The survey with cells 17–26 a copy of cells 2–11: a segment there matches twice."""
    z = world.survey.signature_nav.copy()
    z[16:26] = z[1:11]
    return z, 2, 17


def test_prior_pulls_an_ambiguous_match(world) -> None:
    z, first_copy, second_copy = _twin_signature(world)
    C, h = _attitude(6)
    rng = np.random.default_rng(6)
    y = z[first_copy - 1 : first_copy + 9] @ C.T + h + rng.normal(0.0, NOISE, (10, 3))
    sig = prepare_signature(z, G, 1)
    x = sig.position_m(np.arange(sig.z_nav.shape[0]))
    found = {}
    for cell in (first_copy, second_copy):
        mu = (cell - 0.5) * G  # the walking start (left end, walking right)
        prior = ((x - mu) / 2.0) ** 2
        m = search(sig, [y], np.array([ALPHA_TRUE]), C @ E_Z, PAPER, prior=prior)
        assert m is not None
        found[cell] = m.first_index + 1
    assert found == {first_copy: first_copy, second_copy: second_copy}


def test_prior_on_a_leftward_walk_refers_to_its_start(world) -> None:
    """Walking left, the walk starts at the window's right end: a prior there selects the copy."""
    z, first_copy, second_copy = _twin_signature(world)
    C, h = _attitude(7)
    rng = np.random.default_rng(7)
    y_walk = (z[first_copy - 1 : first_copy + 9] @ C.T + h)[::-1] + rng.normal(0.0, NOISE, (10, 3))
    sig = prepare_signature(z, G, 1)
    x = sig.position_m(np.arange(sig.z_nav.shape[0]))
    for cell in (first_copy, second_copy):
        mu = (cell + 9 - 0.5) * G  # the rightmost point: where a leftward walk starts
        m = search(sig, [y_walk], np.array([ALPHA_TRUE]), C @ E_Z, PAPER, prior=((x - mu) / 2.0) ** 2)
        assert m is not None and m.direction == "left"
        assert m.first_index + 1 == cell
        assert m.start_m == pytest.approx(mu)


@pytest.mark.parametrize("subcell", [1, 4])
def test_missing_cell_is_never_matched_over(world, subcell: int) -> None:
    """A NaN cell inside the true window: the segment goes elsewhere (or nowhere), never over it."""
    C, h = _attitude(8)
    ys = _segment(world, 6, 10, "right", C, h, 8)
    z = world.survey.signature_nav.copy()
    missing = 10  # 1-based; the true window is cells 6–15
    z[missing - 1] = np.nan
    sig = prepare_signature(z, G, subcell)
    bad = ~np.all(np.isfinite(sig.z_nav), axis=1)
    assert bad.any()
    for m in (
        search(sig, ys, GRID, C @ E_Z, PAPER),
        search(sig, ys, GRID, C @ E_Z, PAPER, directions=("left",)),
    ):
        if m is None:
            continue
        window = m.first_index + np.arange(m.n_points) * sig.subcell
        assert not bad[window].any()
        assert np.all(np.isfinite(m.z_nav)) and np.isfinite(m.f1)


def test_subcell_finds_an_off_centre_start(world) -> None:
    """subcell = 4: a segment taken from the interpolated signature a quarter cell past the centre of
    cell 6 is placed there, at 5.75 G."""
    C, h = _attitude(9)
    rng = np.random.default_rng(9)
    sig = _signature(world, subcell=4)
    k0 = sig.lead + 4 * 5 + 1
    y = sig.z_nav[k0 + 4 * np.arange(10)] @ C.T + h + rng.normal(0.0, NOISE, (10, 3))
    m = search(sig, [y], np.array([ALPHA_TRUE]), C @ E_Z, LocalizerSettings.paper(subcell=4))
    assert m is not None and m.direction == "right"
    assert m.first_index == k0
    assert m.start_m == pytest.approx(5.75 * G)


def test_yaw_fit_in_a_levelled_frame(world) -> None:
    """fit = 'yaw': body vectors levelled by R (R b_z = e_z) differ from nav by a yaw only."""
    psi = 1.1
    c, s_ = np.cos(psi), np.sin(psi)
    C_yaw = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    h = np.array([0.1, -0.2, 0.05])
    ys = _segment(world, 12, 10, "left", C_yaw, h, 10)
    m = search(_signature(world), ys, GRID, E_Z, LocalizerSettings.paper(fit="yaw"))
    assert m is not None and m.direction == "left"
    assert m.first_index == 12 - 9 - 1 and m.alpha == pytest.approx(ALPHA_TRUE)
    np.testing.assert_allclose(m.C[2], [0.0, 0.0, 1.0], atol=1e-12)
    assert abs(np.arctan2(m.C[1, 0], m.C[0, 0]) - psi) < 0.05


def test_too_short_or_too_long_segments_give_none(world) -> None:
    C, h = _attitude(11)
    sig = _signature(world)
    one_point = [np.zeros((1, 3))]
    assert search(sig, one_point, np.array([ALPHA_TRUE]), C @ E_Z, PAPER) is None
    longer = [np.random.default_rng(0).normal(size=(31, 3))]
    assert search(sig, longer, np.array([ALPHA_TRUE]), C @ E_Z, PAPER) is None


def test_levelling_rotation_maps_bz_to_up() -> None:
    rng = np.random.default_rng(12)
    for bz in [*rng.normal(size=(20, 3)), E_Z, -E_Z]:
        R = levelling_rotation(bz)
        np.testing.assert_allclose(R @ (bz / np.linalg.norm(bz)), E_Z, atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
