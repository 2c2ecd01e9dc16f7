"""A virtual Xsens MTi on a pseudo-terminal, streaming a simulated corridor (``magloc emulate``).

Public face::

    EmulatorSettings(...)                 # device identity, output, world, faults (frozen)
    MtiEmulator(settings)                 # .open() -> slave path, .run(), .start()/.stop() (thread),
                                          # .move_to_cell(m), .move_to_x(x), .stats
    run_emulator_cli(settings, control)   # what ``magloc emulate`` runs

The emulator answers the Xbus protocol like a real MTi (reference §1.8, §5): GoToConfig in both states,
the Reset/WakeUp procedure with its 500 ms window, SetOutputConfiguration echoing what it will really
send, baud changes applied after Reset, Error 0x04 for what it does not implement, legacy MTData mode.
Samples come from :mod:`sessions.synthetic` on a real-time monotonic schedule.  Details and the control
file syntax: ``docs/recorder.md``.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import stat
import struct
import termios
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import RecorderError

if TYPE_CHECKING:
    from .codec import Frame, LegacyLayout
from .protocol import BAUD_CODES, BAUD_RATES, DATA_ID_FULL_TYPE_MASK, DATA_IDS, FREQ_MAX, MID

log = logging.getLogger(__name__)

GRAVITY = 9.81
"""m/s², what the accelerometer reads upwards at rest."""
TICKS_PER_S = 10_000
"""SampleTimeFine ticks per second."""
STF_WRAP = 864_000_000
"""SampleTimeFine wraps after one day on the 10/100-series emulated here."""
WAKEUP_WINDOW_S = 0.5
"""After a Reset, the MT waits this long for WakeUpAck before it starts measuring (LLCP §4)."""
LEGACY_PERIOD_CLOCK_HZ = 115_200
"""SetPeriod units: 1/115200 s."""

# What the emulator can put in an MTData2 message: base data id -> name used by the generator.
_TIMESTAMP_IDS = {0x1020, 0x1060, 0x1070}
_STATUS_IDS = {0xE010, 0xE020}
_SENSOR_IDS = {0x4020: "acc", 0x8020: "gyr", 0xC020: "mag", 0x0810: "temp"}
_SUPPORTED_IDS = _TIMESTAMP_IDS | _STATUS_IDS | set(_SENSOR_IDS)
_MAX_SENSOR_HZ = 2000
"""Highest acc/gyr rate (MT0605P, 10-series)."""
_TEMPERATURE_MAX_HZ = 1

DEFAULT_OUTPUT: tuple[tuple[int, int], ...] = (
    (0x1020, FREQ_MAX),
    (0x1060, FREQ_MAX),
    (0x4020, 100),
    (0x8020, 100),
    (0xC020, 100),
    (0xE020, FREQ_MAX),
)
"""The output configuration at power-up (100 Hz, Float32)."""

_BAUD_TERMIOS = {rate: getattr(termios, f"B{rate}") for rate in BAUD_CODES if hasattr(termios, f"B{rate}")}
_TERMIOS_BAUD = {v: k for k, v in _BAUD_TERMIOS.items()}
_MAX_PENDING_OUTPUT = 65536
"""Bytes queued for a host that does not read; newer output is dropped, like a UART nobody listens to."""


class EmulatorError(RecorderError):
    """The emulator could not be set up (bad options, no pseudo-terminal, bad control file)."""


class State(Enum):
    CONFIG = "config"
    MEASUREMENT = "measurement"
    RESETTING = "resetting"
    WAKEUP = "wakeup"


@dataclass(frozen=True)
class Faults:
    """Fault injection, all off by default.

    Attributes
    ----------
    junk_every : int
        Insert 1-16 junk bytes (some 0xFA) after every N-th data message (0 = never).
    bad_checksum_every : int
        Corrupt the checksum of every N-th data message.
    drop_every : int
        Do not send every N-th data message (its PacketCounter is skipped).
    stall_at_s, stall_for_s : float
        Send nothing from ``stall_at_s`` for ``stall_for_s`` seconds, then catch up (the samples due
        meanwhile come in a burst).  Times count from the first GoToMeasurement.
    vanish_after_s : float
        Close the pseudo-terminal and stop this many seconds after the first GoToMeasurement.
    ignore_goto_config : bool
        Ignore GoToConfig while measuring until a Reset (a real MTi-G-700 did this).
    silent : bool
        Never answer nor stream (a dead device).
    """

    junk_every: int = 0
    bad_checksum_every: int = 0
    drop_every: int = 0
    stall_at_s: float = -1.0
    stall_for_s: float = 0.0
    vanish_after_s: float = -1.0
    ignore_goto_config: bool = False
    silent: bool = False


@dataclass(frozen=True)
class EmulatorSettings:
    """What the virtual MTi is and what it streams.

    Attributes
    ----------
    device_id, product_code, firmware, hardware
        Identity returned by ReqDID / ReqProductCode / ReqFWRev / ReqHardwareVersion.
    baud : int
        Baud rate at start (bit/s).  On a pseudo-terminal it is nominal, but the emulator compares it with
        the host's termios speed and garbles its output (and ignores input) when they differ.
    legacy : bool
        An old MTi that only speaks legacy MTData (0x32): SetOutputConfiguration answers Error 0x04.
    mag_max_hz : int
        Highest magnetometer rate (100 on a real MTi; tests raise it to keep surveys short).
    cells, cell_length_m, corridor_seed, earth_magnitude
        The simulated corridor (``sessions.synthetic.make_corridor``).
    start_cell : int
        Where the survey bar (or the walker, before its walk) stands at start.
    carry_s : float
        How long moving the bar between cells takes (motion on acc/gyr meanwhile).
    noise_au : float
        Magnetometer white noise (a.u.) of the bar.
    walk : bool
        Stream a simulated walk (``simulate_walk``) from the first GoToMeasurement instead of the bar.
    route, person_seed, alpha, hard_iron
        The walk: route text ("1-60,60-1"), the random person's seed, optional α and h overrides.
    after_walk : str
        ``"stand"`` (keep streaming standing-still samples) or ``"stop"`` (stop streaming).
    clock_start_ticks : int
        SampleTimeFine at power-up (set near 864 000 000 to test the wrap).
    seed : int
        Seed of the sensor noise and the junk bytes.
    reset_delay_s : float
        Time between the Reset ack and the WakeUp message.
    faults : Faults
        Fault injection.
    """

    device_id: int = 0x03600A3E
    product_code: str = "MTi-30-2A5G4"
    firmware: tuple[int, int, int] = (1, 8, 2)
    hardware: tuple[int, int] = (2, 0)
    baud: int = 115_200
    legacy: bool = False
    mag_max_hz: int = 100
    cells: int = 60
    cell_length_m: float = 1.495
    corridor_seed: int = 1
    earth_magnitude: float = 0.65
    start_cell: int = 1
    carry_s: float = 1.0
    noise_au: float = 0.004
    walk: bool = False
    route: str = ""
    person_seed: int = 1
    alpha: float | None = None
    hard_iron: tuple[float, float, float] | None = None
    after_walk: str = "stand"
    clock_start_ticks: int = 0
    seed: int = 0
    reset_delay_s: float = 0.05
    faults: Faults = field(default_factory=Faults)

    def __post_init__(self) -> None:
        if self.baud not in BAUD_CODES:
            raise EmulatorError(
                f"baud {self.baud} is not an MTi rate ({', '.join(map(str, sorted(BAUD_CODES)))})"
            )
        if self.cells < 1 or not self.cell_length_m > 0:
            raise EmulatorError(
                f"need cells >= 1 and a positive cell length, got {self.cells} x {self.cell_length_m}"
            )
        if not 1 <= self.start_cell <= self.cells:
            raise EmulatorError(f"start cell {self.start_cell} is outside 1..{self.cells}")
        if self.after_walk not in ("stand", "stop"):
            raise EmulatorError(f"after_walk must be 'stand' or 'stop', got {self.after_walk!r}")
        if self.mag_max_hz < 1:
            raise EmulatorError(f"mag_max_hz must be >= 1, got {self.mag_max_hz}")


@dataclass
class EmulatorStats:
    """What the emulator did (for tests and the exit summary)."""

    frames_sent: int = 0
    data_messages: int = 0
    dropped: int = 0
    bad_checksums: int = 0
    junk_bytes: int = 0
    output_dropped_bytes: int = 0
    requests: int = 0
    resets: int = 0
    moves: int = 0


# ------------------------------------------------------------------------------------------ world model


class _World:
    """Sample generator: the survey bar on the corridor, or a walker; blocks of samples on demand."""

    def __init__(self, settings: EmulatorSettings) -> None:
        from sessions import synthetic

        self._syn = synthetic
        self.settings = settings
        self.field = synthetic.make_corridor(
            settings.cells * settings.cell_length_m,
            seed=settings.corridor_seed,
            earth_magnitude=settings.earth_magnitude,
        )
        self.rng = np.random.default_rng(settings.seed)
        self.x = (settings.start_cell - 0.5) * settings.cell_length_m
        self._carry: tuple[float, float, int, int] | None = None  # (x from, x to, sample index, samples)
        self._walk_arrays: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.walking = False
        self.walk_index = 0
        self.walk_done = False

    # --- survey bar

    def move_to_x(self, x_m: float, rate_hz: float) -> None:
        length = self.settings.cells * self.settings.cell_length_m
        if not 0.0 <= x_m <= length:
            raise EmulatorError(f"position {x_m} m is outside the corridor 0..{length:.3f} m")
        n = int(round(self.settings.carry_s * rate_hz))
        if n <= 0:
            self.x = x_m
            self._carry = None
        else:
            self._carry = (self.x, x_m, 0, n)

    def _bar_block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._carry is None:
            return self._syn.bar_samples(
                self.field, self.x, n, rate_hz=rate_hz, noise_au=self.settings.noise_au, rng=self.rng
            )
        x0, x1, done, total = self._carry
        m = min(n, total - done)
        s = (done + np.arange(m)) / total
        frac = 0.5 - 0.5 * np.cos(np.pi * s)  # smooth carry from x0 to x1
        xs = x0 + (x1 - x0) * frac
        t = (done + np.arange(m)) / rate_hz
        mag = self.field.field_nav(xs) + self.rng.normal(0.0, self.settings.noise_au, (m, 3))
        wobble = np.stack(
            [np.sin(2 * np.pi * 1.7 * t), np.cos(2 * np.pi * 2.3 * t), np.sin(2 * np.pi * 3.1 * t)], 1
        )
        acc = np.array([0.0, 0.0, GRAVITY]) + 1.5 * wobble + self.rng.normal(0.0, 0.05, (m, 3))
        gyr = 0.4 * wobble[:, ::-1] + self.rng.normal(0.0, 0.005, (m, 3))
        if done + m >= total:
            self.x = x1
            self._carry = None
        else:
            self._carry = (x0, x1, done + m, total)
        if m < n:
            a2, g2, m2 = self._bar_block(n - m, rate_hz)
            return np.vstack([acc, a2]), np.vstack([gyr, g2]), np.vstack([mag, m2])
        return acc, gyr, mag

    # --- walker

    def walk_arrays(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = float(rate_hz)
        if key not in self._walk_arrays:
            syn = self._syn
            s = self.settings
            person = syn.random_person(s.person_seed, f"person-{s.person_seed}")
            if s.alpha is not None:
                person = replace(person, alpha=float(s.alpha))
            if s.hard_iron is not None:
                person = replace(person, hard_iron_body=np.asarray(s.hard_iron, dtype=np.float64))
            try:
                route = syn.parse_route(s.route or f"1-{s.cells}")
                walk = syn.simulate_walk(
                    self.field,
                    person,
                    route=route,
                    cell_length_m=s.cell_length_m,
                    rate_hz=rate_hz,
                    seed=s.person_seed,
                )
            except ValueError as exc:
                raise EmulatorError(f"cannot simulate the walk {s.route!r}: {exc}") from None
            gyr = walk.gyr_body if walk.gyr_body is not None else np.zeros_like(walk.acc_body)
            self._walk_arrays[key] = (walk.acc_body, gyr, walk.mag_body)
            log.info("walk simulated: %d samples (%.1f s) at %g Hz", walk.n_samples, walk.duration_s, rate_hz)
        return self._walk_arrays[key]

    def block(self, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The next ``n`` samples (acc m/s², gyr rad/s, mag a.u., each (n, 3)); None = nothing to send."""
        if not (self.settings.walk and self.walking):
            return self._bar_block(n, rate_hz)
        acc, gyr, mag = self.walk_arrays(rate_hz)
        i = self.walk_index
        take = min(n, acc.shape[0] - i)
        parts = [(acc[i : i + take], gyr[i : i + take], mag[i : i + take])] if take > 0 else []
        self.walk_index += max(take, 0)
        rest = n - max(take, 0)
        if rest > 0:
            self.walk_done = True
            if self.settings.after_walk == "stop":
                if not parts:
                    return None
            else:
                k = min(20, acc.shape[0])
                a0, g0, m0 = acc[-k:].mean(0), np.zeros(3), mag[-k:].mean(0)
                parts.append(
                    (
                        a0 + self.rng.normal(0.0, 0.05, (rest, 3)),
                        g0 + self.rng.normal(0.0, 0.005, (rest, 3)),
                        m0 + self.rng.normal(0.0, self.settings.noise_au, (rest, 3)),
                    )
                )
        return (
            np.vstack([p[0] for p in parts]),
            np.vstack([p[1] for p in parts]),
            np.vstack([p[2] for p in parts]),
        )


# ------------------------------------------------------------------------------------------ output plan


@dataclass(frozen=True)
class _Plan:
    """The effective output: message rate and, per data id, every how many messages it is included."""

    rate_hz: float
    entries: tuple[tuple[int, int], ...]  # (data id as requested, effective frequency) = the 0xC1 echo
    every: tuple[tuple[int, int], ...]  # (data id, include every k-th message)


def plan_output(requested: list[tuple[int, int]], mag_max_hz: int) -> _Plan:
    """What a device does with a SetOutputConfiguration list: drop what it cannot produce, cap rates.

    Timestamp and status ids go with every message and are echoed as 0xFFFF; a frequency of 0 or 0xFFFF
    means the maximum; the message rate is the highest sensor rate and every other id is sent every
    ``round(rate / f)``-th message (its echoed frequency is ``rate / k``).
    """
    sensors: list[tuple[int, int]] = []
    for did, freq in requested:
        base = did & DATA_ID_FULL_TYPE_MASK
        if base not in _SENSOR_IDS:
            continue
        cap = mag_max_hz if base == 0xC020 else _TEMPERATURE_MAX_HZ if base == 0x0810 else _MAX_SENSOR_HZ
        f = cap if freq in (0, FREQ_MAX) else min(int(freq), cap)
        sensors.append((did, max(f, 1)))
    rate = float(max((f for _, f in sensors), default=100))
    entries: list[tuple[int, int]] = []
    every: list[tuple[int, int]] = []
    for did, _freq in requested:
        base = did & DATA_ID_FULL_TYPE_MASK
        if base in _TIMESTAMP_IDS or base in _STATUS_IDS:
            entries.append((did, FREQ_MAX))
            every.append((did, 1))
        elif base in _SENSOR_IDS:
            f = dict(sensors)[did]
            k = max(1, int(round(rate / f)))
            entries.append((did, int(round(rate / k))))
            every.append((did, k))
    return _Plan(rate, tuple(entries), tuple(every))


# ----------------------------------------------------------------------------------------------- device


class MtiEmulator:
    """A virtual MTi on a pseudo-terminal.

    ``open()`` creates the pty and returns the slave path (what the host opens); ``run()`` serves until
    :meth:`stop` (or the ``vanish`` fault); ``start()`` runs it in a daemon thread.
    """

    def __init__(
        self,
        settings: EmulatorSettings | None = None,
        *,
        control: str | os.PathLike[str] | None = None,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        from . import codec

        self._codec = codec
        self.settings = settings or EmulatorSettings()
        self.stats = EmulatorStats()
        self._world = _World(self.settings)
        self._rng = np.random.default_rng(self.settings.seed + 7919)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = -1
        self._slave = -1
        self.slave_path = ""
        self._splitter = codec.FrameSplitter()
        self._out = bytearray()
        self._on_event = on_event
        self._control = Path(control) if control is not None else None
        self._control_sig: tuple[int, int] | None = None
        self._control_fd = -1
        self._control_buf = b""
        # device state
        self.state = State.MEASUREMENT
        self.baud = self.settings.baud
        self._pending_baud: int | None = None
        self._legacy_mode = self.settings.legacy
        self._output = list(DEFAULT_OUTPUT)
        self._plan = plan_output(self._output, self.settings.mag_max_hz)
        self._legacy_output_mode = 0x0002  # calibrated data
        self._legacy_settings = 0x00000001  # sample counter, Float32
        self._legacy_period = 1152  # 100 Hz
        self._legacy_skip = 0
        self._counter = 0
        self._boot = time.monotonic()
        self._stream_t0 = self._boot
        self._stream_sent = 0
        self._stream_tick0 = self.settings.clock_start_ticks
        self._first_measurement: float | None = None
        self._state_until = 0.0
        self._goto_config_deaf = self.settings.faults.ignore_goto_config
        self._block: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._block_pos = 0
        self._walk_started = False
        self._vanished = False

    # --- pty plumbing

    def open(self) -> str:
        """Create the pseudo-terminal (raw mode) and return the slave device path."""
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise EmulatorError(f"cannot create a pseudo-terminal: {exc}") from None
        tty.setraw(slave, termios.TCSANOW)
        attrs = termios.tcgetattr(slave)
        speed = _BAUD_TERMIOS.get(self.baud, termios.B115200)
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_path = os.ttyname(slave)
        if self._control is not None:
            self._open_control()
        self._restart_stream(time.monotonic())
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
        acc, _, _ = self._world.walk_arrays(self._rate())
        return acc.shape[0] / self._rate()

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

    def move_to_cell(self, cell: int) -> None:
        """Carry the survey bar to the centre of ``cell`` (1-based); later samples come from there."""
        if not 1 <= cell <= self.settings.cells:
            raise EmulatorError(f"cell {cell} is outside 1..{self.settings.cells}")
        self.move_to_x((cell - 0.5) * self.settings.cell_length_m)

    def move_to_x(self, x_m: float) -> None:
        """Carry the bar to ``x_m`` metres from the edge of cell 1."""
        with self._lock:
            self._world.move_to_x(float(x_m), self._rate())
            self._block = None  # samples generated for the old position are not sent
            self.stats.moves += 1
        self._event(f"bar moving to x={x_m:.3f} m")

    @property
    def bar_x_m(self) -> float:
        return self._world.x

    @property
    def field(self) -> Any:
        """The simulated corridor field (``CorridorField``)."""
        return self._world.field

    # --- main loop

    def run(self) -> None:
        """Serve until :meth:`stop` or the vanish fault."""
        if self._master < 0:
            self.open()
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self._vanish_due(now):
                    self._event("vanishing: closing the pseudo-terminal")
                    self._vanished = True
                    self.close()
                    self._stop.set()
                    break
                self._advance_state(now)
                timeout = self._poll_timeout(now)
                rlist = [self._master] + ([self._control_fd] if self._control_fd >= 0 else [])
                wlist = [self._master] if self._out else []
                try:
                    readable, writable, _ = select.select(rlist, wlist, [], timeout)
                except (OSError, ValueError):
                    break
                if self._master in readable:
                    self._read_host()
                if self._control_fd >= 0 and self._control_fd in readable:
                    self._read_control_fifo()
                self._poll_control_file()
                with self._lock:
                    self._stream(time.monotonic())
                self._flush_out()
        finally:
            if self._master >= 0 and self._stop.is_set():
                pass

    def _rate(self) -> float:
        if self._legacy_mode:
            return LEGACY_PERIOD_CLOCK_HZ / self._legacy_period / (self._legacy_skip + 1)
        return self._plan.rate_hz

    def _poll_timeout(self, now: float) -> float:
        t = min(1.0 / self._rate(), 0.005)
        if self.state in (State.RESETTING, State.WAKEUP):
            t = min(t, max(0.0, self._state_until - now))
        return max(t, 0.0005)

    def _vanish_due(self, now: float) -> bool:
        f = self.settings.faults
        return (
            f.vanish_after_s >= 0
            and self._first_measurement is not None
            and now - self._first_measurement >= f.vanish_after_s
        )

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
        return host is None or host == self.baud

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
        if self.settings.faults.silent or not self._baud_matches():
            return
        for frame in self._splitter.feed(data):
            self.stats.requests += 1
            with self._lock:
                self._handle(frame)

    def _send(self, data: bytes) -> None:
        if self.settings.faults.silent:
            return
        if not self._baud_matches():
            data = bytes(self._rng.integers(0, 256, len(data), dtype=np.uint8))
        room = _MAX_PENDING_OUTPUT - len(self._out)
        if len(data) > room:
            self.stats.output_dropped_bytes += len(data) - max(room, 0)
            data = data[: max(room, 0)]
        self._out += data

    def _reply(self, mid: int, payload: bytes = b"", bid: int = 0xFF) -> None:
        self._send(self._codec.build_frame(mid, payload, bid=bid))
        self.stats.frames_sent += 1

    def _flush_out(self) -> None:
        while self._out and self._master >= 0:
            try:
                n = os.write(self._master, self._out)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    self._out.clear()
                    return
                raise
            del self._out[:n]

    # --- protocol

    def _error(self, code: int, bid: int) -> None:
        self._reply(MID.ERROR, bytes([code]), bid)

    def _handle(self, frame: Frame) -> None:
        mid, payload, bid = frame.mid, frame.payload, frame.bid
        if bid not in (0xFF, 0x01):
            return
        now = time.monotonic()
        if self.state == State.RESETTING:
            return
        if mid == MID.WAKEUP_ACK:
            if self.state == State.WAKEUP:
                self.state = State.CONFIG
                self._event("WakeUpAck received: Config state")
            return
        if self.state == State.WAKEUP:
            return  # the MT only listens for WakeUpAck in its wake-up window
        if mid == MID.GOTO_CONFIG:
            if self.state == State.MEASUREMENT and self._goto_config_deaf:
                return
            self.state = State.CONFIG
            self._reply(MID.GOTO_CONFIG_ACK, b"", bid)
            return
        if mid == MID.RESET:
            self._reply(MID.RESET_ACK, b"", bid)
            self._flush_out()
            self.stats.resets += 1
            self.state = State.RESETTING
            self._state_until = now + self.settings.reset_delay_s
            self._goto_config_deaf = False
            return
        if mid == MID.REQ_DID:
            self._reply(MID.DEVICE_ID, struct.pack(">I", self.settings.device_id), bid)
        elif mid == MID.REQ_PRODUCT_CODE:
            self._reply(MID.PRODUCT_CODE, self.settings.product_code.encode("ascii").ljust(20, b" "), bid)
        elif mid == MID.REQ_FW_REV:
            major, minor, rev = self.settings.firmware
            if self._legacy_mode and self.settings.legacy:
                self._reply(MID.FIRMWARE_REV, bytes([major, minor, rev]), bid)
            else:
                self._reply(MID.FIRMWARE_REV, struct.pack(">BBBII", major, minor, rev, 42, 0x1234ABCD), bid)
        elif mid == MID.REQ_HARDWARE_VERSION:
            self._reply(MID.HARDWARE_VERSION, bytes(self.settings.hardware), bid)
        elif mid == MID.REQ_CONFIGURATION:
            self._reply(MID.CONFIGURATION, self._configuration_payload(), bid)
        elif mid == MID.REQ_BAUDRATE:
            if payload:
                rate = BAUD_RATES.get(payload[0])
                if rate is None:
                    self._error(0x20, bid)
                else:
                    self._pending_baud = rate
                    self._reply(MID.REQ_BAUDRATE_ACK, b"", bid)
            else:
                self._reply(MID.REQ_BAUDRATE_ACK, bytes([BAUD_CODES[self.baud]]), bid)
        elif mid == MID.GOTO_MEASUREMENT:
            if self.state != State.CONFIG:
                self._error(0x04, bid)
                return
            self._reply(MID.GOTO_MEASUREMENT_ACK, b"", bid)
            self._enter_measurement(now)
        elif mid == MID.SET_OUTPUT_CONFIGURATION:
            self._set_output_configuration(payload, bid)
        elif mid in (
            MID.SET_OUTPUT_MODE,
            MID.SET_OUTPUT_SETTINGS,
            MID.SET_PERIOD,
            MID.SET_OUTPUT_SKIP_FACTOR,
        ):
            self._legacy_setting(mid, payload, bid)
        elif mid == MID.REQ_DATA:
            self._error(0x04, bid)
        else:
            self._error(0x04, bid)

    def _needs_config(self, bid: int) -> bool:
        if self.state != State.CONFIG:
            self._error(0x04, bid)
            return False
        return True

    def _set_output_configuration(self, payload: bytes, bid: int) -> None:
        if self.settings.legacy:
            self._error(0x04, bid)  # a legacy MTi does not know this message (ethz-asl issue #66)
            return
        if not payload:
            self._reply(MID.OUTPUT_CONFIGURATION, self._echo_payload(), bid)
            return
        if not self._needs_config(bid):
            return
        if len(payload) % 4 or len(payload) > 32 * 4:
            self._error(0x21, bid)
            return
        requested = [struct.unpack_from(">HH", payload, i) for i in range(0, len(payload), 4)]
        if requested == [(0x0000, 0)]:  # mark-IV firmware: switch to legacy MTData (ethz-asl)
            self._legacy_mode = True
            self._reply(MID.OUTPUT_CONFIGURATION, payload, bid)
            return
        unknown = [did for did, _ in requested if (did & DATA_ID_FULL_TYPE_MASK) not in DATA_IDS]
        if unknown:
            self._error(0x21, bid)
            return
        self._legacy_mode = False
        self._output = [(int(d), int(f)) for d, f in requested]
        self._plan = plan_output(self._output, self.settings.mag_max_hz)
        self._block = None
        self._reply(MID.OUTPUT_CONFIGURATION, self._echo_payload(), bid)

    def _echo_payload(self) -> bytes:
        return b"".join(struct.pack(">HH", d, f) for d, f in self._plan.entries)

    def _legacy_setting(self, mid: int, payload: bytes, bid: int) -> None:
        sizes = {
            MID.SET_OUTPUT_MODE: 2,
            MID.SET_OUTPUT_SETTINGS: 4,
            MID.SET_PERIOD: 2,
            MID.SET_OUTPUT_SKIP_FACTOR: 2,
        }
        size = sizes[MID(mid)]
        if not payload:  # a Req: report the current value
            value = {
                MID.SET_OUTPUT_MODE: self._legacy_output_mode,
                MID.SET_OUTPUT_SETTINGS: self._legacy_settings,
                MID.SET_PERIOD: self._legacy_period,
                MID.SET_OUTPUT_SKIP_FACTOR: self._legacy_skip,
            }[MID(mid)]
            self._reply(mid + 1, value.to_bytes(size, "big"), bid)
            return
        if not self._needs_config(bid):
            return
        if len(payload) != size:
            self._error(0x21, bid)
            return
        value = int.from_bytes(payload, "big")
        if mid == MID.SET_PERIOD:
            if not 225 <= value <= 0xFFFF:
                self._error(0x03, bid)
                return
            self._legacy_period = value
        elif mid == MID.SET_OUTPUT_MODE:
            self._legacy_output_mode = value
        elif mid == MID.SET_OUTPUT_SETTINGS:
            self._legacy_settings = value
        else:
            self._legacy_skip = 0 if value == 0xFFFF else value
        self._legacy_mode = True
        self._block = None
        self._reply(mid + 1, b"", bid)

    def _legacy_layout(self) -> LegacyLayout:
        return self._codec.LegacyLayout(
            output_mode=self._legacy_output_mode, output_settings=self._legacy_settings
        )

    def _configuration_payload(self) -> bytes:
        c = self._codec
        if self._legacy_mode:
            length = self._legacy_layout().size
            mode, settings, period, skip = (
                self._legacy_output_mode,
                self._legacy_settings,
                self._legacy_period,
                self._legacy_skip,
            )
        else:
            length, mode, settings = 0, 0, 0
            period, skip = int(round(LEGACY_PERIOD_CLOCK_HZ / self._plan.rate_hz)), 0
        conf = c.Configuration(
            master_device_id=self.settings.device_id,
            sampling_period=period,
            output_skip_factor=skip,
            date=b"20240101",
            time=b"12000000",
            number_of_devices=1,
            device_id=self.settings.device_id,
            mtdata2_length=length,
            output_mode=mode,
            output_settings=settings,
        )
        return conf.to_payload()

    # --- state changes and streaming

    def _advance_state(self, now: float) -> None:
        if self.state == State.RESETTING and now >= self._state_until:
            if self._pending_baud is not None:
                self.baud = self._pending_baud
                self._pending_baud = None
                self._event(f"baud rate now {self.baud}")
            self._splitter = self._codec.FrameSplitter()
            self.state = State.WAKEUP
            self._state_until = now + WAKEUP_WINDOW_S
            self._reply(MID.WAKEUP)
        elif self.state == State.WAKEUP and now >= self._state_until:
            self._reply(MID.CONFIGURATION, self._configuration_payload())
            self._enter_measurement(now)

    def _enter_measurement(self, now: float) -> None:
        self.state = State.MEASUREMENT
        if self._first_measurement is None:
            self._first_measurement = now
            if self.settings.walk:
                self._world.walking = True
                self._block = None
        self._restart_stream(now)

    def _restart_stream(self, now: float) -> None:
        self._stream_tick0 = self.settings.clock_start_ticks + int(round((now - self._boot) * TICKS_PER_S))
        self._stream_t0 = now
        self._stream_sent = 0

    def _stalled(self, now: float) -> bool:
        f = self.settings.faults
        if f.stall_at_s < 0 or self._first_measurement is None:
            return False
        t = now - self._first_measurement
        return f.stall_at_s <= t < f.stall_at_s + f.stall_for_s

    def _next_samples(self, n: int, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        parts = []
        need = n
        while need > 0:
            if self._block is None or self._block_pos >= self._block[0].shape[0]:
                block = self._world.block(max(need, int(rate // 4) or 1), rate)
                if block is None:
                    break
                self._block, self._block_pos = block, 0
            a, g, m = self._block
            take = min(need, a.shape[0] - self._block_pos)
            sl = slice(self._block_pos, self._block_pos + take)
            parts.append((a[sl], g[sl], m[sl]))
            self._block_pos += take
            need -= take
        if not parts:
            return None
        return (
            np.vstack([p[0] for p in parts]),
            np.vstack([p[1] for p in parts]),
            np.vstack([p[2] for p in parts]),
        )

    def _stream(self, now: float) -> None:
        if self.state != State.MEASUREMENT or self._master < 0:
            return
        if self._stalled(now):
            return
        rate = self._rate()
        due = int((now - self._stream_t0) * rate) + 1
        n = min(due - self._stream_sent, int(rate * 2) + 1)
        if n <= 0:
            return
        samples = self._next_samples(n, rate)
        if samples is None:
            self._stream_sent = due
            return
        acc, gyr, mag = samples
        n = acc.shape[0]
        k0 = self._stream_sent
        self._stream_sent = k0 + n
        out = bytearray()
        f = self.settings.faults
        for j in range(n):
            k = k0 + j
            ticks = (self._stream_tick0 + int(round(k * TICKS_PER_S / rate))) % STF_WRAP
            counter = self._counter
            self._counter = (self._counter + 1) % 65536
            self.stats.data_messages += 1
            index = self.stats.data_messages
            if f.drop_every and index % f.drop_every == 0:
                self.stats.dropped += 1
                continue
            if self._legacy_mode:
                frame = self._legacy_frame(counter, acc[j], gyr[j], mag[j])
            else:
                frame = self._mtdata2_frame(counter, ticks, k, acc[j], gyr[j], mag[j])
            if f.bad_checksum_every and index % f.bad_checksum_every == 0:
                frame = frame[:-1] + bytes([frame[-1] ^ 0x5A])
                self.stats.bad_checksums += 1
            out += frame
            self.stats.frames_sent += 1
            if f.junk_every and index % f.junk_every == 0:
                junk = bytearray(self._rng.integers(0, 256, int(self._rng.integers(1, 17)), dtype=np.uint8))
                junk[0] = 0xFA
                out += junk
                self.stats.junk_bytes += len(junk)
        self._send(bytes(out))

    def _mtdata2_frame(
        self, counter: int, ticks: int, k: int, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray
    ) -> bytes:
        packets: list[tuple[int, object]] = []
        for did, every in self._plan.every:
            if k % every:
                continue
            base = did & DATA_ID_FULL_TYPE_MASK
            if base == 0x1020:
                packets.append((did, counter))
            elif base == 0x1060:
                packets.append((did, ticks))
            elif base == 0x1070:
                packets.append((did, ticks // TICKS_PER_S))
            elif base == 0xE020:
                packets.append((did, 0x00000003))
            elif base == 0xE010:
                packets.append((did, 0x03))
            else:
                name = _SENSOR_IDS[base]
                if name == "temp":
                    packets.append((did, 24.5))
                else:
                    value = {"acc": acc, "gyr": gyr, "mag": mag}[name]
                    packets.append((did, tuple(float(v) for v in value)))
        return self._codec.build_frame(MID.MTDATA2, self._codec.encode_mtdata2(packets))

    def _legacy_frame(self, counter: int, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray) -> bytes:
        values: dict[str, object] = {
            "Temperature": 24.5,
            "Acceleration": tuple(float(v) for v in acc),
            "RateOfTurn": tuple(float(v) for v in gyr),
            "MagneticField": tuple(float(v) for v in mag),
            "Quaternion": (1.0, 0.0, 0.0, 0.0),
            "EulerAngles": (0.0, 0.0, 0.0),
            "RotationMatrix": (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
            "Status": 0,
            "SampleCounter": counter,
        }
        payload = self._codec.encode_mtdata(values, self._legacy_layout())
        return self._codec.build_frame(MID.MTDATA, payload)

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
        """``cell M`` or ``x METRES`` moves the bar; anything else is logged and ignored."""
        words = line.split()
        try:
            if len(words) == 2 and words[0] == "cell":
                self.move_to_cell(int(words[1]))
                return
            if len(words) == 2 and words[0] == "x":
                self.move_to_x(float(words[1]))
                return
        except (ValueError, EmulatorError) as exc:
            log.warning("control: %r ignored: %s", line, exc)
            return
        if words:
            log.warning("control: %r ignored (expected 'cell M' or 'x METRES')", line)
