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

import math
from collections.abc import Callable, Sequence
from typing import Literal, NamedTuple, TypeVar, cast

import numpy as np
from numba import njit

F = TypeVar("F", bound=Callable[..., object])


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
    h = a_bar - np.einsum("...ij,...j->...i", C, b_bar)  # eq. (1): y = C z_sig + h at the means
    e_a = np.einsum("...n,...ni,...ni->...", wn, a_t, a_t)
    e_b = np.einsum("...n,...ni,...ni->...", wn, b_t, b_t)
    f = e_a + e_b - 2.0 * (sig[..., 0] + sig[..., 1] + d * sig[..., 2])
    return C, h, np.maximum(f, 0.0)


class TraceTerms(NamedTuple):
    """:func:`singular_trace_terms` of S = Σ wᵢ ãᵢ b̃ᵢᵀ, each an array of the batch's shape.

    With S = U diag(σ₁, σ₂, σ̃₃) Vᵀ, U and V rotations and σ̃₃ = sign(det S) σ₃ (the signed SVD)."""

    trace: np.ndarray
    """σ₁ + σ₂ + σ̃₃ = max over rotations C of tr(Cᵀ S)."""
    sigma1_sq: np.ndarray
    """σ₁², the largest eigenvalue of SᵀS."""
    gap_sq: np.ndarray
    """(σ₂ + σ̃₃)², zero where the best rotation is not unique (it decides how well C is conditioned)."""
    frobenius_sq: np.ndarray
    """tr SᵀS = σ₁² + σ₂² + σ₃²."""
    det: np.ndarray
    """det S = σ₁ σ₂ σ̃₃."""
    sts_col2: tuple[np.ndarray, np.ndarray, np.ndarray]
    """The third column of SᵀS."""


def _compiler(inline: Literal["never", "always"] = "never") -> Callable[[F], F]:
    """numba's njit with IEEE division (±∞, NaN, as numpy's under errstate(ignore), not Python's
    ZeroDivisionError), each function compiled once per machine: cached beside this file, or in the
    user's cache directory — and, where neither can be written, compiled again in each process."""

    def decorate(fn: F) -> F:
        try:
            return cast(F, njit(cache=True, error_model="numpy", inline=inline)(fn))
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            return cast(F, njit(error_model="numpy", inline=inline)(fn))

    return decorate


compiled = _compiler()
compiled_inline = _compiler(inline="always")  # a scalar function other compiled loops call


@compiled_inline
def trace_terms(
    s00: float, s01: float, s02: float, s10: float, s11: float, s12: float, s20: float, s21: float, s22: float
) -> tuple[float, float, float, float, float, float, float, float]:
    """:class:`TraceTerms` of one S, entry by entry: (trace, σ₁², gap², tr SᵀS, det S, (SᵀS)₀₂, (SᵀS)₁₂,
    (SᵀS)₂₂) — compiled; every batched closed form here and the search's (``search._candidate_costs``)
    calls it."""
    # A = SᵀS (symmetric): six entries
    a00 = s00 * s00 + s10 * s10 + s20 * s20
    a11 = s01 * s01 + s11 * s11 + s21 * s21
    a22 = s02 * s02 + s12 * s12 + s22 * s22
    a01 = s00 * s01 + s10 * s11 + s20 * s21
    a02 = s00 * s02 + s10 * s12 + s20 * s22
    a12 = s01 * s02 + s11 * s12 + s21 * s22
    frob = a00 + a11 + a22
    q = frob / 3.0
    b00 = a00 - q
    b11 = a11 - q
    b22 = a22 - q
    off = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0
    p = math.sqrt(p2)
    det_b = b00 * b11 * b22 + 2.0 * a01 * a02 * a12 - b00 * a12 * a12 - b11 * a02 * a02 - b22 * a01 * a01
    r = det_b / (2.0 * p * p2)
    if r != r:  # 0 / 0: a multiple of the identity, any angle will do
        r = 0.0
    elif r > 1.0:  # ±∞ (p underflowed) to ±1
        r = 1.0
    elif r < -1.0:
        r = -1.0
    mu1 = q + 2.0 * p * math.cos(math.acos(r) / 3.0)  # largest eigenvalue of SᵀS: well conditioned
    sig1 = math.sqrt(mu1) if mu1 > 0.0 else 0.0
    det_s = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    # σ₂ + sign(det S) σ₃ from the invariants, not from the small roots (which lose half their digits near
    # a double root): (σ₂ ± σ₃)² = (σ₂² + σ₃²) ± 2σ₂σ₃ = (tr SᵀS − σ₁²) + 2 det S / σ₁.
    rest = frob - mu1 + 2.0 * det_s / sig1 if sig1 > 0.0 else 0.0
    if rest < 0.0:
        rest = 0.0
    return sig1 + math.sqrt(rest), mu1, rest, frob, det_s, a02, a12, a22


@compiled_inline
def axis_cosine_of(
    s00: float,
    s01: float,
    s02: float,
    s10: float,
    s11: float,
    s12: float,
    s20: float,
    s21: float,
    s22: float,
    trace: float,
    frob: float,
    det_s: float,
    a02: float,
    a12: float,
    a22: float,
    b0: float,
    b1: float,
    b2: float,
) -> float:
    """:func:`axis_cosine` of one S from its :func:`trace_terms` (compiled)."""
    t0 = b0 * s00 + b1 * s10 + b2 * s20  # t = Sᵀ b
    t1 = b0 * s01 + b1 * s11 + b2 * s21
    t2 = b0 * s02 + b1 * s12 + b2 * s22
    bs_a = t0 * a02 + t1 * a12 + t2 * a22  # bᵀ S (SᵀS) e_z
    # bᵀ cof(S) e_z = b · (S e_x × S e_y) = (S e_x) · (S e_y × b)
    b_cof = s00 * (s11 * b2 - s21 * b1) + s10 * (s21 * b0 - s01 * b2) + s20 * (s01 * b1 - s11 * b0)
    i1 = trace
    i1_sq = i1 * i1
    i2 = (i1_sq - frob) * 0.5  # i₁² = σ₁² + σ₂² + σ₃² + 2 i₂
    return ((i1_sq - i2) * t2 - bs_a + i1 * b_cof) / (i1 * i2 - det_s)  # cos θ = b_zᵀ C e_z, C never formed


@compiled
def _trace_terms_rows(s: np.ndarray) -> np.ndarray:
    out = np.empty((8, s.shape[1]))
    for k in range(s.shape[1]):
        t = trace_terms(s[0, k], s[1, k], s[2, k], s[3, k], s[4, k], s[5, k], s[6, k], s[7, k], s[8, k])
        for j in range(8):
            out[j, k] = t[j]
    return out


@compiled
def _axis_cosine_rows(s: np.ndarray, t: np.ndarray, b0: float, b1: float, b2: float) -> np.ndarray:
    out = np.empty(s.shape[1])
    for k in range(s.shape[1]):
        out[k] = axis_cosine_of(
            s[0, k], s[1, k], s[2, k], s[3, k], s[4, k], s[5, k], s[6, k], s[7, k], s[8, k],
            t[0, k], t[3, k], t[4, k], t[5, k], t[6, k], t[7, k], b0, b1, b2,
        )  # fmt: skip
    return out


def _rows(s: Sequence[np.ndarray]) -> tuple[np.ndarray, tuple[int, ...]]:
    shape = np.shape(s[0])
    return np.stack([np.asarray(x, dtype=np.float64).ravel() for x in s]), shape


def singular_trace_terms(s: Sequence[np.ndarray]) -> TraceTerms:
    """σ₁ + σ₂ + sign(det S) σ₃ and the invariants it comes from, for S given component-major.

    Parameters
    ----------
    s : sequence of nine ndarrays, each of the batch's shape
        S₀₀, S₀₁, S₀₂, S₁₀, …, S₂₂: each entry of S as its own array.

    Notes
    -----
    σ₁² is the largest eigenvalue of the symmetric SᵀS (trigonometric solution of its characteristic
    cubic); σ₂ ± σ₃ follows from the invariants tr SᵀS and det S.  No iteration, no SVD: about a hundred
    floating-point operations per S (:func:`trace_terms`, compiled).
    """
    rows, shape = _rows(s)
    t = _trace_terms_rows(rows).reshape((8,) + shape)
    return TraceTerms(t[0], t[1], t[2], t[3], t[4], (t[5], t[6], t[7]))


def singular_trace(S: np.ndarray) -> np.ndarray:
    """max over rotations C of tr(Cᵀ S) = σ₁ + σ₂ + sign(det S) σ₃, for S of shape (..., 3, 3).

    Closed form (:func:`singular_trace_terms`): σ₁² is the largest eigenvalue of the symmetric SᵀS
    (trigonometric solution of its characteristic cubic); σ₂ ± σ₃ follows from the invariants tr SᵀS and
    det S.  No iteration, no SVD.
    """
    S = np.asarray(S, dtype=np.float64)
    if S.ndim == 2:
        return singular_trace(S[None])[0]
    return singular_trace_terms(tuple(np.moveaxis(S.reshape(S.shape[:-2] + (9,)), -1, 0))).trace


def axis_cosine(s: Sequence[np.ndarray], terms: TraceTerms, b: np.ndarray) -> np.ndarray:
    """bᵀ C e_z for Lemma 1's rotation C of each S (component-major, as for :func:`singular_trace_terms`).

    Closed form, no SVD.  With the signed SVD S = U diag(σ₁, σ₂, σ̃₃) Vᵀ, C = U Vᵀ, and i₁ = σ₁ + σ₂ + σ̃₃,
    i₂ = σ₁σ₂ + σ₁σ̃₃ + σ₂σ̃₃, i₃ = det S the invariants of W = V diag(σ₁, σ₂, σ̃₃) Vᵀ (W² = SᵀS), the
    Cayley–Hamilton theorem for W gives (Hoger & Carlson's square root, multiplied out with S)

        C = [(i₁² − i₂) S − S SᵀS + i₁ cof S] / (i₁i₂ − i₃),   cof S = det(S) S⁻ᵀ = U diag(i₃/σₖ) Vᵀ,

    polynomial in S but for a denominator (σ₁ + σ₂)(σ₁ + σ̃₃)(σ₂ + σ̃₃) that vanishes where C is not unique.
    Its rounding error grows as 1 / (σ₂ + σ̃₃)²: about 1e-10 at (σ₂ + σ̃₃) = 1e-3 σ₁.

    Parameters
    ----------
    s : sequence of nine ndarrays
    terms : TraceTerms
        :func:`singular_trace_terms` of the same s.
    b : ndarray, shape (3,)

    Returns
    -------
    ndarray, the batch's shape
        cos of the angle between b and C e_z when ‖b‖ = 1 (eq. (6)).
    """
    rows, shape = _rows(s)
    t = np.stack(
        [np.ravel(x) for x in (terms.trace, terms.sigma1_sq, terms.gap_sq, terms.frobenius_sq, terms.det)]
        + [np.ravel(x) for x in terms.sts_col2]
    )
    b0, b1, b2 = (float(x) for x in b)
    return _axis_cosine_rows(rows, t.astype(np.float64), b0, b1, b2).reshape(shape)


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
