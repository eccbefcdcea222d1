"""Every way to name a map: :func:`load_map` (a ``.txt``, MovingAI ``.map`` or ROS
``.yaml``/``.yml`` file, by its extension), the built-in maps (``BUILTIN_NAMES``,
:func:`builtin_maps`, stored as text under ``disinfect_env/data``) and :func:`get_map`
(a built-in name, a file path or a GridMap).
"""

from __future__ import annotations

import functools
import os
from importlib import resources
from pathlib import Path

from disinfect_env.checks import check_positive
from disinfect_env.maps.grid import GridMap
from disinfect_env.maps.movingai import parse_movingai_map
from disinfect_env.maps.ros import load_ros_map
from disinfect_env.maps.text import _read_text, parse_text_map


def load_map(
    path: str | os.PathLike,
    cell_size: float | None = None,
    *,
    unknown: str = "obstacle",
    downsample: int = 1,
    downsample_rule: str = "any",
) -> GridMap:
    """Load a ``.txt``, MovingAI ``.map`` or ROS ``.yaml``/``.yml`` map file.

    ``cell_size`` (metres per cell, default 1.0) applies to text and MovingAI maps; a ROS
    map takes it from its ``resolution`` (times ``downsample``). ``unknown``, ``downsample``
    and ``downsample_rule`` are the options of :func:`load_ros_map` (ROS maps only).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"map file not found: {p}")
    if p.suffix.lower() in (".yaml", ".yml"):
        if cell_size is not None:
            raise ValueError("cell_size: a ROS map takes its cell size from 'resolution'")
        return load_ros_map(p, unknown=unknown, downsample=downsample,
                            downsample_rule=downsample_rule)
    if unknown != "obstacle" or downsample != 1 or downsample_rule != "any":
        raise ValueError("unknown, downsample and downsample_rule apply to ROS (.yaml) maps "
                         "only")
    cs = 1.0 if cell_size is None else check_positive("cell_size", cell_size, wrong_type=TypeError)
    text = _read_text(p)
    if p.suffix.lower() == ".map":
        return parse_movingai_map(text, str(p), cs)
    return parse_text_map(text, str(p), cs)


BUILTIN_NAMES = ("paper20", "rooms30", "ward200")
#: metres per cell of the built-ins (1.0 unless listed)
_BUILTIN_CELL = {"ward200": 0.1}


@functools.cache
def _builtin(name: str) -> GridMap:
    text = resources.files("disinfect_env").joinpath("data").joinpath(f"{name}.txt").read_text()
    cs = _BUILTIN_CELL.get(name, 1.0)
    return parse_text_map(text, f"{name}.txt", cs).replace(name=name)


def builtin_maps() -> dict[str, GridMap]:
    """The built-in maps by name: ``paper20`` (20x20 blocks, after the paper's Fig. 4),
    ``rooms30`` (30x30 rooms with walls, doors and furniture, after its Fig. 6) and
    ``ward200`` (a 20 m x 20 m hospital ward at 0.1 m cells, 200x200: ``ward(200, 200,
    rng=np.random.default_rng(0))``, stored as text)."""
    return {n: _builtin(n) for n in BUILTIN_NAMES}


def get_map(name_or_path: str | os.PathLike | GridMap) -> GridMap:
    """A built-in map by name, a map file by path, or a GridMap as it is."""
    if isinstance(name_or_path, GridMap):
        return name_or_path
    s = str(name_or_path)
    if s in BUILTIN_NAMES:
        return _builtin(s)
    if os.path.exists(s):
        return load_map(s)
    raise ValueError(
        f"unknown map {s!r}: not a built-in ({', '.join(BUILTIN_NAMES)}) and no such file"
    )
