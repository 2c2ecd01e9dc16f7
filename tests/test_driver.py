"""The MTi driver against the emulator over a real pseudo-terminal, and its port errors."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from recorder.driver import MtiDriver, OutputConfigError, check_throughput, connect
from recorder.emulator import EmulatorSettings, Faults, MtiEmulator
from recorder.errors import DeviceError, DeviceTimeout, PortError
from recorder.protocol import FREQ_MAX, MID

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def emulator() -> Iterator:
    made: list[MtiEmulator] = []

    def make(**kw: object) -> MtiEmulator:
        emu = MtiEmulator(EmulatorSettings(cells=10, **kw))  # type: ignore[arg-type]
        emu.start()
        made.append(emu)
        return emu

    yield make
    for emu in made:
        emu.stop()


def _take(driver: MtiDriver, n: int) -> list:
    batches, have = [], 0
    for batch in driver.read_batches(batch_s=0.02):
        batches.append(batch)
        have += batch.n
        if have >= n:
            return batches
    return batches


def test_handshake_info_output_echo_and_measurement(emulator) -> None:
    emu = emulator()
    with MtiDriver(emu.slave_path, timeout_s=0.5) as driver:
        driver.go_to_config()
        info = driver.device_info()
        assert info.device_id == 0x03600A3E and info.product_code == "MTi-30-2A5G4"
        assert info.firmware.startswith("1.8.2") and info.hardware == "2.0"
        assert info.configuration.device_id == 0x03600A3E
        echo = driver.configure_output(200)
        assert echo == [
            (0x1020, FREQ_MAX),
            (0x1060, FREQ_MAX),
            (0x4020, 200),
            (0x8020, 200),
            (0xC020, 100),
            (0xE020, FREQ_MAX),
        ]
        driver.go_to_measurement()
        batches = _take(driver, 100)
    ticks = np.concatenate([b.ticks for b in batches])
    counter = np.concatenate([b.packet_counter for b in batches])
    assert set(np.diff(ticks)) == {50} and set(np.diff(counter) % 65536) == {1}
    mag = np.concatenate([b.mag for b in batches])
    assert 0.4 < np.isfinite(mag[:, 0]).mean() < 0.6  # mag at 100 Hz of 200
    acc = np.concatenate([b.acc for b in batches])
    np.testing.assert_allclose(acc.mean(axis=0), [0, 0, 9.81], atol=0.05)
    assert driver.stats.checksum_errors == 0 and driver.stats.packet_gaps == 0


def test_baud_change_the_documented_way(emulator) -> None:
    emu = emulator()
    with MtiDriver(emu.slave_path, timeout_s=0.5) as driver:
        driver.go_to_config()
        assert driver.baudrate() == 115_200
        driver.change_baudrate(921_600)
        assert driver.baud == 921_600 and driver.baudrate() == 921_600
        assert emu.baud == 921_600 and emu.stats.resets == 1
        driver.configure_output(400)
        driver.go_to_measurement()
        assert sum(b.n for b in _take(driver, 50)) >= 50


def test_wrong_baud_rate_is_a_timeout(emulator) -> None:
    emu = emulator(baud=921_600)
    with MtiDriver(
        emu.slave_path, baud=115_200, timeout_s=0.1, goto_config_tries=2, resets=1, wakeup_timeout_s=0.3
    ) as driver:
        with pytest.raises(DeviceTimeout, match="115200 baud"):
            driver.go_to_config()


def test_connect_finds_a_factory_device_and_switches_its_baud(emulator) -> None:
    emu = emulator()
    driver, info = connect(emu.slave_path, baud=921_600, rate_hz=400, timeout_s=0.3)
    try:
        assert emu.baud == 921_600 and driver.rate_hz == 400
        assert sum(b.n for b in _take(driver, 40)) >= 40
    finally:
        driver.close()


def test_error_reply_becomes_device_error(emulator) -> None:
    from recorder import codec

    emu = emulator()
    with MtiDriver(emu.slave_path) as driver:
        driver.go_to_config()
        with pytest.raises(DeviceError) as info:
            driver.request(codec.build_frame(MID.REQ_BAUDRATE, b"\x77"), MID.REQ_BAUDRATE_ACK)
    assert info.value.code == 0x20 and info.value.meaning == "baud rate out of range"
    assert "0x20" in str(info.value)


def test_device_that_never_answers_times_out_quickly(emulator) -> None:
    emu = emulator(faults=Faults(silent=True))
    driver = MtiDriver(emu.slave_path, timeout_s=0.05, goto_config_tries=2, resets=1, wakeup_timeout_s=0.1)
    with driver, pytest.raises(DeviceTimeout, match="never answered GoToConfig"):
        driver.go_to_config()


def test_goto_config_ignored_until_reset(emulator) -> None:
    emu = emulator(faults=Faults(ignore_goto_config=True))
    with MtiDriver(emu.slave_path, timeout_s=0.1, goto_config_tries=2, resets=1) as driver:
        driver.go_to_config()
        assert emu.stats.resets == 1
        assert driver.device_info().product_code == "MTi-30-2A5G4"


def test_legacy_device_is_configured_for_mtdata(emulator) -> None:
    emu = emulator(legacy=True)
    with MtiDriver(emu.slave_path) as driver:
        driver.go_to_config()
        driver.configure_output(200)
        assert driver.legacy and driver.rate_hz == 200
        driver.go_to_measurement()
        batches = _take(driver, 60)
    ticks = np.concatenate([b.ticks for b in batches])
    assert set(np.diff(ticks)) == {50}  # from the sample counter at 200 Hz
    mag = np.concatenate([b.mag for b in batches])
    assert np.all(np.isfinite(mag))


def test_sample_time_fine_wrap_keeps_time_monotonic(emulator) -> None:
    emu = emulator(clock_start_ticks=864_000_000 - 3_000)  # wraps 0.3 s after start
    with MtiDriver(emu.slave_path) as driver:
        driver.go_to_config()
        driver.configure_output(400)
        driver.go_to_measurement()
        batches = _take(driver, 400)
    raw = np.concatenate([b.sample_time_fine for b in batches])
    ticks = np.concatenate([b.ticks for b in batches])
    assert np.any(np.diff(raw) < 0), "the raw clock wrapped"
    assert set(np.diff(ticks)) == {25}


def test_packet_gaps_and_checksum_errors_are_counted(emulator) -> None:
    emu = emulator(faults=Faults(drop_every=20, bad_checksum_every=13, junk_every=7))
    with MtiDriver(emu.slave_path) as driver:
        driver.go_to_config()
        driver.configure_output(400)
        driver.go_to_measurement()
        batches = _take(driver, 400)
        stats = driver.stats
    got = sum(b.n for b in batches)
    assert stats.checksum_errors > 0 and stats.bytes_skipped > 0 and stats.resyncs > 0
    # every missing packet is either dropped by the device or lost to a bad checksum
    assert stats.packets_missing > 0
    counters = np.concatenate([b.packet_counter for b in batches])
    assert stats.packets_missing == (counters[-1] - counters[0]) % 65536 + 1 - got


def test_vanished_device_returns_what_was_read_then_port_error(emulator) -> None:
    emu = emulator(faults=Faults(vanish_after_s=0.3))
    got = 0
    with MtiDriver(emu.slave_path) as driver:
        driver.go_to_config()
        driver.configure_output(100)
        driver.go_to_measurement()
        with pytest.raises(PortError, match="vanished"):
            for batch in driver.read_batches():
                got += batch.n
    assert got >= 20


def test_pyserial_url_works_and_an_echo_is_not_an_answer() -> None:
    with MtiDriver("loop://", timeout_s=0.05, goto_config_tries=1, resets=1, wakeup_timeout_s=0.05) as driver:
        with pytest.raises(DeviceTimeout):
            driver.go_to_config()


def test_missing_port() -> None:
    with pytest.raises(PortError, match="no such serial port"):
        MtiDriver("/dev/does-not-exist-magloc").open()


def test_busy_port(emulator) -> None:
    emu = emulator()
    with MtiDriver(emu.slave_path), pytest.raises(PortError, match="busy"):
        MtiDriver(emu.slave_path).open()


def test_not_a_serial_port(tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    with pytest.raises(PortError, match="not a serial port"):
        MtiDriver(str(plain)).open()


_AS_NOBODY = textwrap.dedent(
    """
    import os, sys
    from recorder.driver import MtiDriver  # import first: the interpreter may live where nobody can read
    from recorder.errors import PortError
    if os.getuid() == 0:  # root ignores file modes: drop to nobody
        os.setgid(65534)
        os.setuid(65534)
    try:
        MtiDriver(sys.argv[1]).open()
    except PortError as exc:
        print(exc)
    """
)


def test_no_permission(emulator) -> None:
    emu = emulator()
    os.chmod(emu.slave_path, 0)
    out = subprocess.run(
        [sys.executable, "-c", _AS_NOBODY, emu.slave_path],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=30,
    )
    assert "permission denied" in out.stdout, out.stderr


def test_throughput_check() -> None:
    check_throughput(100, 115_200)
    with pytest.raises(OutputConfigError, match="--baud 460800"):
        check_throughput(400, 115_200)


def test_a_reply_behind_a_frame_cut_short_is_found() -> None:
    """A frame whose tail was lost (a buffer overflowed) swallows the ack behind it, and a device in Config
    sends nothing more to complete it: when the line goes quiet the driver gives the cut frame up."""
    from recorder import codec

    cut = codec.mtdata2_frame([(0x1020, 7), (0xC020, (0.1, 0.2, 0.3))])[:9]
    with MtiDriver("loop://", timeout_s=0.2) as driver:
        driver.serial.write(cut + codec.build_frame(MID.GOTO_CONFIG_ACK))
        assert driver.wait_for({MID.GOTO_CONFIG_ACK}).mid == MID.GOTO_CONFIG_ACK
