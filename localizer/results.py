"""What :func:`~localizer.estimator.localize` returns: the estimator's state after each segment (Section 5),
one row of the paper's Tables 3/4 per segment with its diagnostics, and the JSON of ``magloc localize``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sessions.floor import Floor

from .placement import Method, method_text
from .search import Direction, Match, Signature
from .segments import Cut
from .settings import LocalizerSettings
from .steps import Steps


@dataclass
class EstimatorState:
    """α̂_k, ĥ_k, Ĉ_k and P_k after the k-th segment (Section 5), plus the first fix for eq. (19)."""

    initialized: bool = False
    alpha_hat: float = math.nan
    h_hat: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    C_right: np.ndarray = field(default_factory=lambda: np.eye(3))
    """Ĉ expressed for walking right (a leftward fix is turned back with C(b_z, π), eq. (17))."""
    P: float = math.inf
    C_right_first: np.ndarray = field(default_factory=lambda: np.eye(3))
    h_first: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    last_end_m: float | None = None
    """Tracking: where the last located segment ended, its direction, and the distance walked since."""
    last_direction: Direction | None = None
    since_fix_m: float = 0.0
    heading_rad: float | None = None
    """On a floor: the walker's heading on the plan in the last located segment (its corridor's heading,
    + π walking left), and the gyroscope's heading then (:func:`localizer.placement.heading_allowed`)."""
    gyro_heading_rad: float | None = None


@dataclass(frozen=True, eq=False)
class SegmentResult:
    """One row of the paper's Tables 3/4, with the diagnostics behind it.

    Magnetic quantities (``h``, ``h_hat``) are in the walk's magnetometer unit; ``f1``/``f2`` in a.u.².
    """

    index: int
    t_start_s: float
    t_end_s: float
    steps: int
    distance_m: float
    located: bool
    start_cell: int | None
    end_cell: int | None
    start_m: float | None
    end_m: float | None
    direction: Direction | None
    alpha: float | None
    alpha_hat: float
    h: np.ndarray | None
    h_hat: np.ndarray
    g: float | None
    P: float | None
    rejected_because: str | None
    direction_change: bool
    """The segment holds a turn (it ends at a turn, or steps turning on the spot)."""
    method: Method
    """How it was placed (``Method.NONE`` if it was not searched)."""
    cut_reason: Cut
    peak_sum: float
    f1: float | None = None
    f2: float | None = None
    n_points: int | None = None
    C: np.ndarray | None = None
    match: Match | None = None
    bz: np.ndarray | None = None
    joined_to: int | None = None
    """The neighbour (segment number) it was matched joined to (:mod:`localizer.joins`), or None."""
    track_lost: bool = False
    """Tracking's prediction was contradicted by the field, and the segment's own fix taken."""
    corridor: int | None = None
    """On a floor: the 0-based corridor the segment was placed on (``start_cell``, ``start_m`` … are then
    along that corridor); None on a single-corridor survey or when not located."""
    corridor_name: str | None = None

    @property
    def method_text(self) -> str:
        """The method as printed: ``direction (19)/(20) + (21), joined to segment 4, track lost``."""
        return method_text(self.method, self.joined_to, self.track_lost)


@dataclass(frozen=True)
class RouteLeg:
    """One leg of a walk's route on a floor: along corridor ``corridor`` in ``direction`` from ``from_m`` to
    ``to_m`` (metres along its line), made of the located segments ``segments`` (0-based indices)."""

    corridor: int
    name: str
    direction: Direction
    from_m: float
    to_m: float
    segments: tuple[int, ...]
    end_junction: int | None = None
    """The junction the walker turned at after this leg (its ``to_m`` is then that junction's place on the
    corridor), or None (the walk's last leg, or no junction joins the next leg's corridor)."""
    last_fix_m: float | None = None
    """Where the leg's last located segment ended (before the turn was put at its junction)."""
    inferred: bool = False
    """No segment was located on it: the corridor joining the legs before and after it."""

    def to_json(self) -> dict[str, object]:
        return {
            "corridor": self.name,
            "corridor_index": self.corridor,
            "direction": self.direction.value,
            "from_m": self.from_m,
            "to_m": self.to_m,
            "segments": list(self.segments),
            "end_junction": self.end_junction,
            "last_fix_m": self.last_fix_m,
            "inferred": self.inferred,
        }


@dataclass(frozen=True, eq=False)
class Localization:
    """The result of localizing one walk against one survey."""

    survey_name: str
    walk_name: str
    n_cells: int
    cell_length_m: float
    settings: LocalizerSettings
    unit: str
    """The walk's magnetometer unit (h and ĥ are reported in it)."""
    scale: float
    """Walk magnetometer values were divided by this to get a.u.: 1 for a.u., 49 for µT, 49 000 for nT
    (Xsens' 1 a.u. = 49 µT, :func:`localizer.units.field_scale`)."""
    segments: list[SegmentResult]
    steps: Steps
    state: EstimatorState
    """The estimator's state after the last segment (α̂, ĥ of eq. (22), ...)."""
    signature: Signature
    alpha_final: float = math.nan
    """α used for the replayed distances: α̂ of (22), or the baseline/run estimate when enabled and found."""
    alpha_baseline_m: float = 0.0
    """Total length of the baselines or runs behind ``alpha_final`` (0 = not used)."""
    h_final: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """ĥ reported at the end, a.u.: ĥ of (22), or the joint fit over all located segments when enabled."""
    hard_iron_body: np.ndarray | None = None
    """The body-frame offset removed before levelling (``estimate_hard_iron``), in the walk's unit; the
    total offset is this plus ĥ (which is then in the levelled frame)."""

    heading_rad: np.ndarray | None = None
    """The gyroscope's heading about the up axis at each of the walk's samples (rad,
    :func:`localizer.prepare._heading_about_up`), or None without a gyroscope."""

    floor: Floor | None = None
    """The floor localized on (:func:`localizer.floor_localize.localize_floor`), or None for a corridor."""
    route: tuple[RouteLeg, ...] = ()
    """On a floor: the reconstructed route, one leg per stretch walked along one corridor in one direction."""

    @property
    def total_distance_m(self) -> float:
        return float(sum(s.distance_m for s in self.segments))

    def to_json(self) -> dict[str, object]:
        """The object printed by ``magloc localize --json`` (schema in docs/cli.md)."""
        return {
            "survey": self.survey_name,
            "walk": self.walk_name,
            "n_cells": self.n_cells,
            "cell_length_m": self.cell_length_m,
            "total_distance_m": self.total_distance_m,
            "steps": self.steps.count,
            "soft_steps": self.steps.total_count - self.steps.count,
            "segments": [_segment_json(s) for s in self.segments],
            "alpha_final": _num(self.alpha_final),
            "h_final": _vec(self.h_final * self.scale),
            "hard_iron_body": _vec(self.hard_iron_body),
            "profile_settings": self.settings.to_json(),
            **(
                {"floor": self.floor.name, "route": [leg.to_json() for leg in self.route]}
                if self.floor is not None
                else {}
            ),
        }


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None or not np.all(np.isfinite(v)) else [float(a) for a in v]


def _segment_json(s: SegmentResult) -> dict[str, object]:
    return {
        "index": s.index,
        "t_start_s": s.t_start_s,
        "t_end_s": s.t_end_s,
        "steps": s.steps,
        "distance_m": s.distance_m,
        "located": s.located,
        "start_cell": s.start_cell,
        "end_cell": s.end_cell,
        "direction": None if s.direction is None else s.direction.value,
        "alpha": _num(s.alpha),
        "alpha_hat": _num(s.alpha_hat),
        "h": _vec(s.h),
        "h_hat": _vec(s.h_hat),
        "g": _num(s.g),
        "P": _num(s.P),
        "rejected_because": s.rejected_because,
        "start_m": _num(s.start_m),
        "end_m": _num(s.end_m),
        "method": s.method_text,
        "cut_reason": s.cut_reason.value,
        "f1": _num(s.f1),
        "f2": _num(s.f2),
        "n_points": s.n_points,
        **({"corridor": s.corridor_name} if s.corridor is not None else {}),
    }
