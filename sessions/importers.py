"""Importers for surveys and walks recorded by others (CSV maps, Android logs, GetSensorData logs).

Every importer returns the session object and an :class:`ImportReport` listing each problem found
(bad rows, unsorted or duplicated timestamps, gaps, mixed rates, trimmed samples, empty cells ...):
nothing is dropped without being reported.  Usage, formats and the alignment rules: ``docs/import.md``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from .errors import SessionError
from .model import Survey, Walk, WalkTruth

# ------------------------------------------------------------------------------------------- tables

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

GAP_FACTOR = 3.0  # an interval longer than GAP_FACTOR x the median interval is a gap
IRREGULAR_TOLERANCE = 0.25  # an interval off the median by more than this fraction is irregular
MIXED_RATE_TOLERANCE = 0.05  # streams whose median rates differ by more than this fraction are "mixed"
CLOCK_OFFSET_REPORT_S = 0.05  # per-stream clock anchors further apart than this are reported
MAX_LISTED = 5  # line numbers / cells listed in one report line
_EPS = 1e-9
MAX_CELLS = 1_000_000  # 1000 km of 1 m cells: more is a wrong --cell-length or distance unit, not a building
RATE_RANGE_HZ = (1.0, 20_000.0)  # sensor rates outside this are a wrong time unit, not a phone or an MTi

_UNIT_SUFFIX = re.compile(r"(?:[\s_]+|\s*[\[(]\s*)(ut|µt|μt|nt|a\.u\.|au)\s*[\])]?$")
_LENGTH_SUFFIX = re.compile(r"\s*[\[(]\s*(m|s|ms|us|ns)\s*[\])]$")


# ------------------------------------------------------------------------------------------ reports


@dataclass(frozen=True)
class ImportIssue:
    """One kind of problem met while importing.

    Attributes
    ----------
    kind : str
        Short name: ``non_numeric``, ``wrong_field_count``, ``nan``, ``blank_line``, ``unsorted``,
        ``duplicate_time``, ``gap``, ``irregular_intervals``, ``mixed_rates``, ``clock_offset``,
        ``trimmed``, ``off_path``, ``beyond_path_ends``, ``before_origin``, ``empty_cells``,
        ``ignored_lines``, ``comment_lines``, ``fix_outside_walk``.
    count : int
        How many rows, samples, points or cells it concerns.
    details : str
        Where (file, line numbers, times, cells), in words.
    """

    kind: str
    count: int
    details: str

    def line(self) -> str:
        return f"{self.kind}: {self.count} — {self.details}"


@dataclass
class ImportReport:
    """The issues found by one import, in the order met (diagnostics, filled while importing)."""

    source: str
    issues: list[ImportIssue] = field(default_factory=list)

    def add(self, kind: str, count: int, details: str) -> None:
        self.issues.append(ImportIssue(kind, int(count), details))

    def count(self, kind: str) -> int:
        """Total count of the issues of ``kind`` (0 when there are none)."""
        return sum(issue.count for issue in self.issues if issue.kind == kind)

    def kinds(self) -> list[str]:
        return [issue.kind for issue in self.issues]

    def lines(self) -> list[str]:
        """One line per issue, for stderr."""
        return [issue.line() for issue in self.issues]

    def summary(self) -> str:
        """All issues on one line (stored in the session's labels / metadata)."""
        return "; ".join(self.lines()) if self.issues else "no issues"


def _list_some(values: Sequence[object], what: str = "lines") -> str:
    shown = ", ".join(str(v) for v in values[:MAX_LISTED])
    more = f" (and {len(values) - MAX_LISTED} more)" if len(values) > MAX_LISTED else ""
    return f"{what} {shown}{more}"


# ------------------------------------------------------------------------------------------ parsing


def normalise_unit(unit: str, path: object = "") -> str:
    """The canonical spelling (``"uT"``, ``"nT"``, ``"a.u."``) of a magnetic unit; raises on others."""
    canonical = UNIT_ALIASES.get(unit.strip().lower())
    if canonical is None:
        raise SessionError(path, f"unknown magnetic unit {unit!r}; expected uT, nT or a.u.")
    return canonical


def _split_unit(name: str) -> tuple[str, str | None]:
    """Normalise a column name, taking off a unit suffix: ``" Mag_X (uT)"`` → ``("mag_x", "uT")``."""
    base = name.strip().lower()
    match = _UNIT_SUFFIX.search(base)
    unit = None
    if match and match.start() > 0:
        unit = UNIT_ALIASES[match.group(1)]
        base = base[: match.start()]
    base = _LENGTH_SUFFIX.sub("", base).strip()
    return base, unit


@dataclass(frozen=True)
class _Table:
    """Rows of a delimited text file that have the header's field count, with their 1-based line numbers."""

    path: Path
    header: list[str]
    rows: list[list[str]]
    line_numbers: list[int]
    rows_read: int


def _read_table(path: Path, report: ImportReport, *, what: str) -> _Table:
    if not path.exists():
        raise SessionError(path, f"no such {what} file")
    if path.is_dir():
        raise SessionError(path, f"is a directory, expected a {what} CSV file")
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise SessionError(path, f"unreadable: {exc.strerror}") from None
    lines = text.splitlines()
    delimiter = ","
    header: list[str] | None = None
    rows: list[list[str]] = []
    numbers: list[int] = []
    blank: list[int] = []
    comments: list[int] = []
    short: list[int] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            blank.append(number)
            continue
        if line.lstrip().startswith("#"):
            comments.append(number)
            continue
        if header is None:
            counts = {d: line.count(d) for d in (",", ";", "\t")}
            delimiter = max(counts, key=lambda d: counts[d]) if max(counts.values()) else ","
            header = next(csv.reader([line], delimiter=delimiter))
            continue
        fields = next(csv.reader([line], delimiter=delimiter))
        if len(fields) != len(header):
            short.append(number)
            continue
        rows.append(fields)
        numbers.append(number)
    if header is None:
        raise SessionError(path, "is empty (no header line)")
    rows_read = len(rows) + len(short)
    name = path.name
    if blank:
        report.add("blank_line", len(blank), f"{name}: blank {_list_some(blank)} skipped")
    if comments:
        report.add("comment_lines", len(comments), f"{name}: '#' comment {_list_some(comments)} skipped")
    if short:
        report.add(
            "wrong_field_count",
            len(short),
            f"{name}: rows without the header's {len(header)} fields skipped, {_list_some(short)}",
        )
    return _Table(path, header, rows, numbers, rows_read)


def _numeric(table: _Table, columns: Sequence[int], report: ImportReport) -> tuple[np.ndarray, np.ndarray]:
    """The numeric values of ``columns`` for the rows where all are finite numbers; the rest reported.

    Returns
    -------
    values : ndarray, shape (N, len(columns))
    line_numbers : ndarray of int, shape (N,)
    """
    values: list[list[float]] = []
    kept: list[int] = []
    non_numeric: list[int] = []
    not_finite: list[int] = []
    for fields, number in zip(table.rows, table.line_numbers, strict=True):
        try:
            row = [float(fields[i]) for i in columns]
        except ValueError:
            non_numeric.append(number)
            continue
        if not all(np.isfinite(row)):
            not_finite.append(number)
            continue
        values.append(row)
        kept.append(number)
    name = table.path.name
    if non_numeric:
        report.add(
            "non_numeric",
            len(non_numeric),
            f"{name}: rows with a non-numeric value skipped, {_list_some(non_numeric)}",
        )
    if not_finite:
        report.add(
            "nan",
            len(not_finite),
            f"{name}: rows with NaN or infinite values skipped, {_list_some(not_finite)}",
        )
    if not values:
        raise SessionError(table.path, f"no valid rows ({table.rows_read} data rows read, none usable)")
    return np.asarray(values, dtype=np.float64).reshape(-1, len(columns)), np.asarray(kept, dtype=np.int64)


def _find_columns(
    table: _Table,
    roles: dict[str, tuple[str, ...]],
    wanted: Sequence[str],
) -> tuple[list[int], str | None]:
    """Indices of the columns playing each role in ``wanted``, and the unit their names say (if any)."""
    names = [_split_unit(h) for h in table.header]
    indices: list[int] = []
    problems: list[str] = []
    units: set[str] = set()
    for role in wanted:
        hits = [i for i, (base, _) in enumerate(names) if base in roles[role]]
        if len(hits) == 1:
            indices.append(hits[0])
            unit = names[hits[0]][1]
            if unit is not None and role.startswith("mag"):
                units.add(unit)
        elif not hits:
            problems.append(f"no {role} column (spellings: {', '.join(roles[role][:6])}, ...)")
        else:
            problems.append(f"{role} is ambiguous ({', '.join(repr(table.header[i].strip()) for i in hits)})")
    if problems:
        found = ", ".join(repr(h.strip()) for h in table.header)
        raise SessionError(
            table.path, f"{'; '.join(problems)}; columns found: {found}; name them with --columns"
        )
    if len(units) > 1:
        raise SessionError(table.path, f"the field columns name different units: {sorted(units)}")
    return indices, (units.pop() if units else None)


def _named_columns(table: _Table, names: Sequence[str]) -> list[int]:
    headers = [h.strip().lower() for h in table.header]
    indices: list[int] = []
    missing: list[str] = []
    keys = [n.strip().lower() for n in names]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise SessionError(table.path, f"--columns names {', '.join(map(repr, repeated))} more than once")
    for name in names:
        key = name.strip().lower()
        if headers.count(key) == 1:
            indices.append(headers.index(key))
        elif headers.count(key) > 1:
            raise SessionError(table.path, f"column {name!r} appears {headers.count(key)} times")
        else:
            missing.append(name)
    if missing:
        found = ", ".join(repr(h.strip()) for h in table.header)
        names_missing = ", ".join(map(repr, missing))
        raise SessionError(table.path, f"no column named {names_missing}; columns found: {found}")
    return indices


def _resolve_unit(path: Path, unit: str | None, named: str | None) -> str:
    if unit is None:
        if named is None:
            raise SessionError(path, "the magnetic unit is not in the column names; pass --unit uT|nT|a.u.")
        return named
    canonical = normalise_unit(unit, path)
    if named is not None and named != canonical:
        raise SessionError(path, f"--unit {canonical} contradicts the column names, which say {named}")
    return canonical


def _check_magnitude(path: Path, field_values: np.ndarray, unit: str, what: str) -> float:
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


# ------------------------------------------------------------------------------------------- survey


def _project_onto_polyline(
    points_xy: np.ndarray,
    vertices_xy: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project points onto a polyline.

    Parameters
    ----------
    points_xy : ndarray, shape (N, 2)
        Points, metres.
    vertices_xy : ndarray, shape (V, 2), V >= 2
        The polyline's vertices, metres.

    Returns
    -------
    along_m : ndarray, shape (N,)
        Distance along the polyline from its first vertex to the nearest point on it.
    offset_m : ndarray, shape (N,)
        Distance from each point to the polyline.
    beyond : ndarray of bool, shape (N,)
        True where the nearest point is an end of the polyline and the point lies past it.
    """
    a = vertices_xy[:-1]  # (S, 2)
    d = vertices_xy[1:] - a
    seg_len = np.linalg.norm(d, axis=1)  # (S,)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    rel = points_xy[:, None, :] - a[None, :, :]  # (N, S, 2)
    t_raw = np.einsum("nsk,sk->ns", rel, d) / seg_len**2
    t = np.clip(t_raw, 0.0, 1.0)
    nearest = a[None] + t[..., None] * d[None]
    dist = np.linalg.norm(points_xy[:, None, :] - nearest, axis=2)  # (N, S)
    k = np.argmin(dist, axis=1)
    rows = np.arange(points_xy.shape[0])
    along = start[k] + t[rows, k] * seg_len[k]
    tk = t_raw[rows, k]
    beyond = ((k == 0) & (tk < -_EPS)) | ((k == len(seg_len) - 1) & (tk > 1 + _EPS))
    return along, dist[rows, k], beyond


def _parse_path(path_xy: Sequence[float] | np.ndarray, source: Path) -> np.ndarray:
    flat = np.asarray(path_xy, dtype=np.float64).ravel()
    if flat.size < 4 or flat.size % 2:
        raise SessionError(
            source, f"--path needs X0,Y0,X1,Y1[,X2,Y2...] (an even count >= 4), got {flat.size} numbers"
        )
    vertices = flat.reshape(-1, 2)
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    if np.any(seg <= 0) or not np.all(np.isfinite(vertices)):
        raise SessionError(source, f"--path has a zero-length or non-finite segment: {flat.tolist()}")
    return vertices


def _bin_cells(
    along_m: np.ndarray,
    field_values: np.ndarray,
    n_cells: int,
    cell_length_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-cell mean, std (ddof 0) and count; NaN for empty cells.  ``along_m`` must lie in [0, n G]."""
    index = np.minimum(np.floor(along_m / cell_length_m + _EPS).astype(np.int64), n_cells - 1)
    count = np.bincount(index, minlength=n_cells)
    total = np.zeros((n_cells, 3))
    total_sq = np.zeros((n_cells, 3))
    np.add.at(total, index, field_values)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count[:, None]
        centred = field_values - mean[index]
        np.add.at(total_sq, index, centred**2)
        std = np.sqrt(total_sq / count[:, None])
    mean[count == 0] = np.nan
    std[count == 0] = np.nan
    return mean, std, count


def import_survey_csv(
    path: str | os.PathLike[str],
    *,
    unit: str | None,
    cell_length_m: float,
    path_xy: Sequence[float] | np.ndarray | None = None,
    max_offset_m: float | None = None,
    columns: Sequence[str] | None = None,
    origin_m: float = 0.0,
    corridor: str | None = None,
    n_cells: int | None = None,
) -> tuple[Survey, ImportReport]:
    """Read a survey from a CSV of positions and 3-axis field values, averaged into cells.

    Parameters
    ----------
    path : path-like
        The CSV file (``,``, ``;`` or tab separated, one header line).
    unit : str or None
        ``"uT"``, ``"nT"`` or ``"a.u."`` (aliases: µT, au); None to take it from the column names.
    cell_length_m : float
        G, the cell length in metres.
    path_xy : sequence of float, shape (2 V,), or None
        2-D mode: the corridor's polyline ``X0, Y0, X1, Y1, ...`` in the file's coordinates (metres).
        Points within ``max_offset_m`` are projected onto it; their distance from its first vertex is
        the position along the corridor.  None: 1-D mode, a distance column.
    max_offset_m : float or None
        2-D mode: the largest distance from the polyline kept; default ``min(G / 2, 0.5)``.
    columns : sequence of str or None
        Column names ``X, Y, MX, MY, MZ`` (2-D) or ``D, MX, MY, MZ`` (1-D), instead of guessing.
    origin_m : float
        1-D mode: the distance at the outer edge of cell 1.
    corridor : str or None
        The corridor name; default the file's stem.
    n_cells : int or None
        Number of cells; default: 2-D ``ceil(path length / G)``, 1-D enough to hold the farthest point.

    Returns
    -------
    survey : Survey
        Cell means, per-axis std and counts (0 and NaN for empty cells), the signature in the file's
        own axes and unit.
    report : ImportReport
    """
    source = Path(path)
    report = ImportReport(str(source))
    if not cell_length_m > 0:
        raise SessionError(source, f"--cell-length must be positive, got {cell_length_m}")
    table = _read_table(source, report, what="survey")
    two_d = path_xy is not None
    if two_d and origin_m != 0.0:
        raise SessionError(
            source, "--origin is for 1-D distance columns; with --path, distance starts at X0,Y0"
        )
    if not two_d and max_offset_m is not None:
        raise SessionError(source, "--max-offset needs --path (2-D positions)")
    if max_offset_m is not None and not max_offset_m >= 0:
        raise SessionError(source, f"--max-offset must be >= 0, got {max_offset_m}")
    if columns is not None:
        want = 5 if two_d else 4
        if len(columns) != want:
            layout = "X,Y,MX,MY,MZ (with --path)" if two_d else "D,MX,MY,MZ (without --path)"
            raise SessionError(source, f"--columns needs {want} names, {layout}; got {len(columns)}")
        indices = _named_columns(table, columns)
        named_unit = None
        for name in columns[-3:]:
            named_unit = named_unit or _split_unit(name)[1]
    else:
        roles = ["x", "y"] if two_d else ["distance"]
        if not two_d:
            bases = [_split_unit(h)[0] for h in table.header]
            has_xy = all(any(b in SURVEY_COLUMNS[r] for b in bases) for r in ("x", "y"))
            has_d = any(b in SURVEY_COLUMNS["distance"] for b in bases)
            if has_xy and not has_d:
                found = ", ".join(repr(h.strip()) for h in table.header)
                raise SessionError(
                    source,
                    f"has x, y positions (columns found: {found}); pass --path "
                    "X0,Y0,X1,Y1 to project them onto the corridor",
                )
        indices, named_unit = _find_columns(table, SURVEY_COLUMNS, roles + ["mag_x", "mag_y", "mag_z"])
    unit = _resolve_unit(source, unit, named_unit)
    values, _ = _numeric(table, indices, report)
    field_values = values[:, -3:]
    options: dict[str, str] = {"cell_length_m": f"{cell_length_m:g}"}
    if two_d:
        vertices = _parse_path(path_xy if path_xy is not None else [], source)
        offset_limit = min(cell_length_m / 2, 0.5) if max_offset_m is None else float(max_offset_m)
        along, offset, beyond = _project_onto_polyline(values[:, :2], vertices)
        far = offset > offset_limit + _EPS
        if np.any(far):
            report.add(
                "off_path", int(far.sum()), f"points farther than {offset_limit:g} m from the path ignored"
            )
        past = beyond & ~far
        if np.any(past):
            report.add("beyond_path_ends", int(past.sum()), "points past the ends of the path ignored")
        keep = ~far & ~past
        length = float(np.linalg.norm(np.diff(vertices, axis=0), axis=1).sum())
        default_cells = int(np.ceil(length / cell_length_m - 1e-6))
        options.update(
            path=",".join(f"{v:g}" for v in vertices.ravel()),
            max_offset_m=f"{offset_limit:g}",
            path_length_m=f"{length:g}",
        )
    else:
        along = values[:, 0] - origin_m
        before = along < -_EPS
        if np.any(before):
            report.add("before_origin", int(before.sum()), f"points before the origin {origin_m:g} m ignored")
        keep = ~before
        along = np.maximum(along, 0.0)
        default_cells = int(np.floor(along[keep].max() / cell_length_m + _EPS)) + 1 if keep.any() else 0
        options["origin_m"] = f"{origin_m:g}"
    if not np.any(keep):
        raise SessionError(
            source, f"no point lies on the corridor ({table.rows_read} rows read, {values.shape[0]} valid)"
        )
    cells = default_cells if n_cells is None else int(n_cells)
    if cells < 1:
        raise SessionError(source, f"--n-cells must be at least 1, got {cells}")
    if cells > MAX_CELLS:
        raise SessionError(
            source,
            f"{cells} cells of {cell_length_m:g} m ({cells * cell_length_m:.3g} m) is more than {MAX_CELLS}: "
            "check --cell-length, --n-cells and the unit of the distance column",
        )
    along, field_kept = along[keep], field_values[keep]
    outside = along >= cells * cell_length_m + _EPS
    if np.any(outside):
        report.add("beyond_path_ends", int(outside.sum()), f"points past cell {cells} ignored")
        along, field_kept = along[~outside], field_kept[~outside]
    mean, std, count = _bin_cells(along, field_kept, cells, cell_length_m)
    if count.sum() == 0:
        raise SessionError(source, "no point falls in any cell")
    empty = [int(i) + 1 for i in np.flatnonzero(count == 0)]
    if empty:
        report.add(
            "empty_cells",
            len(empty),
            f"{_list_some(empty, 'cells' if len(empty) > 1 else 'cell')} "
            f"{'have' if len(empty) > 1 else 'has'} no point (stored as count 0 / NaN)",
        )
    median_norm = _check_magnitude(source, mean[count > 0], unit, "survey")
    if columns is not None:
        options["columns"] = ",".join(columns)
    else:
        options["columns"] = ",".join(table.header[i].strip() for i in indices)
    skipped = table.rows_read - values.shape[0]
    metadata = {
        "source_file": source.name,
        "source_path": str(source.resolve()),
        "importer": "magloc import survey",
        "importer_options": " ".join(f"{k}={v}" for k, v in options.items()),
        "unit": unit,
        "rows_read": str(table.rows_read),
        "rows_skipped": str(skipped),
        "points_used": str(int(count.sum())),
        "median_field_norm": f"{median_norm:.6g}",
        "import_report": report.summary(),
    }
    bad_lines = _bad_lines(report)
    if bad_lines:
        metadata["skipped_lines"] = bad_lines
    survey = Survey(
        corridor=corridor if corridor else source.stem,
        cell_length_m=float(cell_length_m),
        signature_nav=mean,
        std_nav=std,
        count=count,
        unit=unit,
        device="",
        created="",
        metadata=metadata,
    )
    return survey, report


def _bad_lines(report: ImportReport) -> str:
    bad = ("non_numeric", "nan", "wrong_field_count")
    return "; ".join(i.details for i in report.issues if i.kind in bad)


# --------------------------------------------------------------------------------------------- walk


@dataclass(frozen=True)
class _Stream:
    """One sensor's samples as read.

    ``time_s`` is the sensor event time (s, on the stream's own clock); ``ref_s`` (optional) the time of
    the same rows on a shared reference clock (wall clock or app clock), used to put the streams on one
    time base.
    """

    name: str
    time_s: np.ndarray
    values: np.ndarray
    ref_s: np.ndarray | None = None


def _clean_stream(stream: _Stream, source: Path, report: ImportReport) -> _Stream:
    """Sort by event time and merge duplicated timestamps (both reported)."""
    t, v, ref = stream.time_s, stream.values, stream.ref_s
    backwards = int(np.count_nonzero(np.diff(t) < 0))
    if backwards:
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        ref = ref[order] if ref is not None else None
        report.add(
            "unsorted",
            backwards,
            f"{stream.name}: {backwards} timestamps go backwards; samples sorted by time",
        )
    unique, inverse, counts = np.unique(t, return_inverse=True, return_counts=True)
    if unique.size < t.size:
        merged = np.zeros((unique.size, v.shape[1]))
        np.add.at(merged, inverse, v)
        merged /= counts[:, None]
        if ref is not None:
            ref_sum = np.zeros(unique.size)
            np.add.at(ref_sum, inverse, ref)
            ref = ref_sum / counts
        duplicates = int(t.size - unique.size)
        first = [f"{x:.6f}" for x in unique[counts > 1]]
        report.add(
            "duplicate_time",
            duplicates,
            f"{stream.name}: samples sharing a timestamp merged (mean), "
            f"{_list_some(first, 'at file times')} s",
        )
        t, v = unique, merged
    if t.size < 2:
        raise SessionError(source, f"the {stream.name} has {t.size} distinct sample time(s); 2 are needed")
    return _Stream(stream.name, t, v, ref)


@dataclass(frozen=True)
class _Gap:
    stream: str
    before_s: float
    after_s: float
    missing: int


def _intervals(stream: _Stream, t0_s: float, report: ImportReport) -> tuple[float, list[_Gap]]:
    """Median interval (s) of a cleaned stream; gaps and irregular intervals reported (times from t0_s)."""
    dt = np.diff(stream.time_s)
    median = float(np.median(dt))
    gaps: list[_Gap] = []
    for i in np.flatnonzero(dt > GAP_FACTOR * median):
        missing = max(int(round(dt[i] / median)) - 1, 1)
        gaps.append(_Gap(stream.name, float(stream.time_s[i]), float(stream.time_s[i + 1]), missing))
    off = np.abs(dt - median) > IRREGULAR_TOLERANCE * median
    irregular = np.flatnonzero(off & (dt <= GAP_FACTOR * median))
    if irregular.size:
        first = stream.time_s[irregular[0]] - t0_s
        last = stream.time_s[irregular[-1] + 1] - t0_s
        report.add(
            "irregular_intervals",
            int(irregular.size),
            f"{stream.name}: intervals off the median {median * 1e3:.2f} ms by more than "
            f"{IRREGULAR_TOLERANCE:.0%} (from {dt[irregular].min() * 1e3:.2f} to "
            f"{dt[irregular].max() * 1e3:.2f} ms) between t = {first:.3f} and {last:.3f} s",
        )
    return median, gaps


def _align(
    streams: dict[str, _Stream],
    report: ImportReport,
    *,
    source: Path,
    rate_hz: float | Literal["auto"] | None,
    window_s: tuple[float, float] | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray], float, np.ndarray]:
    """Put the streams on the accelerometer's time base (or a uniform grid).

    Returns
    -------
    base_s : ndarray, shape (N,)
        Sample times on the common clock (s; the reference clock when the streams have one).
    values : dict of str to ndarray, shape (N, 3)
        Each stream interpolated (linearly) onto ``base_s``; the accelerometer as is unless resampled.
    rate_hz : float
        The sample rate of the result (nominal: 1 / median interval).
    gaps : ndarray of int, shape (G, 2)
        (index of the first sample after a gap, samples missing), all streams.

    Notes
    -----
    Report times are seconds from ``base_s[0]``, the walk's first sample.
    """
    cleaned = {name: _clean_stream(s, source, report) for name, s in streams.items()}
    # One time base: each stream's event times moved onto the reference clock by its own median offset.
    offsets: dict[str, float] = {}
    for name, s in cleaned.items():
        offsets[name] = float(np.median(s.ref_s - s.time_s)) if s.ref_s is not None else 0.0
    for name, off in offsets.items():
        delta = off - offsets["accelerometer"]
        if name != "accelerometer" and abs(delta) > CLOCK_OFFSET_REPORT_S:
            report.add(
                "clock_offset",
                1,
                f"the {name}'s event clock and the accelerometer's differ by {delta * 1e3:+.0f} ms against "
                "the reference clock; each stream placed by its own median (reference - event) offset",
            )
    timed = {name: s.time_s + offsets[name] for name, s in cleaned.items()}
    start = max(t[0] for t in timed.values())
    end = min(t[-1] for t in timed.values())
    span_note = ""
    if window_s is not None:
        span_note = ", within the recording window of Timestamp.csv"
        start, end = max(start, window_s[0]), min(end, window_s[1])
    if not end > start:
        spans = ", ".join(f"{n} {t[0]:.3f}..{t[-1]:.3f} s" for n, t in timed.items())
        window = f", window {window_s[0]:.3f}..{window_s[1]:.3f} s" if window_s is not None else ""
        raise SessionError(source, f"the streams have no common time span ({spans}{window})")
    acc_t = timed["accelerometer"]
    acc_kept = (acc_t >= start - _EPS) & (acc_t <= end + _EPS)
    medians = {name: float(np.median(np.diff(t))) for name, t in timed.items()}
    rates = {name: 1.0 / m for name, m in medians.items()}
    lo, hi = RATE_RANGE_HZ
    odd = {name: r for name, r in rates.items() if np.isfinite(r) and not lo <= r <= hi}
    if odd:
        listed = ", ".join(f"{name} {r:.3g} Hz" for name, r in odd.items())
        raise SessionError(
            source,
            f"implausible sample rate ({listed}; expected {lo:g} Hz to {hi / 1000:g} kHz): "
            "is the time unit right (--time-unit)?",
        )
    if rate_hz is None:
        base = acc_t[acc_kept]
        rate = 1.0 / float(np.median(np.diff(base))) if base.size > 1 else rates["accelerometer"]
    else:
        rate = rates["accelerometer"] if rate_hz == "auto" else float(rate_hz)
        if not rate > 0:
            raise SessionError(source, f"--rate must be positive, got {rate_hz}")
        if rate > hi:
            raise SessionError(source, f"--rate {rate:g} Hz is above {hi / 1000:g} kHz")
        base = start + np.arange(int(np.floor((end - start) * rate + _EPS)) + 1) / rate
    if base.size < 2:
        raise SessionError(source, f"only {base.size} sample(s) in the common time span")
    t0 = float(base[0])
    gaps: list[_Gap] = []
    for name, s in cleaned.items():
        gaps.extend(_intervals(_Stream(name, timed[name], s.values), t0, report)[1])
    for g in gaps:
        report.add(
            "gap",
            g.missing,
            f"{g.stream}: {g.after_s - g.before_s:.3f} s without samples after t = {g.before_s - t0:.3f} s "
            f"(about {g.missing} samples missing; interpolated across)",
        )
    if max(rates.values()) > (1 + MIXED_RATE_TOLERANCE) * min(rates.values()):
        report.add(
            "mixed_rates",
            len(rates),
            "median rates " + ", ".join(f"{n} {r:.2f} Hz" for n, r in rates.items()),
        )
    for name, t in timed.items():
        early = int(np.count_nonzero(t < start - _EPS))
        late = int(np.count_nonzero(t > end + _EPS))
        if early or late:
            report.add(
                "trimmed",
                early + late,
                f"{name}: {early} samples before and {late} after the common time span "
                f"({end - start:.3f} s{span_note}) dropped",
            )
    out: dict[str, np.ndarray] = {}
    for name, s in cleaned.items():
        if name == "accelerometer" and rate_hz is None:
            out[name] = s.values[acc_kept]
        else:
            out[name] = np.column_stack([np.interp(base, timed[name], s.values[:, k]) for k in range(3)])
    rows: dict[int, int] = {}
    for g in gaps:
        if g.after_s < base[0] or g.before_s > base[-1]:
            continue
        index = int(np.searchsorted(base, g.after_s - _EPS))
        rows[index] = rows.get(index, 0) + g.missing
    gap_rows = np.array(sorted(rows.items()), dtype=np.int64).reshape(-1, 2)
    return base, out, rate, gap_rows


def _endpoint_truth(
    time_s: np.ndarray,
    start_at: float | None,
    end_at: float | None,
    source: Path,
) -> WalkTruth | None:
    if start_at is None and end_at is None:
        return None
    if start_at is None or end_at is None:
        raise SessionError(source, "--start-at and --end-at go together (the walk's two known endpoints)")
    return WalkTruth(
        time_s=np.array([time_s[0], time_s[-1]]),
        position_m=np.array([start_at, end_at]),
        kind="endpoints",
        mounting="hand-held",
    )


def _build_walk(
    *,
    source: Path,
    fmt: str,
    streams: dict[str, _Stream],
    report: ImportReport,
    unit: str,
    rate_hz: float | Literal["auto"] | None,
    start_at: float | None,
    end_at: float | None,
    label: str | None,
    epoch_reference: bool,
    window_s: tuple[float, float] | None = None,
    device: str = "",
    extra_labels: dict[str, str] | None = None,
    fixes: dict[str, np.ndarray] | None = None,
) -> tuple[Walk, ImportReport]:
    unit = normalise_unit(unit, source)
    if "accelerometer" not in streams:
        raise SessionError(source, "no accelerometer samples")
    if "magnetometer" not in streams:
        raise SessionError(source, "no magnetometer samples")
    base, values, rate, gaps = _align(streams, report, source=source, rate_hz=rate_hz, window_s=window_s)
    _check_magnitude(source, values["magnetometer"], unit, "magnetometer")
    time_s = base - base[0]
    truth = _endpoint_truth(time_s, start_at, end_at, source)
    if fixes is not None and fixes["time_s"].size:
        truth = _fix_truth(fixes, base, truth, report)
    start_time = ""
    if epoch_reference:
        start_time = _dt.datetime.fromtimestamp(float(base[0]), tz=_dt.timezone.utc).isoformat(
            timespec="milliseconds"
        )
    labels = {"source": str(source.resolve()), "format": fmt, "import_report": report.summary()}
    labels.update(extra_labels or {})
    if label:
        labels["person"] = label
        labels["label"] = label
    walk = Walk(
        time_s=time_s,
        acc_body=values["accelerometer"],
        mag_body=values["magnetometer"],
        gyr_body=values.get("gyroscope"),
        mag_unit=unit,
        sample_rate_hz=rate,
        gaps=gaps,
        labels=labels,
        device=device,
        start_time=start_time,
        truth=truth,
    )
    return walk, report


def _fix_truth(
    fixes: dict[str, np.ndarray], base: np.ndarray, endpoints: WalkTruth | None, report: ImportReport
) -> WalkTruth:
    """Landmark fixes (times on the common clock) as ``kind="fixes"``, with the endpoints if known."""
    t = fixes["time_s"] - base[0]
    outside = int(np.count_nonzero((fixes["time_s"] < base[0]) | (fixes["time_s"] > base[-1])))
    if outside:
        report.add(
            "fix_outside_walk",
            outside,
            "landmark fixes outside the kept time span (kept, with times < 0 or > the duration)",
        )
    position = fixes["position_m"]
    extra = {
        k: np.asarray(v, dtype=np.float64) for k, v in fixes.items() if k not in ("time_s", "position_m")
    }
    if endpoints is not None and endpoints.time_s is not None and endpoints.position_m is not None:
        t = np.concatenate([[endpoints.time_s[0]], t, [endpoints.time_s[1]]])
        position = np.concatenate([[endpoints.position_m[0]], position, [endpoints.position_m[1]]])
        extra = {k: np.concatenate([[np.nan], v, [np.nan]]) for k, v in extra.items()}
        extra["endpoint"] = np.concatenate([[1.0], np.zeros(t.size - 2), [1.0]])
    order = np.argsort(t, kind="stable")
    return WalkTruth(
        time_s=t[order],
        position_m=position[order],
        kind="fixes",
        mounting="hand-held",
        fixes_extra={k: v[order] for k, v in extra.items()},
    )


# ---------------------------------------------------------------------------------- android (KAIST)


def _read_android_stream(path: Path, name: str, report: ImportReport) -> _Stream:
    table = _read_table(path, report, what=name)
    indices = _named_columns(table, ["timeMillis", "timeNanos", "x", "y", "z"])
    values, _ = _numeric(table, indices, report)
    # timeNanos: SensorEvent.timestamp (ns, monotonic, regular); timeMillis: wall clock at delivery (ms).
    return _Stream(name, values[:, 1] * 1e-9, values[:, 2:5], ref_s=values[:, 0] * 1e-3)


def import_walk_android(
    directory: str | os.PathLike[str],
    *,
    unit: str,
    start_at: float | None = None,
    end_at: float | None = None,
    label: str | None = None,
    rate_hz: float | Literal["auto"] | None = None,
    trim_to_timestamps: bool = True,
) -> tuple[Walk, ImportReport]:
    """Read an Android walk folder (the KAIST layout).

    Parameters
    ----------
    directory : path-like
        Holds ``Accelerometer.csv`` (m/s²), ``MagneticField.csv`` (``unit``), optionally
        ``Gyroscope.csv`` (rad/s) and ``Timestamp.csv`` (start and end, epoch ms); each sensor file has
        the columns ``timeMillis,timeNanos,x,y,z``.
    unit : str
        The magnetometer's unit (Android reports µT).
    start_at, end_at : float or None
        The walker's known start and end positions along the corridor (metres from the survey's first
        cell edge), stored as ``WalkTruth(kind="endpoints")``.
    label : str or None
        Stored as ``labels["person"]`` and ``labels["label"]``.
    rate_hz : float, "auto" or None
        None: the accelerometer's own sample times; a rate: a uniform grid; "auto": a uniform grid at the
        accelerometer's median rate.
    trim_to_timestamps : bool
        Keep only the samples inside the ``Timestamp.csv`` window, when the file is there.

    Returns
    -------
    walk : Walk
    report : ImportReport

    Notes
    -----
    ``timeNanos`` is the sensor event time and sets the sample times; ``timeMillis`` (the wall clock when
    the app received the event) anchors each stream's event clock to the wall clock by the median of
    ``timeMillis - timeNanos``, which puts the streams on one base even when one sensor's event clock is
    offset (the KAIST west walk's accelerometer, by about 1.03 s).
    """
    folder = Path(directory)
    report = ImportReport(str(folder))
    if not folder.exists():
        raise SessionError(folder, "no such folder")
    if not folder.is_dir():
        raise SessionError(folder, "is not a folder (--format android-csv reads a folder of CSV files)")
    streams: dict[str, _Stream] = {}
    for name, file_name in ANDROID_FILES.items():
        file_path = folder / file_name
        if not file_path.exists():
            if name == "gyroscope":
                continue
            raise SessionError(file_path, f"no such file (the {name} is required)")
        streams[name] = _read_android_stream(file_path, name, report)
    window = None
    stamps = folder / "Timestamp.csv"
    if trim_to_timestamps and stamps.exists():
        table = _read_table(stamps, report, what="timestamp")
        marks = [float(table.header[0])] if _is_number(table.header[0]) else []
        for row in table.rows:
            marks.extend(float(f) for f in row if _is_number(f))
        if len(marks) >= 2:
            window = (marks[0] * 1e-3, marks[-1] * 1e-3)
        else:
            report.add("timestamp_file", 1, f"{stamps.name}: fewer than 2 times, not used to trim")
    return _build_walk(
        source=folder,
        fmt="android-csv",
        streams=streams,
        report=report,
        unit=unit,
        rate_hz=rate_hz,
        start_at=start_at,
        end_at=end_at,
        label=label,
        epoch_reference=True,
        window_s=window,
        device="Android phone",
        extra_labels={"timestamp_window_ms": f"{window[0] * 1e3:.0f},{window[1] * 1e3:.0f}"}
        if window
        else None,
    )


def _is_number(text: str) -> bool:
    try:
        return bool(np.isfinite(float(text)))
    except ValueError:
        return False


# ------------------------------------------------------------------------------------- GetSensorData


def import_walk_getsensordata(
    path: str | os.PathLike[str],
    *,
    unit: str = "uT",
    start_at: float | None = None,
    end_at: float | None = None,
    label: str | None = None,
    rate_hz: float | Literal["auto"] | None = None,
    fix_positions_m: Sequence[float] | None = None,
) -> tuple[Walk, ImportReport]:
    """Read a "GetSensorData" Android logger file.

    Parameters
    ----------
    path : path-like
        ``;``-separated lines ``ACCE;AppTimestamp(s);SensorTimestamp(s);X;Y;Z;Accuracy`` (also ``GYRO``,
        ``MAGN`` in µT) and ``POSI;Timestamp(s);Counter;Latitude;Longitude;floor_ID;Building_ID``;
        ``%`` starts a comment; other record types are counted and ignored.
    unit : str
        The magnetometer's unit (the format says µT).
    start_at, end_at, label, rate_hz
        As for :func:`import_walk_android`.
    fix_positions_m : sequence of float or None
        Positions along the corridor (metres) of the POSI fixes, in file order; default NaN.

    Returns
    -------
    walk : Walk
        With ``truth.kind == "fixes"`` when the file has POSI lines (the endpoints, if given, added as
        fixes with ``fixes_extra["endpoint"] == 1``).
    report : ImportReport

    Notes
    -----
    SensorTimestamp sets the sample spacing; AppTimestamp (the clock of the POSI fixes) anchors each
    stream by the median of ``AppTimestamp - SensorTimestamp``.
    """
    source = Path(path)
    report = ImportReport(str(source))
    if not source.is_file():
        raise SessionError(source, "no such file" if not source.exists() else "is not a file")
    try:
        text = source.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise SessionError(source, f"unreadable: {exc.strerror}") from None
    rows: dict[str, list[list[float]]] = {tag: [] for tag in GSD_STREAMS}
    fixes: list[list[float]] = []
    ignored: dict[str, int] = {}
    bad: dict[str, list[int]] = {}
    comments = 0
    blank: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            blank.append(number)
            continue
        if stripped.startswith("%"):
            comments += 1
            continue
        fields = [f.strip() for f in stripped.split(";")]
        tag = fields[0].upper()
        if tag in GSD_STREAMS or tag == "POSI":
            want = 7 if tag == "POSI" else 6
            try:
                if len(fields) < want:
                    raise ValueError
                numbers = [float(f) for f in fields[1:want]]
                if not all(np.isfinite(numbers)):
                    raise ValueError
            except ValueError:
                bad.setdefault(tag, []).append(number)
                continue
            (fixes if tag == "POSI" else rows[tag]).append(numbers)
        else:
            ignored[tag] = ignored.get(tag, 0) + 1
    if blank:
        report.add("blank_line", len(blank), f"{source.name}: blank {_list_some(blank)} skipped")
    if comments:
        report.add("comment_lines", comments, f"{source.name}: '%' comment lines skipped")
    for tag, bad_lines in bad.items():
        report.add(
            "bad_row",
            len(bad_lines),
            f"{source.name}: {tag} lines with missing or non-numeric fields skipped, {_list_some(bad_lines)}",
        )
    if ignored:
        report.add(
            "ignored_lines",
            sum(ignored.values()),
            "records not used: " + ", ".join(f"{tag} {n}" for tag, n in sorted(ignored.items())),
        )
    streams: dict[str, _Stream] = {}
    for tag, name in GSD_STREAMS.items():
        if rows[tag]:
            a = np.asarray(rows[tag])
            streams[name] = _Stream(name, a[:, 1], a[:, 2:5], ref_s=a[:, 0])
    if "accelerometer" not in streams:
        raise SessionError(source, "no valid ACCE (accelerometer) lines")
    if "magnetometer" not in streams:
        raise SessionError(source, "no valid MAGN (magnetometer) lines")
    fix_arrays: dict[str, np.ndarray] | None = None
    if fixes:
        f = np.asarray(fixes)
        if fix_positions_m is not None:
            if len(fix_positions_m) != f.shape[0]:
                raise SessionError(
                    source,
                    f"--fix-positions gives {len(fix_positions_m)} positions for {f.shape[0]} POSI fixes",
                )
            position = np.asarray(fix_positions_m, dtype=np.float64)
        else:
            position = np.full(f.shape[0], np.nan)
        fix_arrays = {
            "time_s": f[:, 0],
            "position_m": position,
            "counter": f[:, 1],
            "latitude": f[:, 2],
            "longitude": f[:, 3],
            "floor": f[:, 4],
            "building": f[:, 5],
        }
    elif fix_positions_m is not None:
        raise SessionError(source, "--fix-positions given but the file has no POSI lines")
    return _build_walk(
        source=source,
        fmt="getsensordata",
        streams=streams,
        report=report,
        unit=unit,
        rate_hz=rate_hz,
        start_at=start_at,
        end_at=end_at,
        label=label,
        epoch_reference=False,
        device="Android phone (GetSensorData)",
        fixes=fix_arrays,
    )


# ------------------------------------------------------------------------------------ per-sensor CSV


def _time_unit_from_name(name: str) -> str | None:
    base = name.strip().lower()
    match = re.search(r"(?:[\s_]|[\[(])(s|ms|us|µs|ns)[\])]?$", base)
    if match:
        return match.group(1).replace("µ", "u")
    if base.endswith("nanos"):
        return "ns"
    if base.endswith("millis"):
        return "ms"
    return None


def _read_csv_stream(
    path: Path,
    name: str,
    report: ImportReport,
    *,
    time_column: str | None,
    time_unit: str | None,
    columns: Sequence[str] | None,
) -> tuple[_Stream, bool]:
    table = _read_table(path, report, what=name)
    if time_column is not None:
        t_index = _named_columns(table, [time_column])[0]
    else:
        hits = [
            i for i, h in enumerate(table.header) if _LENGTH_SUFFIX.sub("", h.strip().lower()) in TIME_COLUMNS
        ]
        found = ", ".join(repr(h.strip()) for h in table.header)
        if len(hits) != 1:
            problem = "no time column" if not hits else "several time columns"
            raise SessionError(path, f"{problem} (columns found: {found}); name it with --time-column")
        t_index = hits[0]
    if columns is not None:
        if len(columns) != 3:
            raise SessionError(path, f"--columns needs 3 names X,Y,Z, got {len(columns)}")
        v_index = _named_columns(table, columns)
    else:
        v_index, _ = _find_columns(table, VECTOR_COLUMNS, ["x", "y", "z"])
    named = _time_unit_from_name(table.header[t_index])
    if time_unit is not None and named is not None and time_unit != named:
        raise SessionError(
            path,
            f"--time-unit {time_unit} contradicts column {table.header[t_index].strip()!r} (in {named}); "
            "leave --time-unit out or rename the column",
        )
    unit = time_unit or named
    if unit is None:
        raise SessionError(
            path,
            f"the time unit of column {table.header[t_index].strip()!r} is not in its "
            "name; pass --time-unit s|ms|us|ns",
        )
    if unit not in TIME_UNITS:
        raise SessionError(path, f"unknown time unit {unit!r}; expected s, ms, us or ns")
    values, _ = _numeric(table, [t_index, *v_index], report)
    t = values[:, 0] * TIME_UNITS[unit]
    epoch = bool(np.median(t) > 1e9)  # seconds since 1970 after 2001-09
    return _Stream(name, t, values[:, 1:4]), epoch


def import_walk_csv(
    acc_path: str | os.PathLike[str],
    mag_path: str | os.PathLike[str],
    gyr_path: str | os.PathLike[str] | None = None,
    *,
    unit: str,
    time_column: str | None = None,
    time_unit: str | None = None,
    columns: Sequence[str] | None = None,
    start_at: float | None = None,
    end_at: float | None = None,
    label: str | None = None,
    rate_hz: float | Literal["auto"] | None = None,
) -> tuple[Walk, ImportReport]:
    """Read a walk from one CSV file per sensor, each with its own timestamps (all on one clock).

    Parameters
    ----------
    acc_path, mag_path, gyr_path : path-like
        Accelerometer (m/s²), magnetometer (``unit``) and optional gyroscope (rad/s) files.
    unit : str
        The magnetometer's unit.
    time_column : str or None
        The time column's name; default: the one column spelled like time / t / timestamp / time_ms ...
    time_unit : str or None
        ``s``, ``ms``, ``us`` or ``ns``; default: from the column name (``time_ms``, ``t (s)``, ...).
    columns : sequence of 3 str or None
        The x, y, z column names, the same in every file; default: found by their common spellings.
    start_at, end_at, label, rate_hz
        As for :func:`import_walk_android`.
    """
    acc_file = Path(acc_path)
    report = ImportReport(str(acc_file))
    files: dict[str, Path] = {"accelerometer": acc_file, "magnetometer": Path(mag_path)}
    if gyr_path is not None:
        files["gyroscope"] = Path(gyr_path)
    streams: dict[str, _Stream] = {}
    epoch = True
    for name, file_path in files.items():
        stream, is_epoch = _read_csv_stream(
            file_path, name, report, time_column=time_column, time_unit=time_unit, columns=columns
        )
        streams[name] = stream
        epoch = epoch and is_epoch
    return _build_walk(
        source=acc_file,
        fmt="csv",
        streams=streams,
        report=report,
        unit=unit,
        rate_hz=rate_hz,
        start_at=start_at,
        end_at=end_at,
        label=label,
        epoch_reference=epoch,
        extra_labels={"files": ", ".join(str(p) for p in files.values())},
    )


def parse_floats(text: str, what: str, source: object = "") -> list[float]:
    """``"8.4,21.1,71.4,21.1"`` → ``[8.4, 21.1, 71.4, 21.1]``; raises :class:`SessionError` on junk."""
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise SessionError(source, f"{what} must be comma-separated numbers, got {text!r}") from None


def split_names(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


__all__ = [
    "ImportIssue",
    "ImportReport",
    "import_survey_csv",
    "import_walk_android",
    "import_walk_csv",
    "import_walk_getsensordata",
    "normalise_unit",
]
