"""A floor survey in 3-D: every corridor's cells on the plan, one signature arrow per surveyed cell, the
junctions, the corridors' names where they fit.

One scene node per layer whatever the number of corridors (a floor of 50 corridors stays light): the
cells are one batched mesh (one instance per cell, clickable: a click selects the cell's corridor), the
arrows one ``add_arrows`` node, the junctions one point cloud; only the names are one label each.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from . import floor_model
from .shapes import ARROW_BASE_EM, ARROW_SHAFT_EM, CORRIDOR_WIDTH_M, WALKER_EM, hidden_segment, unit_box
from .signature import FLAG_RGB, SIGNATURE_RGB

if TYPE_CHECKING:
    import viser

    from sessions import Floor

CELL_ODD_RGB = (222, 222, 222)
CELL_EVEN_RGB = (200, 200, 200)
"""Cells alternate between two greys, so that each cell reads on the plan without a line between them."""
CELL_FIRST_RGB = (120, 120, 120)
"""Cell 1 of each corridor: where its cells (and its direction 'right') start."""
CELL_FLAG_RGB = (240, 160, 160)
CELL_SELECTED_RGB = (150, 210, 240)
CELL_SELECTED_EVEN_RGB = (120, 190, 230)
"""The selected corridor's cells."""
JUNCTION_RGB = (40, 40, 40)
TILE_FILL = 0.96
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
        self.cells_data = floor_model.floor_cells(floor)
        self.flags = floor_model.cell_flags(floor)
        """Each corridor's flagged cells."""
        self.selected: int | None = None
        c = self.cells_data
        G = floor.cell_length_m
        vertices, faces = unit_box()
        self.cells: viser.BatchedMeshHandle = scene.add_batched_meshes_simple(
            "/floor/cells",
            vertices,
            faces,
            batched_wxyzs=floor_model.tile_wxyz(c.heading_rad),
            batched_positions=np.column_stack([c.xy, np.full(c.n, -TILE_THICKNESS_M / 2)]),
            batched_scales=np.tile([TILE_FILL * G, CORRIDOR_WIDTH_M, TILE_THICKNESS_M], (c.n, 1)),
            batched_colors=self.cell_colors(),
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
        )
        if on_corridor is not None:

            @self.cells.on_click
            def _(event: viser.SceneNodePointerEvent[viser.BatchedMeshHandle]) -> None:
                i = event.instance_index
                if i is not None and 0 <= i < c.n:
                    on_corridor(int(c.corridor[i]))

        ok = np.all(np.isfinite(c.z_au), axis=1)
        self.arrow_m_per_au = floor_model.arrow_m_per_au(c.z_au, em_m, G)
        starts = np.column_stack([c.xy[ok], np.full(int(ok.sum()), ARROW_BASE_EM * em_m)])
        points = np.stack([starts, starts + self.arrow_m_per_au * c.z_au[ok]], axis=1) if ok.any() else None
        flagged = {(i, f.cell) for i, fl in enumerate(self.flags) for f in fl}
        colors = np.array(
            [
                FLAG_RGB if (k, m) in flagged else SIGNATURE_RGB
                for k, m in zip(c.corridor[ok], c.cell[ok], strict=True)
            ],
            dtype=np.uint8,
        ).reshape(-1, 3)
        shaft = ARROW_SHAFT_EM * em_m
        self.arrows: viser.ArrowsHandle = scene.add_arrows(
            "/floor/arrows",
            points if points is not None else hidden_segment(),
            colors if points is not None else SIGNATURE_RGB,
            shaft_radius=shaft,
            head_radius=3 * shaft,
            head_length=5 * shaft,
        )
        self.arrow_extent = (points if points is not None else hidden_segment()).reshape(-1, 3)
        """Every arrow's start and tip."""
        self.arrow_cells = np.column_stack([c.corridor[ok], c.cell[ok]])
        """(corridor, 1-based cell) of each arrow: the surveyed cells."""
        jxy = floor_model.junction_points(floor)
        self.junction_size_m = 1.25 * CORRIDOR_WIDTH_M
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

    def cell_colors(self) -> np.ndarray:
        """(N, 3) uint8: alternating greys, cell 1 of each corridor dark, flagged cells red, the selected
        corridor's cells blue."""
        c = self.cells_data
        even = c.cell % 2 == 0
        rgb = np.where(even[:, None], np.array(CELL_EVEN_RGB), np.array(CELL_ODD_RGB))
        if self.selected is not None:
            mine = c.corridor == self.selected
            sel = np.where(even[:, None], np.array(CELL_SELECTED_EVEN_RGB), np.array(CELL_SELECTED_RGB))
            rgb = np.where(mine[:, None], sel, rgb)
        flagged = {(i, f.cell) for i, fl in enumerate(self.flags) for f in fl}
        if flagged:
            hit = np.array([(int(k), int(m)) in flagged for k, m in zip(c.corridor, c.cell, strict=True)])
            rgb[hit] = CELL_FLAG_RGB
        rgb[c.cell == 1] = CELL_FIRST_RGB
        return rgb.astype(np.uint8)

    def select(self, corridor: int | None) -> None:
        """Show corridor ``corridor``'s cells as selected (None: none)."""
        if corridor != self.selected:
            self.selected = corridor
            self.cells.batched_colors = self.cell_colors()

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
        return [self.cells.name, self.arrows.name, self.junctions.name, *(h.name for h in self.names)]
