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
    m = search(_signature(world), ys, GRID, C @ E_Z, PAPER.matching)
    assert m is not None
    assert m.direction == direction
    assert m.alpha == pytest.approx(ALPHA_TRUE)
    assert m.n_points == 10
    left_cell = start if direction == "right" else start - 9
    assert m.first_index == left_cell - 1
    assert m.start_m == pytest.approx((start - 0.5) * G)
    assert m.end_m == pytest.approx((start - 0.5 + (9 if direction == "right" else -9)) * G)
    assert m.g < PAPER.matching.gamma4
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
    m = search(sig, ys, GRID, bz, s.matching)
    assert m is not None
    f = _brute_costs(sig, ys[ALPHA_INDEX], "right", bz, s.matching.gamma1)
    best = int(np.argmin(f))
    assert best == m.first_index == 7
    assert m.f1 == pytest.approx(f[best], rel=1e-4, abs=1e-9)
    # the documented rule: f̄₂ is the least cost at a start more than exclusion_m (metres) from the best
    far = np.abs(np.arange(f.size) - best) * G > exclusion_m + 1e-9
    second = int(np.argmin(np.where(far, f, np.inf)))
    if np.isfinite(f[second]):
        assert abs(second - best) * G > exclusion_m
        assert m.f2 == pytest.approx(f[second], rel=1e-4)
    else:
        assert m.f2 == np.inf  # every far candidate gated out
    assert m.g == pytest.approx(float(confidence(m.f1, m.f2, s.matching)))
    ratio = m.f1 / m.f2 if np.isfinite(m.f2) else 0.0
    assert m.g == pytest.approx(0.5 * np.exp(m.f1) + 0.5 * np.exp(ratio))


def test_confidence_formula() -> None:
    s = LocalizerSettings.paper(a1=0.3, a2=0.7, b1=2.0, b2=0.5)
    assert float(confidence(0.01, 0.04, s.matching)) == pytest.approx(
        0.3 * np.exp(0.02) + 0.7 * np.exp(0.125)
    )
    # No competitor at all (f̄₂ = ∞): the ratio is 0, the most confident value for this f̄₁.
    assert float(confidence(0.01, np.inf, s.matching)) == pytest.approx(0.3 * np.exp(0.02) + 0.7)
    np.testing.assert_allclose(
        confidence(np.array([0.0, 0.01]), np.array([0.02, 0.02]), s.matching).shape, (2,)
    )


def test_gate_rejects_an_upside_down_attitude(world) -> None:
    """The segment's true C turns nav up into −b_z: eq. (7) must refuse it (b_zᵀ C e_z = −1 < γ1);
    whatever is returned instead passes the gate and fits far worse."""
    C, h = _attitude(4)
    ys = _segment(world, 6, 10, "right", C, h, 4)
    sig = _signature(world)
    upright = search(sig, ys, GRID, C @ E_Z, PAPER.matching)
    flipped_bz = -(C @ E_Z)
    m = search(sig, ys, GRID, flipped_bz, PAPER.matching)
    assert upright is not None
    if m is not None:
        assert flipped_bz @ m.C @ E_Z > PAPER.matching.gamma1
        assert m.f1 > 10 * upright.f1
    # with the gate opened (γ1 = −1) the true placement comes back
    opened = search(sig, ys, GRID, flipped_bz, LocalizerSettings.paper(gamma1=-1.0).matching)
    assert opened is not None and opened.first_index == upright.first_index == 5


def test_one_direction_only(world) -> None:
    """Eq. (21): with the direction given, the search keeps to it."""
    C, h = _attitude(5)
    ys = _segment(world, 6, 10, "right", C, h, 5)
    sig = _signature(world)
    m = search(sig, ys, GRID, C @ E_Z, PAPER.matching, directions=("left",))
    assert m is None or m.direction == "left"
    right = search(sig, ys, GRID, C @ E_Z, PAPER.matching, directions=("right",))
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
        m = search(sig, [y], np.array([ALPHA_TRUE]), C @ E_Z, PAPER.matching, prior=prior)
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
        m = search(
            sig, [y_walk], np.array([ALPHA_TRUE]), C @ E_Z, PAPER.matching, prior=((x - mu) / 2.0) ** 2
        )
        assert m is not None and m.direction == "left"
        assert m.first_index + 1 == cell
        assert m.start_m == pytest.approx(mu)


@pytest.mark.parametrize("direction", ["right", "left"])
def test_prior_on_the_end_selects_the_copy_ending_there(world, direction: str) -> None:
    """``prior_at='end'``: the prior is on where the walk ends — the window's right end walking right,
    its left end walking left — and picks the copy whose end is there."""
    z, first_copy, second_copy = _twin_signature(world)
    C, h = _attitude(8)
    rng = np.random.default_rng(8)
    y = z[first_copy - 1 : first_copy + 9] @ C.T + h
    y_walk = (y if direction == "right" else y[::-1]) + rng.normal(0.0, NOISE, (10, 3))
    sig = prepare_signature(z, G, 1)
    x = sig.position_m(np.arange(sig.z_nav.shape[0]))
    for cell in (first_copy, second_copy):
        end_cell = cell + 9 if direction == "right" else cell
        mu = (end_cell - 0.5) * G
        prior = ((x - mu) / 2.0) ** 2
        m = search(sig, [y_walk], np.array([ALPHA_TRUE]), C @ E_Z, PAPER.matching, (direction,), prior, "end")
        assert m is not None and m.direction == direction
        assert m.first_index + 1 == cell
        assert m.end_m == pytest.approx(mu)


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
        search(sig, ys, GRID, C @ E_Z, PAPER.matching),
        search(sig, ys, GRID, C @ E_Z, PAPER.matching, directions=("left",)),
    ):
        if m is None:
            continue
        window = m.first_index + np.arange(m.n_points) * sig.subcell
        assert not bad[window].any()
        assert np.all(np.isfinite(m.z_nav)) and np.isfinite(m.f1)


@pytest.mark.parametrize("subcell", [1, 4])
def test_masked_missing_cell_is_matched_on_the_surveyed_points(world, subcell: int) -> None:
    """missing_cells='mask': the same segment is found at its true window, fitted on the 9 surveyed
    points (its C and h those of the truth), the missing one NaN in z_nav."""
    C, h = _attitude(8)
    ys = _segment(world, 6, 10, "right", C, h, 8)
    z = world.survey.signature_nav.copy()
    z[10 - 1] = np.nan
    sig = prepare_signature(z, G, subcell)
    masked = PAPER.replace(missing_cells="mask", subcell=subcell)
    m = search(sig, ys, GRID, C @ E_Z, masked.matching)
    assert m is not None and m.direction == "right"
    assert m.start_m == pytest.approx((6 - 0.5) * G) and m.alpha == pytest.approx(ALPHA_TRUE)
    assert np.isfinite(m.f1) and m.f1 < 1e-4
    np.testing.assert_allclose(m.C, C, atol=0.02)
    np.testing.assert_allclose(m.h, h, atol=0.02)
    assert np.isnan(m.z_nav).any() and np.isfinite(m.z_nav).sum() == 3 * (m.n_points - 1)


def test_subcell_finds_an_off_centre_start(world) -> None:
    """subcell = 4: a segment taken from the interpolated signature a quarter cell past the centre of
    cell 6 is placed there, at 5.75 G."""
    C, h = _attitude(9)
    rng = np.random.default_rng(9)
    sig = _signature(world, subcell=4)
    k0 = sig.lead + 4 * 5 + 1
    y = sig.z_nav[k0 + 4 * np.arange(10)] @ C.T + h + rng.normal(0.0, NOISE, (10, 3))
    m = search(sig, [y], np.array([ALPHA_TRUE]), C @ E_Z, LocalizerSettings.paper(subcell=4).matching)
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
    m = search(_signature(world), ys, GRID, E_Z, LocalizerSettings.paper(fit="yaw").matching)
    assert m is not None and m.direction == "left"
    assert m.first_index == 12 - 9 - 1 and m.alpha == pytest.approx(ALPHA_TRUE)
    np.testing.assert_allclose(m.C[2], [0.0, 0.0, 1.0], atol=1e-12)
    assert abs(np.arctan2(m.C[1, 0], m.C[0, 0]) - psi) < 0.05


def test_too_short_or_too_long_segments_give_none(world) -> None:
    C, h = _attitude(11)
    sig = _signature(world)
    one_point = [np.zeros((1, 3))]
    assert search(sig, one_point, np.array([ALPHA_TRUE]), C @ E_Z, PAPER.matching) is None
    longer = [np.random.default_rng(0).normal(size=(31, 3))]
    assert search(sig, longer, np.array([ALPHA_TRUE]), C @ E_Z, PAPER.matching) is None


def test_levelling_rotation_maps_bz_to_up() -> None:
    rng = np.random.default_rng(12)
    for bz in [*rng.normal(size=(20, 3)), E_Z, -E_Z]:
        R = levelling_rotation(bz)
        np.testing.assert_allclose(R @ (bz / np.linalg.norm(bz)), E_Z, atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------------------
# The search before its speed-up, kept verbatim as the oracle: every result of the fast search must match it.
# ---------------------------------------------------------------------------------------------------------


def _ref_singular_trace(S: np.ndarray) -> np.ndarray:
    S = np.asarray(S, dtype=np.float64)
    c = np.ascontiguousarray(np.moveaxis(S.reshape(S.shape[:-2] + (9,)), -1, 0))
    s00, s01, s02, s10, s11, s12, s20, s21, s22 = c
    a00 = s00 * s00 + s10 * s10 + s20 * s20
    a11 = s01 * s01 + s11 * s11 + s21 * s21
    a22 = s02 * s02 + s12 * s12 + s22 * s22
    a01 = s00 * s01 + s10 * s11 + s20 * s21
    a02 = s00 * s02 + s10 * s12 + s20 * s22
    a12 = s01 * s02 + s11 * s12 + s21 * s22
    trace = a00 + a11 + a22
    q = trace / 3.0
    a00 -= q
    a11 -= q
    a22 -= q
    off = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * off) / 6.0
    p = np.sqrt(p2)
    det_b = a00 * a11 * a22 + 2.0 * a01 * a02 * a12 - a00 * a12 * a12 - a11 * a02 * a02 - a22 * a01 * a01
    with np.errstate(invalid="ignore", divide="ignore"):
        r = det_b / (2.0 * p * p2)
    r = np.clip(np.nan_to_num(r, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
    mu1 = q + 2.0 * p * np.cos(np.arccos(r) / 3.0)
    sig1 = np.sqrt(np.maximum(mu1, 0.0))
    det_s = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = np.where(sig1 > 0, trace - mu1 + 2.0 * det_s / sig1, 0.0)
    return sig1 + np.sqrt(np.maximum(rest, 0.0))


def _ref_yaw_fit_cost(e_a: np.ndarray, e_b: np.ndarray, S: np.ndarray) -> np.ndarray:
    c = S[..., 0, 0] + S[..., 1, 1]
    s = S[..., 1, 0] - S[..., 0, 1]
    return np.maximum(e_a + e_b - 2.0 * (np.hypot(c, s) + S[..., 2, 2]), 0.0)


def _ref_pad_rows(y_by_alpha, directions):
    n_max = max(len(y) for y in y_by_alpha)
    rows = [(a, d) for d in directions for a in range(len(y_by_alpha))]
    Y = np.zeros((len(rows), n_max, 3))
    w = np.zeros((len(rows), n_max))
    for r, (a, d) in enumerate(rows):
        y = y_by_alpha[a]
        n = len(y)
        Y[r, :n] = y if d == "right" else y[::-1]
        w[r, :n] = 1.0 / n
    return Y, w, rows


def _ref_costs(sig, Y, w, n_points, fit):
    R, n_max, _ = Y.shape
    u = sig.subcell
    L = sig.z_nav.shape[0]
    P = L
    wv = w[..., None]
    y_bar = (wv * Y).sum(axis=1)
    Yt = (Y - y_bar[:, None, :]) * (w > 0)[..., None]
    Ywr = Yt * wv
    e_y = (Ywr * Yt).sum(axis=(1, 2))
    Yw = Ywr.transpose(0, 2, 1).reshape(R * 3, n_max)
    z_pad = np.vstack([np.nan_to_num(sig.z_nav), np.zeros(((n_max - 1) * u + 1, 3))])
    zsq_pad = (z_pad * z_pad).sum(axis=1)
    f = np.empty((R, P))
    offsets = np.arange(n_max) * u
    for p0 in range(0, P, 4096):
        p = np.arange(p0, min(P, p0 + 4096))
        idx = p[None, :] + offsets[:, None]
        Zf = z_pad[idx].reshape(n_max, -1)
        S = (Yw @ Zf).reshape(R, 3, len(p), 3).transpose(0, 2, 1, 3)
        z_bar = (w @ Zf).reshape(R, len(p), 3)
        e_z = w @ zsq_pad[idx] - (z_bar * z_bar).sum(axis=2)
        if fit == "full":
            cost = np.maximum(e_y[:, None] + e_z - 2.0 * _ref_singular_trace(S), 0.0)
        else:
            cost = _ref_yaw_fit_cost(e_y[:, None], e_z, S)
        f[:, p0 : p0 + len(p)] = cost
    span = (n_points - 1) * u + 1
    f[np.arange(P)[None, :] > (L - span)[:, None]] = np.inf
    missing = ~np.all(np.isfinite(sig.z_nav), axis=1)
    for r in range(R):  # a window is out if one of its own n_points[r] points is on a missing cell
        for p in range(P):
            idx = p + np.arange(n_points[r]) * u
            if np.any(missing[idx[idx < L]]):
                f[r, p] = np.inf
    f[np.isnan(f)] = np.inf
    return f, Ywr


def _ref_fit_one(sig, y_corridor, first, fit):
    n = len(y_corridor)
    z = sig.z_nav[first + np.arange(n) * sig.subcell]
    y_bar = y_corridor.mean(axis=0)
    z_bar = z.mean(axis=0)
    S = (y_corridor - y_bar).T @ (z - z_bar) / n
    if fit == "full":
        U, _, Vt = np.linalg.svd(S)
        D = np.diag([1.0, 1.0, -1.0 if np.linalg.det(U @ Vt) < 0 else 1.0])
        C = U @ D @ Vt
    else:
        psi = np.arctan2(S[1, 0] - S[0, 1], S[0, 0] + S[1, 1])
        c, s_ = np.cos(psi), np.sin(psi)
        C = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return C, y_bar - C @ z_bar


def _ref_prior_by_first_index(prior, rows, row_n, u):
    L = prior.shape[0]
    out = np.empty((len(rows), L))
    for r, (_, d) in enumerate(rows):
        if d == "right":
            out[r] = prior
        else:
            shift = (row_n[r] - 1) * u
            idx = np.arange(L) + shift
            out[r] = np.where(idx < L, prior[np.minimum(idx, L - 1)], np.inf)
    return out


def _ref_gate_pairs(sig, Ywr, first, bz, gamma1):
    n_max = Ywr.shape[1]
    idx = np.minimum(first[:, None] + np.arange(n_max) * sig.subcell, sig.z_nav.shape[0] - 1)
    z = np.nan_to_num(sig.z_nav[idx])
    S = np.einsum("kni,knj->kij", Ywr, z)
    U, _, Vt = np.linalg.svd(S)
    v = Vt[:, :, 2].copy()
    v[:, 2] *= np.where(np.linalg.det(U @ Vt) < 0, -1.0, 1.0)
    Cez = np.einsum("kij,kj->ki", U, v)
    return Cez @ bz > gamma1


def _ref_best_gated(sig, f, Ywr, bz, exclusion_m, settings):
    """f̄₁ and f̄₂ as documented: f̄₂ the least gated cost at a start more than exclusion_m metres away."""
    R, P = f.shape
    flat = f.ravel()
    order = np.argsort(flat, kind="stable")
    n_finite = int(np.isfinite(flat).sum())
    if n_finite == 0:
        return -1, -1, np.inf, np.inf
    order = order[:n_finite]
    gate = settings.matching.fit == "full"

    def far_in_row(row, idx):
        row_f = f[row]
        ro = np.argsort(row_f, kind="stable")
        away_m = np.abs(ro - idx) * sig.cell_length_m / sig.subcell
        return ro[np.isfinite(row_f[ro]) & (away_m > exclusion_m + 1e-9)]

    lead_row, lead_idx = divmod(int(order[0]), P)
    far = far_in_row(lead_row, lead_idx)
    if not gate:
        f2 = float(f[lead_row, far[0]]) if far.size else np.inf
        return lead_row, lead_idx, float(f[lead_row, lead_idx]), f2
    top = order[:16]
    far16 = far[:16]
    rows = np.concatenate([top // P, np.full(far16.size, lead_row)])
    idx = np.concatenate([top % P, far16])
    ok = _ref_gate_pairs(sig, Ywr[rows], idx, bz, settings.matching.gamma1)
    ok_top, ok_far = ok[: top.size], ok[top.size :]
    if ok_top[0]:
        if ok_far.any():
            f2 = float(f[lead_row, far16[int(np.argmax(ok_far))]])
            return lead_row, lead_idx, float(f[lead_row, lead_idx]), f2
        if far.size <= 16:
            return lead_row, lead_idx, float(f[lead_row, lead_idx]), np.inf
    best_row = best_idx = -1
    lo, batch = 0, 16
    while lo < n_finite and best_row < 0:
        cand = order[lo : lo + batch]
        ok = (
            ok_top
            if lo == 0
            else _ref_gate_pairs(sig, Ywr[cand // P], cand % P, bz, settings.matching.gamma1)
        )
        if ok.any():
            k = int(np.argmax(ok))
            best_row, best_idx = int(cand[k] // P), int(cand[k] % P)
        lo, batch = lo + batch, batch * 4
    if best_row < 0:
        return -1, -1, np.inf, np.inf
    f1 = float(f[best_row, best_idx])
    far = far_in_row(best_row, best_idx)
    lo, batch = 0, 16
    while lo < far.size:
        cand = far[lo : lo + batch]
        ok = _ref_gate_pairs(sig, Ywr[np.full(cand.size, best_row)], cand, bz, settings.matching.gamma1)
        if ok.any():
            return best_row, best_idx, f1, float(f[best_row, cand[int(np.argmax(ok))]])
        lo, batch = lo + batch, batch * 4
    return best_row, best_idx, f1, np.inf


def _ref_search(sig, y_by_alpha, alphas, bz, settings, directions=("right", "left"), prior=None):
    n_points = np.array([len(y) for y in y_by_alpha])
    keep = n_points >= 2
    if not keep.any():
        return None
    y_by_alpha = [y for y, k in zip(y_by_alpha, keep, strict=True) if k]
    alphas = np.asarray(alphas)[keep]
    n_points = n_points[keep]
    Y, w, rows = _ref_pad_rows(y_by_alpha, directions)
    row_n = np.array([n_points[a] for a, _ in rows])
    f, Ywr = _ref_costs(sig, Y, w, row_n, settings.matching.fit)
    if prior is not None:
        finite = f[np.isfinite(f)]
        if finite.size:
            f_min = max(float(finite.min()), 1e-12)
            n_eff = np.maximum(row_n * settings.tracking.track_independence, 1.0)
            f = f + (f_min / (3.0 * n_eff))[:, None] * _ref_prior_by_first_index(
                prior, rows, row_n, sig.subcell
            )
    best, p1, f1, f2 = _ref_best_gated(sig, f, Ywr, bz, settings.matching.exclusion_m, settings)
    if best < 0:
        return None
    a, d = rows[best]
    n = int(row_n[best])
    C, h = _ref_fit_one(sig, Y[best, :n], p1, settings.matching.fit)
    left_m = float(sig.position_m(p1))
    right_m = left_m + (n - 1) * sig.cell_length_m
    start_m, end_m = (left_m, right_m) if d == "right" else (right_m, left_m)
    landscape = np.min(f[[r for r, (_, dd) in enumerate(rows) if dd == d]], axis=0)
    z_walk = sig.z_nav[p1 + np.arange(n) * sig.subcell]
    return {
        "alpha": float(alphas[a]),
        "direction": d,
        "first_index": int(p1),
        "start_m": start_m,
        "end_m": end_m,
        "n_points": n,
        "f1": f1,
        "f2": f2,
        "g": float(confidence(f1, f2, settings.matching)),
        "C": C,
        "h": h,
        "y_body": y_by_alpha[a],
        "z_nav": z_walk[::-1] if d == "left" else z_walk,
        "cost_by_position": landscape,
    }


def _random_case(
    rng: np.random.Generator, subcell: int, nan_cells: bool, fit: str, prior: bool, min_points: int = 3
):
    """A random corridor, a segment cut from it (or pure noise), its α grid and, optionally, a prior.

    Every α has at least ``min_points`` points, but sometimes one more α has a single point (dropped)."""
    n_cells = int(rng.integers(25, 70))
    base = rng.normal(0.0, 0.4, 3)
    smooth = np.cumsum(rng.normal(0.0, 0.08, (n_cells, 3)), axis=0)
    z_cells = base + smooth - smooth.mean(axis=0)
    z_sig = z_cells.copy()
    if nan_cells:
        z_sig[rng.choice(n_cells, size=int(rng.integers(1, 4)), replace=False)] = np.nan
    sig = prepare_signature(z_sig, G, subcell, edge_cells=0.5)
    if fit == "full":
        C = Rotation.random(random_state=rng).as_matrix()
        tilted = rng.random() < 0.3  # the measured vertical off: the gate rejects most candidates
        bz = C @ E_Z if not tilted else Rotation.random(random_state=rng).as_matrix() @ E_Z
    else:
        psi = rng.uniform(-np.pi, np.pi)
        C = np.array([[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        bz = E_Z
    h = rng.normal(0.0, 0.3, 3)
    n_true = int(rng.integers(min_points, 18))
    alphas = np.round(np.arange(0.030, 0.0501, 0.002), 3)[: int(rng.integers(1, 12))]
    alpha_true = float(rng.choice(alphas))
    start = rng.uniform(0.0, n_cells - n_true)
    walking_left = rng.random() < 0.5
    noise = float(rng.choice([0.0, 0.002, 0.02]))
    junk = rng.random() < 0.15  # a segment that matches nowhere
    ys = []
    for a in alphas:
        n = max(min_points, int(np.floor((n_true - 1) * a / alpha_true)) + 1)
        x = start + np.arange(n) * alpha_true / a
        x = np.clip(x[::-1] if walking_left else x, 0.0, n_cells - 1.0)
        zi = np.stack([np.interp(x, np.arange(n_cells), z_cells[:, i]) for i in range(3)], axis=1)
        if junk:
            zi = rng.normal(0.0, 0.3, zi.shape)
        ys.append(zi @ C.T + h + rng.normal(0.0, noise, zi.shape))
    if rng.random() < 0.2:
        ys.append(rng.normal(0.0, 0.3, (1, 3)))
        alphas = np.append(alphas, 0.06)
    pri = None
    if prior:
        xs = sig.position_m(np.arange(sig.z_nav.shape[0]))
        pri = ((xs - rng.uniform(0.0, n_cells * G)) / rng.uniform(1.0, 6.0)) ** 2
    return sig, ys, alphas, bz, pri


def _assert_same_match(m, ref, case: str) -> None:
    if ref is None:
        assert m is None, case
        return
    assert m is not None, case
    for key in ("alpha", "direction", "first_index", "n_points"):
        assert getattr(m, key) == ref[key], f"{case}: {key}"
    for key in ("start_m", "end_m", "f1", "f2", "g"):
        np.testing.assert_allclose(getattr(m, key), ref[key], rtol=1e-9, atol=0, err_msg=f"{case}: {key}")
    np.testing.assert_allclose(m.C, ref["C"], rtol=0, atol=1e-9, err_msg=case)
    np.testing.assert_allclose(m.h, ref["h"], rtol=0, atol=1e-9, err_msg=case)
    np.testing.assert_array_equal(m.y_body, ref["y_body"], err_msg=case)
    np.testing.assert_array_equal(m.z_nav, ref["z_nav"], err_msg=case)
    np.testing.assert_allclose(m.cost_by_position, ref["cost_by_position"], rtol=1e-9, atol=0, err_msg=case)


@pytest.mark.parametrize("prior", [False, True], ids=["no prior", "prior"])
@pytest.mark.parametrize("nan_cells", [False, True], ids=["complete", "missing cells"])
@pytest.mark.parametrize("subcell", [1, 4])
@pytest.mark.parametrize("fit", ["full", "yaw"])
def test_search_matches_the_reference_implementation(
    fit: str, subcell: int, nan_cells: bool, prior: bool
) -> None:
    """The fast search against the straightforward one it replaced, on random corridors and segments:
    true ones, tilted b_z (most candidates gated out), pure noise, short rows, 1-point rows (dropped), one
    direction only.  Rows of 2 points are the next test's."""
    rng = np.random.default_rng([17, subcell, nan_cells, prior, fit == "full"])
    settings = LocalizerSettings.paper(
        fit=fit, subcell=subcell, exclusion_m=float(rng.choice([1.0, 3.0, 6.0]))
    )
    for i in range(25):
        sig, ys, alphas, bz, pri = _random_case(rng, subcell, nan_cells, fit, prior)
        directions = [("right", "left"), ("left",), ("right",)][i % 3]
        ref = _ref_search(sig, ys, alphas, bz, settings, directions, pri)
        m = search(sig, ys, alphas, bz, settings.matching, directions, prior=pri)
        _assert_same_match(m, ref, f"case {i}")


def _mean_sq_spread(x: np.ndarray) -> float:
    return float(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1)))


@pytest.mark.parametrize("fit", ["full", "yaw"])
def test_two_point_rows_match_the_reference_to_their_rounding(fit: str) -> None:
    """With 2 points S has rank 1, and σ₂ + σ₃ ≈ √(ε) σ₁ is rounding noise in either implementation (any
    product order moves f by up to ~1e-7 (e_y + e_z)): the pick may differ only by that much in f̄₁."""
    rng = np.random.default_rng(23)
    settings = LocalizerSettings.paper(fit=fit)
    for i in range(30):
        sig, ys, alphas, bz, _ = _random_case(rng, 1, False, fit, False, min_points=2)
        ys = [y[:2] for y in ys if len(y) >= 2]
        alphas = alphas[: len(ys)]
        ref = _ref_search(sig, ys, alphas, bz, settings)
        m = search(sig, ys, alphas, bz, settings.matching)
        assert (m is None) == (ref is None), f"case {i}"
        if m is None or ref is None:
            continue
        tol = 1e-7 * (_mean_sq_spread(m.y_body) + _mean_sq_spread(m.z_nav))
        assert abs(m.f1 - ref["f1"]) <= tol, f"case {i}"
        if (m.first_index, m.direction, m.alpha) == (ref["first_index"], ref["direction"], ref["alpha"]):
            np.testing.assert_allclose(m.C, ref["C"], atol=1e-9, err_msg=f"case {i}")


def test_search_matches_the_reference_with_every_gate_left_to_the_svd(monkeypatch) -> None:
    """The SVD fallback of the gate alone (as if no closed-form cosine could be trusted) gives the same."""
    import localizer.search as search_module

    monkeypatch.setattr(search_module, "_GAP_SQ_MIN", np.inf)
    rng = np.random.default_rng(29)
    settings = LocalizerSettings.paper()
    for i in range(20):
        sig, ys, alphas, bz, pri = _random_case(rng, 1 + 3 * (i % 2), i % 3 == 0, "full", i % 4 == 0)
        ref = _ref_search(sig, ys, alphas, bz, settings, prior=pri)
        _assert_same_match(search(sig, ys, alphas, bz, settings.matching, prior=pri), ref, f"case {i}")


def test_search_in_blocks_and_with_the_lazy_gate_matches_the_reference(monkeypatch) -> None:
    """A signature too long for one block (start positions in blocks of 13, each into its own outputs)
    and a batch too large for the closed-form gate (left to the SVD where it could matter) give the
    same."""
    import localizer.search as search_module

    monkeypatch.setattr(search_module, "_CANDIDATES_PER_CHUNK", 64)
    monkeypatch.setattr(search_module, "_WINDOW_BLOCK", 13)
    monkeypatch.setattr(search_module, "_LAZY_GATE_CANDIDATES", 0)
    rng = np.random.default_rng(37)
    for i in range(24):
        fit = ("full", "yaw")[i % 2]
        subcell = 4 if i % 3 == 0 else 1
        settings = LocalizerSettings.paper(fit=fit, subcell=subcell)
        sig, ys, alphas, bz, pri = _random_case(rng, subcell, i % 4 == 1, fit, i % 5 == 0)
        ref = _ref_search(sig, ys, alphas, bz, settings, prior=pri)
        _assert_same_match(search(sig, ys, alphas, bz, settings.matching, prior=pri), ref, f"case {i}")


def test_an_alpha_row_shorter_than_min_points_is_not_matched(world) -> None:
    """The initialisation (14) searches a segment long enough at α_max over the whole α grid, but with
    ``min_points`` a row of fewer points (a low α) is not matched however well it fits: 3 points fit
    almost anything (a 2.6 m stretch of a simulated floor walk was taken as its first fix at g 1.03,
    which then set the directions of the next two segments wrong)."""
    z = world.survey.signature_nav
    C, h = _attitude(8)
    rng = np.random.default_rng(8)
    exact = z[10:13] @ C.T + h  # 3 points, noise-free: a perfect fit at cell 11
    noisy = z[20:28] @ C.T + h + rng.normal(0.0, 5 * NOISE, (8, 3))  # 8 points at cell 21, noisier
    sig = prepare_signature(z, G, 1)
    ms = PAPER.matching
    assert ms.min_points == 6
    k = ms.min_points
    m = search(sig, [exact, noisy], np.array([0.03, 0.05]), C @ E_Z, ms, min_points=k)
    assert m is not None and m.alpha == 0.05 and m.n_points == 8 and m.first_index == 20
    assert search(sig, [exact], np.array([0.03]), C @ E_Z, ms, min_points=k) is None
    # by default (2, the fewest Lemma 1 allows) the 3-point row is matched, and wins
    m2 = search(sig, [exact, noisy], np.array([0.03, 0.05]), C @ E_Z, ms)
    assert m2 is not None and m2.n_points == 3
