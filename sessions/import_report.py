"""What an import found wrong: an :class:`ImportIssue` per kind of problem, in an :class:`ImportReport`.

Nothing an importer drops goes unreported; the kinds are listed in ``docs/import.md`` ("Report kinds").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

MAX_LISTED = 5  # line numbers / cells listed in one report line


@dataclass(frozen=True)
class ImportIssue:
    """One kind of problem met while importing.

    Attributes
    ----------
    kind : str
        Short name: ``non_numeric``, ``wrong_field_count``, ``nan``, ``blank_line``, ``unsorted``,
        ``duplicate_time``, ``gap``, ``irregular_intervals``, ``mixed_rates``, ``clock_offset``,
        ``trimmed``, ``off_path``, ``beyond_path_ends``, ``before_origin``, ``empty_cells``,
        ``ignored_lines``, ``comment_lines``, ``fix_outside_walk``.
    count : int
        How many rows, samples, points or cells it concerns.
    details : str
        Where (file, line numbers, times, cells), in words.
    """

    kind: str
    count: int
    details: str

    def line(self) -> str:
        return f"{self.kind}: {self.count} — {self.details}"


@dataclass
class ImportReport:
    """The issues found by one import, in the order met (diagnostics, filled while importing)."""

    source: str
    issues: list[ImportIssue] = field(default_factory=list)

    def add(self, kind: str, count: int, details: str) -> None:
        self.issues.append(ImportIssue(kind, int(count), details))

    def count(self, kind: str) -> int:
        """Total count of the issues of ``kind`` (0 when there are none)."""
        return sum(issue.count for issue in self.issues if issue.kind == kind)

    def kinds(self) -> list[str]:
        return [issue.kind for issue in self.issues]

    def lines(self) -> list[str]:
        """One line per issue, for stderr."""
        return [issue.line() for issue in self.issues]

    def summary(self) -> str:
        """All issues on one line (stored in the session's labels / metadata)."""
        return "; ".join(self.lines()) if self.issues else "no issues"


def list_some(values: Sequence[object], what: str = "lines") -> str:
    """``"lines 5, 6, 9, 12, 15 (and 3 more)"``: the first :data:`MAX_LISTED` values after ``what``."""
    shown = ", ".join(str(v) for v in values[:MAX_LISTED])
    more = f" (and {len(values) - MAX_LISTED} more)" if len(values) > MAX_LISTED else ""
    return f"{what} {shown}{more}"


def skipped_lines(report: ImportReport) -> str:
    """The details of the rows skipped for bad fields, on one line (a survey's ``skipped_lines``)."""
    bad = ("non_numeric", "nan", "wrong_field_count")
    return "; ".join(i.details for i in report.issues if i.kind in bad)


__all__ = ["MAX_LISTED", "ImportIssue", "ImportReport", "list_some", "skipped_lines"]
