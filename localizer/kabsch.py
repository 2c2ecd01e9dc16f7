"""Weighted closed-form rotation + offset fit (Lemma 1 of the paper, eq. (9)), batched.

Lemma 1 as printed is transposed.  With S = Σ wᵢ ãᵢ b̃ᵢᵀ = U Σ Vᵀ the minimiser of
Σ wᵢ ‖aᵢ − C bᵢ − h‖² over rotations C and offsets h is

    C = U · diag(1, 1, det(U Vᵀ)) · Vᵀ,    h = ā − C b̄,

and the minimum is  E_a + E_b − 2 (σ₁ + σ₂ + det(U Vᵀ) σ₃)  with E the weighted variances.  The
optimal cost needs only the singular values of S and the sign of det S, which :func:`kabsch_cost`
computes in closed form (eigenvalues of SᵀS by the trigonometric formula for symmetric 3×3 matrices),
vectorised over any leading axes — the search's inner loop.
"""

from __future__ import annotations

import numpy as np


def _normalised_weights(w: np.ndarray | None, n: int, dtype: np.dtype) -> np.ndarray:
    if w is None:
        return np.full(n, 1.0 / n, dtype=dtype)
    w = np.asarray(w, dtype=dtype)
    return w / w.sum(axis=-1, keepdims=True)


def kabsch(
    a: np.ndarray, b: np.ndarray, w: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit ``a ≈ C b + h`` by weighted least squares over rotations C and offsets h (eq. (9)).

    Parameters
    ----------
    a, b : ndarray, shape (..., N, 3)
        Corresponding vectors (a = measured in body, b = signature in nav for eq. (3)).
    w : ndarray, shape (..., N) or (N,), optional
        Positive weights; any scale (they are normalised to sum to 1).  Default: uniform.

    Returns
    -------
    C : ndarray, shape (..., 3, 3)
        Proper rotation (det = +1).
    h : ndarray, shape (..., 3)
    f : ndarray, shape (...)
        The minimum of Σ wᵢ ‖aᵢ − C bᵢ − h‖² with weights summing to 1 (a weighted mean).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape[-1] != 3 or a.shape != b.shape or a.ndim < 2:
        raise ValueError(f"Expected `a` and `b` of equal shape (..., N, 3), got {a.shape} and {b.shape}")
    wn = _normalised_weights(w, a.shape[-2], a.dtype)
    wn = np.broadcast_to(wn, a.shape[:-1])
    a_bar = np.einsum("...n,...ni->...i", wn, a)
    b_bar = np.einsum("...n,...ni->...i", wn, b)
    a_t = a - a_bar[..., None, :]
    b_t = b - b_bar[..., None, :]
    S = np.einsum("...n,...ni,...nj->...ij", wn, a_t, b_t)  # S = Σ wᵢ ãᵢ b̃ᵢᵀ
    U, sig, Vt = np.linalg.svd(S)
    d = np.sign(np.linalg.det(U @ Vt))
    d = np.where(d == 0, 1.0, d)
    D = np.zeros(S.shape)
    D[..., 0, 0] = 1.0
    D[..., 1, 1] = 1.0
    D[..., 2, 2] = d
    C = U @ D @ Vt  # eq. (9) solution, Lemma 1 with the transpose fixed
    h = a_bar - np.einsum("...ij,...j->...i", C, b_bar)
    e_a = np.einsum("...n,...ni,...ni->...", wn, a_t, a_t)
    e_b = np.einsum("...n,...ni,...ni->...", wn, b_t, b_t)
    f = e_a + e_b - 2.0 * (sig[..., 0] + sig[..., 1] + d * sig[..., 2])
    return C, h, np.maximum(f, 0.0)


def singular_trace(S: np.ndarray) -> np.ndarray:
    """max over rotations C of tr(Cᵀ S) = σ₁ + σ₂ + sign(det S) σ₃, for S of shape (..., 3, 3).

    Closed form: σ₁² is the largest eigenvalue of the symmetric SᵀS (trigonometric solution of its
    characteristic cubic); σ₂ ± σ₃ follows from the invariants tr SᵀS and det S.  No iteration, no SVD.
    Works on a contiguous component-major copy (nine arrays) for speed.
    """
    S = np.asarray(S, dtype=np.float64)
    c = np.ascontiguousarray(np.moveaxis(S.reshape(S.shape[:-2] + (9,)), -1, 0))
    s00, s01, s02, s10, s11, s12, s20, s21, s22 = c
    # A = SᵀS (symmetric): six entries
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
    mu1 = q + 2.0 * p * np.cos(np.arccos(r) / 3.0)  # largest eigenvalue of SᵀS: well conditioned
    sig1 = np.sqrt(np.maximum(mu1, 0.0))
    det_s = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    # σ₂ + sign(det S) σ₃ from the invariants, not from the small roots (which lose half their digits
    # near a double root): (σ₂ ± σ₃)² = (σ₂² + σ₃²) ± 2σ₂σ₃ = (tr SᵀS − σ₁²) + 2 det S / σ₁.
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = np.where(sig1 > 0, trace - mu1 + 2.0 * det_s / sig1, 0.0)
    return sig1 + np.sqrt(np.maximum(rest, 0.0))


def kabsch_cost(e_a: np.ndarray, e_b: np.ndarray, S: np.ndarray) -> np.ndarray:
    """The minimum of eq. (9) from the weighted variances and the cross-covariance S = Σ wᵢ ãᵢ b̃ᵢᵀ."""
    return np.maximum(e_a + e_b - 2.0 * singular_trace(S), 0.0)


def yaw_fit_cost(e_a: np.ndarray, e_b: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Minimum of eq. (9) over rotations about the z axis only (a levelled frame), and offsets.

    For C = R_z(ψ): tr(Cᵀ S) = (S_xx + S_yy) cos ψ + (S_yx − S_xy) sin ψ + S_zz, maximal at
    √((S_xx + S_yy)² + (S_yx − S_xy)²) + S_zz.
    """
    c = S[..., 0, 0] + S[..., 1, 1]
    s = S[..., 1, 0] - S[..., 0, 1]
    return np.maximum(e_a + e_b - 2.0 * (np.hypot(c, s) + S[..., 2, 2]), 0.0)


def yaw_fit(
    a: np.ndarray, b: np.ndarray, w: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Like :func:`kabsch` but C restricted to rotations about z (both in a levelled frame)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    wn = np.broadcast_to(_normalised_weights(w, a.shape[-2], a.dtype), a.shape[:-1])
    a_bar = np.einsum("...n,...ni->...i", wn, a)
    b_bar = np.einsum("...n,...ni->...i", wn, b)
    a_t = a - a_bar[..., None, :]
    b_t = b - b_bar[..., None, :]
    S = np.einsum("...n,...ni,...nj->...ij", wn, a_t, b_t)
    psi = np.arctan2(S[..., 1, 0] - S[..., 0, 1], S[..., 0, 0] + S[..., 1, 1])
    C = np.zeros(S.shape)
    C[..., 0, 0] = np.cos(psi)
    C[..., 0, 1] = -np.sin(psi)
    C[..., 1, 0] = np.sin(psi)
    C[..., 1, 1] = np.cos(psi)
    C[..., 2, 2] = 1.0
    h = a_bar - np.einsum("...ij,...j->...i", C, b_bar)
    e_a = np.einsum("...n,...ni,...ni->...", wn, a_t, a_t)
    e_b = np.einsum("...n,...ni,...ni->...", wn, b_t, b_t)
    return C, h, yaw_fit_cost(e_a, e_b, S)
