"""What the viewer shows, computed without a browser: sessions, flags, segment geometry, positions.

Nothing here imports viser; :mod:`viewer.scene` turns these arrays into scene nodes and plots.
Positions are metres along the corridor from the outer edge of cell 1 (nav x); fields are in a.u.
(the walk's values divided by ``Localization.scale``) unless a name says otherwise.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sessions import Floor, Survey, Walk

from .errors import ViewerError

if TYPE_CHECKING:
    from localizer.evaluation import WalkEvaluation
    from localizer.results import Localization, SegmentResult
    from localizer.search import Match
    from localizer.settings import LocalizerSettings

log = logging.getLogger(__name__)

SESSION_SUFFIXES = (".h5", ".hdf5", ".mcap")
"""File names the folder picker lists."""

STD_FLAG_FACTOR = 3.0
"""A cell whose largest per-axis std exceeds this many times the median is flagged."""
COUNT_FLAG_FRACTION = 0.5
"""A cell with fewer samples than this fraction of the median count is flagged."""


def recordings_folder(folder: str | os.PathLike[str] | None = None) -> Path:
    """``folder``, else ``$MAGLOC_RECORDINGS``, else ``./recordings`` under the working directory."""
    if folder:
        return Path(folder)
    env = os.environ.get("MAGLOC_RECORDINGS")
    return Path(env) if env else Path.cwd() / "recordings"


def list_sessions(folder: Path) -> list[Path]:
    """Session files directly inside ``folder`` (not below it), sorted by name; [] if it is missing.

    A symbolic link is listed only if what it points to is a regular file inside ``folder`` itself (links
    out of the folder, to folders, loops and dangling links are left out), so the page can open nothing
    outside the folder the user chose."""
    if not folder.is_dir():
        return []
    root = folder.resolve()
    out = []
    for p in folder.iterdir():
        if p.suffix.lower() not in SESSION_SUFFIXES:
            continue
        try:
            target = p.resolve(strict=True)
        except (OSError, RuntimeError):  # dangling link, a loop
            continue
        if target.parent == root and target.is_file():
            out.append(p)
    return sorted(out)


@dataclass(frozen=True)
class CellFlag:
    """A suspicious survey cell (1-based ``cell``) and why."""

    cell: int
    reason: str


def cell_flags(survey: Survey) -> list[CellFlag]:
    """Missing cells, cells whose std is far above the median, cells with few samples."""
    flags: list[CellFlag] = []
    missing = set(survey.missing_cells)
    for m in sorted(missing):
        flags.append(CellFlag(m, "missing"))
    ok = np.array([m not in missing for m in range(1, survey.n_cells + 1)])
    if not ok.any():
        return flags
    std_max = np.nanmax(survey.std_nav, axis=1)
    med_std = float(np.nanmedian(std_max[ok]))
    med_count = float(np.median(survey.count[ok]))
    for i in np.flatnonzero(ok):
        m = int(i) + 1
        if med_std > 0 and std_max[i] > STD_FLAG_FACTOR * med_std:
            flags.append(
                CellFlag(
                    m, f"std {std_max[i]:.4g} > {STD_FLAG_FACTOR:g} x median {med_std:.4g} {survey.unit}"
                )
            )
        if survey.count[i] < COUNT_FLAG_FRACTION * med_count:
            flags.append(CellFlag(m, f"{int(survey.count[i])} samples < half the median {med_count:.0f}"))
    return sorted(flags, key=lambda f: f.cell)


def signature_au(survey: Survey) -> tuple[np.ndarray, np.ndarray, float]:
    """The signature and its std in the localizer's a.u. (µT and nT converted at 1 a.u. = 49 µT, Xsens'
    definition: ``localizer.units``), so the plots, the fit overlay and the thresholds share one unit.

    Returns
    -------
    z_nav, std_nav : ndarray, shape (N_cell, 3)
        a.u. (NaN for missing cells).
    scale : float
        What the survey's values were divided by (1 for a.u., 49 for µT, 49 000 for nT).
    """
    if survey.unit == "a.u.":
        return survey.signature_nav, survey.std_nav, 1.0
    scale = unit_scale(survey.unit)
    return survey.signature_nav / scale, survey.std_nav / scale, scale


def unit_scale(unit: str) -> float:
    """What a field in ``unit`` is divided by to be in a.u.: 1 for a.u., 49 for µT, 49 000 for nT."""
    from localizer.units import UT_PER_AU

    if unit == "a.u.":
        return 1.0
    return UT_PER_AU * (1e3 if unit == "nT" else 1.0)


@dataclass
class WalkEntry:
    """One walk on the page: where it came from, what it holds, its localization (or why not)."""

    name: str
    path: Path
    walk: Walk | None = None
    loc: Localization | None = None
    evaluation: WalkEvaluation | None = None
    error: str = ""
    """What went wrong, without the file's name (the page and the log put the name in front once)."""
    notes: list[str] = field(default_factory=list)

    @property
    def message(self) -> str:
        """``error`` with the file it is about: ``PATH: cannot read the walk: …`` ('' when all is well)."""
        return f"{self.path}: {self.error}" if self.error else ""


def load_walk_entry(path: Path) -> WalkEntry:
    """Read a walk file; a bad file gives an entry with ``error`` set (never raises for the file)."""
    from sessions import load_walk
    from sessions.errors import MaglocError, SessionError

    entry = WalkEntry(name=path.name, path=path)
    try:
        entry.walk = load_walk(path)
    except SessionError as exc:  # it names the file itself; the entry's message names it once
        entry.error = f"cannot read the walk: {exc.problem if exc.path == str(path) else exc}"
    except (MaglocError, OSError, ValueError, KeyError) as exc:
        entry.error = f"cannot read the walk: {exc}"
    return entry


def load_survey_checked(path: Path) -> Survey:
    """Read a survey or raise :class:`ViewerError` with the file and the reason."""
    from sessions import load_survey
    from sessions.errors import MaglocError

    try:
        return load_survey(path)
    except (MaglocError, OSError, ValueError, KeyError) as exc:
        text = str(exc)
        raise ViewerError(text if str(path) in text else f"{path}: cannot read the survey: {text}") from None


def load_floor_checked(path: Path) -> Floor:
    """Read a survey file as a floor (a single-corridor survey is a floor of one corridor) or raise
    :class:`ViewerError` with the file and the reason."""
    from sessions import load_floor
    from sessions.errors import MaglocError

    try:
        return load_floor(path)
    except (MaglocError, OSError, ValueError, KeyError) as exc:
        text = str(exc)
        raise ViewerError(text if str(path) in text else f"{path}: cannot read the survey: {text}") from None


def is_floor(path: Path) -> bool:
    """Whether ``path`` is a floor survey of more than one corridor (shown by the floor page); a
    single-corridor survey (either format version) is not.  Raises :class:`ViewerError` for a bad file."""
    return len(load_floor_checked(path).corridors) > 1


def localize_entry(survey: Survey, survey_name: str, entry: WalkEntry, settings: LocalizerSettings) -> None:
    """Run the localizer (and the evaluation when the walk has truth) on ``entry`` in place."""
    from localizer.estimator import localize
    from localizer.evaluation import evaluate
    from sessions.errors import MaglocError

    entry.loc = entry.evaluation = None
    if entry.walk is None:
        return
    try:
        loc = localize(survey, entry.walk, settings, survey_name=survey_name, walk_name=entry.name)
    except (MaglocError, ValueError) as exc:
        entry.error = f"the localizer failed: {exc}"
        return
    entry.error = ""
    entry.loc = loc
    if entry.walk.truth is not None:
        entry.evaluation = evaluate(entry.walk, loc, entry.name)


def localize_floor_entry(
    floor: Floor, survey_name: str, entry: WalkEntry, settings: LocalizerSettings
) -> None:
    """Localize ``entry`` on ``floor`` (:func:`localizer.floor_localize.localize_floor`) in place; what
    goes wrong is the entry's ``error``."""
    from sessions.errors import MaglocError

    entry.loc = entry.evaluation = None
    if entry.walk is None:
        return
    from localizer.floor_localize import localize_floor

    try:
        loc = localize_floor(floor, entry.walk, settings, survey_name=survey_name, walk_name=entry.name)
    except (MaglocError, ValueError) as exc:
        entry.error = f"the localizer failed: {exc}"
        return
    entry.error = ""
    entry.loc = loc


# ------------------------------------------------------------------------------------------ positions


def estimated_position_m(loc: Localization, times_s: np.ndarray) -> np.ndarray:
    """Where the walker was at ``times_s`` according to the located segments.

    Inside a located segment the position moves from ``start_m`` to ``end_m`` in proportion to the step
    lengths taken so far (steps of the segment, eq. (10)); between located segments it is interpolated
    linearly in time from the end of one fix to the start of the next; before the first fix it holds
    the first fix's start, after the last its end.  NaN everywhere when nothing is located.

    Parameters
    ----------
    loc : localizer.results.Localization
    times_s : ndarray, shape (T,)
        Seconds from the walk's first sample.

    Returns
    -------
    ndarray, shape (T,)
        Metres from the edge of cell 1.
    """
    times_s = np.asarray(times_s, dtype=np.float64)

    def place(s: SegmentResult) -> tuple[float, float] | None:
        if not s.located or s.start_m is None or s.end_m is None:
            return None
        return float(s.start_m), float(s.end_m)

    knots_t, knots_x = position_knots(loc, place)
    if not knots_t:
        return np.full(times_s.shape, np.nan)
    return np.interp(times_s, np.array(knots_t), np.array(knots_x))


def position_knots(
    loc: Localization, place: Callable[[SegmentResult], tuple[float, float] | None]
) -> tuple[list[float], list[float]]:
    """Times (s) and positions of the walker's position knots: for each segment that ``place`` puts
    somewhere (its start and end position, in any 1-D unit of length), its start, a knot at each of its
    steps in proportion to the step lengths taken (eq. (10)), and its end.  Interpolating them linearly
    in time is :func:`estimated_position_m` (``place`` = start_m, end_m along the corridor)."""
    knots_t: list[float] = []
    knots_x: list[float] = []
    steps = loc.steps
    for s in loc.segments:
        where = place(s)
        if where is None:
            continue
        start, end = where
        inside = (steps.peak_time_s > s.t_start_s) & (steps.peak_time_s <= s.t_end_s)
        lengths = np.asarray(steps.peak_norm)[inside]
        times = np.asarray(steps.peak_time_s)[inside]
        total = float(lengths.sum())
        knots_t.append(float(s.t_start_s))
        knots_x.append(float(start))
        if total > 0:
            frac = np.cumsum(lengths) / total
            for t, f in zip(times, frac, strict=True):
                if knots_t[-1] < t < s.t_end_s:
                    knots_t.append(float(t))
                    knots_x.append(float(start + f * (end - start)))
        knots_t.append(max(float(s.t_end_s), knots_t[-1] + 1e-6))
        knots_x.append(float(end))
    return knots_t, knots_x


def true_position_m(walk: Walk, times_s: np.ndarray) -> np.ndarray | None:
    """The stored true position at ``times_s`` (trajectory truth only), else None."""
    truth = walk.truth
    if truth is None or truth.time_s is None or truth.position_m is None or truth.kind != "trajectory":
        return None
    if not np.all(np.isfinite(truth.position_m)):
        return None
    return truth.position_at(np.asarray(times_s, dtype=np.float64))


def fit_overlay_nav(match: Match) -> tuple[np.ndarray, np.ndarray]:
    """The measured segment mapped back to the nav frame through Ĉ and ĥ, and what it was matched to.

    Returns
    -------
    y_nav, z_nav : ndarray, shape (n, 3)
        ``(Cᵀ (y_body − h)ᵀ)ᵀ`` and the signature points ``z_nav``, both a.u., in walking order.
    """
    C = np.asarray(match.C)
    h = np.asarray(match.h)
    y = np.asarray(match.y_body)
    return (C.T @ (y - h).T).T, np.asarray(match.z_nav)


def segment_point_positions_m(seg: SegmentResult, n: int) -> np.ndarray:
    """Positions (m) of a located segment's ``n`` resampled points, from its start to its end."""
    if seg.start_m is None or seg.end_m is None:
        return np.full(n, np.nan)
    start, end = float(seg.start_m), float(seg.end_m)
    return np.linspace(start, end, n) if n > 1 else np.array([start])


def describe_segment(seg: SegmentResult, gamma4: float) -> str:
    """A markdown paragraph: where, how far, g vs γ4, P, method, and why it was accepted or rejected."""
    s = seg
    lines = [f"**segment {s.index}** — t {s.t_start_s:.1f}–{s.t_end_s:.1f} s, {s.steps} steps"]
    if s.located:
        lines.append(
            f"cells {s.start_cell} → {s.end_cell} ({s.direction}), "
            f"{s.start_m:.2f} → {s.end_m:.2f} m, distance {s.distance_m:.1f} m"
        )
    else:
        lines.append(f"not located ('?'), distance {s.distance_m:.1f} m")
    g, P = s.g, s.P
    g_text = "—" if g is None else f"{g:.3f}"
    verdict = "accepted" if s.located else "rejected"
    lines.append(f"g = {g_text} vs γ4 = {gamma4:g} → {verdict}; P = {'—' if P is None else f'{P:.3f}'}")
    if s.alpha is not None:
        lines.append(f"α* = {s.alpha:.4f}, α̂ = {s.alpha_hat:.4f}")
    f1, f2 = s.f1, s.f2
    if f1 is not None and f2 is not None:
        lines.append(f"f̄1 = {f1:.2e}, f̄2 = {f2:.2e} a.u.², N_seg = {s.n_points}")
    from localizer.placement import Method

    lines.append(f"method: {s.method_text or '—'}; cut: {s.cut_reason}")
    if s.joined_to is not None:
        lines.append(
            "doubtful or short alone: matched joined to its straight neighbour; placed where that joined "
            "fix puts it, and g is the joined fix's"
        )
    if s.method == Method.TRACK_CONTINUITY:
        lines.append(
            "tracking: placed by the walk's continuity alone (it ends where the next, confirmed fix starts); "
            "the field does not fit there, so there is no magnetic fit"
        )
    if s.track_lost:
        lines.append("tracking: the segment's own fix contradicted the prediction, so it was taken instead")
    if s.rejected_because:
        lines.append(f"rejected because: {s.rejected_because}")
    return "  \n".join(lines)


def finite_or_nan(value: float | None) -> float:
    return math.nan if value is None or not math.isfinite(value) else float(value)


MAX_FIG9_VECTORS = 200
"""At most this many cells are drawn as vectors in the Fig. 9 views (every k-th cell beyond it)."""


def fig9_vectors(z_nav: np.ndarray, axes: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's Fig. 9 as plot data: each cell's vector drawn from the origin in one plane.

    The plot shares one sorted x array; vector ``k`` is its own series that is NaN everywhere except at
    x = 0 (value 0) and at x = its first component (value its second), so a line joins the origin to
    the vector's tip and nothing else (uPlot skips the NaN points).

    Parameters
    ----------
    z_nav : ndarray, shape (N_cell, 3)
        The signature, a.u. (NaN rows = missing cells, left out).
    axes : (int, int)
        The plane: (0, 1) for x–y (Fig. 9 left), (0, 2) for x–z (right).

    Returns
    -------
    x : ndarray, shape (X,)
        Sorted first components and 0.
    y : ndarray, shape (K, X)
        One row per drawn vector.
    cells : ndarray of int, shape (K,)
        The 1-based cell of each row.
    """
    z = np.asarray(z_nav, dtype=np.float64)
    if z.ndim != 2 or z.shape[1] != 3:
        raise ViewerError(f"Expected `z_nav` to have shape (N, 3), got {z.shape}")
    ok = np.flatnonzero(np.all(np.isfinite(z), axis=1))
    if ok.size > MAX_FIG9_VECTORS:
        ok = ok[:: int(math.ceil(ok.size / MAX_FIG9_VECTORS))]
    a, b = z[ok, axes[0]], z[ok, axes[1]]
    a = np.where(a == 0.0, 1e-9, a)  # a vector along the second axis still leaves the origin
    x = np.unique(np.concatenate([[0.0], a]))
    y = np.full((ok.size, x.size), np.nan)
    rows = np.arange(ok.size)
    y[rows, np.searchsorted(x, 0.0)] = 0.0
    y[rows, np.searchsorted(x, a)] = b
    return x, y, ok + 1
