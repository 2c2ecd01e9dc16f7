"""What a session file is by its first bytes (never by its name): the one place the two magics live."""

from __future__ import annotations

import os

from .safe_open import read_head

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def sniff(path: str | os.PathLike[str]) -> str:
    """``"hdf5"``, ``"mcap"``, ``"mcap-cut"`` (a file that ends inside the MCAP magic) or ``""`` (neither,
    or empty).  Anything but a regular file (a directory, a FIFO, a device, a link loop) raises
    :class:`~sessions.errors.SessionError` naming what it is; a FIFO is never opened for a blocking read."""
    head = read_head(path, max(len(HDF5_MAGIC), len(MCAP_MAGIC)))
    if head == HDF5_MAGIC:
        return "hdf5"
    if head == MCAP_MAGIC:
        return "mcap"
    if head and MCAP_MAGIC.startswith(head):
        return "mcap-cut"
    return ""
