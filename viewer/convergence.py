"""The *Convergence* panel: α*_k, α̂_k and the true α per segment (the paper's Fig. 12); ĥ_k per axis."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import model, plots

if TYPE_CHECKING:
    import viser

ALPHA_SERIES = (
    {"label": "segment"},
    {"label": "α*_k", "stroke": "#1f77b4", "points": {"show": True, "size": 8}, "width": 0},
    {"label": "α̂_k", "stroke": "#d62728", "width": 2},
    {"label": "α true", "stroke": "#2ca02c", "dash": (6.0, 4.0)},
)


class ConvergencePanel:
    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Convergence"):
            self.alpha_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(np.zeros(2),) * 4,
                series=({"label": "segment"}, {"label": "α*_k"}, {"label": "α̂_k"}, {"label": "α true"}),
                scales=plots.x_scale(),
                title="α*_k and α̂_k (Fig. 12)",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.h_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(np.zeros(2),) * 7,
                series=(
                    {"label": "segment"},
                    {"label": "ĥx"},
                    {"label": "ĥy"},
                    {"label": "ĥz"},
                    {"label": "hx true"},
                    {"label": "hy true"},
                    {"label": "hz true"},
                ),
                scales=plots.x_scale(),
                title="ĥ_k components",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )

    def show(self, e: model.WalkEntry | None) -> None:
        """Walk ``e``'s estimates after each segment (left as they are when it has no segment)."""
        loc = e.loc if e is not None else None
        if e is None or loc is None or not loc.segments:
            return
        k = np.array([s.index for s in loc.segments], dtype=np.float64)
        a_star = np.array([model.finite_or_nan(s.alpha) for s in loc.segments])
        a_hat = np.array([model.finite_or_nan(s.alpha_hat) for s in loc.segments])
        truth = e.walk.truth if e.walk is not None else None
        a_true = np.full(k.shape, truth.alpha if truth is not None and truth.alpha is not None else np.nan)
        plots.set_plot(self.alpha_plot, plots.padded_x(k, a_star, a_hat, a_true))
        plots.set_options(self.alpha_plot, series=ALPHA_SERIES)
        h_hat = np.array([s.h_hat for s in loc.segments], dtype=np.float64)
        h_true = (
            np.asarray(truth.hard_iron_body, dtype=np.float64)
            if truth is not None and truth.hard_iron_body is not None
            else np.full(3, np.nan)
        )
        plots.set_plot(
            self.h_plot,
            plots.padded_x(
                k, *(h_hat[:, i] for i in range(3)), *(np.full(k.shape, h_true[i]) for i in range(3))
            ),
        )
        plots.set_options(
            self.h_plot,
            series=plots.xyz_series("segment", "ĥ{}", "h{} true"),
            title=f"ĥ_k components, {loc.unit} (truth dashed)",
        )
