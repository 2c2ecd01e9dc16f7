"""The segment search: the cost f of eq. (3) over all cells, α values and directions, the attitude gate
(7), the confidence g (8), and the minimisations (14) and (21).

All candidates of one segment — every start position × α × direction — are evaluated as one batch:
the segment's resampled points for each α are padded to a common length with zero weights, so the
weighted cross-covariances S of Lemma 1 for all candidates come out of one matrix product, and the
optimal cost of each from :func:`localizer.kabsch.kabsch_cost` (closed-form singular values).  Only the
few best candidates of each (α, direction) need their rotation C, for the gate of eq. (7).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from .kabsch import axis_cosine_of, compiled, kabsch, trace_terms, yaw_fit
from .settings import Fit, MatchSettings, MissingCells


class Direction(StrEnum):
    """Which way a segment is walked along the corridor (the value is its display text)."""

    RIGHT = "right"
    """Towards increasing cells."""
    LEFT = "left"
    """Towards decreasing cells."""

    @property
    def sign(self) -> float:
        """+1 walking right, −1 walking left (the sign of d position / d distance walked)."""
        return 1.0 if self is Direction.RIGHT else -1.0


DIRECTIONS = (Direction.RIGHT, Direction.LEFT)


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

    part : ndarray of int, shape (L,), or None
        On a floor (:func:`floor_signature`): the corridor each fine sample belongs to.  The corridors'
        signatures lie back to back on one line of "global" positions; no window runs across a
        corridor's end, and :mod:`localizer.floor_localize` turns global positions back into
        (corridor, metres along it).
    graph : FloorGraph or None
        On a floor: what the tracking prior needs to measure distances through junctions.

    The search keeps its gathered signature windows in a private cache on the object: do not modify
    ``z_nav`` in place after the first search.
    """

    z_nav: np.ndarray
    cell_length_m: float
    subcell: int
    n_cells: int
    lead: int = 0
    part: np.ndarray | None = None
    graph: FloorGraph | None = None
    _cache: dict[object, np.ndarray] = field(default_factory=dict, init=False, repr=False)

    def position_m(self, k: np.ndarray | int) -> np.ndarray:
        """Position along the corridor of fine sample k (metres from the edge of cell 1)."""
        return (0.5 + (np.asarray(k) - self.lead) / self.subcell) * self.cell_length_m

    def cell_of(self, position_m: np.ndarray | float) -> np.ndarray:
        """1-based cell containing a position, clipped to the corridor."""
        cell = np.floor(np.asarray(position_m) / self.cell_length_m).astype(np.int64) + 1
        return np.clip(cell, 1, self.n_cells)


@dataclass(frozen=True, eq=False)
class FloorGraph:
    """The corridors of a floor signature on its global line, and the junctions between them.

    ``offset_m[c]`` is the global position of corridor c's 0 m (so metres along c = global − offset);
    ``length_m[c]`` its length; ``links[c]`` the junctions on it as (metres along c, other corridor,
    metres along the other corridor)."""

    offset_m: np.ndarray
    length_m: np.ndarray
    links: tuple[tuple[tuple[float, int, float], ...], ...]
    heading_rad: np.ndarray | None = None
    """(L,) the heading on the plan (rad) of walking right at each fine sample, or None (unknown)."""

    def distance_m(self, sig: Signature, corridor: int, s_m: float) -> np.ndarray:
        """Walking distance (m) from metres ``s_m`` along ``corridor`` to every fine sample of the signature:
        the shortest way over the floor's graph — along the corridor itself, or through any number of
        junctions (∞ on a corridor no junction leads to)."""
        assert sig.part is not None
        x = sig.position_m(np.arange(sig.z_nav.shape[0])) - self.offset_m[sig.part]  # metres along own part
        d = np.where(sig.part == corridor, np.abs(x - s_m), np.inf)
        if not self.paths.nodes:
            return d
        c_node, at_node = self.paths.arrays
        first = np.where(c_node == corridor, np.abs(at_node - s_m), np.inf)  # to a link point on it
        return self._through_links(sig, x, d, first, self.paths.between)

    def distance_ahead_m(
        self, sig: Signature, corridor: int, s_m: float, ahead: int, behind_m: float
    ) -> np.ndarray:
        """:meth:`distance_m` for a walker heading ``ahead`` (+1: towards increasing metres) along
        ``corridor`` from ``s_m`` who has not turned round: along the corridor only forward (and up to
        ``behind_m`` back: where the walker is known to that much), onto another corridor only through
        the junctions ahead, and from there never back onto ``corridor`` (a walk that comes back to it
        has turned round, or all the way round a block: ``tracking.TURNED_ROUND_DEG``)."""
        assert sig.part is not None
        x = sig.position_m(np.arange(sig.z_nav.shape[0])) - self.offset_m[sig.part]  # metres along own part
        forward = ahead * (x - s_m) >= -behind_m
        d = np.where((sig.part == corridor) & forward, np.abs(x - s_m), np.inf)
        if not self.paths.nodes:
            return d
        c_node, at_node = self.paths.arrays
        entry = (c_node == corridor) & (ahead * (at_node - s_m) >= -behind_m)
        first = np.where(entry, np.abs(at_node - s_m), np.inf)
        return self._through_links(sig, x, d, first, self.paths.without(corridor), leave_out=corridor)

    def _through_links(
        self,
        sig: Signature,
        x: np.ndarray,
        d: np.ndarray,
        first: np.ndarray,
        between: np.ndarray,
        leave_out: int | None = None,
    ) -> np.ndarray:
        """``d`` (walking distances to every fine sample, x its metres along its own corridor) lowered by
        the ways through the junctions: ``first[k]`` to link point k, then the shortest way on (``between``)
        to every link point, then along that link point's corridor — but not along ``leave_out``'s."""
        c_node, at_node = self.paths.arrays
        reach = np.min(first[:, None] + between, axis=0) if np.isfinite(first).any() else first
        if leave_out is not None:
            reach = np.where(c_node == leave_out, np.inf, reach)
        for k in np.flatnonzero(np.isfinite(reach)):
            on = sig.part == c_node[k]
            d[on] = np.minimum(d[on], reach[k] + np.abs(x[on] - at_node[k]))
        return d

    @functools.cached_property
    def paths(self) -> LinkPaths:
        """The shortest ways between the junctions' link points (computed once per graph)."""
        return LinkPaths.of(self.links)

    def between_m(self, a: tuple[int, float], b: tuple[int, float]) -> float:
        """Walking distance (m) between two places (corridor, metres along it) over the floor's graph."""
        return self.paths.between_m(a, b)


@dataclass(frozen=True, eq=False)
class LinkPaths:
    """The link points (corridor, metres along it) of a floor's junctions and the shortest walking
    distance between each pair: along a corridor between its link points, 0 across a junction."""

    nodes: list[tuple[int, float]]
    between: np.ndarray

    @functools.cached_property
    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The link points' corridors and metres along them, as arrays."""
        return np.array([c for c, _ in self.nodes]), np.array([a for _, a in self.nodes])

    @classmethod
    def of(cls, links: tuple[tuple[tuple[float, int, float], ...], ...]) -> LinkPaths:
        """From each corridor's junctions as (metres along it, other corridor, metres along the other),
        by Floyd–Warshall."""
        nodes = sorted({(c, float(at)) for c, ls in enumerate(links) for at, _, _ in ls})
        index = {n: i for i, n in enumerate(nodes)}
        n = len(nodes)
        D = np.full((n, n), np.inf)
        np.fill_diagonal(D, 0.0)
        for i, (c, a) in enumerate(nodes):
            for j, (c2, b) in enumerate(nodes):
                if c2 == c:
                    D[i, j] = abs(a - b)
        for c, ls in enumerate(links):
            for at, other, at_other in ls:
                i, j = index[(c, float(at))], index.get((other, float(at_other)), -1)
                if j >= 0:
                    D[i, j] = D[j, i] = 0.0
        for k in range(n):
            D = np.minimum(D, D[:, k : k + 1] + D[k : k + 1, :])
        return cls(nodes, D)

    @functools.lru_cache(maxsize=64)  # noqa: B019 (one per corridor of a floor, kept with the floor)
    def without(self, corridor: int) -> np.ndarray:
        """:attr:`between` over ways that never walk along ``corridor`` (they may cross it at a junction)."""
        n = len(self.nodes)
        D = np.full((n, n), np.inf)
        np.fill_diagonal(D, 0.0)
        for i, (c, a) in enumerate(self.nodes):
            for j, (c2, b) in enumerate(self.nodes):
                if c2 == c and c != corridor:
                    D[i, j] = abs(a - b)
        D[self.between == 0.0] = 0.0  # across a junction (and a node to itself)
        for k in range(n):
            D = np.minimum(D, D[:, k : k + 1] + D[k : k + 1, :])
        return D

    def between_m(self, a: tuple[int, float], b: tuple[int, float]) -> float:
        """Walking distance (m) between two places (corridor, metres along it), ∞ if unconnected."""
        (ca, sa), (cb, sb) = a, b
        best = abs(sa - sb) if ca == cb else np.inf
        for i, (ci, si) in enumerate(self.nodes):
            if ci != ca:
                continue
            for j, (cj, sj) in enumerate(self.nodes):
                if cj == cb:
                    best = min(best, abs(sa - si) + float(self.between[i, j]) + abs(sb - sj))
        return float(best)


def floor_signature(
    z_by_corridor: list[np.ndarray],
    cell_length_m: float,
    subcell: int,
    edge_cells: float,
    links: tuple[tuple[tuple[float, int, float], ...], ...],
    heading_of: Callable[[int, np.ndarray], np.ndarray] | None = None,
) -> Signature:
    """The corridors' per-cell signatures (each (N_c, 3), corridor frame) prepared like
    :func:`prepare_signature` and laid back to back on one line, with each fine sample's corridor;
    ``heading_of(c, s)``: corridor c's heading on the plan at metres ``s`` along it."""
    parts = [prepare_signature(z, cell_length_m, subcell, edge_cells) for z in z_by_corridor]
    u = parts[0].subcell
    lead = parts[0].lead
    sizes = np.array([p.z_nav.shape[0] for p in parts])
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    offset = first * cell_length_m / u  # global position of each part's 0 m: the parts share one lead
    z = np.vstack([p.z_nav for p in parts])
    part = np.repeat(np.arange(len(parts)), sizes)
    part.setflags(write=False)
    line = Signature(z, cell_length_m, u, int(sum(p.n_cells for p in parts)), lead, part)
    heading = None
    if heading_of is not None:
        along = line.position_m(np.arange(len(part))) - offset[part]
        heading = np.empty(len(part))
        for c in range(len(parts)):
            heading[part == c] = heading_of(c, along[part == c])
    length = np.array([z.shape[0] * cell_length_m for z in z_by_corridor])
    return replace(line, graph=FloorGraph(offset_m=offset, length_m=length, links=links, heading_rad=heading))


def _across_parts(sig: Signature, n_points: np.ndarray) -> np.ndarray | None:
    """(R, P) True where a window of n_points[r] points starting there would run across a corridor's end
    (a floor signature; None for a single corridor)."""
    if sig.part is None:
        return None
    L = sig.part.shape[0]
    last = np.minimum(np.arange(L)[None, :] + (np.asarray(n_points)[:, None] - 1) * sig.subcell, L - 1)
    return sig.part[last] != sig.part[None, :]


def prepare_signature(
    z_cells: np.ndarray, cell_length_m: float, subcell: int = 1, edge_cells: float = 0.5
) -> Signature:
    """Interpolate the per-cell signature (N, 3) to ``subcell`` samples per cell (Fig. 13's linear rule);
    for subcell > 1 also hold the end values over ``edge_cells`` of a cell beyond the outer centres."""
    z_cells = np.asarray(z_cells, dtype=np.float64)
    n = z_cells.shape[0]
    if subcell == 1 or n == 0:
        return Signature(z_cells.copy(), cell_length_m, 1, n)
    lead = int(round(edge_cells * subcell))
    if n == 1:  # one centre, nothing to interpolate: held over the edges like any corridor's end cells
        return Signature(np.repeat(z_cells, 1 + 2 * lead, axis=0), cell_length_m, subcell, 1, lead)
    k = np.arange((n - 1) * subcell + 1) / subcell
    lo = np.minimum(np.floor(k).astype(int), n - 2)
    frac = (k - lo)[:, None]
    # a missing cell's NaN spreads to the samples between it and its neighbours, not to their centres
    z = np.where(frac < 1, (1 - frac) * z_cells[lo], 0.0) + np.where(frac > 0, frac * z_cells[lo + 1], 0.0)
    z = np.vstack([np.repeat(z[:1], lead, axis=0), z, np.repeat(z[-1:], lead, axis=0)])
    return Signature(z, cell_length_m, subcell, n, lead)


@dataclass(frozen=True, eq=False)
class Match:
    """The best placement of one segment, with its diagnostics.

    Attributes
    ----------
    alpha : float
        α* of the best candidate.
    direction : Direction
        RIGHT (walking towards increasing cells) or LEFT.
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
    direction: Direction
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


def confidence(f1: np.ndarray | float, f2: np.ndarray | float, s: MatchSettings) -> np.ndarray:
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


@dataclass(frozen=True, eq=False)
class _Rows:
    """How a segment's α values and directions become rows of one batch (depends only on the lengths).

    Row r = (α index, direction), directions outermost, so each direction's rows are one block.
    """

    rows: tuple[tuple[int, Direction], ...]
    n: np.ndarray  # (R,) points per row
    gather: np.ndarray  # (R, n_max) index into the concatenated points, walking order turned to corridor
    # order (eq. (3): right pairs y_seg,i with z_{m+i-1}; left pairs y_seg,{N-i+1} with z_{m+i-1}); padding
    # points index a zero row appended at the end
    w: np.ndarray  # (R, n_max) weights 1/n summing to 1 (f is a mean, comparable across α); 0 = padding
    real: np.ndarray  # (R, n_max, 1) w > 0


@functools.lru_cache(maxsize=256)
def _row_layout(lengths: tuple[int, ...], directions: tuple[Direction, ...]) -> _Rows:
    rows = tuple((a, d) for d in directions for a in range(len(lengths)))
    n_max = max(lengths)
    starts = np.cumsum((0,) + lengths)
    gather = np.full((len(rows), n_max), starts[-1])
    w = np.zeros((len(rows), n_max))
    for r, (a, d) in enumerate(rows):
        n = lengths[a]
        k = np.arange(n)
        gather[r, :n] = starts[a] + (k if d == Direction.RIGHT else k[::-1])
        w[r, :n] = 1.0 / n
    n_row = np.array([lengths[a] for a, _ in rows])
    real = (w > 0)[..., None]
    for arr in (gather, w, n_row, real):
        arr.setflags(write=False)
    return _Rows(rows, n_row, gather, w, real)


@functools.lru_cache(maxsize=256)
def _past_the_end(n_row: tuple[int, ...], subcell: int, length: int) -> np.ndarray:
    """(R, L) True where a row's window, starting there, would run past the signature's last sample."""
    span = (np.array(n_row) - 1) * subcell + 1
    out = np.arange(length)[None, :] > (length - span)[:, None]
    out.setflags(write=False)
    return out


def _pad_rows(y_by_alpha: list[np.ndarray], directions: tuple[Direction, ...]) -> tuple[np.ndarray, _Rows]:
    """Stack every (α, direction) as one row of points in corridor order, zero-padded (Y, shape (R, n, 3));
    the rows, their lengths and uniform weights in the layout."""
    layout = _row_layout(tuple(len(y) for y in y_by_alpha), tuple(directions))
    Y = np.concatenate([*y_by_alpha, np.zeros((1, 3))], dtype=np.float64)[layout.gather]
    return Y, layout


@dataclass(frozen=True, eq=False)
class _Costs:
    """f of eq. (3) for every candidate, and what the gate (7) needs."""

    f: np.ndarray  # (R, P), ∞ where the window leaves the corridor or covers a missing cell
    Ywr: np.ndarray  # (R, n, 3) the rows' centred, weighted points wᵢ ỹᵢ: any candidate's S follows
    cos_up: np.ndarray | None  # (R, P) b_zᵀ C e_z of eq. (6) in closed form ('full' fit only)
    sure: np.ndarray | None  # (R, P) where that closed form settles the gate; elsewhere an SVD decides
    over_missing: np.ndarray | None  # (R, P) windows with a point on a missing cell; None: no cell missing


_CANDIDATES_PER_CHUNK = 1 << 17  # rows × start positions per matrix product: bounds memory for long corridors
_WINDOW_BLOCK = 2048  # start positions per matrix product on a signature too long for one
_SETTLE_BATCH = 64  # candidates whose gate (7) is decided at a time, least f first (doubling)
_LAZY_GATE_CANDIDATES = 50_000  # above this many candidates the gate is decided only where needed
_CACHED_WINDOWS = 1 << 21  # largest gathered-window array kept on a Signature (floats)
_GAP_SQ_MIN = 1e-6  # (σ₂ + σ̃₃)² / σ₁² below which the closed-form gate is not trusted (error ~1e-10 above)
_DET_SQ_MIN = 1e-12  # (det S)² / σ₁⁶ below which the sign of det S is rounding noise
_GATE_MARGIN = 1e-6  # |b_zᵀ C e_z − γ1| below which an SVD decides, ≫ the closed form's error


def _windows(sig: Signature, n_max: int, p0: int, p1: int) -> np.ndarray:
    """The signature under every window: Zf[k, j, p − p0] = (z_x, z_y, z_z, |z|²)[j] at fine index p + k·u,
    shape (n_max, 4, p1 − p0), zero past the corridor's end — point-major, so that one matrix product
    (:func:`_costs`) takes all of them.  Cached on the signature when the windows of all start positions
    are asked for (the same signature is searched for every segment of a walk)."""
    u = sig.subcell
    L = sig.z_nav.shape[0]
    whole = p0 == 0 and p1 == L
    cached = sig._cache.get("windows")
    if whole and cached is not None and cached.shape[0] >= n_max:
        return cached[:n_max]
    block = sig._cache.get(("block", p0, p1))
    if block is not None and block.shape[0] >= n_max:
        return block[:n_max]  # the first axis: a contiguous slice
    # Missing cells (NaN) are zeroed here, so that a padded point of weight 0 adds nothing; the windows
    # over a missing cell are ruled out by `_over_missing` instead.
    z_pad = np.vstack([np.nan_to_num(sig.z_nav), np.zeros(((n_max - 1) * u + 1, 3))])
    z4 = np.empty((4, z_pad.shape[0]))
    z4[:3] = z_pad.T
    z4[3] = (z_pad * z_pad).sum(axis=1)
    Zf = np.ascontiguousarray(
        z4[:, np.arange(p0, p1)[None, :] + (np.arange(n_max) * u)[:, None]].transpose(1, 0, 2)
    )
    if whole and Zf.size <= _CACHED_WINDOWS:
        sig._cache["windows"] = Zf
    elif not whole and 4 * n_max * L <= _CACHED_WINDOWS:  # a long signature's blocks (fixed bounds)
        sig._cache[("block", p0, p1)] = Zf
    return Zf


@compiled
def _candidate_costs(
    M: np.ndarray,
    e_y: np.ndarray,
    span: np.ndarray,
    part: np.ndarray,
    p0: int,
    full: bool,
    eager: bool,
    b: tuple[float, float, float],
    gamma1: float,
    limits: tuple[float, float, float],
    f: np.ndarray,
    cos_up: np.ndarray,
    sure: np.ndarray,
) -> None:
    """f of eq. (3) (its minimum over C and h, eq. (9)) for every candidate of the block of start positions
    p0, p0 + 1, … whose window products are M (:func:`_costs`); ∞ where the window runs past the
    signature's end (its fine span ``span[r]`` samples) or across a corridor's end (``part``, the corridor
    of each fine sample).

    With ``eager`` also cos θ = b_zᵀ C e_z of eq. (6), and ``sure``: where that closed form settles the gate
    (7) exactly as :func:`_gate_pairs`' SVD would.  Not where C is nearly not unique (σ₂ + σ̃₃ ≈ 0: the
    closed form loses digits), nor where det S is rounding noise (rank-deficient S, e.g. rows of 3 points:
    the closed form's signed σ₃ is then the noise's, while the SVD takes diag(1, 1, det(U Vᵀ)) of
    Lemma 1), nor within a margin of γ1: ``limits`` = (_GAP_SQ_MIN, _DET_SQ_MIN, _GATE_MARGIN), passed in
    because a compiled function keeps module constants as they were when it was compiled.

    Compiled, one pass of about a hundred operations per candidate.  The outputs are indexed from 0 at
    p0 and must be contiguous: a strided or offset output takes the loop 2.4× as long.
    """
    b0, b1, b2 = b
    gap_sq_min, det_sq_min, gate_margin = limits
    for r in range(M.shape[1]):
        ey = e_y[r]
        for k in range(M.shape[3]):
            s00, s01, s02 = M[0, r, 0, k], M[0, r, 1, k], M[0, r, 2, k]
            s10, s11, s12 = M[1, r, 0, k], M[1, r, 1, k], M[1, r, 2, k]
            s20, s21, s22 = M[2, r, 0, k], M[2, r, 1, k], M[2, r, 2, k]
            zb0, zb1, zb2 = M[3, r, 0, k], M[3, r, 1, k], M[3, r, 2, k]
            e_z = M[3, r, 3, k] - (zb0 * zb0 + zb1 * zb1 + zb2 * zb2)
            if not full:  # yaw_fit_cost: tr(R_z(ψ)ᵀ S) ≤ |(S_xx + S_yy, S_yx − S_xy)| + S_zz
                cost = ey + e_z - 2.0 * (math.hypot(s00 + s11, s10 - s01) + s22)
                f[r, k] = np.inf if cost != cost else (0.0 if cost < 0.0 else cost)
                continue
            trace, mu1, rest, frob, det_s, a02, a12, a22 = trace_terms(
                s00, s01, s02, s10, s11, s12, s20, s21, s22
            )
            cost = ey + e_z - 2.0 * trace  # eq. (9)'s minimum (kabsch_cost)
            f[r, k] = np.inf if cost != cost else (0.0 if cost < 0.0 else cost)
            if eager:
                up = axis_cosine_of(
                    s00, s01, s02, s10, s11, s12, s20, s21, s22, trace, frob, det_s, a02, a12, a22, b0, b1, b2
                )
                cos_up[r, k] = up
                sure[r, k] = (
                    rest > gap_sq_min * mu1
                    and det_s * det_s > det_sq_min * (mu1 * mu1 * mu1)
                    and abs(up - gamma1) > gate_margin
                )
    # the windows that do not fit, in a loop of their own (the test in the loop above took it 1.4-2x as long)
    L = part.shape[0]
    for r in range(M.shape[1]):
        for k in range(M.shape[3]):
            last = p0 + k + span[r] - 1
            if last >= L or part[p0 + k] != part[last]:
                f[r, k] = np.inf
                if eager:
                    cos_up[r, k] = np.nan
                    sure[r, k] = False


def _costs(sig: Signature, Y: np.ndarray, layout: _Rows, fit: Fit, bz: np.ndarray, gamma1: float) -> _Costs:
    """f(m, α, direction) of eq. (3) for every row (α, direction) and every start index, shape (R, P), and
    (fit 'full') the attitude b_zᵀ C e_z of each candidate's fitted rotation for the gate (7)."""
    R, n_max, _ = Y.shape
    u = sig.subcell
    L = sig.z_nav.shape[0]
    P = L
    w = layout.w
    wv = w[..., None]
    y_bar = (wv * Y).sum(axis=1)
    Yt = (Y - y_bar[:, None, :]) * layout.real
    Ywr = Yt * wv
    e_y = (Ywr * Yt).sum(axis=(1, 2))
    # Component-major rows (x, y, z, 1) of wᵢ ỹᵢ and wᵢ: one matrix product with the windows gives, for
    # every candidate, S = Σ wᵢ ỹᵢ zᵢᵀ (Lemma 1; z needs no centring as Σ wᵢ ỹᵢ = 0), z̄ and mean |z|².
    # (One 2-D product, (4R × n) · (n × 4P): numpy's broadcast batched matmul does not reach BLAS.)
    Q = np.empty((4, R, n_max))
    Q[:3] = Ywr.transpose(2, 0, 1)
    Q[3] = w
    Q2 = Q.reshape(4 * R, n_max)
    f = np.empty((R, P))
    gate = fit == Fit.FULL
    # The gate (7): in closed form for every candidate (eager), or — on a large batch, where that costs
    # more than deciding the few that could be the answer by an SVD (_first_passing) — left open: no
    # candidate is then known to pass yet (sure False but where _masked_costs fits C itself).
    eager = gate and R * P <= _LAZY_GATE_CANDIDATES
    cos_up = (np.empty((R, P)) if eager else np.full((R, P), np.nan)) if gate else None
    sure = (np.empty((R, P), dtype=bool) if eager else np.zeros((R, P), dtype=bool)) if gate else None
    chunk = max(1, _CANDIDATES_PER_CHUNK // R)
    if chunk < P:  # blocks of fixed bounds, so that their windows are gathered once per signature
        chunk = _WINDOW_BLOCK
    b = (float(bz[0]), float(bz[1]), float(bz[2]))
    limits = (float(_GAP_SQ_MIN), float(_DET_SQ_MIN), float(_GATE_MARGIN))
    span = (layout.n - 1) * u + 1  # fine samples under each row's window
    part = sig.part if sig.part is not None else np.zeros(L, dtype=np.int64)
    cos_out = cos_up if cos_up is not None else np.empty((0, 0))
    sure_out = sure if sure is not None else np.empty((0, 0), dtype=bool)
    for p0 in range(0, P, chunk):
        p1 = min(P, p0 + chunk)
        Zf = _windows(sig, n_max, p0, p1)
        M = (Q2 @ Zf.reshape(n_max, -1)).reshape(
            4, R, 4, p1 - p0
        )  # M[i, :, j] = Σ wᵢ (ỹᵢ, 1)[i] (z, |z|²)[j]
        if p1 - p0 == P:  # one block: straight into the results
            _candidate_costs(M, e_y, span, part, p0, gate, eager, b, gamma1, limits, f, cos_out, sure_out)
        else:
            parts = (np.empty((R, p1 - p0)), np.empty((R, p1 - p0)), np.empty((R, p1 - p0), dtype=bool))
            _candidate_costs(M, e_y, span, part, p0, gate, eager, b, gamma1, limits, *parts)
            f[:, p0:p1] = parts[0]
            if eager:
                cos_out[:, p0:p1], sure_out[:, p0:p1] = parts[1], parts[2]
    missing = _over_missing(sig, layout.n)
    if missing is not None:
        f[missing] = np.inf  # windows whose own points (not the padding) fall on a missing cell
    return _Costs(f, Ywr, cos_up, sure, missing)


def _masked_costs(
    sig: Signature, Y: np.ndarray, layout: _Rows, costs: _Costs, fit: Fit, bz: np.ndarray, min_surveyed: float
) -> _Costs:
    """``missing_cells='mask'``: the windows over a missing cell, which :func:`_costs` rules out, costed on
    their surveyed points only — Lemma 1 with weight 0 on the missing points (an SVD per window; they are
    few) — where at least ``min_surveyed`` of them (and 2) are surveyed; the gate (7) from the fitted C."""
    missing = costs.over_missing
    if missing is None:
        return costs
    u = sig.subcell
    L = sig.z_nav.shape[0]
    todo = missing & ~_past_the_end(tuple(layout.n), u, L)
    across = _across_parts(sig, layout.n)
    if across is not None:
        todo &= ~across
    if not todo.any():
        return costs
    f = costs.f.copy()
    cos_up = None if costs.cos_up is None else costs.cos_up.copy()
    sure = None if costs.sure is None else costs.sure.copy()
    surveyed = np.all(np.isfinite(sig.z_nav), axis=1)
    z0 = np.nan_to_num(sig.z_nav)
    for r in np.flatnonzero(todo.any(axis=1)):
        n = int(layout.n[r])
        ps = np.flatnonzero(todo[r])
        idx = ps[:, None] + np.arange(n)[None, :] * u  # (K, n), inside the signature (not past its end)
        w = surveyed[idx].astype(np.float64)
        enough = w.sum(axis=1) >= max(2.0, math.ceil(min_surveyed * n - 1e-9))
        if not enough.any():
            continue
        ps, idx, w = ps[enough], idx[enough], w[enough]
        a = np.broadcast_to(Y[r, :n], (len(ps), n, 3))
        if fit == Fit.FULL:
            C, _, cost = kabsch(a, z0[idx], w)
            assert cos_up is not None and sure is not None
            cos_up[r, ps] = C[:, :, 2] @ bz  # b_zᵀ C e_z of eq. (6)
            sure[r, ps] = True
        else:
            _, _, cost = yaw_fit(a, z0[idx], w)
        f[r, ps] = cost
    return replace(costs, f=f, cos_up=cos_up, sure=sure)


def _over_missing(sig: Signature, n_points: np.ndarray) -> np.ndarray | None:
    """(R, P) mask of windows with any of their n_points[r] points on a missing (NaN) signature sample,
    from running counts of missing samples along each residue class of the subcell stride; None if the
    signature has no gap."""
    u = sig.subcell
    L = sig.z_nav.shape[0]
    csum = sig._cache.get("missing_csum")
    if csum is None:
        bad = ~np.all(np.isfinite(sig.z_nav), axis=1)
        csum = np.zeros(L + u, dtype=np.int64)  # csum[u + k] = missing samples at k, k − u, k − 2u, …
        for r in range(u):
            csum[u + r :: u] = np.cumsum(bad[r::u])
        sig._cache["missing_csum"] = csum
    if not csum.any():
        return None
    p = np.arange(L)
    last = np.minimum(p[None, :] + (np.asarray(n_points)[:, None] - 1) * u, L - 1)  # (R, P)
    return (csum[u + last] - csum[p[None, :]]) > 0


def _fit_one(sig: Signature, y_corridor: np.ndarray, first: int, fit: Fit) -> tuple[np.ndarray, np.ndarray]:
    """C and h of Lemma 1 (or the yaw-only fit) for one candidate, uniform weights."""
    n = len(y_corridor)
    z = sig.z_nav[first : first + (n - 1) * sig.subcell + 1 : sig.subcell]
    y_bar = y_corridor.sum(axis=0) / n  # the means
    z_bar = z.sum(axis=0) / n
    S = (y_corridor - y_bar).T @ (z - z_bar) / n  # Σ wᵢ ỹᵢ z̃ᵢᵀ
    if fit == Fit.FULL:
        U, _, Vt = np.linalg.svd(S)
        (a, b, c), (d, e, f), (g, h, i) = (U @ Vt).tolist()  # det(U Vᵀ) = ±1
        if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
            U = U * np.array([1.0, 1.0, -1.0])
        C = U @ Vt  # Lemma 1, transpose fixed: U diag(1, 1, det(U Vᵀ)) Vᵀ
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
    settings: MatchSettings,
    directions: tuple[Direction, ...] = DIRECTIONS,
    prior: np.ndarray | None = None,
    prior_at: str = "start",
    prior_independence: float = 0.25,
    allowed: np.ndarray | None = None,
    min_points: int = 2,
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
        Tracking mode: ((x − μ) / σ)² of a Gaussian prior over the segment's walking start (``prior_at``
        'start') or walking end ('end') at each fine index; it is scaled to f's units and added to f
        before the minimisation.
    prior_independence : float
        Fraction of the segment's points counted as independent when the prior meets the cost
        (``TrackingSettings.track_independence``).
    allowed : ndarray of bool, shape (n_corridors, len(directions)) or (L, len(directions)), optional
        On a floor: which (corridor, direction) pairs — or (first index, direction) pairs — may be matched
        (the floor's direction test).
    min_points : int
        α rows resampled to fewer points are not matched (the initialisation's ``min_points``: a segment
        long enough at α_max is otherwise matched at a low α on 3-4 points, which fit almost anything).
    """
    lengths = [len(y) for y in y_by_alpha]
    need = max(2, min_points)
    if min(lengths) < need:
        keep = [n >= need for n in lengths]
        if not any(keep):
            return None
        y_by_alpha = [y for y, k in zip(y_by_alpha, keep, strict=True) if k]
        alphas = np.asarray(alphas)[np.array(keep)]
    Y, layout = _pad_rows(y_by_alpha, directions)
    rows, row_n = layout.rows, layout.n
    costs = _costs(sig, Y, layout, settings.fit, bz, settings.gamma1)
    if settings.missing_cells == MissingCells.MASK:
        costs = _masked_costs(sig, Y, layout, costs, settings.fit, bz, settings.mask_min_surveyed)
    f = costs.f
    if allowed is not None and sig.part is not None:
        allowed = np.asarray(allowed, dtype=bool)
        ok = allowed if allowed.shape[0] == len(sig.part) else allowed[sig.part]  # (L, n_directions)
        f = np.where(ok[:, [directions.index(d) for _, d in rows]].T, f, np.inf)
    if prior is not None:
        # Tracking: f is a mean squared residual whose value at the truth is ~3σ² (σ = per-axis noise),
        # so -log-likelihood ≈ (3n/2) f / f_min; adding ½ z² of the Gaussian prior and scaling back to
        # f's units gives f + f_min / (3n) · z².
        finite = f[np.isfinite(f)]
        if finite.size:
            f_min = max(float(finite.min()), 1e-12)
            n_eff = np.maximum(row_n * prior_independence, 1.0)
            f = f + (f_min / (3.0 * n_eff))[:, None] * _prior_by_first_index(
                prior, rows, row_n, sig.subcell, prior_at
            )
    # f̄₂ is the best candidate *more than* exclusion_m from the best one (docs/algorithm.md): the fine
    # samples within exclusion_m of it, |k − best| · G / subcell <= exclusion_m, are left out
    excl = int(math.floor(settings.exclusion_m * sig.subcell / sig.cell_length_m + 1e-9))
    best, p1, f1, f2 = _best_gated(sig, f, costs, bz, excl, settings)
    if best < 0:
        return None
    a, d = rows[best]
    alpha = float(alphas[a])
    n = int(row_n[best])
    y_corr = Y[best, :n]
    z_win = sig.z_nav[p1 + np.arange(n) * sig.subcell]
    if np.all(np.isfinite(z_win)):
        C, h = _fit_one(sig, y_corr, p1, settings.fit)
    else:  # a masked window: its surveyed points only
        w = np.all(np.isfinite(z_win), axis=1).astype(np.float64)
        C, h, _ = (kabsch if settings.fit == Fit.FULL else yaw_fit)(y_corr, np.nan_to_num(z_win), w)
    g = _confidence_value(f1, f2, settings)
    left_m = float(sig.position_m(p1))
    right_m = left_m + (n - 1) * sig.cell_length_m
    start_m, end_m = (left_m, right_m) if d == Direction.RIGHT else (right_m, left_m)
    n_alpha = len(y_by_alpha)
    block = directions.index(d) * n_alpha  # rows are grouped by direction
    landscape = np.min(f[block : block + n_alpha], axis=0)
    y_walk = y_by_alpha[a]
    z_walk = sig.z_nav[p1 + np.arange(n) * sig.subcell]
    if d == Direction.LEFT:
        z_walk = z_walk[::-1]
    return Match(alpha, Direction(d), int(p1), start_m, end_m, n, f1, f2, g, C, h, y_walk, z_walk, landscape)


def _confidence_value(f1: float, f2: float, s: MatchSettings) -> float:
    """:func:`confidence` for one candidate, in Python floats (numpy's per-call overhead dominates here)."""
    ratio = 0.0 if math.isinf(f2) else (f1 / f2 if f2 > 0 else 1.0)
    return s.a1 * math.exp(s.b1 * f1) + s.a2 * math.exp(s.b2 * ratio)  # eq. (8)


def _prior_by_first_index(
    prior: np.ndarray, rows: tuple[tuple[int, Direction], ...], row_n: np.ndarray, u: int, at: str = "start"
) -> np.ndarray:
    """Shift a prior over walking-start (or, ``at='end'``, walking-end) indices to the first (leftmost)
    index of each row's window."""
    L = prior.shape[0]
    # a leftward walk starts (a rightward one ends) at the window's right end, (n − 1)·u fine samples
    # after its first index
    far = Direction.LEFT if at == "start" else Direction.RIGHT
    shift = np.array([(row_n[r] - 1) * u if d == far else 0 for r, (_, d) in enumerate(rows)])
    padded = np.concatenate([np.asarray(prior, dtype=np.float64), np.full(int(shift.max()), np.inf)])
    return padded[shift[:, None] + np.arange(L)[None, :]]


def _first_passing(
    f: np.ndarray, ok: np.ndarray, unknown: np.ndarray, settle: Callable[[np.ndarray], np.ndarray]
) -> int:
    """Index of the least f among the candidates that pass the gate (ties: the lowest index), -1 if none.

    ``ok`` marks those known to pass, ``unknown`` those whose gate is still open to doubt; the doubtful
    ones that could come first are settled by ``settle(indices) -> passes`` (and marked in both arrays).
    """
    if f.size > _LAZY_GATE_CANDIDATES:
        return _first_passing_sorted(f, ok, unknown, settle)
    batch = _SETTLE_BATCH
    while True:
        g = np.where(ok | unknown, f, np.inf)
        k = int(np.argmin(g))
        if not np.isfinite(g[k]):
            return -1
        if ok[k]:
            return k
        bound = np.min(np.where(ok, f, np.inf))
        todo = np.flatnonzero(unknown & (g <= bound) & np.isfinite(g))
        if todo.size > batch:  # the least ones first (most searches stop at the first batch), doubling
            todo = todo[np.argpartition(f[todo], batch)[:batch]]
            batch *= 2
        ok[todo] = settle(todo)
        unknown[todo] = False


def _first_passing_sorted(
    f: np.ndarray, ok: np.ndarray, unknown: np.ndarray, settle: Callable[[np.ndarray], np.ndarray]
) -> int:
    """:func:`_first_passing` for a large batch whose gate is mostly open: the least candidates taken in
    order of f (then index), in doubling batches, their gates settled together — one partial sort
    instead of a pass over the whole batch per round."""
    idx = np.flatnonzero((ok | unknown) & np.isfinite(f))
    k = min(_SETTLE_BATCH, idx.size)
    while k > 0:
        least = idx if k >= idx.size else idx[np.argpartition(f[idx], k - 1)[:k]]
        least = least[np.lexsort((least, f[least]))]  # by f, ties by index
        doubt = least[unknown[least]]
        if doubt.size:
            ok[doubt] = settle(doubt)
            unknown[doubt] = False
        passing = least[ok[least]]
        if passing.size:
            return int(passing[0])
        if k >= idx.size:
            break
        k = min(2 * k, idx.size)
    return -1


def _best_gated(
    sig: Signature, f: np.ndarray, costs: _Costs, bz: np.ndarray, excl: int, settings: MatchSettings
) -> tuple[int, int, float, float]:
    """The minimisation of f̄ (eq. (7)) over all rows (α, direction) and start indices, and f̄₂ of eq. (8).

    Returns (row, index, f̄₁, f̄₂); row = -1 when every candidate is gated out.  The gate's b_zᵀ C e_z
    comes in closed form for every candidate; the rare ones where that form is ill-conditioned (C nearly
    not unique) or too close to γ1 are decided by an SVD, and only if they could be the answer.
    """
    R, P = f.shape
    valid = np.isfinite(f)
    if costs.cos_up is None or costs.sure is None:  # no gate
        ok, unknown = valid, np.zeros_like(valid)
    else:
        ok = valid & costs.sure & (costs.cos_up > settings.gamma1)  # eq. (7)
        unknown = valid & ~costs.sure

    def settle(rows: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return _gate_pairs(sig, costs.Ywr[rows], idx, bz, settings.gamma1)

    k = _first_passing(f.ravel(), ok.ravel(), unknown.ravel(), lambda flat: settle(flat // P, flat % P))
    if k < 0:
        return -1, -1, np.inf, np.inf
    best_row, best_idx = divmod(k, P)
    f1 = float(f[best_row, best_idx])
    far = f[best_row].copy()
    far[max(0, best_idx - excl) : best_idx + excl + 1] = np.inf  # f̄₂: more than excl samples away (eq. (8))
    k2 = _first_passing(
        far, ok[best_row], unknown[best_row], lambda idx: settle(np.full(idx.size, best_row), idx)
    )
    return best_row, best_idx, f1, float(far[k2]) if k2 >= 0 else np.inf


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
    v[:, 2] *= np.where(np.linalg.det(U @ Vt) < 0, -1.0, 1.0)  # diag(1, 1, det(U Vᵀ)) of Lemma 1
    Cez = np.einsum("kij,kj->ki", U, v)  # C e_z = U D Vᵀ e_z
    return Cez @ bz > gamma1  # eq. (7), with cos θ = b_zᵀ C e_z of eq. (6)
