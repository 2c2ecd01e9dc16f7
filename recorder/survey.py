"""Survey mode: average the magnetometer cell by cell into a resumable survey file (``magloc survey``).

Public face::

    SurveyThresholds(...)                       # when a cell is suspicious (frozen)
    CellResult                                  # mean, std, count and the motion figures of one cell
    collect_cell(driver, cell, n_samples) -> CellResult
    check_cell(result, previous_std, thresholds) -> list[str]   # warnings
    run_survey(driver, writer, *, n_samples, input, output, err, interactive) -> int

Every finished cell goes to disk at once through ``sessions.SurveyWriter`` (flush + fsync per cell);
re-running with the same file resumes at the first missing cell.  The survey's axes are the navigation
frame (the bar is aligned with the corridor).
"""

from __future__ import annotations

import logging
import os
import select
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from sessions import SurveyWriter

from .driver import MtiDriver
from .errors import DeviceTimeout, RecorderError

log = logging.getLogger(__name__)


class SurveyInputError(RecorderError):
    """A line of operator input that is not a command."""


class SurveyIncomplete(RecorderError):
    """A survey run ended with cells missing (and ``--allow-gaps`` was not given)."""


class ShortCell(DeviceTimeout):
    """Some samples came, but not enough before the cell's deadline (drops, a slow link): measure again."""


@dataclass(frozen=True)
class SurveyThresholds:
    """When a cell is flagged.

    Attributes
    ----------
    acc_std_max : float
        Largest per-axis accelerometer standard deviation of a bar at rest, m/s².
    gyr_std_max : float
        Largest per-axis gyroscope standard deviation of a bar at rest, rad/s.
    mag_std_max : float
        Largest per-axis magnetometer standard deviation, a.u.
    mag_std_ratio : float
        Flag a cell whose largest mag std exceeds this multiple of the median of the cells so far.
    min_cells_for_ratio : int
        Cells needed before the ratio test applies.
    sample_timeout_s : float
        Shortest wait for the samples of one cell; the wait is at least twice the time the samples take
        at the magnetometer's rate, plus 2 s. A cell short of samples then is not stored (measure it
        again); no sample at all is a device problem and ends the survey.
    """

    acc_std_max: float = 0.25
    gyr_std_max: float = 0.05
    mag_std_max: float = 0.03
    mag_std_ratio: float = 4.0
    min_cells_for_ratio: int = 3
    sample_timeout_s: float = 10.0


@dataclass(frozen=True, eq=False)
class CellResult:
    """The samples of one cell, averaged.

    Attributes
    ----------
    cell : int
        1-based cell number.
    mean_nav, std_nav : ndarray, shape (3,)
        Mean and per-axis standard deviation of the magnetometer, navigation frame, a.u.
    count : int
        Magnetometer samples averaged.
    acc_std, gyr_std : ndarray, shape (3,)
        Per-axis standard deviation of the accelerometer (m/s²) and gyroscope (rad/s) meanwhile.
    """

    cell: int
    mean_nav: np.ndarray
    std_nav: np.ndarray
    count: int
    acc_std: np.ndarray
    gyr_std: np.ndarray

    def line(self, n_cells: int, status: str) -> str:
        """The one-line report printed on stdout."""
        m, s = self.mean_nav, self.std_nav
        return (
            f"cell {self.cell}/{n_cells} mean {m[0]:.6f} {m[1]:.6f} {m[2]:.6f} "
            f"std {s[0]:.6f} {s[1]:.6f} {s[2]:.6f} n {self.count} {status}"
        )


def collect_cell(
    driver: MtiDriver,
    cell: int,
    n_samples: int,
    *,
    timeout_s: float = 10.0,
    progress: Callable[[int, int], None] | None = None,
) -> CellResult:
    """Average ``n_samples`` magnetometer samples arriving after this call (older input is dropped)."""
    driver.discard_input()
    mags: list[np.ndarray] = []
    accs: list[np.ndarray] = []
    gyrs: list[np.ndarray] = []
    have = 0
    deadline = time.monotonic() + timeout_s
    for batch in driver.read_batches(batch_s=0.05):
        if batch.n:
            ok = np.all(np.isfinite(batch.mag), axis=1)
            mags.append(batch.mag[ok])
            accs.append(batch.acc[np.all(np.isfinite(batch.acc), axis=1)])
            gyrs.append(batch.gyr[np.all(np.isfinite(batch.gyr), axis=1)])
            have += int(ok.sum())
            if progress is not None:
                progress(min(have, n_samples), n_samples)
        if have >= n_samples:
            break
        if time.monotonic() > deadline:
            error = DeviceTimeout if have == 0 else ShortCell
            raise error(
                f"{driver.port}: only {have} of {n_samples} magnetometer samples for cell {cell} "
                f"within {timeout_s:g} s"
            )
    mag = np.vstack(mags)[:n_samples]
    acc = np.vstack(accs) if accs else np.zeros((0, 3))
    gyr = np.vstack(gyrs) if gyrs else np.zeros((0, 3))
    return CellResult(
        cell=cell,
        mean_nav=mag.mean(axis=0),
        std_nav=mag.std(axis=0, ddof=1) if mag.shape[0] > 1 else np.zeros(3),
        count=int(mag.shape[0]),
        acc_std=acc.std(axis=0) if acc.shape[0] > 1 else np.zeros(3),
        gyr_std=gyr.std(axis=0) if gyr.shape[0] > 1 else np.zeros(3),
    )


def check_cell(result: CellResult, previous_std: list[float], thresholds: SurveyThresholds) -> list[str]:
    """Warnings for a cell: the sensor moved, or the magnetometer spread is abnormal."""
    warnings = []
    acc, gyr, mag = float(result.acc_std.max()), float(result.gyr_std.max()), float(result.std_nav.max())
    if acc > thresholds.acc_std_max or gyr > thresholds.gyr_std_max:
        warnings.append(
            f"sensor moved (acc std {acc:.3f} m/s^2, limit {thresholds.acc_std_max}; "
            f"gyro std {gyr:.4f} rad/s, limit {thresholds.gyr_std_max})"
        )
    if mag > thresholds.mag_std_max:
        warnings.append(f"magnetometer spread {mag:.4f} a.u. above {thresholds.mag_std_max} a.u.")
    elif len(previous_std) >= thresholds.min_cells_for_ratio:
        median = float(np.median(previous_std))
        if median > 0 and mag > thresholds.mag_std_ratio * median:
            warnings.append(
                f"magnetometer spread {mag:.4f} a.u. is {mag / median:.1f} x the median "
                f"{median:.4f} a.u. of the cells so far"
            )
    return warnings


class _Console:
    """Operator input that keeps the port drained while waiting (so no stale samples pile up).

    Lines are read from the file descriptor directly (a ``TextIOWrapper`` would hide buffered lines
    from ``select``); streams without one (``io.StringIO`` in tests) are read as they are.
    """

    def __init__(self, driver: MtiDriver, stream: TextIO) -> None:
        self.driver = driver
        self.stream = stream
        try:
            self._fd = stream.fileno()
        except (AttributeError, OSError, ValueError):
            self._fd = -1
        self._buf = b""
        self._eof = False

    def readline(self) -> str | None:
        """A line without its newline; None at end of input."""
        if self._fd < 0:
            text = self.stream.readline()
            return None if text == "" else text.rstrip("\r\n")
        while b"\n" not in self._buf and not self._eof:
            ready, _, _ = select.select([self._fd], [], [], 0.05)
            if not ready:
                self.driver.discard_input()
                continue
            chunk = os.read(self._fd, 4096)
            if chunk:
                self._buf += chunk
            else:
                self._eof = True
        line: bytes
        if b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
        elif self._buf:
            line, self._buf = self._buf, b""
        else:
            return None
        return line.decode("utf-8", "replace").rstrip("\r")


def _parse_command(text: str, n_cells: int) -> tuple[str, int]:
    word = text.strip().lower()
    if word == "":
        return "next", 0
    if word in ("q", "quit"):
        return "quit", 0
    if word in ("s", "skip"):
        return "skip", 0
    if word in ("r", "redo"):
        return "redo", 0
    if word in ("k", "keep"):
        raise SurveyInputError("k (keep) only answers the question after a warned cell")
    try:
        cell = int(word)
    except ValueError:
        raise SurveyInputError(f"{text!r} is not a command (Enter, a cell number, r, s or q)") from None
    if not 1 <= cell <= n_cells:
        raise SurveyInputError(f"cell {cell} is outside 1..{n_cells}")
    return "cell", cell


def _next_missing(missing: list[int], after: int) -> int | None:
    later = [c for c in missing if c > after]
    if later:
        return later[0]
    return missing[0] if missing else None


def run_survey(
    driver: MtiDriver,
    writer: SurveyWriter,
    *,
    n_samples: int,
    input: TextIO,
    output: TextIO,
    err: TextIO,
    interactive: bool,
    thresholds: SurveyThresholds | None = None,
    accept_warnings: bool = False,
    cell_length_m: float = 0.0,
    mag_rate_hz: float = 100.0,
) -> int:
    """Survey the missing cells of ``writer`` with the measuring ``driver``; returns the cells recorded.

    Interactive (a terminal): prompts on ``err``; Enter records the proposed cell, a number jumps to a
    cell, ``s`` skips it, ``r`` redoes the last one, ``q`` quits; a warned cell asks redo/keep/skip; when
    every cell is recorded, a number measures that cell again and Enter finishes.

    Scripted: every input line gets exactly one line on ``output`` (a measured cell, ``rejected``,
    ``short``, ``skipped`` or ``refused``), except ``q`` and end of input, which stop.  Empty = the
    proposed cell, a number = that cell, ``r`` = the last cell again, ``s`` = skip.  A cell that is
    rejected (warnings, unless ``accept_warnings``) or short of samples is *pending*: it is not stored,
    and the next measurement must be that cell at its own place — ``r`` or its number; ``s`` skips it;
    anything else (Enter included: the script may have moved the bar on) is refused.  So no cell is ever
    stored at another cell's place.  A survey already complete reads lines too (a number redoes a cell).
    The summary line is printed on ``err`` however the run ends (Ctrl-C included).
    """
    thresholds = thresholds or SurveyThresholds()
    timeout_s = max(thresholds.sample_timeout_s, 2.0 * n_samples / max(mag_rate_hz, 1e-9) + 2.0)
    console = _Console(driver, input)
    n_cells = writer.n_cells
    previous_std: list[float] = []
    recorded = 0
    last: int | None = None
    pending: int | None = None  # a rejected or short cell, to be measured again at its own place
    target = _next_missing(writer.missing, 0)
    started_complete = target is None
    if started_complete:
        print(
            f"survey complete: all {n_cells} cells are recorded; a cell number measures that cell again",
            file=err,
        )

    bar_open = False  # a progress bar is drawn without its newline yet

    def progress(have: int, want: int) -> None:
        nonlocal bar_open
        if interactive or err.isatty():
            width = 30
            done = int(width * have / want)
            err.write(f"\r  [{'#' * done}{'.' * (width - done)}] {have}/{want}")
            bar_open = have < want
            if not bar_open:
                err.write("\n")
            err.flush()

    def end_bar() -> None:
        """Finish a progress bar cut short (a short cell, Ctrl-C), so the next text has its own line."""
        nonlocal bar_open
        if bar_open:
            err.write("\n")
            bar_open = False

    def reply(text: str) -> None:
        """The one line that answers an input line: on stdout when scripted, on stderr at a terminal."""
        if interactive:
            print(f"magloc survey: {text}", file=err, flush=True)
        else:
            print(text, file=output, flush=True)

    def skip(cell: int) -> int | None:
        """Leave ``cell`` unmeasured (said on stdout when scripted); the next cell to propose."""
        if not interactive:
            reply(f"cell {cell}/{n_cells} skipped")
        return _next_missing([c for c in writer.missing if c != cell], cell)

    def again(cell: int) -> str:
        return f"measure cell {cell} again: r or {cell} with the bar at cell {cell}, s skips it"

    try:
        while target is not None or interactive or started_complete:
            if interactive:
                if pending is not None:
                    err.write(
                        f"cell {pending}/{n_cells} AGAIN: place the bar at cell {pending}, press Enter "
                        "(s = skip it, q = quit): "
                    )
                elif target is None:
                    err.write(
                        f"all {n_cells} cells are recorded: NUMBER = measure a cell again, Enter = finish: "
                    )
                else:
                    where = f" (centre at {(target - 0.5) * cell_length_m:.3f} m)" if cell_length_m else ""
                    err.write(
                        f"cell {target}/{n_cells}{where}: place the bar, press Enter "
                        "(NUMBER = go to cell, s = skip, r = redo last, q = quit): "
                    )
                err.flush()
            line = console.readline()
            if line is None:
                break
            try:
                command, cell = _parse_command(line, n_cells)
            except SurveyInputError as exc:
                reply(f"refused: {exc}")
                continue
            if command == "quit":
                break
            if pending is not None:
                # Only the pending cell itself (r, its number; Enter at a terminal, whose prompt names it)
                # or skipping it moves on.
                if command == "skip":
                    target, pending = skip(pending), None
                    continue
                named = command == "redo" or (command == "cell" and cell == pending)
                if not (named or (interactive and command == "next")):
                    reply(f"refused: cell {pending}/{n_cells} was not stored; {again(pending)}")
                    continue
                target = pending
            elif target is None and command != "cell":
                break
            elif command == "skip" and target is not None:
                target = skip(target)
                continue
            elif command == "redo":
                if last is None:
                    reply("refused: nothing recorded yet to redo")
                    continue
                target = last
                if interactive:
                    continue
            elif command == "cell":
                target = cell
                if interactive:
                    continue
            assert target is not None
            try:
                result = collect_cell(driver, target, n_samples, timeout_s=timeout_s, progress=progress)
            except ShortCell as exc:
                end_bar()
                pending = target
                reply(f"cell {target}/{n_cells} short: {exc}; not stored; {again(target)}")
                continue
            warnings = check_cell(result, previous_std, thresholds)
            for w in warnings:
                print(f"magloc survey: warning: cell {target}: {w}", file=err)
            keep = not warnings or accept_warnings
            if warnings and interactive and not accept_warnings:
                err.write(f"{result.line(n_cells, 'WARNED')}\nredo (r, default), keep (k) or skip (s)? ")
                err.flush()
                answer = (console.readline() or "r").strip().lower()
                if answer in ("k", "keep"):
                    keep = True
                elif answer in ("s", "skip"):
                    target, pending = skip(target), None
                    continue
                else:
                    pending = target
                    continue
            if not keep:
                pending = target
                reply(result.line(n_cells, f"rejected: {'; '.join(warnings)}; not stored; {again(target)}"))
                continue
            pending = None
            replaced = target not in writer.missing
            writer.write_cell(target, result.mean_nav, result.std_nav, result.count)
            previous_std.append(float(result.std_nav.max()))
            recorded += 1
            last = target
            status = "ok" if not warnings else "kept with warnings"
            print(result.line(n_cells, status + (" (replaced)" if replaced else "")), file=output, flush=True)
            target = _next_missing(writer.missing, target)
    finally:
        end_bar()
        missing = writer.missing
        print(
            f"survey: {recorded} cell(s) recorded this run, {n_cells - len(missing)}/{n_cells} done"
            + (f", missing: {ranges(missing)}" if missing else ""),
            file=err,
        )
    return recorded


def ranges(cells: list[int]) -> str:
    """``[1, 2, 3, 7, 9, 10]`` -> ``"1-3,7,9-10"``."""
    runs: list[list[int]] = []
    for c in cells:
        if runs and c == runs[-1][1] + 1:
            runs[-1][1] = c
        else:
            runs.append([c, c])
    return ",".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs)
