"""Aligned streams and known positions → a :class:`Walk` with its labels and :class:`WalkTruth`."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..align import Stream, align_streams
from ..errors import SessionError
from ..import_report import ImportReport
from ..import_tables import check_magnitude, normalise_unit
from ..model import Walk, WalkTruth


def endpoint_truth(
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


def build_walk(
    *,
    source: Path,
    fmt: str,
    streams: dict[str, Stream],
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
    fixes: LandmarkFixes | None = None,
) -> tuple[Walk, ImportReport]:
    unit = normalise_unit(unit, source)
    if "accelerometer" not in streams:
        raise SessionError(source, "no accelerometer samples")
    if "magnetometer" not in streams:
        raise SessionError(source, "no magnetometer samples")
    base, values, rate, gaps = align_streams(
        streams, report, source=source, rate_hz=rate_hz, window_s=window_s
    )
    check_magnitude(source, values["magnetometer"], unit, "magnetometer")
    time_s = base - base[0]
    truth = endpoint_truth(time_s, start_at, end_at, source)
    if fixes is not None and fixes.time_s.size:
        truth = fix_truth(fixes, base, truth, report)
    start_time = ""
    if epoch_reference:
        start_time = _dt.datetime.fromtimestamp(float(base[0]), tz=_dt.UTC).isoformat(timespec="milliseconds")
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


@dataclass(frozen=True, eq=False)
class LandmarkFixes:
    """Landmark fixes read from a log, in file order (GetSensorData's POSI lines).

    Attributes
    ----------
    time_s : ndarray, shape (F,)
        When each fix was logged, s, on the streams' common reference clock.
    position_m : ndarray, shape (F,)
        Where along the corridor, m (NaN when not known).
    counter, floor, building : ndarray, shape (F,)
        The logger's landmark counter, floor and building ids.
    latitude_deg, longitude_deg : ndarray, shape (F,)
        The landmark's position, degrees.
    """

    time_s: np.ndarray
    position_m: np.ndarray
    counter: np.ndarray
    latitude_deg: np.ndarray
    longitude_deg: np.ndarray
    floor: np.ndarray
    building: np.ndarray


def fix_truth(
    fixes: LandmarkFixes, base: np.ndarray, endpoints: WalkTruth | None, report: ImportReport
) -> WalkTruth:
    """Landmark fixes (times on the common clock) as ``kind="fixes"``, with the endpoints if known.

    The endpoints become fixes too (``fix_is_endpoint``; NaN counter, latitude, ... ); all are sorted
    by time.
    """
    t = fixes.time_s - base[0]
    outside = int(np.count_nonzero((fixes.time_s < base[0]) | (fixes.time_s > base[-1])))
    if outside:
        report.add(
            "fix_outside_walk",
            outside,
            "landmark fixes outside the kept time span (kept, with times < 0 or > the duration)",
        )
    position = fixes.position_m
    is_endpoint = None
    if endpoints is not None and endpoints.time_s is not None and endpoints.position_m is not None:
        t = np.concatenate([[endpoints.time_s[0]], t, [endpoints.time_s[1]]])
        position = np.concatenate([[endpoints.position_m[0]], position, [endpoints.position_m[1]]])
        is_endpoint = np.concatenate([[True], np.zeros(t.size - 2, dtype=bool), [True]])
    with_ends = is_endpoint is not None
    order = np.argsort(t, kind="stable")

    def column(values: np.ndarray) -> np.ndarray:
        """A per-fix column in time order, NaN at the endpoints."""
        v = np.asarray(values, dtype=np.float64)
        return (np.concatenate([[np.nan], v, [np.nan]]) if with_ends else v)[order]

    return WalkTruth(
        time_s=t[order],
        position_m=position[order],
        kind="fixes",
        mounting="hand-held",
        fix_counter=column(fixes.counter),
        fix_latitude_deg=column(fixes.latitude_deg),
        fix_longitude_deg=column(fixes.longitude_deg),
        fix_floor=column(fixes.floor),
        fix_building=column(fixes.building),
        fix_is_endpoint=is_endpoint[order] if is_endpoint is not None else None,
    )


__all__ = ["LandmarkFixes", "build_walk", "endpoint_truth", "fix_truth"]
