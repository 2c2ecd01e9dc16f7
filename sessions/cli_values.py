"""The option conventions every ``magloc`` subcommand shares: option values, bad options, --out, --json.

One rule for a bad option, whatever the command:

* the *form* of one value (a number, ``X,Y,Z``, a list) is checked by an argparse ``type=``
  (:func:`vector`, :func:`floats`, :func:`names`, or a command's own raising
  ``argparse.ArgumentTypeError``): argparse reports ``magloc CMD: error: argument --opt: … (see magloc CMD
  --help)`` and exits 2 before anything is read;
* what can only be judged once parsed (a range, two options that contradict, an option that does not fit
  the file) raises :class:`OptionError`, whose message starts with the option:
  ``magloc CMD: error: --opt: …`` and exit 2.

A value may start with ``-``: ``--hard-iron -0.3,0.7,-0.2`` works as ``--hard-iron=-0.3,0.7,-0.2``
(:func:`join_negative_values`, applied by the ``magloc`` parser to every command line). Outputs are declared
by :func:`add_output` (``--out``, ``--overwrite``), JSON output by :func:`add_json` and :func:`print_json`.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence

from .errors import MaglocError


class OptionError(MaglocError):
    """A command-line option whose value is wrong once parsed; the message names the option first
    (``--route: cell 21 is outside …``, ``--duration must be positive, got -1``)."""


def parse_floats(text: str, what: str) -> list[float]:
    """``"8.4,21.1,71.4,21.1"`` → ``[8.4, 21.1, 71.4, 21.1]`` (empty items skipped); raises
    :class:`OptionError` naming ``what`` on junk or when no number is given."""
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if not values:
        raise OptionError(f"{what} must be comma-separated numbers, got {text!r}")
    return values


def split_names(text: str) -> list[str]:
    """``"x, y,,z"`` → ``["x", "y", "z"]``: the non-empty names, stripped."""
    return [part.strip() for part in text.split(",") if part.strip()]


# ------------------------------------------------------------------------------------ argparse types


def vector(text: str) -> tuple[float, float, float]:
    """argparse ``type=`` of an ``X,Y,Z`` option: ``"-0.3,0.7,-0.2"`` → ``(-0.3, 0.7, -0.2)``."""
    parts = [p.strip() for p in text.split(",")]
    try:
        x, y, z = (float(p) for p in parts)
    except ValueError:  # not numbers, or not three of them
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, got {text!r}") from None
    return x, y, z


def floats(text: str) -> list[float]:
    """argparse ``type=`` of a list of numbers: ``"8.4,21.1,71.4,21.1"`` → ``[8.4, 21.1, 71.4, 21.1]``."""
    try:
        return parse_floats(text, "")
    except OptionError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def names(text: str) -> list[str]:
    """argparse ``type=`` of a list of names: ``"x, y,,z"`` → ``["x", "y", "z"]``."""
    return split_names(text)


# ------------------------------------------------------------------------------------ declarations


def add_output(
    parser: argparse.ArgumentParser, what: str, *, required: bool = True, overwrite: bool = True
) -> None:
    """``--out`` (its help is ``what``) and, unless ``overwrite=False``, ``--overwrite``; the refusals
    themselves are :func:`sessions.outputs.check_output`'s."""
    parser.add_argument("--out", required=required, help=what)
    if overwrite:
        parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")


def add_json(parser: argparse.ArgumentParser, what: str = "print one JSON object") -> None:
    """``--json`` (store_true); print the result with :func:`print_json`."""
    parser.add_argument("--json", action="store_true", help=what)


def print_json(obj: object) -> None:
    """``obj`` as one line of JSON on stdout (the ``--json`` output of every command)."""
    sys.stdout.write(json.dumps(obj) + "\n")


# ------------------------------------------------------------------------------- negative values

_NUMBER = re.compile(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*")
_OPTION = re.compile(r"--[A-Za-z][\w-]*")


def join_negative_values(args: Sequence[str]) -> list[str]:
    """``["--hard-iron", "-0.3,0.7,-0.2"]`` → ``["--hard-iron=-0.3,0.7,-0.2"]``.

    argparse takes a token that starts with ``-`` and is not one plain number for an option, so a list of
    numbers starting with a negative one cannot follow its option as a separate word. Such a token (``-``,
    a comma, numbers only) is never an option name: joined to the option word before it, argparse reads it
    as that long option's value. Nothing after ``--`` is touched."""
    out: list[str] = []
    for i, token in enumerate(args):
        if token == "--":
            return out + list(args[i:])
        if out and _OPTION.fullmatch(out[-1]) and _is_negative_list(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _is_negative_list(token: str) -> bool:
    parts = token.split(",")
    return token.startswith("-") and len(parts) > 1 and all(_NUMBER.fullmatch(p) for p in parts)


__all__ = [
    "OptionError",
    "add_json",
    "add_output",
    "floats",
    "join_negative_values",
    "names",
    "parse_floats",
    "print_json",
    "split_names",
    "vector",
]
