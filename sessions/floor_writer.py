"""Write a floor survey cell by cell, crash-safe and resumable (``magloc survey --floor``).

Public face::

    n_cells_along(polyline_xy, cell_length_m) -> int       # cells a line holds: ceil(length / G)
    resumable_floor(path, cell_length_m=G, lines=[...]) -> Floor | None   # SessionError: another layout
    FloorSurveyWriter(path, name=..., cell_length_m=G, lines=[CorridorLine, ...])
        .missing(i) -> [cells], .write_cell(i, cell, mean_floor, std_floor, count), .floor(), .close()

The file is a version-2 floor survey (docs/formats.md, "Floor survey") from the first moment: every
corridor's datasets at full size (NaN / 0), junctions found from the lines.  Each finished cell is flushed
and fsynced, as :class:`sessions.SurveyWriter` does for one corridor, in the working format
(:data:`sessions.hdf5.WORKING_LIBVER`, so a cut survey opens without ``h5clear``); closing rewrites it in
the finished, checksummed format.  Opening an existing file with the same layout (corridor names in order,
lines, G) resumes it; any other layout is refused with one :class:`SessionError`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

from .errors import SessionError
from .floor import JUNCTION_TOLERANCE_M, Corridor, Floor, find_junctions, polyline_knots
from .floor_geojson import CorridorLine
from .hdf5 import WORKING_LIBVER, _catching, _load_floor, _save_floor, load_floor, read_floor, save_floor

_LINE_ATOL_M = 1e-6
"""Two lines are the same layout when every vertex agrees within this (m): what float64 round trips
through GeoJSON text and HDF5 keep."""


def n_cells_along(polyline_xy: np.ndarray, cell_length_m: float) -> int:
    """Cells along a line of length L: ``ceil(L / G)`` (the last one may be short), at least 1 — as
    ``magloc import survey --path`` bins a 2-D path."""
    length = float(polyline_knots(np.asarray(polyline_xy, dtype=np.float64))[-1])
    return max(1, int(np.ceil(length / cell_length_m - 1e-6)))


def _describe(names: Sequence[str], cells: Sequence[int], cell_length_m: float) -> str:
    parts = ", ".join(f"{n} ({c})" for n, c in zip(names, cells, strict=True))
    return f"{len(names)} corridor(s) {parts} of {cell_length_m:g} m cells"


def _blank_floor(
    name: str, cell_length_m: float, lines: Sequence[CorridorLine], junction_tolerance_m: float
) -> Floor:
    """The floor of ``lines`` with every cell missing (NaN, count 0)."""
    if not lines:
        raise ValueError("a floor survey needs at least one corridor")
    cells = [n_cells_along(line.xy, cell_length_m) for line in lines]
    return Floor(
        name=name,
        cell_length_m=cell_length_m,
        corridors=tuple(
            Corridor(line.name, line.xy, np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.zeros(n))
            for line, n in zip(lines, cells, strict=True)
        ),
        junctions=tuple(find_junctions([np.asarray(x.xy) for x in lines], junction_tolerance_m)),
    )


def resumable_floor(
    path: str | os.PathLike[str], *, cell_length_m: float, lines: Sequence[CorridorLine]
) -> Floor | None:
    """The floor survey at ``path`` if it can be resumed with this layout, None when there is no file.

    Raises
    ------
    SessionError
        The file is not a readable floor survey, or holds another layout (corridor names in order, their
        lines within 1 µm, G): one line saying both layouts.
    """
    path = Path(path)
    if not path.exists():
        return None
    existing = load_floor(path)
    wanted = _blank_floor("", cell_length_m, lines, JUNCTION_TOLERANCE_M)
    have = [c.name for c in existing.corridors]
    want = [c.name for c in wanted.corridors]
    same_g = bool(np.isclose(existing.cell_length_m, cell_length_m))
    same = (
        have == want
        and same_g
        and all(
            a.polyline_xy.shape == b.polyline_xy.shape
            and np.allclose(a.polyline_xy, b.polyline_xy, rtol=0.0, atol=_LINE_ATOL_M)
            and a.n_cells == b.n_cells
            for a, b in zip(existing.corridors, wanted.corridors, strict=True)
        )
    )
    if not same:
        raise SessionError(
            path,
            "holds a floor of "
            + _describe(have, [c.n_cells for c in existing.corridors], existing.cell_length_m)
            + "; cannot resume it as "
            + _describe(want, [c.n_cells for c in wanted.corridors], cell_length_m)
            + (" (same names, other lines)" if have == want and same_g else ""),
        )
    return existing


class FloorSurveyWriter:
    """A floor survey on disk, filled one cell at a time (each flushed and fsynced).

    Parameters
    ----------
    path : path-like
        The floor survey file; an existing one is resumed (its layout must be the one given here).
    name : str
        The floor's name (stored; on resume the stored name is kept).
    cell_length_m : float
        G, m, one for every corridor.
    lines : sequence of CorridorLine
        The corridors in survey order; corridor ``i`` has :func:`n_cells_along` its line cells.
    unit, device, metadata
        As for :class:`sessions.SurveyWriter`.
    junction_tolerance_m : float
        Passed to :func:`sessions.floor.find_junctions`.

    Raises
    ------
    SessionError
        The existing file is not a floor survey magloc can read, or holds another layout.
    ValueError
        The lines themselves are unusable (repeated names, a line of fewer than two distinct points).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        name: str,
        cell_length_m: float,
        lines: Sequence[CorridorLine],
        unit: str = "a.u.",
        device: str = "",
        metadata: dict[str, str] | None = None,
        junction_tolerance_m: float = JUNCTION_TOLERANCE_M,
    ) -> None:
        self.path = Path(path)
        existing = resumable_floor(self.path, cell_length_m=cell_length_m, lines=lines)
        if existing is not None:
            _save_floor(existing, self.path, WORKING_LIBVER)  # a finished file is in LIBVER
            self._floor = existing
        else:
            self._floor = _blank_floor(name, cell_length_m, lines, junction_tolerance_m)
            self._floor = dataclasses.replace(
                self._floor, unit=unit, device=device, metadata=dict(metadata or {})
            )
            _save_floor(self._floor, self.path, WORKING_LIBVER)
        self._file = h5py.File(self.path, "r+")
        self._keys = sorted(self._file["corridors"].keys())

    # -- what is there --------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return [c.name for c in self._floor.corridors]

    @property
    def cell_length_m(self) -> float:
        return float(self._floor.cell_length_m)

    @property
    def corridors(self) -> tuple[Corridor, ...]:
        """The corridors' names and lines (their signatures as when the writer was opened)."""
        return self._floor.corridors

    def n_cells(self, corridor: int) -> int:
        return self._floor.corridors[corridor].n_cells

    def missing(self, corridor: int) -> list[int]:
        """1-based numbers of the cells of ``corridor`` not yet recorded."""
        count = self._file["corridors"][self._keys[corridor]]["count"][()]
        return [int(i) + 1 for i in np.flatnonzero(count <= 0)]

    # -- writing --------------------------------------------------------------------------------------

    def write_cell(
        self, corridor: int, cell: int, mean_floor: np.ndarray, std_floor: np.ndarray, count: int
    ) -> None:
        """Store cell ``cell`` (1-based) of corridor ``corridor`` (0-based), floor frame, and flush it."""
        if not 0 <= corridor < len(self._keys):
            raise ValueError(f"corridor index {corridor} is outside 0..{len(self._keys) - 1}")
        n = self.n_cells(corridor)
        if not 1 <= cell <= n:
            raise ValueError(f"cell {cell} is outside 1..{n} of corridor {self.names[corridor]!r}")
        g = self._file["corridors"][self._keys[corridor]]
        g["signature_nav"][cell - 1] = np.asarray(mean_floor, dtype=np.float64)
        g["std_nav"][cell - 1] = np.asarray(std_floor, dtype=np.float64)
        g["count"][cell - 1] = int(count)
        self._file.flush()
        os.fsync(self._file.id.get_vfd_handle())

    def floor(self) -> Floor:
        """The floor as recorded so far (read from the file)."""
        self._file.flush()
        return read_floor(self._file, self.path)

    def close(self) -> None:
        """Close the file and rewrite it in the finished, checksummed format.  Idempotent."""
        if self._file.id.valid:
            self._file.close()
            save_floor(_catching(_load_floor, self.path), self.path)

    def __enter__(self) -> FloorSurveyWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["FloorSurveyWriter", "n_cells_along", "resumable_floor"]
