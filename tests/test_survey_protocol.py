"""The survey's operator protocol: no cell is ever stored at another cell's place (issue: cells 1-5 held the
fields of cells 2-6 when a scripted survey pressed Enter after a rejected cell).

A fake bar stands in for the MTi: each cell has its own field, and a bar that is being carried shakes the
accelerometer.  A script is a list of (what the operator does to the bar, the line it types).
"""

from __future__ import annotations

import io
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from recorder.survey import run_survey
from sessions import SurveyWriter, load_survey

ROOT = Path(__file__).resolve().parents[1]
N_CELLS = 6


def cell_field(cell: int) -> np.ndarray:
    """A field unlike every other cell's (a.u.)."""
    return np.array([0.1 * cell, 0.3 - 0.02 * cell, -0.5 + 0.01 * cell * cell])


@dataclass
class FakeBar:
    """A driver whose samples come from the cell the bar stands at; ``moving`` shakes the accelerometer."""

    cell: int = 1
    moving: bool = False
    port: str = "fake"
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def discard_input(self) -> None:
        pass

    def read_batches(self, *, batch_s: float = 0.05) -> Iterator[object]:
        while True:
            n = 50
            mag = cell_field(self.cell) + 0.001 * self.rng.standard_normal((n, 3))
            acc = np.array([0.0, 0.0, 9.81]) + (1.0 if self.moving else 0.01) * self.rng.standard_normal(
                (n, 3)
            )
            gyr = (0.3 if self.moving else 0.001) * self.rng.standard_normal((n, 3))
            self.moving = False  # the carry is over after one batch
            yield _Batch(n, mag, acc, gyr)


@dataclass
class _Batch:
    n: int
    mag: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray


class ScriptedInput(io.StringIO):
    """Operator input whose every line first does something to the bar (move it, carry it)."""

    def __init__(self, steps: list[tuple[Callable[[], None], str]]) -> None:
        super().__init__()
        self.steps = list(steps)

    def readline(self, size: int | None = -1) -> str:  # type: ignore[override]
        if not self.steps:
            return ""
        action, line = self.steps.pop(0)
        action()
        return line + "\n"


def survey(tmp_path: Path, steps, *, interactive: bool = False) -> tuple[list[str], str, Path]:
    bar = FakeBar()
    bound = [(lambda a=a: a(bar), line) for a, line in steps]
    out, err = io.StringIO(), io.StringIO()
    path = tmp_path / "s.h5"
    with SurveyWriter(path, n_cells=N_CELLS, cell_length_m=1.5, unit="a.u.") as writer:
        run_survey(
            bar,  # type: ignore[arg-type]
            writer,
            n_samples=100,
            input=ScriptedInput(bound),
            output=out,
            err=err,
            interactive=interactive,
        )
    return out.getvalue().splitlines(), err.getvalue(), path


def carry_to(cell: int) -> Callable[[FakeBar], None]:
    """The bar is carried to ``cell`` and the line is typed while it still moves."""

    def act(bar: FakeBar) -> None:
        bar.cell, bar.moving = cell, True

    return act


def place_at(cell: int) -> Callable[[FakeBar], None]:
    """The bar is at rest at ``cell`` when the line is typed."""

    def act(bar: FakeBar) -> None:
        bar.cell, bar.moving = cell, False

    return act


def stays(bar: FakeBar) -> None:
    bar.moving = False


def assert_every_stored_cell_is_its_own(path: Path) -> list[int]:
    s = load_survey(path)
    stored = [c for c in range(1, N_CELLS + 1) if c not in s.missing_cells]
    for c in stored:
        np.testing.assert_allclose(s.signature_nav[c - 1], cell_field(c), atol=0.002, err_msg=f"cell {c}")
    return stored


def test_enter_after_a_rejected_cell_is_refused_and_nothing_lands_at_the_wrong_place(tmp_path: Path) -> None:
    # docs/recorder.md's coproc loop as it used to be: move the bar on, press Enter, whatever was answered
    steps = [(carry_to(1), "")] + [(place_at(c), "") for c in range(2, N_CELLS + 1)]
    lines, err, path = survey(tmp_path, steps)
    assert len(lines) == N_CELLS  # one answer per input line
    assert lines[0].startswith("cell 1/6 ") and "rejected: sensor moved" in lines[0]
    assert "measure cell 1 again" in lines[0]
    assert all(line.startswith("refused: cell 1/6 was not stored") for line in lines[1:]), lines
    assert assert_every_stored_cell_is_its_own(path) == []
    assert err.strip().splitlines()[-1] == "survey: 0 cell(s) recorded this run, 0/6 done, missing: 1-6"


def test_a_rejected_cell_measured_again_at_its_place_then_the_survey_goes_on(tmp_path: Path) -> None:
    steps = [(carry_to(1), ""), (stays, "r")] + [(place_at(c), "") for c in range(2, N_CELLS + 1)]
    lines, _, path = survey(tmp_path, steps)
    assert "rejected" in lines[0] and lines[1].startswith("cell 1/6 ") and lines[1].endswith(" ok")
    assert [line.split()[1] for line in lines[1:]] == [f"{c}/6" for c in range(1, N_CELLS + 1)]
    assert assert_every_stored_cell_is_its_own(path) == list(range(1, N_CELLS + 1))


def test_naming_another_cell_while_one_is_pending_is_refused(tmp_path: Path) -> None:
    steps = [(carry_to(3), "3"), (place_at(4), "4"), (place_at(3), "3"), (place_at(4), "4")]
    lines, _, path = survey(tmp_path, steps)
    assert "rejected" in lines[0]
    assert lines[1].startswith("refused: cell 3/6 was not stored")
    assert lines[2].startswith("cell 3/6 ") and lines[2].endswith(" ok")
    assert lines[3].startswith("cell 4/6 ") and lines[3].endswith(" ok")
    assert assert_every_stored_cell_is_its_own(path) == [3, 4]


def test_skipping_a_pending_cell_says_so_and_moves_on(tmp_path: Path) -> None:
    steps = [(carry_to(1), ""), (place_at(2), "s"), (stays, "")]
    lines, _, path = survey(tmp_path, steps)
    assert lines[1] == "cell 1/6 skipped"
    assert lines[2].startswith("cell 2/6 ") and lines[2].endswith(" ok")
    assert assert_every_stored_cell_is_its_own(path) == [2]


def test_a_bad_line_gets_its_own_answer_line(tmp_path: Path) -> None:
    lines, _, _ = survey(tmp_path, [(stays, "banana"), (stays, "r"), (stays, "")])
    assert lines[0].startswith("refused: 'banana' is not a command")
    assert lines[1] == "refused: nothing recorded yet to redo"
    assert lines[2].startswith("cell 1/6 ") and lines[2].endswith(" ok")


def test_interactive_enter_redoes_the_pending_cell_whose_prompt_names_it(tmp_path: Path) -> None:
    # warned cell -> "redo (r, default)" answered with Enter -> the prompt names cell 1 again -> Enter
    steps = [(carry_to(1), ""), (stays, ""), (stays, ""), (place_at(2), "")]
    lines, err, path = survey(tmp_path, steps, interactive=True)
    assert "cell 1/6 AGAIN: place the bar at cell 1" in err
    assert assert_every_stored_cell_is_its_own(path) == [1, 2]


@pytest.mark.parametrize("allow", [False, True])
def test_a_survey_ending_with_gaps_says_so_last_and_fails_unless_allowed(tmp_path: Path, allow: bool) -> None:
    from recorder.emulator import EmulatorSettings, MtiEmulator

    emu = MtiEmulator(EmulatorSettings(cells=3, carry_s=0.0, mag_max_hz=1000))
    port = emu.start()
    out = tmp_path / "s.h5"
    cmd = [sys.executable, "-m", "magloc_cli", "survey", "--port", port, "--baud", "921600", "--rate", "1000"]
    cmd += [
        "--mag-max-hz",
        "1000",
        "--cells",
        "3",
        "--cell-length",
        "1.5",
        "--samples",
        "100",
        "--out",
        str(out),
    ]
    try:
        done = subprocess.run(
            cmd + (["--allow-gaps"] if allow else []),
            input="1\nq\n",
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=60,
        )
    finally:
        emu.stop()
    last = done.stderr.strip().splitlines()[-1]
    if allow:
        assert done.returncode == 0, done.stderr
        assert last.endswith("1/3 done, missing: 2-3")
    else:
        assert done.returncode == 2, done.stderr
        assert last.startswith("magloc survey: error: 2 of 3 cells missing (2-3)") and str(out) in last
    assert load_survey(out).missing_cells == [2, 3]  # the recorded cell is kept either way


def test_an_implausible_cell_length_is_warned_about(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "magloc_cli", "simulate", "survey", "--cells", "5", "--cell-length", "150"]
        + ["--out", str(tmp_path / "s.h5")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "warning: a cell length of 150 m is outside the plausible" in done.stderr
    assert "centimetres" in done.stderr


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_an_interrupted_progress_bar_leaves_the_summary_its_own_line(tmp_path: Path) -> None:
    class Interrupting(FakeBar):
        def read_batches(self, *, batch_s: float = 0.05) -> Iterator[object]:
            batches = super().read_batches(batch_s=batch_s)
            yield next(batches)  # half of the cell's samples, then Ctrl-C
            raise KeyboardInterrupt

    err = _Tty()
    with SurveyWriter(tmp_path / "s.h5", n_cells=N_CELLS, cell_length_m=1.5) as writer:
        with pytest.raises(KeyboardInterrupt):
            run_survey(
                Interrupting(),  # type: ignore[arg-type]
                writer,
                n_samples=100,
                input=ScriptedInput([(lambda: None, "")]),
                output=io.StringIO(),
                err=err,
                interactive=False,
            )
    lines = err.getvalue().split("\n")
    assert lines[-2] == "survey: 0 cell(s) recorded this run, 0/6 done, missing: 1-6", lines
    assert lines[-3].endswith("50/100")  # the bar, ended by its own newline
