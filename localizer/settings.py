"""The localizer's settings, by stage: the paper's Table 2 as defaults, the profiles, and loading from a
config file.

``LocalizerSettings`` is composed of one small frozen settings type per stage, each validated where it is
defined: :class:`StepSettings` (steps and the walk's preparation, eqs. (4)–(5), (10)),
:class:`SegmentationSettings` (Section 4, eqs. (12)–(13)), :class:`MatchSettings` (the search and Section
5's per-segment rules, eqs. (3)–(9), (14), (19)–(21), γ4), :class:`TrackingSettings` and
:class:`RefinementSettings` (magloc's additions).  Every knob has one name, unique across the stages
(``gamma2``, ``step_min_peak``, …): that name is its CLI flag (``--gamma2``), its config key and its
JSON key, and :func:`knobs` — built from the fields' metadata — drives the CLI, the config files, the
viewer's re-run form and ``--help``.

Units.  Every magnetic threshold (γ2, γ5, the f-scale inside g) is in **a.u.** (Xsens arbitrary units,
the field over the earth-field strength at calibration): data in a.u. (an Xsens MTi) are used as they are,
data in µT or nT are converted with Xsens' definition 1 a.u. = 49 µT before any comparison (see
:func:`localizer.units.field_scale`), so a threshold means the same field whatever the sensor's unit.
f of eq. (3) is the *weighted mean* squared residual (weights summing to 1) in a.u.², so it is
comparable across α (the number of points of a segment changes with α) and across segment lengths.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import tomllib
import typing
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from .errors import LocalizerError

# --------------------------------------------------------------------------------------------- modes


class Profile(StrEnum):
    """Which set of defaults the settings start from."""

    BELT = "belt"
    """magloc's default for a belt-mounted IMU: the paper plus refinements."""
    PAPER = "paper"
    """The paper's algorithm as printed (Table 2)."""
    HANDHELD = "handheld"
    """A phone held in front of the walker."""


class Fit(StrEnum):
    """The model fitted to each candidate."""

    FULL = "full"
    """The paper's 3-D rotation + offset (Lemma 1) with the attitude gate (7)."""
    YAW = "yaw"
    """Rotation about the measured vertical b_z only (1 degree of freedom); the gate holds by construction."""


class TurnDetection(StrEnum):
    """How a direction change ends a segment."""

    MAGNETOMETER = "magnetometer"
    """Eq. (12) only."""
    GYRO = "gyro"
    """The yaw rate integrated about b_z (eq. (12) when the walk has no gyroscope)."""
    BOTH = "both"


class MissingCells(StrEnum):
    """A window over a missing (unsurveyed) cell."""

    EXCLUDE = "exclude"
    """Never matched there (the paper's reading)."""
    MASK = "mask"
    """Matched on its surveyed points only (weight 0 on the missing ones in Lemma 1)."""


class BzSource(StrEnum):
    """Where the up direction b_z comes from."""

    STANDSTILL = "standstill"
    """Eqs. (4)–(5) from the still period before the first step (segment mean acceleration when absent)."""
    SEGMENT = "segment"
    """The mean acceleration of each segment."""


class DirectionReference(StrEnum):
    """Which Ĉ, ĥ the direction test (19)–(20) uses.  Every profile, ``paper`` included, uses LAST: the
    paper prints (19)–(20) with Ĉ1, ĥ1 but notes that Ĉ_{k−1}, ĥ_{k−1} "(which are generally more
    accurate) could be used for the k-th segment instead"."""

    FIRST = "first"
    """Ĉ1, ĥ1 of the first fix, as eqs. (19)–(20) are printed."""
    LAST = "last"
    """Ĉ_{k−1}, ĥ_{k−1} of the last fix (the paper's own suggestion below eq. (20))."""


class DistanceAlpha(StrEnum):
    """Which α turns a segment's Σ y_a,max into metres."""

    CURRENT = "current"
    """The paper: α̂_k as it stood after segment k."""
    FINAL = "final"
    """The last estimate, applied to every segment of the replayed walk."""


class AlphaRefit(StrEnum):
    """Which runs of fixes ``run_alpha`` matches again (``localizer.alpha_refit``)."""

    STRAIGHT = "straight"
    """Consecutive fixes in one direction with no turn between them (a turn ends a run)."""
    THROUGH_TURNS = "through-turns"
    """Consecutive fixes in one direction on one corridor; a turn that keeps the direction (a route
    map's corner) does not end a run."""
    THROUGH_TURNS_TRACK = "through-turns+track"
    """As through-turns; when no run is long enough, α by least squares from the fixes' starts along
    the track (``alpha_refit.track_alpha``)."""
    LEGS = "legs"
    """Every leg between turn-rounds and long pauses, '?' segments and all, matched again as one segment
    over the signature held half a cell past its end cells (``alpha_refit.run_alpha_legs``); as
    through-turns+track when no leg is long enough, and on a floor (whose legs change corridor)."""
    LEGS_WARPED = "legs-warped"
    """As legs, but each leg counts the metres it spans on its most likely path with α free to change
    along it (``leg_warp.warped_leg_length``; ``warp_sigma``), not its one α times Σ y_a,max."""


def knob(default: Any, help: str, *, alias: str | None = None) -> Any:
    """A settings field with its help text (the one source of ``--help``, the docs and the viewer)."""
    return field(default=default, metadata={"help": help, "alias": alias})


def _positive(stage: object, *names: str) -> None:
    for name in names:
        value = getattr(stage, name)
        if value is not None and not value > 0:
            raise LocalizerError(f"{name} must be positive, got {value}")


def _non_negative(stage: object, *names: str) -> None:
    for name in names:
        value = getattr(stage, name)
        if not value >= 0:
            raise LocalizerError(f"{name} must be >= 0, got {value}")


def _modes(stage: object) -> None:
    """Turn strings given for enum fields (config files, old callers) into the enum, or refuse them."""
    hints = typing.get_type_hints(type(stage))
    for f in dataclasses.fields(stage):  # type: ignore[arg-type]
        kind = hints[f.name]
        if isinstance(kind, type) and issubclass(kind, enum.Enum):
            value = getattr(stage, f.name)
            try:
                object.__setattr__(stage, f.name, kind(value))
            except ValueError:
                choices = ", ".join(m.value for m in kind)
                raise LocalizerError(f"{f.name} must be one of {choices}, got {value!r}") from None


# -------------------------------------------------------------------------------------------- stages


@dataclass(frozen=True)
class StepSettings:
    """Steps (eq. (10)) and the walk's preparation: b_z (eqs. (4)–(5)), smoothing, tilt compensation."""

    step_min_peak: float = knob(
        10.0,
        "Absolute floor of a step's peak of ‖acc‖, m/s² (a sanity bound just above gravity; the adaptive "
        "rules below decide). Chosen below the lowest simulated slow walker's heel strikes (10.1 m/s²).",
    )
    step_min_prominence: float = knob(
        0.2,
        "Floor of a step peak's prominence in the smoothed norm, m/s² (the noise rule usually sets a "
        "higher one). Chosen on the simulated walkers (slow ones rise 0.3-1 m/s²).",
    )
    step_noise_k: float = knob(
        3.0,
        "A step peak rises above the walk's gravity (median ‖acc‖) and has a prominence of at least this "
        "many sd of the smoothed norm's own noise (from its sample-to-sample differences). Chosen on the "
        "simulated walkers and standing periods; checked on the KAIST and IPIN walks.",
    )
    step_smooth_s: float = knob(
        0.05,
        "Moving average of ‖acc‖ before peaks are sought, s (the peak itself is read unsmoothed). Chosen "
        "on the simulated walkers: shorter than a heel-strike shock's 30-52 ms FWHM plus its rise.",
    )
    step_rel_height: float = knob(
        0.1,
        "A step's rise above gravity must reach this fraction of the median rise of the steps within "
        "step_context_s of it (drops small bumps between steps). Chosen on the simulated walkers (turning "
        "steps rise 0.3-0.5 of a walking step) and the IPIN walks (toe-off bumps of a hand-held phone).",
    )
    step_min_periodicity: float = knob(
        0.35,
        "Minimum autocorrelation of the smoothed, gravity-removed norm within step_context_s of a peak, at a "
        "lag between step_min_interval_s and step_max_period_s: walking repeats itself, standing and "
        "handling a phone do not. Chosen on the simulated walkers and standing periods (noise reaches "
        "about 0.25) and the IPIN walks' first minute (the phone handled while standing).",
    )
    step_max_period_s: float = knob(
        1.25, "Longest step period the periodicity test looks for, s (48 steps/min; the slowest walkers 60)."
    )
    step_context_s: float = knob(
        2.0, "Half-width of the window for the periodicity and relative-height rules, s (2-4 steps)."
    )
    step_min_steadiness: float = knob(
        0.85,
        "Minimum |mean acc| / mean ‖acc‖ over ±1 s around a peak: a sensor worn or carried while walking "
        "keeps gravity's direction, a phone waved about (a compass calibration) does not. Chosen on the "
        "IPIN walks' first minute (below 0.6 while waved) and the simulated walkers (above 0.97).",
    )
    step_min_motion: float = knob(
        0.0,
        "Minimum motion ratio at a step (localizer.steps.motion_ratio: the RMS of the 0.2 s low-passed, "
        "gravity-removed acceleration vector over ±0.5 s against what the walk's own noise leaves): a "
        "walker's trunk moves, a noise peak while standing does not. 0 = off (the paper); 3 in the belt and "
        "hand-held profiles, chosen on the simulated walkers (standing 0.7-2.9, walking strikes above 3.8 "
        "in 99 %), docs/algorithm.md 'Steps'.",
    )
    step_track_k: float | None = knob(
        None,
        "Steps by cadence, inside a gap between two found steps with the sensor moving all the way: where "
        "the next step is due (one local step period on, ±step_track_window of it) the highest peak that "
        "rises this many sd of the smoothed norm's noise is a step, if the sensor is steady and moving. "
        "None = off (the paper, the belt profile); 2 in the hand-held profile, chosen on the simulated slow "
        "and impaired walkers (heel strikes 3-4 sd above the hand-held noise).",
    )
    step_track_window: float = knob(
        0.3, "Half-width of the window where a step is due, in local step periods (the cadence varies 4-8 %)."
    )
    step_bout_end_motion: float | None = knob(
        None,
        "Soft steps at a bout's ends: one local step period before a bout's first step and after its "
        "last, the highest peak within ±step_track_window of it that rises step_track_k sd of the noise "
        "(step_noise_k without it), with the sensor steady and its motion ratio at least this, is a step "
        "(a walker's first and last steps from and to a stand strike softly). Counted and timed, but "
        "they carry the walker nowhere (Steps.soft_peak_time_s; docs/algorithm.md 'Steps'). None = off "
        "(the paper, the belt); 2 in the hand-held profile, chosen on the simulated walkers "
        "(tests/test_steps.py's walks; magloc experiment steps and seeds 100..115 checked).",
    )
    step_min_window_fill: float = knob(
        0.0,
        "The periodicity of a window cut by the walk's start or end counts only if it keeps this share of "
        "its pairs (a few pairs correlate by chance: noise peaks in a recording's last second passed). "
        "0 = off (every profile; 0.75 was chosen on the simulated walkers when the cadence rule still went "
        "on past a bout's ends).",
    )
    step_min_interval_s: float = knob(0.3, "Minimum time between two steps, s.")
    step_max_interval_s: float = knob(
        2.0, "A longer pause between peaks ends the walking bout (the next step starts a new segment), s."
    )
    standstill_s: float = knob(1.0, "Length of the still period before the first step used for b_z, s.")
    turn_step_deg: float | None = knob(
        None,
        "A step whose own heading change (gyroscope) exceeds this, degrees, is a turn on the spot: its "
        "length counts as zero instead of α · y_a,max. None = every step counts (the paper).",
    )
    in_place_steps: bool = knob(
        False,
        "Count zero the steps that carry the walker nowhere (localizer.steps.in_place_steps, needs a "
        "gyroscope): bouts of fewer than 3 steps (shuffling while standing), and the steps turned on the "
        "spot at a pause the walker leaves facing back the way it came.",
    )
    bz_source: BzSource = knob(
        BzSource.STANDSTILL, "Where b_z comes from: standstill (eqs. (4)–(5)) or segment."
    )
    level_magnetometer: bool = knob(
        False, "Tilt-compensate each magnetometer sample with the low-passed accelerometer (phones)."
    )
    estimate_hard_iron: bool = knob(
        False,
        "Before levelling (level_magnetometer), estimate the sensor's body-frame hard-iron offset from the "
        "walk and the survey's field (localizer.hard_iron) and remove it: for uncalibrated phones.",
    )
    smooth_steps: float = knob(
        0.0, "Moving-average window of the magnetometer before resampling, in step periods (0 = none)."
    )

    def __post_init__(self) -> None:
        _modes(self)
        _positive(
            self,
            "step_min_interval_s",
            "step_max_interval_s",
            "turn_step_deg",
            "step_max_period_s",
            "step_context_s",
            "step_track_k",
            "step_track_window",
            "step_bout_end_motion",
        )
        _non_negative(
            self,
            "step_min_motion",
            "step_min_window_fill",
            "standstill_s",
            "step_min_prominence",
            "smooth_steps",
            "step_noise_k",
            "step_smooth_s",
            "step_rel_height",
        )
        if self.step_max_period_s <= self.step_min_interval_s:
            raise LocalizerError(
                f"need step_min_interval_s < step_max_period_s, got {self.step_min_interval_s}, "
                f"{self.step_max_period_s}"
            )
        if self.step_max_interval_s <= self.step_min_interval_s:
            raise LocalizerError(
                f"need step_min_interval_s < step_max_interval_s, got {self.step_min_interval_s}, "
                f"{self.step_max_interval_s}"
            )


@dataclass(frozen=True)
class SegmentationSettings:
    """Section 4: where the walk is cut into segments (eqs. (12)–(13), gyro turns)."""

    gamma2: float = knob(
        0.2,
        "γ2 of eq. (12), a.u.: a new segment starts when two step-mean magnetometer vectors differ by more.",
    )
    gamma3: float | None = knob(
        None, "γ3 of eq. (13), m/s² summed over steps. None = 15 / alpha_min (Table 2)."
    )
    segment_length_m: float | None = knob(
        None,
        "γ3 expressed in metres at alpha_min (overrides gamma3 when set): γ3 = segment_length_m / alpha_min.",
        alias="--segment-length",
    )
    turn_detection: TurnDetection = knob(
        TurnDetection.MAGNETOMETER,
        "How a direction change ends a segment: magnetometer (eq. (12)), gyro (the yaw rate; eq. (12) "
        "without a gyroscope) or both.",
    )
    turn_threshold_deg: float = knob(
        45.0, "Heading change within a segment that ends it (gyro / both), degrees."
    )
    pause_cut_s: float | None = knob(
        None,
        "With gyro turn detection, a standstill longer than this (s) between two walking bouts also ends a "
        "segment (where walkers stop, they often turn round on the spot). None = only the gyro's turns.",
    )
    balance_length: bool = knob(
        False,
        "Rule (13) for a replay: cut each straight run into the fewest pieces no longer than γ3, of equal "
        "length, rather than γ3-long pieces plus a short left-over.",
    )

    def __post_init__(self) -> None:
        _modes(self)
        _positive(self, "gamma2", "gamma3", "segment_length_m", "turn_threshold_deg", "pause_cut_s")


@dataclass(frozen=True)
class MatchSettings:
    """The search (eqs. (3)–(9), (14), (21)) and Section 5's per-segment rules (γ4, (19)–(20))."""

    gamma1: float = knob(
        0.8, "γ1 of eq. (7): minimum b_zᵀ C e_z (cosine of the tilt between the fitted C and gravity)."
    )
    gamma4: float = knob(1.5, "γ4 of Section 5.1: a match whose confidence g exceeds it is rejected.")
    gamma5: float = knob(
        0.25, "γ5 of eqs. (19)–(20), a.u. (Table 2 gives none: a quarter of the earth field)."
    )
    a1: float = knob(0.5, "a₁ of eq. (8): weight of the f̄₁ term of the confidence g.")
    a2: float = knob(0.5, "a₂ of eq. (8): weight of the f̄₁/f̄₂ term of the confidence g.")
    b1: float = knob(1.0, "b₁ of eq. (8), 1/a.u.²: scale of f̄₁ inside its exponential.")
    b2: float = knob(1.0, "b₂ of eq. (8): scale of the ratio f̄₁/f̄₂ inside its exponential.")
    alpha_min: float = knob(0.03, "α_min of eq. (11): the shortest step per unit of peak acceleration, s².")
    alpha_max: float = knob(0.05, "α_max of eq. (11): the longest step per unit of peak acceleration, s².")
    alpha_step: float = knob(0.002, "Δα of eq. (14): the spacing of the α grid between α_min and α_max.")
    cell_length_m: float | None = knob(
        None,
        "G used for matching, m; None = the survey's own cell length (the signature is resampled otherwise).",
        alias="--cell-length",
    )
    min_points: int = knob(
        6,
        "N_seg below which a segment is '?' (too short). The paper: 'practically, at least 5'; its Table 4 "
        "leaves a 6.1 m segment at G = 1.495 m (5 points) unlocated, hence 6.",
    )
    min_points_every_alpha: bool = knob(
        False,
        "After the first fix, match a segment only on the α rows where it still has min_points points, "
        "not only at α̂. Off = the paper (the belt's α range 0.03-0.05 squeezes a segment to no less than "
        "0.6 of its length at α_max; on there it put 9 instead of 5 of 414 masked fixes of `experiment "
        "missing` the wrong way); on in the hand-held profile, whose range 0.03-0.09 let a segment long "
        "enough at α̂ be matched on 4-5 points at a low α (the IPIN route 24's wrong direction), "
        "docs/algorithm.md 'Doubtful directions and short segments'.",
    )
    fit: Fit = knob(
        Fit.FULL, "full = the paper's rotation + offset (Lemma 1) with gate (7); yaw = about b_z only."
    )
    subcell: int = knob(
        1,
        "Candidate start positions per cell: 1 = the paper (cell centres); k > 1 also tries k-1 offsets in "
        "between, on the signature interpolated linearly between cell centres.",
    )
    edge_cells: float = knob(
        0.0,
        "With subcell > 1: how far (in cells) beyond the first and last cell centre a segment may start or "
        "end, over the end cells' values held (0 = the centres, which measured better).",
    )
    missing_cells: MissingCells = knob(
        MissingCells.EXCLUDE,
        "A window over a missing cell: exclude = never matched there (the paper); mask = matched on its "
        "surveyed points only.",
    )
    mask_min_surveyed: float = knob(
        0.9, "With missing_cells mask: the share of a window's points that must be surveyed (and at least 2)."
    )
    refine_alpha: bool = knob(False, "Refine α between grid points (a local search at alpha_step / 10).")
    exclusion_m: float = knob(
        3.0,
        "f̄2 of eq. (8) is the best candidate more than this far (m) from the best one (same α, direction).",
    )
    direction_margin: float | None = knob(
        None,
        "A fix whose walking direction the field does not tell clearly — the best candidate walking the "
        "other way has f̄ within this factor of f̄₁ — is left '?' rather than risk a wrong direction. "
        "None = the paper (off).",
    )
    direction_reference: DirectionReference = knob(
        DirectionReference.LAST,
        "Which Ĉ, ĥ the direction test (19)–(20) uses: first (Ĉ1, ĥ1, as printed) or last (Ĉ_{k−1}, "
        "ĥ_{k−1}, as the paper suggests below eq. (20); every profile's).",
    )

    def __post_init__(self) -> None:
        _modes(self)
        _positive(self, "gamma4", "gamma5", "a1", "a2", "b1", "b2", "direction_margin")
        _non_negative(self, "edge_cells", "exclusion_m")
        if not -1.0 <= self.gamma1 <= 1.0:
            raise LocalizerError(f"gamma1 is a cosine: need -1 <= gamma1 <= 1, got {self.gamma1}")
        if not 0 < self.alpha_min <= self.alpha_max:
            raise LocalizerError(f"need 0 < alpha_min <= alpha_max, got {self.alpha_min}, {self.alpha_max}")
        if self.alpha_step <= 0:
            raise LocalizerError(f"alpha_step must be positive, got {self.alpha_step}")
        if self.min_points < 2:
            raise LocalizerError(
                f"min_points must be at least 2 (Lemma 1 needs 2 points), got {self.min_points}"
            )
        if not 0.0 < self.mask_min_surveyed <= 1.0:
            raise LocalizerError(f"need 0 < mask_min_surveyed <= 1, got {self.mask_min_surveyed}")
        if self.subcell < 1:
            raise LocalizerError(f"subcell must be >= 1, got {self.subcell}")
        if self.cell_length_m is not None and self.cell_length_m <= 0:
            raise LocalizerError(f"cell length must be positive, got {self.cell_length_m}")

    def alpha_grid(self) -> list[float]:
        """The discretised α values of eq. (14): alpha_min, alpha_min + Δα, …, alpha_max."""
        n = int(round((self.alpha_max - self.alpha_min) / self.alpha_step)) + 1  # eq. (11) bounds, (14) grid
        return [self.alpha_min + i * self.alpha_step for i in range(n)]


@dataclass(frozen=True)
class TrackingSettings:
    """magloc's tracking: the last fix predicts where the next segment starts (a filter over cells)."""

    track: bool = knob(False, "Tracking mode: each segment's search is centred on where the last fix ended.")
    track_sigma_m: float = knob(
        2.0, "Standard deviation of the predicted start position, m, plus 5 % of the distance walked."
    )
    track_independence: float = knob(
        0.25,
        "Fraction of a segment's points counted as independent when the prior meets the cost (neighbouring "
        "residuals are correlated); smaller = a stronger prior.",
    )
    track_lost_margin: float = knob(
        0.15,
        "The track is lost (the segment's own fix taken) where the own fix is located and the tracked one is "
        "not, or they lie more than 3 σ apart and the own fix's g is lower by more than this.",
    )

    def __post_init__(self) -> None:
        _positive(self, "track_sigma_m")
        _non_negative(self, "track_independence", "track_lost_margin")


@dataclass(frozen=True)
class RefinementSettings:
    """magloc's additions around the paper's estimator: joins, and the refits after the last segment."""

    distance_alpha: DistanceAlpha = knob(
        DistanceAlpha.CURRENT,
        "Which α turns a segment's Σ y_a,max into metres: current (the paper: α̂_k after segment k) or final.",
    )
    baseline_alpha: bool = knob(
        False,
        "After the last segment, re-estimate α from the baselines between consecutive fixes walked in one "
        "direction; used as the final α when they add up to at least 20 m.",
    )
    route_alpha: bool = knob(
        False,
        "On a floor, after the last segment: α from the graph distances between consecutive fixes "
        "(refits.route_alpha); the final α, over baseline_alpha and run_alpha, when they add up to at "
        "least 20 m.",
    )
    run_alpha: bool = knob(
        False,
        "After the last segment, re-match every run of consecutive fixes in one direction as one long "
        "segment; the final α is the length-weighted mean of the runs' α* (before baseline_alpha).",
    )
    alpha_refit: AlphaRefit = knob(
        AlphaRefit.STRAIGHT,
        "With run_alpha: which runs are matched again: straight (a turn ends a run), through-turns (only a "
        "change of direction or corridor does: a route map's corners), through-turns+track (and, when no "
        "run is long enough, α by least squares from the located starts along the track), legs (each "
        "stretch between turn-rounds and long pauses matched again as one segment).",
    )
    warp_sigma: float = knob(
        0.05,
        "With alpha_refit legs-warped: σ of the change of α / α̂ from one 5 m piece of a leg to the next "
        "(leg_warp.warped_leg_length).",
    )
    joint_hard_iron: bool = knob(
        False, "After the last segment, re-fit one rotation and one hard-iron offset to all located segments."
    )
    join_doubtful_g: float | None = knob(
        None,
        "A segment whose fix has g above this (doubtful, or rejected) is matched again joined to its "
        "straight neighbour. None = every segment on its own (the paper).",
    )
    join_short_fraction: float = knob(
        0.5,
        "With join_doubtful_g set: a segment shorter than this fraction of γ3 is always matched joined to "
        "its neighbour when that can be located.",
    )

    def __post_init__(self) -> None:
        _modes(self)
        _positive(self, "join_doubtful_g", "join_short_fraction", "warp_sigma")


STAGES: dict[str, type] = {
    "steps": StepSettings,
    "segmentation": SegmentationSettings,
    "matching": MatchSettings,
    "tracking": TrackingSettings,
    "refinement": RefinementSettings,
}
"""The stages of :class:`LocalizerSettings`, by attribute name, in the order a walk goes through them."""


@dataclass(frozen=True)
class Knob:
    """One setting as the CLI, the config files and the viewer see it."""

    name: str
    """Its one name (``gamma2``), unique across the stages: config key, JSON key, ``--gamma2``."""
    stage: str
    kind: Any
    """bool, int, float, str, or an enum class."""
    optional: bool
    """None is a value ('none' on the command line and in TOML)."""
    help: str
    alias: str | None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


@functools.cache
@typing.no_type_check
def knobs() -> list[Knob]:
    """Every setting, stage by stage, from the fields' metadata and type hints."""
    out = []
    for stage, cls in STAGES.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            args = typing.get_args(hints[f.name])
            optional = type(None) in args
            kind = next(a for a in args if a is not type(None)) if args else hints[f.name]
            out.append(Knob(f.name, stage, kind, optional, f.metadata["help"], f.metadata.get("alias")))
    return out


@functools.cache
def _stage_of() -> dict[str, str]:
    return {k.name: k.stage for k in knobs()}


# ---------------------------------------------------------------------------------------- the whole


@dataclass(frozen=True)
class LocalizerSettings:
    """All parameters of the localizer, by stage.  ``LocalizerSettings()`` is the paper's Table 2.

    Build one with a profile (:meth:`paper`, :meth:`belt`, :meth:`handheld`, :meth:`for_profile`), each
    taking knobs by name (``LocalizerSettings.belt(track=True, segment_length_m=10)``), and change one
    with :meth:`replace`.  Read a knob from its stage: ``settings.segmentation.gamma2``.
    """

    steps: StepSettings = field(default_factory=StepSettings)
    segmentation: SegmentationSettings = field(default_factory=SegmentationSettings)
    matching: MatchSettings = field(default_factory=MatchSettings)
    tracking: TrackingSettings = field(default_factory=TrackingSettings)
    refinement: RefinementSettings = field(default_factory=RefinementSettings)
    profile: Profile = Profile.PAPER
    """The profile these settings started from (re-running a profile keeps the knobs set on top of it)."""

    def __post_init__(self) -> None:
        _modes(self)

    def replace(self, **knobs_by_name: Any) -> LocalizerSettings:
        """These settings with some knobs changed, by name (``gamma2=0.3``), each validated by its stage."""
        stage_of = _stage_of()
        unknown = sorted(set(knobs_by_name) - set(stage_of) - {"profile"})
        if unknown:
            raise LocalizerError(f"unknown setting(s) {', '.join(unknown)}")
        by_stage: dict[str, dict[str, Any]] = {}
        for name, value in knobs_by_name.items():
            if name != "profile":
                by_stage.setdefault(stage_of[name], {})[name] = value
        try:
            changed = {
                stage: dataclasses.replace(getattr(self, stage), **kw) for stage, kw in by_stage.items()
            }
        except TypeError as exc:  # a value of the wrong type somewhere in a comparison
            raise LocalizerError(f"invalid setting: {exc}") from None
        if "profile" in knobs_by_name:
            changed["profile"] = knobs_by_name["profile"]
        return dataclasses.replace(self, **changed)

    def to_json(self) -> dict[str, Any]:
        """The settings stage by stage, as ``--json`` outputs print them."""
        out: dict[str, Any] = {"profile": self.profile.value}
        for stage in STAGES:
            out[stage] = {
                k: (v.value if isinstance(v, enum.Enum) else v)
                for k, v in dataclasses.asdict(getattr(self, stage)).items()
            }
        return out

    def resolved_gamma3(self) -> float:
        """γ3 in summed m/s² (eq. (13))."""
        seg = self.segmentation
        if seg.segment_length_m is not None:
            return seg.segment_length_m / self.matching.alpha_min
        if seg.gamma3 is not None:
            return seg.gamma3
        return 15.0 / self.matching.alpha_min

    def alpha_grid(self) -> list[float]:
        """The discretised α values of eq. (14)."""
        return self.matching.alpha_grid()

    def validate(self) -> LocalizerSettings:
        """Each stage validates itself when it is made; kept so callers can say so explicitly."""
        return self

    # --- profiles ----------------------------------------------------------------------------------
    @classmethod
    def paper(cls, **overrides: Any) -> LocalizerSettings:
        """The paper's algorithm as printed (Table 2; cell-centre starts, α on the grid, full 3-D fit)."""
        return cls().replace(**overrides)

    @classmethod
    def belt(cls, **overrides: Any) -> LocalizerSettings:
        """magloc's default for a belt-mounted IMU: the paper plus α refinement, sub-cell starts,
        magnetometer smoothing over one step (removes the attitude sway at step frequency), turns found
        by the gyroscope (eq. (12) without one), the rotation fitted about the measured vertical only,
        the final α from the fixes' positions and the final ĥ from one joint fit."""
        base = cls(profile=Profile.BELT).replace(
            refine_alpha=True,
            subcell=4,
            smooth_steps=1.0,
            direction_reference=DirectionReference.LAST,
            turn_detection=TurnDetection.GYRO,
            turn_step_deg=30.0,
            fit=Fit.YAW,
            distance_alpha=DistanceAlpha.FINAL,
            baseline_alpha=True,
            route_alpha=True,
            joint_hard_iron=True,
            missing_cells=MissingCells.MASK,
            # the motion rule alone (chosen on the simulated walkers, `magloc experiment steps`): on for the
            # belt since 2026-12-24 (session 9): no step while standing in 32/32 walks (29/32 without),
            # `table3`, `table4`, `missing`, `floor` (seeds 2014, 7, 31, 47) print the same; the cadence rule
            # stays off here (the belt meets the targets without it, docs/algorithm.md "Steps")
            step_min_motion=3.0,
        )
        return base.replace(**overrides)

    @classmethod
    def handheld(cls, **overrides: Any) -> LocalizerSettings:
        """A phone held in front of the walker: gyro turn detection, tilt compensation, b_z per segment,
        a wider α range, the yaw-only fit."""
        base = cls(profile=Profile.HANDHELD).replace(
            refine_alpha=True,
            subcell=4,
            smooth_steps=1.0,
            turn_detection=TurnDetection.GYRO,
            turn_step_deg=30.0,
            bz_source=BzSource.SEGMENT,
            level_magnetometer=True,
            fit=Fit.YAW,
            alpha_min=0.03,
            alpha_max=0.09,
            alpha_step=0.002,
            distance_alpha=DistanceAlpha.FINAL,
            baseline_alpha=False,
            run_alpha=True,
            # chosen by `magloc experiment realdata` (the walks' distance errors, KAIST + IPIN; the same
            # in every leave-one-dataset-out fold), docs/algorithm.md "How settings were chosen"
            alpha_refit=AlphaRefit.LEGS_WARPED,
            warp_sigma=0.05,
            in_place_steps=True,
            # since 2026-12-24 (session 10): `magloc experiment steps` (hand-held slow and impaired walkers
            # 8/8 each) and `experiment realdata` (every target out of sample), docs/algorithm.md "Steps"
            step_track_k=2.0,
            step_min_motion=3.0,
            # since 2026-12-24 (session 11): tests/test_steps.py's shorter walks, hand-held slow and
            # impaired 9/10 each (5/10 without); realdata and every localizing experiment print the same,
            # since these steps carry no length (docs/algorithm.md "Steps")
            step_bout_end_motion=2.0,
            route_alpha=True,
            joint_hard_iron=True,
            join_doubtful_g=1.1,
            # chosen by `magloc experiment realdata` (KAIST + IPIN 2023 routes; the same in every
            # leave-one-dataset-out fold), docs/algorithm.md "How settings were chosen"
            estimate_hard_iron=True,
            gamma4=1.3,
            direction_margin=2.0,
            # since 2026-12-24 (session 10): the IPIN route 24's wrong direction, docs/algorithm.md
            # "Doubtful directions and short segments"
            min_points_every_alpha=True,
            # pause_cut_s stays off: 5 s was chosen before in_place_steps; with them every candidate
            # scores the same with and without it, and the tie goes to off (docs/algorithm.md)
        )
        return base.replace(**overrides)

    @classmethod
    def for_profile(cls, profile: str | Profile, **overrides: Any) -> LocalizerSettings:
        try:
            p = Profile(profile)
        except ValueError:
            raise LocalizerError(
                f"unknown profile {profile!r}; expected one of {', '.join(PROFILES)}"
            ) from None
        return getattr(cls, p.value)(**overrides)


PROFILES = tuple(p.value for p in Profile)


def field_names() -> list[str]:
    """Every knob's name."""
    return [k.name for k in knobs()]


def _type_name(kind: object) -> str:
    if isinstance(kind, type) and issubclass(kind, enum.Enum):
        return "one of " + ", ".join(m.value for m in kind)
    return {bool: "yes/no (a boolean)", int: "an integer", float: "a number", str: "a string"}.get(
        kind,  # type: ignore[call-overload]
        str(kind),
    )


def check_value(source: object, k: Knob, value: Any) -> Any:
    """A config value of the knob's type (int where a float is expected is fine), else LocalizerError."""
    if k.optional and (value is None or (isinstance(value, str) and value.lower() in ("none", "off"))):
        return None  # JSON null, or "none" (TOML has no null)
    kind = k.kind
    if isinstance(kind, type) and issubclass(kind, enum.Enum) and isinstance(value, str):
        try:
            return kind(value)
        except ValueError:
            pass
    elif kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    elif kind in (int, str, bool) and type(value) is kind:
        return value
    raise LocalizerError(f"{source}: setting {k.name} must be {_type_name(kind)}, got {value!r}")


def load_config(path: str | Path) -> dict[str, Any]:
    """Read settings overrides from a TOML or JSON file: knobs by name at the top level or in a
    ``[localizer]`` table, or stage by stage (``[localizer.matching]``, ``{"matching": {...}}``)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise LocalizerError(f"{p}: cannot read config: {exc.strerror}") from None
    try:
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise LocalizerError(f"{p}: not valid {'JSON' if p.suffix == '.json' else 'TOML'}: {exc}") from None
    if isinstance(data, dict) and isinstance(data.get("localizer"), dict):
        outside = sorted(k for k in data if k != "localizer")
        if outside:
            raise LocalizerError(
                f"{p}: setting(s) {', '.join(outside)} outside the [localizer] table would be ignored; "
                "put them inside it"
            )
        data = data["localizer"]
    if not isinstance(data, dict):
        raise LocalizerError(f"{p}: expected a table of settings")
    by_name = {k.name: k for k in knobs()}
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if key in STAGES and isinstance(value, dict):
            for name, v in value.items():
                if name not in by_name or by_name[name].stage != key:
                    raise LocalizerError(f"{p}: unknown setting {name} in [{key}]")
                flat[name] = v
        else:
            flat[key] = value
    unknown = sorted(set(flat) - set(by_name) - {"profile"})
    if unknown:
        raise LocalizerError(f"{p}: unknown setting(s) {', '.join(unknown)}")
    if "profile" in flat and flat["profile"] not in PROFILES:
        raise LocalizerError(
            f"{p}: unknown profile {flat['profile']!r}; expected one of {', '.join(PROFILES)}"
        )
    return {k: (v if k == "profile" else check_value(p, by_name[k], v)) for k, v in flat.items()}
