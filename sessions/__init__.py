"""Session files: surveys and walks, their data model, storage (HDF5, MCAP) and the synthetic world.

Public face::

    from sessions import Survey, Walk, WalkTruth, load_survey, save_survey, load_walk, save_walk
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import MaglocError, SessionError
from .floor import Corridor, Floor, Junction
from .hdf5 import (
    FORMAT_VERSION,
    SurveyWriter,
    load_floor,
    load_survey,
    load_walk_hdf5,
    save_floor,
    save_survey,
    save_walk,
)
from .magic import MCAP_MAGIC, sniff
from .model import MAG_UNITS, Survey, Walk, WalkTruth
from .safe_open import regular_file, run_guarded

__all__ = [
    "FORMAT_VERSION",
    "Corridor",
    "Floor",
    "Junction",
    "MAG_UNITS",
    "MCAP_MAGIC",
    "MaglocError",
    "SessionError",
    "Survey",
    "SurveyWriter",
    "Walk",
    "WalkTruth",
    "load_floor",
    "load_survey",
    "load_walk",
    "save_floor",
    "save_survey",
    "save_walk",
    "session_kind",
]


def session_kind(path: str | os.PathLike[str]) -> str:
    """``"survey"`` or ``"walk"`` for a magloc session file; raises :class:`SessionError` otherwise
    (a directory, FIFO, device or link loop is named as such; HDF5 is read through the crash guard)."""
    p = regular_file(path)
    what = sniff(p)
    if what in ("mcap", "mcap-cut"):
        return "walk"
    if what != "hdf5":
        raise SessionError(p, "neither an HDF5 nor an MCAP session file")
    kind = run_guarded(p, _hdf5_kind, p)
    if kind not in ("survey", "walk"):
        raise SessionError(p, "not a magloc session (no 'magloc_format' attribute)")
    return kind


def _hdf5_kind(p: Path) -> str:
    import h5py

    try:
        with h5py.File(p, "r") as f:
            kind = f.attrs.get("magloc_format", "")
    except OSError:
        raise SessionError(p, "unreadable HDF5 (truncated or damaged?)") from None
    except (RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise SessionError(p, f"unreadable HDF5 (damaged?): {type(exc).__name__}: {exc}") from None
    return kind.decode("utf-8", "replace") if isinstance(kind, bytes) else str(kind)


def load_walk(path: str | os.PathLike[str], *, growing: bool = False) -> Walk:
    """Read a walk from HDF5 or MCAP (chosen by the file's magic bytes, not its name); ``growing``: an
    MCAP still being recorded (its missing footer is not warned about)."""
    p = regular_file(path)
    if sniff(p) in ("mcap", "mcap-cut"):  # the whole magic, or a file cut inside it
        from .mcap_walk import read_walk_mcap

        return read_walk_mcap(p, growing=growing)
    return load_walk_hdf5(p)
