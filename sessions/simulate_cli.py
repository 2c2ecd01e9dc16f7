"""``magloc simulate survey|walk``: synthetic surveys and walks from the simulator (sessions.synthetic)."""

from __future__ import annotations

import argparse
import logging

from .cli_values import OptionError, add_output, vector

_log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="make a synthetic corridor survey, or a walk over one")
    ssub = p.add_subparsers(dest="simulate_command", metavar="ACTION", required=True)

    s = ssub.add_parser("survey", help="simulate a corridor field and survey it cell by cell")
    add_output(s, "survey file to write (HDF5)")
    s.add_argument("--cells", type=int, default=60, help="number of cells (default 60)")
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
    s.add_argument("--corridor", default="simulated", help="corridor name stored in the survey")
    s.set_defaults(func=_survey)

    w = ssub.add_parser("walk", help="simulate a belt-worn walker over a simulated survey's corridor")
    w.add_argument("--survey", required=True, help="a survey written by 'magloc simulate survey'")
    add_output(w, "walk file to write (HDF5)")
    w.add_argument(
        "--route",
        default=None,
        help="legs in cell numbers, e.g. 1-60,60-1 (default 1-N: the whole corridor once)",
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


def _walk(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from . import load_survey, save_walk
    from .errors import SessionError
    from .outputs import check_output
    from .synthetic import (
        check_route,
        corridor_from_survey,
        format_route,
        paper_persons,
        parse_route,
        random_person,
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
