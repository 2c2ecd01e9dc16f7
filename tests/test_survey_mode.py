"""Survey mode without a device: a fake driver feeds ``run_survey`` so its dialogue can be checked quickly."""

from __future__ import annotations

import io
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from recorder.errors import DeviceTimeout
from recorder.survey import SurveyThresholds, run_survey
from sessions import SurveyWriter, load_survey


class FakeDriver:
    """Streams still samples whose field depends on the attempt; ``short`` attempts stop after 10."""

    port = "fake"

    def __init__(self, short: set[int] = frozenset(), interrupt_at: int | None = None, silent: bool = False):
        self.attempt = 0
        self.short = short
        self.interrupt_at = interrupt_at
        self.silent = silent

    def discard_input(self) -> None:
        pass

    def read_batches(self, *, batch_s: float = 0.05):
        self.attempt += 1
        if self.attempt == self.interrupt_at:
            raise KeyboardInterrupt
        rng = np.random.default_rng(self.attempt)
        sent = 0
        while True:
            n = 0 if self.silent or (self.attempt in self.short and sent >= 10) else 10
            sent += n
            mag = np.full((n, 3), 0.1 * self.attempt) + rng.normal(0, 1e-4, (n, 3))
            yield SimpleNamespace(n=n, mag=mag, acc=np.zeros((n, 3)), gyr=np.zeros((n, 3)))


def _run(tmp_path: Path, lines: str, driver: FakeDriver, n_cells: int = 3, **kw):
    writer = SurveyWriter(tmp_path / "s.h5", n_cells=n_cells, cell_length_m=1.0)
    out, err = io.StringIO(), io.StringIO()
    with writer:
        done = run_survey(
            driver,
            writer,
            n_samples=20,
            input=io.StringIO(lines),
            output=out,
            err=err,
            interactive=False,
            thresholds=SurveyThresholds(sample_timeout_s=0.1),
            mag_rate_hz=1e6,
            **kw,
        )
    return done, out.getvalue(), err.getvalue()


def test_a_cell_short_of_samples_is_not_stored_and_is_measured_again(tmp_path: Path) -> None:
    # Enter after the short cell is refused (the script may have moved the bar on); r measures it again
    done, out, err = _run(tmp_path, "\n\n\nr\n\n", FakeDriver(short={2}))
    assert done == 3
    lines = out.splitlines()
    assert lines[1].startswith("cell 2/3 short: fake: only 10 of 20 magnetometer samples for cell 2")
    assert lines[1].endswith("not stored; measure cell 2 again: r or 2 with the bar at cell 2, s skips it")
    assert lines[2].startswith("refused: cell 2/3 was not stored")
    assert [ln.split()[1] for ln in lines] == ["1/3", "2/3", "cell", "2/3", "3/3"]
    survey = load_survey(tmp_path / "s.h5")
    np.testing.assert_allclose(survey.signature_nav[:, 0], [0.1, 0.3, 0.4], atol=1e-3)  # attempt 2 dropped


def test_no_sample_at_all_is_a_device_problem_and_keeps_the_cells_done(tmp_path: Path) -> None:
    driver = FakeDriver()
    _run(tmp_path, "\n", driver, n_cells=2)
    driver.silent = True
    with pytest.raises(DeviceTimeout, match="only 0 of 20"):
        _run(tmp_path, "\n", driver, n_cells=2)
    assert load_survey(tmp_path / "s.h5").missing_cells == [2]


def test_a_complete_survey_measures_a_named_cell_again_and_says_it_replaced_it(tmp_path: Path) -> None:
    _run(tmp_path, "\n\n\n", FakeDriver())
    done, out, err = _run(tmp_path, "2\n", FakeDriver(), n_cells=3)
    assert "survey complete: all 3 cells are recorded; a cell number measures that cell again" in err
    assert done == 1 and out.startswith("cell 2/3 ") and out.rstrip().endswith("ok (replaced)")
    assert load_survey(tmp_path / "s.h5").signature_nav[1, 0] == pytest.approx(0.1, abs=1e-3)
    assert "survey: 1 cell(s) recorded this run, 3/3 done" in err


def test_keep_is_not_a_main_prompt_command(tmp_path: Path) -> None:
    done, out, err = _run(tmp_path, "k\n\n", FakeDriver(), n_cells=1)
    lines = out.splitlines()
    assert lines[0] == "refused: k (keep) only answers the question after a warned cell"
    assert done == 1 and len(lines) == 2 and lines[1].startswith("cell 1/1 ")


def test_the_summary_is_printed_when_interrupted(tmp_path: Path) -> None:
    writer = SurveyWriter(tmp_path / "s.h5", n_cells=3, cell_length_m=1.0)
    err = io.StringIO()
    with writer, pytest.raises(KeyboardInterrupt):
        run_survey(
            FakeDriver(interrupt_at=2),
            writer,
            n_samples=20,
            input=io.StringIO("\n\n\n"),
            output=io.StringIO(),
            err=err,
            interactive=False,
            thresholds=SurveyThresholds(sample_timeout_s=0.1),
            mag_rate_hz=1e6,
        )
    assert "survey: 1 cell(s) recorded this run, 1/3 done, missing: 2-3" in err.getvalue()
    assert load_survey(tmp_path / "s.h5").missing_cells == [2, 3]


def test_walk_labels_refuse_a_key_given_twice_or_without_a_value() -> None:
    from recorder.record_cli import parse_labels
    from sessions.cli_values import OptionError

    assert parse_labels(["person=alice", "route=1-20", "left the door open"]) == {
        "person": "alice",
        "route": "1-20",
        "note": "left the door open",
    }
    with pytest.raises(OptionError, match="--label person given twice \\('alice' and 'carol'\\)"):
        parse_labels(["person=alice", "person=carol"])
    with pytest.raises(OptionError, match="--label person= has no value"):
        parse_labels(["person= "])
