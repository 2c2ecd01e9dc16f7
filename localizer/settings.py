"""The localizer's settings: the paper's Table 2 as defaults, profiles, and loading from a config file.

Units.  Every magnetic threshold (γ2, γ5, the f-scale inside g) is in **a.u.** (Xsens arbitrary units,
the field over the earth-field strength at calibration): data in a.u. (an Xsens MTi) are used as they are,
data in µT or nT are converted with Xsens' definition 1 a.u. = 49 µT before any comparison (see
:func:`localizer.units.field_scale`), so a threshold means the same field whatever the sensor's unit.
f of eq. (3) is the *weighted mean* squared residual (weights summing to 1) in a.u.², so it is
comparable across α (the number of points of a segment changes with α) and across segment lengths.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from .errors import LocalizerError

PROFILES = ("belt", "paper", "handheld")


@dataclass(frozen=True)
class LocalizerSettings:
    """All parameters of the localizer.  Defaults are the paper's Table 2 plus magloc's improvements.

    Use :meth:`paper` for the paper's behaviour exactly, :meth:`handheld` for a phone held in the hand.
    """

    # --- Table 2 -----------------------------------------------------------------------------------
    gamma1: float = 0.8
    """γ1 of eq. (7): minimum b_zᵀ C e_z (cosine of the tilt between the fitted C and gravity)."""
    gamma2: float = 0.2
    """γ2 of eq. (12), a.u.: a new segment starts when two step-mean magnetometer vectors differ by more."""
    gamma3: float | None = None
    """γ3 of eq. (13), m/s² summed over steps.  None = 15 / alpha_min (Table 2)."""
    gamma4: float = 1.5
    """γ4 of Section 5.1: a match whose confidence g exceeds it is rejected."""
    gamma5: float = 0.25
    """γ5 of eqs. (19)–(20), a.u.  Table 2 gives no value: 0.25 a.u. (a quarter of the earth field)."""
    a1: float = 0.5
    """a₁ of eq. (8): weight of the f̄₁ term of the confidence g."""
    a2: float = 0.5
    """a₂ of eq. (8): weight of the f̄₁/f̄₂ term of the confidence g."""
    b1: float = 1.0
    """b₁ of eq. (8), 1/a.u.²: scale of f̄₁ inside its exponential."""
    b2: float = 1.0
    """b₂ of eq. (8): scale of the ratio f̄₁/f̄₂ inside its exponential."""
    alpha_min: float = 0.03
    """α_min of eq. (11): the shortest step per unit of peak acceleration searched (s²)."""
    alpha_max: float = 0.05
    """α_max of eq. (11): the longest step per unit of peak acceleration searched (s²)."""
    alpha_step: float = 0.002
    """Δα of eq. (14): the spacing of the α grid between α_min and α_max."""

    # --- segment generation (Section 4) ------------------------------------------------------------
    cell_length_m: float | None = None
    """G used for matching; None = the survey's own cell length (the signature is resampled otherwise)."""
    segment_length_m: float | None = None
    """γ3 expressed in metres at alpha_min (overrides gamma3 when set): γ3 = segment_length_m / alpha_min."""
    min_points: int = 6
    """N_seg below which a segment is '?' (too short).  The paper: 'practically, at least 5'; its
    Table 4 leaves a 6.1 m segment at G = 1.495 m (5 points) unlocated, hence 6."""
    turn_detection: str = "magnetometer"
    """How a direction change ends a segment: 'magnetometer' = eq. (12) only; 'gyro' = the yaw rate
    integrated about b_z (falls back to eq. (12) when the walk has no gyroscope); 'both'."""
    turn_threshold_deg: float = 45.0
    """Heading change within a segment that ends it, for turn_detection 'gyro' / 'both'."""
    balance_length: bool = False
    """Rule (13) for a replay: cut each straight run into the fewest pieces no longer than γ3, of equal
    length, rather than γ3-long pieces plus a short left-over ('?') at its end (the paper's online rule)."""
    turn_step_deg: float | None = None
    """A step whose own heading change (gyroscope) exceeds this is a turn on the spot: its length
    counts as zero instead of α · y_a,max.  None = every step counts (the paper)."""

    # --- step detection (eq. (10)) -----------------------------------------------------------------
    step_min_peak: float = 11.0
    """Minimum peak of ‖acc‖ for a step, m/s²."""
    step_min_prominence: float = 1.5
    """Minimum prominence of a step peak above its neighbouring valleys, m/s²."""
    step_min_interval_s: float = 0.3
    """Minimum time between two steps."""
    step_max_interval_s: float = 2.0
    """A longer pause between peaks ends the walking bout (the next step starts a new segment)."""
    standstill_s: float = 1.0
    """Length of the still period before the first step used for b_z (eqs. (4)–(5))."""

    # --- matching ----------------------------------------------------------------------------------
    fit: str = "full"
    """'full' = the paper's 3-D rotation + offset (Lemma 1) with the attitude gate (7); 'yaw' = rotation
    about the measured vertical b_z only (1 degree of freedom), the gate then holds by construction."""
    subcell: int = 1
    """Candidate start positions per cell: 1 = the paper (cell centres only); k > 1 also tries k-1 offsets
    in between, on the signature interpolated linearly between cell centres."""
    edge_cells: float = 0.0
    """With subcell > 1: how far (in cells) beyond the first and last cell centre a segment may start or
    end, over the end cells' values held constant (0.5 = to the corridor's ends; 0 = the centres, which
    measured better: a held value matches anything and pulls whole-corridor segments long)."""
    missing_cells: str = "exclude"
    """A window over a missing (unsurveyed) cell: 'exclude' = never matched there (the paper's reading);
    'mask' = matched on its surveyed points only (weight 0 on the missing ones in Lemma 1)."""
    mask_min_surveyed: float = 0.9
    """With missing_cells 'mask': the share of a window's points that must be surveyed (and at least 2)."""
    refine_alpha: bool = False
    """Refine α between grid points (a local search at alpha_step / 10) instead of stopping at the grid."""
    smooth_steps: float = 0.0
    """Moving-average window of the magnetometer before resampling, in step periods (0 = none)."""
    exclusion_m: float = 3.0
    """f̄2 of eq. (8) is the best candidate more than this far from the best one (same α, direction)."""
    bz_source: str = "standstill"
    """'standstill' = eqs. (4)–(5) from the still period (segment mean acceleration when absent);
    'segment' = the mean acceleration of each segment."""
    level_magnetometer: bool = False
    """Tilt-compensate each magnetometer sample with the low-passed accelerometer (hand-held phones)."""
    direction_reference: str = "last"
    """Which Ĉ, ĥ the direction test (19)–(20) uses: 'first' (the paper: Ĉ1, ĥ1) or 'last' (Ĉ_{k−1})."""

    distance_alpha: str = "current"
    """Which α turns a segment's Σ y_a,max into metres: 'current' (the paper: α̂_k as it stood after
    segment k) or 'final' (the last estimate, applied to every segment of the replayed walk)."""
    baseline_alpha: bool = False
    """After the last segment, re-estimate α from the baselines between consecutive fixes walked in the
    same direction (distance between their matched starts over Σ y_a,max between them), which is far
    longer than one segment; used as the final α when the baselines add up to at least 20 m."""

    run_alpha: bool = False
    """After the last segment, re-match every run of consecutive fixes walked in one direction (no turn
    between them) as one long segment, near where its fixes put it, and take the final α as the
    length-weighted mean of the runs' α* (a run is far longer than one segment, so its α is far better
    determined).  Takes precedence over ``baseline_alpha`` where a run is found."""
    joint_hard_iron: bool = False
    """After the last segment, re-fit one rotation (turned by C(b_z, π) for leftward segments) and one
    hard-iron offset to all located segments together; used as the final ĥ."""

    join_doubtful_g: float | None = None
    """A segment whose fix has g above this (doubtful, or rejected) is matched again joined to its
    straight neighbour (the next segment, else the previous one); its placement is read off the joined
    fix when that is located and more confident.  None = every segment on its own (the paper)."""
    join_short_fraction: float = 0.5
    """With ``join_doubtful_g`` set: a segment shorter than this fraction of γ3 (the left-over at the end
    of a straight run) is always matched joined to its neighbour when that can be located."""

    # --- tracking (continuity between segments) ----------------------------------------------------
    track: bool = False
    """Use the previous fix to predict where the next segment starts (a filter over cells)."""
    track_sigma_m: float = 2.0
    """Standard deviation of the predicted start position, metres, plus 5 % of the distance walked."""
    track_independence: float = 0.25
    """Fraction of a segment's points counted as independent when the prior meets the cost: residuals
    of neighbouring points are correlated (the field's own correlation over 1–3 m), so fewer than N_seg
    carry independent evidence; smaller = a stronger prior."""
    track_lost_margin: float = 0.15
    """Tracking also matches each segment on its own: where that fix is located and the tracked one is
    not, or they lie more than 3 σ apart and the own fix's g is lower by more than this, the track is
    lost and the own fix is taken (the backward pass then revisits the segments before it)."""

    def resolved_gamma3(self) -> float:
        """γ3 in summed m/s² (eq. (13))."""
        if self.segment_length_m is not None:
            return self.segment_length_m / self.alpha_min
        if self.gamma3 is not None:
            return self.gamma3
        return 15.0 / self.alpha_min

    def alpha_grid(self) -> list[float]:
        """The discretised α values of eq. (14): alpha_min, alpha_min + Δα, …, alpha_max."""
        n = int(round((self.alpha_max - self.alpha_min) / self.alpha_step)) + 1  # eq. (11) bounds, (14) grid
        return [self.alpha_min + i * self.alpha_step for i in range(n)]

    _POSITIVE = (
        "gamma2", "gamma3", "gamma4", "gamma5", "a1", "a2", "b1", "b2", "segment_length_m",
        "turn_threshold_deg", "turn_step_deg", "step_min_interval_s", "step_max_interval_s",
        "join_doubtful_g", "join_short_fraction", "track_sigma_m",
    )  # fmt: skip
    _NON_NEGATIVE = (
        "edge_cells", "smooth_steps", "exclusion_m", "standstill_s", "step_min_prominence",
        "track_independence", "track_lost_margin",
    )  # fmt: skip

    def validate(self) -> LocalizerSettings:
        for name in self._POSITIVE:
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise LocalizerError(f"{name} must be positive, got {value}")
        for name in self._NON_NEGATIVE:
            value = getattr(self, name)
            if not value >= 0:
                raise LocalizerError(f"{name} must be >= 0, got {value}")
        if not -1.0 <= self.gamma1 <= 1.0:
            raise LocalizerError(f"gamma1 is a cosine: need -1 <= gamma1 <= 1, got {self.gamma1}")
        if self.step_max_interval_s <= self.step_min_interval_s:
            raise LocalizerError(
                f"need step_min_interval_s < step_max_interval_s, got {self.step_min_interval_s}, "
                f"{self.step_max_interval_s}"
            )
        if not 0 < self.alpha_min <= self.alpha_max:
            raise LocalizerError(f"need 0 < alpha_min <= alpha_max, got {self.alpha_min}, {self.alpha_max}")
        if self.alpha_step <= 0:
            raise LocalizerError(f"alpha_step must be positive, got {self.alpha_step}")
        if self.min_points < 2:
            raise LocalizerError(
                f"min_points must be at least 2 (Lemma 1 needs 2 points), got {self.min_points}"
            )
        if self.fit not in ("full", "yaw"):
            raise LocalizerError(f"fit must be 'full' or 'yaw', got {self.fit!r}")
        if self.turn_detection not in ("magnetometer", "gyro", "both"):
            raise LocalizerError(
                f"turn_detection must be magnetometer, gyro or both, got {self.turn_detection!r}"
            )
        if not 0.0 < self.mask_min_surveyed <= 1.0:
            raise LocalizerError(f"need 0 < mask_min_surveyed <= 1, got {self.mask_min_surveyed}")
        if self.missing_cells not in ("exclude", "mask"):
            raise LocalizerError(f"missing_cells must be 'exclude' or 'mask', got {self.missing_cells!r}")
        if self.bz_source not in ("standstill", "segment"):
            raise LocalizerError(f"bz_source must be standstill or segment, got {self.bz_source!r}")
        if self.direction_reference not in ("first", "last"):
            raise LocalizerError(
                f"direction_reference must be first or last, got {self.direction_reference!r}"
            )
        if self.distance_alpha not in ("current", "final"):
            raise LocalizerError(f"distance_alpha must be current or final, got {self.distance_alpha!r}")
        if self.subcell < 1:
            raise LocalizerError(f"subcell must be >= 1, got {self.subcell}")
        if self.cell_length_m is not None and self.cell_length_m <= 0:
            raise LocalizerError(f"cell length must be positive, got {self.cell_length_m}")
        return self

    # --- profiles ----------------------------------------------------------------------------------
    @classmethod
    def paper(cls, **overrides: Any) -> LocalizerSettings:
        """The paper's algorithm as printed (Table 2; cell-centre starts, α on the grid, full 3-D fit)."""
        return dataclasses.replace(cls(), **overrides).validate()

    @classmethod
    def belt(cls, **overrides: Any) -> LocalizerSettings:
        """magloc's default for a belt-mounted IMU: the paper plus α refinement, sub-cell starts,
        magnetometer smoothing over one step (removes the attitude sway at step frequency), turns found
        by the gyroscope (eq. (12) without one), the rotation fitted about the measured vertical only,
        the final α from the fixes' positions and the final ĥ from one joint fit."""
        base = cls(
            refine_alpha=True,
            subcell=4,
            smooth_steps=1.0,
            direction_reference="last",
            turn_detection="gyro",
            turn_step_deg=30.0,
            fit="yaw",
            distance_alpha="final",
            baseline_alpha=True,
            joint_hard_iron=True,
            missing_cells="mask",
        )
        return dataclasses.replace(base, **overrides).validate()

    @classmethod
    def handheld(cls, **overrides: Any) -> LocalizerSettings:
        """A phone held in front of the walker: gyro turn detection, tilt compensation, b_z per segment,
        a wider α range, the yaw-only fit."""
        base = cls(
            refine_alpha=True,
            subcell=4,
            smooth_steps=1.0,
            turn_detection="gyro",
            turn_step_deg=30.0,
            bz_source="segment",
            level_magnetometer=True,
            fit="yaw",
            alpha_min=0.03,
            alpha_max=0.09,
            alpha_step=0.002,
            step_min_peak=10.5,
            step_min_prominence=1.0,
            distance_alpha="final",
            baseline_alpha=False,
            run_alpha=True,
            joint_hard_iron=True,
            join_doubtful_g=1.1,
        )
        return dataclasses.replace(base, **overrides).validate()

    @classmethod
    def for_profile(cls, profile: str, **overrides: Any) -> LocalizerSettings:
        if profile not in PROFILES:
            raise LocalizerError(f"unknown profile {profile!r}; expected one of {', '.join(PROFILES)}")
        return getattr(cls, profile)(**overrides)


def field_names() -> list[str]:
    return [f.name for f in fields(LocalizerSettings)]


def _type_name(kind: object) -> str:
    return {bool: "yes/no (a boolean)", int: "an integer", float: "a number", str: "a string"}.get(
        kind,
        str(kind),  # type: ignore[call-overload]
    )


def _check_value(source: Path, name: str, value: Any) -> Any:
    """A config value of the field's type (int where a float is expected is fine), else LocalizerError."""
    import typing

    hint = typing.get_type_hints(LocalizerSettings)[name]
    args = typing.get_args(hint)
    optional = type(None) in args
    kind = next((a for a in args if a is not type(None)), hint) if args else hint
    if optional and (value is None or (isinstance(value, str) and value.lower() in ("none", "off"))):
        return None  # JSON null, or "none" (TOML has no null)
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if kind in (int, str, bool) and type(value) is kind:
        return value
    raise LocalizerError(f"{source}: setting {name} must be {_type_name(kind)}, got {value!r}")


def load_config(path: str | Path) -> dict[str, Any]:
    """Read settings overrides from a TOML (``[localizer]`` table or top level) or JSON file."""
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
    known = set(field_names()) | {"profile"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise LocalizerError(f"{p}: unknown setting(s) {', '.join(unknown)}")
    if "profile" in data and data["profile"] not in PROFILES:
        raise LocalizerError(
            f"{p}: unknown profile {data['profile']!r}; expected one of {', '.join(PROFILES)}"
        )
    return {k: (v if k == "profile" else _check_value(p, k, v)) for k, v in data.items()}
