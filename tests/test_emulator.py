"""The MTi emulator: the device model driven frame by frame in virtual time, and a few end-to-end tests
with raw Xbus frames over a real pseudo-terminal."""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import serial

from recorder import codec
from recorder.emulator import EmulatorSettings, Faults, MtiDevice, MtiEmulator, plan_output
from recorder.protocol import FREQ_MAX, MID, ErrorCode

# ------------------------------------------------------------------------------ the device, virtual time


class Host:
    """A host talking to an ``MtiDevice`` on a virtual clock: send frames, let time pass, collect frames."""

    def __init__(self, device: MtiDevice, t0: float = 0.0) -> None:
        self.device = device
        self.t = t0
        self.splitter = codec.FrameSplitter()
        self.frames: list[codec.Frame] = []

    def _take(self, chunks: list[bytes]) -> list[codec.Frame]:
        return self.splitter.feed(b"".join(chunks))

    def send(self, frame: bytes) -> list[codec.Frame]:
        """Hand ``frame`` to the device now; returns its replies (they are not kept for ``run``)."""
        return self._take(self.device.receive(frame, self.t))

    def ask(self, frame: bytes, mid: int) -> codec.Frame:
        replies = [f for f in self.send(frame) if f.mid == mid]
        assert replies, f"no MID 0x{mid:02X} in reply to {frame.hex()}"
        return replies[0]

    def run(self, seconds: float, step: float = 0.005) -> list[codec.Frame]:
        """Let ``seconds`` pass, polling the device every ``step`` as the pty shell does."""
        out, self.frames = self.frames, []
        end = self.t + seconds
        while self.t < end - 1e-12:
            self.t = min(self.t + step, end)
            out += self._take(self.device.poll(self.t))
        return out

    def until(self, mid: int, timeout: float = 2.0, step: float = 0.005) -> float:
        """Poll until a frame with ``mid`` comes; returns the virtual time it came (later frames are kept)."""
        end = self.t + timeout
        while self.t < end:
            frames = self.run(step, step)
            for i, frame in enumerate(frames):
                if frame.mid == mid:
                    self.frames = frames[i + 1 :]
                    return self.t
        raise AssertionError(f"no MID 0x{mid:02X} within {timeout} s")


@pytest.fixture
def device() -> Callable[..., tuple[MtiDevice, Host]]:
    def make(**kw: object) -> tuple[MtiDevice, Host]:
        dev = MtiDevice(EmulatorSettings(cells=10, **kw), now=0.0)  # type: ignore[arg-type]
        return dev, Host(dev)

    return make


def _mtdata2(frames: list[codec.Frame]) -> list[dict[str, object]]:
    return [codec.decode_mtdata2(f.payload) for f in frames if f.mid == MID.MTDATA2]


def test_streams_at_power_up_and_answers_goto_config_in_both_states(device) -> None:
    dev, host = device()
    assert _mtdata2(host.run(0.1)), "a powered MTi streams MTData2"
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.run(0.05)
    assert not _mtdata2(host.run(0.1)), "no data in Config state"
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)  # again, in Config


def test_identity_and_118_byte_configuration(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    assert codec.parse_device_id(host.ask(codec.req_device_id(), MID.DEVICE_ID).payload) == 0x03600A3E
    product = host.ask(codec.req_product_code(), MID.PRODUCT_CODE).payload
    assert len(product) == 20 and codec.parse_product_code(product) == "MTi-30-2A5G4"
    fw = codec.parse_firmware_rev(host.ask(codec.req_firmware_rev(), MID.FIRMWARE_REV).payload)
    assert (fw.major, fw.minor, fw.revision) == (1, 8, 2)
    hw = codec.parse_hardware_version(host.ask(codec.req_hardware_version(), MID.HARDWARE_VERSION).payload)
    assert (hw.major, hw.minor) == (2, 0)
    payload = host.ask(codec.req_configuration(), MID.CONFIGURATION).payload
    assert len(payload) == 118
    conf = codec.Configuration.from_payload(payload)
    assert conf.device_id == 0x03600A3E and conf.number_of_devices == 1


def test_a_reply_carries_the_bid_it_was_addressed_with(device) -> None:
    dev, host = device()
    reply = host.ask(codec.build_frame(MID.GOTO_CONFIG, b"", 0x01), MID.GOTO_CONFIG_ACK)
    assert reply.bid == 0x01
    assert host.ask(codec.build_frame(MID.REQ_DID, b"", 0x01), MID.DEVICE_ID).bid == 0x01
    assert host.ask(codec.req_device_id(), MID.DEVICE_ID).bid == 0xFF


def test_output_configuration_echo_is_what_it_sends(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    asked = [(0x1020, 7), (0x1060, 0), (0x4020, 400), (0x8020, 400), (0xC020, 400), (0xE020, 1)]
    echo = codec.parse_output_configuration(
        host.ask(codec.set_output_configuration(asked), MID.OUTPUT_CONFIGURATION).payload
    )
    assert echo == [
        (0x1020, FREQ_MAX),
        (0x1060, FREQ_MAX),
        (0x4020, 400),
        (0x8020, 400),
        (0xC020, 100),
        (0xE020, FREQ_MAX),
    ]
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    data = _mtdata2(host.run(0.3))
    assert len(data) > 20
    counters = np.array([d["PacketCounter"] for d in data])
    ticks = np.array([d["SampleTimeFine"] for d in data])
    assert set(np.diff(counters) % 65536) == {1}
    assert set(np.diff(ticks)) == {25}  # 400 Hz = 25 ticks of 0.1 ms
    with_mag = np.array(["MagneticField" in d for d in data])
    assert abs(with_mag.mean() - 0.25) < 0.1  # mag in every 4th message (100 Hz)


def test_plan_output_drops_what_it_cannot_produce() -> None:
    plan = plan_output([(0x1020, FREQ_MAX), (0x2010, 100), (0x4020, 0)], mag_max_hz=100)
    assert plan.entries == ((0x1020, FREQ_MAX), (0x4020, 2000))
    assert plan.rate_hz == 2000


def test_unsupported_message_answers_error_4(device) -> None:
    dev, host = device()
    reply = host.ask(codec.build_frame(0x64, b"\x00\x27"), MID.ERROR)  # SetFilterProfile
    assert codec.parse_error(reply.payload)[0] == 0x04 == ErrorCode.INVALID_MESSAGE


def test_bad_baud_code_answers_error_0x20(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    reply = host.ask(codec.build_frame(MID.REQ_BAUDRATE, b"\x77"), MID.ERROR)
    assert codec.parse_error(reply.payload)[0] == 0x20 == ErrorCode.BAUD_RATE_INVALID


def test_set_baudrate_applies_after_the_reset(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.set_baudrate(921_600), MID.REQ_BAUDRATE_ACK)
    assert dev.baud == 115_200
    assert codec.parse_baudrate(host.ask(codec.req_baudrate(), MID.REQ_BAUDRATE_ACK).payload) == 115_200
    host.ask(codec.reset(), MID.RESET_ACK)
    host.until(MID.WAKEUP)
    assert dev.baud == 921_600 and dev.stats.resets == 1


def test_reset_without_wakeup_ack_sends_configuration_then_streams(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.reset(), MID.RESET_ACK)
    assert host.send(codec.goto_config()) == [], "deaf between the Reset ack and WakeUp"
    t_wakeup = host.until(MID.WAKEUP)
    assert t_wakeup >= 0.05  # the reset delay
    t0 = t_wakeup
    t_conf = host.until(MID.CONFIGURATION)
    assert t_conf - t0 >= 0.45  # the 500 ms WakeUpAck window passed first
    assert t_conf - t0 <= 0.5 + 0.005
    assert _mtdata2(host.run(0.1))


def test_reset_with_wakeup_ack_stays_in_config(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.reset(), MID.RESET_ACK)
    host.until(MID.WAKEUP)
    assert host.send(codec.wakeup_ack()) == []
    frames = host.run(0.7)
    assert not [f for f in frames if f.mid in (MID.MTDATA2, MID.CONFIGURATION)]


def test_legacy_mode_streams_mtdata_with_the_configured_layout(device) -> None:
    dev, host = device(legacy=True)
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    assert host.ask(codec.set_output_configuration([(0x4020, 100)]), MID.ERROR).payload[0] == 0x04
    host.ask(codec.set_output_mode(0x0002), MID.SET_OUTPUT_MODE_ACK)
    host.ask(codec.set_output_settings(0x00000001), MID.SET_OUTPUT_SETTINGS_ACK)
    host.ask(codec.set_period(576), MID.SET_PERIOD_ACK)  # 200 Hz
    conf = codec.Configuration.from_payload(host.ask(codec.req_configuration(), MID.CONFIGURATION).payload)
    layout = codec.LegacyLayout.from_configuration(conf)
    assert conf.output_rate_hz == 200 and layout.size == 38
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    data = [codec.decode_mtdata(f.payload, layout) for f in host.run(0.2) if f.mid == MID.MTDATA]
    assert len(data) > 10
    counters = np.array([d["SampleCounter"] for d in data])
    assert set(np.diff(counters)) == {1}
    acc = np.array([d["Acceleration"] for d in data])
    assert np.allclose(acc.mean(axis=0), [0, 0, 9.81], atol=0.05)


def test_legacy_settings_are_read_back_and_need_config(device) -> None:
    dev, host = device()
    reply = host.ask(codec.set_period(576), MID.ERROR)  # measuring: configuration messages are refused
    assert codec.parse_error(reply.payload)[0] == ErrorCode.INVALID_MESSAGE
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.set_period(576), MID.SET_PERIOD_ACK)
    assert codec.parse_u16(host.ask(codec.build_frame(MID.SET_PERIOD), MID.SET_PERIOD_ACK).payload) == 576
    reply = host.ask(codec.set_period(100), MID.ERROR)  # below the shortest period, 225
    assert codec.parse_error(reply.payload)[0] == ErrorCode.INVALID_PERIOD
    reply = host.ask(codec.build_frame(MID.SET_PERIOD, b"\x01"), MID.ERROR)
    assert codec.parse_error(reply.payload)[0] == ErrorCode.INVALID_PARAMETER


def test_bar_reads_the_simulated_field_at_the_cell_centre(device) -> None:
    dev, host = device(carry_s=0.0, noise_au=0.004)
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(
        codec.set_output_configuration([(0x1020, 0), (0x4020, 1000), (0x8020, 1000), (0xC020, 1000)]),
        MID.OUTPUT_CONFIGURATION,
    )
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    for cell in (3, 7):
        dev.move_to_x((cell - 0.5) * 1.495)
        host.run(0.03)  # let frames of the old position drain
        mag = np.array([d["MagneticField"] for d in _mtdata2(host.run(0.2)) if "MagneticField" in d])
        expected = dev.world.field.field_nav(np.array([(cell - 0.5) * 1.495]))[0]
        # drift of the bar model (0.0005) + 5 sigma of the mean of white noise
        tol = 0.0005 + 5 * 0.004 / np.sqrt(len(mag))
        np.testing.assert_allclose(mag.mean(axis=0), expected, atol=tol)


def test_moving_the_bar_shows_motion_on_acc_and_gyro(device) -> None:
    dev, host = device(carry_s=0.5)
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(
        codec.set_output_configuration([(0x1020, 0), (0x4020, 400), (0x8020, 400)]), MID.OUTPUT_CONFIGURATION
    )
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    still = _mtdata2(host.run(0.2))
    dev.move_to_x(4.5 * 1.495)
    moving = _mtdata2(host.run(0.3))
    gyr_still = np.array([d["RateOfTurn"] for d in still]).std(axis=0).max()
    gyr_moving = np.array([d["RateOfTurn"] for d in moving]).std(axis=0).max()
    assert gyr_still < 0.02 < 0.1 < gyr_moving


def test_walk_streams_the_simulated_walk(device) -> None:
    from sessions import synthetic

    dev, host = device(walk=True, route="1-3", person_seed=4)
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    data = _mtdata2(host.run(0.4))
    field = synthetic.make_corridor(10 * 1.495, seed=1, earth_magnitude=0.65)
    person = synthetic.random_person(4, "person-4")
    walk = synthetic.simulate_walk(field, person, route=[(1, 3)], cell_length_m=1.495, rate_hz=100, seed=4)
    mag = np.array([d["MagneticField"] for d in data])
    np.testing.assert_allclose(mag, walk.mag_body[: len(mag)], atol=1e-6)  # Float32 on the wire


def test_faults_drop_and_bad_checksum_and_junk(device) -> None:
    dev, host = device(faults=Faults(drop_every=10, bad_checksum_every=7, junk_every=5))
    host.run(0.5)
    data = _mtdata2(host.run(0.5))
    counters = np.array([d["PacketCounter"] for d in data])
    steps = np.diff(counters) % 65536
    assert set(steps) <= {1, 2, 3}  # a drop, a bad checksum, or both side by side
    assert host.splitter.checksum_errors > 0 and host.splitter.bytes_skipped > 0
    assert dev.stats.dropped > 0 and dev.stats.bad_checksums > 0 and dev.stats.junk_bytes > 0


def test_a_stall_is_caught_up_in_a_burst(device) -> None:
    dev, host = device(faults=Faults(stall_at_s=0.2, stall_for_s=0.3))
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
    assert len(_mtdata2(host.run(0.19))) == 20  # 100 Hz, the first message at once
    assert _mtdata2(host.run(0.3)) == []  # silent from 0.2 s to 0.5 s
    burst = _mtdata2(host.run(0.011))
    assert len(burst) == 31  # the 0.3 s missed, and the one due at 0.5 s
    counters = [d["PacketCounter"] for d in burst]
    assert counters == list(range(20, 51))


def test_silent_device_says_nothing(device) -> None:
    dev, host = device(faults=Faults(silent=True))
    assert host.send(codec.goto_config()) == []
    assert host.run(0.2) == []


def test_configuration_period_follows_output_rate(device) -> None:
    dev, host = device()
    host.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    host.ask(codec.set_output_configuration([(0x4020, 200)]), MID.OUTPUT_CONFIGURATION)
    conf = codec.Configuration.from_payload(host.ask(codec.req_configuration(), MID.CONFIGURATION).payload)
    assert conf.sampling_period == 576
    assert struct.unpack(">I", conf.to_payload()[98:102])[0] == 0x03600A3E


# --------------------------------------------------------------------------- end to end over a real pty


class Link:
    """A raw host end of the pty: send frames, collect frames."""

    def __init__(self, path: str) -> None:
        self.ser = serial.Serial(path, 115_200, timeout=0.02)
        self.splitter = codec.FrameSplitter()
        self.frames: list[codec.Frame] = []

    def send(self, frame: bytes) -> None:
        self.ser.write(frame)

    def pump(self, seconds: float) -> list[codec.Frame]:
        end = time.monotonic() + seconds
        out, self.frames = self.frames, []
        while time.monotonic() < end:
            out += self.splitter.feed(self.ser.read(4096))
        return out

    def until(self, mid: int, timeout: float = 2.0) -> codec.Frame:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            frames, self.frames = self.frames + self.splitter.feed(self.ser.read(4096)), []
            for i, frame in enumerate(frames):
                if frame.mid == mid:
                    self.frames = frames[i + 1 :]
                    return frame
        raise AssertionError(f"no MID 0x{mid:02X} within {timeout} s")

    def ask(self, frame: bytes, mid: int) -> codec.Frame:
        self.send(frame)
        return self.until(mid)


@pytest.fixture
def emulator_factory() -> Iterator:
    made: list[MtiEmulator] = []

    def make(**kw: object) -> tuple[MtiEmulator, Link]:
        emu = MtiEmulator(EmulatorSettings(cells=10, **kw))  # type: ignore[arg-type]
        path = emu.start()
        made.append(emu)
        return emu, Link(path)

    yield make
    for emu in made:
        emu.stop()


def test_pty_streams_at_power_up_and_answers_goto_config_in_both_states(emulator_factory) -> None:
    emu, link = emulator_factory()
    assert _mtdata2(link.pump(0.1)), "a powered MTi streams MTData2"
    link.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    link.pump(0.05)
    assert not _mtdata2(link.pump(0.1)), "no data in Config state"
    link.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)  # again, in Config
    assert emu.stats.requests == 2


def test_pty_reset_without_wakeup_ack_sends_configuration_then_streams(emulator_factory) -> None:
    emu, link = emulator_factory()
    link.ask(codec.goto_config(), MID.GOTO_CONFIG_ACK)
    link.ask(codec.reset(), MID.RESET_ACK)
    link.until(MID.WAKEUP)
    t0 = time.monotonic()
    link.until(MID.CONFIGURATION)
    assert time.monotonic() - t0 >= 0.45  # the 500 ms WakeUpAck window passed first
    assert _mtdata2(link.pump(0.1))


def test_pty_control_file_moves_the_bar(tmp_path) -> None:
    control = tmp_path / "control"
    emu = MtiEmulator(EmulatorSettings(cells=10, carry_s=0.0), control=control)
    emu.start()
    try:
        control.write_text("cell 4\n")
        end = time.monotonic() + 2.0
        while time.monotonic() < end and abs(emu.bar_x_m - 3.5 * 1.495) > 1e-9:
            time.sleep(0.01)
        assert emu.bar_x_m == pytest.approx(3.5 * 1.495)
        control.write_text("cell 4\nx 2.25\n")
        end = time.monotonic() + 2.0
        while time.monotonic() < end and emu.bar_x_m != 2.25:
            time.sleep(0.01)
        assert emu.bar_x_m == 2.25
    finally:
        emu.stop()


def test_pty_silent_device_says_nothing(emulator_factory) -> None:
    emu, link = emulator_factory(faults=Faults(silent=True))
    link.send(codec.goto_config())
    assert link.pump(0.2) == []


# ---------------------------------------------------------------- the output queue ahead of the pty


def _data_frame(counter: int) -> bytes:
    return codec.mtdata2_frame([(0x1020, counter), (0xC020, (0.1, 0.2, 0.3))])


def test_output_queue_keeps_frames_whole_and_replies_behind_the_data() -> None:
    from recorder.emulator import OutputQueue

    size = len(_data_frame(0))
    queue = OutputQueue(limit=3 * size)
    assert all(queue.put(_data_frame(k), data=True) for k in range(3))
    assert not queue.put(_data_frame(3), data=True), "a data message that does not fit is dropped whole"
    ack = codec.goto_config()  # any reply frame
    assert queue.put(ack, data=False), "a reply is queued however full the queue is"
    first = queue.chunk(size + 2)
    assert first == _data_frame(0), "a chunk ends at a frame boundary"
    queue.written(5)  # the pty took the first 5 bytes of frame 0
    rest = queue.chunk()
    splitter = codec.FrameSplitter()
    frames = splitter.feed(first[:5] + rest)
    assert [f.mid for f in frames] == [MID.MTDATA2] * 3 + [MID.GOTO_CONFIG]
    assert len(queue) == len(rest)


def test_output_queue_drop_data_keeps_the_frame_being_written_and_the_replies() -> None:
    from recorder.emulator import OutputQueue

    queue = OutputQueue()
    for k in range(5):
        queue.put(_data_frame(k), data=True)
    queue.put(codec.goto_config(), data=False)
    queue.put(_data_frame(5), data=True)
    queue.written(7)  # frame 0 is half written
    dropped = queue.drop_data()
    assert dropped == 5 * len(_data_frame(0))
    sent = _data_frame(0)[:7] + queue.chunk()
    frames = codec.FrameSplitter().feed(sent)
    assert [f.mid for f in frames] == [MID.MTDATA2, MID.GOTO_CONFIG]
    assert codec.decode_mtdata2(frames[0].payload)["PacketCounter"] == 0
    queue.drop_data()
    assert queue.chunk() == _data_frame(0)[7:] + codec.goto_config()


def _wait_for_backlog(emu: MtiEmulator, nbytes: int, timeout: float = 30.0) -> None:
    """Until the emulator holds ``nbytes`` the host has not read (a condition, not a time)."""
    end = time.monotonic() + timeout
    while emu.pending_output < nbytes:
        assert time.monotonic() < end, f"the emulator never queued {nbytes} bytes ({emu.pending_output})"
        time.sleep(0.01)


def test_pty_after_a_move_and_a_discard_every_sample_was_measured_at_the_new_place() -> None:
    """Samples queued at the old place when the bar moves never reach the host after the move and its
    discard: an instant move (carry 0) and an immediate Enter store the new place's field."""
    from recorder.driver import connect

    emu = MtiEmulator(EmulatorSettings(cells=10, carry_s=0.0, mag_max_hz=2000, noise_au=0.002))
    path = emu.start()
    try:
        driver, _ = connect(path, baud=2_000_000, rate_hz=2000, mag_max_hz=2000)
        try:
            old = emu.field.field_nav(np.array([emu.bar_x_m]))[0]
            xs = (np.arange(10) + 0.5) * emu.settings.cell_length_m
            far = int(np.argmax(np.linalg.norm(emu.field.field_nav(xs) - old, axis=1))) + 1
            new = emu.field.field_nav(np.array([xs[far - 1]]))[0]
            assert np.linalg.norm(new - old) > 0.05
            _wait_for_backlog(emu, 16384)  # the host reads nothing: old-place samples pile up
            emu.move_to_cell(far)
            driver.discard_input()
            mags = []
            for batch in driver.read_batches(batch_s=0.02):
                mags.append(batch.mag)
                if sum(m.shape[0] for m in mags) >= 400:
                    break
            mag = np.vstack(mags)
            off = np.linalg.norm(mag - new, axis=1)
            assert off.max() < 0.03, f"{int(np.sum(off >= 0.03))} of {mag.shape[0]} samples from elsewhere"
        finally:
            driver.close()
    finally:
        emu.stop()


def test_pty_a_host_that_stopped_reading_reconnects() -> None:
    """Streaming on with no reader until output is dropped, then a new host: the device still answers
    GoToConfig (no frame cut in half swallows the ack; the ack waits behind the queued data)."""
    from recorder.driver import connect

    emu = MtiEmulator(EmulatorSettings(cells=10, mag_max_hz=2000))
    path = emu.start()
    try:
        driver, _ = connect(path, baud=921_600, rate_hz=1000, mag_max_hz=1000)
        driver.close()
        _wait_for_backlog(emu, 65536 - 200)
        dropped = emu.stats.output_dropped_bytes
        end = time.monotonic() + 30.0
        while emu.stats.output_dropped_bytes < dropped + 10_000:  # overflowing for a while
            assert time.monotonic() < end
            time.sleep(0.01)
        driver, _ = connect(path, baud=921_600, rate_hz=1000, mag_max_hz=1000)
        driver.close()
    finally:
        emu.stop()
