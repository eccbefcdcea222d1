"""Rendering: headless rgb_array frames with row 0 at the bottom, colours, no pygame."""

import math
import subprocess
import sys

import numpy as np
import pytest

from disinfect_env.envs import DisinfectNavEnv
from disinfect_env.maps import GridMap
from disinfect_env.render import HumanViewer, dose_colors, draw_scene, speed_colors

PX = 10


def corner_grid():
    occ = np.zeros((6, 8), dtype=np.int8)
    occ[0, 0] = 1  # bottom-left cell (row 0)
    return GridMap.from_array(occ, start=(4.5, 3.5), goal=(7.5, 5.5))


def pixel(img, x, y):
    """The pixel at world point (x, y), PX pixels per cell, y up (image row 0 = top)."""
    h = img.shape[0]
    return img[h - 1 - int(y * PX), int(x * PX)]


def test_rgb_array_shape_dtype_and_row0_at_bottom():
    env = DisinfectNavEnv(grid=corner_grid(), render_mode="rgb_array", render_px_per_cell=PX)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (6 * PX, 8 * PX, 3) and img.dtype == np.uint8
    obstacle = pixel(img, 0.5, 0.5)
    floor = pixel(img, 0.5, 5.5)  # top-left cell is free
    assert obstacle.tolist() == [64, 64, 72]
    assert floor.tolist() == [248, 248, 244]
    # image row 0 (top) is the map's highest row: free; the last image row holds the obstacle
    assert img[0, 2].tolist() == [248, 248, 244]
    assert img[-1, 2].tolist() == [64, 64, 72]
    # the robot (orange) is drawn at its position
    assert pixel(img, 4.5 - 0.15, 3.5 - 0.15).tolist() == [245, 140, 30]


def test_dose_colour_turns_green_when_covered():
    grid = corner_grid()
    env = DisinfectNavEnv(grid=grid, render_mode="rgb_array", render_px_per_cell=PX)
    env.reset(seed=0, options={"start": (1.5, 0.5)})  # right beside the obstacle's +x face
    img0 = env.render()
    face = pixel(img0, 0.95, 0.5)  # strip on the obstacle side of the face x = 1
    assert face.tolist() == [215, 40, 40]  # no dose: red
    for _ in range(100):  # 10 s at 0.5 m: well over 100 J/m^2
        env.step(np.zeros(2))
    assert env.dose_model.covered().any()
    img1 = env.render()
    assert pixel(img1, 0.95, 0.5).tolist() == [40, 170, 70]


def test_trajectory_coloured_by_speed():
    grid = GridMap.from_array(np.zeros((6, 12), dtype=np.int8), start=(1.5, 3.0), goal=(11, 5))
    env = DisinfectNavEnv(grid=grid, render_mode="rgb_array", render_px_per_cell=PX,
                          robot={"a_max": math.inf}, lidar={"n_rays": 1, "fov_deg": 1.0})
    env.reset(seed=0, options={"heading": 0.0})
    for _ in range(20):  # 1 m at full speed: x 1.5 -> 2.5
        env.step(np.array([1.0, 0.0]))
    for _ in range(40):  # 1 m at half speed: x 2.5 -> 3.5 (the robot disc covers 3.2..3.8)
        env.step(np.array([0.5, 0.0]))
    img = env.render()
    fast = pixel(img, 2.0, 3.0)
    slow = pixel(img, 2.9, 3.0)
    assert fast.tolist() == speed_colors(np.array([1.0]))[0].astype(np.uint8).tolist()
    assert slow.tolist() == speed_colors(np.array([0.5]))[0].astype(np.uint8).tolist()


def test_colour_maps():
    c = dose_colors(np.array([0.0, 50.0, 99.9, 100.0, 1e6]), 100.0)
    assert c[0].tolist() == [215, 40, 40]
    assert c[3].tolist() == c[4].tolist() == [40, 170, 70]
    assert c[2].tolist() != [40, 170, 70]  # green only at the target dose
    s = speed_colors(np.array([-1.0, 0.0, 1.0, 2.0]))
    assert s[0].tolist() == s[1].tolist() and s[2].tolist() == s[3].tolist()


def test_draw_scene_validates_scale():
    with pytest.raises(ValueError):
        draw_scene(corner_grid(), 0)


def test_human_mode_without_display_raises_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        HumanViewer()
    env = DisinfectNavEnv(render_mode="human")
    with pytest.raises(RuntimeError, match="rgb_array"):
        env.reset(seed=0)


def test_render_without_mode_returns_none_and_warns():
    env = DisinfectNavEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_no_pygame_import():
    code = (
        "import sys, numpy as np\n"
        "import disinfect_env, disinfect_env.envs, disinfect_env.render\n"
        "from disinfect_env.envs import DisinfectNavEnv\n"
        "e = DisinfectNavEnv(render_mode='rgb_array'); e.reset(seed=0); e.step(np.zeros(2))\n"
        "e.render()\n"
        "assert 'pygame' not in sys.modules, 'pygame imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
