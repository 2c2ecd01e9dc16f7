"""The page's camera views, framed on the scene's bounding box: plain geometry, no viser.

A view is a direction (from the front, ``elevation`` degrees above the horizon; z up); :func:`frame` puts a
perspective camera looking that way as close as it can be while every point of the scene projects into a
region of the window: left of viser's GUI panel, inside a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    import viser

View = Literal["overview", "top", "side"]

ELEVATION_DEG: dict[View, float] = {"overview": 35.0, "top": 89.5, "side": 0.0}
"""How far above the horizon each view looks down (the top view is a hair off vertical, so that +y is up
the screen)."""
FOV_Y_RAD = math.radians(30.0)
"""The page's vertical field of view: narrow, so that near rows are not drawn much larger than far ones
(viser's default, 75°, bends the rows at the window's edges)."""
WINDOW_PX = (1440, 860)
"""The window the first view is framed for (the browser reports its real size only once connected)."""
PANEL_PX = 345.0
"""Width of viser's GUI panel on the right of the window ("medium" controls) and its margin, pixels."""
MARGIN_NDC = 0.04
"""Space kept free around the scene, in normalised device coordinates (the window is 2 wide, 2 high)."""


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is and what it looks at (metres, nav frame), with the field of view it assumes."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    fov_y_rad: float = FOV_Y_RAD
    near_m: float = 0.01
    far_m: float = 1000.0
    """Clipping distances: the scene lies well inside them (a long corridor's camera stands far back)."""


def apply(pose: CameraPose, cam: viser.CameraHandle | viser.InitialCameraConfig) -> None:
    """Put ``pose`` on a client's camera or on the server's first view."""
    cam.fov, cam.near, cam.far = pose.fov_y_rad, pose.near_m, pose.far_m
    cam.position = pose.position
    cam.look_at = pose.look_at


def forward(view: View) -> np.ndarray:
    """Unit vector the camera looks along in ``view``."""
    e = math.radians(ELEVATION_DEG[view])
    return np.array([0.0, math.cos(e), -math.sin(e)])


def _basis(fwd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) of a camera looking along ``fwd`` with +z up."""
    f = fwd / np.linalg.norm(fwd)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, f), f


def region(width_px: float, height_px: float) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1), normalised device coordinates, of the window left of the GUI panel, less a margin."""
    x1 = 1.0 - 2.0 * PANEL_PX / max(width_px, 2.0 * PANEL_PX + 1.0)
    return -1.0 + MARGIN_NDC, x1 - MARGIN_NDC, -1.0 + MARGIN_NDC, 1.0 - MARGIN_NDC


def project(points: np.ndarray, pose: CameraPose, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """Normalised device coordinates (N, 2) (x right, y up, ±1 at the window's edges) and depths (N,) of
    ``points`` (N, 3) seen by ``pose`` in a window ``aspect`` = width / height."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.asarray(pose.position)
    right, up, f = _basis(np.asarray(pose.look_at) - np.asarray(pose.position))
    depth = p @ f
    t = math.tan(pose.fov_y_rad / 2)
    ndc = np.stack([(p @ right) / (depth * t * aspect), (p @ up) / (depth * t)], axis=1)
    return ndc, depth


def frame(
    points: np.ndarray,
    view: View,
    *,
    width_px: float = WINDOW_PX[0],
    height_px: float = WINDOW_PX[1],
    fov_y_rad: float = FOV_Y_RAD,
) -> CameraPose:
    """The closest camera looking along ``view`` that sees every one of ``points`` (N, 3) inside
    :func:`region` of a ``width_px`` × ``height_px`` window; it looks at the points' middle depth.

    Notes
    -----
    With the orientation fixed, "point c projects inside [x0, x1] × [y0, y1]" is linear in the camera's
    position: in the camera's axes (right r, up u, forward f), x0·k_x·Z ≤ c_r − p_r ≤ x1·k_x·Z with
    Z = c_f − p_f and k_x = tan(fov/2)·aspect (the same for y with k_y = tan(fov/2)).  For each p_f the
    feasible p_r (and p_u) is an interval that widens as the camera backs away, so the closest p_f is
    found by bisection and p_r, p_u are the middles of their intervals there.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not pts.size:
        pts = np.zeros((1, 3))
    right, up, f = _basis(forward(view))
    aspect = width_px / height_px
    x0, x1, y0, y1 = region(width_px, height_px)
    ky = math.tan(fov_y_rad / 2)
    kx = ky * aspect
    cr, cu, cf = pts @ right, pts @ up, pts @ f
    size = float(np.ptp(pts, axis=0).max()) + 1.0

    def intervals(pf: float) -> tuple[float, float, float, float]:
        z = cf - pf
        return (
            float(np.max(cr - x1 * kx * z)),
            float(np.min(cr - x0 * kx * z)),
            float(np.max(cu - y1 * ky * z)),
            float(np.min(cu - y0 * ky * z)),
        )

    def fits(pf: float) -> bool:
        rl, rh, ul, uh = intervals(pf)
        return rl <= rh and ul <= uh

    near = float(cf.min()) - 1e-3 * size  # in front of every point
    far = near - 1e3 * size
    if fits(near):
        far = near
    for _ in range(80):
        mid = 0.5 * (near + far)
        if fits(mid):
            far = mid
        else:
            near = mid
    pf = far
    rl, rh, ul, uh = intervals(pf)
    pr, pu = 0.5 * (rl + rh), 0.5 * (ul + uh)
    position = pr * right + pu * up + pf * f
    target = position + (float(np.median(cf)) - pf) * f
    nearest, farthest = float(cf.min()) - pf, float(cf.max()) - pf
    return CameraPose(
        tuple(float(v) for v in position),  # type: ignore[arg-type]
        tuple(float(v) for v in target),  # type: ignore[arg-type]
        fov_y_rad,
        near_m=min(0.01, 0.1 * nearest),
        far_m=max(1000.0, 10.0 * farthest),
    )
