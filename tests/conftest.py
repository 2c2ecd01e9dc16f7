"""Shared fixtures for the localizer tests: one small simulated corridor, its survey and a few walks.

Everything is session scoped and cached: the corridor is 30 cells of G = 1.495 m (44.85 m), the
survey averages 200 bar samples per cell, and walks are simulated on demand by
:func:`sim_walk` (seeded, cached by its arguments).  The whole world costs well under a second.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from sessions import save_survey, save_walk
from sessions.model import Survey, Walk
from sessions.synthetic import (
    CorridorField,
    Person,
    make_corridor,
    paper_persons,
    parse_route,
    simulate_survey,
    simulate_walk,
)

G = 1.495
"""Cell length of the test corridor, m (the paper's)."""
N_CELLS = 30
CORRIDOR_SEED = 7
ROUND_TRIP = "1-30,30-1"
ONE_WAY = "1-30"


@dataclass(frozen=True)
class World:
    """The simulated corridor and its survey (a.u.)."""

    corridor: CorridorField
    survey: Survey
    cell_length_m: float
    n_cells: int


@functools.cache
def _world() -> World:
    corridor = make_corridor(N_CELLS * G, seed=CORRIDOR_SEED)
    survey = simulate_survey(corridor, n_cells=N_CELLS, cell_length_m=G, seed=CORRIDOR_SEED, samples=200)
    return World(corridor, survey, G, N_CELLS)


def person_for(seed: int) -> Person:
    """One of the paper's persons A–I (chosen by the seed), with seed-drawn gait and mounting."""
    return paper_persons(seed)[seed % 9]


@functools.lru_cache(maxsize=64)
def _sim_walk(seed: int, route: str, acc_noise: float) -> Walk:
    world = _world()
    return simulate_walk(
        world.corridor,
        person_for(seed),
        route=parse_route(route),
        cell_length_m=G,
        seed=100 + seed,
        acc_noise=acc_noise,
    )


def sim_walk(seed: int, route: str = ROUND_TRIP, acc_noise: float = 0.15) -> Walk:
    """A simulated walk of person_for(seed) along ``route`` (cached; treat it as read-only)."""
    return _sim_walk(seed, route, acc_noise)


def standing(duration_s: float = 8.0, rate_hz: float = 100.0, seed: int = 0) -> Walk:
    """A walker standing still: gravity + noise on a tilted sensor, a constant field + noise."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * rate_hz)
    up = np.array([0.99, 0.1, 0.05])
    up /= np.linalg.norm(up)
    acc = 9.81 * up[None, :] + rng.normal(0.0, 0.05, (n, 3))
    mag = np.array([0.3, -0.4, 0.5])[None, :] + rng.normal(0.0, 0.005, (n, 3))
    gyr = rng.normal(0.0, 0.01, (n, 3))
    return Walk(time_s=np.arange(n) / rate_hz, acc_body=acc, mag_body=mag, gyr_body=gyr)


@pytest.fixture(scope="session")
def world() -> World:
    return _world()


@pytest.fixture(scope="session")
def walk_factory() -> Callable[..., Walk]:
    """``walk_factory(seed, route="1-30,30-1", acc_noise=0.15)`` → a cached simulated walk."""
    return sim_walk


@pytest.fixture(scope="session")
def standing_walk() -> Walk:
    return standing()


@dataclass(frozen=True)
class SavedFiles:
    survey: Path
    round_trip: Path
    one_way: Path
    standing: Path
    directory: Path


@pytest.fixture(scope="session")
def saved(tmp_path_factory: pytest.TempPathFactory) -> SavedFiles:
    """The world's survey and a few walks written as HDF5 session files (for the CLI tests)."""
    d = tmp_path_factory.mktemp("localizer_sessions")
    files = SavedFiles(d / "survey.h5", d / "round_trip.h5", d / "one_way.h5", d / "standing.h5", d)
    save_survey(_world().survey, files.survey)
    save_walk(sim_walk(0, ROUND_TRIP), files.round_trip)
    save_walk(sim_walk(1, ONE_WAY), files.one_way)
    save_walk(standing(), files.standing)
    return files
