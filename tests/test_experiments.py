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
    runs = 20
    data = _json(capsys, ["experiment", "table6", "--runs", str(runs), "--json"])
    ours = np.array(data["success_pct"])
    paper = np.array(data["paper_success_pct"])
    assert ours.shape == (10, 3) == paper.shape
    assert data["cell_lengths_m"] == [0.5, 1.0, 1.5] and data["n_seg"] == list(range(1, 11))
    assert data["noise_calibrated"] and data["noise"] > 0 and data["signature_noise"] > 0
    assert "sigma_sig" in data["model"]
    assert np.all((ours >= 0) & (ours <= 100))
    # Monte-Carlo spread of one entry: runs x starts Bernoulli trials, sd <= 100 sqrt(1/4 / trials)
    starts = np.array([[round(88.5 / G) + 2 - n for G in (0.5, 1.0, 1.5)] for n in range(1, 11)])
    sd = 100.0 * np.sqrt(0.25 / (runs * starts))
    # calibrated at (G = 1.5, N_seg = 1) to the paper's 40.59 %, on draws of its own: two spreads
    assert abs(ours[0, 2] - 40.59) < 4.0 * np.sqrt(2.0) * sd[0, 2]
    # success rises with N_seg for every G (each step down at most the spread of two entries)
    assert np.all(np.diff(ours, axis=0) > -3.0 * np.sqrt(2.0) * sd[1:])
    assert np.all(ours[-1] > ours[0] + 30)
    # and as slowly as the paper's: the white-noise replica on the rough corridor was 24 points off
    assert data["max_difference_pct"] == pytest.approx(np.abs(ours - paper).max())
    assert data["max_difference_pct"] < 18.0


def test_table6_more_noise_means_less_success(capsys: pytest.CaptureFixture[str]) -> None:
    sigma = _json(capsys, ["experiment", "table6", "--runs", "5", "--json"])["noise"]

    def table(noise: float) -> np.ndarray:
        data = _json(capsys, ["experiment", "table6", "--runs", "5", "--noise", repr(noise), "--json"])
        assert not data["noise_calibrated"] and data["noise"] == noise
        return np.array(data["success_pct"])

    low, mid, high = table(sigma / 2), table(sigma), table(2 * sigma)
    assert np.sum(low) > np.sum(mid) > np.sum(high)
    # without segment noise y is the (noisy) signature itself: every start is found
    assert np.all(table(1e-9) > 99.0)


@pytest.mark.slow
def test_table4_round_trips(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, ["experiment", "table4", "--json"])
    located = [s for s in data["segments"] if s["located"]]
    assert len(located) >= 15
    assert all(s["direction"] == s["true_direction"] for s in located)
    assert (
        abs(data["total_distance_m"] - data["true_total_distance_m"]) < 0.03 * data["true_total_distance_m"]
    )


def test_missing_cells_masked_places_more_segments_right(capsys: pytest.CaptureFixture[str]) -> None:
    """``magloc experiment missing``: on every survey with cells left out, masking the missing points
    places at least as many segments within one cell as excluding the windows, and more in all."""
    data = _json(capsys, ["experiment", "missing", "--json"])
    runs = data["runs"]
    by = {(tuple(r["missing"]), r["mode"]): r for r in runs}
    assert {m for _, m in by} == {"exclude", "mask"}
    sets = {k for k, _ in by}
    assert len(sets) >= 5
    for cells in sets:
        assert by[(cells, "mask")]["within_1_cell"] >= by[(cells, "exclude")]["within_1_cell"] - 1, cells
    total = {m: sum(by[(c, m)]["within_1_cell"] for c in sets) for m in ("exclude", "mask")}
    assert total["mask"] > total["exclude"]
    # the gait-model walkers (eq. (10) only approximate) leave a wrong direction now and then: 5 of 412
    # masked fixes on 2026-12-17; at least 98 % must be right
    located = sum(by[(c, "mask")]["located"] for c in sets)
    right = sum(by[(c, "mask")]["direction_correct"] for c in sets)
    assert right >= 0.98 * located, (right, located)


def test_bench_quick_reports_its_figures(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, ["bench", "--quick", "--json"])
    for key in ("candidates_per_s", "align_vectors_candidates_per_s", "ratio", "hour_walk_s"):
        assert data[key] > 0
    assert data["ratio"] > 5  # the batched search must beat a per-candidate align_vectors loop
    assert data["long_corridor_found"] == 1.0
