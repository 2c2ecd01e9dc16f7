"""Subcommands owned by the localizer: ``localize``, ``evaluate``, ``experiment``, ``bench``."""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import typing
from pathlib import Path
from typing import Any

from .settings import PROFILES, LocalizerSettings, load_config


def add_settings_arguments(p: argparse.ArgumentParser) -> None:
    """Every field of LocalizerSettings as ``--name-with-dashes``, plus --profile, --config, --track."""
    g = p.add_argument_group("localizer settings (defaults: the profile's; Table 2 for 'paper')")
    g.add_argument(
        "--profile",
        choices=PROFILES,
        default=None,
        help="belt (default: the paper + refinements), paper (as printed), handheld (a phone)",
    )
    g.add_argument("--config", metavar="FILE", help="TOML ([localizer] table) or JSON file of settings")
    g.add_argument(
        "--track",
        action="store_true",
        default=None,
        help="tracking mode: each segment's search is centred on where the last fix ended",
    )
    hints = typing.get_type_hints(LocalizerSettings)
    for f in dataclasses.fields(LocalizerSettings):
        if f.name == "track":
            continue
        flags = ["--" + f.name.replace("_", "-"), *ALIASES.get(f.name, ())]
        kind = hints[f.name]
        doc = _field_doc(f.name)
        if kind is bool:
            g.add_argument(*flags, dest=f.name, type=_parse_bool, default=None, metavar="yes|no", help=doc)
        elif kind is int:
            g.add_argument(*flags, dest=f.name, type=int, default=None, help=doc)
        elif kind is str:
            g.add_argument(*flags, dest=f.name, type=str, default=None, help=doc)
        elif kind == float | None:  # an optional number: 'none' (or 'off') unsets it
            g.add_argument(
                *flags, dest=f.name, type=_parse_optional_float, default=None, metavar="X|none", help=doc
            )
        else:
            g.add_argument(*flags, dest=f.name, type=float, default=None, help=doc)


ALIASES = {"segment_length_m": ("--segment-length",), "cell_length_m": ("--cell-length",)}
"""Shorter spellings the issue texts and docs use (``--segment-length 10``)."""


def _field_doc(name: str) -> str:
    return _field_docs().get(name, "")


@functools.cache
def _field_docs() -> dict[str, str]:
    """The first line of each settings field's docstring (parsed once), for --help."""
    import ast
    import inspect

    from . import settings as mod

    tree = ast.parse(inspect.getsource(mod.LocalizerSettings))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for i, node in enumerate(body):
        if isinstance(node, ast.AnnAssign) and i + 1 < len(body):
            nxt = body[i + 1]
            value = getattr(nxt, "value", None)
            if isinstance(nxt, ast.Expr) and isinstance(value, ast.Constant):
                docs[str(getattr(node.target, "id", ""))] = _first_sentence(str(value.value)).replace(
                    "%", "%%"
                )
    return docs


def _first_sentence(doc: str, limit: int = 240) -> str:
    """A docstring's first sentence on one line, so a help text does not stop mid-sentence."""
    import re

    text = " ".join(doc.split())
    end = re.search(r"\.(?=\s+[A-Z])", text)  # "eq. (8)" and "e.g. 'gyro'" do not end a sentence
    sentence = text[: end.start() + 1] if end else text
    return sentence if len(sentence) <= limit else sentence[: limit - 1].rstrip() + "…"


def _parse_bool(text: str) -> bool:
    low = text.lower()
    if low in ("1", "yes", "true", "on"):
        return True
    if low in ("0", "no", "false", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected yes or no, got {text!r}")


class _Unset:
    """``--name none`` on the command line: set an optional setting to None (not 'not given')."""


UNSET = _Unset()


def _parse_optional_float(text: str) -> float | _Unset:
    if text.lower() in ("none", "off"):
        return UNSET
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or none, got {text!r}") from None


def settings_from_args(args: argparse.Namespace) -> LocalizerSettings:
    return settings_and_profile_from_args(args)[0]


def settings_and_profile_from_args(args: argparse.Namespace) -> tuple[LocalizerSettings, str]:
    """The settings the options describe, and the profile they start from (--profile, the config's, belt)."""
    overrides: dict[str, Any] = {}
    profile = args.profile
    if args.config:
        cfg = load_config(args.config)
        profile = profile or cfg.pop("profile", None)
        overrides.update(cfg)
    for f in dataclasses.fields(LocalizerSettings):
        value = getattr(args, f.name, None)
        if value is not None:
            overrides[f.name] = None if isinstance(value, _Unset) else value
    profile = profile or "belt"
    return LocalizerSettings.for_profile(profile, **overrides), profile


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("localize", help="locate a walk's segments on a surveyed corridor (Tables 3/4)")
    p.add_argument("--survey", required=True, help="survey file (HDF5)")
    p.add_argument("walk", help="walk file (HDF5 or MCAP)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object to stdout")
    add_settings_arguments(p)
    p.set_defaults(func=_localize)

    e = sub.add_parser("evaluate", help="compare the localizer's result with the truth stored in walks")
    e.add_argument("--survey", required=True, help="survey file (HDF5)")
    e.add_argument("walks", nargs="+", help="walk files with truth (simulated, or imported with endpoints)")
    e.add_argument("--json", action="store_true", help="print exactly one JSON object to stdout")
    add_settings_arguments(e)
    e.set_defaults(func=_evaluate)

    x = sub.add_parser(
        "experiment", help="reproduce the paper's experiments and print our figures beside its"
    )
    x.add_argument(
        "name", choices=("table3", "table4", "table6", "kaist", "missing"), help="which experiment"
    )
    x.add_argument("--json", action="store_true", help="print exactly one JSON object to stdout")
    x.add_argument("--seed", type=int, default=2014, help="seed of the simulated world")
    x.add_argument("--runs", type=int, default=100, help="table6: Monte-Carlo runs per entry")
    x.add_argument("--noise", type=float, default=None, help="table6: noise (a.u.); default: calibrated")
    x.add_argument(
        "--data", default=None, help="kaist: kaist-n1-7f/ or the folder holding it (default ../shared/data)"
    )
    add_settings_arguments(x)
    x.set_defaults(func=_experiment)

    b = sub.add_parser("bench", help="speed of the segment search, of a 1-hour walk, and of the Xbus decoder")
    b.add_argument("--json", action="store_true", help="print exactly one JSON object to stdout")
    b.add_argument("--quick", action="store_true", help="shorter measurements (for tests)")
    b.set_defaults(func=_bench)


def _load(args: argparse.Namespace, walk_path: str) -> tuple[Any, Any]:
    from sessions import load_survey, load_walk

    return load_survey(args.survey), load_walk(walk_path)


def _localize(args: argparse.Namespace) -> int:
    from .estimator import localize
    from .report import localization_table

    settings = settings_from_args(args)
    survey, walk = _load(args, args.walk)
    loc = localize(survey, walk, settings, survey_name=Path(args.survey).name, walk_name=Path(args.walk).name)
    if args.json:
        json.dump(loc.to_json(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(localization_table(loc))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from sessions import load_survey, load_walk

    from .estimator import localize
    from .evaluation import evaluate
    from .report import evaluation_table

    settings = settings_from_args(args)
    survey = load_survey(args.survey)
    evaluations = []
    for path in args.walks:
        walk = load_walk(path)
        loc = localize(survey, walk, settings, survey_name=Path(args.survey).name, walk_name=Path(path).name)
        evaluations.append(evaluate(walk, loc, Path(path).name))
    if args.json:
        json.dump({"walks": [e.to_json() for e in evaluations]}, sys.stdout)
        sys.stdout.write("\n")
    else:
        for ev in evaluations:
            print(evaluation_table(ev))
    return 0


def _experiment(args: argparse.Namespace) -> int:
    from . import experiments

    settings = settings_from_args(args)
    result = experiments.run(
        args.name, settings=settings, seed=args.seed, runs=args.runs, noise=args.noise, data=args.data
    )
    if args.json:
        json.dump(result.data, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(result.text)
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    result = run_bench(quick=args.quick)
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        for key, value in result.items():
            print(f"{key:36s} {value:.4g}" if isinstance(value, float) else f"{key:36s} {value}")
    return 0
