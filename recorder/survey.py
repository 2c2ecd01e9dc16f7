"""Survey mode: average the magnetometer cell by cell into a resumable survey file (``magloc survey``).

Public face::

    SurveyThresholds(...)                       # when a cell is suspicious (frozen)
    CellResult                                  # mean, std, count and the motion figures of one cell
    collect_cell(driver, cell, n_samples) -> CellResult
    check_cell(result, previous_std, thresholds) -> list[str]   # warnings
    run_survey(driver, writer, *, n_samples, input, output, err, interactive) -> int
    run_floor_survey(driver, floor_writer, *, ...) -> int      # corridor by corridor (a floor)

Every finished cell goes to disk at once through ``sessions.SurveyWriter`` (flush + fsync per cell);
re-running with the same file resumes at the first missing cell.  The survey's axes are the navigation
frame (the bar is aligned with the corridor).  A floor (``sessions.floor_writer.FloorSurveyWriter``) is
surveyed the same way corridor by corridor, each cell rotated into the floor frame as it is stored.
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
from sessions.floor import rotation_z
from sessions.floor_writer import FloorSurveyWriter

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


Place = tuple[int, int]
"""Where the bar stands: (0-based corridor index, 1-based cell); ordered corridor by corridor."""


class _Cells:
    """The cells to survey and where they go: one corridor (a ``SurveyWriter``) or a floor."""

    floor = False

    def __init__(self, writer: SurveyWriter, cell_length_m: float) -> None:
        self.writer = writer
        self.cell_length_m = cell_length_m
        self.names = [""]

    def n_cells(self, corridor: int) -> int:
        return self.writer.n_cells

    def missing(self, corridor: int) -> list[int]:
        return self.writer.missing

    def write(self, place: Place, result: CellResult) -> None:
        self.writer.write_cell(place[1], result.mean_nav, result.std_nav, result.count)

    # -- words

    def label(self, place: Place) -> str:
        return f"cell {place[1]}/{self.n_cells(place[0])}"

    def named(self, place: Place) -> str:
        """How the operator names the place (what ``r``'s alternative is)."""
        return str(place[1])

    def again(self, place: Place) -> str:
        c = place[1]
        return f"measure cell {c} again: r or {c} with the bar at cell {c}, s skips it"

    def warn_label(self, place: Place) -> str:
        return f"cell {place[1]}"

    def parse(self, text: str, current: int) -> tuple[str, Place]:
        command, cell = _parse_command(text, self.writer.n_cells)
        return command, (0, cell)

    def prompt(self, place: Place) -> str:
        c, g = place[1], self.cell_length_m
        where = f" (centre at {(c - 0.5) * g:.3f} m)" if g else ""
        return (
            f"cell {c}/{self.n_cells(0)}{where}: place the bar, press Enter "
            "(NUMBER = go to cell, s = skip, r = redo last, q = quit): "
        )

    def prompt_again(self, place: Place) -> str:
        c = place[1]
        return (
            f"cell {c}/{self.n_cells(0)} AGAIN: place the bar at cell {c}, press Enter "
            "(s = skip it, q = quit): "
        )

    def prompt_complete(self) -> str:
        return f"all {self.n_cells(0)} cells are recorded: NUMBER = measure a cell again, Enter = finish: "

    def said_complete(self) -> str:
        return (
            f"survey complete: all {self.n_cells(0)} cells are recorded; a cell number measures that "
            "cell again"
        )

    def missing_text(self) -> str:
        return ranges(self.missing(0))


class _FloorCells(_Cells):
    """The cells of a floor, corridor by corridor (``FloorSurveyWriter``).  The bar's frame at a cell is
    the corridor frame there (x along the line); cells are stored in the floor frame, rotated about z by
    the line's heading at the cell centre, as ``Floor.from_corridor_surveys`` does."""

    floor = True

    def __init__(self, writer: FloorSurveyWriter) -> None:  # noqa: D107 - see the class
        self.fwriter = writer
        self.cell_length_m = writer.cell_length_m
        self.names = writer.names

    def n_cells(self, corridor: int) -> int:
        return self.fwriter.n_cells(corridor)

    def missing(self, corridor: int) -> list[int]:
        return self.fwriter.missing(corridor)

    def centre_s(self, place: Place) -> float:
        return (place[1] - 0.5) * self.cell_length_m

    def write(self, place: Place, result: CellResult) -> None:
        corridor = self.fwriter.corridors[place[0]]
        r = rotation_z(corridor.heading_at(self.centre_s(place)))  # corridor frame -> floor frame
        self.fwriter.write_cell(
            place[0], place[1], r @ result.mean_nav, np.abs(r @ result.std_nav), result.count
        )

    def label(self, place: Place) -> str:
        return f"corridor {self.names[place[0]]} cell {place[1]}/{self.n_cells(place[0])}"

    def named(self, place: Place) -> str:
        return f"{self.names[place[0]]} {place[1]}"

    def again(self, place: Place) -> str:
        return (
            f"measure {self.warn_label(place)} again: r or {self.named(place)} with the bar there, s skips it"
        )

    def warn_label(self, place: Place) -> str:
        return f"corridor {self.names[place[0]]} cell {place[1]}"

    def parse(self, text: str, current: int) -> tuple[str, Place]:
        words = text.split()
        if len(words) >= 2:
            name = " ".join(words[:-1])
            try:
                cell = int(words[-1])
            except ValueError:
                cell = None
            if cell is not None:
                index = self._index(name)
                if index is None:
                    raise SurveyInputError(f"no corridor {name!r} on this floor ({', '.join(self.names)})")
                return "cell", (index, self._check(index, cell))
        try:
            command, cell = _parse_command(text, self.n_cells(current), floor=True)
        except SurveyInputError as exc:
            if str(exc).startswith("cell "):
                raise SurveyInputError(f"{exc} of corridor {self.names[current]}") from None
            raise
        return command, (current, cell)

    def _index(self, name: str) -> int | None:
        if name in self.names:
            return self.names.index(name)
        folded = [n.casefold() for n in self.names]
        return folded.index(name.casefold()) if folded.count(name.casefold()) == 1 else None

    def _check(self, index: int, cell: int) -> int:
        n = self.n_cells(index)
        if not 1 <= cell <= n:
            raise SurveyInputError(f"cell {cell} is outside 1..{n} of corridor {self.names[index]}")
        return cell

    def prompt(self, place: Place) -> str:
        name, s = self.names[place[0]], self.centre_s(place)
        x, y = self.fwriter.corridors[place[0]].xy_at(s)
        return (
            f"corridor {name}, cell {place[1]} of {self.n_cells(place[0])} (centre {s:.3f} m along {name}, "
            f"at x {x:.2f} y {y:.2f} m): place the bar along the corridor and press Enter "
            f"(NUMBER = cell of {name}, CORRIDOR NUMBER = a cell of another, s = skip, r = redo last, "
            "q = quit): "
        )

    def prompt_again(self, place: Place) -> str:
        return (
            f"corridor {self.names[place[0]]}, cell {place[1]} of {self.n_cells(place[0])} AGAIN: place the "
            "bar there and press Enter (s = skip it, q = quit): "
        )

    def _total(self) -> int:
        return sum(self.n_cells(i) for i in range(len(self.names)))

    def prompt_complete(self) -> str:
        return (
            f"all {self._total()} cells of the {len(self.names)} corridors are recorded: "
            "CORRIDOR NUMBER = measure a cell again, Enter = finish: "
        )

    def said_complete(self) -> str:
        return (
            f"floor survey complete: all {self._total()} cells of the {len(self.names)} corridors are "
            "recorded; CORRIDOR NUMBER measures that cell again"
        )

    def missing_text(self) -> str:
        return floor_ranges(self.names, [self.missing(i) for i in range(len(self.names))])

    def corridor_intro(self, corridor: int) -> str:
        c = self.fwriter.corridors[corridor]
        (x0, y0), (x1, y1) = c.polyline_xy[0], c.polyline_xy[-1]
        return (
            f"survey: corridor {c.name}: {self.n_cells(corridor)} cells of {self.cell_length_m:g} m from "
            f"({x0:.2f}, {y0:.2f}) to ({x1:.2f}, {y1:.2f}) m, {len(self.missing(corridor))} missing"
        )


def _parse_command(text: str, n_cells: int, *, floor: bool = False) -> tuple[str, int]:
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
        what = (
            "Enter, a cell number, CORRIDOR NUMBER, r, s or q" if floor else "Enter, a cell number, r, s or q"
        )
        raise SurveyInputError(f"{text!r} is not a command ({what})") from None
    if not 1 <= cell <= n_cells:
        raise SurveyInputError(f"cell {cell} is outside 1..{n_cells}")
    return "cell", cell


def _next_missing(missing: list[Place], after: Place) -> Place | None:
    later = [p for p in missing if p > after]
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
    return _run(
        driver,
        _Cells(writer, cell_length_m),
        n_samples=n_samples,
        input=input,
        output=output,
        err=err,
        interactive=interactive,
        thresholds=thresholds,
        accept_warnings=accept_warnings,
        mag_rate_hz=mag_rate_hz,
    )


def run_floor_survey(
    driver: MtiDriver,
    writer: FloorSurveyWriter,
    *,
    n_samples: int,
    input: TextIO,
    output: TextIO,
    err: TextIO,
    interactive: bool,
    thresholds: SurveyThresholds | None = None,
    accept_warnings: bool = False,
    mag_rate_hz: float = 100.0,
) -> int:
    """:func:`run_survey` over a floor, corridor by corridor; returns the cells recorded.

    The cells are proposed in order, corridor after corridor (a resumed survey starts at the first missing
    cell of the first unfinished corridor); ``NAME NUMBER`` (``B 12``) names a cell of any corridor, a bare
    number a cell of the corridor at hand.  Prompts and answer lines name the corridor (``corridor B cell
    12/40 mean … ok``); the pending/rejected rules and the one-answer-per-line rule are the single
    corridor's.  The bar's readings (x along the corridor) are stored in the floor frame.
    """
    return _run(
        driver,
        _FloorCells(writer),
        n_samples=n_samples,
        input=input,
        output=output,
        err=err,
        interactive=interactive,
        thresholds=thresholds,
        accept_warnings=accept_warnings,
        mag_rate_hz=mag_rate_hz,
    )


def _run(
    driver: MtiDriver,
    cells: _Cells,
    *,
    n_samples: int,
    input: TextIO,
    output: TextIO,
    err: TextIO,
    interactive: bool,
    thresholds: SurveyThresholds | None,
    accept_warnings: bool,
    mag_rate_hz: float,
) -> int:
    thresholds = thresholds or SurveyThresholds()
    timeout_s = max(thresholds.sample_timeout_s, 2.0 * n_samples / max(mag_rate_hz, 1e-9) + 2.0)
    console = _Console(driver, input)
    corridors = range(len(cells.names))
    total = sum(cells.n_cells(i) for i in corridors)

    def all_missing() -> list[Place]:
        return [(i, c) for i in corridors for c in cells.missing(i)]

    previous_std: list[float] = []
    recorded = 0
    last: Place | None = None
    pending: Place | None = None  # a rejected or short cell, to be measured again at its own place
    target = _next_missing(all_missing(), (0, 0))
    started_complete = target is None
    if started_complete:
        print(cells.said_complete(), file=err)
    introduced: int | None = None  # the corridor last introduced on err (a floor)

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

    def skip(place: Place) -> Place | None:
        """Leave ``place`` unmeasured (said on stdout when scripted); the next cell to propose."""
        if not interactive:
            reply(f"{cells.label(place)} skipped")
        return _next_missing([p for p in all_missing() if p != place], place)

    def result_line(place: Place, result: CellResult, status: str) -> str:
        line = result.line(cells.n_cells(place[0]), status)
        return f"corridor {cells.names[place[0]]} {line}" if cells.floor else line

    try:
        while target is not None or interactive or started_complete:
            if isinstance(cells, _FloorCells) and target is not None and target[0] != introduced:
                introduced = target[0]
                print(cells.corridor_intro(target[0]), file=err, flush=True)
            if interactive:
                if pending is not None:
                    err.write(cells.prompt_again(pending))
                elif target is None:
                    err.write(cells.prompt_complete())
                else:
                    err.write(cells.prompt(target))
                err.flush()
            line = console.readline()
            if line is None:
                break
            current = (target or last or (0, 0))[0]
            try:
                command, place = cells.parse(line, current)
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
                named = command == "redo" or (command == "cell" and place == pending)
                if not (named or (interactive and command == "next")):
                    reply(f"refused: {cells.label(pending)} was not stored; {cells.again(pending)}")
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
                target = place
                if interactive:
                    continue
            assert target is not None
            try:
                result = collect_cell(driver, target[1], n_samples, timeout_s=timeout_s, progress=progress)
            except ShortCell as exc:
                end_bar()
                pending = target
                reply(f"{cells.label(target)} short: {exc}; not stored; {cells.again(target)}")
                continue
            warnings = check_cell(result, previous_std, thresholds)
            for w in warnings:
                print(f"magloc survey: warning: {cells.warn_label(target)}: {w}", file=err)
            keep = not warnings or accept_warnings
            if warnings and interactive and not accept_warnings:
                err.write(
                    f"{result_line(target, result, 'WARNED')}\nredo (r, default), keep (k) or skip (s)? "
                )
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
                reply(
                    result_line(
                        target, result, f"rejected: {'; '.join(warnings)}; not stored; {cells.again(target)}"
                    )
                )
                continue
            pending = None
            replaced = target[1] not in cells.missing(target[0])
            cells.write(target, result)
            previous_std.append(float(result.std_nav.max()))
            recorded += 1
            last = target
            status = "ok" if not warnings else "kept with warnings"
            print(
                result_line(target, result, status + (" (replaced)" if replaced else "")),
                file=output,
                flush=True,
            )
            target = _next_missing(all_missing(), target)
    finally:
        end_bar()
        missing = all_missing()
        print(
            f"survey: {recorded} cell(s) recorded this run, {total - len(missing)}/{total} done"
            + (f", missing: {cells.missing_text()}" if missing else ""),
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


def floor_ranges(names: list[str], missing: list[list[int]]) -> str:
    """The missing cells named per corridor: ``"A 3,5-6; C 1-4"`` (corridors with none left out)."""
    return "; ".join(f"{name} {ranges(cells)}" for name, cells in zip(names, missing, strict=True) if cells)
