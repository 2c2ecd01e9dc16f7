"""Subcommands owned by the localizer: ``localize``, ``evaluate``, ``experiment``."""

from __future__ import annotations

import argparse
import contextlib
import enum
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sessions.cli_values import add_json, add_output, print_json

from .experiments import EXPERIMENTS
from .settings import PROFILES, LocalizerSettings, knobs, load_config


def add_settings_arguments(p: argparse.ArgumentParser) -> None:
    """Every knob of :func:`localizer.settings.knobs` as ``--name-with-dashes`` (its help from the field's
    metadata), stage by stage, plus --profile, --config and --track."""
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
    for k in knobs():
        if k.name == "track":
            continue
        flags = [k.flag, *([k.alias] if k.alias else [])]
        doc = k.help.replace("%", "%%") + f" [{k.stage}]"
        if isinstance(k.kind, type) and issubclass(k.kind, enum.Enum):
            g.add_argument(*flags, dest=k.name, choices=[m.value for m in k.kind], default=None, help=doc)
            continue
        if k.kind is bool:
            kw: dict[str, Any] = {"type": _parse_bool, "metavar": "yes|no"}
        elif k.kind is int:
            kw = {"type": int}
        elif k.optional:  # an optional number: 'none' (or 'off') unsets it
            kw = {"type": _parse_optional_float, "metavar": "X|none"}
        else:
            kw = {"type": float}
        g.add_argument(*flags, dest=k.name, default=None, help=doc, **kw)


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
    """The settings the options describe, from the profile they start from (--profile, the config's,
    belt); the profile is the settings' own field."""
    overrides: dict[str, Any] = {}
    profile = args.profile
    if args.config:
        cfg = load_config(args.config)
        profile = profile or cfg.pop("profile", None)
        overrides.update(cfg)
    for k in knobs():
        value = getattr(args, k.name, None)
        if value is not None:
            overrides[k.name] = None if isinstance(value, _Unset) else value
    return LocalizerSettings.for_profile(profile or "belt", **overrides)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("localize", help="locate a walk's segments on a surveyed corridor (Tables 3/4)")
    p.add_argument("--survey", required=True, help="survey file (HDF5)")
    p.add_argument("walk", help="walk file (HDF5 or MCAP)")
    add_json(p)
    add_settings_arguments(p)
    p.set_defaults(func=_localize)

    e = sub.add_parser("evaluate", help="compare the localizer's result with the truth stored in walks")
    e.add_argument("--survey", required=True, help="survey file (HDF5)")
    e.add_argument("walks", nargs="+", help="walk files with truth (simulated, or imported with endpoints)")
    e.add_argument(
        "--walk-corridor",
        metavar="NAME",
        help="on a floor: the corridor the walks' truth lies along (walks imported with --start-at/--end-at; "
        "a walk simulated on the floor carries its corridors itself)",
    )
    add_json(e)
    add_settings_arguments(e)
    e.set_defaults(func=_evaluate)

    m = sub.add_parser(
        "map",
        help="survey a route by walking: its signature from walks with landmark fixes",
        description="Build a route's survey from walks that carry landmark fixes (GetSensorData logs, "
        "their POSI lines placed along the route through the landmarks; or walk files with fixes, or "
        "--fixes CSVs): positions between fixes from the walk's steps, the magnetometer levelled into the "
        "route's frame, every pass fitted onto the others, averaged into cells (docs/import.md).",
    )
    m.add_argument("walks", nargs="+", help="GetSensorData logs (.txt, .txt.gz) or walk files (HDF5, MCAP)")
    m.add_argument("--cell-length", type=float, required=True, help="G, the cell length in metres")
    m.add_argument(
        "--fixes",
        action="append",
        default=[],
        metavar="CSV",
        help="time_s,position_m of landmark fixes for the walk in the same place (repeat once per walk, "
        "in order; replaces the walk's own fixes)",
    )
    m.add_argument("--route", default="", help="the route's name stored in the survey (--floor: the floor's)")
    m.add_argument(
        "--floor",
        action="store_true",
        help="join the walks' routes into one floor at the landmarks they share (one corridor per route, "
        "placed from the landmarks' latitude and longitude); writes a floor survey",
    )
    m.add_argument(
        "--landmark-tolerance",
        type=float,
        metavar="M",
        help="--floor: fixes closer than M metres are one landmark (default 0.5)",
    )
    add_output(m, "the survey file to write (HDF5)")
    add_json(m)
    m.set_defaults(func=_map)

    x = sub.add_parser(
        "experiment", help="reproduce the paper's experiments and print our figures beside its"
    )
    x.add_argument("name", choices=EXPERIMENTS, help="which experiment")
    add_json(x)
    x.add_argument("--seed", type=int, default=2014, help="seed of the simulated world")
    x.add_argument("--runs", type=int, default=100, help="table6: Monte-Carlo runs per entry")
    x.add_argument("--noise", type=float, default=None, help="table6: noise (a.u.); default: calibrated")
    x.add_argument(
        "--data",
        default=None,
        help="kaist, realdata: the folder holding kaist-n1-7f/ and ipin2023-t3-floor-2/ (default: "
        "$MAGLOC_DATA, else ../shared/data beside the checkout, else the checkout's tests/data for KAIST)",
    )
    add_settings_arguments(x)
    x.set_defaults(func=_experiment)


@contextlib.contextmanager
def _naming(path: str) -> Iterator[None]:
    """A problem of the walk itself names the walk's file (one line: ``PATH: no walking steps ...``)."""
    from .errors import WalkError

    try:
        yield
    except WalkError as exc:
        raise WalkError(f"{path}: {exc}") from None


def load_map(path: str) -> Any:
    """A survey file as what the localizer matches against: a single-corridor ``Survey``, or a ``Floor``
    of several corridors."""
    from sessions import load_floor

    floor = load_floor(path)
    return floor.survey(0) if len(floor.corridors) == 1 else floor


def localize_any(
    survey: Any, walk: Any, settings: LocalizerSettings, survey_name: str, walk_name: str
) -> Any:
    """:func:`~localizer.estimator.localize` on a corridor, :func:`~localizer.floor_localize.localize_floor`
    on a floor."""
    from sessions import Floor

    from .estimator import localize
    from .floor_localize import localize_floor

    if isinstance(survey, Floor):
        return localize_floor(survey, walk, settings, survey_name=survey_name, walk_name=walk_name)
    return localize(survey, walk, settings, survey_name=survey_name, walk_name=walk_name)


def _load(args: argparse.Namespace, walk_path: str) -> tuple[Any, Any]:
    from sessions import load_walk

    return load_map(args.survey), load_walk(walk_path)


def _localize(args: argparse.Namespace) -> int:
    from .report import localization_table

    settings = settings_from_args(args)
    survey, walk = _load(args, args.walk)
    with _naming(args.walk):
        loc = localize_any(survey, walk, settings, Path(args.survey).name, Path(args.walk).name)
    if args.json:
        print_json(loc.to_json())
    else:
        print(localization_table(loc))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from sessions import load_walk

    from .evaluation import evaluate
    from .floor_evaluation import FloorWalkEvaluation, evaluate_floor
    from .report import evaluation_table, floor_evaluation_table

    settings = settings_from_args(args)
    survey = load_map(args.survey)
    if args.walk_corridor is not None:
        from sessions import Floor

        from .errors import LocalizerError

        if not isinstance(survey, Floor):
            raise LocalizerError(f"--walk-corridor: {args.survey} is a single-corridor survey, not a floor")
        if args.walk_corridor not in survey.names:
            raise LocalizerError(
                f"--walk-corridor: no corridor {args.walk_corridor!r} on {args.survey} "
                f"(it has {', '.join(survey.names)})"
            )
    evaluations: list[Any] = []
    for path in args.walks:
        walk = load_walk(path)
        with _naming(path):
            loc = localize_any(survey, walk, settings, Path(args.survey).name, Path(path).name)
        if loc.floor is not None:
            evaluations.append(evaluate_floor(walk, loc, Path(path).name, args.walk_corridor))
        else:
            evaluations.append(evaluate(walk, loc, Path(path).name))
    if args.json:
        print_json({"walks": [e.to_json() for e in evaluations]})
    else:
        for ev in evaluations:
            floor = isinstance(ev, FloorWalkEvaluation)
            print(floor_evaluation_table(ev) if floor else evaluation_table(ev))
    return 0


def settings_given(args: argparse.Namespace) -> list[str]:
    """The settings options the command line gave (--profile, --config, --track, any knob)."""
    given = [f"--{name}" for name in ("profile", "config", "track") if getattr(args, name, None) is not None]
    return given + [k.flag for k in knobs() if k.name != "track" and getattr(args, k.name, None) is not None]


def _experiment(args: argparse.Namespace) -> int:
    from . import experiments
    from .errors import LocalizerError

    given = settings_given(args)
    if given and args.name in experiments.OWN_SETTINGS:
        raise LocalizerError(
            f"experiment {args.name} uses no localizer settings, so {', '.join(given)} would be ignored"
        )
    settings = settings_from_args(args)
    result = experiments.run(
        args.name,
        settings=settings,
        settings_given=bool(given),
        seed=args.seed,
        runs=args.runs,
        noise=args.noise,
        data=args.data,
    )
    if args.json:
        print_json(result.data)
    else:
        print(result.text)
    return 0


def _map_floor(args: argparse.Namespace, walks: list) -> int:
    from sessions import save_floor
    from sessions.landmarks import SAME_LANDMARK_M

    from .route_map import build_route_floor

    tolerance = SAME_LANDMARK_M if args.landmark_tolerance is None else args.landmark_tolerance
    floor, report = build_route_floor(
        walks, args.cell_length, name=args.route, landmark_tolerance_m=tolerance
    )
    save_floor(floor, args.out)
    if args.json:
        print_json({"out": args.out, **report.to_json()})
    else:
        print("\n".join(report.lines()))
        print(
            f"wrote {args.out}: floor of {len(floor.corridors)} corridors, {len(floor.junctions)} junctions, "
            f"{floor.n_cells} cells of {floor.cell_length_m:g} m, {floor.unit}"
        )
    return 0


def _map(args: argparse.Namespace) -> int:
    from sessions import save_survey
    from sessions.outputs import check_output, warn_cell_length

    from .errors import LocalizerError
    from .route_map import build_route_map, read_fixes_csv, read_mapping_walk

    check_output(args.out, args.walks + args.fixes, args.overwrite)
    warn_cell_length(args.cell_length)
    if args.fixes and len(args.fixes) != len(args.walks):
        raise LocalizerError(
            f"--fixes given {len(args.fixes)} times for {len(args.walks)} walks (once per walk)"
        )
    if args.floor and args.fixes:
        raise LocalizerError(
            "--fixes has no latitude and longitude: --floor places routes from the walks' own"
        )
    if args.landmark_tolerance is not None and not args.floor:
        raise LocalizerError("--landmark-tolerance is an option of --floor")
    walks = []
    for i, path in enumerate(args.walks):
        fixes = read_fixes_csv(args.fixes[i]) if args.fixes else None
        walks.append((Path(path).name, read_mapping_walk(path, fixes)))
    if args.floor:
        return _map_floor(args, walks)
    survey, report = build_route_map(walks, args.cell_length, route_name=args.route)
    save_survey(survey, args.out)
    if args.json:
        print_json({"out": args.out, **report.to_json()})
    else:
        print("\n".join(report.lines()))
        print(f"wrote {args.out}: {survey.n_cells} cells of {survey.cell_length_m:g} m, {survey.unit}")
    return 0
