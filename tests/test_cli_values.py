"""The shared option helpers of sessions/cli_values.py: value types, OptionError, --out, --json, negatives."""

from __future__ import annotations

import argparse
import json

import pytest

import magloc_cli
from sessions.cli_values import (
    OptionError,
    add_json,
    add_output,
    floats,
    join_negative_values,
    names,
    parse_floats,
    print_json,
    vector,
)
from sessions.errors import MaglocError


def test_vector_and_floats_parse_negative_numbers_and_refuse_junk() -> None:
    assert vector("-0.3, 0.7,-0.2") == (-0.3, 0.7, -0.2)
    assert vector("1e-3,-.5,2") == (0.001, -0.5, 2.0)
    for bad in ("1,2", "1,2,3,4", "a,b,c", "", "1,,2"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected three numbers X,Y,Z"):
            vector(bad)
    assert floats("-8.4,21.1,,71.4") == [-8.4, 21.1, 71.4]
    for bad in ("0,a", "", ","):
        with pytest.raises(argparse.ArgumentTypeError, match="expected comma-separated numbers"):
            floats(bad)
    assert names(" x, y,,z ") == ["x", "y", "z"]


def test_parse_floats_raises_option_error_naming_the_option() -> None:
    assert parse_floats("1,2", "--path") == [1.0, 2.0]
    with pytest.raises(OptionError, match=r"^--path must be comma-separated numbers, got '0,a'$"):
        parse_floats("0,a", "--path")
    with pytest.raises(OptionError, match=r"^--columns must be comma-separated numbers, got ''$"):
        parse_floats("", "--columns")
    assert issubclass(OptionError, MaglocError)


@pytest.mark.parametrize(
    ("argv", "joined"),
    [
        (["--hard-iron", "-0.3,0.7,-0.2"], ["--hard-iron=-0.3,0.7,-0.2"]),
        (["walk", "--path", "-1, 0,4,0", "f"], ["walk", "--path=-1, 0,4,0", "f"]),
        (["--b", "-1,-2e-3,+4"], ["--b=-1,-2e-3,+4"]),
        (["--alpha", "-0.5"], ["--alpha", "-0.5"]),  # one number: argparse reads it already
        (["--path", "1,-2"], ["--path", "1,-2"]),  # does not start with '-': argparse reads it already
        (["--c", "-1,a"], ["--c", "-1,a"]),  # not numbers
        (["-v", "-1,2"], ["-v", "-1,2"]),  # long options only
        (["--x=-1,2", "-1,2"], ["--x=-1,2", "-1,2"]),  # the word before is a value, not an option
        (["--", "--h", "-1,2"], ["--", "--h", "-1,2"]),  # after '--' nothing is touched
        (["--a", "-1,2", "--", "--h", "-1,2"], ["--a=-1,2", "--", "--h", "-1,2"]),
    ],
)
def test_join_negative_values(argv: list[str], joined: list[str]) -> None:
    assert join_negative_values(argv) == joined


def test_the_magloc_parser_reads_a_negative_vector_after_its_option() -> None:
    parser = magloc_cli._Parser(prog="magloc")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("x")
    p.add_argument("--hard-iron", type=vector)
    p.add_argument("--path", type=floats)
    args = parser.parse_args(["x", "--hard-iron", "-0.3,0.7,-0.2", "--path", "-1,0,4,0"])
    assert args.hard_iron == (-0.3, 0.7, -0.2) and args.path == [-1.0, 0.0, 4.0, 0.0]


def test_add_output_and_add_json(capsys: pytest.CaptureFixture[str]) -> None:
    p = argparse.ArgumentParser()
    add_output(p, "the file to write")
    add_json(p)
    args = p.parse_args(["--out", "o.h5", "--overwrite", "--json"])
    assert (args.out, args.overwrite, args.json) == ("o.h5", True, True)
    with pytest.raises(SystemExit):
        p.parse_args([])  # --out is required by default
    capsys.readouterr()
    q = argparse.ArgumentParser()
    add_output(q, "resumed if it exists", required=False, overwrite=False)
    assert vars(q.parse_args([])) == {"out": None}
    print_json({"a": [1, 2.5], "b": None})
    out = capsys.readouterr().out
    assert out.endswith("\n") and out.count("\n") == 1 and json.loads(out) == {"a": [1, 2.5], "b": None}
