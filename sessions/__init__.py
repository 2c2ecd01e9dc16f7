"""Session files: surveys and walks, their data model, storage (HDF5, MCAP) and the synthetic world.

Public face::

    from sessions import Survey, Walk, WalkTruth, load_survey, save_survey, load_walk, save_walk
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import MaglocError, SessionError
from .hdf5 import FORMAT_VERSION, SurveyWriter, load_survey, load_walk_hdf5, save_survey, save_walk
from .magic import MCAP_MAGIC, sniff
from .model import MAG_UNITS, Survey, Walk, WalkTruth

__all__ = [
    "FORMAT_VERSION",
    "MAG_UNITS",
    "MCAP_MAGIC",
    "MaglocError",
    "SessionError",
    "Survey",
    "SurveyWriter",
    "Walk",
    "WalkTruth",
    "load_survey",
    "load_walk",
    "save_survey",
    "save_walk",
    "session_kind",
]


def session_kind(path: str | os.PathLike[str]) -> str:
    """``"survey"`` or ``"walk"`` for a magloc session file; raises :class:`SessionError` otherwise."""
    p = Path(path)
    if not p.is_file():
        raise SessionError(p, "no such file")
    what = sniff(p)
    if what in ("mcap", "mcap-cut"):
        return "walk"
    import h5py

    try:
        with h5py.File(p, "r") as f:
            kind = f.attrs.get("magloc_format", "")
    except OSError:
        problem = (
            "unreadable HDF5 (truncated or damaged?)"
            if what == "hdf5"
            else "neither an HDF5 nor an MCAP session file"
        )
        raise SessionError(p, problem) from None
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    if kind not in ("survey", "walk"):
        raise SessionError(p, "not a magloc session (no 'magloc_format' attribute)")
    return kind


def load_walk(path: str | os.PathLike[str], *, growing: bool = False) -> Walk:
    """Read a walk from HDF5 or MCAP (chosen by the file's magic bytes, not its name); ``growing``: an
    MCAP still being recorded (its missing footer is not warned about)."""
    p = Path(path)
    if p.is_file() and sniff(p) in ("mcap", "mcap-cut"):  # the whole magic, or a file cut inside it
        from .mcap_walk import read_walk_mcap

        return read_walk_mcap(p, growing=growing)
    return load_walk_hdf5(p)
