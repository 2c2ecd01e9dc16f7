"""``--format getsensordata``: one ``;``-separated log of the GetSensorData Android app."""

from __future__ import annotations

import gzip
import os
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ..align import Stream
from ..errors import SessionError
from ..import_report import ImportReport, list_some
from ..import_tables import GSD_STREAMS
from ..landmarks import route_from_fixes
from ..model import Walk
from .assemble import LandmarkFixes, build_walk

GZIP_MAGIC = b"\x1f\x8b"


def import_walk_getsensordata(
    path: str | os.PathLike[str],
    *,
    unit: str = "uT",
    start_at: float | None = None,
    end_at: float | None = None,
    label: str | None = None,
    rate_hz: float | Literal["auto"] | None = None,
    fix_positions_m: Sequence[float] | Literal["route"] | None = None,
) -> tuple[Walk, ImportReport]:
    """Read a "GetSensorData" Android logger file.

    Parameters
    ----------
    path : path-like
        ``;``-separated lines ``ACCE;AppTimestamp(s);SensorTimestamp(s);X;Y;Z;Accuracy`` (also ``GYRO``,
        ``MAGN`` in µT) and ``POSI;Timestamp(s);Counter;Latitude;Longitude;floor_ID;Building_ID``;
        ``%`` starts a comment; other record types are counted and ignored.  A gzip-compressed log
        (``.txt.gz``) is read as it is.
    unit : str
        The magnetometer's unit (the format says µT).
    start_at, end_at, label, rate_hz
        As for :func:`import_walk_android`.
    fix_positions_m : sequence of float, "route" or None
        Positions along the corridor (metres) of the POSI fixes, in file order; ``"route"``: along the
        route through the fixes' landmarks (:func:`sessions.landmarks.route_from_fixes`: the polyline
        through the landmarks in the order first reached, from their latitude and longitude); default NaN.

    Returns
    -------
    walk : Walk
        With ``truth.kind == "fixes"`` when the file has POSI lines (the endpoints, if given, added as
        fixes with ``truth.fix_is_endpoint`` true).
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
        data = source.read_bytes()
        if data[:2] == GZIP_MAGIC:  # a .txt.gz log, read as it is
            data = gzip.decompress(data)
    except OSError as exc:
        raise SessionError(source, f"unreadable: {exc.strerror}") from None
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise SessionError(source, f"a damaged gzip file ({exc})") from None
    text = data.decode("utf-8", errors="replace")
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
        report.add("blank_line", len(blank), f"{source.name}: blank {list_some(blank)} skipped")
    if comments:
        report.add("comment_lines", comments, f"{source.name}: '%' comment lines skipped")
    for tag, bad_lines in bad.items():
        report.add(
            "bad_row",
            len(bad_lines),
            f"{source.name}: {tag} lines with missing or non-numeric fields skipped, {list_some(bad_lines)}",
        )
    if ignored:
        report.add(
            "ignored_lines",
            sum(ignored.values()),
            "records not used: " + ", ".join(f"{tag} {n}" for tag, n in sorted(ignored.items())),
        )
    streams: dict[str, Stream] = {}
    for tag, name in GSD_STREAMS.items():
        if rows[tag]:
            a = np.asarray(rows[tag])
            streams[name] = Stream(name, a[:, 1], a[:, 2:5], ref_s=a[:, 0])
    if "accelerometer" not in streams:
        raise SessionError(source, "no valid ACCE (accelerometer) lines")
    if "magnetometer" not in streams:
        raise SessionError(source, "no valid MAGN (magnetometer) lines")
    fix_arrays: LandmarkFixes | None = None
    if fixes:
        f = np.asarray(fixes)
        if isinstance(fix_positions_m, str):
            if fix_positions_m != "route":
                raise SessionError(
                    source, f"--fix-positions takes numbers or 'route', got {fix_positions_m!r}"
                )
            route = route_from_fixes(f[:, 2], f[:, 3])
            position = route.fix_position_m
            report.add(
                "fix_positions_from_route",
                int(f.shape[0]),
                f"POSI fixes placed along the route through their {len(route.landmark_position_m)} landmarks "
                f"({route.length_m:.1f} m)",
            )
        elif fix_positions_m is not None:
            if len(fix_positions_m) != f.shape[0]:
                raise SessionError(
                    source,
                    f"--fix-positions gives {len(fix_positions_m)} positions for {f.shape[0]} POSI fixes",
                )
            position = np.asarray(fix_positions_m, dtype=np.float64)
        else:
            position = np.full(f.shape[0], np.nan)
        fix_arrays = LandmarkFixes(
            time_s=f[:, 0],
            position_m=position,
            counter=f[:, 1],
            latitude_deg=f[:, 2],
            longitude_deg=f[:, 3],
            floor=f[:, 4],
            building=f[:, 5],
        )
    elif fix_positions_m is not None:
        raise SessionError(source, "--fix-positions given but the file has no POSI lines")
    return build_walk(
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


__all__ = ["import_walk_getsensordata"]
