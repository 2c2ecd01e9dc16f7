"""The *Walk and segment* panel: which walk and segment are shown, their summaries, the fit plot and the
table of segments."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import model, plots

if TYPE_CHECKING:
    import viser

    from localizer.results import Localization, SegmentResult

NO_WALK = "(no walk)"
NO_SEGMENT = "(none)"
FIT_TITLE = "fit: measured mapped back (Ĉᵀ(y−ĥ)) vs signature, a.u."
NO_SELECTION = "Select a segment to see its fit and diagnostics."


def segment_option(loc: Localization | None, index: int | None) -> str:
    """The segment dropdown's entry for segment ``index`` ("(none)" for no selection)."""
    if loc is None or index is None:
        return NO_SEGMENT
    for s in loc.segments:
        if s.index == index:
            where = f"cells {s.start_cell}→{s.end_cell} {s.direction}" if s.located else "?"
            if s.located and s.corridor_name is not None:  # on a floor
                where = f"{s.corridor_name} {where}"
            return f"{s.index}: {where}"
    return NO_SEGMENT


def walk_text(e: model.WalkEntry | None) -> str:
    """The walk's summary: samples, steps, segments located, distance, α̂, ĥ, the grid; the truth's."""
    if e is None:
        return "No walk loaded: add walk files on the command line or open one under *Session files*."
    if e.walk is None or e.loc is None:
        return f"**{e.name}**: {e.error or 'not localized'}"
    w, loc = e.walk, e.loc
    located = sum(1 for s in loc.segments if s.located)
    h = np.asarray(loc.h_final, dtype=np.float64) * loc.scale
    alpha = model.finite_or_nan(loc.alpha_final)
    alpha_text = f"{alpha:.4f}" if math.isfinite(alpha) else "— (nothing located)"
    h_text = f"[{h[0]:+.3f} {h[1]:+.3f} {h[2]:+.3f}] {loc.unit}" if np.all(np.isfinite(h)) else "—"
    text = (
        f"**{e.name}**: {w.n_samples} samples, {w.duration_s:.1f} s at {w.sample_rate_hz:.4g} Hz; "
        f"{loc.steps.describe()}; {located}/{len(loc.segments)} segments located; "
        f"distance {loc.total_distance_m:.1f} m; α̂ {alpha_text}; ĥ {h_text}; grid {loc.n_cells} cells of "
        f"{loc.cell_length_m:g} m"
    )
    ev = e.evaluation
    if ev is not None:
        summ = ev.summary()
        true_d = ev.true_total_distance_m
        text += (
            f"  \ntruth: distance {true_d:.1f} m; within 1 cell {summ['within_1_cell']}/{summ['located']}"
            if true_d is not None
            else ""
        )
        if ev.alpha_true is not None:
            text += f"; α true {ev.alpha_true:.4f}"
    return text


def segments_table(loc: Localization | None) -> str:
    """A markdown table of every segment: cells, direction, distance, g, P."""
    if loc is None:
        return ""
    if loc.floor is not None:
        return _floor_segments_table(loc)
    rows = ["| # | cells | dir | dist m | g | P |", "|---|---|---|---|---|---|"]
    for s in loc.segments:
        cells = f"{s.start_cell}→{s.end_cell}" if s.located else "?"
        g = "—" if s.g is None else f"{s.g:.2f}"
        P = "—" if s.P is None else f"{s.P:.2f}"
        rows.append(f"| {s.index} | {cells} | {s.direction or '—'} | {s.distance_m:.1f} | {g} | {P} |")
    return "\n".join(rows)


def _floor_segments_table(loc: Localization) -> str:
    """The table on a floor: the corridor column first, and the route's legs above it."""
    rows = ["| # | corridor | cells | dir | dist m | g | P |", "|---|---|---|---|---|---|---|"]
    for s in loc.segments:
        cells = f"{s.start_cell}→{s.end_cell}" if s.located else "?"
        g = "—" if s.g is None else f"{s.g:.2f}"
        P = "—" if s.P is None else f"{s.P:.2f}"
        name = s.corridor_name or "—"
        rows.append(
            f"| {s.index} | {name} | {cells} | {s.direction or '—'} | {s.distance_m:.1f} | {g} | {P} |"
        )
    return route_text(loc) + "\n\n" + "\n".join(rows)


def route_text(loc: Localization) -> str:
    """The walk's route on a floor, leg by leg: ``route: south right 2.0→35.0 m (1, 2) → east …``."""
    if not loc.route:
        return "**route**: nothing located"
    legs = [
        f"{leg.name} {leg.direction} {leg.from_m:.1f}→{leg.to_m:.1f} m "
        f"(segment{'s' if len(leg.segments) > 1 else ''} "
        f"{', '.join(str(loc.segments[i].index) for i in leg.segments)})"
        for leg in loc.route
    ]
    return f"**route** ({len(legs)} leg{'s' if len(legs) > 1 else ''}): " + " → ".join(legs)


class WalkPanel:
    """Picking a walk calls ``on_walk(index)``, picking a segment ``on_segment(index or None)``; what the
    page shows comes back through :meth:`show_walks`, :meth:`show_walk` and :meth:`show_segment` (which do
    not call back)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        on_walk: Callable[[int], None],
        on_segment: Callable[[int | None], None],
    ) -> None:
        self._names: list[str] = []
        self._setting = False
        with gui.add_folder("Walk and segment"):
            self.walk_dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "Walk", [NO_WALK], initial_value=NO_WALK
            )

            @self.walk_dropdown.on_update
            def _(_: viser.GuiEvent) -> None:
                value = str(self.walk_dropdown.value)
                if not self._setting and value in self._names:
                    on_walk(self._names.index(value))

            self.walk_md: viser.GuiMarkdownHandle = gui.add_markdown("")
            self.segment_dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "Segment", [NO_SEGMENT], initial_value=NO_SEGMENT
            )

            @self.segment_dropdown.on_update
            def _(_: viser.GuiEvent) -> None:
                if not self._setting:
                    value = str(self.segment_dropdown.value)
                    on_segment(None if value == NO_SEGMENT else int(value.split(":", 1)[0]))

            self.segment_md: viser.GuiMarkdownHandle = gui.add_markdown(NO_SELECTION)
            self.fit_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2)),
                series=({"label": "point"}, {"label": "—"}),
                scales=plots.x_scale(),
                title=FIT_TITLE,
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.segments_md: viser.GuiMarkdownHandle = gui.add_markdown("")

    @contextlib.contextmanager
    def _set(self) -> Iterator[None]:
        """Values set by the page are not picks: the dropdowns' callbacks (run at once) do nothing."""
        self._setting = True
        try:
            yield
        finally:
            self._setting = False

    def show_walks(self, names: Sequence[str], selected: int) -> None:
        """The walk dropdown: ``names`` (none: "(no walk)"), walk ``selected`` chosen."""
        self._names = list(names)
        with self._set():
            self.walk_dropdown.options = self._names or [NO_WALK]
            self.walk_dropdown.value = self._names[selected] if self._names else NO_WALK  # type: ignore[misc]

    def show_walk(self, e: model.WalkEntry | None, selected_segment: int | None) -> None:
        """Walk ``e``'s summary, its segments in the dropdown and the table."""
        loc = e.loc if e is not None else None
        with self._set():
            if e is not None and e.name in self._names:
                self.walk_dropdown.value = e.name  # type: ignore[misc]
            options = [NO_SEGMENT]
            if loc is not None:
                options += [segment_option(loc, s.index) for s in loc.segments]
            self.segment_dropdown.options = options
            self.segment_dropdown.value = segment_option(loc, selected_segment)  # type: ignore[misc]
        self.walk_md.content = walk_text(e)
        self.segments_md.content = segments_table(loc)

    def show_segment(self, seg: SegmentResult | None, loc: Localization | None) -> None:
        """Segment ``seg`` chosen: the dropdown, its diagnostics and its fit plot (None: no selection)."""
        with self._set():
            self.segment_dropdown.value = segment_option(loc, seg.index if seg is not None else None)  # type: ignore[misc]
        if seg is None or loc is None:
            self.segment_md.content = NO_SELECTION
            return
        self.segment_md.content = model.describe_segment(seg, loc.settings.matching.gamma4)
        match = seg.match
        if seg.located and match is not None:
            y_nav, z_nav = model.fit_overlay_nav(match)
            idx = np.arange(1.0, y_nav.shape[0] + 1)
            plots.set_plot(
                self.fit_plot, (idx, *(y_nav[:, i] for i in range(3)), *(z_nav[:, i] for i in range(3)))
            )
            plots.set_options(
                self.fit_plot, series=plots.xyz_series("point", "meas {}", "sig {}"), title=FIT_TITLE
            )
        else:
            plots.set_plot(self.fit_plot, (np.array([1.0, 2.0]), *(np.full(2, np.nan) for _ in range(6))))
            plots.set_options(
                self.fit_plot,
                series=plots.xyz_series("point", "meas {}", "sig {}"),
                title=f"segment {seg.index}: no fit to show (not located)",
            )
