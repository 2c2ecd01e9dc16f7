"""``magloc experiment NAME``: the paper's experiments replayed on the simulator (and on the KAIST
recordings), our figures printed beside the paper's.  One module per experiment, :mod:`.common` for
what they share; :func:`run` picks one by name."""

from __future__ import annotations

from ..errors import LocalizerError
from ..settings import LocalizerSettings
from .common import ExperimentResult

EXPERIMENTS = ("table3", "table4", "table6", "kaist", "missing", "realdata", "steps", "floor")
"""What ``magloc experiment`` runs."""

OWN_SETTINGS = ("table6",)
"""Experiments that use no localizer settings (Table 6 is the paper's Monte-Carlo of the matching rule at
fixed noise): the command refuses settings options for them rather than ignoring them."""


def run(
    name: str,
    *,
    settings: LocalizerSettings,
    settings_given: bool = True,
    seed: int = 2014,
    runs: int = 100,
    noise: float | None = None,
    data: str | None = None,
) -> ExperimentResult:
    """Run experiment ``name`` with ``settings`` (``settings_given``: the user chose them; else each
    experiment's own defaults where it has them — the KAIST runs start from the hand-held profile)."""
    if name == "table3":
        from .table3 import table3

        return table3(settings, seed)
    if name == "table4":
        from .table4 import table4

        return table4(settings, seed)
    if name == "table6":
        from .table6 import table6

        return table6(seed, runs=runs, noise=noise)
    if name == "kaist":
        from .kaist import kaist_experiment

        return kaist_experiment(data, settings if settings_given else None)
    if name == "realdata":
        from .realdata import realdata_experiment

        return realdata_experiment(data, settings if settings_given else None)
    if name == "missing":
        from .missing import missing_cells

        return missing_cells(settings, seed)
    if name == "steps":
        from .steps import steps_experiment

        return steps_experiment(settings if settings_given else None, seed, runs=min(runs, 8))
    if name == "floor":
        from .floor import floor_experiment

        return floor_experiment(data, settings if settings_given else None, seed)
    raise LocalizerError(f"unknown experiment {name!r}; expected one of {', '.join(EXPERIMENTS)}")


__all__ = ["EXPERIMENTS", "ExperimentResult", "run"]
