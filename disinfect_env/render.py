"""Rendering of a DisinfectNavEnv: headless numpy rasterisation, optional matplotlib window.

:func:`render_rgb` draws, on a white floor with ``px_per_cell`` pixels per cell: obstacle cells
(dark grey), the disinfection targets as strips on the obstacle faces coloured by dose
(red = no dose, through orange and yellow, to green = target dose reached), the start (blue
square) and goal (green ring), the trajectory coloured by the robot's actual speed (dark blue =
stopped or reversing, through teal, to yellow = v_max), the lidar rays (light red, to the
noise-free hit points) and the robot (orange disc with a black heading tick). Image row 0 is the
top of the picture, as image files expect, and shows the map's highest y: the map's row 0 is at
the bottom (y up), as docs/design.md ("Coordinates and map files") asks of plots.

Nothing here imports pygame. :class:`HumanViewer` (``render_mode="human"``) shows the frames
in a matplotlib window and raises a clear RuntimeError when no interactive display is
available.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np

from disinfect_env.checks import check_int

__all__ = ["render_rgb", "draw_scene", "dose_colors", "speed_colors", "HumanViewer", "save_frames"]

_FLOOR = np.array([248, 248, 244], dtype=np.float64)
_OBSTACLE = np.array([64, 64, 72], dtype=np.float64)
_ROBOT = np.array([245, 140, 30], dtype=np.float64)
_RAY = np.array([240, 120, 120], dtype=np.float64)
_START = np.array([40, 90, 220], dtype=np.float64)
_GOAL = np.array([20, 170, 60], dtype=np.float64)
_BLACK = np.zeros(3)

# piecewise-linear colour maps (stops in [0, 1], RGB 0..255)
_DOSE_STOPS = np.array([0.0, 0.5, 0.999999, 1.0])
_DOSE_RGB = np.array([[215, 40, 40], [245, 160, 40], [240, 220, 60], [40, 170, 70]], float)
_SPEED_STOPS = np.array([0.0, 0.5, 1.0])
_SPEED_RGB = np.array([[40, 30, 110], [30, 150, 140], [250, 225, 30]], float)


def _cmap(t: np.ndarray, stops: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    return np.stack([np.interp(t, stops, rgb[:, k]) for k in range(3)], axis=-1)


def dose_colors(dose: np.ndarray, target_dose: float) -> np.ndarray:
    """(T, 3) RGB (0..255) of targets by dose fraction; green exactly when dose >= target."""
    frac = np.asarray(dose, dtype=float) / float(target_dose)
    col = _cmap(np.minimum(frac, 0.999999), _DOSE_STOPS, _DOSE_RGB)
    col[frac >= 1.0] = _DOSE_RGB[-1]
    return col


def speed_colors(speed_fraction: np.ndarray) -> np.ndarray:
    """(K, 3) RGB (0..255) of trajectory segments by speed / v_max (clipped to [0, 1])."""
    return _cmap(speed_fraction, _SPEED_STOPS, _SPEED_RGB)


class _Canvas:
    """Float RGB image in world coordinates (y up); converted to uint8 (flipped) at the end."""

    def __init__(self, width: int, height: int, scale: int) -> None:
        self.s = float(scale)
        self.w = width * scale
        self.h = height * scale
        self.img = np.empty((self.h, self.w, 3))
        self.img[:] = _FLOOR

    def rect(self, x0: float, y0: float, x1: float, y1: float, color: np.ndarray) -> None:
        s = self.s
        c0 = min(max(math.floor(x0 * s + 0.5), 0), self.w)
        c1 = min(max(math.floor(x1 * s + 0.5), 0), self.w)
        r0 = min(max(math.floor(y0 * s + 0.5), 0), self.h)
        r1 = min(max(math.floor(y1 * s + 0.5), 0), self.h)
        if c1 > c0 and r1 > r0:
            self.img[r0:r1, c0:c1] = color

    def disc(self, x: float, y: float, r: float, color: np.ndarray, ring: float = 0.0) -> None:
        s = self.s
        cx, cy, rr = x * s, y * s, r * s
        c0, c1 = max(int(cx - rr - 1), 0), min(int(cx + rr + 2), self.w)
        r0, r1 = max(int(cy - rr - 1), 0), min(int(cy + rr + 2), self.h)
        if c1 <= c0 or r1 <= r0:
            return
        yy, xx = np.mgrid[r0:r1, c0:c1]
        d = np.hypot(xx + 0.5 - cx, yy + 0.5 - cy)
        m = d <= rr
        if ring > 0:
            m &= d >= rr - ring * s
        self.img[r0:r1, c0:c1][m] = color

    def lines(self, p0: np.ndarray, p1: np.ndarray, colors: np.ndarray, width: float = 1.0,
              alpha: float = 1.0) -> None:
        """Segments p0[i] -> p1[i] (world units) in colors[i] (or one colour)."""
        p0 = np.asarray(p0, dtype=float).reshape(-1, 2) * self.s
        p1 = np.asarray(p1, dtype=float).reshape(-1, 2) * self.s
        if len(p0) == 0:
            return
        colors = np.broadcast_to(np.asarray(colors, dtype=float), (len(p0), 3))
        n = np.maximum(np.ceil(np.hypot(*(p1 - p0).T) * 2).astype(int), 1) + 1
        seg = np.repeat(np.arange(len(p0)), n)
        start = np.cumsum(n) - n
        t = (np.arange(n.sum()) - np.repeat(start, n)) / np.repeat(n - 1, n).clip(1)
        pts = p0[seg] + (p1 - p0)[seg] * t[:, None]
        half = max(int(round(width / 2)), 0)
        offs = range(-half, half + 1)
        for dx in offs:
            for dy in offs:
                c = np.floor(pts[:, 0] + dx).astype(int)
                r = np.floor(pts[:, 1] + dy).astype(int)
                ok = (c >= 0) & (c < self.w) & (r >= 0) & (r < self.h)
                if alpha >= 1.0:
                    self.img[r[ok], c[ok]] = colors[seg[ok]]
                else:
                    cur = self.img[r[ok], c[ok]]
                    self.img[r[ok], c[ok]] = (1 - alpha) * cur + alpha * colors[seg[ok]]

    def to_uint8(self) -> np.ndarray:
        return np.ascontiguousarray(np.clip(self.img[::-1], 0, 255).astype(np.uint8))


def draw_scene(
    grid: Any,
    px_per_cell: int = 20,
    *,
    targets: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    dose: np.ndarray | None = None,
    target_dose: float = 100.0,
    trajectory: np.ndarray | None = None,
    speed_fraction: np.ndarray | None = None,
    robot: tuple[float, float, float] | None = None,
    radius: float = 0.3,
    rays: np.ndarray | None = None,
    start: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
) -> np.ndarray:
    """Draw a scene from plain arrays (world units); returns (H*px, W*px, 3) uint8.

    ``rays`` is (N, 2) of hit points; ``speed_fraction`` has one entry per trajectory point.
    """
    cv = _Canvas(grid.width, grid.height, check_int("px_per_cell", px_per_cell, 1, 200))
    for x0, y0, x1, y1 in np.asarray(grid.obstacle_rects, dtype=float):
        cv.rect(x0, y0, x1, y1, _OBSTACLE)
    if targets is not None and len(targets):
        tg = np.asarray(targets, dtype=float)
        nr = np.asarray(normals, dtype=float)
        cols = dose_colors(np.zeros(len(tg)) if dose is None else dose, target_dose)
        th = max(2.0 / cv.s, 0.12)  # strip thickness, world units
        for (mx, my), (nx, ny), col in zip(tg, nr, cols, strict=True):
            # strip on the obstacle side of the face, 0.8 cell long
            ex, ey = abs(ny) * 0.4, abs(nx) * 0.4
            ax, ay = mx - nx * th, my - ny * th
            cv.rect(min(mx, ax) - ex, min(my, ay) - ey, max(mx, ax) + ex, max(my, ay) + ey, col)
    if start is not None:
        cv.rect(start[0] - 0.2, start[1] - 0.2, start[0] + 0.2, start[1] + 0.2, _START)
    if goal is not None:
        cv.disc(goal[0], goal[1], 0.35, _GOAL, ring=0.12)
    if robot is not None and rays is not None and len(rays):
        origin = np.broadcast_to(np.asarray(robot[:2], dtype=float), (len(rays), 2))
        cv.lines(origin, rays, _RAY, width=1.0, alpha=0.6)
    if trajectory is not None and len(trajectory) >= 2:
        tr = np.asarray(trajectory, dtype=float)
        sf = np.zeros(len(tr)) if speed_fraction is None else np.asarray(speed_fraction)
        cols = speed_colors(0.5 * (sf[1:] + sf[:-1]))
        cv.lines(tr[:-1], tr[1:], cols, width=max(1.0, cv.s / 8))
    if robot is not None:
        x, y, h = (float(v) for v in robot)
        cv.disc(x, y, radius, _ROBOT)
        tip = np.array([[x + radius * np.cos(h), y + radius * np.sin(h)]])
        cv.lines(np.array([[x, y]]), tip, _BLACK, width=max(1.0, cv.s / 10))
    return cv.to_uint8()


def render_rgb(env: Any, px_per_cell: int = 20) -> np.ndarray:
    """An RGB frame (H x W x 3 uint8) of a DisinfectNavEnv's current state."""
    u = env.unwrapped if hasattr(env, "unwrapped") else env
    dm = u.dose_model
    ranges = u.last_ranges
    x, y, h = (float(v) for v in u.pose)
    ang = h + u.lidar.offsets
    rays = np.column_stack([x + ranges * np.cos(ang), y + ranges * np.sin(ang)])
    return draw_scene(
        u.grid,
        px_per_cell,
        targets=dm.targets,
        normals=dm.normals,
        dose=dm.dose,
        target_dose=dm.uv.target_dose,
        trajectory=u.trajectory,
        speed_fraction=u.speeds / u.robot_config.v_max,
        robot=(x, y, h),
        radius=u.radius,
        rays=rays,
        start=u.start,
        goal=u.goal,
    )


_NON_INTERACTIVE = {
    "agg", "pdf", "ps", "svg", "pgf", "cairo", "template",
    "module://matplotlib_inline.backend_inline",
}


class HumanViewer:
    """A matplotlib window that shows RGB frames (render_mode="human")."""

    def __init__(self, title: str = "DisinfectNav") -> None:
        try:
            import matplotlib
        except ImportError as e:  # pragma: no cover - matplotlib is a dependency
            raise RuntimeError("render_mode='human' needs matplotlib") from e
        headless = sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        )
        backend = str(matplotlib.get_backend()).lower()
        if headless or backend in _NON_INTERACTIVE:
            raise RuntimeError(
                "render_mode='human' needs an interactive display, but "
                + ("no DISPLAY/WAYLAND_DISPLAY is set" if headless else
                   f"matplotlib's backend is the non-interactive {backend!r}")
                + "; use render_mode='rgb_array' (e.g. with gymnasium.wrappers.RecordVideo) instead"
            )
        import matplotlib.pyplot as plt

        self._plt = plt
        plt.ion()
        self.fig, self.ax = plt.subplots()
        self.fig.canvas.manager.set_window_title(title)
        self.ax.set_axis_off()
        self._im = None

    def show(self, frame: np.ndarray) -> None:
        if self._im is None:
            self._im = self.ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self.fig.canvas.draw_idle()
        self._plt.pause(0.001)

    def close(self) -> None:
        self._plt.close(self.fig)


def save_frames(frames: list[np.ndarray], path: str | os.PathLike, fps: int = 10) -> str:
    """Write one frame as ``.png`` or several as an animated ``.gif`` (Pillow, which
    matplotlib already depends on, is imported lazily)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to save")
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    import io

    from disinfect_env.files import write_bytes_atomic

    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    buf = io.BytesIO()
    if ext == ".gif":
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(1, int(1000 / fps)), loop=0)
    elif ext == ".png":
        images[-1].save(buf, format="PNG")
    else:
        raise ValueError(f"unsupported image type {ext!r}: use .png or .gif")
    write_bytes_atomic(path, buf.getvalue())  # atomic, never through a symbolic link
    return path
