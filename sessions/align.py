"""Stream alignment: sensor streams with their own clocks → one time base (rules in ``docs/import.md``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from .errors import SessionError
from .import_report import ImportReport, list_some
from .import_tables import EPS

GAP_FACTOR = 3.0  # an interval longer than GAP_FACTOR x the median interval is a gap
IRREGULAR_TOLERANCE = 0.25  # an interval off the median by more than this fraction is irregular
MIXED_RATE_TOLERANCE = 0.05  # streams whose median rates differ by more than this fraction are "mixed"
CLOCK_OFFSET_REPORT_S = 0.05  # per-stream clock anchors further apart than this are reported
RATE_RANGE_HZ = (1.0, 20_000.0)  # sensor rates outside this are a wrong time unit, not a phone or an MTi


@dataclass(frozen=True)
class Stream:
    """One sensor's samples as read.

    ``time_s`` is the sensor event time (s, on the stream's own clock); ``ref_s`` (optional) the time of
    the same rows on a shared reference clock (wall clock or app clock), used to put the streams on one
    time base.
    """

    name: str
    time_s: np.ndarray
    values: np.ndarray
    ref_s: np.ndarray | None = None


def clean_stream(stream: Stream, source: Path, report: ImportReport) -> Stream:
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
            f"{list_some(first, 'at file times')} s",
        )
        t, v = unique, merged
    if t.size < 2:
        raise SessionError(source, f"the {stream.name} has {t.size} distinct sample time(s); 2 are needed")
    return Stream(stream.name, t, v, ref)


@dataclass(frozen=True)
class Gap:
    stream: str
    before_s: float
    after_s: float
    missing: int


def intervals(stream: Stream, t0_s: float, report: ImportReport) -> tuple[float, list[Gap]]:
    """Median interval (s) of a cleaned stream; gaps and irregular intervals reported (times from t0_s)."""
    dt = np.diff(stream.time_s)
    median = float(np.median(dt))
    gaps: list[Gap] = []
    for i in np.flatnonzero(dt > GAP_FACTOR * median):
        missing = max(int(round(dt[i] / median)) - 1, 1)
        gaps.append(Gap(stream.name, float(stream.time_s[i]), float(stream.time_s[i + 1]), missing))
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


def align_streams(
    streams: dict[str, Stream],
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
    cleaned = {name: clean_stream(s, source, report) for name, s in streams.items()}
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
    acc_kept = (acc_t >= start - EPS) & (acc_t <= end + EPS)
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
        base = start + np.arange(int(np.floor((end - start) * rate + EPS)) + 1) / rate
    if base.size < 2:
        raise SessionError(source, f"only {base.size} sample(s) in the common time span")
    t0 = float(base[0])
    gaps: list[Gap] = []
    for name, s in cleaned.items():
        gaps.extend(intervals(Stream(name, timed[name], s.values), t0, report)[1])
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
        early = int(np.count_nonzero(t < start - EPS))
        late = int(np.count_nonzero(t > end + EPS))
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
        index = int(np.searchsorted(base, g.after_s - EPS))
        rows[index] = rows.get(index, 0) + g.missing
    gap_rows = np.array(sorted(rows.items()), dtype=np.int64).reshape(-1, 2)
    return base, out, rate, gap_rows


__all__ = [
    "CLOCK_OFFSET_REPORT_S",
    "GAP_FACTOR",
    "IRREGULAR_TOLERANCE",
    "MIXED_RATE_TOLERANCE",
    "RATE_RANGE_HZ",
    "Gap",
    "Stream",
    "align_streams",
    "clean_stream",
    "intervals",
]
