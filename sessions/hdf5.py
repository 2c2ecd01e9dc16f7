"""HDF5 storage of surveys and walks (layout documented in ``docs/formats.md``).

Every file carries two root attributes, ``magloc_format`` (``"survey"`` or ``"walk"``) and
``format_version`` (an integer, :data:`FORMAT_VERSION`).  Readers refuse other kinds and versions with a
:class:`~sessions.errors.SessionError` naming the file and the problem.

:class:`SurveyWriter` writes a survey one cell at a time and flushes after each cell, so that a survey
interrupted by a crash keeps every finished cell and can be resumed.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .errors import SessionError
from .magic import sniff
from .model import Survey, Walk, WalkTruth, check_unit

FORMAT_VERSION = 1
CREATED_BY = "magloc"


def _attr_str(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def _open_for_reading(path: str | os.PathLike[str], kind: str) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise SessionError(path, "no such file")
    if path.is_dir():
        raise SessionError(path, "is a directory, not a session file")
    what = sniff(path)
    if what == "mcap":
        raise SessionError(path, f"is an MCAP walk, expected an HDF5 magloc {kind}")
    if what == "mcap-cut":
        size = path.stat().st_size
        raise SessionError(path, f"is a truncated MCAP file ({size} bytes), expected an HDF5 magloc {kind}")
    if what != "hdf5":
        raise SessionError(path, f"not an HDF5 file (expected a magloc {kind} session)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SessionError(path, f"unreadable HDF5 (truncated or damaged?): {exc}") from None
    found = _attr_str(f.attrs.get("magloc_format", ""))
    if not found:
        f.close()
        raise SessionError(path, "not a magloc session (no 'magloc_format' attribute)")
    if found != kind:
        f.close()
        raise SessionError(path, f"is a magloc {found}, expected a {kind}")
    version = f.attrs.get("format_version")
    if version is None or int(version) != FORMAT_VERSION:
        f.close()
        raise SessionError(
            path, f"format version {version} is not supported (this magloc reads {FORMAT_VERSION})"
        )
    return f


def _read(f: h5py.File, path: object, name: str) -> np.ndarray:
    if name not in f:
        raise SessionError(path, f"missing dataset '{name}'")
    return _read_dataset(f, path, name)


def _read_optional(f: h5py.File, path: object, name: str) -> np.ndarray | None:
    return _read_dataset(f, path, name) if name in f else None


def _read_dataset(f: h5py.File, path: object, name: str) -> np.ndarray:
    try:
        return np.asarray(f[name][()])
    except (OSError, KeyError) as exc:
        raise SessionError(path, f"dataset '{name}' is unreadable (truncated file?): {exc}") from None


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
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        _write_survey_header(
            f,
            survey.corridor,
            survey.cell_length_m,
            survey.unit,
            survey.device,
            survey.created,
            survey.metadata,
        )
        f.create_dataset("signature_nav", data=survey.signature_nav)
        f.create_dataset("std_nav", data=survey.std_nav)
        f.create_dataset("count", data=survey.count)
        _annotate_survey(f, survey.unit)
    os.replace(tmp, path)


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
    """Read a survey; raises :class:`SessionError` naming the file and what is wrong."""
    with _open_for_reading(path, "survey") as f:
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
            self._file = h5py.File(self.path, "r+")
        else:
            self._file = h5py.File(self.path, "w")
            _write_survey_header(self._file, corridor, cell_length_m, unit, device, "", metadata or {})
            self._file.create_dataset("signature_nav", data=np.full((n_cells, 3), np.nan))
            self._file.create_dataset("std_nav", data=np.full((n_cells, 3), np.nan))
            self._file.create_dataset("count", data=np.zeros(n_cells, dtype=np.int64))
            _annotate_survey(self._file, unit)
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
        if self._file.id.valid:
            self._file.close()

    def __enter__(self) -> SurveyWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------- walk


def save_walk(walk: Walk, path: str | os.PathLike[str]) -> None:
    """Write ``walk`` to ``path`` (replacing it), atomically through a temporary file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        _write_root(f, "walk")
        f.attrs["mag_unit"] = walk.mag_unit
        f.attrs["sample_rate_hz"] = float(walk.sample_rate_hz)
        f.attrs["device"] = walk.device
        f.attrs["start_time"] = walk.start_time
        _write_str_attrs(f.create_group("labels"), walk.labels)
        f.create_dataset("time_s", data=walk.time_s).attrs["unit"] = "s from the first sample"
        f.create_dataset("acc_body", data=walk.acc_body).attrs["unit"] = "m/s^2"
        f.create_dataset("mag_body", data=walk.mag_body).attrs["unit"] = walk.mag_unit
        if walk.gyr_body is not None:
            f.create_dataset("gyr_body", data=walk.gyr_body).attrs["unit"] = "rad/s"
        f.create_dataset("gaps", data=walk.gaps.reshape(-1, 2).astype(np.int64))
        if walk.truth is not None:
            _write_truth(f.create_group("truth"), walk.truth)
    os.replace(tmp, path)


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
            g.create_dataset(name, data=np.asarray(value, dtype=np.float64))
    present = [(name, key, dtype) for name, key, dtype in _TRUTH_EXTRA if getattr(truth, name) is not None]
    if present:
        extra = g.create_group("extra")
        for name, key, dtype in present:
            extra.create_dataset(key, data=np.asarray(getattr(truth, name), dtype=dtype))


def _read_truth(g: h5py.Group) -> WalkTruth:
    def opt(name: str) -> np.ndarray | None:
        return np.asarray(g[name][()], dtype=np.float64) if name in g else None

    stored = g["extra"] if "extra" in g else {}
    extra = {name: np.asarray(stored[key][()]) for name, key, _ in _TRUTH_EXTRA if key in stored}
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
    """Read a walk stored as HDF5; raises :class:`SessionError` naming the file and what is wrong."""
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
