"""Faults during recording: junk, bad checksums, drops, a stall, a vanished device, SIGKILL, bad ports."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from recorder.emulator import EmulatorSettings, MtiEmulator
from sessions import load_survey, load_walk
from sessions.mcap_walk import mcap_is_finished

ROOT = Path(__file__).resolve().parents[1]
DISPATCH = (
    "import importlib.util, sys, magloc_cli\n"
    "magloc_cli._PACKAGES = tuple(p for p in magloc_cli._PACKAGES if importlib.util.find_spec(p + '.cli'))\n"
)
MAGLOC = [sys.executable, "-c", DISPATCH + "sys.exit(magloc_cli.main())"]


def magloc(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*MAGLOC, *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def summary_of(stdout: str) -> dict[str, str]:
    return dict(line.split(None, 1) for line in stdout.strip().splitlines() if " " in line)


@pytest.fixture
def emulate() -> Iterator:
    """``magloc emulate`` in a subprocess; yields a function returning (process, pty path)."""
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> tuple[subprocess.Popen, str]:
        proc = subprocess.Popen(
            [*MAGLOC, "emulate", "--cells", "10", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        procs.append(proc)
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/"), proc.stderr.read() if proc.stderr else ""
        return proc, path

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def test_emulate_prints_its_pty_and_stops_on_sigterm(emulate) -> None:
    proc, path = emulate()
    assert os.path.exists(path)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "data messages" in err


def test_junk_bad_checksums_and_drops_are_counted_and_logged(emulate, tmp_path: Path) -> None:
    _, path = emulate("--junk-every", "9", "--bad-checksum-every", "11", "--drop-every", "17")
    out = tmp_path / "w.mcap"
    done = magloc(
        "walk", "--port", path, "--out", str(out), "--duration", "1.5", "--rate", "200", "--baud", "460800"
    )
    assert done.returncode == 0, done.stderr
    s = summary_of(done.stdout)
    assert int(s["checksum"].split()[-1]) > 0  # "checksum errors N"
    assert int(s["resyncs"]) > 0 and int(s["bytes"].split()[-1]) > 0
    gaps, missing = int(s["gaps"].split()[0]), int(s["gaps"].split("(")[1].split()[0])
    assert gaps > 0 and missing >= gaps
    walk = load_walk(out)
    assert walk.gaps.shape[0] == gaps and int(walk.gaps[:, 1].sum()) == missing
    # the device time still advances steadily across the gaps: one step of 5 ticks per packet at 200 Hz
    steps = np.round(np.diff(walk.time_s) * 200).astype(int)
    expected = np.ones_like(steps)
    expected[walk.gaps[:, 0] - 1] += walk.gaps[:, 1]
    np.testing.assert_array_equal(steps, expected)
    assert set(walk.gaps[:, 1]) <= {1, 2}


def test_stall_is_reported_and_nothing_is_lost(emulate, tmp_path: Path) -> None:
    _, path = emulate("--stall-at", "0.5", "--stall-for", "0.8")
    out = tmp_path / "w.mcap"
    done = magloc("walk", "--port", path, "--out", str(out), "--duration", "2.0")
    assert done.returncode == 0, done.stderr
    s = summary_of(done.stdout)
    assert s["stalls"].startswith("1 ")
    walk = load_walk(out)
    assert walk.gaps.shape == (0, 2)
    np.testing.assert_allclose(np.diff(walk.time_s), 0.01, atol=1e-9)


def test_vanished_device_keeps_the_file_and_fails_with_one_line(emulate, tmp_path: Path) -> None:
    _, path = emulate("--vanish-after", "1.0")
    out = tmp_path / "w.mcap"
    done = magloc("walk", "--port", path, "--out", str(out), "--duration", "10")
    assert done.returncode == 2
    errors = [ln for ln in done.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and errors[0].startswith("magloc walk: error:") and "vanished" in errors[0]
    assert "Traceback" not in done.stderr
    s = summary_of(done.stdout)
    assert s["ended"] == "by vanished"
    assert mcap_is_finished(out)
    walk = load_walk(out)
    assert walk.n_samples == int(s["samples"]) and 80 <= walk.n_samples <= 110


def test_device_vanishing_while_the_survey_waits_for_enter_is_one_line(emulate, tmp_path: Path) -> None:
    emu_proc, path = emulate("--vanish-after", "1.0")
    out = tmp_path / "s.h5"
    proc = subprocess.Popen(
        [*MAGLOC, "survey", "--port", path, "--cells", "6", "--cell-length", "1.5", "--samples", "50"]
        + ["--out", str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    # the device is gone before the operator presses Enter: the survey has connected (its first line)
    # and the emulator has closed its pty and exited (1 s after the first GoToMeasurement)
    assert proc.stderr is not None
    first = proc.stderr.readline()
    assert first.startswith("survey: "), first
    emu_proc.wait(timeout=60)
    _, rest = proc.communicate("\n", timeout=60)
    err = first + rest
    assert proc.returncode == 2, err
    assert "Traceback" not in err
    errors = [ln for ln in err.splitlines() if "error" in ln]
    assert len(errors) == 1 and errors[0].startswith("magloc survey: error:") and "vanished" in errors[0]


def test_sigkill_during_a_walk_loses_at_most_about_one_second(tmp_path: Path) -> None:
    emu = MtiEmulator(EmulatorSettings(cells=10))
    path = emu.start()
    out = tmp_path / "killed.mcap"
    try:
        proc = subprocess.Popen(
            [*MAGLOC, "walk", "--port", path, "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert proc.stderr is not None
        assert "recording" in proc.stderr.readline()
        time.sleep(2.5)
        first = emu._first_measurement
        os.kill(proc.pid, signal.SIGKILL)
        killed_at = time.monotonic()
        proc.wait(timeout=10)
    finally:
        emu.stop()
    assert first is not None
    assert not mcap_is_finished(out)
    walk = load_walk(out)  # recovered on open
    streamed_s = killed_at - first
    assert walk.duration_s >= streamed_s - 1.0 - 0.5  # one flush interval + scheduling slack
    fixed = tmp_path / "fixed.mcap"
    done = magloc("recover", str(out), "--out", str(fixed))
    assert done.returncode == 0 and "was unfinished" in done.stdout
    assert load_walk(fixed).n_samples == walk.n_samples


def test_sigkill_during_a_survey_then_resume(tmp_path: Path) -> None:
    settings = EmulatorSettings(cells=6, carry_s=0.0, mag_max_hz=1000)
    out = tmp_path / "s.h5"
    emu = MtiEmulator(settings)
    path = emu.start()
    args = [
        "survey",
        "--port",
        path,
        "--baud",
        "921600",
        "--rate",
        "1000",
        "--mag-max-hz",
        "1000",
        "--cells",
        "6",
        "--cell-length",
        "1.495",
        "--samples",
        "100",
        "--out",
        str(out),
    ]
    try:
        proc = subprocess.Popen(
            [*MAGLOC, *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert proc.stdin is not None and proc.stdout is not None
        for cell in (1, 2, 3):
            emu.move_to_cell(cell)
            proc.stdin.write("\n")
            proc.stdin.flush()
            assert proc.stdout.readline().startswith(f"cell {cell}/6 ")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        partial = load_survey(out)
        assert partial.missing_cells == [4, 5, 6]
        first_three = partial.signature_nav[:3].copy()
        proc = subprocess.Popen(
            [*MAGLOC, *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert proc.stdin is not None and proc.stdout is not None
        for cell in (4, 5, 6):  # Enter = the first missing cell
            emu.move_to_cell(cell)
            proc.stdin.write("\n")
            proc.stdin.flush()
            assert proc.stdout.readline().startswith(f"cell {cell}/6 ")
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
    finally:
        emu.stop()
    survey = load_survey(out)
    assert survey.missing_cells == []
    np.testing.assert_array_equal(survey.signature_nav[:3], first_three)
    assert "3/6 cells done" in err


def test_survey_rejects_a_cell_recorded_while_the_bar_moves(tmp_path: Path) -> None:
    # carried for a minute: the survey's one try sees the motion however long it takes to start
    emu = MtiEmulator(EmulatorSettings(cells=4, carry_s=60.0, mag_max_hz=1000))
    path = emu.start()
    try:
        emu.move_to_cell(3)
        proc = subprocess.Popen(
            [
                *MAGLOC,
                "survey",
                "--port",
                path,
                "--baud",
                "921600",
                "--rate",
                "1000",
                "--mag-max-hz",
                "1000",
                "--cells",
                "4",
                "--cell-length",
                "1.495",
                "--samples",
                "100",
                "--out",
                str(tmp_path / "s.h5"),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        out, err = proc.communicate("3\nq\n", timeout=30)
    finally:
        emu.stop()
    assert "rejected: sensor moved" in out and "warning: cell 3: sensor moved" in err
    assert load_survey(tmp_path / "s.h5").missing_cells == [1, 2, 3, 4]


def _one_error_line(done: subprocess.CompletedProcess, command: str, text: str) -> None:
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"magloc {command}: error:") and text in lines[0], lines[0]


def test_wrong_port_is_one_line(tmp_path: Path) -> None:
    done = magloc("walk", "--port", "/dev/no-such-mti", "--out", str(tmp_path / "w.mcap"))
    _one_error_line(done, "walk", "no such serial port")
    done = magloc(
        "survey",
        "--port",
        "/dev/no-such-mti",
        "--cells",
        "3",
        "--cell-length",
        "1",
        "--out",
        str(tmp_path / "s.h5"),
    )
    _one_error_line(done, "survey", "no such serial port")


def test_busy_port_is_one_line(tmp_path: Path) -> None:
    import serial

    emu = MtiEmulator(EmulatorSettings(cells=4))
    path = emu.start()
    try:
        with serial.Serial(path, exclusive=True):
            done = magloc("walk", "--port", path, "--out", str(tmp_path / "w.mcap"))
    finally:
        emu.stop()
    _one_error_line(done, "walk", "busy")


def test_no_permission_is_one_line(tmp_path: Path) -> None:
    emu = MtiEmulator(EmulatorSettings(cells=4))
    path = emu.start()
    os.chmod(path, 0)
    script = DISPATCH + textwrap.dedent(
        """
        import os
        magloc_cli.build_parser()  # import everything while the interpreter is readable
        import recorder.driver, recorder.walklog, sessions.mcap_walk
        if os.getuid() == 0:  # root ignores file modes: drop to nobody
            os.setgid(65534)
            os.setuid(65534)
        sys.exit(magloc_cli.main())
        """
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", script, "walk", "--port", path, "--out", "/tmp/never.mcap"],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=60,
        )
    finally:
        emu.stop()
    _one_error_line(done, "walk", "permission denied")


def test_device_that_never_answers_is_one_line(emulate, tmp_path: Path) -> None:
    _, path = emulate("--silent")
    done = magloc("walk", "--port", path, "--out", str(tmp_path / "w.mcap"), "--timeout", "0.1")
    _one_error_line(done, "walk", "never answered GoToConfig")


def test_ctrl_c_during_the_walk_handshake_ends_at_once(tmp_path: Path) -> None:
    from recorder.emulator import Faults

    emu = MtiEmulator(EmulatorSettings(cells=10, faults=Faults(silent=True)))
    path = emu.start()  # the handshake would retry for 4 x 3 s and more
    try:
        proc = subprocess.Popen(
            [*MAGLOC, "walk", "--port", path, "--out", str(tmp_path / "w.mcap"), "--timeout", "3"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        deadline = time.monotonic() + 60
        while emu.stats.bytes_received == 0 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)  # until the walk sends its first GoToConfig: it is in the handshake
        assert emu.stats.bytes_received > 0, proc.communicate(timeout=10)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=8)  # well before the handshake gives up
    finally:
        emu.stop()
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == "magloc walk: interrupted", err
    assert not (tmp_path / "w.mcap").exists()


def test_ctrl_c_while_the_packages_import_is_one_line(monkeypatch, capsys) -> None:
    import importlib

    import magloc_cli

    def interrupted(name: str, package: str | None = None) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib, "import_module", interrupted)
    assert magloc_cli.main(["-v", "walk", "--port", "/dev/null"]) == 130
    captured = capsys.readouterr()
    assert captured.err == "magloc walk: interrupted\n" and captured.out == ""


def test_too_fast_for_the_baud_rate_is_one_line(tmp_path: Path) -> None:
    done = magloc("walk", "--port", "/dev/null", "--rate", "400", "--out", str(tmp_path / "w.mcap"))
    _one_error_line(done, "walk", "--baud 460800")


def test_recover_and_convert_garbage_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 50)
    _one_error_line(magloc("recover", str(bad)), "recover", str(bad))
    _one_error_line(magloc("convert", str(bad), "--out", str(tmp_path / "x.h5")), "convert", str(bad))
