"""``--format android-csv``: a folder of Android sensor CSV files (the KAIST layout)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from ..align import Stream
from ..errors import SessionError
from ..import_report import ImportReport
from ..import_tables import ANDROID_FILES
from ..model import Walk
from ..table_reading import is_number, named_columns, numeric_rows, read_table
from .assemble import build_walk


def _read_android_stream(path: Path, name: str, report: ImportReport) -> Stream:
    table = read_table(path, report, what=name)
    indices = named_columns(table, ["timeMillis", "timeNanos", "x", "y", "z"])
    values, _ = numeric_rows(table, indices, report)
    # timeNanos: SensorEvent.timestamp (ns, monotonic, regular); timeMillis: wall clock at delivery (ms).
    return Stream(name, values[:, 1] * 1e-9, values[:, 2:5], ref_s=values[:, 0] * 1e-3)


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
    streams: dict[str, Stream] = {}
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
        table = read_table(stamps, report, what="timestamp")
        marks = [float(table.header[0])] if is_number(table.header[0]) else []
        for row in table.rows:
            marks.extend(float(f) for f in row if is_number(f))
        if len(marks) >= 2:
            window = (marks[0] * 1e-3, marks[-1] * 1e-3)
        else:
            report.add("timestamp_file", 1, f"{stamps.name}: fewer than 2 times, not used to trim")
    return build_walk(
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


__all__ = ["import_walk_android"]
