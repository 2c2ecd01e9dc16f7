"""The experiment and bench commands: their JSON shapes, and the figures behaving as they must."""

from __future__ import annotations

import json

import numpy as np
import pytest

import magloc_cli


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert magloc_cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # exactly one JSON object
    return json.loads(out)


def test_table6_shape_calibration_and_rise(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, ["experiment", "table6", "--runs", "10", "--json"])
    ours = np.array(data["success_pct"])
    assert ours.shape == (10, 3) == np.array(data["paper_success_pct"]).shape
    assert data["cell_lengths_m"] == [0.5, 1.0, 1.5] and data["n_seg"] == list(range(1, 11))
    assert np.all((ours >= 0) & (ours <= 100))
    # calibrated at (G = 1.5, N_seg = 1) to the paper's 40.59 % (10 runs: a few points of spread)
    assert abs(ours[0, 2] - 40.59) < 6.0
    # success rises with N_seg for every G
    assert np.all(ours[-1] > ours[0] + 30)


def test_table6_more_noise_means_less_success(capsys: pytest.CaptureFixture[str]) -> None:
    low = _json(capsys, ["experiment", "table6", "--runs", "5", "--noise", "0.01", "--json"])
    high = _json(capsys, ["experiment", "table6", "--runs", "5", "--noise", "0.04", "--json"])
    assert np.sum(low["success_pct"]) > np.sum(high["success_pct"])


@pytest.mark.slow
def test_table4_round_trips(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, ["experiment", "table4", "--json"])
    located = [s for s in data["segments"] if s["located"]]
    assert len(located) >= 15
    assert all(s["direction"] == s["true_direction"] for s in located)
    assert (
        abs(data["total_distance_m"] - data["true_total_distance_m"]) < 0.03 * data["true_total_distance_m"]
    )


def test_bench_quick_reports_its_figures(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, ["bench", "--quick", "--json"])
    for key in ("candidates_per_s", "align_vectors_candidates_per_s", "ratio", "hour_walk_s"):
        assert data[key] > 0
    assert data["ratio"] > 5  # the batched search must beat a per-candidate align_vectors loop
    assert data["long_corridor_found"] == 1.0
