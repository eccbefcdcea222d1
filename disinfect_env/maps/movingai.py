"""MovingAI benchmark files (Sturtevant 2012, "Benchmarks for Grid-Based Pathfinding"): the
``.map`` grid format (:func:`parse_movingai_map`) and ``.scen`` start/goal lists
(:func:`load_scen`). The first map row is y = 0, as everywhere in :mod:`disinfect_env.maps`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from disinfect_env.maps.grid import GridMap, MapFormatError, Point
from disinfect_env.maps.text import _read_text

_MOVINGAI_FREE = {".", "G", "S"}
_MOVINGAI_BLOCKED = {"@", "O", "T", "W"}


def parse_movingai_map(text: str, source: str = "<string>", cell_size: float = 1.0) -> GridMap:
    """Parse a MovingAI ``.map`` file (first map row is y = 0). Only ``type octile`` (square
    cells) is read; another type is a MapFormatError."""
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    lines = text.splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        parts = line.split()
        if len(parts) != 2 or parts[0].lower() not in ("type", "height", "width"):
            raise MapFormatError(source, i, 1, f"unexpected header line {line!r}")
        header[parts[0].lower()] = parts[1]
    else:
        raise MapFormatError(source, None, None, "no 'map' line: not a MovingAI .map file")
    kind = header.get("type")
    if kind is not None and kind.lower() != "octile":
        raise MapFormatError(source, None, None,
                             f"map type {kind!r} is not supported: only 'type octile' (a "
                             "square grid) is; a hexagonal or other grid reads differently")
    for key in ("height", "width"):
        if key not in header:
            raise MapFormatError(source, None, None, f"header has no '{key}'")
        if not header[key].isdigit() or int(header[key]) < 1:
            raise MapFormatError(source, None, None, f"bad {key} {header[key]!r}")
    h, w = int(header["height"]), int(header["width"])
    from disinfect_env.limits import MAX_MAP_CELLS

    if h * w > MAX_MAP_CELLS:
        raise MapFormatError(source, None, None, f"{h} x {w} cells, more than the cap of "
                             f"{MAX_MAP_CELLS} (disinfect_env.limits.MAX_MAP_CELLS)")
    rows = []
    for j in range(i, len(lines)):
        line = lines[j].rstrip("\r\n")
        if not line.strip():
            continue
        if len(line) != w:
            raise MapFormatError(source, j + 1, None, f"row has {len(line)} cells, width is {w}")
        vals = []
        for c, ch in enumerate(line):
            if ch in _MOVINGAI_FREE:
                vals.append(0)
            elif ch in _MOVINGAI_BLOCKED:
                vals.append(1)
            else:
                raise MapFormatError(source, j + 1, c + 1, f"unknown terrain {ch!r}")
        rows.append(vals)
    if len(rows) != h:
        raise MapFormatError(source, None, None, f"found {len(rows)} rows, header says {h}")
    name = Path(source).stem if source != "<string>" else ""
    return GridMap(np.array(rows, dtype=np.int8), None, None, cell_size, name)


#: the nine tab-separated columns of a MovingAI ``.scen`` line (version 1)
SCEN_COLUMNS = ("bucket", "map", "width", "height", "start x", "start y", "goal x", "goal y",
                "optimal length")


class Scenario(NamedTuple):
    """One ``.scen`` query: start and goal are cell centres in world coordinates (MovingAI's
    integer x = column, y = row, row 0 the map's first row, as here)."""

    bucket: int
    map_name: str
    width: int
    height: int
    start: Point
    goal: Point
    optimal_length: float


def _scen_fields(line: str) -> list[str]:
    """The nine columns of a line: tab-separated (the format); a line without a tab is split
    on whitespace only if that gives exactly nine fields (older space-separated files)."""
    if "\t" in line:
        return line.split("\t")
    parts = line.split()
    return parts if len(parts) == len(SCEN_COLUMNS) else [line]


def _scen_int(parts: list[str], col: int, low: int, high: int | None, src: str,
              line: int) -> int:
    """Column ``col`` (from 0) of a scenario line as an integer in [low, high)."""
    text = parts[col].strip()
    what = SCEN_COLUMNS[col]
    try:
        value = int(text)
    except ValueError:
        raise MapFormatError(src, line, col + 1,
                             f"{what} must be an integer, got {text!r}") from None
    if value < low or (high is not None and value >= high):
        bound = f">= {low}" if high is None else f"in [{low}, {high - 1}]"
        raise MapFormatError(src, line, col + 1, f"{what} {value} is not {bound}")
    return value


def load_scen(path: str | os.PathLike, grid: GridMap | None = None) -> list[Scenario]:
    """Read a MovingAI ``.scen`` file (version 1: nine tab-separated columns, see
    ``SCEN_COLUMNS``) into a list of :class:`Scenario`.

    A map name may hold spaces (the columns are split on tabs). Every fault is a
    :class:`MapFormatError` naming the file, the line and the column: a wrong number of
    columns, a bucket, width or height that is not a non-negative (width, height: positive)
    integer, a coordinate that is not an integer inside width x height, an optimal length
    that is not a finite number >= 0. With ``grid``, each line is also checked against it:
    the map column's file name (without folder or extension) must be ``grid.name`` when the
    grid has a name, width and height must be the grid's, and start and goal must be free
    cells.
    """
    path = Path(path)
    src = str(path)
    out: list[Scenario] = []
    lines = _read_text(path).splitlines()
    for n, raw in enumerate(lines, start=1):
        line = raw.rstrip("\r\n")
        if not line.strip() or (not out and line.strip().lower().startswith("version")):
            continue
        parts = _scen_fields(line)
        if len(parts) != len(SCEN_COLUMNS):
            raise MapFormatError(src, n, None, f"expected {len(SCEN_COLUMNS)} tab-separated "
                                 f"columns ({', '.join(SCEN_COLUMNS)}), found {len(parts)}")

        def integer(col: int, low: int, high: int | None = None, _p=parts, _n=n) -> int:
            return _scen_int(_p, col, low, high, src, _n)

        bucket = integer(0, 0)
        map_name = parts[1].strip()
        if not map_name:
            raise MapFormatError(src, n, 2, "map is empty")
        w, h = integer(2, 1), integer(3, 1)
        sx, sy, gx, gy = integer(4, 0, w), integer(5, 0, h), integer(6, 0, w), integer(7, 0, h)
        text = parts[8].strip()
        try:
            opt = float(text)
        except ValueError:
            opt = math.nan
        if not math.isfinite(opt) or opt < 0:
            raise MapFormatError(src, n, 9, f"optimal length must be a finite number >= 0, "
                                 f"got {text!r}")
        if grid is not None:
            stem = Path(map_name.replace("\\", "/")).stem
            if grid.name and stem != grid.name:
                raise MapFormatError(src, n, 2, f"map {map_name!r} is not this map "
                                     f"({grid.name!r})")
            if (w, h) != (grid.width, grid.height):
                raise MapFormatError(src, n, 3, f"width x height {w} x {h} is not the map's "
                                     f"{grid.width} x {grid.height}")
            for col, (x, y) in ((5, (sx, sy)), (7, (gx, gy))):
                if grid.occupancy[y, x]:
                    raise MapFormatError(src, n, col, f"{SCEN_COLUMNS[col - 1][:-2]} cell "
                                         f"({x}, {y}) is blocked on the map")
        out.append(Scenario(bucket, map_name, w, h, (sx + 0.5, sy + 0.5), (gx + 0.5, gy + 0.5),
                            opt))
    if not out:
        raise MapFormatError(src, None, None, "no scenarios in file")
    return out
