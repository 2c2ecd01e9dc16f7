"""A virtual Xsens MTi on a pseudo-terminal, streaming a simulated corridor or floor (``magloc emulate``).

Public face::

    EmulatorSettings(...)                 # device identity, output, world, faults (frozen)
    MtiEmulator(settings)                 # .open() -> slave path, .run(), .start()/.stop() (thread),
                                          # .move_to_cell(m[, corridor]), .move_to_x(x[, corridor]),
                                          # .stats, .device, .field, .floor
    MtiDevice(settings, now=t)            # the device model itself: .handle(frame, now), .poll(now)

Three parts, after pyserial's ``serial.threaded`` split of a protocol from its reader thread:
``recorder.emulator_device.MtiDevice`` is the MTi as a pure ``handle(frame, now) -> replies`` state
machine built on the codec; ``recorder.emulator_world.World`` is the simulated bar or walker it senses;
``MtiEmulator`` here is the thin shell that owns the pseudo-terminal, the clock, the control file and the
thread, and only moves bytes between them. What the device does and the control file syntax:
``docs/recorder.md``.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import stat
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .emulator_device import DEFAULT_OUTPUT, MtiDevice, OutputPlan, State, plan_output
from .emulator_settings import EmulatorError, EmulatorSettings, EmulatorStats, Faults
from .emulator_world import World
from .protocol import BAUD_CODES

__all__ = [
    "DEFAULT_OUTPUT",
    "EmulatorError",
    "EmulatorSettings",
    "EmulatorStats",
    "Faults",
    "MtiDevice",
    "MtiEmulator",
    "OutputPlan",
    "OutputQueue",
    "State",
    "World",
    "plan_output",
]

log = logging.getLogger(__name__)

_BAUD_TERMIOS = {rate: getattr(termios, f"B{rate}") for rate in BAUD_CODES if hasattr(termios, f"B{rate}")}
_TERMIOS_BAUD = {v: k for k, v in _BAUD_TERMIOS.items()}
_MAX_PENDING_OUTPUT = 65536
"""Bytes of data messages queued for a host that does not read; newer ones are dropped (whole), like a
UART nobody listens to."""
_MAX_PENDING_REPLIES = 4 * _MAX_PENDING_OUTPUT
"""Replies are queued behind the data however full the queue is, up to this (a host that floods requests
and never reads)."""
_WRITE_CHUNK = 65536


class OutputQueue:
    """What the device has sent that the host side of the pty has not taken yet: whole frames, in order.

    A UART has no backpressure, a pseudo-terminal does: when the host stops reading, the pty fills and the
    frames wait here. The queue keeps frame boundaries: a data message that does not fit under ``limit``
    bytes is dropped whole (never cut, so no half frame ever swallows what follows it); a reply to a
    request is queued behind the data however full it is (up to ``reply_limit``), so the device answers
    GoToConfig once its output has drained. Only the first frame can be partly written.

    ``drop_data()`` forgets the data messages not yet started: the survey bar was moved, and a real MTi's
    output path holds milliseconds, not the half second these bytes can be, so nothing measured before
    the move may reach the host after it (see ``MtiEmulator.move_to_x``).
    """

    def __init__(self, limit: int = _MAX_PENDING_OUTPUT, reply_limit: int = _MAX_PENDING_REPLIES) -> None:
        self.limit = int(limit)
        self.reply_limit = int(reply_limit)
        self._frames: deque[tuple[bytes, bool]] = deque()  # (bytes, is a data message)
        self._head = 0  # bytes of the first frame already written
        self._size = 0  # bytes not yet written

    def __len__(self) -> int:
        """Bytes queued and not yet written."""
        return self._size

    def put(self, frame: bytes, *, data: bool) -> bool:
        """Queue ``frame`` (``data``: a data message, or the junk of a fault; else a reply); False when
        it was dropped for want of room."""
        if self._size + len(frame) > (self.limit if data else self.reply_limit):
            return False
        self._frames.append((frame, data))
        self._size += len(frame)
        return True

    def chunk(self, max_bytes: int = _WRITE_CHUNK) -> bytes:
        """The next bytes to write (at most ``max_bytes``, at least the rest of the first frame)."""
        parts: list[bytes] = []
        total = 0
        for i, (frame, _) in enumerate(self._frames):
            part = frame[self._head :] if i == 0 else frame
            if parts and total + len(part) > max_bytes:
                break
            parts.append(part)
            total += len(part)
        return b"".join(parts)

    def written(self, n: int) -> None:
        """``n`` bytes of :meth:`chunk` were written."""
        self._size -= n
        while n > 0:
            frame, _ = self._frames[0]
            rest = len(frame) - self._head
            if n < rest:
                self._head += n
                return
            n -= rest
            self._frames.popleft()
            self._head = 0

    def drop_data(self) -> int:
        """Forget the data messages not yet started (a frame partly written stays whole); returns the
        bytes dropped."""
        keep: deque[tuple[bytes, bool]] = deque()
        dropped = 0
        for i, (frame, data) in enumerate(self._frames):
            if data and not (i == 0 and self._head > 0):
                dropped += len(frame)
            else:
                keep.append((frame, data))
        self._frames = keep
        self._size -= dropped
        return dropped

    def clear(self) -> None:
        """Forget everything queued (no host any more)."""
        self._frames.clear()
        self._head = self._size = 0


class MtiEmulator:
    """A virtual MTi on a pseudo-terminal: the shell around an ``MtiDevice``.

    ``open()`` creates the pty and returns the slave path (what the host opens); ``run()`` serves until
    :meth:`stop` (or the ``vanish`` fault); ``start()`` runs it in a daemon thread. The shell reads the
    host's bytes into ``device.receive``, writes what ``device.poll`` and the replies return, compares the
    device's baud rate with the host's termios speed (garbling its output and ignoring input when they
    differ), bounds the output queue, and applies the control file or FIFO.
    """

    def __init__(
        self,
        settings: EmulatorSettings | None = None,
        *,
        control: str | os.PathLike[str] | None = None,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        self.settings = settings or EmulatorSettings()
        self._on_event = on_event
        self.device = MtiDevice(self.settings, World(self.settings), now=time.monotonic(), on_event=on_event)
        self._rng = np.random.default_rng(self.settings.seed + 7919)  # garbled output at a wrong baud
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = -1
        self._slave = -1
        self.slave_path = ""
        self._out = OutputQueue()
        self._control = Path(control) if control is not None else None
        self._control_sig: tuple[int, int] | None = None
        self._control_fd = -1
        self._control_buf = b""
        self._vanished = False

    # --- what the device is and does

    @property
    def stats(self) -> EmulatorStats:
        """What the device did (and the output this shell dropped)."""
        return self.device.stats

    @property
    def baud(self) -> int:
        """The device's baud rate now (a SetBaudrate applies after the next Reset)."""
        return self.device.baud

    @property
    def state(self) -> State:
        return self.device.state

    @property
    def _first_measurement(self) -> float | None:  # read by tests/test_record_faults.py
        return self.device.first_measurement

    @property
    def field(self) -> Any:
        """The simulated field: a ``CorridorField``, or on a floor a ``FloorField`` (``field_floor(xy)``)."""
        return self.device.world.field

    @property
    def floor(self) -> Any:
        """The floor survey the world was built from (``sessions.Floor``), or None for one corridor."""
        return self.device.world.floor

    @property
    def pending_output(self) -> int:
        """Bytes sent that the pty has not taken yet (the host is not reading fast enough)."""
        return len(self._out)

    @property
    def bar_x_m(self) -> float:
        return self.device.world.x

    @property
    def walk(self) -> Any:
        """The walk the walker streams (``sessions.Walk`` with its truth), once simulated (else None)."""
        return self.device.world.walk

    @property
    def bar_corridor(self) -> str:
        """On a floor, the name of the corridor the bar stands on ("" for one corridor)."""
        world = self.device.world
        return "" if world.floor is None else world.floor.corridors[world.corridor].name

    # --- pty plumbing

    def open(self) -> str:
        """Create the pseudo-terminal (raw mode) and return the slave device path."""
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise EmulatorError(f"cannot create a pseudo-terminal: {exc}") from None
        tty.setraw(slave, termios.TCSANOW)
        attrs = termios.tcgetattr(slave)
        speed = _BAUD_TERMIOS.get(self.device.baud, termios.B115200)
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_path = os.ttyname(slave)
        if self._control is not None:
            self._open_control()
        with self._lock:
            self.device.restart_stream(time.monotonic())
        return self.slave_path

    def close(self) -> None:
        for fd in (self._master, self._slave, self._control_fd):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = self._control_fd = -1

    def start(self) -> str:
        """Open the pty if needed and serve in a daemon thread; returns the slave path."""
        if self._master < 0:
            self.open()
        self._thread = threading.Thread(target=self.run, name="mti-emulator", daemon=True)
        self._thread.start()
        return self.slave_path

    def request_stop(self) -> None:
        """Ask :meth:`run` to return (safe from a signal handler)."""
        self._stop.set()

    def prepare_walk(self) -> float:
        """Simulate the walk now at the current rate (it is otherwise simulated at the first
        GoToMeasurement); returns its duration in seconds.  Raises EmulatorError for a bad route."""
        rate = self.device.rate_hz
        acc, _, _ = self.device.world.walk_arrays(rate)
        return acc.shape[0] / rate

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self.close()

    def __enter__(self) -> MtiEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def vanished(self) -> bool:
        """Whether the vanish fault closed the pseudo-terminal."""
        return self._vanished

    # --- programmatic control

    def move_to_cell(self, cell: int, corridor: str | None = None) -> None:
        """Carry the survey bar to the centre of ``cell`` (1-based) — on a floor, of ``corridor`` (a name;
        default the corridor the bar is on); later samples come from there."""
        world = self.device.world
        index = world.corridor_index(corridor) if corridor is not None else None
        n = world.n_cells(index)
        if not 1 <= cell <= n:
            where = f" of corridor {corridor!r}" if corridor is not None else ""
            raise EmulatorError(f"cell {cell} is outside 1..{n}{where}")
        self.move_to_x((cell - 0.5) * world.cell_length_m, corridor)

    def move_to_x(self, x_m: float, corridor: str | None = None) -> None:
        """Carry the bar to ``x_m`` metres from the edge of cell 1 (on a floor: along ``corridor``, by
        default the corridor the bar is on)."""
        world = self.device.world
        with self._lock:
            if corridor is None:
                self.device.move_to_x(float(x_m))
            else:
                world.move_to_x(float(x_m), self.device.rate_hz, world.corridor_index(corridor))
                self.device.stats.moves += 1
            # The data messages still queued were measured at the old place. A real bar takes a second
            # or more to carry and a real MTi's output path holds milliseconds, so by the time the bar
            # rests at the new place none of them is still on its way; here the pty can hold them back
            # for half a second (the host's discard flushes only the pty), so they go now.
            self.device.stats.output_dropped_bytes += self._out.drop_data()
        self._event(f"bar moving to x={x_m:.3f} m" + (f" along corridor {corridor}" if corridor else ""))

    # --- main loop

    def run(self) -> None:
        """Serve until :meth:`stop` or the vanish fault."""
        if self._master < 0:
            self.open()
        device = self.device
        while not self._stop.is_set():
            now = time.monotonic()
            if device.vanish_due(now):
                self._event("vanishing: closing the pseudo-terminal")
                self._vanished = True
                self.close()
                self._stop.set()
                break
            with self._lock:
                self._send(device.advance(now))
                timeout = device.poll_interval(now)
            rlist = [self._master] + ([self._control_fd] if self._control_fd >= 0 else [])
            wlist = [self._master] if self._out else []
            try:
                readable, _, _ = select.select(rlist, wlist, [], timeout)
            except (OSError, ValueError):
                break
            if self._master in readable:
                self._read_host()
            if self._control_fd >= 0 and self._control_fd in readable:
                self._read_control_fifo()
            self._poll_control_file()
            with self._lock:  # a move (another thread) edits the queue too
                self._send(device.stream(time.monotonic()), data=True)
                self._flush_out()

    def _event(self, text: str) -> None:
        log.info("emulator: %s", text)
        if self._on_event is not None:
            self._on_event(text)

    # --- host link

    def _baud_matches(self) -> bool:
        try:
            speed = termios.tcgetattr(self._slave)[5]
        except (termios.error, OSError):
            return True
        host = _TERMIOS_BAUD.get(speed)
        return host is None or host == self.device.baud

    def _read_host(self) -> None:
        try:
            data = os.read(self._master, 65536)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # no host has the slave open (yet, or any more)
                time.sleep(0.002)
                return
            raise
        if not self._baud_matches():  # at the wrong speed the device hears only noise
            return
        with self._lock:
            self._send(self.device.receive(data, time.monotonic()))

    def _send(self, frames: list[bytes], *, data: bool = False) -> None:
        """Queue ``frames`` for the host: ``data`` for the stream (dropped whole when the queue is full),
        else replies (queued behind it)."""
        if not frames:
            return
        garble = not self._baud_matches()
        for frame in frames:
            if garble:  # at the wrong speed the host hears noise of the same length
                frame = bytes(self._rng.integers(0, 256, len(frame), dtype=np.uint8))
            if not self._out.put(frame, data=data):
                self.device.stats.output_dropped_bytes += len(frame)

    def _flush_out(self) -> None:
        while self._out and self._master >= 0:
            try:
                n = os.write(self._master, self._out.chunk())
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    self._out.clear()
                    return
                raise
            self._out.written(n)

    # --- control file / FIFO

    def _open_control(self) -> None:
        assert self._control is not None  # noqa: S101 - internal invariant, set by the caller
        path = self._control
        if path.exists() and stat.S_ISFIFO(path.stat().st_mode):
            self._control_fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        elif not path.exists():
            path.touch()

    def _read_control_fifo(self) -> None:
        try:
            data = os.read(self._control_fd, 4096)
        except BlockingIOError:
            return
        if not data:  # the writer closed the FIFO: reopen for the next one
            os.close(self._control_fd)
            assert self._control is not None  # noqa: S101
            self._control_fd = os.open(self._control, os.O_RDONLY | os.O_NONBLOCK)
            return
        self._control_buf += data
        *lines, self._control_buf = self._control_buf.split(b"\n")
        for line in lines:
            self._apply_control(line.decode("utf-8", "replace"))

    def _poll_control_file(self) -> None:
        if self._control is None or self._control_fd >= 0:
            return
        try:
            st = self._control.stat()
        except OSError:
            return
        sig = (st.st_mtime_ns, st.st_size)
        if sig == self._control_sig:
            return
        self._control_sig = sig
        try:
            lines = [ln for ln in self._control.read_text().splitlines() if ln.strip()]
        except OSError:
            return
        if lines:
            self._apply_control(lines[-1])

    def _apply_control(self, line: str) -> None:
        """``cell M`` or ``x METRES`` moves the bar (on a floor also ``cell CORRIDOR M`` and ``x CORRIDOR
        METRES``: to another corridor); anything else is logged and ignored."""
        words = line.split()
        corridor = " ".join(words[1:-1]) if len(words) > 2 else None
        try:
            if len(words) >= 2 and words[0] == "cell":
                self.move_to_cell(int(words[-1]), corridor)
                return
            if len(words) >= 2 and words[0] == "x":
                self.move_to_x(float(words[-1]), corridor)
                return
        except (ValueError, EmulatorError) as exc:
            log.warning("control: %r ignored: %s", line, exc)
            return
        if words:
            log.warning(
                "control: %r ignored (expected 'cell M' or 'x METRES', on a floor 'cell CORRIDOR M')", line
            )
