"""``magloc import survey``: a CSV of positions and field values → a :class:`Survey` of cell means."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import SessionError
from .floor import JUNCTION_TOLERANCE_M, Corridor, Floor, find_junctions
from .floor_geojson import CorridorLine
from .import_report import ImportReport, list_some, skipped_lines
from .import_tables import EPS, SURVEY_COLUMNS, check_magnitude, resolve_unit, split_unit
from .model import Survey
from .survey_binning import bin_cells, parse_path, project_onto_polyline
from .table_reading import Table, find_columns, named_columns, numeric_rows, read_table

MAX_CELLS = 1_000_000  # 1000 km of 1 m cells: more is a wrong --cell-length or distance unit, not a building


def _survey_values(
    source: Path,
    table: Table,
    report: ImportReport,
    *,
    columns: Sequence[str] | None,
    unit: str | None,
    two_d: bool,
) -> tuple[np.ndarray, list[int], str]:
    """The used columns of a survey table as numbers (bad rows reported), their indices, and the unit."""
    if columns is not None:
        want = 5 if two_d else 4
        if len(columns) != want:
            layout = "X,Y,MX,MY,MZ (with --path or --floor)" if two_d else "D,MX,MY,MZ (without --path)"
            raise SessionError(source, f"--columns needs {want} names, {layout}; got {len(columns)}")
        indices = named_columns(table, columns)
        named_unit = None
        for name in columns[-3:]:
            named_unit = named_unit or split_unit(name)[1]
    else:
        roles = ["x", "y"] if two_d else ["distance"]
        if not two_d:
            bases = [split_unit(h)[0] for h in table.header]
            has_xy = all(any(b in SURVEY_COLUMNS[r] for b in bases) for r in ("x", "y"))
            has_d = any(b in SURVEY_COLUMNS["distance"] for b in bases)
            if has_xy and not has_d:
                found = ", ".join(repr(h.strip()) for h in table.header)
                raise SessionError(
                    source,
                    f"has x, y positions (columns found: {found}); pass --path "
                    "X0,Y0,X1,Y1 to project them onto the corridor",
                )
        indices, named_unit = find_columns(table, SURVEY_COLUMNS, roles + ["mag_x", "mag_y", "mag_z"])
    unit = resolve_unit(source, unit, named_unit)
    values, _ = numeric_rows(table, indices, report)
    return values, indices, unit


def import_survey_csv(
    path: str | os.PathLike[str],
    *,
    unit: str | None,
    cell_length_m: float,
    path_xy: Sequence[float] | np.ndarray | None = None,
    max_offset_m: float | None = None,
    columns: Sequence[str] | None = None,
    origin_m: float = 0.0,
    corridor: str | None = None,
    n_cells: int | None = None,
) -> tuple[Survey, ImportReport]:
    """Read a survey from a CSV of positions and 3-axis field values, averaged into cells.

    Parameters
    ----------
    path : path-like
        The CSV file (``,``, ``;`` or tab separated, one header line).
    unit : str or None
        ``"uT"``, ``"nT"`` or ``"a.u."`` (aliases: µT, au); None to take it from the column names.
    cell_length_m : float
        G, the cell length in metres.
    path_xy : sequence of float, shape (2 V,), or None
        2-D mode: the corridor's polyline ``X0, Y0, X1, Y1, ...`` in the file's coordinates (metres).
        Points within ``max_offset_m`` are projected onto it; their distance from its first vertex is
        the position along the corridor.  None: 1-D mode, a distance column.
    max_offset_m : float or None
        2-D mode: the largest distance from the polyline kept; default ``min(G / 2, 0.5)``.
    columns : sequence of str or None
        Column names ``X, Y, MX, MY, MZ`` (2-D) or ``D, MX, MY, MZ`` (1-D), instead of guessing.
    origin_m : float
        1-D mode: the distance at the outer edge of cell 1.
    corridor : str or None
        The corridor name; default the file's stem.
    n_cells : int or None
        Number of cells; default: 2-D ``ceil(path length / G)``, 1-D enough to hold the farthest point.

    Returns
    -------
    survey : Survey
        Cell means, per-axis std and counts (0 and NaN for empty cells), the signature in the file's
        own axes and unit.
    report : ImportReport
    """
    source = Path(path)
    report = ImportReport(str(source))
    if not cell_length_m > 0:
        raise SessionError(source, f"--cell-length must be positive, got {cell_length_m}")
    table = read_table(source, report, what="survey")
    two_d = path_xy is not None
    if two_d and origin_m != 0.0:
        raise SessionError(
            source, "--origin is for 1-D distance columns; with --path, distance starts at X0,Y0"
        )
    if not two_d and max_offset_m is not None:
        raise SessionError(source, "--max-offset needs --path (2-D positions)")
    if max_offset_m is not None and not max_offset_m >= 0:
        raise SessionError(source, f"--max-offset must be >= 0, got {max_offset_m}")
    values, indices, unit = _survey_values(source, table, report, columns=columns, unit=unit, two_d=two_d)
    field_values = values[:, -3:]
    options: dict[str, str] = {"cell_length_m": f"{cell_length_m:g}"}
    if two_d:
        vertices = parse_path(path_xy if path_xy is not None else [], source)
        offset_limit = min(cell_length_m / 2, 0.5) if max_offset_m is None else float(max_offset_m)
        along, offset, beyond = project_onto_polyline(values[:, :2], vertices)
        far = offset > offset_limit + EPS
        if np.any(far):
            report.add(
                "off_path", int(far.sum()), f"points farther than {offset_limit:g} m from the path ignored"
            )
        past = beyond & ~far
        if np.any(past):
            report.add("beyond_path_ends", int(past.sum()), "points past the ends of the path ignored")
        keep = ~far & ~past
        length = float(np.linalg.norm(np.diff(vertices, axis=0), axis=1).sum())
        default_cells = int(np.ceil(length / cell_length_m - 1e-6))
        options.update(
            path=",".join(f"{v:g}" for v in vertices.ravel()),
            max_offset_m=f"{offset_limit:g}",
            path_length_m=f"{length:g}",
        )
    else:
        along = values[:, 0] - origin_m
        before = along < -EPS
        if np.any(before):
            report.add("before_origin", int(before.sum()), f"points before the origin {origin_m:g} m ignored")
        keep = ~before
        along = np.maximum(along, 0.0)
        default_cells = int(np.floor(along[keep].max() / cell_length_m + EPS)) + 1 if keep.any() else 0
        options["origin_m"] = f"{origin_m:g}"
    if not np.any(keep):
        raise SessionError(
            source, f"no point lies on the corridor ({table.rows_read} rows read, {values.shape[0]} valid)"
        )
    cells = default_cells if n_cells is None else int(n_cells)
    if cells < 1:
        raise SessionError(source, f"--n-cells must be at least 1, got {cells}")
    if cells > MAX_CELLS:
        raise SessionError(
            source,
            f"{cells} cells of {cell_length_m:g} m ({cells * cell_length_m:.3g} m) is more than {MAX_CELLS}: "
            "check --cell-length, --n-cells and the unit of the distance column",
        )
    along, field_kept = along[keep], field_values[keep]
    outside = along >= cells * cell_length_m + EPS
    if np.any(outside):
        report.add("beyond_path_ends", int(outside.sum()), f"points past cell {cells} ignored")
        along, field_kept = along[~outside], field_kept[~outside]
    mean, std, count = bin_cells(along, field_kept, cells, cell_length_m)
    if count.sum() == 0:
        raise SessionError(source, "no point falls in any cell")
    empty = [int(i) + 1 for i in np.flatnonzero(count == 0)]
    if empty:
        report.add(
            "empty_cells",
            len(empty),
            f"{list_some(empty, 'cells' if len(empty) > 1 else 'cell')} "
            f"{'have' if len(empty) > 1 else 'has'} no point (stored as count 0 / NaN)",
        )
    median_norm = check_magnitude(source, mean[count > 0], unit, "survey")
    if columns is not None:
        options["columns"] = ",".join(columns)
    else:
        options["columns"] = ",".join(table.header[i].strip() for i in indices)
    options_text = " ".join(f"{k}={v}" for k, v in options.items())
    metadata = _import_metadata(
        source,
        "magloc import survey",
        options_text,
        unit,
        table,
        values,
        int(count.sum()),
        median_norm,
        report,
    )
    survey = Survey(
        corridor=corridor if corridor else source.stem,
        cell_length_m=float(cell_length_m),
        signature_nav=mean,
        std_nav=std,
        count=count,
        unit=unit,
        device="",
        created="",
        metadata=metadata,
    )
    return survey, report


def import_floor_csv(
    path: str | os.PathLike[str],
    lines: Sequence[CorridorLine],
    *,
    unit: str | None,
    cell_length_m: float,
    max_offset_m: float | None = None,
    columns: Sequence[str] | None = None,
    junction_tolerance_m: float = JUNCTION_TOLERANCE_M,
    name: str | None = None,
    lines_source: str = "",
) -> tuple[Floor, ImportReport]:
    """Read a floor from a CSV grid of x, y positions and 3-axis field values: cells along each corridor
    line, as :func:`import_survey_csv` makes them along one ``path_xy``, and junctions where lines meet.

    Parameters
    ----------
    path : path-like
        The CSV grid (the layout of :func:`import_survey_csv` in 2-D mode: ``X, Y, MX, MY, MZ``).
    lines : sequence of CorridorLine
        The corridors' centre lines in the grid's coordinates
        (:func:`sessions.floor_geojson.read_corridor_lines`).
    unit, cell_length_m, max_offset_m, columns
        As for :func:`import_survey_csv` (``max_offset_m`` applies to every line).
    junction_tolerance_m : float
        Lines meeting within this distance (m) are joined (:func:`sessions.floor.find_junctions`).
    name : str or None
        The floor's name; default the CSV's stem.
    lines_source : str
        Where the lines came from (stored in the metadata).

    Returns
    -------
    floor : Floor
        One corridor per line, in the given order.  The field values are taken as given in the grid's own
        axes, which are the floor frame (x, y on the plan, z up): each corridor's ``signature_floor`` is its
        cell means as read, and ``floor.survey(i)`` rotates them into the corridor's frame.  A point within
        ``max_offset_m`` of several lines (at a junction) counts in each.
    report : ImportReport
        Rows skipped, points on no corridor (``off_floor``), empty cells per corridor.
    """
    source = Path(path)
    report = ImportReport(str(source))
    if not cell_length_m > 0:
        raise SessionError(source, f"--cell-length must be positive, got {cell_length_m}")
    if max_offset_m is not None and not max_offset_m >= 0:
        raise SessionError(source, f"--max-offset must be >= 0, got {max_offset_m}")
    if not junction_tolerance_m >= 0:
        raise SessionError(source, f"--junction-tolerance must be >= 0, got {junction_tolerance_m}")
    if not lines:
        raise SessionError(source, "no corridor lines given")
    table = read_table(source, report, what="survey")
    values, indices, unit = _survey_values(source, table, report, columns=columns, unit=unit, two_d=True)
    if values.shape[0] == 0:
        raise SessionError(source, f"no usable row ({table.rows_read} rows read)")
    points, field_values = values[:, :2], values[:, -3:]
    offset_limit = min(cell_length_m / 2, 0.5) if max_offset_m is None else float(max_offset_m)
    low, high = points.min(axis=0) - offset_limit, points.max(axis=0) + offset_limit
    (x0, y0), (x1, y1) = points.min(axis=0), points.max(axis=0)
    grid_box = f"x {x0:g} .. {x1:g}, y {y0:g} .. {y1:g}"
    on_any = np.zeros(points.shape[0], dtype=bool)
    corridors: list[Corridor] = []
    for line in lines:
        outside = np.flatnonzero(np.any((line.xy < low - EPS) | (line.xy > high + EPS), axis=1))
        if outside.size:
            v = line.xy[outside[0]]
            raise SessionError(
                source,
                f"corridor {line.name!r} runs outside the grid ({grid_box}): its point {int(outside[0]) + 1} "
                f"({v[0]:g}, {v[1]:g}) is more than {offset_limit:g} m beyond it",
            )
        along, offset, beyond = project_onto_polyline(points, line.xy)
        on = (offset <= offset_limit + EPS) & ~beyond
        if not np.any(on):
            raise SessionError(
                source, f"corridor {line.name!r}: no grid point lies within {offset_limit:g} m of its line"
            )
        cells = int(np.ceil(line.length_m / cell_length_m - 1e-6))
        if cells > MAX_CELLS:
            raise SessionError(
                source,
                f"corridor {line.name!r}: {cells} cells of {cell_length_m:g} m is more than {MAX_CELLS}",
            )
        on &= along < cells * cell_length_m + EPS
        on_any |= on
        mean, std, count = bin_cells(along[on], field_values[on], cells, cell_length_m)
        empty = [int(i) + 1 for i in np.flatnonzero(count == 0)]
        if empty:
            report.add(
                "empty_cells",
                len(empty),
                f"corridor {line.name!r}: {list_some(empty, 'cells' if len(empty) > 1 else 'cell')} "
                f"{'have' if len(empty) > 1 else 'has'} no point (stored as count 0 / NaN)",
            )
        corridors.append(Corridor(line.name, line.xy, mean, std, count))
    off = int((~on_any).sum())
    if off:
        report.add(
            "off_floor", off, f"points farther than {offset_limit:g} m from every corridor line ignored"
        )
    all_means = np.concatenate([c.signature_floor[c.count > 0] for c in corridors])
    median_norm = check_magnitude(source, all_means, unit, "survey")
    used_columns = list(columns) if columns is not None else [table.header[i].strip() for i in indices]
    options = {
        "cell_length_m": f"{cell_length_m:g}",
        "floor": lines_source,
        "max_offset_m": f"{offset_limit:g}",
        "junction_tolerance_m": f"{junction_tolerance_m:g}",
        "columns": ",".join(used_columns),
    }
    options_text = " ".join(f"{k}={v}" for k, v in options.items() if v)
    metadata = _import_metadata(
        source,
        "magloc import survey --floor",
        options_text,
        unit,
        table,
        values,
        int(on_any.sum()),
        median_norm,
        report,
    )
    floor = Floor(
        name=name if name else source.stem,
        cell_length_m=float(cell_length_m),
        corridors=tuple(corridors),
        junctions=tuple(find_junctions([c.polyline_xy for c in corridors], junction_tolerance_m)),
        unit=unit,
        metadata=metadata,
    )
    return floor, report


__all__ = ["MAX_CELLS", "import_floor_csv", "import_survey_csv"]


def _import_metadata(
    source: Path,
    importer: str,
    options_text: str,
    unit: str,
    table: Table,
    values: np.ndarray,
    points_used: int,
    median_norm: float,
    report: ImportReport,
) -> dict[str, str]:
    """What an imported survey or floor records about its source and import."""
    metadata = {
        "source_file": source.name,
        "source_path": str(source.resolve()),
        "importer": importer,
        "importer_options": options_text,
        "unit": unit,
        "rows_read": str(table.rows_read),
        "rows_skipped": str(table.rows_read - values.shape[0]),
        "points_used": str(points_used),
        "median_field_norm": f"{median_norm:.6g}",
        "import_report": report.summary(),
    }
    bad_lines = skipped_lines(report)
    if bad_lines:
        metadata["skipped_lines"] = bad_lines
    return metadata
