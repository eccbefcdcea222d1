"""Grid maps: occupancy, start/goal, file formats, built-in maps, generators, inflation.

Coordinates (docs/design.md "Coordinates and map files"): ``occupancy[row, col]`` is int8
with 1 = obstacle, 0 = free. Cell (row r, col c) covers x in [c, c+1], y in [r, r+1]; one
world unit is one cell and ``cell_size`` (metres per cell) converts to SI. Cell centres are
(c + 0.5, r + 0.5).
Text maps list row 0 (y in [0, 1]) on their first line; plots draw row 0 at the bottom.

Formats
-------
* Text (``.txt``): one row per line; ``0``/``.`` free, ``1``/``#``/``@`` obstacle,
  ``S`` start cell, ``T`` target cell. Cells may be separated by single spaces or commas;
  blank lines are ignored.
* MovingAI ``.map`` (``type``/``height``/``width``/``map`` header; ``.``, ``G``, ``S`` free,
  ``@``, ``O``, ``T``, ``W`` blocked) and ``.scen`` start/goal lists (Sturtevant 2012,
  "Benchmarks for Grid-Based Pathfinding"). The first map row is y = 0 here too.
* ROS ``map_server`` maps: a YAML file (``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, ``mode``) beside a PGM/PNG image; see
  :func:`load_ros_map`. Image row 0 (the top row) is row 0 here too.

Every format error is a :class:`MapFormatError` (a ``ValueError``) naming file, line, column.

Modules
-------
* :mod:`~disinfect_env.maps.grid`: :class:`GridMap`, :class:`MapFormatError`, ``Point``,
  :func:`merge_rectangles` and :func:`random_query`.
* :mod:`~disinfect_env.maps.text`: the text format, :func:`parse_text_map`.
* :mod:`~disinfect_env.maps.movingai`: :func:`parse_movingai_map` and :func:`load_scen`.
* :mod:`~disinfect_env.maps.ros`: :func:`load_ros_map` and :func:`save_ros_map`.
* :mod:`~disinfect_env.maps.builtin`: :func:`load_map` (any file), ``BUILTIN_NAMES``,
  :func:`builtin_maps` and :func:`get_map`.
* :mod:`~disinfect_env.maps.generators`: :func:`random_blocks`, :func:`rooms`, :func:`maze`,
  :func:`ward`, :func:`floor_plan` and ``GENERATORS``.

Every name above is importable from ``disinfect_env.maps`` itself.
"""

from __future__ import annotations

from disinfect_env.maps.builtin import BUILTIN_NAMES, builtin_maps, get_map, load_map
from disinfect_env.maps.generators import (
    GENERATORS,
    floor_plan,
    maze,
    random_blocks,
    rooms,
    ward,
)
from disinfect_env.maps.grid import GridMap, MapFormatError, Point, merge_rectangles, random_query
from disinfect_env.maps.movingai import SCEN_COLUMNS, Scenario, load_scen, parse_movingai_map
from disinfect_env.maps.ros import load_ros_map, save_ros_map
from disinfect_env.maps.text import parse_text_map

__all__ = [
    "BUILTIN_NAMES",
    "GENERATORS",
    "GridMap",
    "floor_plan",
    "MapFormatError",
    "Point",
    "SCEN_COLUMNS",
    "Scenario",
    "builtin_maps",
    "get_map",
    "load_map",
    "load_ros_map",
    "load_scen",
    "maze",
    "merge_rectangles",
    "parse_movingai_map",
    "parse_text_map",
    "random_blocks",
    "random_query",
    "rooms",
    "save_ros_map",
    "ward",
]
