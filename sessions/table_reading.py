"""Reading a delimited text file into rows, numbers and named columns, every skipped line reported."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SessionError
from .import_report import ImportReport, list_some
from .import_tables import split_unit


@dataclass(frozen=True)
class Table:
    """Rows of a delimited text file that have the header's field count, with their 1-based line numbers."""

    path: Path
    header: list[str]
    rows: list[list[str]]
    line_numbers: list[int]
    rows_read: int


def read_table(path: Path, report: ImportReport, *, what: str) -> Table:
    if not path.exists():
        raise SessionError(path, f"no such {what} file")
    if path.is_dir():
        raise SessionError(path, f"is a directory, expected a {what} CSV file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SessionError(path, f"unreadable: {exc.strerror}") from None
    if b"\x00" in data[:4096] or data[:4096].decode("utf-8", "replace").count("\ufffd") > 8:
        raise SessionError(path, f"is a binary file, not a {what} CSV (text) file")
    text = data.decode("utf-8-sig", errors="replace")
    lines = text.splitlines()
    delimiter = ","
    header: list[str] | None = None
    rows: list[list[str]] = []
    numbers: list[int] = []
    blank: list[int] = []
    comments: list[int] = []
    short: list[int] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            blank.append(number)
            continue
        if line.lstrip().startswith("#"):
            comments.append(number)
            continue
        if header is None:
            counts = {d: line.count(d) for d in (",", ";", "\t")}
            delimiter = max(counts, key=lambda d: counts[d]) if max(counts.values()) else ","
            header = next(csv.reader([line], delimiter=delimiter))
            continue
        fields = next(csv.reader([line], delimiter=delimiter))
        if len(fields) != len(header):
            short.append(number)
            continue
        rows.append(fields)
        numbers.append(number)
    if header is None:
        raise SessionError(path, "is empty (no header line)")
    rows_read = len(rows) + len(short)
    name = path.name
    if blank:
        report.add("blank_line", len(blank), f"{name}: blank {list_some(blank)} skipped")
    if comments:
        report.add("comment_lines", len(comments), f"{name}: '#' comment {list_some(comments)} skipped")
    if short:
        report.add(
            "wrong_field_count",
            len(short),
            f"{name}: rows without the header's {len(header)} fields skipped, {list_some(short)}",
        )
    return Table(path, header, rows, numbers, rows_read)


def numeric_rows(table: Table, columns: Sequence[int], report: ImportReport) -> tuple[np.ndarray, np.ndarray]:
    """The numeric values of ``columns`` for the rows where all are finite numbers; the rest reported.

    Returns
    -------
    values : ndarray, shape (N, len(columns))
    line_numbers : ndarray of int, shape (N,)
    """
    values: list[list[float]] = []
    kept: list[int] = []
    non_numeric: list[int] = []
    not_finite: list[int] = []
    for fields, number in zip(table.rows, table.line_numbers, strict=True):
        try:
            row = [float(fields[i]) for i in columns]
        except ValueError:
            non_numeric.append(number)
            continue
        if not all(np.isfinite(row)):
            not_finite.append(number)
            continue
        values.append(row)
        kept.append(number)
    name = table.path.name
    if non_numeric:
        report.add(
            "non_numeric",
            len(non_numeric),
            f"{name}: rows with a non-numeric value skipped, {list_some(non_numeric)}",
        )
    if not_finite:
        report.add(
            "nan",
            len(not_finite),
            f"{name}: rows with NaN or infinite values skipped, {list_some(not_finite)}",
        )
    if not values:
        raise SessionError(table.path, f"no valid rows ({table.rows_read} data rows read, none usable)")
    return np.asarray(values, dtype=np.float64).reshape(-1, len(columns)), np.asarray(kept, dtype=np.int64)


def find_columns(
    table: Table,
    roles: dict[str, tuple[str, ...]],
    wanted: Sequence[str],
) -> tuple[list[int], str | None]:
    """Indices of the columns playing each role in ``wanted``, and the unit their names say (if any)."""
    names = [split_unit(h) for h in table.header]
    indices: list[int] = []
    problems: list[str] = []
    units: set[str] = set()
    for role in wanted:
        hits = [i for i, (base, _) in enumerate(names) if base in roles[role]]
        if len(hits) == 1:
            indices.append(hits[0])
            unit = names[hits[0]][1]
            if unit is not None and role.startswith("mag"):
                units.add(unit)
        elif not hits:
            problems.append(f"no {role} column (spellings: {', '.join(roles[role][:6])}, ...)")
        else:
            problems.append(f"{role} is ambiguous ({', '.join(repr(table.header[i].strip()) for i in hits)})")
    if problems:
        found = ", ".join(repr(h.strip()) for h in table.header)
        raise SessionError(
            table.path, f"{'; '.join(problems)}; columns found: {found}; name them with --columns"
        )
    if len(units) > 1:
        raise SessionError(table.path, f"the field columns name different units: {sorted(units)}")
    return indices, (units.pop() if units else None)


def named_columns(table: Table, names: Sequence[str]) -> list[int]:
    headers = [h.strip().lower() for h in table.header]
    indices: list[int] = []
    missing: list[str] = []
    keys = [n.strip().lower() for n in names]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise SessionError(table.path, f"--columns names {', '.join(map(repr, repeated))} more than once")
    for name in names:
        key = name.strip().lower()
        if headers.count(key) == 1:
            indices.append(headers.index(key))
        elif headers.count(key) > 1:
            raise SessionError(table.path, f"column {name!r} appears {headers.count(key)} times")
        else:
            missing.append(name)
    if missing:
        found = ", ".join(repr(h.strip()) for h in table.header)
        names_missing = ", ".join(map(repr, missing))
        raise SessionError(table.path, f"no column named {names_missing}; columns found: {found}")
    return indices


def is_number(text: str) -> bool:
    try:
        return bool(np.isfinite(float(text)))
    except ValueError:
        return False


__all__ = ["Table", "find_columns", "is_number", "named_columns", "numeric_rows", "read_table"]
