"""A floor survey in 3-D: every corridor's cells on the plan, one signature arrow per surveyed cell, the
junctions, the corridors' names where they fit.

A fixed number of scene nodes whatever the number of corridors (a floor of 50 corridors stays light):
the cells are one plain mesh of tiles, with one mesh each for the marked ones (each corridor's cell 1,
the flagged cells, the selected corridor's cells); a click on a tile selects its corridor (found from the
click's ray).  The arrows are one mesh (and one for the flagged cells'), the junctions one point cloud;
only the names are one label each.  (Plain meshes, not viser's batched meshes or ``add_arrows``, whose
instances Chromium's software renderer draws ten times slower: :func:`viewer.floor_model.tile_mesh`.)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from . import floor_model
from .shapes import ARROW_BASE_EM, ARROW_SHAFT_EM, CORRIDOR_WIDTH_M, WALKER_EM, hidden_segment
from .signature import FLAG_RGB, SIGNATURE_RGB

if TYPE_CHECKING:
    import viser

    from sessions import Floor

CELL_RGB = (212, 212, 212)
"""The cells; a hair of gap between two (``TILE_FILL``) shows where one ends."""
CELL_FIRST_RGB = (120, 120, 120)
"""Cell 1 of each corridor: where its cells (and its direction 'right') start."""
CELL_FLAG_RGB = (240, 160, 160)
CELL_SELECTED_RGB = (120, 185, 235)
"""The selected corridor's cells."""
JUNCTION_RGB = (60, 60, 60)
TILE_FILL = 0.92
"""A cell's tile covers this fraction of its length (a hair of gap between cells)."""
TILE_THICKNESS_M = 0.05


class FloorLayer:
    """The floor in the scene: cells (:attr:`cells`), arrows (:attr:`arrows`), junctions
    (:attr:`junctions`) and names (:attr:`names`).  ``on_corridor(index)`` is called when a cell is
    clicked.  Built for one floor; a new floor gets a new layer."""

    def __init__(
        self,
        server: viser.ViserServer,
        floor: Floor,
        em_m: float,
        on_corridor: Callable[[int], object] | None = None,
    ) -> None:
        scene = server.scene
        scene.set_up_direction("+z")
        self.floor = floor
        self.em_m = em_m
        self._on_corridor = on_corridor
        self.cells_data = floor_model.floor_cells(floor)
        self.flags = floor_model.cell_flags(floor)
        """Each corridor's flagged cells."""
        self.selected: int | None = None
        c = self.cells_data
        G = floor.cell_length_m
        self._scene = scene
        flagged = {(i, f.cell) for i, fl in enumerate(self.flags) for f in fl}
        self.flagged = np.array(
            [(int(k), int(m)) in flagged for k, m in zip(c.corridor, c.cell, strict=True)], dtype=bool
        ).reshape(-1)
        """Whether each cell is flagged."""
        first = c.cell == 1
        self.cells = self._tiles("/floor/cells/all", np.ones(c.n, bool), CELL_RGB, 0.0)
        self.first_cells = self._tiles("/floor/cells/first", first, CELL_FIRST_RGB, 0.002)
        self.flag_cells = self._tiles("/floor/cells/flagged", self.flagged & ~first, CELL_FLAG_RGB, 0.002)
        self.selected_cells = self._tiles(
            "/floor/cells/selected", np.zeros(c.n, bool), CELL_SELECTED_RGB, 0.01
        )
        if on_corridor is not None:
            for handle in (self.cells, self.first_cells, self.flag_cells, self.selected_cells):
                handle.on_click(lambda event: self._clicked(event, on_corridor))

        ok = np.all(np.isfinite(c.z_au), axis=1)
        self.arrow_m_per_au = floor_model.arrow_m_per_au(c.z_au, em_m, G)
        starts = np.column_stack([c.xy[ok], np.full(int(ok.sum()), ARROW_BASE_EM * em_m)])
        self.arrow_segments = np.stack([starts, starts + self.arrow_m_per_au * c.z_au[ok]], axis=1)
        """Every arrow (A, 2, 3): start and tip, metres; one per surveyed cell, in the cells' order."""
        self.arrow_cells = np.column_stack([c.corridor[ok], c.cell[ok]])
        """(corridor, 1-based cell) of each arrow: the surveyed cells."""
        red = self.flagged[ok]
        self.arrows = self._arrows("/floor/arrows/all", self.arrow_segments[~red], SIGNATURE_RGB)
        self.flag_arrows = self._arrows("/floor/arrows/flagged", self.arrow_segments[red], FLAG_RGB)
        self.arrow_extent = (self.arrow_segments if ok.any() else hidden_segment()).reshape(-1, 3)
        """Every arrow's start and tip."""
        jxy = floor_model.junction_points(floor)
        self.junction_size_m = 0.4 * CORRIDOR_WIDTH_M
        self.junctions: viser.PointCloudHandle = scene.add_point_cloud(
            "/floor/junctions",
            np.column_stack([jxy, np.full(len(jxy), 0.05)]) if len(jxy) else np.zeros((1, 3)),
            JUNCTION_RGB,
            point_size=self.junction_size_m,
            point_shape="circle",
            visible=bool(len(jxy)),
        )
        # a name clears its corridor's half-width and the arrows' horizontal reach
        reach = np.linalg.norm(self.arrow_m_per_au * c.z_au[ok][:, :2], axis=1) if ok.any() else np.zeros(1)
        clear = CORRIDOR_WIDTH_M / 2 + float(np.percentile(reach, 90))
        self.name_places = floor_model.name_labels(floor, em_m, clear)
        self.names: list[viser.LabelHandle] = [
            scene.add_label(
                f"/floor/names/{n.corridor}",
                n.text,
                position=(n.xy[0], n.xy[1], 0.0),
                anchor="center-center",
                font_size_mode="scene",
                font_scene_height=em_m,
            )
            for n in self.name_places
        ]

    def _tiles(
        self, name: str, which: np.ndarray, rgb: tuple[int, int, int], lift_m: float
    ) -> viser.MeshHandle:
        """One mesh of the tiles of the cells ``which`` (N,) (hidden when none)."""
        c = self.cells_data
        if which.any():
            v, f = floor_model.tile_mesh(
                c.xy[which],
                c.heading_rad[which],
                TILE_FILL * self.floor.cell_length_m,
                CORRIDOR_WIDTH_M,
                lift_m,
            )
        else:
            v, f = _nothing()
        return self._flat_mesh(name, v, f, rgb, bool(which.any()))

    def _arrows(self, name: str, segments: np.ndarray, rgb: tuple[int, int, int]) -> viser.MeshHandle:
        """One mesh of the ``segments`` (A, 2, 3) as arrows (hidden when none)."""
        shaft = 2 * ARROW_SHAFT_EM * self.em_m
        v, f = (
            floor_model.arrow_mesh(segments, shaft, 3 * shaft, 2.5 * shaft) if len(segments) else _nothing()
        )
        return self._flat_mesh(name, v, f, rgb, bool(len(segments)))

    def _flat_mesh(
        self, name: str, v: np.ndarray, f: np.ndarray, rgb: tuple[int, int, int], visible: bool
    ) -> viser.MeshHandle:
        """One unlit-looking mesh node (double-sided, no shadows), as every layer of the plan is drawn."""
        return self._scene.add_mesh_simple(
            name, v, f, color=rgb, side="double", cast_shadow=False, receive_shadow=False, visible=visible
        )

    def _clicked(
        self, event: viser.SceneNodePointerEvent[viser.MeshHandle], on_corridor: Callable[[int], object]
    ) -> None:
        i = floor_model.cell_hit(
            self.cells_data,
            np.asarray(event.ray_origin),
            np.asarray(event.ray_direction),
            CORRIDOR_WIDTH_M / 2,
            self.floor.cell_length_m,
        )
        if i is not None:
            on_corridor(int(self.cells_data.corridor[i]))

    def select(self, corridor: int | None) -> None:
        """Tint corridor ``corridor``'s cells (None: none)."""
        if corridor == self.selected:
            return
        self.selected = corridor
        self.selected_cells.remove()
        which = (
            self.cells_data.corridor == corridor
            if corridor is not None
            else np.zeros(self.cells_data.n, bool)
        )
        self.selected_cells = self._tiles("/floor/cells/selected", which, CELL_SELECTED_RGB, 0.01)
        if self._on_corridor is not None:
            on_corridor = self._on_corridor
            self.selected_cells.on_click(lambda event: self._clicked(event, on_corridor))

    def points(self) -> np.ndarray:
        """Points (N, 3) whose bounding box holds the floor: its cells' corners, the arrows, the junctions
        and the names, and the walker's ball above the floor."""
        c = self.cells_data
        half = CORRIDOR_WIDTH_M / 2 + 0.5 * self.floor.cell_length_m
        corners = [
            np.column_stack([c.xy + [dx, dy], np.zeros(c.n)]) for dx in (-half, half) for dy in (-half, half)
        ]
        names = [
            (x, y, 0.0) for n in self.name_places for x in (n.box[0], n.box[1]) for y in (n.box[2], n.box[3])
        ]
        top = np.array([[c.xy[0, 0], c.xy[0, 1], 2 * WALKER_EM * self.em_m]])
        return np.concatenate([*corners, self.arrow_extent, np.array(names).reshape(-1, 3), top])

    def node_names(self) -> list[str]:
        """The scene nodes this layer made (its geometry, then its labels)."""
        meshes = (
            self.cells,
            self.first_cells,
            self.flag_cells,
            self.selected_cells,
            self.arrows,
            self.flag_arrows,
        )
        return [*(h.name for h in meshes), self.junctions.name, *(h.name for h in self.names)]


def _nothing() -> tuple[np.ndarray, np.ndarray]:
    """A mesh of one degenerate triangle (for a node that has nothing to show yet)."""
    return np.zeros((3, 3), np.float32), np.array([[0, 1, 2]], np.uint32)
