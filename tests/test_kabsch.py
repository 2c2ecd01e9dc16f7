"""Lemma 1 (eq. (9)) batched: the rotation + offset fit, its closed-form cost and the yaw-only fit.

Oracles: ``scipy.spatial.transform.Rotation.align_vectors`` on centred points, numpy's SVD, and the
residual of the fitted C, h computed directly.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from localizer.kabsch import (
    axis_cosine,
    kabsch,
    kabsch_cost,
    singular_trace,
    singular_trace_terms,
    yaw_fit,
    yaw_fit_cost,
)


def _weighted_stats(
    a: np.ndarray, b: np.ndarray, w: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """e_a, e_b and S = Σ wᵢ ãᵢ b̃ᵢᵀ (weights normalised to 1) for one (N, 3) pair."""
    n = a.shape[0]
    wn = np.full(n, 1.0 / n) if w is None else w / w.sum()
    at = a - wn @ a
    bt = b - wn @ b
    e_a = float(np.sum(wn * np.sum(at * at, axis=1)))
    e_b = float(np.sum(wn * np.sum(bt * bt, axis=1)))
    return np.asarray(e_a), np.asarray(e_b), (wn[:, None] * at).T @ bt


def _residual(a: np.ndarray, b: np.ndarray, C: np.ndarray, h: np.ndarray, w: np.ndarray | None) -> float:
    """Σ wᵢ ‖aᵢ − C bᵢ − h‖² with weights summing to 1."""
    n = a.shape[0]
    wn = np.full(n, 1.0 / n) if w is None else w / w.sum()
    r = a - b @ C.T - h
    return float(np.sum(wn * np.sum(r * r, axis=1)))


def _oracle(a: np.ndarray, b: np.ndarray, w: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """C, h from scipy's align_vectors on the weighted-centred points."""
    n = a.shape[0]
    wn = np.full(n, 1.0 / n) if w is None else w / w.sum()
    a_bar, b_bar = wn @ a, wn @ b
    rot, _ = Rotation.align_vectors(a - a_bar, b - b_bar, weights=wn)
    C = rot.as_matrix()
    return C, a_bar - C @ b_bar


def _random_problem(rng: np.random.Generator, shape: tuple[int, ...], n: int, noise: float):
    """Points b, a = C b + h + noise over a batch of the given leading shape."""
    b = rng.normal(size=shape + (n, 3))
    C = Rotation.random(int(np.prod(shape, dtype=int)), random_state=rng).as_matrix().reshape(shape + (3, 3))
    h = rng.normal(size=shape + (3,))
    a = np.einsum("...ij,...nj->...ni", C, b) + h[..., None, :] + rng.normal(0.0, noise, shape + (n, 3))
    return a, b


@pytest.mark.parametrize("shape", [(), (5,), (3, 4)], ids=["(N,3)", "(B,N,3)", "(A,B,N,3)"])
@pytest.mark.parametrize("weighted", [False, True])
def test_fit_matches_scipy_align_vectors(shape: tuple[int, ...], weighted: bool) -> None:
    rng = np.random.default_rng(1)
    n = 9
    a, b = _random_problem(rng, shape, n, noise=0.3)
    w = rng.uniform(0.2, 3.0, size=shape + (n,)) if weighted else None
    C, h, f = kabsch(a, b, w)
    assert C.shape == shape + (3, 3) and h.shape == shape + (3,) and f.shape == shape
    for idx in np.ndindex(*shape):
        wi = None if w is None else w[idx]
        C_ref, h_ref = _oracle(a[idx], b[idx], wi)
        np.testing.assert_allclose(C[idx], C_ref, atol=1e-9)
        np.testing.assert_allclose(h[idx], h_ref, atol=1e-9)
        assert f[idx] == pytest.approx(_residual(a[idx], b[idx], C[idx], h[idx], wi), rel=1e-9, abs=1e-12)


def test_one_weight_vector_broadcasts_over_the_batch() -> None:
    rng = np.random.default_rng(2)
    a, b = _random_problem(rng, (4,), 7, noise=0.2)
    w = rng.uniform(0.5, 2.0, size=7)
    C, h, f = kabsch(a, b, w)
    C_each, h_each, f_each = kabsch(a, b, np.broadcast_to(w, (4, 7)))
    np.testing.assert_allclose(C, C_each, atol=1e-12)
    np.testing.assert_allclose(h, h_each, atol=1e-12)
    np.testing.assert_allclose(f, f_each, atol=1e-14)


def test_recovers_known_rotation_and_offset_from_noisy_points() -> None:
    """Error bounds from the noise: with N points of spread s (per axis) and noise σ per axis, the
    rotation angle error has sd ≈ σ / (s √N) and the offset error ≈ σ / √N (b is centred near 0);
    the residual is ≈ 3σ² (N − 6) / N with a relative sd of √(2 / (3N))."""
    rng = np.random.default_rng(3)
    n, spread, sigma = 400, 1.0, 0.02
    for trial in range(5):
        C_true = Rotation.random(random_state=rng).as_matrix()
        h_true = rng.normal(0.0, 0.5, 3)
        b = rng.normal(0.0, spread, (n, 3))
        a = b @ C_true.T + h_true + rng.normal(0.0, sigma, (n, 3))
        C, h, f = kabsch(a, b)
        angle = Rotation.from_matrix(C @ C_true.T).magnitude()
        assert angle < 6.0 * sigma / (spread * np.sqrt(n)), trial
        assert np.linalg.norm(h - h_true) < 6.0 * sigma / np.sqrt(n) * (1 + np.linalg.norm(b.mean(axis=0)))
        expected = 3.0 * sigma**2 * (n - 6) / n
        assert abs(f - expected) < 6.0 * np.sqrt(2.0 / (3 * n)) * expected, trial


def test_exact_points_give_exact_fit_and_zero_cost() -> None:
    rng = np.random.default_rng(4)
    C_true = Rotation.random(random_state=rng).as_matrix()
    h_true = np.array([0.1, -0.2, 0.3])
    b = rng.normal(size=(6, 3))
    C, h, f = kabsch(b @ C_true.T + h_true, b)
    np.testing.assert_allclose(C, C_true, atol=1e-10)
    np.testing.assert_allclose(h, h_true, atol=1e-10)
    assert f == pytest.approx(0.0, abs=1e-12)


def test_invariant_to_point_order_and_weight_scale() -> None:
    rng = np.random.default_rng(5)
    a, b = _random_problem(rng, (), 12, noise=0.3)
    w = rng.uniform(0.1, 2.0, 12)
    C, h, f = kabsch(a, b, w)
    perm = rng.permutation(12)
    C_p, h_p, f_p = kabsch(a[perm], b[perm], w[perm])
    C_s, h_s, f_s = kabsch(a, b, 37.5 * w)
    for C2, h2, f2 in ((C_p, h_p, f_p), (C_s, h_s, f_s)):
        np.testing.assert_allclose(C2, C, atol=1e-12)
        np.testing.assert_allclose(h2, h, atol=1e-12)
        assert f2 == pytest.approx(f, rel=1e-12)


@pytest.mark.parametrize(
    "mirror",
    [np.diag([1.0, 1.0, -1.0]), -np.eye(3), np.diag([-1.0, 1.0, 1.0])],
    ids=["z-mirror", "point-reflection", "x-mirror"],
)
def test_reflection_optimum_still_gives_a_proper_rotation(mirror: np.ndarray) -> None:
    """a = M R b with det M = −1: the unconstrained optimum is a reflection; Lemma 1's
    diag(1, 1, det(U Vᵀ)) must keep det C = +1, and the cost is then the best over rotations."""
    rng = np.random.default_rng(6)
    b = rng.normal(size=(20, 3)) * np.array([3.0, 2.0, 1.0])
    R = Rotation.random(random_state=rng).as_matrix()
    a = b @ (mirror @ R).T
    C, h, f = kabsch(a, b)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-12)
    C_ref, h_ref = _oracle(a, b, None)
    np.testing.assert_allclose(C, C_ref, atol=1e-9)
    assert f == pytest.approx(_residual(a, b, C, h, None), rel=1e-9)
    assert f > 0.1  # no rotation reproduces a mirror image


def test_det_is_plus_one_on_many_random_inputs() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(size=(500, 5, 3))
    b = rng.normal(size=(500, 5, 3))
    C, _, _ = kabsch(a, b)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-10)
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), np.broadcast_to(np.eye(3), C.shape), atol=1e-10)


def test_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(4, 3\) and \(5, 3\)"):
        kabsch(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="shape"):
        kabsch(np.zeros((4, 2)), np.zeros((4, 2)))


def _svd_trace(S: np.ndarray) -> np.ndarray:
    """σ₁ + σ₂ + sign(det S) σ₃ from numpy's SVD."""
    sig = np.linalg.svd(S, compute_uv=False)
    sign = np.where(np.linalg.det(S) < 0, -1.0, 1.0)
    return sig[..., 0] + sig[..., 1] + sign * sig[..., 2]


def test_singular_trace_matches_svd_on_random_matrices() -> None:
    rng = np.random.default_rng(8)
    S = rng.normal(size=(4000, 3, 3))
    assert (np.linalg.det(S) < 0).sum() > 1000  # both signs well represented
    np.testing.assert_allclose(singular_trace(S), _svd_trace(S), rtol=0, atol=1e-7)


def test_singular_trace_keeps_leading_axes() -> None:
    rng = np.random.default_rng(9)
    S = rng.normal(size=(3, 4, 5, 3, 3))
    out = singular_trace(S)
    assert out.shape == (3, 4, 5)
    np.testing.assert_allclose(out, _svd_trace(S), atol=1e-7)


def _rank_deficient(rank: int, count: int = 300) -> np.ndarray:
    rng = np.random.default_rng(10 + rank)
    u = rng.normal(size=(count, 3, rank))
    v = rng.normal(size=(count, 3, rank))
    return u @ np.swapaxes(v, -1, -2)


@pytest.mark.parametrize("rank", [0, 2])
def test_singular_trace_on_rank_deficient_matrices(rank: int) -> None:
    """σ₃ = 0 (rank 2) is a simple root of the cubic: ~1e-7 relative, as documented."""
    S = _rank_deficient(rank)
    np.testing.assert_allclose(singular_trace(S), _svd_trace(S), rtol=1e-6, atol=1e-9)


def test_singular_trace_on_rank_one_matrices() -> None:
    """σ₂ = σ₃ = 0: a double root of the cubic, where the trigonometric formula alone lost ~1e-4."""
    S = _rank_deficient(1)
    np.testing.assert_allclose(singular_trace(S), _svd_trace(S), rtol=1e-6, atol=1e-9)


def test_singular_trace_on_negative_determinant_and_repeated_singular_values() -> None:
    rng = np.random.default_rng(13)
    R = Rotation.random(200, random_state=rng).as_matrix()
    mirror = np.diag([1.0, 1.0, -1.0])
    cases = {
        "scaled rotation (σ₁ = σ₂ = σ₃)": 2.5 * R,
        "scaled reflection": 2.5 * R @ mirror,
        "σ₁ > σ₂ = σ₃, det < 0": R @ np.diag([3.0, 1.0, -1.0]),
        "σ₁ = σ₂ > σ₃, det < 0": R @ np.diag([2.0, 2.0, -0.5]),
        "identity": np.broadcast_to(np.eye(3), (1, 3, 3)),
    }
    for name, S in cases.items():
        np.testing.assert_allclose(singular_trace(S), _svd_trace(S), atol=1e-6, err_msg=name)


def test_singular_trace_is_the_max_of_trace_over_rotations() -> None:
    """tr(Cᵀ S) at Lemma 1's C equals singular_trace(S), and no random rotation does better."""
    rng = np.random.default_rng(14)
    S = rng.normal(size=(3, 3))
    best = float(singular_trace(S[None])[0])
    U, _, Vt = np.linalg.svd(S)
    C = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    assert np.trace(C.T @ S) == pytest.approx(best, abs=1e-9)
    others = Rotation.random(5000, random_state=rng).as_matrix()
    assert np.einsum("kji,ji->k", others, S).max() <= best + 1e-12


@pytest.mark.parametrize("weighted", [False, True])
def test_kabsch_cost_equals_the_residual_of_the_fit(weighted: bool) -> None:
    rng = np.random.default_rng(15)
    for _ in range(20):
        a, b = _random_problem(rng, (), 8, noise=0.4)
        w = rng.uniform(0.1, 1.0, 8) if weighted else None
        C, h, f = kabsch(a, b, w)
        e_a, e_b, S = _weighted_stats(a, b, w)
        cost = float(kabsch_cost(e_a[None], e_b[None], S[None])[0])
        assert cost == pytest.approx(_residual(a, b, C, h, w), rel=1e-6, abs=1e-10)
        assert cost == pytest.approx(float(f), rel=1e-6, abs=1e-10)


def test_kabsch_cost_accepts_a_single_matrix() -> None:
    rng = np.random.default_rng(18)
    a, b = _random_problem(rng, (), 8, noise=0.4)
    e_a, e_b, S = _weighted_stats(a, b, None)
    assert float(kabsch_cost(e_a, e_b, S)) == pytest.approx(float(kabsch(a, b)[2]), rel=1e-6)
    assert float(singular_trace(S)) == pytest.approx(float(_svd_trace(S)), rel=1e-7)


def _rot_z(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_yaw_fit_recovers_known_yaw_and_offset() -> None:
    """Noise σ on N points of spread s: yaw error sd ≈ σ / (s √(2N)), offset error ≈ σ / √N."""
    rng = np.random.default_rng(16)
    n, sigma = 300, 0.01
    for psi in (-2.9, -0.7, 0.0, 1.2, 3.1):
        h_true = rng.normal(0.0, 0.4, 3)
        b = rng.normal(0.0, 1.0, (n, 3))
        a = b @ _rot_z(psi).T + h_true + rng.normal(0.0, sigma, (n, 3))
        C, h, f = yaw_fit(a, b)
        got = np.arctan2(C[1, 0], C[0, 0])
        assert abs(np.angle(np.exp(1j * (got - psi)))) < 6.0 * sigma / np.sqrt(n)
        np.testing.assert_allclose(C[2], [0.0, 0.0, 1.0], atol=1e-15)
        assert np.linalg.norm(h - h_true) < 6.0 * sigma * np.sqrt(3.0 / n) * (1 + np.linalg.norm(b.mean(0)))
        assert f == pytest.approx(_residual(a, b, C, h, None), rel=1e-9)


def test_yaw_fit_cost_is_the_best_over_yaw_angles() -> None:
    rng = np.random.default_rng(17)
    a, b = _random_problem(rng, (), 10, noise=0.3)
    w = rng.uniform(0.2, 1.0, 10)
    C, h, f = yaw_fit(a, b, w)
    e_a, e_b, S = _weighted_stats(a, b, w)
    assert float(yaw_fit_cost(e_a, e_b, S)) == pytest.approx(float(f), rel=1e-9)
    wn = w / w.sum()
    grid = np.linspace(-np.pi, np.pi, 3601)
    costs = []
    for psi in grid:
        R = _rot_z(psi)
        hh = wn @ a - R @ (wn @ b)
        costs.append(_residual(a, b, R, hh, w))
    assert f <= min(costs) + 1e-12
    assert f == pytest.approx(min(costs), rel=1e-4)
    # the full 3-D fit can only do better
    assert kabsch(a, b, w)[2] <= f + 1e-12


def _components(S: np.ndarray) -> tuple[np.ndarray, ...]:
    return tuple(np.ascontiguousarray(np.moveaxis(S.reshape(S.shape[:-2] + (9,)), -1, 0)))


def _signed_svd_matrices(count: int, rng: np.random.Generator, gap: float) -> np.ndarray:
    """S = U diag(1, σ₂, σ₃) Vᵀ with random rotations U, V and σ₂, σ₃ below ``gap`` (either sign of det)."""
    U = Rotation.random(count, random_state=rng).as_matrix()
    V = Rotation.random(count, random_state=rng).as_matrix()
    small = np.sort(rng.uniform(0.0, gap, (count, 2)), axis=1)[:, ::-1]
    sv = np.column_stack([np.ones(count), small[:, 0], small[:, 1] * rng.choice([-1.0, 1.0], count)])
    return U @ (sv[:, :, None] * np.swapaxes(V, 1, 2))


def test_singular_trace_terms_are_the_invariants() -> None:
    rng = np.random.default_rng(31)
    S = rng.normal(size=(500, 3, 3))
    terms = singular_trace_terms(_components(S))
    sig = np.linalg.svd(S, compute_uv=False)
    sign = np.where(np.linalg.det(S) < 0, -1.0, 1.0)
    np.testing.assert_allclose(terms.trace, _svd_trace(S), atol=1e-9)
    np.testing.assert_allclose(terms.sigma1_sq, sig[:, 0] ** 2, rtol=1e-12)
    np.testing.assert_allclose(terms.gap_sq, (sig[:, 1] + sign * sig[:, 2]) ** 2, atol=1e-9)
    np.testing.assert_allclose(terms.frobenius_sq, (sig**2).sum(axis=1), rtol=1e-12)
    np.testing.assert_allclose(terms.det, np.linalg.det(S), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        np.stack(terms.sts_col2, axis=1), (np.swapaxes(S, 1, 2) @ S)[:, :, 2], rtol=1e-12
    )


def _svd_axis_cosine(S: np.ndarray, b: np.ndarray) -> np.ndarray:
    """bᵀ C e_z with Lemma 1's C = U diag(1, 1, det(U Vᵀ)) Vᵀ from numpy's SVD."""
    U, _, Vt = np.linalg.svd(S)
    d = np.sign(np.linalg.det(U @ Vt))
    C = U @ (np.stack([np.ones_like(d), np.ones_like(d), d], axis=1)[:, :, None] * Vt)
    return C[:, :, 2] @ b


@pytest.mark.parametrize("gap", [1.0, 1e-1, 1e-2, 1e-3])
def test_axis_cosine_matches_the_svd_rotation(gap: float) -> None:
    """The closed-form bᵀ C e_z against the SVD's; its rounding error grows as ε / ((σ₂ + σ̃₃) / σ₁)²."""
    rng = np.random.default_rng(32)
    S = _signed_svd_matrices(3000, rng, gap) * rng.uniform(0.01, 10.0, (3000, 1, 1))
    b = rng.normal(size=3)
    b /= np.linalg.norm(b)
    terms = singular_trace_terms(_components(S))
    cos = axis_cosine(_components(S), terms, b)
    rel_gap_sq = terms.gap_sq / terms.sigma1_sq
    tol = 1e-13 + 50 * np.finfo(float).eps / rel_gap_sq
    assert np.all(np.abs(cos - _svd_axis_cosine(S, b)) <= tol)


def test_axis_cosine_of_a_rank_two_matrix_is_the_proper_rotation() -> None:
    """σ₃ = 0: C is still unique and proper; the closed form needs no inverse of S."""
    rng = np.random.default_rng(33)
    S = _rank_deficient(2)
    b = rng.normal(size=3)
    b /= np.linalg.norm(b)
    cos = axis_cosine(_components(S), singular_trace_terms(_components(S)), b)
    np.testing.assert_allclose(cos, _svd_axis_cosine(S, b), atol=1e-9)


def test_a_function_that_cannot_be_cached_is_still_compiled() -> None:
    """Where numba finds no cache directory for a function (here: source with no file) it refuses
    cache=True; the compiler then compiles it for the process alone instead of failing at import."""
    from localizer.kabsch import compiled

    namespace: dict = {}
    source = "def half(x):\n    return x / 0.0 if x == 0.0 else x / 2.0\n"
    exec(compile(source, "<no file>", "exec"), namespace)
    with pytest.raises(RuntimeError, match="cannot cache"):
        from numba import njit

        njit(cache=True)(namespace["half"])
    half = compiled(namespace["half"])
    assert half(3.0) == 1.5
    assert np.isnan(half(0.0))  # IEEE division, not ZeroDivisionError
