"""What a session file is by its first bytes (never by its name): the one place the two magics live."""

from __future__ import annotations

import os

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def sniff(path: str | os.PathLike[str]) -> str:
    """``"hdf5"``, ``"mcap"``, ``"mcap-cut"`` (a file that ends inside the MCAP magic) or ``""`` (neither,
    or empty). The caller checks that ``path`` is a readable file."""
    with open(path, "rb") as fh:
        head = fh.read(max(len(HDF5_MAGIC), len(MCAP_MAGIC)))
    if head == HDF5_MAGIC:
        return "hdf5"
    if head == MCAP_MAGIC:
        return "mcap"
    if head and MCAP_MAGIC.startswith(head):
        return "mcap-cut"
    return ""
