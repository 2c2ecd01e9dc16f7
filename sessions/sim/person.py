"""The simulated walker: :class:`Person`, its belt mounting, random persons and the paper's persons A–I."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .pendulum import heel_gain_alpha
from .seeds import TAG_PERSON, rng_for


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mount_rotation(yaw_deg: float, tilt_deg: float = 0.0, tilt_azimuth_deg: float = 0.0) -> np.ndarray:
    """R_mount for a belt sensor whose x axis points up, walking right (towards increasing cells).

    ``R_mount = T · B0 · Rz(yaw)ᵀ`` (nav → body): Rz(yaw)ᵀ turns nav into a belt frame whose x axis is
    horizontal at ``yaw`` counter-clockwise from the walking direction; B0 maps belt (x, y, z) to sensor
    axes x = belt z (up), y = −belt y, z = belt x (out of the belt); T tilts the sensor by ``tilt_deg``
    about the body axis (0, cos a, sin a), a = ``tilt_azimuth_deg``.

    Returns
    -------
    ndarray, shape (3, 3)
        A rotation; ``R_mount @ (0, 0, 1)`` = b_z, the up direction in body (≈ body x).
    """
    b0 = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    a = np.radians(tilt_azimuth_deg)
    axis = np.array([0.0, np.cos(a), np.sin(a)])
    tilt = Rotation.from_rotvec(np.radians(tilt_deg) * axis).as_matrix()
    return tilt @ b0 @ _rot_z(np.radians(yaw_deg)).T


@dataclass(frozen=True, eq=False)
class Person:
    """A walker wearing the sensor on the belt.

    Attributes
    ----------
    label : str
    alpha : float
        α of eq. (10): step length = α · y_a,max, metres per m/s² (0.035–0.047 for a belt).
    hard_iron_body : ndarray, shape (3,)
        h of eq. (1), body frame, a.u.
    R_mount : ndarray, shape (3, 3)
        C of eq. (1) (nav → body) while walking right, without sway; see :func:`mount_rotation`.
    step_length_m, step_length_sd_m : float
        Mean and sd of the true step length, m.
    cadence_hz : float
        Steps per second.
    step_residual_m : float
        Unused since the gait model (kept so older callers still construct a Person): the per-step
        error of eq. (10) now comes from the gait (``sessions.sim.steps``) and is stored in the truth.
    sway_deg : float
        Trunk roll amplitude at stride frequency, degrees (pitch and yaw sway are 0.7 of it).
    mounting : str
        Free-form description (stored in the walk's truth).
    leg_length_m : float or None
        The inverted pendulum's length (hip height), m; None = 1.28 · ``step_length_m`` (0.53 of the
        height for a step of 0.415 of it, Table 1).
    heel_sd : float
        Per-step log-normal sd of the heel-strike impact (how hard each foot lands).
    cadence_sd : float
        Relative sd of the step period.
    stop_s : tuple of float
        Range of the stop between two legs in the same direction, s (uniform).
    gait : str
        "normal", "brisk", "slow" or "impaired" (what :func:`random_person` drew; informative).

    ``alpha`` is the person's *nominal* α: it sets the heel-strike gain so that a mean step (length
    ``step_length_m`` at ``cadence_hz``) peaks at ``step_length_m / alpha``.  Each step's peak then
    follows the gait model, not eq. (10); the walk's true α is measured from it (``WalkTruth.alpha``).
    """

    label: str
    alpha: float
    hard_iron_body: np.ndarray
    R_mount: np.ndarray
    step_length_m: float = 0.7
    step_length_sd_m: float = 0.04
    cadence_hz: float = 1.9
    step_residual_m: float = 0.03
    sway_deg: float = 3.0
    mounting: str = "belt, sensor x axis up"
    leg_length_m: float | None = None
    heel_sd: float = 0.2
    cadence_sd: float = 0.03
    stop_s: tuple[float, float] = (0.3, 0.6)
    gait: str = "normal"

    def __post_init__(self) -> None:
        h = np.asarray(self.hard_iron_body, dtype=np.float64)
        if h.shape != (3,):
            raise ValueError(f"Expected `hard_iron_body` to have shape (3,), got {h.shape}")
        r = np.asarray(self.R_mount, dtype=np.float64)
        if r.shape != (3, 3):
            raise ValueError(f"Expected `R_mount` to have shape (3, 3), got {r.shape}")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0:
            raise ValueError(f"`R_mount` is not a rotation matrix (det {np.linalg.det(r):.4f})")
        object.__setattr__(self, "hard_iron_body", h)
        object.__setattr__(self, "R_mount", r)
        checks = {"alpha": self.alpha, "step_length_m": self.step_length_m, "cadence_hz": self.cadence_hz}
        for name, value in checks.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"`{name}` must be positive, got {value}")
        for name, value in {
            "step_length_sd_m": self.step_length_sd_m,
            "step_residual_m": self.step_residual_m,
            "sway_deg": self.sway_deg,
            "heel_sd": self.heel_sd,
            "cadence_sd": self.cadence_sd,
            "stop_s[0]": self.stop_s[0],
        }.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"`{name}` must be >= 0, got {value}")

    @property
    def leg_m(self) -> float:
        """The pendulum length, m (``leg_length_m`` or 1.28 · ``step_length_m``)."""
        return float(self.leg_length_m) if self.leg_length_m is not None else 1.28 * self.step_length_m

    @property
    def b_z_body(self) -> np.ndarray:
        """The up direction in body coordinates, R_mount · (0, 0, 1) (the paper's b_z, eq. (5))."""
        return self.R_mount[:, 2].copy()


GAITS = ("normal", "brisk", "slow", "impaired")
"""The walkers :func:`random_person` draws (ranges in docs/simulator.md)."""


def random_person(rng: np.random.Generator | int, label: str = "P", *, gait: str = "normal") -> Person:
    """A plausible belt-wearing walker (parameter ranges in docs/simulator.md).

    ``gait``: "normal" (0.035–0.047 nominal α, 1.7–2.1 steps/s), "brisk" (up to 1.8 m/s, 130 steps/min),
    "slow" (0.25–0.6 m/s, 60–90 steps/min, heel-strike peaks down to about 10.3 m/s²) or "impaired"
    (short shuffling steps, an irregular cadence, soft and variable heel strikes, long stops).
    """
    if gait not in GAITS:
        raise ValueError(f"gait must be one of {', '.join(GAITS)}, got {gait!r}")
    rng = rng_for(rng, TAG_PERSON)

    def mount() -> tuple[np.ndarray, float, float, float]:
        direction = rng.normal(size=3)
        h = direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.8)
        return h, rng.uniform(-180.0, 180.0), rng.uniform(1.0, 5.0), rng.uniform(0.0, 360.0)

    if gait == "normal":  # the draws in the order they always had
        alpha = rng.uniform(0.035, 0.047)
        step = float(np.clip(alpha * rng.uniform(15.0, 19.0), 0.58, 0.82))
        h, yaw, tilt, tilt_az = mount()
        mounting = f"belt, sensor x axis up, yaw offset {yaw:.1f} deg, tilt {tilt:.1f} deg"
        return Person(
            label=label,
            alpha=float(alpha),
            hard_iron_body=h,
            R_mount=mount_rotation(yaw, tilt, tilt_az),
            step_length_m=step,
            step_length_sd_m=float(rng.uniform(0.03, 0.05)),
            cadence_hz=float(rng.uniform(1.7, 2.1)),
            step_residual_m=float(rng.uniform(0.02, 0.04)),
            sway_deg=float(rng.uniform(2.0, 4.0)),
            mounting=mounting,
        )

    h, yaw, tilt, tilt_az = mount()
    mounting = f"belt, sensor x axis up, yaw offset {yaw:.1f} deg, tilt {tilt:.1f} deg"
    leg = float(rng.uniform(0.82, 0.95))
    if gait == "brisk":
        cadence, step = rng.uniform(1.9, 130.0 / 60.0), rng.uniform(0.72, 0.83)
        gain, heel_sd, cadence_sd, stop = rng.uniform(0.28, 0.4), 0.2, 0.03, (0.3, 0.6)
    elif gait == "slow":
        cadence, step = rng.uniform(1.0, 1.5), rng.uniform(0.27, 0.42)
        gain, heel_sd, cadence_sd, stop = rng.uniform(0.45, 0.6), 0.2, 0.04, (1.0, 3.0)
    else:
        cadence, step = rng.uniform(1.05, 1.6), rng.uniform(0.25, 0.36)
        gain, heel_sd, cadence_sd, stop = rng.uniform(0.5, 0.65), 0.3, 0.08, (2.0, 5.0)
    alpha = heel_gain_alpha(float(step), float(cadence), leg, float(gain))
    return Person(
        label=label,
        alpha=alpha,
        hard_iron_body=h,
        R_mount=mount_rotation(yaw, tilt, tilt_az),
        step_length_m=float(step),
        step_length_sd_m=float(rng.uniform(0.03, 0.05)) * float(step) / 0.7,
        cadence_hz=float(cadence),
        sway_deg=float(rng.uniform(1.0, 3.0)),
        mounting=mounting,
        leg_length_m=leg,
        heel_sd=heel_sd,
        cadence_sd=cadence_sd,
        stop_s=stop,
        gait=gait,
    )


# The paper's Table 1 (height, cm) and Table 3 (α̂, ĥ) for persons A–I; B–H wore the same belt.
_PAPER_PERSONS = (
    ("A", 179, 0.042, (0.12, -0.14, 0.06), False),
    ("B", 169, 0.042, (-0.37, 0.47, -0.33), True),
    ("C", 181, 0.047, (-0.30, 0.48, -0.38), True),
    ("D", 163, 0.042, (-0.34, 0.44, -0.39), True),
    ("E", 176, 0.047, (-0.28, 0.50, -0.44), True),
    ("F", 169, 0.046, (-0.26, 0.59, -0.38), True),
    ("G", 158, 0.040, (-0.26, 0.45, -0.72), True),
    ("H", 172, 0.035, (-0.21, 0.49, -0.67), True),
    ("I", 155, 0.042, (0.20, -0.12, 0.09), False),
)


def paper_persons(seed: int) -> list[Person]:
    """Nine walkers like the paper's persons A–I: its Table 3 α̂ and ĥ taken as the true α and h.

    Step length = 0.415 · height (Table 1); B–H share one belt mounting (yaw within ±5° of a common
    one), A and I wear the sensor inside the trousers (their own yaw).  Cadence, sd, residual, sway and
    tilt are drawn from ``seed``.
    """
    rng = rng_for(seed, TAG_PERSON)
    belt_yaw = rng.uniform(-180.0, 180.0)
    persons = []
    for label, height_cm, alpha, h, same_belt in _PAPER_PERSONS:
        yaw = belt_yaw + rng.normal(0.0, 2.5) if same_belt else rng.uniform(-180.0, 180.0)
        tilt, tilt_az = rng.uniform(1.0, 5.0), rng.uniform(0.0, 360.0)
        where = "military belt" if same_belt else "inside the trousers at the belt"
        persons.append(
            Person(
                label=label,
                alpha=alpha,
                hard_iron_body=np.array(h),
                R_mount=mount_rotation(yaw, tilt, tilt_az),
                step_length_m=0.415 * height_cm / 100.0,
                step_length_sd_m=float(rng.uniform(0.03, 0.05)),
                cadence_hz=float(rng.uniform(1.7, 2.1)),
                step_residual_m=float(rng.uniform(0.02, 0.04)),
                sway_deg=float(rng.uniform(2.0, 4.0)),
                mounting=f"{where}, sensor x axis up, yaw offset {yaw:.1f} deg, tilt {tilt:.1f} deg",
            )
        )
    return persons


__all__ = ["GAITS", "Person", "mount_rotation", "paper_persons", "random_person"]
