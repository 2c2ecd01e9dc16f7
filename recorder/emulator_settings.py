"""What the emulated MTi is (settings), what goes wrong on purpose (faults), what it did (statistics).

``EmulatorSettings`` is what ``magloc emulate`` parses; the device model (``recorder.emulator_device``),
the simulated world (``recorder.emulator_world``) and the pseudo-terminal shell (``recorder.emulator``)
all read it and never change it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import RecorderError
from .protocol import BAUD_CODES, DEFAULT_BAUD, MAG_MAX_HZ


class EmulatorError(RecorderError):
    """The emulator could not be set up (bad options, no pseudo-terminal, bad control file)."""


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
        The simulated corridor (``sessions.synthetic.make_corridor``); not used on a floor.
    floor_path : str
        A simulated floor survey (``magloc simulate survey --floor``): the world is the floor field stored
        with it (``sessions.sim.floor_field.floor_field_from_survey``), the bar stands on its corridors
        and the walker walks its routes.  Empty: the single corridor above.
    start_corridor : str
        On a floor: the corridor the bar stands on at start (default: the first).
    start_cell : int
        Where the survey bar (or the walker, before its walk) stands at start (on a floor: a cell of
        ``start_corridor``).
    carry_s : float
        How long moving the bar between cells takes (motion on acc/gyr meanwhile).
    noise_au : float
        Magnetometer white noise (a.u.) of the bar.
    walk : bool
        Stream a simulated walk (``simulate_walk``; on a floor ``simulate_floor_walk``) from the first
        GoToMeasurement instead of the bar.
    route, person_seed, alpha, hard_iron
        The walk: route text ("1-60,60-1"; on a floor the floor route syntax of
        ``sessions.sim.floor_walk``), the random person's seed, optional α and h overrides.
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
    baud: int = DEFAULT_BAUD
    legacy: bool = False
    mag_max_hz: int = MAG_MAX_HZ
    cells: int = 60
    cell_length_m: float = 1.495
    corridor_seed: int = 1
    earth_magnitude: float = 0.65
    floor_path: str = ""
    start_corridor: str = ""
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
        if not self.floor_path and not 1 <= self.start_cell <= self.cells:
            raise EmulatorError(f"start cell {self.start_cell} is outside 1..{self.cells}")
        if self.start_corridor and not self.floor_path:
            raise EmulatorError("a start corridor needs a floor (floor_path)")
        if self.after_walk not in ("stand", "stop"):
            raise EmulatorError(f"after_walk must be 'stand' or 'stop', got {self.after_walk!r}")
        if self.mag_max_hz < 1:
            raise EmulatorError(f"mag_max_hz must be >= 1, got {self.mag_max_hz}")


@dataclass
class EmulatorStats:
    """What the emulator did (diagnostics for tests and the exit summary).

    Attributes
    ----------
    frames_sent : int
        Frames produced: replies, WakeUp / Configuration after a Reset, data messages (a corrupted
        checksum still counts; a dropped message does not).
    data_messages : int
        Data messages generated, dropped ones included (PacketCounter advanced this many times).
    dropped, bad_checksums, junk_bytes : int
        What the faults did: messages not sent, checksums corrupted, junk bytes inserted.
    output_dropped_bytes : int
        Bytes the pseudo-terminal shell discarded because the host did not read (64 KiB queued).
    requests : int
        Frames received from the host and handed to the device.
    bytes_received : int
        Bytes read from the host, a silent device's too (a test knows the host is talking).
    resets, moves : int
        Resets handled; moves of the survey bar.
    """

    frames_sent: int = 0
    data_messages: int = 0
    dropped: int = 0
    bad_checksums: int = 0
    junk_bytes: int = 0
    output_dropped_bytes: int = 0
    requests: int = 0
    bytes_received: int = 0
    resets: int = 0
    moves: int = 0
