"""Where a command may write: never over one of its own inputs, never over an existing file unless asked.

Every command that writes a session file (``import``, ``simulate``, ``walk``, ``convert``, ``recover
--out``) calls :func:`check_output` before it reads or records anything, so a mistyped ``--out`` costs
nothing: the survey CSV given as ``--out``, or yesterday's walk of another person, stays as it was.
``magloc survey`` is the exception by design: an existing survey file is resumed, not replaced.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from .errors import SessionError


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        try:
            return a.resolve() == b.resolve()
        except (OSError, RuntimeError):  # a symlink loop: it cannot be the other one
            return False


SUFFIXES = {"HDF5": (".h5", ".hdf5"), "MCAP": (".mcap",)}
"""File name endings of the two session formats."""


def check_output(
    out: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str] | None] = (),
    overwrite: bool = False,
    writes: str = "HDF5",
) -> Path:
    """The path ``out`` if a command may write it; else a ``SessionError`` naming the reason.

    Refused: one of ``inputs`` (always, even with ``overwrite``), a folder, a path in a folder that does
    not exist, an existing file unless ``overwrite``, and a name ending like the other format than the one
    written (``writes``: "HDF5" or "MCAP"; ``--out w.mcap`` for an HDF5 walk). Other endings are allowed:
    files are recognised by their first bytes, not their names.
    """
    path = Path(out)
    for other, endings in SUFFIXES.items():
        if other != writes and path.suffix.lower() in endings:
            raise SessionError(
                out, f"this command writes {writes}, not {other}: name it {path.stem}{SUFFIXES[writes][0]}"
            )
    for source in inputs:
        if source is not None and _same_file(path, Path(source)):
            raise SessionError(out, "is also the input being read; choose another --out (nothing written)")
    if path.is_symlink() and not path.exists():
        raise SessionError(out, "is a symbolic link to nothing (or a loop); --out takes a file name")
    if path.is_dir():
        raise SessionError(out, "is a folder; --out takes a file name")
    if not path.parent.is_dir():
        raise SessionError(out, f"folder {str(path.parent)!r} does not exist")
    if path.exists() and not overwrite:
        raise SessionError(out, "exists; pass --overwrite to replace it (nothing was written)")
    return path


def warn_cell_length(cell_length_m: float) -> None:
    """One warning line on stderr for a cell length no corridor survey would use (the command goes on)."""
    import sys

    from .model import cell_length_warning

    text = cell_length_warning(cell_length_m)
    if text:
        print(f"magloc: warning: {text}", file=sys.stderr)
