"""uPlot helpers shared by the panels: fixed y ranges, options sent only when they change, series styles."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import viser

PLOT_PADDING = (14, 24, 0, 0)
"""uPlot padding (top, right, bottom, left), pixels: room above the plot for its top tick label."""
PLOT_MARGIN = 0.1
"""Space left above and below a plot's values, as a fraction of their range (markers are not cut)."""
XYZ_COLORS = ("#1f77b4", "#2ca02c", "#d62728")


def x_scale() -> dict[str, Any]:
    """A plain number x axis (uPlot draws dates without ``time: False``)."""
    return {"x": {"time": False}}


def y_range(*series: np.ndarray) -> tuple[float, float]:
    """A y range holding every finite value of ``series`` with ``PLOT_MARGIN`` of their span to spare."""
    ys = [np.asarray(y, dtype=np.float64).ravel() for y in series]
    values = np.concatenate(ys) if ys else np.zeros(0)
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    pad = PLOT_MARGIN * (hi - lo) if hi > lo else max(abs(hi) * PLOT_MARGIN, 1e-3)
    return lo - pad, hi + pad


def fixed_y(lo_hi: tuple[float, float]) -> dict[str, Any]:
    """Scales with a plain x axis and the y range ``lo_hi`` fixed."""
    return {"x": {"time": False}, "y": {"auto": False, "range": list(lo_hi)}}


def set_options(handle: viser.GuiUplotHandle, **options: Any) -> None:
    """Assign uPlot options (``series``, ``scales``, ``title``) that differ from the handle's.

    Every assignment is a message that makes the browser's uPlot apply its options again; done between
    the data pushes of Play, it loses the x scale (nothing drawn, then a stale x window): only data may
    change on every tick."""
    for name, value in options.items():
        if getattr(handle, name) != value:
            setattr(handle, name, value)


def set_plot(handle: viser.GuiUplotHandle, data: tuple[np.ndarray, ...]) -> None:
    """Put ``data`` (x, then the series) on a uPlot with its y range fixed from the finite values.

    uPlot's automatic range turns NaN (a series' gaps: steps marked at a few samples, a truth that is not
    known) into an empty plot; with the range given, NaN points are simply not drawn."""
    handle.data = data
    set_options(handle, scales=fixed_y(y_range(*data[1:])))


def padded_x(k: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(k, *ys)`` with a NaN point half a step before the first and after the last ``k``: uPlot's x range
    then leaves room for the markers at both ends."""
    step = float(np.min(np.diff(k))) if k.size > 1 else 1.0
    x = np.concatenate([[k[0] - step / 2], k, [k[-1] + step / 2]])
    return (x, *(np.concatenate([[np.nan], np.asarray(y, dtype=np.float64), [np.nan]]) for y in ys))


def xyz_series(x_label: str, solid: str, dashed: str) -> tuple[Any, ...]:
    """uPlot series: x, then x/y/z solid (``solid.format(axis)``), then x/y/z dashed, same colours."""
    out: list[dict[str, Any]] = [{"label": x_label}]
    out += [
        {"label": solid.format(a), "stroke": c, "width": 2} for a, c in zip("xyz", XYZ_COLORS, strict=True)
    ]
    out += [
        {"label": dashed.format(a), "stroke": c, "dash": (6.0, 4.0)}
        for a, c in zip("xyz", XYZ_COLORS, strict=True)
    ]
    return tuple(out)


def ramp(f: float) -> str:
    """A CSS colour from blue (f = 0) to red (f = 1)."""
    f = min(max(f, 0.0), 1.0)
    r, g, b = (31 + f * (214 - 31), 119 + f * (39 - 119), 180 + f * (40 - 180))
    return f"rgb({r:.0f},{g:.0f},{b:.0f})"
