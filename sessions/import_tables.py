"""The names and units an importer recognises: column spellings, magnetic and time units, file layouts.

The tables are data (a new spelling is a new entry); the functions below only read them.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import SessionError

#: Spellings of the magnetic units accepted on the command line and in column names (lower case).
UNIT_ALIASES: dict[str, str] = {
    "ut": "uT",
    "µt": "uT",
    "μt": "uT",
    "microtesla": "uT",
    "nt": "nT",
    "nanotesla": "nT",
    "a.u.": "a.u.",
    "au": "a.u.",
    "a.u": "a.u.",
}

#: Plausible range of the median field norm in each unit; outside it the unit is almost surely wrong
#: (the earth field is 25-65 µT; indoors 5-200 µT; Xsens a.u. are ~1).
PLAUSIBLE_NORM: dict[str, tuple[float, float]] = {
    "uT": (0.5, 5000.0),
    "nT": (500.0, 5.0e6),
    "a.u.": (0.02, 50.0),
}

#: Survey column roles and their spellings (compared after lower-casing, stripping spaces and any unit
#: suffix such as ``_uT``, ``(nT)`` or ``[m]``).
SURVEY_COLUMNS: dict[str, tuple[str, ...]] = {
    "x": ("x", "coord_x", "pos_x", "position_x", "east", "easting", "x_m"),
    "y": ("y", "coord_y", "pos_y", "position_y", "north", "northing", "y_m"),
    "distance": ("distance", "distance_m", "position_m", "position", "s", "s_m", "along", "along_m"),
    "mag_x": ("mag_x", "magnet_x", "magnetic_x", "mx", "bx", "magx", "field_x", "b_x", "m_x"),
    "mag_y": ("mag_y", "magnet_y", "magnetic_y", "my", "by", "magy", "field_y", "b_y", "m_y"),
    "mag_z": ("mag_z", "magnet_z", "magnetic_z", "mz", "bz", "magz", "field_z", "b_z", "m_z"),
}

#: Vector columns of a per-sensor walk CSV (``--format csv``), any sensor: a prefix and the axis.
_VECTOR_PREFIXES = (
    "",
    "acc_",
    "a",
    "acc",
    "gyr_",
    "gyro_",
    "g",
    "gyr",
    "mag_",
    "magnet_",
    "m",
    "b",
    "mag",
    "field_",
    "value_",
)
VECTOR_COLUMNS: dict[str, tuple[str, ...]] = {
    axis: (*(prefix + axis for prefix in _VECTOR_PREFIXES), f"{axis}_axis") for axis in "xyz"
}

#: Time column spellings of a per-sensor walk CSV.
TIME_COLUMNS: tuple[str, ...] = (
    "time",
    "t",
    "timestamp",
    "time_s",
    "timestamp_s",
    "seconds",
    "sec",
    "time_ms",
    "timestamp_ms",
    "time_us",
    "timestamp_us",
    "time_ns",
    "timestamp_ns",
    "timenanos",
    "timemillis",
    "elapsed",
    "elapsed_time",
)

#: Time units to seconds.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}

#: GetSensorData record tags read as sensor streams, and the stream name used in reports.
GSD_STREAMS: dict[str, str] = {"ACCE": "accelerometer", "GYRO": "gyroscope", "MAGN": "magnetometer"}

#: The KAIST / Android layout: file name of each stream in the folder.
ANDROID_FILES: dict[str, str] = {
    "accelerometer": "Accelerometer.csv",
    "magnetometer": "MagneticField.csv",
    "gyroscope": "Gyroscope.csv",
}

EPS = 1e-9  # tolerance comparing positions (m) and times (s) read from files

_UNIT_SUFFIX = re.compile(r"(?:[\s_]+|\s*[\[(]\s*)(ut|µt|μt|nt|a\.u\.|au)\s*[\])]?$")
_LENGTH_SUFFIX = re.compile(r"\s*[\[(]\s*(m|s|ms|us|ns)\s*[\])]$")


def normalise_unit(unit: str, path: object = "") -> str:
    """The canonical spelling (``"uT"``, ``"nT"``, ``"a.u."``) of a magnetic unit; raises on others."""
    canonical = UNIT_ALIASES.get(unit.strip().lower())
    if canonical is None:
        raise SessionError(path, f"unknown magnetic unit {unit!r}; expected uT, nT or a.u.")
    return canonical


def split_unit(name: str) -> tuple[str, str | None]:
    """Normalise a column name, taking off a unit suffix: ``" Mag_X (uT)"`` → ``("mag_x", "uT")``."""
    base = name.strip().lower()
    match = _UNIT_SUFFIX.search(base)
    unit = None
    if match and match.start() > 0:
        unit = UNIT_ALIASES[match.group(1)]
        base = base[: match.start()]
    base = _LENGTH_SUFFIX.sub("", base).strip()
    return base, unit


def is_time_column(header: str) -> bool:
    """Whether a column name is one of :data:`TIME_COLUMNS` (after lower-casing and a ``(s)``-like suffix)."""
    return _LENGTH_SUFFIX.sub("", header.strip().lower()) in TIME_COLUMNS


def time_unit_from_name(name: str) -> str | None:
    """The time unit a column name says (``time_ms``, ``t (s)``, ``timeNanos`` → ms, s, ns), or None."""
    base = name.strip().lower()
    match = re.search(r"(?:[\s_]|[\[(])(s|ms|us|µs|ns)[\])]?$", base)
    if match:
        return match.group(1).replace("µ", "u")
    if base.endswith("nanos"):
        return "ns"
    if base.endswith("millis"):
        return "ms"
    return None


def resolve_unit(path: Path, unit: str | None, named: str | None) -> str:
    """The magnetic unit from ``--unit`` or the column names; raises if neither says or they differ."""
    if unit is None:
        if named is None:
            raise SessionError(path, "the magnetic unit is not in the column names; pass --unit uT|nT|a.u.")
        return named
    canonical = normalise_unit(unit, path)
    if named is not None and named != canonical:
        raise SessionError(path, f"--unit {canonical} contradicts the column names, which say {named}")
    return canonical


def check_magnitude(path: Path, field_values: np.ndarray, unit: str, what: str) -> float:
    """Median |B| of ``field_values`` (N, 3); raises when it is implausible in ``unit``."""
    norms = np.linalg.norm(field_values, axis=1)
    norms = norms[np.isfinite(norms)]
    if norms.size == 0:
        return float("nan")
    median = float(np.median(norms))
    low, high = PLAUSIBLE_NORM[unit]
    if not low <= median <= high:
        guesses = [u for u, (lo, hi) in PLAUSIBLE_NORM.items() if lo <= median <= hi]
        hint = f"; it looks like {' or '.join(guesses)}" if guesses else ""
        raise SessionError(
            path,
            f"the {what} median |B| is {median:.4g}, implausible in {unit} "
            f"(expected {low:g} to {high:g}){hint}",
        )
    return median


__all__ = [
    "ANDROID_FILES",
    "EPS",
    "GSD_STREAMS",
    "PLAUSIBLE_NORM",
    "SURVEY_COLUMNS",
    "TIME_COLUMNS",
    "TIME_UNITS",
    "UNIT_ALIASES",
    "VECTOR_COLUMNS",
    "check_magnitude",
    "is_time_column",
    "normalise_unit",
    "resolve_unit",
    "split_unit",
    "time_unit_from_name",
]
