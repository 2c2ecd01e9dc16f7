"""How heavy a floor's scene is: scene nodes and the time to build them, for a grid of corridors.

``python3 -m viewer.floor_bench [--corridors 50] [--cells 200]`` prints, for a floor of that many
corridors (half of them along x, half along y, crossing at junctions) of that many cells each, the scene
nodes the floor's page made (its geometry, its labels) and the seconds to build them.  The floor's
signature is a smooth made-up field of the plan (continuous across junctions), with no hardware and no
files: :func:`grid_floor`, also what the viewer's tests use.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np

from sessions.floor import Corridor, Floor, find_junctions

GRID_SPACING_CELLS = 8
"""Cells between two parallel corridors of :func:`grid_floor`."""


def smooth_field(xy: np.ndarray, seed: int) -> np.ndarray:
    """A made-up magnetic field (N, 3), a.u., floor frame, at the points ``xy`` (N, 2): the earth's field
    plus a few random waves a few metres to tens of metres long (the same field wherever corridors meet)."""
    rng = np.random.default_rng(seed)
    out = np.tile([0.30, 0.05, -0.80], (len(xy), 1))
    for _ in range(6):
        k = rng.normal(size=2) * 2 * math.pi / rng.uniform(4.0, 30.0)
        phase = rng.uniform(0, 2 * math.pi)
        amp = rng.normal(scale=0.08, size=3)
        out += np.sin(xy @ k + phase)[:, None] * amp
    return out


def _corridor(name: str, line: np.ndarray, n_cells: int, G: float, seed: int) -> Corridor:
    c = Corridor(name, line, np.zeros((n_cells, 3)), np.zeros((n_cells, 3)), np.full(n_cells, 100))
    z = smooth_field(c.xy_at(c.cell_centres_s(G)), seed)
    return Corridor(name, line, z, np.full((n_cells, 3), 0.004), np.full(n_cells, 100))


def floor_from_lines(name: str, lines: list[np.ndarray], names: list[str], G: float, seed: int = 0) -> Floor:
    """Corridors along ``lines`` (cells of ``G`` each to its end), with junctions where they meet."""
    corridors = []
    for nm, line in zip(names, lines, strict=True):
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        corridors.append(_corridor(nm, line, max(1, int(length // G)), G, seed))
    return Floor(
        name=name,
        cell_length_m=G,
        corridors=tuple(corridors),
        junctions=tuple(find_junctions([c.polyline_xy for c in corridors])),
    )


def grid_floor(n_corridors: int = 50, n_cells: int = 200, cell_length_m: float = 1.5, seed: int = 0) -> Floor:
    """``n_corridors`` straight corridors of ``n_cells`` cells: about half along x, the rest along y, each
    family ``GRID_SPACING_CELLS`` cells apart, every one crossing the other family."""
    G = cell_length_m
    n_x = (n_corridors + 1) // 2
    n_y = n_corridors - n_x
    L = n_cells * G
    gap = GRID_SPACING_CELLS * G
    lines, names = [], []
    for i in range(n_x):
        y = i * gap
        lines.append(np.array([[0.0, y], [L, y]]))
        names.append(f"H{i + 1}")
    for j in range(n_y):
        x = (j + 0.5) * gap
        lines.append(np.array([[x, -0.5 * gap], [x, -0.5 * gap + L]]))
        names.append(f"V{j + 1}")
    return floor_from_lines(f"grid of {n_corridors}", lines, names, G, seed)


def loop_floor(cell_length_m: float = 1.5, seed: int = 0) -> Floor:
    """A rectangle of four corridors (36 m × 21 m, corners as junctions) and a cross corridor."""
    G = cell_length_m
    w, h = 24 * G, 14 * G
    lines = [
        np.array([[0.0, 0.0], [w, 0.0]]),
        np.array([[w, 0.0], [w, h]]),
        np.array([[w, h], [0.0, h]]),
        np.array([[0.0, h], [0.0, 0.0]]),
        np.array([[w / 2, 0.0], [w / 2, h]]),
    ]
    return floor_from_lines("loop", lines, ["south", "east", "north", "west", "middle"], G, seed)


@dataclass(frozen=True)
class SceneCost:
    """What building a floor's page scene made and took."""

    corridors: int
    cells: int
    junctions: int
    geometry_nodes: int
    """Scene nodes of the floor and its walk's layers other than labels (cells, arrows, junctions, ...)."""
    label_nodes: int
    """One per corridor name that fits."""
    all_nodes: int
    """Every node in the scene (with viser's own world axes and the layers' parent frames)."""
    build_s: float


def scene_cost(floor: Floor) -> SceneCost:
    """Build the floor's layers (:class:`~viewer.floor_layer.FloorLayer`, :class:`~viewer.route_layer.
    RouteLayer`) on a fresh server (port 0, no browser) and count their nodes."""
    import viser

    from . import floor_model
    from .floor_layer import FloorLayer
    from .route_layer import RouteLayer

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        t0 = time.perf_counter()
        em = floor_model.em_for_floor(floor)
        layer = FloorLayer(server, floor, em)
        route = RouteLayer(server, floor, em, layer.arrow_m_per_au)
        build = time.perf_counter() - t0
        names = layer.node_names() + route.node_names()
        labels = len(layer.names) + 1  # the names, and the route's caption
        return SceneCost(
            corridors=len(floor.corridors),
            cells=floor.n_cells,
            junctions=len(floor.junctions),
            geometry_nodes=len(names) - labels,
            label_nodes=labels,
            all_nodes=len(server.scene._handle_from_node_name),  # viser keeps no public count
            build_s=build,
        )
    finally:
        server.stop()


def report(cost: SceneCost) -> str:
    return (
        f"floor scene: {cost.corridors} corridors, {cost.cells} cells, {cost.junctions} junctions: "
        f"{cost.geometry_nodes} geometry nodes + {cost.label_nodes} labels ({cost.all_nodes} nodes in all), "
        f"built in {cost.build_s:.2f} s"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m viewer.floor_bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--corridors", type=int, default=50)
    p.add_argument("--cells", type=int, default=200)
    args = p.parse_args(argv)
    if args.corridors < 1 or args.cells < 1:
        p.error("--corridors and --cells must be at least 1")
    t0 = time.perf_counter()
    floor = grid_floor(args.corridors, args.cells)
    made = time.perf_counter() - t0
    print(f"(floor made in {made:.2f} s: corridors, cells, junctions)")
    print(report(scene_cost(floor)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
