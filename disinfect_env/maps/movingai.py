"""MovingAI benchmark files (Sturtevant 2012, "Benchmarks for Grid-Based Pathfinding"): the
``.map`` grid format (:func:`parse_movingai_map`) and ``.scen`` start/goal lists
(:func:`load_scen`). The first map row is y = 0, as everywhere in :mod:`disinfect_env.maps`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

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


def load_scen(path: str | os.PathLike) -> list[tuple[Point, Point, float]]:
    """Read a MovingAI ``.scen`` file: a list of (start, goal, optimal_length) in world coords.

    MovingAI cells are integers (x = column, y = row); they become cell centres here.
    """
    path = Path(path)
    out = []
    lines = _read_text(path).splitlines()
    for n, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.lower().startswith("version"):
            continue
        parts = s.split()
        if len(parts) < 9:
            raise MapFormatError(str(path), n, None, f"expected 9 fields, found {len(parts)}")
        try:
            sx, sy, gx, gy = (int(v) for v in parts[4:8])
            opt = float(parts[8])
            if not math.isfinite(opt):
                raise ValueError
        except ValueError:
            raise MapFormatError(str(path), n, None, "start/goal must be integers") from None
        out.append(((sx + 0.5, sy + 0.5), (gx + 0.5, gy + 0.5), opt))
    if not out:
        raise MapFormatError(str(path), None, None, "no scenarios in file")
    return out
