"""The segment search: the cost f of eq. (3) over all cells, α values and directions, the attitude gate
(7), the confidence g (8), and the minimisations (14) and (21).

All candidates of one segment — every start position × α × direction — are evaluated as one batch:
the segment's resampled points for each α are padded to a common length with zero weights, so the
weighted cross-covariances S of Lemma 1 for all candidates come out of one matrix product, and the
optimal cost of each from :func:`localizer.kabsch.kabsch_cost` (closed-form singular values).  Only the
few best candidates of each (α, direction) need their rotation C, for the gate of eq. (7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kabsch import kabsch_cost, yaw_fit_cost
from .settings import LocalizerSettings

DIRECTIONS = ("right", "left")
_CHUNK = 4096  # start positions per batch: bounds memory for very long corridors


@dataclass(frozen=True, eq=False)
class Signature:
    """The survey prepared for matching: z_sig sampled every G / subcell along the corridor.

    Attributes
    ----------
    z_nav : ndarray, shape (L, 3)
        The signature (a.u.) at positions ``(0.5 + (k − lead) / subcell) · G``, k = 0 … L − 1: the cell
        centres and, for subcell > 1, points linearly interpolated between them, plus ``lead`` samples
        before the first centre and after the last one (the first and last cell's value held to the
        corridor's ends, so a walk that starts at the very end can be placed there).  NaN where a cell
        is missing.
    cell_length_m : float
    subcell : int
    n_cells : int
    lead : int
    """

    z_nav: np.ndarray
    cell_length_m: float
    subcell: int
    n_cells: int
    lead: int = 0

    def position_m(self, k: np.ndarray | int) -> np.ndarray:
        """Position along the corridor of fine sample k (metres from the edge of cell 1)."""
        return (0.5 + (np.asarray(k) - self.lead) / self.subcell) * self.cell_length_m

    def cell_of(self, position_m: np.ndarray | float) -> np.ndarray:
        """1-based cell containing a position, clipped to the corridor."""
        cell = np.floor(np.asarray(position_m) / self.cell_length_m).astype(np.int64) + 1
        return np.clip(cell, 1, self.n_cells)


def prepare_signature(
    z_cells: np.ndarray, cell_length_m: float, subcell: int = 1, edge_cells: float = 0.5
) -> Signature:
    """Interpolate the per-cell signature (N, 3) to ``subcell`` samples per cell (Fig. 13's linear rule);
    for subcell > 1 also hold the end values over ``edge_cells`` of a cell beyond the outer centres."""
    z_cells = np.asarray(z_cells, dtype=np.float64)
    n = z_cells.shape[0]
    if subcell == 1 or n < 2:
        return Signature(z_cells.copy(), cell_length_m, 1, n)
    k = np.arange((n - 1) * subcell + 1) / subcell
    lo = np.minimum(np.floor(k).astype(int), n - 2)
    frac = (k - lo)[:, None]
    z = (1 - frac) * z_cells[lo] + frac * z_cells[lo + 1]  # NaN spreads to neighbours of a missing cell
    lead = int(round(edge_cells * subcell))
    z = np.vstack([np.repeat(z[:1], lead, axis=0), z, np.repeat(z[-1:], lead, axis=0)])
    return Signature(z, cell_length_m, subcell, n, lead)


@dataclass(frozen=True, eq=False)
class Match:
    """The best placement of one segment, with its diagnostics.

    Attributes
    ----------
    alpha : float
        α* of the best candidate.
    direction : str
        'right' (walking towards increasing cells) or 'left'.
    first_index : int
        Fine signature index matched to the segment's first point in *corridor* order (its leftmost).
    start_m, end_m : float
        Where the walker was at the segment's start and end (metres from the edge of cell 1).
    n_points : int
        N_seg at α*.
    f1, f2 : float
        f̄₁ and f̄₂ of eq. (8) for (α*, direction*): the best cost and the best one outside the
        ``exclusion_m`` neighbourhood of it (a.u.², weighted mean).
    g : float
        The confidence of eq. (8) (the paper's pseudo error covariance; small = confident).
    C : ndarray, shape (3, 3)
        Fitted rotation nav → body for this segment (eq. (1)).
    h : ndarray, shape (3,)
        Fitted hard-iron offset, body frame, a.u.
    y_body : ndarray, shape (n, 3)
        The resampled segment in walking order (y_seg,i).
    z_nav : ndarray, shape (n, 3)
        The signature points it was matched to, in walking order.
    cost_by_position : ndarray, shape (P,)
        min over α of f̄ at each start position for direction* (the cost landscape, for the viewer).
    """

    alpha: float
    direction: str
    first_index: int
    start_m: float
    end_m: float
    n_points: int
    f1: float
    f2: float
    g: float
    C: np.ndarray
    h: np.ndarray
    y_body: np.ndarray
    z_nav: np.ndarray
    cost_by_position: np.ndarray


def confidence(f1: np.ndarray | float, f2: np.ndarray | float, s: LocalizerSettings) -> np.ndarray:
    """g = a₁ exp(b₁ f̄₁) + a₂ exp(b₂ f̄₁ / f̄₂), eq. (8)."""
    f1 = np.asarray(f1, dtype=np.float64)
    f2 = np.asarray(f2, dtype=np.float64)
    # No candidate outside the neighbourhood of the best (a segment nearly as long as the corridor):
    # f̄₂ = ∞ and the ratio is 0 — nothing competes with the best placement.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.isinf(f2), 0.0, np.where(f2 > 0, f1 / f2, 1.0))
    return s.a1 * np.exp(s.b1 * f1) + s.a2 * np.exp(s.b2 * ratio)  # eq. (8)


def levelling_rotation(bz: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R b_z = e_z (maps body vectors into a levelled frame)."""
    bz = np.asarray(bz, dtype=np.float64) / np.linalg.norm(bz)
    ez = np.array([0.0, 0.0, 1.0])
    v = np.cross(bz, ez)
    c = float(bz @ ez)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """C(axis, angle), Rodrigues' formula; C(b_z, π) = 2 b_z b_zᵀ − I is eq. (17)'s turn-around."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    ax = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * ax + (1 - np.cos(angle)) * ax @ ax  # eq. (17): C(b_z, π)


def _pad_rows(
    y_by_alpha: list[np.ndarray], directions: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, str]]]:
    """Stack every (α, direction) as one row of points in corridor order, zero-padded; uniform weights."""
    n_max = max(len(y) for y in y_by_alpha)
    rows: list[tuple[int, str]] = [(a, d) for d in directions for a in range(len(y_by_alpha))]
    Y = np.zeros((len(rows), n_max, 3))
    w = np.zeros((len(rows), n_max))
    for r, (a, d) in enumerate(rows):
        y = y_by_alpha[a]
        n = len(y)
        # eq. (3): right pairs y_seg,i with z_{m+i-1}; left pairs y_seg,{N-i+1} with z_{m+i-1}
        Y[r, :n] = y if d == "right" else y[::-1]
        w[r, :n] = 1.0 / n  # weights summing to 1: f is a mean, comparable across α
    return Y, w, rows


def _costs(
    sig: Signature, Y: np.ndarray, w: np.ndarray, n_points: np.ndarray, fit: str
) -> tuple[np.ndarray, np.ndarray]:
    """f(m, α, direction) of eq. (3) for every row (α, direction) and every start index: shape (R, P);
    and the rows' centred, weighted points wᵢ ỹᵢ (R, n, 3) from which any candidate's S follows."""
    R, n_max, _ = Y.shape
    u = sig.subcell
    L = sig.z_nav.shape[0]
    P = L
    wv = w[..., None]
    y_bar = (wv * Y).sum(axis=1)
    Yt = (Y - y_bar[:, None, :]) * (w > 0)[..., None]
    Ywr = Yt * wv
    e_y = (Ywr * Yt).sum(axis=(1, 2))
    Yw = Ywr.transpose(0, 2, 1).reshape(R * 3, n_max)  # rows (r, i) over points n
    z_pad = np.vstack([sig.z_nav, np.zeros(((n_max - 1) * u + 1, 3))])
    zsq_pad = (z_pad * z_pad).sum(axis=1)
    f = np.empty((R, P))
    offsets = np.arange(n_max) * u
    for p0 in range(0, P, _CHUNK):
        p = np.arange(p0, min(P, p0 + _CHUNK))
        idx = p[None, :] + offsets[:, None]  # (n, Pc)
        Zf = z_pad[idx].reshape(n_max, -1)  # (n, Pc*3)
        S = (Yw @ Zf).reshape(R, 3, len(p), 3).transpose(0, 2, 1, 3)  # S[r,p] = Σ wᵢ ỹᵢ zᵢᵀ (Lemma 1)
        z_bar = (w @ Zf).reshape(R, len(p), 3)
        e_z = w @ zsq_pad[idx] - (z_bar * z_bar).sum(axis=2)
        cost = kabsch_cost(e_y[:, None], e_z, S) if fit == "full" else yaw_fit_cost(e_y[:, None], e_z, S)
        f[:, p0 : p0 + len(p)] = cost
    span = (n_points - 1) * u + 1
    f[np.arange(P)[None, :] > (L - span)[:, None]] = np.inf
    f[np.isnan(f)] = np.inf  # windows over a missing cell
    return f, Ywr


def _fit_one(sig: Signature, y_corridor: np.ndarray, first: int, fit: str) -> tuple[np.ndarray, np.ndarray]:
    """C and h of Lemma 1 (or the yaw-only fit) for one candidate, uniform weights."""
    n = len(y_corridor)
    z = sig.z_nav[first + np.arange(n) * sig.subcell]
    y_bar = y_corridor.mean(axis=0)
    z_bar = z.mean(axis=0)
    S = (y_corridor - y_bar).T @ (z - z_bar) / n  # Σ wᵢ ỹᵢ z̃ᵢᵀ
    if fit == "full":
        U, _, Vt = np.linalg.svd(S)
        D = np.diag([1.0, 1.0, -1.0 if np.linalg.det(U @ Vt) < 0 else 1.0])
        C = U @ D @ Vt  # Lemma 1, transpose fixed
    else:
        psi = np.arctan2(S[1, 0] - S[0, 1], S[0, 0] + S[1, 1])
        c, s_ = np.cos(psi), np.sin(psi)
        C = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return C, y_bar - C @ z_bar


def search(
    sig: Signature,
    y_by_alpha: list[np.ndarray],
    alphas: np.ndarray,
    bz: np.ndarray,
    settings: LocalizerSettings,
    directions: tuple[str, ...] = DIRECTIONS,
    prior: np.ndarray | None = None,
) -> Match | None:
    """Minimise f̄ (eq. (7)) over start positions, α values and ``directions``: eq. (14) with both
    directions, eq. (21) with one.  Returns None when no candidate fits (segment longer than the
    corridor, or every candidate gated out).

    Parameters
    ----------
    y_by_alpha : list of ndarray, each (n_a, 3)
        The segment resampled at spacing G for each α (walking order), body frame (or levelled frame
        when ``settings.fit == 'yaw'``, in which case b_z must be e_z).
    alphas : ndarray, shape (A,)
    bz : ndarray, shape (3,)
        Up direction in the frame of ``y_by_alpha`` (eq. (5)).
    prior : ndarray, shape (L,), optional
        Tracking mode: ((x − μ) / σ)² of a Gaussian prior over the segment's *walking start* at each fine
        index; it is scaled to f's units and added to f before the minimisation.
    """
    n_points = np.array([len(y) for y in y_by_alpha])
    keep = n_points >= 2
    if not keep.any():
        return None
    y_by_alpha = [y for y, k in zip(y_by_alpha, keep, strict=True) if k]
    alphas = np.asarray(alphas)[keep]
    n_points = n_points[keep]
    Y, w, rows = _pad_rows(y_by_alpha, directions)
    row_n = np.array([n_points[a] for a, _ in rows])
    f, Ywr = _costs(sig, Y, w, row_n, settings.fit)
    if prior is not None:
        # Tracking: f is a mean squared residual whose value at the truth is ~3σ² (σ = per-axis noise),
        # so -log-likelihood ≈ (3n/2) f / f_min; adding ½ z² of the Gaussian prior and scaling back to
        # f's units gives f + f_min / (3n) · z².
        finite = f[np.isfinite(f)]
        if finite.size:
            f_min = max(float(finite.min()), 1e-12)
            n_eff = np.maximum(row_n * settings.track_independence, 1.0)
            f = f + (f_min / (3.0 * n_eff))[:, None] * _prior_by_first_index(prior, rows, row_n, sig.subcell)
    excl = max(1, int(np.ceil(settings.exclusion_m / sig.cell_length_m * sig.subcell)))
    best, p1, f1, f2 = _best_gated(sig, f, Ywr, bz, excl, settings)
    if best < 0:
        return None
    a, d = rows[best]
    alpha = float(alphas[a])
    n = int(row_n[best])
    y_corr = Y[best, :n]
    C, h = _fit_one(sig, y_corr, p1, settings.fit)
    g = float(confidence(f1, f2, settings))
    left_m = float(sig.position_m(p1))
    right_m = left_m + (n - 1) * sig.cell_length_m
    start_m, end_m = (left_m, right_m) if d == "right" else (right_m, left_m)
    same_dir = [r for r, (_, dd) in enumerate(rows) if dd == d]
    landscape = np.min(f[same_dir], axis=0)
    y_walk = y_by_alpha[a]
    z_walk = sig.z_nav[p1 + np.arange(n) * sig.subcell]
    if d == "left":
        z_walk = z_walk[::-1]
    return Match(
        alpha, d, int(p1), start_m, end_m, n, float(f1), float(f2), g, C, h, y_walk, z_walk, landscape
    )


def _prior_by_first_index(
    prior: np.ndarray, rows: list[tuple[int, str]], row_n: np.ndarray, u: int
) -> np.ndarray:
    """Shift a prior over walking-start indices to the first (leftmost) index of each row's window."""
    L = prior.shape[0]
    out = np.empty((len(rows), L))
    for r, (_, d) in enumerate(rows):
        if d == "right":
            out[r] = prior
        else:
            shift = (row_n[r] - 1) * u  # a leftward walk starts at the window's right end
            idx = np.arange(L) + shift
            out[r] = np.where(idx < L, prior[np.minimum(idx, L - 1)], np.inf)
    return out


def _best_gated(
    sig: Signature, f: np.ndarray, Ywr: np.ndarray, bz: np.ndarray, excl: int, settings: LocalizerSettings
) -> tuple[int, int, float, float]:
    """The minimisation of f̄ (eq. (7)) over all rows (α, direction) and start indices, and f̄₂ of eq. (8).

    Returns (row, index, f̄₁, f̄₂); row = -1 when every candidate is gated out.  Candidates are visited
    in order of increasing f and the gate's rotations computed lazily: usually one batch holding the
    best candidates overall and the best far ones of the leading row settles both f̄₁ and f̄₂.
    """
    R, P = f.shape
    flat = f.ravel()
    order = np.argsort(flat, kind="stable")
    n_finite = int(np.isfinite(flat).sum())
    if n_finite == 0:
        return -1, -1, np.inf, np.inf
    order = order[:n_finite]
    gate = settings.fit == "full"

    def far_in_row(row: int, idx: int) -> np.ndarray:
        row_f = f[row]
        ro = np.argsort(row_f, kind="stable")
        return ro[np.isfinite(row_f[ro]) & (np.abs(ro - idx) > excl)]

    lead_row, lead_idx = divmod(int(order[0]), P)
    far = far_in_row(lead_row, lead_idx)
    if not gate:
        return (
            lead_row,
            lead_idx,
            float(f[lead_row, lead_idx]),
            float(f[lead_row, far[0]]) if far.size else np.inf,
        )

    # One batch: the 16 best overall and the 16 best far candidates of the leading row.
    top = order[:16]
    far16 = far[:16]
    rows = np.concatenate([top // P, np.full(far16.size, lead_row)])
    idx = np.concatenate([top % P, far16])
    ok = _gate_pairs(sig, Ywr[rows], idx, bz, settings.gamma1)
    ok_top, ok_far = ok[: top.size], ok[top.size :]
    if ok_top[0]:
        if ok_far.any():
            return (
                lead_row,
                lead_idx,
                float(f[lead_row, lead_idx]),
                float(f[lead_row, far16[int(np.argmax(ok_far))]]),
            )
        if far.size <= 16:
            return lead_row, lead_idx, float(f[lead_row, lead_idx]), np.inf
    # General case: walk the global order in growing batches, then the winning row's far candidates.
    best_row = best_idx = -1
    lo, batch = 0, 16
    while lo < n_finite and best_row < 0:
        cand = order[lo : lo + batch]
        ok = ok_top if lo == 0 else _gate_pairs(sig, Ywr[cand // P], cand % P, bz, settings.gamma1)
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
        ok = _gate_pairs(sig, Ywr[np.full(cand.size, best_row)], cand, bz, settings.gamma1)
        if ok.any():
            return best_row, best_idx, f1, float(f[best_row, cand[int(np.argmax(ok))]])
        lo, batch = lo + batch, batch * 4
    return best_row, best_idx, f1, np.inf


def _gate_pairs(
    sig: Signature, Ywr: np.ndarray, first: np.ndarray, bz: np.ndarray, gamma1: float
) -> np.ndarray:
    """Eq. (7) for K candidates given their rows' weighted centred points Ywr (K, n, 3) and first indices
    (K,): keep those whose fitted C keeps the vertical, b_zᵀ C e_z > γ1."""
    n_max = Ywr.shape[1]
    idx = np.minimum(first[:, None] + np.arange(n_max) * sig.subcell, sig.z_nav.shape[0] - 1)  # (K, n)
    z = np.nan_to_num(sig.z_nav[idx])
    S = np.einsum("kni,knj->kij", Ywr, z)  # Σ wᵢ ỹᵢ zᵢᵀ (z needs no centring: Σ wᵢ ỹᵢ = 0)
    U, _, Vt = np.linalg.svd(S)
    v = Vt[:, :, 2].copy()
    v[:, 2] *= np.where(np.linalg.det(S) < 0, -1.0, 1.0)  # diag(1, 1, det(U Vᵀ)) of Lemma 1
    Cez = np.einsum("kij,kj->ki", U, v)  # C e_z = U D Vᵀ e_z
    return Cez @ bz > gamma1  # eq. (7), with cos θ = b_zᵀ C e_z of eq. (6)
