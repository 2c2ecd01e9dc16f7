"""The *Timeline* panel and the walker in 3-D: a time slider, Play/Pause and a speed, the accelerometer
and magnetometer around the time, and the estimated and true positions at it."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from . import model, plots
from .shapes import CORRIDOR_WIDTH_M, WALKER_EM

if TYPE_CHECKING:
    import viser

WALKER_RGB = (220, 20, 60)
TRUTH_RGB = (44, 160, 44)
TRACE_WINDOW_S = 10.0
"""Half-width of the timeline's trace window."""
PLAY_TICK_S = 0.1
SPEEDS = ("1x", "2x", "5x", "10x", "30x")
ACC_SERIES = (
    {"label": "t (s)"},
    {"label": "‖acc‖", "stroke": "#555555"},
    {"label": "steps", "stroke": "#1f77b4", "width": 0, "points": {"show": True, "size": 7}},
    {"label": "now", "stroke": "#d62728", "width": 0, "points": {"show": True, "size": 12}},
)
MAG_SERIES = (
    {"label": "t (s)"},
    {"label": "x", "stroke": "#1f77b4"},
    {"label": "y", "stroke": "#2ca02c"},
    {"label": "z", "stroke": "#d62728"},
    {"label": "now", "stroke": "#000000", "width": 0, "points": {"show": True, "size": 12}},
)


class WalkerLayer:
    """The walker's ball at the estimated position and the truth's beside the floor (hidden when not
    known), sized for the scene's em."""

    def __init__(self, server: viser.ViserServer, em_m: float) -> None:
        self.radius_m = WALKER_EM * em_m
        self.estimate: viser.IcosphereHandle = server.scene.add_icosphere(
            "/walker/estimate", radius=self.radius_m, color=WALKER_RGB, visible=False
        )
        self.truth: viser.IcosphereHandle = server.scene.add_icosphere(
            "/walker/truth", radius=0.75 * self.radius_m, color=TRUTH_RGB, visible=False
        )

    def show(self, estimate_m: float | None, truth_m: float | None) -> None:
        r = self.radius_m
        if estimate_m is not None:
            self.estimate.position = (estimate_m, 0.0, r)
        self.estimate.visible = estimate_m is not None
        if truth_m is not None:
            self.truth.position = (truth_m, CORRIDOR_WIDTH_M / 2 + 0.2 * r, 0.75 * r)
        self.truth.visible = truth_m is not None


class Timeline:
    """The time shown: :attr:`time_s` (seconds from the walk's first sample), Play, and the walker at that
    time on :attr:`walker` (a :class:`WalkerLayer`, replaced with the scene's other layers).

    ``entry()`` is the walk shown, ``cell_length_m()`` the matching grid's G; ``lock`` is the page's, held
    while the time moves (the player thread and the browser's slider both move it).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        walker: WalkerLayer,
        lock: threading.RLock,
        entry: Callable[[], model.WalkEntry | None],
        cell_length_m: Callable[[], float],
    ) -> None:
        self._server = server
        self.walker = walker
        self._lock = lock
        self._entry = entry
        self._cell_length_m = cell_length_m
        self.time_s = 0.0
        self.playing = False
        self.player: threading.Thread | None = None
        """The thread that moves the time while playing (None before the first Play)."""
        self._stop = threading.Event()
        self._setting = False
        gui = server.gui
        with gui.add_folder("Timeline"):
            self.slider: viser.GuiSliderHandle[float] = gui.add_slider(
                "Time (s)", min=0.0, max=1.0, step=0.1, initial_value=0.0
            )

            @self.slider.on_update
            def _(_: viser.GuiEvent) -> None:
                if not self._setting:
                    self.set_time(float(self.slider.value), from_slider=True)

            self.play_button: viser.GuiButtonHandle = gui.add_button("Play")

            @self.play_button.on_click
            def _(_: viser.GuiEvent) -> None:
                self.toggle_play()

            self.speed_dropdown: viser.GuiDropdownHandle[str] = gui.add_dropdown(
                "Speed", SPEEDS, initial_value="5x"
            )
            self.md: viser.GuiMarkdownHandle = gui.add_markdown("")
            self.acc_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)),
                series=({"label": "t (s)"}, {"label": "‖acc‖"}, {"label": "steps"}, {"label": "now"}),
                scales=plots.x_scale(),
                title="accelerometer norm, m/s² (steps marked)",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )
            self.mag_plot: viser.GuiUplotHandle = gui.add_uplot(
                data=(np.zeros(2),) * 5,
                series=({"label": "t (s)"}, {"label": "x"}, {"label": "y"}, {"label": "z"}, {"label": "now"}),
                scales=plots.x_scale(),
                title="magnetometer (body frame)",
                aspect=2.0,
                padding=plots.PLOT_PADDING,
            )

    @contextlib.contextmanager
    def _set(self) -> Iterator[None]:
        """A slider value set by the page is not a move: its callback (run at once) does nothing."""
        self._setting = True
        try:
            yield
        finally:
            self._setting = False

    # ------------------------------------------------------------------------------------------ a walk

    def show_walk(self, e: model.WalkEntry | None, *, keep_time: bool) -> None:
        """Walk ``e`` on the timeline: the slider's span, the plots' options, the time (kept if asked, within
        the walk), the markers and traces."""
        duration = e.walk.duration_s if e is not None and e.walk is not None else 1.0
        self.slider.max = max(duration, 0.1)
        if not keep_time:
            self.time_s = 0.0
        self.time_s = min(self.time_s, duration)
        with self._set():
            self.slider.value = round(self.time_s, 1)  # type: ignore[misc]
        self._configure_traces(e)
        self._draw(e)

    def _configure_traces(self, e: model.WalkEntry | None) -> None:
        """The trace plots' series, title and y range for walk ``e`` (its whole recording, so the range
        holds while the window moves)."""
        from localizer.steps import acc_norm

        w = e.walk if e is not None else None
        acc_range = plots.y_range(acc_norm(w.acc_body)) if w is not None else (0.0, 1.0)
        mag_range = plots.y_range(w.mag_body) if w is not None else (0.0, 1.0)
        plots.set_options(self.acc_plot, series=ACC_SERIES, scales=plots.fixed_y(acc_range))
        plots.set_options(
            self.mag_plot,
            series=MAG_SERIES,
            scales=plots.fixed_y(mag_range),
            title=f"magnetometer (body frame), {w.mag_unit}"
            if w is not None
            else "magnetometer (body frame)",
        )

    # -------------------------------------------------------------------------------------------- time

    def set_time(self, t_s: float, *, from_slider: bool = False) -> None:
        """Move the timeline to ``t_s`` seconds: the walker, the truth marker and the trace cursor."""
        with self._lock, self._server.atomic():
            e = self._entry()
            duration = e.walk.duration_s if e is not None and e.walk is not None else 0.0
            self.time_s = float(min(max(t_s, 0.0), duration))
            if not from_slider:
                with self._set():
                    self.slider.value = round(self.time_s, 1)  # type: ignore[misc]
            self._draw(e)

    def walker_position_m(self) -> tuple[float | None, float | None]:
        """(estimated, true) position at the timeline's time, metres (None when unknown)."""
        e = self._entry()
        if e is None or e.walk is None:
            return None, None
        est = None
        if e.loc is not None:
            x = float(model.estimated_position_m(e.loc, np.array([self.time_s]))[0])
            est = x if math.isfinite(x) else None
        tru = model.true_position_m(e.walk, np.array([self.time_s]))
        return est, (float(tru[0]) if tru is not None else None)

    def _draw(self, e: model.WalkEntry | None) -> None:
        self.md.content = self._draw_walker()
        if e is not None and e.walk is not None:
            self._draw_traces(e)

    def _draw_walker(self) -> str:
        """Put the walker (and the truth) where they are at the time; returns the line under the slider."""
        est, tru = self.walker_position_m()
        self.walker.show(est, tru)
        G = self._cell_length_m()
        parts = [f"t = {self.time_s:.1f} s"]
        if est is not None:
            parts.append(f"estimate {est:.1f} m (cell {int(est // G) + 1})")
        else:
            parts.append("no estimate yet")
        if tru is not None:
            parts.append(f"truth {tru:.1f} m (cell {int(tru // G) + 1})")
        return " · ".join(parts)

    def _draw_traces(self, e: model.WalkEntry) -> None:
        from localizer.steps import acc_norm

        w = e.walk
        assert w is not None
        t = w.time_s - w.time_s[0]
        lo, hi = np.searchsorted(t, [self.time_s - TRACE_WINDOW_S, self.time_s + TRACE_WINDOW_S])
        stride = max(1, int((hi - lo) // 1500))
        sl = slice(lo, max(hi, lo + 2), stride)
        tt = t[sl]
        if tt.size < 2:
            return
        norm = acc_norm(w.acc_body[sl])
        steps = np.full(tt.shape, np.nan)
        if e.loc is not None and e.loc.steps.count:
            pt = np.asarray(e.loc.steps.peak_time_s)
            inside = pt[(pt >= tt[0]) & (pt <= tt[-1])]
            j = np.clip(np.searchsorted(tt, inside), 0, tt.size - 1)
            steps[j] = norm[j]
        now = np.full(tt.shape, np.nan)
        jn = int(np.clip(np.searchsorted(tt, self.time_s), 0, tt.size - 1))
        now[jn] = norm[jn]
        mag = w.mag_body[sl]
        now_m = np.full(tt.shape, np.nan)
        now_m[jn] = mag[jn, 0]
        # data only: the options were set for this walk (``_configure_traces``); re-sending them on every
        # tick of Play blanks the plots in the browser
        self.acc_plot.data = (tt, norm, steps, now)
        self.mag_plot.data = (tt, mag[:, 0], mag[:, 1], mag[:, 2], now_m)

    # -------------------------------------------------------------------------------------------- play

    def toggle_play(self) -> bool:
        """Start or stop replaying the walk; returns whether it now plays."""
        with self._lock:
            self.playing = not self.playing
            self.play_button.label = "Pause" if self.playing else "Play"
            if self.playing and (self.player is None or not self.player.is_alive()):
                e = self._entry()
                if e is not None and e.walk is not None and self.time_s >= e.walk.duration_s - 1e-6:
                    self.set_time(0.0)
                self.player = threading.Thread(target=self._play_loop, name="viewer-player", daemon=True)
                self.player.start()
            return self.playing

    def _play_loop(self) -> None:
        last = time.monotonic()
        while self.playing and not self._stop.is_set():
            time.sleep(PLAY_TICK_S)
            now = time.monotonic()
            speed = float(str(self.speed_dropdown.value).rstrip("x"))
            e = self._entry()
            if e is None or e.walk is None:
                break
            self.set_time(self.time_s + speed * (now - last))
            last = now
            if self.time_s >= e.walk.duration_s:
                break
        with self._lock:
            self.playing = False
            self.play_button.label = "Play"

    def close(self) -> None:
        self._stop.set()
        self.playing = False
