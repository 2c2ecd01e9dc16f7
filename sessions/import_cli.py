"""``magloc import survey|walk``: surveys and walks recorded by others, into magloc session files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Literal

import numpy as np

from .cli_values import OptionError, add_output, floats, names
from .floor import JUNCTION_TOLERANCE_M, Floor
from .import_report import list_some

WALK_FORMATS = ("android-csv", "getsensordata", "csv")
FORMAT_OPTIONS = {
    "acc": "csv",
    "mag": "csv",
    "gyr": "csv",
    "time_column": "csv",
    "time_unit": "csv",
    "columns": "csv",
    "fix_positions": "getsensordata",
    "no_trim": "android-csv",
}
"""Walk options that only one --format reads: given with another, they are an error, not ignored."""


def _fix_positions(text: str) -> list[float] | str:
    """``--fix-positions``: comma-separated metres, or ``route``."""
    return "route" if text.strip().lower() == "route" else floats(text)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import surveys and walks recorded by others (CSV, Android logs)")
    isub = p.add_subparsers(dest="import_command", metavar="ACTION", required=True)

    s = isub.add_parser(
        "survey",
        help="a survey from a CSV of positions and 3-axis field values",
        description="Average a CSV of positions (1-D distance, or 2-D x, y projected onto --path) and field "
        "values into cells along the corridor.",
    )
    s.add_argument("file", help="the CSV file")
    add_output(s, "the survey file to write (HDF5)")
    s.add_argument("--cell-length", type=float, required=True, help="G, the cell length in metres")
    s.add_argument("--unit", help="uT, nT or a.u. (required unless the column names say it)")
    s.add_argument(
        "--path",
        type=floats,
        metavar="X0,Y0,X1,Y1[,...]",
        help="2-D: the corridor polyline in the file's coordinates; distance along it from its first point",
    )
    s.add_argument(
        "--max-offset",
        type=float,
        help="2-D: largest distance (m) from the path kept (default: half the cell length, at most 0.5)",
    )
    s.add_argument("--origin", type=float, default=0.0, help="1-D: the distance at the edge of cell 1")
    s.add_argument("--n-cells", type=int, help="number of cells (default: from the path or the data)")
    s.add_argument("--columns", type=names, help="column names X,Y,MX,MY,MZ (2-D) or D,MX,MY,MZ (1-D)")
    s.add_argument("--corridor", help="the corridor's name (default: the file stem)")
    s.add_argument(
        "--floor",
        metavar="CORRIDORS.geojson",
        help="2-D: a floor of several corridors, one named LineString each (grid metres), instead of --path",
    )
    s.add_argument(
        "--junction-tolerance",
        type=float,
        metavar="M",
        help=f"--floor: lines meeting within M metres are joined (default {JUNCTION_TOLERANCE_M:g})",
    )
    s.add_argument("--name", help="--floor: the floor's name (default: the CSV's stem)")
    s.set_defaults(func=_survey)

    w = isub.add_parser(
        "walk",
        help="a walk from an Android folder, a GetSensorData log or per-sensor CSVs",
        description="Read the accelerometer, magnetometer and (optional) gyroscope, put them on one time "
        "base and write a walk; every problem found is reported on stderr.",
    )
    w.add_argument("source", nargs="?", help="android-csv: the folder; getsensordata: the log file")
    w.add_argument("--format", required=True, choices=WALK_FORMATS, help="the input layout")
    add_output(w, "the walk file to write (HDF5)")
    w.add_argument("--unit", default=None, help="the magnetometer's unit: uT, nT or a.u. (getsensordata: uT)")
    w.add_argument("--acc", help="csv: the accelerometer file (m/s^2)")
    w.add_argument("--mag", help="csv: the magnetometer file")
    w.add_argument("--gyr", help="csv: the gyroscope file (rad/s), optional")
    w.add_argument("--time-column", help="csv: the time column (default: found by name)")
    w.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), help="csv: the time column's unit")
    w.add_argument("--columns", type=names, help="csv: the x,y,z column names (default: found by name)")
    w.add_argument(
        "--rate",
        type=_rate,
        help="resample onto a uniform grid at this rate (Hz), or 'auto' for the accelerometer's median "
        "rate (default: keep the accelerometer's own sample times)",
    )
    w.add_argument("--start-at", type=float, help="the walker's start position along the corridor (m)")
    w.add_argument("--end-at", type=float, help="the walker's end position along the corridor (m)")
    w.add_argument(
        "--fix-positions",
        type=_fix_positions,
        metavar="P1,P2,...|route",
        help="getsensordata: positions along the corridor (m) of the POSI fixes, comma-separated; 'route': "
        "along the route through the fixes' landmarks, from their latitude and longitude",
    )
    w.add_argument("--label", help="who walked / what: stored as labels person and label")
    w.add_argument(
        "--no-trim", action="store_true", help="android-csv: do not trim to the Timestamp.csv window"
    )
    w.set_defaults(func=_walk)


def _rate(text: str) -> float | Literal["auto"]:
    """argparse type of ``--rate``: a number of Hz, or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number (Hz) or 'auto', got {text!r}") from None


def _print_report(lines: list[str]) -> None:
    for line in lines:
        print(f"magloc import: {line}", file=sys.stderr)


def _survey(args: argparse.Namespace) -> int:
    from .hdf5 import save_survey
    from .importers import import_survey_csv
    from .outputs import check_output, warn_cell_length

    if args.floor is not None:
        return _survey_floor(args)
    for option, value in (("--junction-tolerance", args.junction_tolerance), ("--name", args.name)):
        if value is not None:
            raise OptionError(f"{option} is an option of --floor (without it, --corridor names the survey)")
    check_output(args.out, [args.file], args.overwrite)
    warn_cell_length(args.cell_length)
    survey, report = import_survey_csv(
        args.file,
        unit=args.unit,
        cell_length_m=args.cell_length,
        path_xy=args.path,
        max_offset_m=args.max_offset,
        columns=args.columns or None,
        origin_m=args.origin,
        corridor=args.corridor,
        n_cells=args.n_cells,
    )
    _print_report(report.lines())
    save_survey(survey, args.out)
    used = int(survey.count.sum())
    print(
        f"wrote {args.out}: survey {survey.corridor!r}, {survey.n_cells} cells of "
        f"{survey.cell_length_m:g} m, "
        f"{used} points, {len(survey.missing_cells)} empty cells, unit {survey.unit}, "
        f"{survey.metadata['rows_skipped']} of {survey.metadata['rows_read']} rows skipped"
    )
    return 0


def _survey_floor(args: argparse.Namespace) -> int:
    from .floor_geojson import read_corridor_lines
    from .hdf5 import save_floor
    from .importers import import_floor_csv
    from .outputs import check_output, warn_cell_length

    for option, value in (("--path", args.path), ("--n-cells", args.n_cells), ("--corridor", args.corridor)):
        if value is not None:
            raise OptionError(
                f"{option} is for one corridor; with --floor the GeoJSON's lines are the corridors"
            )
    if args.origin != 0.0:
        raise OptionError("--origin is for 1-D distance columns; --floor projects x, y onto its lines")
    check_output(args.out, [args.file, args.floor], args.overwrite)
    warn_cell_length(args.cell_length)
    lines = read_corridor_lines(args.floor)
    tolerance = JUNCTION_TOLERANCE_M if args.junction_tolerance is None else args.junction_tolerance
    floor, report = import_floor_csv(
        args.file,
        lines,
        unit=args.unit,
        cell_length_m=args.cell_length,
        max_offset_m=args.max_offset,
        columns=args.columns or None,
        junction_tolerance_m=tolerance,
        name=args.name,
        lines_source=Path(args.floor).name,
    )
    _print_report(report.lines())
    save_floor(floor, args.out)
    for line in floor_summary(floor):
        print(line)
    print(
        f"wrote {args.out}: floor {floor.name!r}, {len(floor.corridors)} corridors, {floor.n_cells} cells of "
        f"{floor.cell_length_m:g} m, {len(floor.junctions)} junctions, {floor.metadata['points_used']} "
        f"points, unit {floor.unit}, {floor.metadata['rows_skipped']} of {floor.metadata['rows_read']} rows "
        "skipped"
    )
    return 0


def floor_summary(floor: Floor) -> list[str]:
    """One line per corridor (cells, missing cells, length, ends) and per junction (its corridors and the
    distance along each)."""
    out = []
    for c in floor.corridors:
        missing = [int(i) + 1 for i in np.flatnonzero(c.count == 0)]
        (x0, y0), (x1, y1) = c.polyline_xy[0], c.polyline_xy[-1]
        out.append(
            f"corridor {c.name!r}: {c.n_cells} cells, {len(missing)} missing"
            + (f" ({list_some(missing, 'cells')})" if missing else "")
            + f", line {c.line_length_m:.2f} m from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g})"
        )
    for k, j in enumerate(floor.junctions):
        members = ", ".join(f"{floor.corridors[c].name!r} at {s:.2f} m" for c, s in j.members)
        out.append(f"junction {k + 1} at ({j.xy[0]:.2f}, {j.xy[1]:.2f}): {members}")
    if not floor.junctions and len(floor.corridors) > 1:
        out.append("no junctions: no two corridor lines meet (check --junction-tolerance)")
    return out


def _walk(args: argparse.Namespace) -> int:
    from .hdf5 import save_walk
    from .importers import import_walk_android, import_walk_csv, import_walk_getsensordata
    from .outputs import check_output

    for dest, fmt in FORMAT_OPTIONS.items():
        if getattr(args, dest) not in (None, False) and args.format != fmt:
            option = "--" + dest.replace("_", "-")
            raise OptionError(f"{option} is an option of --format {fmt}, not of --format {args.format}")
    check_output(args.out, [args.source, args.acc, args.mag, args.gyr], args.overwrite)
    if args.format == "android-csv":
        if not args.source or args.unit is None:
            raise OptionError("--format android-csv needs the folder and --unit")
        walk, report = import_walk_android(
            args.source,
            unit=args.unit,
            start_at=args.start_at,
            end_at=args.end_at,
            label=args.label,
            rate_hz=args.rate,
            trim_to_timestamps=not args.no_trim,
        )
    elif args.format == "getsensordata":
        if not args.source:
            raise OptionError("--format getsensordata needs the log file")
        walk, report = import_walk_getsensordata(
            args.source,
            unit=args.unit or "uT",
            start_at=args.start_at,
            end_at=args.end_at,
            label=args.label,
            rate_hz=args.rate,
            fix_positions_m=args.fix_positions,
        )
    else:
        if args.source:
            raise OptionError(f"--format csv takes --acc, --mag [--gyr], not a source path ({args.source})")
        if not args.acc or not args.mag or args.unit is None:
            raise OptionError("--format csv needs --acc A.csv --mag M.csv and --unit")
        walk, report = import_walk_csv(
            args.acc,
            args.mag,
            args.gyr,
            unit=args.unit,
            time_column=args.time_column,
            time_unit=args.time_unit,
            columns=args.columns or None,
            start_at=args.start_at,
            end_at=args.end_at,
            label=args.label,
            rate_hz=args.rate,
        )
    _print_report(report.lines())
    save_walk(walk, args.out)
    truth = f", truth {walk.truth.kind}" if walk.truth is not None else ""
    print(
        f"wrote {args.out}: walk of {walk.n_samples} samples, {walk.duration_s:.2f} s at "
        f"{walk.sample_rate_hz:.2f} Hz, gyroscope {'yes' if walk.gyr_body is not None else 'no'}, "
        f"{walk.gaps.shape[0]} gaps, mag unit {walk.mag_unit}{truth}, {len(report.issues)} issues reported"
    )
    return 0
