"""``--format csv``: one CSV file per sensor, each with its own time column, all on one clock."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ..align import Stream
from ..errors import SessionError
from ..import_report import ImportReport
from ..import_tables import TIME_UNITS, VECTOR_COLUMNS, is_time_column, time_unit_from_name
from ..model import Walk
from ..table_reading import find_columns, named_columns, numeric_rows, read_table
from .assemble import build_walk


def _read_csv_stream(
    path: Path,
    name: str,
    report: ImportReport,
    *,
    time_column: str | None,
    time_unit: str | None,
    columns: Sequence[str] | None,
) -> tuple[Stream, bool]:
    table = read_table(path, report, what=name)
    if time_column is not None:
        t_index = named_columns(table, [time_column])[0]
    else:
        hits = [i for i, h in enumerate(table.header) if is_time_column(h)]
        found = ", ".join(repr(h.strip()) for h in table.header)
        if len(hits) != 1:
            problem = "no time column" if not hits else "several time columns"
            raise SessionError(path, f"{problem} (columns found: {found}); name it with --time-column")
        t_index = hits[0]
    if columns is not None:
        if len(columns) != 3:
            raise SessionError(path, f"--columns needs 3 names X,Y,Z, got {len(columns)}")
        v_index = named_columns(table, columns)
    else:
        v_index, _ = find_columns(table, VECTOR_COLUMNS, ["x", "y", "z"])
    named = time_unit_from_name(table.header[t_index])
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
    values, _ = numeric_rows(table, [t_index, *v_index], report)
    t = values[:, 0] * TIME_UNITS[unit]
    epoch = bool(np.median(t) > 1e9)  # seconds since 1970 after 2001-09
    return Stream(name, t, values[:, 1:4]), epoch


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
    streams: dict[str, Stream] = {}
    epoch = True
    for name, file_path in files.items():
        stream, is_epoch = _read_csv_stream(
            file_path, name, report, time_column=time_column, time_unit=time_unit, columns=columns
        )
        streams[name] = stream
        epoch = epoch and is_epoch
    return build_walk(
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


__all__ = ["import_walk_csv"]
