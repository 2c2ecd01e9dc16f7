"""The synthetic world: a simulated corridor field, its survey, and a belt-worn walker; a simulated floor
(corridors joined at junctions), its survey, and walks through it.

The models, their parameters and equations are documented in ``docs/simulator.md``.  Everything is
reproducible from integer seeds; each random stream is ``numpy.random.default_rng([seed, TAG])`` with a
tag per purpose (corridor, survey, person, walk), so one seed can serve all of them independently.
Magnetic values are in a.u. (Xsens arbitrary units), accelerations in m/s², rates in rad/s.

This module is the public face; the work is done in :mod:`sessions.sim`, one module per idea.
"""

from __future__ import annotations

from .sim.corridor import GENERATOR, CorridorField, corridor_from_json, corridor_from_survey, make_corridor
from .sim.field_terms import earth_field_nav
from .sim.floor_field import (
    FloorField,
    GridField,
    floor_field_from_survey,
    grid_field_from_csv,
    make_floor_field,
)
from .sim.floor_layouts import layout_lines, simulate_floor_survey
from .sim.floor_walk import (
    FloorLeg,
    format_floor_route,
    parse_floor_route,
    random_floor_route,
    simulate_floor_walk,
)
from .sim.person import Person, mount_rotation, paper_persons, random_person
from .sim.physics import GRAVITY
from .sim.route import check_route, format_route, leg_endpoints_m, parse_route
from .sim.survey import bar_samples, simulate_survey
from .sim.walk import simulate_walk

__all__ = [
    "GENERATOR",
    "GRAVITY",
    "CorridorField",
    "FloorField",
    "FloorLeg",
    "GridField",
    "Person",
    "bar_samples",
    "check_route",
    "corridor_from_json",
    "corridor_from_survey",
    "earth_field_nav",
    "floor_field_from_survey",
    "format_floor_route",
    "grid_field_from_csv",
    "layout_lines",
    "make_floor_field",
    "format_route",
    "leg_endpoints_m",
    "make_corridor",
    "mount_rotation",
    "paper_persons",
    "parse_floor_route",
    "parse_route",
    "random_floor_route",
    "random_person",
    "simulate_floor_survey",
    "simulate_floor_walk",
    "simulate_survey",
    "simulate_walk",
]
