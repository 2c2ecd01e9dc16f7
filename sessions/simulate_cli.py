"""``magloc simulate survey|walk``: synthetic surveys and walks from the simulator (sessions.synthetic)."""

from __future__ import annotations

import argparse
import logging

from .cli_values import OptionError, add_output, vector

_log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="make a synthetic corridor survey, or a walk over one")
    ssub = p.add_subparsers(dest="simulate_command", metavar="ACTION", required=True)

    s = ssub.add_parser("survey", help="simulate a corridor (or a floor's) field and survey it cell by cell")
    add_output(s, "survey file to write (HDF5)")
    s.add_argument("--cells", type=int, default=None, help="number of cells (default 60; not with --floor)")
    s.add_argument("--cell-length", type=float, default=1.495, help="cell length G in m (default 1.495)")
    s.add_argument("--samples", type=int, default=1000, help="readings averaged per cell (default 1000)")
    s.add_argument(
        "--seed", type=int, default=1, help="seed of the corridor field and survey noise (default 1)"
    )
    s.add_argument("--earth-magnitude", type=float, default=0.65, help="|earth field| in a.u. (default 0.65)")
    s.add_argument("--inclination", type=float, default=50.0, help="earth-field dip in degrees (default 50)")
    s.add_argument(
        "--azimuth",
        type=float,
        default=30.0,
        help="corridor axis azimuth from magnetic north in degrees (default 30)",
    )
    s.add_argument(
        "--anomaly-scale",
        type=float,
        default=1.0,
        help="multiplies every building anomaly (default 1; 0 = earth field only)",
    )
    s.add_argument(
        "--sharp", type=int, default=None, help="number of sharp anomalies (default: one per 15 m)"
    )
    s.add_argument("--noise", type=float, default=0.004, help="magnetometer noise sd in a.u. (default 0.004)")
    s.add_argument("--corridor", default=None, help="corridor (or floor) name stored in the survey")
    f = s.add_argument_group("a floor (docs/simulator.md, 'A floor')")
    f.add_argument(
        "--floor",
        default=None,
        metavar="LAYOUT",
        help="survey a floor of corridors: loop, ladder, grid, or a GeoJSON file of named LineStrings (m)",
    )
    f.add_argument("--rows", type=int, default=None, help="ladder rails (default 2) or grid rows (default 3)")
    f.add_argument(
        "--cols", type=int, default=None, help="ladder rungs (default 4) or grid columns (default 4)"
    )
    f.add_argument(
        "--row-cells",
        type=int,
        default=None,
        help="cells of each row (loop 40 along x, ladder rail 100, grid row 60)",
    )
    f.add_argument(
        "--col-cells",
        type=int,
        default=None,
        help="cells of each column (loop 20 along y, ladder rung 20, grid column 30)",
    )
    f.add_argument(
        "--field-grid",
        default=None,
        metavar="GRID.csv",
        help="the field of a real survey grid (x, y, 3 field columns) interpolated, not a simulated one",
    )
    f.add_argument(
        "--grid-unit",
        default=None,
        help="unit of --field-grid's values (uT, nT, a.u.) if its columns do not say",
    )
    s.set_defaults(func=_survey)

    w = ssub.add_parser("walk", help="simulate a walker over a simulated survey's corridor or floor")
    w.add_argument("--survey", required=True, help="a survey written by 'magloc simulate survey'")
    add_output(w, "walk file to write (HDF5)")
    w.add_argument(
        "--route",
        default=None,
        help="legs in cell numbers, e.g. 1-60,60-1 (default 1-N: the whole corridor once); on a floor "
        "CORRIDOR:FROM-TO,... turning at junctions, or random:N (N junctions; default random:3)",
    )
    w.add_argument(
        "--min-leg", type=float, default=10.0, help="random:N on a floor: shortest leg in m (default 10)"
    )
    w.add_argument(
        "--handheld", action="store_true", help="on a floor: a phone held flat in front instead of the belt"
    )
    w.add_argument("--alpha", type=float, default=None, help="step-length parameter alpha (default: random)")
    w.add_argument(
        "--hard-iron",
        type=vector,
        default=None,
        metavar="X,Y,Z",
        help="hard-iron offset h in body frame, a.u. (default: random)",
    )
    w.add_argument("--person", default="P", help="person label (default P)")
    w.add_argument(
        "--paper-person",
        default=None,
        metavar="A..I",
        help="use the paper's person A..I (Table 3 alpha and h) instead of a random one",
    )
    w.add_argument("--rate", type=float, default=100.0, help="sample rate in Hz (default 100)")
    w.add_argument(
        "--mag-noise", type=float, default=0.005, help="magnetometer noise sd, a.u. (default 0.005)"
    )
    w.add_argument("--seed", type=int, default=1, help="seed of the person and the walk (default 1)")
    w.set_defaults(func=_walk)


def _survey(args: argparse.Namespace) -> int:
    import numpy as np

    if args.floor is not None:
        return _floor_survey(args)
    given = [
        opt
        for opt, value in (
            ("--rows", args.rows),
            ("--cols", args.cols),
            ("--row-cells", args.row_cells),
            ("--col-cells", args.col_cells),
            ("--field-grid", args.field_grid),
            ("--grid-unit", args.grid_unit),
        )
        if value is not None
    ]
    if given:
        raise OptionError(f"{given[0]} needs --floor")
    args.cells = 60 if args.cells is None else args.cells
    args.corridor = "simulated" if args.corridor is None else args.corridor

    from . import save_survey
    from .errors import SessionError
    from .outputs import check_output, warn_cell_length
    from .synthetic import make_corridor, simulate_survey

    if args.cells < 1:
        raise OptionError(f"--cells must be at least 1, got {args.cells}")
    if not (args.cell_length > 0):
        raise OptionError(f"--cell-length must be positive, got {args.cell_length}")
    if args.noise < 0:
        raise OptionError(f"--noise must be >= 0, got {args.noise}")
    check_output(args.out, (), args.overwrite)
    warn_cell_length(args.cell_length)
    try:
        field = make_corridor(
            args.cells * args.cell_length,
            seed=args.seed,
            earth_magnitude=args.earth_magnitude,
            inclination_deg=args.inclination,
            azimuth_deg=args.azimuth,
            anomaly_scale=args.anomaly_scale,
            n_sharp=args.sharp,
        )
        survey = simulate_survey(
            field,
            n_cells=args.cells,
            cell_length_m=args.cell_length,
            samples=args.samples,
            noise_au=args.noise,
            seed=args.seed,
            corridor=args.corridor,
        )
    except ValueError as exc:
        raise SessionError(args.out, str(exc)) from None
    save_survey(survey, args.out)
    norms = np.linalg.norm(survey.signature_nav, axis=1)
    print(
        f"{args.out}: {survey.n_cells} cells of {survey.cell_length_m} m ({survey.length_m:.2f} m), "
        f"|z| {norms.min():.3f}..{norms.max():.3f} a.u. (mean {norms.mean():.3f}), "
        f"{field.n_sharp} sharp anomalies, seed {args.seed}"
    )
    return 0


def _floor_survey(args: argparse.Namespace) -> int:
    import numpy as np

    from . import save_floor
    from .errors import SessionError
    from .outputs import check_output, warn_cell_length
    from .sim.floor_field import FieldOnFloor, grid_field_from_csv, make_floor_field
    from .sim.floor_layouts import LAYOUTS, layout_lines, simulate_floor_survey

    if args.cells is not None:
        raise OptionError(
            "--cells is for a single corridor; a floor's sizes are --rows/--cols/--row-cells/--col-cells"
        )
    for opt, value in (
        ("--rows", args.rows),
        ("--cols", args.cols),
        ("--row-cells", args.row_cells),
        ("--col-cells", args.col_cells),
    ):
        if value is not None and value < 1:
            raise OptionError(f"{opt} must be at least 1, got {value}")
    if not (args.cell_length > 0):
        raise OptionError(f"--cell-length must be positive, got {args.cell_length}")
    if args.noise < 0:
        raise OptionError(f"--noise must be >= 0, got {args.noise}")
    if args.grid_unit is not None and args.field_grid is None:
        raise OptionError("--grid-unit needs --field-grid")
    sources = [args.floor] if args.floor not in LAYOUTS else []
    sources += [args.field_grid] if args.field_grid is not None else []
    check_output(args.out, sources, args.overwrite)
    warn_cell_length(args.cell_length)
    try:
        layout = layout_lines(
            args.floor,
            args.cell_length,
            rows=args.rows,
            cols=args.cols,
            row_cells=args.row_cells,
            col_cells=args.col_cells,
        )
    except ValueError as exc:
        raise OptionError(f"--floor {args.floor}: {exc}") from None
    total = sum(float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum()) for line in layout.lines)
    field: FieldOnFloor
    try:
        if args.field_grid is not None:
            field = grid_field_from_csv(args.field_grid, unit=args.grid_unit)
        else:
            field = make_floor_field(
                layout.lines,
                seed=args.seed,
                earth_magnitude=args.earth_magnitude,
                inclination_deg=args.inclination,
                azimuth_deg=args.azimuth,
                anomaly_scale=args.anomaly_scale,
                **({} if args.sharp is None else {"sharp_per_m": max(args.sharp, 0) / total}),
            )
        name = args.corridor or f"simulated {args.floor if args.floor in LAYOUTS else 'floor'}"
        floor = simulate_floor_survey(
            field,
            layout,
            cell_length_m=args.cell_length,
            samples=args.samples,
            noise_au=args.noise,
            seed=args.seed,
            name=name,
        )
    except ValueError as exc:
        raise SessionError(args.out, str(exc)) from None
    save_floor(floor, args.out)
    norms = np.concatenate([np.linalg.norm(c.signature_floor, axis=1) for c in floor.corridors])
    sharp = getattr(field, "n_sharp", None)
    what = f"{sharp} sharp anomalies" if sharp is not None else f"field of {args.field_grid}"
    print(
        f"{args.out}: {layout.description}: {len(floor.corridors)} corridors, {floor.n_cells} cells of "
        f"{floor.cell_length_m} m ({floor.length_m:.2f} m), {len(floor.junctions)} junctions, |z| "
        f"{norms.min():.3f}..{norms.max():.3f} {floor.unit} (mean {norms.mean():.3f}), {what}, "
        f"seed {args.seed}"
    )
    return 0


def _is_floor_survey(path: str) -> bool:
    """Whether ``path`` is a floor (more than one corridor, or simulated with ``--floor``)."""
    import json

    from . import load_floor
    from .sim.floor_field import FLOOR_GENERATOR, GRID_GENERATOR

    floor = load_floor(path)
    if len(floor.corridors) > 1:
        return True
    try:
        generator = json.loads(floor.metadata.get("simulator", "{}")).get("generator")
    except (ValueError, AttributeError):
        return False
    return generator in (FLOOR_GENERATOR, GRID_GENERATOR)


def _person(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    import dataclasses

    import numpy as np

    from .synthetic import paper_persons, random_person

    if args.paper_person is not None:
        labels = "ABCDEFGHI"
        if len(args.paper_person) != 1 or args.paper_person.upper() not in labels:
            raise OptionError(
                f"--paper-person: expected one of {', '.join(labels)}, got {args.paper_person!r}"
            )
        person = paper_persons(args.seed)[labels.index(args.paper_person.upper())]
    else:
        person = random_person(args.seed, args.person)
    changes: dict[str, object] = {}
    if args.alpha is not None:
        if not (0.0 < args.alpha < 1.0):
            raise OptionError(
                f"--alpha: expected a step-length parameter like 0.042 m per m/s^2, got {args.alpha}"
            )
        changes["alpha"] = args.alpha
    if args.hard_iron is not None:
        changes["hard_iron_body"] = np.array(args.hard_iron)
    if changes:
        person = dataclasses.replace(person, **changes)  # type: ignore[arg-type]
    return person


def _floor_walk(args: argparse.Namespace) -> int:
    import numpy as np

    from . import load_floor, save_walk
    from .errors import SessionError
    from .outputs import check_output
    from .sim.floor_field import floor_field_from_survey
    from .sim.floor_walk import format_floor_route, parse_floor_route, random_floor_route, simulate_floor_walk
    from .sim.seeds import rng_for

    check_output(args.out, [args.survey], args.overwrite)
    floor = load_floor(args.survey)
    field = floor_field_from_survey(floor, source=args.survey)
    text = "random:3" if args.route is None else args.route.strip()
    try:
        if text.startswith("random:"):
            count = text.split(":", 1)[1]
            if not count.isdigit():
                raise ValueError(f"random:N needs a number of junctions, got {text!r}")
            if not (args.min_leg > 0):
                raise ValueError(f"--min-leg must be positive, got {args.min_leg}")
            route = random_floor_route(floor, rng_for(args.seed, 0x726F75), int(count), args.min_leg)
        else:
            route = parse_floor_route(text, floor)
    except ValueError as exc:
        raise OptionError(f"--route: {exc}") from None
    person = _person(args)
    try:
        walk = simulate_floor_walk(
            floor,
            route,
            person,
            args.seed,
            handheld=args.handheld,
            field=field,
            rate_hz=args.rate,
            mag_noise_au=args.mag_noise,
        )
    except ValueError as exc:
        raise SessionError(args.out, str(exc)) from None
    save_walk(walk, args.out)
    truth = walk.truth
    assert truth is not None and truth.floor_xy is not None and truth.hard_iron_body is not None
    turn = np.asarray(truth.step_is_turn, dtype=bool)
    distance = float(np.sum(np.linalg.norm(np.diff(truth.floor_xy, axis=0), axis=1)))
    h = ", ".join(f"{v:.3f}" for v in truth.hard_iron_body)
    turns = sum(1 for a, b in zip(route[:-1], route[1:], strict=True) if a.corridor != b.corridor)
    print(
        f"{args.out}: {walk.duration_s:.1f} s, {int((~turn).sum())} steps (+{int(turn.sum())} turning), "
        f"{distance:.2f} m along {format_floor_route(floor, route)} ({turns} junctions), person "
        f"{person.label} {'hand-held' if args.handheld else 'belt'} alpha {person.alpha:.4f} "
        f"h [{h}] {walk.mag_unit}"
    )
    return 0


def _walk(args: argparse.Namespace) -> int:

    import numpy as np

    from . import load_survey, save_walk
    from .errors import SessionError
    from .outputs import check_output

    if _is_floor_survey(args.survey):
        return _floor_walk(args)
    if args.handheld:
        raise OptionError("--handheld is for walks on a floor (a survey simulated with --floor)")
    from .synthetic import (
        check_route,
        corridor_from_survey,
        format_route,
        parse_route,
        simulate_walk,
    )

    check_output(args.out, [args.survey], args.overwrite)
    survey = load_survey(args.survey)
    field = corridor_from_survey(survey, source=args.survey)
    try:
        route = parse_route(args.route) if args.route is not None else [(1, survey.n_cells)]
        check_route(route, survey.n_cells, survey.cell_length_m)
    except ValueError as exc:
        raise OptionError(f"--route: {exc}") from None
    person = _person(args)
    try:
        walk = simulate_walk(
            field,
            person,
            route=route,
            cell_length_m=survey.cell_length_m,
            rate_hz=args.rate,
            mag_noise_au=args.mag_noise,
            seed=args.seed,
        )
    except ValueError as exc:
        raise SessionError(args.out, str(exc)) from None
    save_walk(walk, args.out)
    is_turn = walk.truth.step_is_turn if walk.truth is not None else None
    turn = np.asarray(is_turn if is_turn is not None else np.zeros(0), dtype=bool)
    position = walk.truth.position_m if walk.truth is not None else None
    distance = float(np.sum(np.abs(np.diff(position)))) if position is not None else 0.0
    h = ", ".join(f"{v:.3f}" for v in person.hard_iron_body)
    print(
        f"{args.out}: {walk.duration_s:.1f} s, {int((~turn).sum())} steps (+{int(turn.sum())} turning), "
        f"{distance:.2f} m along {format_route(route)}, person {person.label} alpha {person.alpha:.4f} "
        f"h [{h}] a.u."
    )
    return 0
