"""``magloc localize`` and ``magloc evaluate``: JSON schema and types, the text tables, settings from the
command line and config files, and errors as one line on stderr with exit code 2."""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path
from typing import Any

import pytest

import magloc_cli

_BUILD_PARSER = magloc_cli.build_parser


@functools.cache
def _parser() -> argparse.ArgumentParser:
    return _BUILD_PARSER()


@pytest.fixture(autouse=True)
def _parser_built_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """magloc_cli.main as it is, but the dispatcher's parser built once for the module (building it
    takes about a second: localizer/cli.py re-parses the settings source for each option's help)."""
    monkeypatch.setattr(magloc_cli, "build_parser", _parser)


SEGMENT_TYPES: dict[str, tuple[type, ...]] = {
    "index": (int,),
    "t_start_s": (float,),
    "t_end_s": (float,),
    "steps": (int,),
    "distance_m": (float,),
    "located": (bool,),
    "start_cell": (int, type(None)),
    "end_cell": (int, type(None)),
    "direction": (str, type(None)),
    "alpha": (float, type(None)),
    "alpha_hat": (float, type(None)),
    "h": (list, type(None)),
    "h_hat": (list, type(None)),
    "g": (float, type(None)),
    "P": (float, type(None)),
    "rejected_because": (str, type(None)),
}
TOP_TYPES: dict[str, tuple[type, ...]] = {
    "survey": (str,),
    "walk": (str,),
    "n_cells": (int,),
    "cell_length_m": (float,),
    "total_distance_m": (float,),
    "steps": (int,),
    "soft_steps": (int,),
    "segments": (list,),
}
SUMMARY_TYPES: dict[str, tuple[type, ...]] = {
    "segments": (int,),
    "located": (int,),
    "within_1_cell": (int,),
    "within_2_m": (int,),
    "direction_correct": (int,),
    "distance_error_pct": (float, type(None)),
    "alpha_error": (float, type(None)),
    "h_error": (float, type(None)),
}


def _run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = magloc_cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _localize_json(capsys: pytest.CaptureFixture[str], survey: Path, walk: Path, *extra: object) -> Any:
    code, out, err = _run(capsys, "localize", "--survey", survey, walk, "--json", *extra)
    assert code == 0, err
    assert out.endswith("\n") and out.count("\n") == 1  # exactly one JSON object, one line
    return json.loads(out)


def _check_types(obj: dict[str, Any], types: dict[str, tuple[type, ...]]) -> None:
    for key, allowed in types.items():
        assert key in obj, key
        value = obj[key]
        assert isinstance(value, allowed), (key, value)
        if bool not in allowed:
            assert not isinstance(value, bool), key


def test_localize_json_schema(capsys, saved) -> None:
    data = _localize_json(capsys, saved.survey, saved.round_trip)
    _check_types(data, TOP_TYPES)
    assert data["survey"] == "survey.h5" and data["walk"] == "round_trip.h5"
    assert data["n_cells"] == 30 and data["cell_length_m"] == pytest.approx(1.495)
    segments = data["segments"]
    assert len(segments) >= 4
    for i, s in enumerate(segments, start=1):
        _check_types(s, SEGMENT_TYPES)
        assert s["index"] == i
        assert s["t_start_s"] < s["t_end_s"]
        for key in ("h", "h_hat"):
            if s[key] is not None:
                assert len(s[key]) == 3 and all(isinstance(v, float) for v in s[key])
        if s["located"]:
            assert s["rejected_because"] is None
            assert 1 <= s["start_cell"] <= 30 and 1 <= s["end_cell"] <= 30
            assert s["direction"] in ("right", "left")
            assert (s["end_cell"] >= s["start_cell"]) == (s["direction"] == "right")
            assert s["g"] is not None and s["P"] is not None and s["alpha"] is not None
        else:
            assert isinstance(s["rejected_because"], str) and s["rejected_because"]
            assert s["start_cell"] is None and s["end_cell"] is None and s["direction"] is None
    assert sum(s["located"] for s in segments) >= 4
    assert data["total_distance_m"] == pytest.approx(sum(s["distance_m"] for s in segments))
    assert data["steps"] >= sum(s["steps"] for s in segments) > 0
    assert data["soft_steps"] == 0  # the default (belt) profile does not count soft steps


def test_localize_text_table(capsys, saved) -> None:
    code, out, err = _run(capsys, "localize", "--survey", saved.survey, saved.round_trip)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("survey survey.h5: 30 cells of 1.495 m; walk round_trip.h5")
    assert lines[1].split()[:3] == ["seg", "t", "(s)"]
    data = _localize_json(capsys, saved.survey, saved.round_trip)
    rows = lines[2 : 2 + len(data["segments"])]
    for row, s in zip(rows, data["segments"], strict=True):
        cells = f"{s['start_cell']}->{s['end_cell']}" if s["located"] else "?"
        assert row.split()[0] == str(s["index"]) and cells in row.split()
    compact = ", ".join(
        f"{s['start_cell']}({s['distance_m']:.1f})" if s["located"] else f"?({s['distance_m']:.1f})"
        for s in data["segments"]
    )
    assert f"cells (distance): {compact}" in lines
    assert lines[-1].startswith(f"total distance {data['total_distance_m']:.1f} m; located ")


def test_evaluate_json_schema(capsys, saved) -> None:
    code, out, err = _run(
        capsys, "evaluate", "--survey", saved.survey, saved.round_trip, saved.one_way, "--json"
    )
    assert code == 0, err
    assert out.count("\n") == 1
    data = json.loads(out)
    assert list(data) == ["walks"] and len(data["walks"]) == 2
    for entry, name in zip(data["walks"], ("round_trip.h5", "one_way.h5"), strict=True):
        assert entry["walk"] == name
        assert isinstance(entry["segments"], list) and entry["segments"]
        summary = entry["summary"]
        _check_types(summary, SUMMARY_TYPES)
        assert summary["segments"] == len(entry["segments"])
        assert summary["within_1_cell"] == summary["located"]  # the belt profile on these walks
        assert summary["direction_correct"] == summary["located"]
        assert abs(summary["distance_error_pct"]) < 10.0
        assert summary["alpha_error"] < 0.004 and summary["h_error"] < 0.12
        for s in entry["segments"]:
            assert {
                "index",
                "located",
                "start_cell",
                "true_start_cell",
                "direction",
                "true_direction",
            } <= set(s)


def test_evaluate_text_table(capsys, saved) -> None:
    code, out, err = _run(capsys, "evaluate", "--survey", saved.survey, saved.one_way)
    assert code == 0, err
    assert out.splitlines()[0].startswith("walk one_way.h5:")
    assert "summary:" in out and "within one cell" in out


def test_evaluate_without_truth_prints_dashes_not_zeros(capsys, saved) -> None:
    import dataclasses

    from sessions import load_walk, save_walk

    bare = saved.directory / "bare.h5"
    save_walk(dataclasses.replace(load_walk(saved.one_way), truth=None), bare)
    code, out, err = _run(capsys, "evaluate", "--survey", saved.survey, bare)
    assert code == 0, err
    assert "the walk stores no truth" in out
    summary = out.strip().splitlines()[-1]
    assert "- within one cell, - within 2 m, - directions right" in summary, summary
    code, out, _ = _run(capsys, "evaluate", "--survey", saved.survey, bare, "--json")
    sm = json.loads(out)["walks"][0]["summary"]
    assert sm["within_1_cell"] is None and sm["within_2_m"] is None and sm["direction_correct"] is None


def test_usage_errors_are_one_line_and_name_the_option_typed(capsys, saved) -> None:
    with pytest.raises(SystemExit) as exc:
        _run(capsys, "localize", "--survey", saved.survey, saved.round_trip, "--segment-length", "abc")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("magloc localize: error: argument --segment-length-m/")
    assert "--segment-length: expected a number or none, got 'abc' (see magloc localize --help)" in err
    code, out, err = _run(
        capsys, "localize", "--survey", saved.survey, saved.round_trip, "--segment-length", "0"
    )
    _assert_one_line_error(code, out, err, "localize", "segment_length_m must be positive")


def _cells(data: Any) -> list[Any]:
    return [(s["start_cell"], s["located"]) for s in data["segments"]]


def test_settings_from_the_command_line_change_the_result(capsys, saved) -> None:
    belt = _localize_json(capsys, saved.survey, saved.round_trip)
    paper = _localize_json(capsys, saved.survey, saved.round_trip, "--profile", "paper")
    assert paper["profile_settings"]["matching"]["subcell"] == 1
    assert belt["profile_settings"]["matching"]["subcell"] == 4
    assert _cells(paper) != _cells(belt)
    strict = _localize_json(capsys, saved.survey, saved.round_trip, "--profile", "paper", "--gamma4", "1.2")
    assert strict["profile_settings"]["matching"]["gamma4"] == 1.2
    # the precondition: the paper profile places a segment with 1.2 < g <= 1.5 (γ4 of Table 2) ...
    assert any(s["located"] and s["g"] > 1.2 for s in paper["segments"])
    # ... which γ4 = 1.2 rejects
    assert all(s["g"] <= 1.2 for s in strict["segments"] if s["located"])
    assert _cells(strict) != _cells(paper)
    assert any(s["rejected_because"] and "gamma4 = 1.2" in s["rejected_because"] for s in strict["segments"])


def test_config_file_sets_the_same_as_the_flags(capsys, saved, tmp_path) -> None:
    flags = _localize_json(capsys, saved.survey, saved.round_trip, "--profile", "paper", "--gamma4", "1.2")
    toml = tmp_path / "loc.toml"
    toml.write_text('[localizer]\nprofile = "paper"\ngamma4 = 1.2\n')
    from_toml = _localize_json(capsys, saved.survey, saved.round_trip, "--config", toml)
    assert from_toml["segments"] == flags["segments"]
    js = tmp_path / "loc.json"
    js.write_text(json.dumps({"profile": "paper", "gamma4": 1.2}))
    assert (
        _localize_json(capsys, saved.survey, saved.round_trip, "--config", js)["segments"]
        == flags["segments"]
    )
    # a flag beats the file
    override = _localize_json(capsys, saved.survey, saved.round_trip, "--config", toml, "--gamma4", "1.5")
    paper = _localize_json(capsys, saved.survey, saved.round_trip, "--profile", "paper")
    assert override["segments"] == paper["segments"]


def test_an_optional_setting_can_be_unset_by_flag_or_file(capsys, saved, tmp_path) -> None:
    """``--join-doubtful-g none`` (or "none" in TOML, null in JSON) unsets a setting the profile sets."""
    from localizer.cli import add_settings_arguments, settings_from_args

    p = argparse.ArgumentParser()
    add_settings_arguments(p)
    assert settings_from_args(p.parse_args(["--profile", "handheld"])).refinement.join_doubtful_g == 1.1
    off = settings_from_args(p.parse_args(["--profile", "handheld", "--join-doubtful-g", "none"]))
    assert off.refinement.join_doubtful_g is None
    assert settings_from_args(p.parse_args(["--join-doubtful-g", "1.3"])).refinement.join_doubtful_g == 1.3
    toml = tmp_path / "off.toml"
    toml.write_text('[localizer]\nprofile = "handheld"\njoin_doubtful_g = "none"\n')
    assert settings_from_args(p.parse_args(["--config", str(toml)])).refinement.join_doubtful_g is None
    js = tmp_path / "off.json"
    js.write_text(json.dumps({"profile": "handheld", "join_doubtful_g": None}))
    assert settings_from_args(p.parse_args(["--config", str(js)])).refinement.join_doubtful_g is None
    with pytest.raises(SystemExit) as exc:
        _run(capsys, "localize", "--survey", saved.survey, saved.round_trip, "--gamma3", "x")
    assert exc.value.code == 2
    assert "argument --gamma3: expected a number or none, got 'x'" in capsys.readouterr().err


def _assert_one_line_error(code: int, out: str, err: str, command: str, *fragments: str) -> None:
    assert code == 2
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"magloc {command}: error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err


@pytest.mark.parametrize(
    ("name", "text", "fragment"),
    [
        ("unknown.toml", "[localizer]\ngamma9 = 1.0\n", "unknown setting(s) gamma9"),
        ("broken.toml", "gamma4 = [1\n", "not valid TOML"),
        ("broken.json", '{"gamma4": ', "not valid JSON"),
        ("profile.toml", 'profile = "bogus"\n', "unknown profile 'bogus'"),
        ("range.toml", "alpha_min = 0.06\n", "need 0 < alpha_min <= alpha_max"),
        ("fit.toml", 'fit = "best"\n', "setting fit must be one of full, yaw, got 'best'"),
        ("negative.toml", "segment_length_m = -5\n", "segment_length_m must be positive, got -5"),
        ("cosine.toml", "gamma1 = 1.5\n", "need -1 <= gamma1 <= 1"),
        (
            "outside.toml",
            'profile = "handheld"\n[localizer]\nsegment_length_m = 10\n',
            "setting(s) profile outside the [localizer] table would be ignored",
        ),
    ],
)
def test_bad_config_is_one_line_and_exit_2(
    capsys, saved, tmp_path, name: str, text: str, fragment: str
) -> None:
    path = tmp_path / name
    path.write_text(text)
    code, out, err = _run(capsys, "localize", "--survey", saved.survey, saved.round_trip, "--config", path)
    _assert_one_line_error(code, out, err, "localize", fragment)


@pytest.mark.parametrize(
    "text", ['gamma4 = "high"\n', "subcell = 2.5\n"], ids=["str for float", "float for int"]
)
def test_config_value_of_the_wrong_type_is_one_line_and_exit_2(capsys, saved, tmp_path, text: str) -> None:
    path = tmp_path / "typed.toml"
    path.write_text(text)
    code, out, err = _run(capsys, "localize", "--survey", saved.survey, saved.round_trip, "--config", path)
    _assert_one_line_error(code, out, err, "localize", "typed.toml")


def test_missing_files_are_one_line_and_exit_2(capsys, saved) -> None:
    missing = saved.directory / "nowhere.h5"
    code, out, err = _run(capsys, "localize", "--survey", saved.survey, missing)
    _assert_one_line_error(code, out, err, "localize", "nowhere.h5", "no such file")
    code, out, err = _run(capsys, "localize", "--survey", missing, saved.round_trip)
    _assert_one_line_error(code, out, err, "localize", "nowhere.h5")
    code, out, err = _run(capsys, "evaluate", "--survey", saved.survey, saved.one_way, missing)
    _assert_one_line_error(code, out, err, "evaluate", "nowhere.h5")
    code, out, err = _run(
        capsys,
        "localize",
        "--survey",
        saved.survey,
        saved.round_trip,
        "--config",
        saved.directory / "no.toml",
    )
    _assert_one_line_error(code, out, err, "localize", "cannot read config")


def test_wrong_kind_of_file_is_one_line_and_exit_2(capsys, saved) -> None:
    code, out, err = _run(capsys, "localize", "--survey", saved.round_trip, saved.round_trip)
    _assert_one_line_error(code, out, err, "localize", "expected a survey")


def test_standing_walk_is_one_line_and_exit_2(capsys, saved) -> None:
    code, out, err = _run(capsys, "localize", "--survey", saved.survey, saved.standing, "--json")
    _assert_one_line_error(code, out, err, "localize", f"{saved.standing}: no walking steps detected")


def test_bad_setting_flag_is_one_line_and_exit_2(capsys, saved) -> None:
    code, out, err = _run(
        capsys, "localize", "--survey", saved.survey, saved.round_trip, "--alpha-min", "0.06"
    )
    _assert_one_line_error(code, out, err, "localize", "alpha_min")
