"""The floor's page, server side (no browser): one scene node per layer however many corridors, cells where
``floor.xy`` puts them, names that do not overlap, a walk's segments and route drawn from a hand-made
floor localization, the timeline moving the walker through the turns, and the page chosen by the file."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from localizer.estimator import localize
from localizer.results import Localization, RouteLeg
from localizer.search import Direction
from localizer.settings import LocalizerSettings
from sessions import Floor, load_walk, save_floor, save_survey, save_walk, synthetic
from viewer import floor_model
from viewer.floor_bench import grid_floor, loop_floor, scene_cost
from viewer.floor_page import FloorViewerState, page_class
from viewer.scene import ViewerState

CELLS, G = 30, 1.5


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A loop floor, a single-corridor survey and a walk on it (saved)."""
    d = tmp_path_factory.mktemp("floor")
    save_floor(loop_floor(G), d / "loop.h5")
    field = synthetic.make_corridor(CELLS * G, seed=3)
    save_survey(
        synthetic.simulate_survey(field, n_cells=CELLS, cell_length_m=G, samples=200, seed=3), d / "c.h5"
    )
    walk = synthetic.simulate_walk(
        field,
        synthetic.random_person(4, "P"),
        route=synthetic.parse_route("1-24,24-10"),
        cell_length_m=G,
        seed=4,
    )
    save_walk(walk, d / "walk.h5")
    return d


@pytest.fixture(scope="module")
def corridor_loc(folder: Path) -> Localization:
    """A real localization of the walk on its corridor (steps, segments, fits) to dress as a floor's."""
    from sessions import load_survey

    return localize(load_survey(folder / "c.h5"), load_walk(folder / "walk.h5"), LocalizerSettings.belt())


def on_floor(loc: Localization, floor: Floor, plan: list[tuple[int, float, float]]) -> Localization:
    """``loc`` as if localized on ``floor``: its located segments, in time order, placed one by one at
    ``plan``'s (corridor, start_m, end_m) (more segments than plan entries: the rest are left '?'), and
    the route one leg per segment (as ``route_of`` would make)."""
    segs, legs, k = [], [], 0
    for i, s in enumerate(loc.segments):
        if s.located and k < len(plan):
            c, a, b = plan[k]
            k += 1
            d = Direction.RIGHT if b > a else Direction.LEFT
            name = floor.corridors[c].name
            s = dataclasses.replace(s, corridor=c, corridor_name=name, start_m=a, end_m=b, direction=d)
            legs.append(RouteLeg(c, name, d, a, b, (i,)))
        elif s.located:
            s = dataclasses.replace(
                s, located=False, start_cell=None, end_cell=None, start_m=None, end_m=None
            )
        segs.append(s)
    assert k == len(plan), f"the walk has {k} located segments, the plan {len(plan)}"
    return dataclasses.replace(loc, segments=segs, floor=floor, route=tuple(legs))


@contextlib.contextmanager
def _page(path: Path, walks: list[Path] | None = None, **kw: Any) -> Iterator[FloorViewerState]:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    st = FloorViewerState(server, path, walks or [], folder=path.parent, **kw)
    try:
        yield st
    finally:
        st.close()
        server.stop()


def _show(st: FloorViewerState, loc: Localization, walk_path: Path) -> None:
    """Put ``loc`` on the page as walk ``walk_path``'s localization (what localize_floor will give)."""
    from viewer.model import WalkEntry

    st.walks = [WalkEntry(name=walk_path.name, path=walk_path, walk=load_walk(walk_path), loc=loc)]
    st.selected_walk = 0
    st.refresh()


def test_one_node_per_layer_whatever_the_number_of_corridors() -> None:
    few, many = scene_cost(grid_floor(5, 40)), scene_cost(grid_floor(50, 40))
    assert (few.corridors, many.corridors) == (5, 50)
    assert few.geometry_nodes == many.geometry_nodes
    # every node that is not a name: the same; the names are one label each, at most one per corridor
    assert few.all_nodes - few.label_nodes == many.all_nodes - many.label_nodes
    assert many.label_nodes - 1 <= 50


def test_cells_stand_where_floor_xy_puts_them(folder: Path) -> None:
    with _page(folder / "loop.h5") as st:
        floor = st.floor
        tiles = np.asarray(st.floor_layer.cells.vertices).reshape(-1, 4, 3).mean(axis=1)  # tile centres
        expected = np.concatenate(
            [floor.xy(i, c.cell_centres_s(floor.cell_length_m)) for i, c in enumerate(floor.corridors)]
        )
        assert tiles.shape == (floor.n_cells, 3)
        np.testing.assert_allclose(tiles[:, :2], expected, atol=1e-4)
        # one arrow per surveyed cell, from above its cell, along the floor-frame signature
        arrows = st.floor_layer.arrow_segments
        assert arrows.shape == (floor.n_cells, 2, 3)
        np.testing.assert_allclose(arrows[:, 0, :2], expected, atol=1e-5)
        z = np.concatenate([c.signature_floor for c in floor.corridors])
        tip = (arrows[:, 1] - arrows[:, 0]) / st.floor_layer.arrow_m_per_au
        np.testing.assert_allclose(tip, z, atol=1e-4)
        # the arrows' mesh: each arrow's tip (its 7th and 14th vertex) where the arrow ends
        v = np.asarray(st.floor_layer.arrows.vertices).reshape(-1, 14, 3)
        np.testing.assert_allclose(v[:, 6], arrows[:, 1], atol=1e-4)
        jxy = np.asarray(st.floor_layer.junctions.points)[:, :2]
        np.testing.assert_allclose(jxy, floor_model.junction_points(floor), atol=1e-3)
        assert len(floor.junctions) >= 5  # four corners and the middle corridor's two ends


def test_corridor_names_fit_without_overlapping_anything(folder: Path) -> None:
    for floor in (loop_floor(G), grid_floor(50, 200)):
        em = floor_model.em_for_floor(floor)
        names = floor_model.name_labels(floor, em, 2.0)
        assert len(names) >= 0.8 * len(floor.corridors), (floor.name, len(names))
        for a in names:
            for b in names:
                if a is not b:
                    assert not floor_model._boxes_overlap(a.box, b.box, 0.0), (a, b)
            x0, x1, y0, y1 = a.box
            for c in floor.corridors:  # no corridor's line runs through a name
                p = c.xy_at(np.linspace(0, c.line_length_m, 400))
                inside = (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
                assert not inside.any(), (a.text, c.name)


def test_picking_a_corridor_shows_its_signature(folder: Path) -> None:
    with _page(folder / "loop.h5") as st:
        st.select_corridor(2)
        assert st.corridor == 2 and st.survey.corridor == "north"
        assert st.floor_panel.dropdown.value == "north"
        assert "north" in st.floor_panel.corridor_md.content
        tinted = np.asarray(st.floor_layer.selected_cells.vertices).reshape(-1, 4, 3).mean(axis=1)[:, :2]
        north = st.floor.corridors[2]
        np.testing.assert_allclose(tinted, north.xy_at(north.cell_centres_s(G)), atol=1e-4)
        # a click's ray on a cell of another corridor selects that one
        south = st.floor.corridors[0]
        target = np.append(south.xy_at(5.5 * G), 0.0)
        origin = target + [3.0, -4.0, 20.0]
        event = SimpleNamespace(ray_origin=tuple(origin), ray_direction=tuple((target - origin) / 20.0))
        st.floor_layer._clicked(event, st.select_corridor)  # type: ignore[arg-type]
        assert st.corridor == 0 and st.floor_panel.dropdown.value == "south"


def test_a_walk_on_the_floor_draws_its_segments_route_and_turns(
    folder: Path, corridor_loc: Localization
) -> None:
    floor = loop_floor(G)
    located = sum(s.located for s in corridor_loc.segments)
    assert located >= 3
    south, east = floor.corridors[0].line_length_m, floor.corridors[1].line_length_m
    plan = [(0, 2.0, south - 1.0), (1, 1.0, east - 2.0), (2, 3.0, 14.0)][:located]
    loc = on_floor(corridor_loc, floor, plan)
    with _page(folder / "loop.h5") as st:
        _show(st, loc, folder / "walk.h5")
        pieces = st.route.segment_pieces
        assert sorted(pieces) == sorted(s.index for s in loc.segments if s.located)
        for s in loc.segments:
            if not s.located:
                continue
            # each segment's line runs along its corridor from start_m to end_m, half a lane to its right
            ends = np.array([pieces[s.index][0, 0, :2], pieces[s.index][-1, 1, :2]])
            want = floor.xy(s.corridor, np.array([s.start_m, s.end_m]))
            assert np.all(np.linalg.norm(ends - want, axis=1) <= abs(floor_model.LANE_OFFSET_M) + 1e-6)
        path = st.route.path
        assert path is not None and len(path.legs) == len(plan)
        # the route turns at the junctions of south/east and east/north
        corners = [np.array(j.xy) for j in floor.junctions if {c for c, _ in j.members} >= {0, 1}]
        assert any(np.linalg.norm(path.turns - corners[0], axis=1) < 1e-6)
        assert len(path.turns) == len(plan) - 1
        route_pts = np.asarray(st.route.route.points)
        assert route_pts.shape[0] == len(path.xy) - 1
        assert st.route.route.visible and st.route.turns.visible and st.route.segments.visible
        # the pick bars: one instance per line piece, a click selects the piece's segment
        assert st.route.pick_node is not None
        first = next(s.index for s in loc.segments if s.located)
        assert st.route.pick_segment(0) == first
        st.pick_segment(first)
        assert st.selected_segment == first and st.route.selected.visible and st.route.caption.visible
        assert st.corridor == 0 and "south" in st.route.caption.text


def _walker_at(st: FloorViewerState, t: float) -> np.ndarray:
    """Where the timeline puts the walker on the plan at time ``t``."""
    st.set_time(t)
    assert st.route.estimate.visible
    return np.array(st.route.estimate.position)[:2]


def test_the_timeline_moves_the_walker_along_the_route_through_its_turns(
    folder: Path, corridor_loc: Localization
) -> None:
    floor = loop_floor(G)
    loc = on_floor(corridor_loc, floor, [(0, 2.0, 30.0), (1, 3.0, 19.0)])
    first, second = [s for s in loc.segments if s.located][:2]
    gap = 5.0  # the second fix starts 5 s after the first ends: the walker goes round the corner meanwhile
    segs = [dataclasses.replace(s, t_start_s=s.t_start_s + gap) if s is second else s for s in loc.segments]
    loc = dataclasses.replace(loc, segments=segs)
    with _page(folder / "loop.h5") as st:
        _show(st, loc, folder / "walk.h5")

        at = functools.partial(_walker_at, st)

        np.testing.assert_allclose(at(first.t_start_s), floor.xy(0, 2.0), atol=0.05)
        np.testing.assert_allclose(at(first.t_end_s), floor.xy(0, 30.0), atol=0.05)
        np.testing.assert_allclose(at(second.t_end_s), floor.xy(1, 19.0), atol=0.05)
        assert "estimate east 19.0 m" in st.timeline.md.content
        # 6 m of south to the corner, then 3 m of east: at 80 % of the gap the walker is 1.2 m up east,
        # on its line (x = the corner's), not across the corner
        corner = floor.xy(1, 0.0)
        np.testing.assert_allclose(at(first.t_end_s + 0.8 * gap), corner + [0.0, 1.2], atol=0.05)
        np.testing.assert_allclose(at(first.t_end_s + 0.5 * gap), floor.xy(0, 34.5), atol=0.05)


def test_the_timeline_walks_on_along_a_corridor_inferred_after_the_last_fix(
    folder: Path, corridor_loc: Localization
) -> None:
    """A route whose last corridor was inferred (no fix on it: ``route_of``'s end leg): after the last
    fix the walker goes on round the corner and along it, reaching its end when the walk ends."""
    floor = loop_floor(G)
    loc = on_floor(corridor_loc, floor, [(0, 2.0, 30.0)])
    fix = next(s for s in loc.segments if s.located)
    assert loc.segments[-1].t_end_s > fix.t_end_s + 1.0  # the walk goes on after the fix
    south = floor.corridors[0].n_cells * G
    legs = (
        dataclasses.replace(loc.route[0], to_m=south),
        RouteLeg(1, floor.corridors[1].name, Direction.RIGHT, 0.0, 10.0, (), None, None, True),
    )
    loc = dataclasses.replace(loc, route=legs)
    with _page(folder / "loop.h5") as st:
        _show(st, loc, folder / "walk.h5")

        at = functools.partial(_walker_at, st)

        np.testing.assert_allclose(at(fix.t_end_s), floor.xy(0, 30.0), atol=0.05)
        np.testing.assert_allclose(at(loc.segments[-1].t_end_s), floor.xy(1, 10.0), atol=0.05)
        middle = at(0.5 * (fix.t_end_s + loc.segments[-1].t_end_s))
        assert np.linalg.norm(middle - floor.xy(0, 30.0)) > 1.0  # on its way, not waiting at the fix


def test_a_floor_file_gets_the_floor_page_and_a_corridor_the_corridor_page(folder: Path) -> None:
    assert page_class(folder / "loop.h5") is FloorViewerState
    assert page_class(folder / "c.h5") is ViewerState
    one = Floor.from_survey(synthetic.simulate_survey(synthetic.make_corridor(20.0, seed=1), n_cells=10,
                                                      cell_length_m=2.0, samples=50, seed=1))  # fmt: skip
    save_floor(one, folder / "one.h5")
    assert page_class(folder / "one.h5") is ViewerState  # a one-corridor floor looks as a corridor does


def test_a_walk_without_a_floor_localizer_is_named_with_the_reason(folder: Path) -> None:
    with _page(folder / "loop.h5", [folder / "walk.h5"]) as st:
        (entry,) = st.walks
        assert entry.loc is not None or "floor" in entry.error
