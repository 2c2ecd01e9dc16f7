"""Benchmark of live recording: the emulator in a subprocess, the recorder (driver + MCAP writer) here.

``python -m recorder.bench_record`` prints the figures for 400 Hz at 921 600 baud and 2000 Hz at
2 000 000 baud (baud on a pseudo-terminal is nominal).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_DISPATCH = (
    "import importlib.util, sys, magloc_cli\n"
    "magloc_cli._PACKAGES = tuple(p for p in magloc_cli._PACKAGES if importlib.util.find_spec(p + '.cli'))\n"
    "sys.exit(magloc_cli.main())"
)


def bench_record(rate_hz: int = 400, seconds: float = 5.0, baud: int = 921_600) -> dict[str, float]:
    """Record ``seconds`` of the emulator at ``rate_hz`` and measure losses and the recorder's CPU use.

    Returns
    -------
    dict
        ``rate_hz``; ``samples`` written; ``dropped`` packets (PacketCounter gaps, including frames lost
        to bad checksums); ``cpu_pct_of_one_core``: process CPU time of the recording (driver, decoding
        and MCAP writing; the emulator runs in another process) over the wall time, in percent;
        ``measured_rate_hz`` from the device clock.
    """
    from .driver import connect
    from .walklog import record_walk

    emulator = subprocess.Popen(
        [sys.executable, "-c", _DISPATCH, "emulate", "--cells", "20", "--mag-max-hz", "100"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        cwd=ROOT,
    )
    try:
        assert emulator.stdout is not None  # noqa: S101 - Popen(stdout=PIPE) invariant
        port = emulator.stdout.readline().strip()
        driver, _ = connect(port, baud=baud, rate_hz=rate_hz)
        with tempfile.TemporaryDirectory() as tmp:
            cpu0, wall0 = time.process_time(), time.monotonic()
            summary = record_walk(
                driver,
                os.path.join(tmp, "bench.mcap"),
                rate_hz=rate_hz,
                labels={},
                duration_s=seconds,
                stop=threading.Event(),
            )
            cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        driver.close()
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=10)
    return {
        "rate_hz": rate_hz,
        "samples": summary.samples,
        "dropped": summary.packets_missing,
        "cpu_pct_of_one_core": round(100.0 * cpu / wall, 1),
        "measured_rate_hz": round(summary.rate_hz, 2),
    }


def main() -> None:
    for rate, baud in ((400, 921_600), (2000, 2_000_000)):
        print(json.dumps(bench_record(rate, 5.0, baud)), flush=True)


if __name__ == "__main__":
    main()
