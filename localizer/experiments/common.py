"""What every experiment shares: its result type, the paper's simulated corridor, and small helpers."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

N_CELLS = 60
CELL_LENGTH_M = 1.495  # the paper's corridor: 60 cells, 89.7 m


@dataclass(frozen=True)
class ExperimentResult:
    """What ``magloc experiment NAME`` prints (``text``) and, with ``--json``, outputs (``data``)."""

    text: str
    data: dict[str, Any]


def paper_world(seed: int) -> tuple[Any, Any]:
    """The paper's corridor (60 cells of 1.495 m) simulated, and its survey."""
    from sessions import synthetic

    field = synthetic.make_corridor(N_CELLS * CELL_LENGTH_M, seed=seed)
    survey = synthetic.simulate_survey(field, n_cells=N_CELLS, cell_length_m=CELL_LENGTH_M, seed=seed + 1)
    return field, survey


def fmt_h(h: Any) -> str:
    if h is None:
        return "-"
    return "[" + " ".join(f"{v:+.2f}" for v in h) + "]"


@contextlib.contextmanager
def quiet(name: str) -> Iterator[None]:
    """Log only errors from logger ``name`` inside the block."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)
