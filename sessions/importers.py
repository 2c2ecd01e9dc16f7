"""Importers for surveys and walks recorded by others (CSV maps, Android logs, GetSensorData logs).

Every importer returns the session object and an :class:`ImportReport` listing each problem found
(bad rows, unsorted or duplicated timestamps, gaps, mixed rates, trimmed samples, empty cells ...):
nothing is dropped without being reported.  Usage, formats and the alignment rules: ``docs/import.md``.

This module is the public face; the work is done by one module per idea:

* :mod:`sessions.import_tables` — column spellings, magnetic and time units, file layouts;
* :mod:`sessions.import_report` — :class:`ImportIssue`, :class:`ImportReport`;
* :mod:`sessions.table_reading` — a delimited text file → rows, numbers, named columns;
* :mod:`sessions.survey_binning` — projection onto the corridor, averaging into cells;
* :mod:`sessions.survey_import` — :func:`import_survey_csv`;
* :mod:`sessions.align` — sensor streams → one time base;
* :mod:`sessions.walk_formats` — one module per walk format, and the walk assembly;
* :mod:`sessions.cli_values` — comma-separated option values.
"""

from __future__ import annotations

from .align import (
    CLOCK_OFFSET_REPORT_S,
    GAP_FACTOR,
    IRREGULAR_TOLERANCE,
    MIXED_RATE_TOLERANCE,
    RATE_RANGE_HZ,
)
from .cli_values import parse_floats, split_names
from .import_report import MAX_LISTED, ImportIssue, ImportReport
from .import_tables import (
    ANDROID_FILES,
    GSD_STREAMS,
    PLAUSIBLE_NORM,
    SURVEY_COLUMNS,
    TIME_COLUMNS,
    TIME_UNITS,
    UNIT_ALIASES,
    VECTOR_COLUMNS,
    normalise_unit,
)
from .survey_import import MAX_CELLS, import_floor_csv, import_survey_csv
from .walk_formats import import_walk_android, import_walk_csv, import_walk_getsensordata

__all__ = [
    "ANDROID_FILES",
    "CLOCK_OFFSET_REPORT_S",
    "GAP_FACTOR",
    "GSD_STREAMS",
    "IRREGULAR_TOLERANCE",
    "MAX_CELLS",
    "MAX_LISTED",
    "MIXED_RATE_TOLERANCE",
    "PLAUSIBLE_NORM",
    "RATE_RANGE_HZ",
    "SURVEY_COLUMNS",
    "TIME_COLUMNS",
    "TIME_UNITS",
    "UNIT_ALIASES",
    "VECTOR_COLUMNS",
    "ImportIssue",
    "ImportReport",
    "import_floor_csv",
    "import_survey_csv",
    "import_walk_android",
    "import_walk_csv",
    "import_walk_getsensordata",
    "normalise_unit",
    "parse_floats",
    "split_names",
]
