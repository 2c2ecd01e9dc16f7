"""The synthetic world: a simulated corridor field, its survey, and a belt-worn walker.

The models, their parameters and equations are documented in ``docs/simulator.md``.  Everything is
reproducible from integer seeds; each random stream is ``numpy.random.default_rng([seed, TAG])`` with a
tag per purpose (corridor, survey, person, walk), so one seed can serve all of them independently.
Magnetic values are in a.u. (Xsens arbitrary units), accelerations in m/s², rates in rad/s.

This module is the public face; the work is done in :mod:`sessions.sim`, one module per idea.
"""

from __future__ import annotations

from .sim.corridor import GENERATOR, CorridorField, corridor_from_json, corridor_from_survey, make_corridor
from .sim.field_terms import earth_field_nav
from .sim.person import Person, mount_rotation, paper_persons, random_person
from .sim.physics import GRAVITY
from .sim.route import check_route, format_route, leg_endpoints_m, parse_route
from .sim.survey import bar_samples, simulate_survey
from .sim.walk import simulate_walk

__all__ = [
    "GENERATOR",
    "GRAVITY",
    "CorridorField",
    "Person",
    "bar_samples",
    "check_route",
    "corridor_from_json",
    "corridor_from_survey",
    "earth_field_nav",
    "format_route",
    "leg_endpoints_m",
    "make_corridor",
    "mount_rotation",
    "paper_persons",
    "parse_route",
    "random_person",
    "simulate_survey",
    "simulate_walk",
]
