"""The survey: in 3-D (floor, cell lines and numbers, one arrow per cell, flagged cells) and its panel
(flags, Fig. 8, components, Fig. 9, camera buttons)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from . import layout, model, plots
from .shapes import (
    ARROW_BASE_EM,
    ARROW_SHAFT_EM,
    CELL_LABEL_EM,
    CORRIDOR_WIDTH_M,
    WALKER_EM,
    arrow_points,
    hidden_segment,
)

if TYPE_CHECKING:
    import viser

    from sessions import Survey

    from .camera import View

FLAG_RGB = (214, 39, 40)
SIGNATURE_RGB = (23, 190, 207)
FLOOR_RGB = (215, 215, 215)
CELL_LINE_RGB = (90, 90, 90)


class SignatureLayer:
    """The corridor and its survey in the scene, and where the walks' rows stand (behind and above the
    arrows: :attr:`plane`).  Built for one survey; a new survey gets a new layer."""

    def __init__(self, server: viser.ViserServer, survey: Survey, em_m: float) -> None:
        scene = server.scene
        scene.set_up_direction("+z")
        self._scene = scene
        self.survey = survey
        self.em_m = em_m
        L = survey.length_m
        self.floor: viser.BoxHandle = scene.add_box(
            "/corridor/floor",
            color=FLOOR_RGB,
            dimensions=(L, CORRIDOR_WIDTH_M, 0.05),
            position=(L / 2, 0.0, -0.025),
        )
        self.cell_lines: viser.LineSegmentsHandle = scene.add_line_segments(
            "/corridor/cells", hidden_segment(), CELL_LINE_RGB, thickness=1.5, thickness_units="screen"
        )
        self.cell_labels: list[viser.LabelHandle] = []
        self.cell_label_numbers: list[int] = []

        z, _, _ = model.signature_au(survey)
        ok = np.all(np.isfinite(z), axis=1)
        self.arrow_cells = np.flatnonzero(ok) + 1
        """The cells (1-based) that have an arrow: the surveyed ones."""
        self.flags = model.cell_flags(survey)
        flagged = {f.cell for f in self.flags}
        starts = np.stack(
            [survey.cell_centres_m()[ok], np.zeros(ok.sum()), np.full(ok.sum(), ARROW_BASE_EM * em_m)], axis=1
        )
        points = arrow_points(starts, z[ok], em_m) if ok.any() else hidden_segment()
        colors = np.array([FLAG_RGB if m in flagged else SIGNATURE_RGB for m in self.arrow_cells], np.uint8)
        self.arrows: viser.ArrowsHandle = scene.add_arrows(
            "/signature/arrows",
            points,
            colors.reshape(-1, 3) if ok.any() else SIGNATURE_RGB,
            shaft_radius=ARROW_SHAFT_EM * em_m,
            head_radius=3 * ARROW_SHAFT_EM * em_m,
            head_length=5 * ARROW_SHAFT_EM * em_m,
        )
        self.arrow_extent = points.reshape(-1, 3)
        """Every arrow's start and tip: what the rows stand behind and above."""
        self.plane = layout.RowsPlane(
            y0=max(CORRIDOR_WIDTH_M / 2, float(np.max(np.abs(self.arrow_extent[:, 1])))) + em_m,
            z0=float(np.max(self.arrow_extent[:, 2])) + em_m,
        )
        flag_x = np.array([(f.cell - 0.5) * survey.cell_length_m for f in self.flags])
        self.flag_points: viser.PointCloudHandle = scene.add_point_cloud(
            "/signature/flags",
            np.stack([flag_x, np.zeros_like(flag_x), np.full_like(flag_x, 0.05)], 1)
            if flag_x.size
            else np.zeros((1, 3)),
            FLAG_RGB,
            point_size=0.4,
            point_shape="diamond",
            visible=bool(flag_x.size),
        )

    @property
    def cell_label_em_m(self) -> float:
        return CELL_LABEL_EM * self.em_m

    def cell_label_anchor(self, cell: int, cell_length_m: float) -> tuple[float, float, float]:
        """Where cell ``cell``'s number hangs: in front of the floor (top-centre anchored, so it reads below
        the floor from the front and in front of it from above)."""
        return ((cell - 0.5) * cell_length_m, -CORRIDOR_WIDTH_M / 2 - 0.15 * self.em_m, 0.0)

    def draw_cells(self, n_cells: int, cell_length_m: float) -> None:
        """The matching grid on the floor: a line at every cell boundary and the cells' numbers."""
        xs = np.arange(n_cells + 1) * cell_length_m
        pts = np.zeros((n_cells + 1, 2, 3))
        pts[:, 0, 0] = pts[:, 1, 0] = xs
        pts[:, 0, 1], pts[:, 1, 1] = -CORRIDOR_WIDTH_M / 2, CORRIDOR_WIDTH_M / 2
        pts[:, :, 2] = 0.01
        self.cell_lines.points = pts.astype(np.float32)
        for h in self.cell_labels:
            h.remove()
        numbers = layout.cell_label_numbers(n_cells, cell_length_m, self.cell_label_em_m)
        self.cell_labels = [
            self._scene.add_label(
                f"/corridor/labels/{m}",
                str(m),
                position=self.cell_label_anchor(m, cell_length_m),
                anchor="top-center",
                font_size_mode="scene",
                font_scene_height=self.cell_label_em_m,
            )
            for m in numbers
        ]
        self.cell_label_numbers = numbers

    def points(self, n_cells: int, cell_length_m: float) -> np.ndarray:
        """Points (N, 3): the corners of a box around the floor, its numbers and the walker's balls on it
        (the truth's beside the floor), and every arrow's ends."""
        L, W = self.survey.length_m, CORRIDOR_WIDTH_M
        em_c = self.cell_label_em_m
        depth = 0.15 * self.em_m + layout.BOX_EM * em_c
        widest, _ = layout.label_size_m(str(n_cells), em_c)
        lo, hi = -widest / 2, max(L, n_cells * cell_length_m) + widest / 2
        r = WALKER_EM * self.em_m
        box = [(x, y, z) for x in (lo, hi) for y in (-W / 2 - depth, W / 2 + r) for z in (-depth, 2 * r)]
        return np.concatenate([np.array(box), self.arrow_extent])


def signature_text(survey: Survey, flags: list[model.CellFlag]) -> str:
    """The panel's text: the unit the survey is plotted in and its flagged cells."""
    note = (
        ""
        if survey.unit == "a.u."
        else f"Surveyed in {survey.unit}; plotted in a.u. (1 a.u. = 49 µT, as the localizer).  \n"
    )
    if not flags:
        return note + "No suspicious cells (none missing, std and counts near the median)."
    lines = [note + f"**{len(flags)} flagged cell(s)** (red):"]
    lines += [f"- cell {f.cell}: {f.reason}" for f in flags[:20]]
    if len(flags) > 20:
        lines.append(f"- … and {len(flags) - 20} more")
    return "\n".join(lines)


def _profile(survey: Survey) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """(cells, z, ‖z‖, ‖σ‖) of the surveyed cells, a.u., and whether there are two of them at least (if
    not: two cells of zeros)."""
    z, std, _ = model.signature_au(survey)
    ok = np.all(np.isfinite(z), axis=1)
    cells = (np.arange(survey.n_cells) + 1.0)[ok]
    if cells.size < 2:
        return np.arange(2.0), np.zeros((2, 3)), np.zeros(2), np.zeros(2), False
    return cells, z[ok], np.linalg.norm(z[ok], axis=1), np.linalg.norm(std[ok], axis=1), True


class SignaturePanel:
    """The *Signature* folder: flagged cells, ‖z_sig‖ ± σ (Fig. 8), its components, Fig. 9, and the camera
    buttons (``on_camera(client, view)``)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        survey: Survey,
        flags: list[model.CellFlag],
        on_camera: Callable[[viser.ClientHandle | None, View], None],
    ) -> None:
        self._gui = gui
        self.folder: viser.GuiFolderHandle = gui.add_folder("Signature")
        with self.folder:
            self.md: viser.GuiMarkdownHandle = gui.add_markdown(signature_text(survey, flags))
            cells, zz, norm, sigma, _ = _profile(survey)
            self.norm_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(cells, norm, norm + sigma, norm - sigma),
                series=(
                    {"label": "cell"},
                    {"label": "‖z_sig‖", "stroke": "black", "width": 2},
                    {"label": "+σ", "stroke": "rgba(23,190,207,0.8)"},
                    {"label": "−σ", "stroke": "rgba(23,190,207,0.8)"},
                ),
                bands=({"series": (2, 3), "fill": "rgba(23,190,207,0.25)"},),
                scales=plots.x_scale(),
                title="‖z_sig,m‖ with ±‖σ‖ (Fig. 8), a.u.",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.xy_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(cells, zz[:, 0], zz[:, 1]),
                series=(
                    {"label": "cell"},
                    {"label": "z_x", "stroke": "#1f77b4"},
                    {"label": "z_y", "stroke": "#2ca02c"},
                ),
                scales=plots.x_scale(),
                title="x and y of z_sig per cell, a.u.",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.xz_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(cells, zz[:, 0], zz[:, 2]),
                series=(
                    {"label": "cell"},
                    {"label": "z_x", "stroke": "#1f77b4"},
                    {"label": "z_z", "stroke": "#d62728"},
                ),
                scales=plots.x_scale(),
                title="x and z of z_sig per cell, a.u.",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.fig9_plots = self._add_fig9_plots(survey)

            self.view_top: viser.GuiButtonHandle = gui.add_button("Camera: top view (x–y)")

            @self.view_top.on_click
            def _(event: viser.GuiEvent) -> None:
                on_camera(event.client, "top")

            self.view_side: viser.GuiButtonHandle = gui.add_button("Camera: side view (x–z)")

            @self.view_side.on_click
            def _(event: viser.GuiEvent) -> None:
                on_camera(event.client, "side")

            self.view_reset: viser.GuiButtonHandle = gui.add_button("Camera: overview")

            @self.view_reset.on_click
            def _(event: viser.GuiEvent) -> None:
                on_camera(event.client, "overview")

    def _add_fig9_plots(self, survey: Survey) -> tuple[viser.GuiUplotHandle, viser.GuiUplotHandle]:
        """Fig. 9 of the paper: every cell's vector from the origin in the x–y and in the x–z plane.

        One line per cell, coloured from blue (cell 1) to red (the last cell); both axes share one
        range so the planes are drawn to scale.  (uPlot has no arrow series: :func:`model.fig9_vectors`.)
        """
        z, _, _ = model.signature_au(survey)
        finite = z[np.all(np.isfinite(z), axis=1)]
        out = []
        for axes, name, side in (((0, 1), "x–y", "left"), ((0, 2), "x–z", "right")):
            x, y, cells = model.fig9_vectors(z, axes)
            r = 1.1 * float(np.max(np.abs(finite[:, list(axes)]))) if finite.size else 1.0
            n = max(survey.n_cells - 1, 1)
            series: list[Any] = [{"label": f"z_{'xyz'[axes[0]]}"}]
            series += [
                {"label": f"cell {m}", "stroke": plots.ramp((m - 1) / n), "width": 1.5, "spanGaps": True}
                for m in cells
            ]
            if y.shape[0] == 0:
                x, y = np.array([0.0, 1.0]), np.full((1, 2), np.nan)
                series.append({"label": "—"})
            out.append(
                self._gui.add_uplot(
                    data=(x, *y),
                    series=tuple(series),
                    scales={"x": {"time": False, "range": (-r, r)}, "y": {"range": (-r, r)}},
                    legend={"show": False},
                    title=f"z_sig,m as vectors, {name} plane (Fig. 9 {side}), a.u.; cell 1 blue → red",
                    aspect=1.0,
                    padding=plots.PLOT_PADDING,
                )
            )
        return out[0], out[1]

    def show(self, survey: Survey, flags: list[model.CellFlag]) -> None:
        """Another survey: its text and plots (Fig. 9's are made again, in their places)."""
        self.md.content = signature_text(survey, flags)
        cells, zz, norm, sigma, enough = _profile(survey)
        if enough:
            for handle, data in (
                (self.norm_plot, (cells, norm, norm + sigma, norm - sigma)),
                (self.xy_plot, (cells, zz[:, 0], zz[:, 1])),
                (self.xz_plot, (cells, zz[:, 0], zz[:, 2])),
            ):
                plots.set_plot(handle, data)
                handle.visible = True
        orders = [h.order for h in self.fig9_plots]
        for h in self.fig9_plots:
            h.remove()
        with self.folder:
            self.fig9_plots = self._add_fig9_plots(survey)
        for h, order in zip(self.fig9_plots, orders, strict=True):
            h.order = order
