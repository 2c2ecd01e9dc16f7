"""HDF5 storage of surveys, floors and walks (layout documented in ``docs/formats.md``).

Every file carries two root attributes, ``magloc_format`` (``"survey"`` or ``"walk"``) and
``format_version`` (an integer, :data:`FORMAT_VERSION`).  Readers refuse other kinds and versions with a
:class:`~sessions.errors.SessionError` naming the file and the problem.

:class:`SurveyWriter` writes a survey one cell at a time and flushes after each cell, so that a survey
interrupted by a crash keeps every finished cell and can be resumed.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import h5py
import numpy as np

from .errors import SessionError
from .floor import Corridor, Floor, Junction
from .magic import sniff
from .model import Survey, Walk, WalkTruth, check_unit
from .safe_open import regular_file, run_guarded, trust

T = TypeVar("T")
log = logging.getLogger(__name__)

FORMAT_VERSION = 1
FLOOR_FORMAT_VERSION = 2
"""A survey of several corridors (a floor); walks and single-corridor surveys stay at 1."""
READABLE_VERSIONS = {"survey": (FORMAT_VERSION, FLOOR_FORMAT_VERSION), "walk": (FORMAT_VERSION,)}
CREATED_BY = "magloc"


def _attr_str(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


LIBVER = ("v110", "v110")
"""The HDF5 file format of finished files: the 1.10 format (superblock version 3, version-2 object
headers, fixed-array chunk indexes), whose metadata carries Jenkins checksums the library verifies on every
read.  Readable by HDF5 1.10 and later (h5py, MATLAB R2021b and later, h5dump)."""

WORKING_LIBVER = ("v108", "v108")
"""The format of a survey while :class:`SurveyWriter` fills it: the 1.8 format (superblock version 2,
checksummed object headers), which has no "file open for write" flag, so a survey cut by a crash still
opens (and resumes) without ``h5clear``.  Its chunk index (a version-1 B-tree) is not checksummed; the
writer rewrites the file in :data:`LIBVER` when it is closed."""

STRINGS_CRC = "strings_crc32"
"""Root attribute: CRC-32 of every text attribute in the file.  Variable-length strings live in the HDF5
global heap, the one piece of metadata the library does not checksum."""


def _new_file(path: str | os.PathLike[str], libver: tuple[str, str] = LIBVER) -> h5py.File:
    """A new HDF5 file in magloc's checksummed format."""
    return h5py.File(path, "w", libver=libver)


def _strings_crc(f: h5py.File) -> int:
    """CRC-32 of (object, attribute, text) for every text attribute but :data:`STRINGS_CRC` itself."""
    items: list[tuple[str, str, str]] = []

    def collect(name: str, obj: h5py.HLObject) -> None:
        for key in obj.attrs:
            value = obj.attrs[key]
            if key != STRINGS_CRC and isinstance(value, (str, bytes)):
                items.append((name, str(key), _attr_str(value)))

    collect("/", f)
    f.visititems(collect)
    return zlib.crc32(json.dumps(sorted(items)).encode())


def _seal(f: h5py.File) -> None:
    """Write :data:`STRINGS_CRC` (after every other attribute)."""
    f.attrs[STRINGS_CRC] = np.int64(_strings_crc(f))


STRINGS_MISMATCH = (
    f"its text attributes do not match their checksum ({STRINGS_CRC}): damaged, or edited by another "
    "program; names, labels and units may be wrong"
)


def strings_intact(f: h5py.File) -> bool | None:
    """Whether the text attributes match :data:`STRINGS_CRC` (``None``: the file has none, e.g. older)."""
    if STRINGS_CRC not in f.attrs:
        return None
    return int(f.attrs[STRINGS_CRC]) == _strings_crc(f)


def _check_strings(f: h5py.File, path: object) -> None:
    """Warn (not refuse: a label edited with h5py is not damage) when the text attributes changed."""
    if strings_intact(f) is False:
        log.warning("%s: %s", path, STRINGS_MISMATCH)


def _dataset(group: h5py.Group, name: str, data: Any, *, crc: bool = True) -> h5py.Dataset:
    """A dataset with a Fletcher-32 checksum on every chunk (an empty one stays contiguous: it has no
    data to protect, and zero-sized chunks do not exist)."""
    array = np.ascontiguousarray(data)
    if array.size == 0 or array.ndim == 0:
        ds = group.create_dataset(name, data=array)
    else:
        ds = group.create_dataset(name, data=array, fletcher32=True)
    if crc:
        _stamp_crc(ds, array)
    return ds


DATA_CRC = "crc32"
"""Dataset attribute: CRC-32 of the dataset's values (C order, as stored).  Fletcher-32 cannot see a
chunk zeroed together with its checksum (its sum of zeros is zero); this can."""


def _stamp_crc(ds: h5py.Dataset, array: np.ndarray) -> None:
    ds.attrs[DATA_CRC] = np.int64(zlib.crc32(np.ascontiguousarray(array).tobytes()))


def _verified(ds: h5py.Dataset, path: object, name: str) -> np.ndarray:
    """The values of ``ds``, checked against its :data:`DATA_CRC` when it has one."""
    array = np.asarray(ds[()])
    if DATA_CRC in ds.attrs and int(ds.attrs[DATA_CRC]) != zlib.crc32(np.ascontiguousarray(array).tobytes()):
        raise SessionError(path, f"dataset '{name}' does not match its checksum ({DATA_CRC}): damaged")
    return array


def _check_file(path: str | os.PathLike[str], kind: str) -> Path:
    """What can be told without the HDF5 library (in this process): a regular file with the HDF5 magic."""
    path = regular_file(path)
    what = sniff(path)
    if what == "mcap":
        raise SessionError(path, f"is an MCAP walk, expected an HDF5 magloc {kind}")
    if what == "mcap-cut":
        size = path.stat().st_size
        raise SessionError(path, f"is a truncated MCAP file ({size} bytes), expected an HDF5 magloc {kind}")
    if what != "hdf5":
        raise SessionError(path, f"not an HDF5 file (expected a magloc {kind} session)")
    return path


def _open_for_reading(path: str | os.PathLike[str], kind: str) -> h5py.File:
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SessionError(path, f"unreadable HDF5 (truncated or damaged?): {_first_line(exc)}") from None
    try:
        found = _attr_str(f.attrs.get("magloc_format", ""))
        if not found:
            raise SessionError(path, "not a magloc session (no 'magloc_format' attribute)")
        if found != kind:
            raise SessionError(path, f"is a magloc {found}, expected a {kind}")
        version = f.attrs.get("format_version")
        readable = READABLE_VERSIONS[kind]
        if version is None or int(version) not in readable:
            said = " and ".join(str(v) for v in readable)
            raise SessionError(path, f"format version {version} is not supported (this magloc reads {said})")
        _check_strings(f, path)
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        f.close()
        raise SessionError(path, f"unreadable HDF5 (damaged?): {_first_line(exc)}") from None
    except SessionError:
        f.close()
        raise
    return f


def _catching(fn: Callable[[Path], T], path: Path) -> T:
    """``fn(path)`` with whatever a damaged file makes h5py raise turned into one :class:`SessionError`
    (h5py raises ``RuntimeError`` for a bad symbol table, ``KeyError`` or ``OSError`` for others)."""
    try:
        return fn(path)
    except SessionError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise SessionError(path, f"unreadable HDF5 (damaged?): {_first_line(exc)}") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _read(f: h5py.File, path: object, name: str) -> np.ndarray:
    if name not in f:
        raise SessionError(path, f"missing dataset '{name}'")
    return _read_dataset(f, path, name)


def _read_optional(f: h5py.File, path: object, name: str) -> np.ndarray | None:
    return _read_dataset(f, path, name) if name in f else None


def _read_dataset(f: h5py.File, path: object, name: str) -> np.ndarray:
    try:
        return _verified(f[name], path, name)
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise SessionError(path, f"dataset '{name}' is unreadable (damaged?): {_first_line(exc)}") from None


def _require_attr(f: h5py.Group, path: object, name: str) -> Any:
    if name not in f.attrs:
        raise SessionError(path, f"missing attribute '{name}'")
    return f.attrs[name]


def _write_root(f: h5py.File, kind: str) -> None:
    f.attrs["magloc_format"] = kind
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["created_by"] = CREATED_BY


def _write_str_attrs(group: h5py.Group, values: dict[str, str]) -> None:
    for key, value in values.items():
        group.attrs[str(key)] = str(value)


def _read_str_attrs(group: h5py.Group) -> dict[str, str]:
    return {str(k): _attr_str(v) for k, v in group.attrs.items()}


# --------------------------------------------------------------------------------------------- survey


def save_survey(survey: Survey, path: str | os.PathLike[str]) -> None:
    """Write ``survey`` to ``path`` (replacing it), atomically through a temporary file."""
    _save_survey(survey, path, LIBVER)


def _save_survey(survey: Survey, path: str | os.PathLike[str], libver: tuple[str, str]) -> None:
    """Write ``survey``; in :data:`WORKING_LIBVER` (a survey being recorded) without :data:`DATA_CRC`,
    which a crash between a cell's values and its checksum would leave wrong."""
    crc = libver == LIBVER
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with _new_file(tmp, libver) as f:
        _write_survey_header(
            f,
            survey.corridor,
            survey.cell_length_m,
            survey.unit,
            survey.device,
            survey.created,
            survey.metadata,
        )
        _dataset(f, "signature_nav", survey.signature_nav, crc=crc)
        _dataset(f, "std_nav", survey.std_nav, crc=crc)
        _dataset(f, "count", survey.count, crc=crc)
        _annotate_survey(f, survey.unit)
        _seal(f)
        f.flush()
        os.fsync(f.id.get_vfd_handle())
    os.replace(tmp, path)
    trust(path)


def _write_survey_header(
    f: h5py.File,
    corridor: str,
    cell_length_m: float,
    unit: str,
    device: str,
    created: str,
    metadata: dict[str, str],
) -> None:
    _write_root(f, "survey")
    f.attrs["corridor"] = corridor
    f.attrs["cell_length_m"] = float(cell_length_m)
    f.attrs["unit"] = check_unit(unit)
    f.attrs["device"] = device
    f.attrs["created"] = created or _dt.date.today().isoformat()
    _write_str_attrs(f.require_group("metadata"), metadata)


def _annotate_survey(f: h5py.File, unit: str) -> None:
    f["signature_nav"].attrs["unit"] = unit
    f["signature_nav"].attrs["frame"] = "nav: x along the corridor (increasing cells), z up"
    f["std_nav"].attrs["unit"] = unit
    f["count"].attrs["meaning"] = "samples averaged into each cell; 0 = cell not surveyed"


def load_survey(path: str | os.PathLike[str]) -> Survey:
    """Read a survey; raises :class:`SessionError` naming the file and what is wrong.

    The HDF5 library reads it in a forked child with a time limit (``sessions.safe_open``), so a damaged
    file that would crash or hang the library is one error, not a dead process."""
    p = _check_file(path, "survey")
    return run_guarded(p, _catching, _load_survey, p)


def _load_survey(path: Path) -> Survey:
    with _open_for_reading(path, "survey") as f:
        if int(f.attrs["format_version"]) == FLOOR_FORMAT_VERSION:
            floor = read_floor(f, path)
            if len(floor.corridors) != 1:
                raise SessionError(
                    path,
                    f"is a floor of {len(floor.corridors)} corridors ({', '.join(floor.names)}); "
                    "this takes a single-corridor survey",
                )
            return floor.survey(0)
        signature = _read(f, path, "signature_nav")
        std = _read(f, path, "std_nav")
        count = _read(f, path, "count")
        try:
            return Survey(
                corridor=_attr_str(f.attrs.get("corridor", "")),
                cell_length_m=float(_require_attr(f, path, "cell_length_m")),
                signature_nav=signature,
                std_nav=std,
                count=count,
                unit=_attr_str(_require_attr(f, path, "unit")),
                device=_attr_str(f.attrs.get("device", "")),
                created=_attr_str(f.attrs.get("created", "")),
                metadata=_read_str_attrs(f["metadata"]) if "metadata" in f else {},
            )
        except ValueError as exc:
            raise SessionError(path, str(exc)) from None


# ---------------------------------------------------------------------------------------------- floor
# A survey of several corridors and their junctions: format version 2 (docs/formats.md, "Floor survey").
# A version-1 file opens as a floor of one corridor; a version-2 file of one corridor opens as a survey.

FLOOR_FRAME = "floor: x, y on the floor plan (m), z up"


def save_floor(floor: Floor, path: str | os.PathLike[str]) -> None:
    """Write ``floor`` (replacing ``path``) atomically, as format version 2."""
    _save_floor(floor, path, LIBVER)


def _save_floor(floor: Floor, path: str | os.PathLike[str], libver: tuple[str, str]) -> None:
    """Write ``floor``; in :data:`WORKING_LIBVER` (a floor being surveyed) without :data:`DATA_CRC`, as
    :func:`_save_survey`."""
    crc = libver == LIBVER
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with _new_file(tmp, libver) as f:
        _write_root(f, "survey")
        f.attrs["format_version"] = FLOOR_FORMAT_VERSION
        f.attrs["floor"] = floor.name
        f.attrs["corridor"] = floor.name  # what a version-1 reader shows as the survey's name
        f.attrs["cell_length_m"] = float(floor.cell_length_m)
        f.attrs["unit"] = floor.unit
        f.attrs["device"] = floor.device
        f.attrs["created"] = floor.created
        _write_str_attrs(f.require_group("metadata"), floor.metadata)
        corridors = f.create_group("corridors")
        corridors.attrs["order"] = ",".join(str(i) for i in range(len(floor.corridors)))
        for i, c in enumerate(floor.corridors):
            g = corridors.create_group(f"{i:03d}")
            g.attrs["name"] = c.name
            _dataset(g, "polyline_xy", c.polyline_xy, crc=crc)
            _dataset(g, "signature_nav", c.signature_floor, crc=crc)
            _dataset(g, "std_nav", c.std_floor, crc=crc)
            _dataset(g, "count", c.count, crc=crc)
            g["signature_nav"].attrs["unit"] = floor.unit
            g["signature_nav"].attrs["frame"] = FLOOR_FRAME
            g["std_nav"].attrs["unit"] = floor.unit
            g["count"].attrs["meaning"] = "samples averaged into each cell; 0 = cell not surveyed"
        j = f.create_group("junctions")
        rows = [(k, c, s) for k, jn in enumerate(floor.junctions) for c, s in jn.members]
        _dataset(j, "xy", np.array([jn.xy for jn in floor.junctions], dtype=np.float64).reshape(-1, 2))
        _dataset(j, "junction", np.array([r[0] for r in rows], dtype=np.int64))
        _dataset(j, "corridor", np.array([r[1] for r in rows], dtype=np.int64))
        _dataset(j, "at_m", np.array([r[2] for r in rows], dtype=np.float64))
        _seal(f)
        f.flush()
        os.fsync(f.id.get_vfd_handle())
    os.replace(tmp, path)
    trust(path)


def read_floor(f: h5py.File, path: object) -> Floor:
    """The floor in an open version-2 survey file."""
    if "corridors" not in f:
        raise SessionError(path, "missing group 'corridors'")
    groups = sorted(f["corridors"].keys())
    corridors = []
    try:
        for key in groups:
            g = f["corridors"][key]
            where = f"corridors/{key}"
            corridors.append(
                Corridor(
                    name=_attr_str(g.attrs.get("name", key)),
                    polyline_xy=_read(f, path, f"{where}/polyline_xy"),
                    signature_floor=_read(f, path, f"{where}/signature_nav"),
                    std_floor=_read(f, path, f"{where}/std_nav"),
                    count=_read(f, path, f"{where}/count"),
                )
            )
        xy = _read(f, path, "junctions/xy").reshape(-1, 2)
        junction = _read(f, path, "junctions/junction")
        corridor = _read(f, path, "junctions/corridor")
        at = _read(f, path, "junctions/at_m")
        if not (junction.shape == corridor.shape == at.shape):
            raise ValueError("junction tables differ in length")
        if junction.size and (junction.min() < 0 or junction.max() >= xy.shape[0]):
            raise ValueError("junction table names a junction that is not in 'junctions/xy'")
        junctions = tuple(
            Junction(
                xy=(float(xy[k, 0]), float(xy[k, 1])),
                members=tuple(
                    sorted(
                        (int(c), float(s))
                        for c, s in zip(corridor[junction == k], at[junction == k], strict=True)
                    )
                ),
            )
            for k in range(xy.shape[0])
        )
        return Floor(
            name=_attr_str(f.attrs.get("floor", "")),
            cell_length_m=float(_require_attr(f, path, "cell_length_m")),
            corridors=tuple(corridors),
            junctions=junctions,
            unit=_attr_str(_require_attr(f, path, "unit")),
            device=_attr_str(f.attrs.get("device", "")),
            created=_attr_str(f.attrs.get("created", "")),
            metadata=_read_str_attrs(f["metadata"]) if "metadata" in f else {},
        )
    except ValueError as exc:
        raise SessionError(path, str(exc)) from None


def _load_floor(path: Path) -> Floor:
    with _open_for_reading(path, "survey") as f:
        if int(f.attrs["format_version"]) == FLOOR_FORMAT_VERSION:
            return read_floor(f, path)
    return Floor.from_survey(_load_survey(path))


def load_floor(path: str | os.PathLike[str]) -> Floor:
    """Read a survey file as a floor (a version-1 single-corridor survey is a floor of one corridor);
    raises :class:`SessionError` naming the file and what is wrong."""
    p = _check_file(path, "survey")
    return run_guarded(p, _catching, _load_floor, p)


class SurveyWriter:
    """Write a survey cell by cell, flushing after each, so that every finished cell survives a crash.

    Opening an existing survey file with the same cell count and length resumes it: cells already
    recorded are kept and :attr:`missing` tells which remain.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        n_cells: int,
        cell_length_m: float,
        unit: str = "a.u.",
        corridor: str = "",
        device: str = "",
        metadata: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            existing = load_survey(self.path)
            if existing.n_cells != n_cells or not np.isclose(existing.cell_length_m, cell_length_m):
                raise SessionError(
                    self.path,
                    f"holds a survey of {existing.n_cells} cells of {existing.cell_length_m} m; "
                    f"cannot resume it as {n_cells} cells of {cell_length_m} m",
                )
            _save_survey(existing, self.path, WORKING_LIBVER)  # a finished file is in LIBVER
            self._file = h5py.File(self.path, "r+")
        else:
            self._file = _new_file(self.path, WORKING_LIBVER)
            _write_survey_header(self._file, corridor, cell_length_m, unit, device, "", metadata or {})
            _dataset(self._file, "signature_nav", np.full((n_cells, 3), np.nan), crc=False)
            _dataset(self._file, "std_nav", np.full((n_cells, 3), np.nan), crc=False)
            _dataset(self._file, "count", np.zeros(n_cells, dtype=np.int64), crc=False)
            _annotate_survey(self._file, unit)
            _seal(self._file)
            self._file.flush()
        self.n_cells = n_cells

    @property
    def missing(self) -> list[int]:
        """1-based numbers of the cells not yet recorded."""
        return [int(i) + 1 for i in np.flatnonzero(self._file["count"][()] <= 0)]

    def write_cell(self, cell: int, mean: np.ndarray, std: np.ndarray, count: int) -> None:
        """Store cell ``cell`` (1-based) and flush it to disk."""
        if not 1 <= cell <= self.n_cells:
            raise ValueError(f"cell {cell} is outside 1..{self.n_cells}")
        i = cell - 1
        self._file["signature_nav"][i] = np.asarray(mean, dtype=np.float64)
        self._file["std_nav"][i] = np.asarray(std, dtype=np.float64)
        self._file["count"][i] = int(count)
        self._file.flush()
        os.fsync(self._file.id.get_vfd_handle())

    def close(self) -> None:
        """Close the file and rewrite it in the finished format (:data:`LIBVER`: every chunk index
        checksummed too).  Idempotent."""
        if self._file.id.valid:
            self._file.close()
            _save_survey(_catching(_load_survey, self.path), self.path, LIBVER)

    def __enter__(self) -> SurveyWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------- walk


def save_walk(walk: Walk, path: str | os.PathLike[str]) -> None:
    """Write ``walk`` to ``path`` (replacing it), atomically through a temporary file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with _new_file(tmp) as f:
        _write_root(f, "walk")
        f.attrs["mag_unit"] = walk.mag_unit
        f.attrs["sample_rate_hz"] = float(walk.sample_rate_hz)
        f.attrs["device"] = walk.device
        f.attrs["start_time"] = walk.start_time
        _write_str_attrs(f.create_group("labels"), walk.labels)
        _dataset(f, "time_s", walk.time_s).attrs["unit"] = "s from the first sample"
        _dataset(f, "acc_body", walk.acc_body).attrs["unit"] = "m/s^2"
        _dataset(f, "mag_body", walk.mag_body).attrs["unit"] = walk.mag_unit
        if walk.gyr_body is not None:
            _dataset(f, "gyr_body", walk.gyr_body).attrs["unit"] = "rad/s"
        _dataset(f, "gaps", walk.gaps.reshape(-1, 2).astype(np.int64))
        if walk.truth is not None:
            _write_truth(f.create_group("truth"), walk.truth)
        _seal(f)
        f.flush()
        os.fsync(f.id.get_vfd_handle())
    os.replace(tmp, path)
    trust(path)


_TRUTH_EXTRA: tuple[tuple[str, str, type], ...] = (
    ("step_peak_acc", "step_peak_acc", np.float64),
    ("step_residual_m", "step_residual_m", np.float64),
    ("step_is_turn", "step_is_turn", np.int64),
    ("step_leg", "step_leg", np.int64),
    ("heading_rad", "heading_rad", np.float64),
    ("attitude_quat_xyzw", "attitude_quat_xyzw", np.float64),
    ("fix_counter", "counter", np.float64),
    ("fix_latitude_deg", "latitude", np.float64),
    ("fix_longitude_deg", "longitude", np.float64),
    ("fix_floor", "floor", np.float64),
    ("fix_building", "building", np.float64),
    ("fix_is_endpoint", "endpoint", np.float64),
    ("corridor_index", "corridor_index", np.int64),
    ("floor_xy", "floor_xy", np.float64),
)
"""WalkTruth's per-step and per-fix fields, each with its dataset under ``/truth/extra`` and the dtype
stored there (``step_is_turn`` as 0/1, ``endpoint`` as 1.0/0.0, as the files have always had them)."""


def _write_truth(g: h5py.Group, truth: WalkTruth) -> None:
    g.attrs["kind"] = truth.kind
    g.attrs["mounting"] = truth.mounting
    if truth.alpha is not None:
        g.attrs["alpha"] = float(truth.alpha)
    for name in ("time_s", "position_m", "hard_iron_body", "R_body_nav", "step_times_s", "step_lengths_m"):
        value = getattr(truth, name)
        if value is not None:
            _dataset(g, name, np.asarray(value, dtype=np.float64))
    present = [(name, key, dtype) for name, key, dtype in _TRUTH_EXTRA if getattr(truth, name) is not None]
    if present:
        extra = g.create_group("extra")
        for name, key, dtype in present:
            _dataset(extra, key, np.asarray(getattr(truth, name), dtype=dtype))


def _read_truth(g: h5py.Group) -> WalkTruth:
    where = g.file.filename

    def opt(name: str) -> np.ndarray | None:
        return np.asarray(_verified(g[name], where, f"truth/{name}"), dtype=np.float64) if name in g else None

    stored = g["extra"] if "extra" in g else {}
    extra = {
        name: _verified(stored[key], where, f"truth/extra/{key}")
        for name, key, _ in _TRUTH_EXTRA
        if key in stored
    }
    return WalkTruth(
        time_s=opt("time_s"),
        position_m=opt("position_m"),
        kind=_attr_str(g.attrs.get("kind", "trajectory")),
        alpha=float(g.attrs["alpha"]) if "alpha" in g.attrs else None,
        hard_iron_body=opt("hard_iron_body"),
        R_body_nav=opt("R_body_nav"),
        mounting=_attr_str(g.attrs.get("mounting", "")),
        step_times_s=opt("step_times_s"),
        step_lengths_m=opt("step_lengths_m"),
        **extra,
    )


def load_walk_hdf5(path: str | os.PathLike[str]) -> Walk:
    """Read a walk stored as HDF5; raises :class:`SessionError` naming the file and what is wrong (read
    through the same guard as :func:`load_survey`)."""
    p = _check_file(path, "walk")
    return run_guarded(p, _catching, _load_walk, p)


def _load_walk(path: Path) -> Walk:
    with _open_for_reading(path, "walk") as f:
        time_s = _read(f, path, "time_s")
        acc = _read(f, path, "acc_body")
        mag = _read(f, path, "mag_body")
        gyr = _read_optional(f, path, "gyr_body")
        gaps = _read_optional(f, path, "gaps")
        try:
            return Walk(
                time_s=time_s,
                acc_body=acc,
                mag_body=mag,
                gyr_body=gyr,
                mag_unit=_attr_str(_require_attr(f, path, "mag_unit")),
                sample_rate_hz=float(f.attrs.get("sample_rate_hz", 100.0)),
                gaps=gaps if gaps is not None else np.zeros((0, 2), dtype=np.int64),
                labels=_read_str_attrs(f["labels"]) if "labels" in f else {},
                device=_attr_str(f.attrs.get("device", "")),
                start_time=_attr_str(f.attrs.get("start_time", "")),
                truth=_read_truth(f["truth"]) if "truth" in f else None,
            )
        except ValueError as exc:
            raise SessionError(path, str(exc)) from None
