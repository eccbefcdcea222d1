"""Grid maps: occupancy, start/goal, file formats, built-in maps, generators, inflation.

Coordinates (DESIGN.md): ``occupancy[row, col]`` is int8 with 1 = obstacle, 0 = free.
Cell (row r, col c) covers x in [c, c+1], y in [r, r+1]; one world unit is one cell and
``cell_size`` (metres per cell) converts to SI. Cell centres are (c + 0.5, r + 0.5).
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
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from numba import njit
from scipy import ndimage

from disinfect_env.checks import check_positive

Point = tuple[float, float]

_FREE = {"0", "."}
_BLOCKED = {"1", "#", "@"}
_MOVINGAI_FREE = {".", "G", "S"}
_MOVINGAI_BLOCKED = {"@", "O", "T", "W"}
_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


class MapFormatError(ValueError):
    """A map file that cannot be parsed; the message names file, line and column."""

    def __init__(self, source: str, line: int | None, column: int | None, message: str):
        where = str(source)
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column}"
        super().__init__(f"{where}: {message}")
        self.source = str(source)
        self.line = line
        self.column = column


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid with optional start and goal points (world coordinates).

    Build one with :meth:`from_array`, :func:`load_map` or :func:`builtin_maps`.
    The occupancy array is stored read-only; a GridMap is immutable and picklable.
    """

    occupancy: np.ndarray
    start: Point | None = None
    goal: Point | None = None
    cell_size: float = 1.0
    name: str = ""
    origin: tuple[float, float, float] | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = self.occupancy
        if not isinstance(occ, np.ndarray):
            try:
                occ = np.asarray(occ)
            except (TypeError, ValueError) as e:
                raise ValueError(
                    f"occupancy must be a rectangular 2-D array of 0/1 ({e})"
                ) from None
        if occ.dtype == object or not (
            np.issubdtype(occ.dtype, np.number) or occ.dtype == np.bool_
        ):
            raise ValueError(
                f"occupancy must be a rectangular 2-D array of 0/1 numbers, got dtype {occ.dtype}"
            )
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupancy must be a non-empty 2-D array, got shape {occ.shape}")
        if not np.isin(occ, (0, 1)).all():
            raise ValueError("occupancy must contain only 0 (free) and 1 (obstacle)")
        occ = np.ascontiguousarray(occ, dtype=np.int8).copy()
        occ.setflags(write=False)
        object.__setattr__(self, "occupancy", occ)
        cs = check_positive("cell_size", self.cell_size, wrong_type=TypeError)
        object.__setattr__(self, "cell_size", cs)
        if self.origin is not None:
            object.__setattr__(self, "origin", _as_origin(self.origin, "origin"))
        for label in ("start", "goal"):
            p = getattr(self, label)
            if p is not None:
                p = _as_point(p, label)
                object.__setattr__(self, label, p)
                self.check_point(p, label)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_array(
        cls,
        occupancy: np.ndarray | Sequence[Sequence[int]],
        start: Point | None = None,
        goal: Point | None = None,
        cell_size: float = 1.0,
        name: str = "",
        origin: tuple[float, float, float] | None = None,
    ) -> GridMap:
        """Wrap a 0/1 array (row 0 = y in [0, 1]); start/goal are world points (x, y)."""
        return cls(occupancy, start, goal, cell_size, name, origin)

    def replace(self, **changes) -> GridMap:
        """A copy with some fields changed (start, goal, name, cell_size, occupancy, origin)."""
        kw = dict(
            occupancy=self.occupancy,
            start=self.start,
            goal=self.goal,
            cell_size=self.cell_size,
            name=self.name,
            origin=self.origin,
        )
        kw.update(changes)
        return GridMap(**kw)

    # ----------------------------------------------------------------- basic properties
    @property
    def height(self) -> int:
        return int(self.occupancy.shape[0])

    @property
    def width(self) -> int:
        return int(self.occupancy.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return self.content_hash() == other.content_hash()

    def __hash__(self) -> int:
        return hash(self.content_hash())

    def __getstate__(self) -> dict:
        keys = ("occupancy", "start", "goal", "cell_size", "name", "origin")
        return {k: getattr(self, k) for k in keys}

    def __setstate__(self, state: dict) -> None:
        object.__setattr__(self, "origin", None)  # rows pickled before the field existed
        for k, v in state.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_cache", {})

    def content_hash(self) -> str:
        """SHA-256 of occupancy, start, goal and cell size (the name and origin do not count)."""
        h = self._cache.get("hash")
        if h is None:
            m = hashlib.sha256()
            m.update(np.asarray(self.shape, dtype=np.int64).tobytes())
            m.update(self.occupancy.tobytes())
            m.update(repr((self.start, self.goal, float(self.cell_size))).encode())
            h = m.hexdigest()
            self._cache["hash"] = h
        return h

    # ----------------------------------------------------------------- cells and points
    def cell_of(self, point: Point) -> tuple[int, int]:
        """(row, col) of the cell holding a point (half-open cells, closed at the far edge)."""
        x, y = point
        c = min(int(np.floor(x)), self.width - 1)
        r = min(int(np.floor(y)), self.height - 1)
        return r, c

    @staticmethod
    def cell_center(row: int, col: int) -> Point:
        return (col + 0.5, row + 0.5)

    def to_map_frame(self, points) -> np.ndarray:
        """World points (N, 2) (or one point) in the ROS map frame, metres.

        World (x, y) has y growing with the row index and row 0 = the image's top row; the ROS
        frame has y up and ``origin`` = (x, y, yaw) the pose of the image's lower-left corner:
        ``m = (ox, oy) + R(yaw) (x * cell_size, (height - y) * cell_size)``. Without an origin
        (not a ROS map) the origin is (0, 0, 0).
        """
        p = np.asarray(points, dtype=float)
        one = p.ndim == 1
        p = p.reshape(-1, 2)
        ox, oy, yaw = self.origin if self.origin is not None else (0.0, 0.0, 0.0)
        u = p[:, 0] * self.cell_size
        v = (self.height - p[:, 1]) * self.cell_size
        c, s = math.cos(yaw), math.sin(yaw)
        out = np.column_stack([ox + c * u - s * v, oy + s * u + c * v])
        return out[0] if one else out

    def from_map_frame(self, points) -> np.ndarray:
        """Inverse of :meth:`to_map_frame`: ROS map-frame points (metres) to world points."""
        p = np.asarray(points, dtype=float)
        one = p.ndim == 1
        p = p.reshape(-1, 2)
        ox, oy, yaw = self.origin if self.origin is not None else (0.0, 0.0, 0.0)
        dx, dy = p[:, 0] - ox, p[:, 1] - oy
        c, s = math.cos(yaw), math.sin(yaw)
        u = c * dx + s * dy
        v = -s * dx + c * dy
        out = np.column_stack([u / self.cell_size, self.height - v / self.cell_size])
        return out[0] if one else out

    def in_bounds(self, point: Point) -> bool:
        x, y = point
        return 0.0 <= x <= self.width and 0.0 <= y <= self.height

    def free_cells(self) -> np.ndarray:
        """(K, 2) int array of (row, col) of the free cells, row-major order."""
        return np.argwhere(self.occupancy == 0)

    def free_centers(self) -> np.ndarray:
        """(K, 2) float array of the free cells' centres (x, y), row-major order."""
        rc = self.free_cells()
        return np.column_stack([rc[:, 1] + 0.5, rc[:, 0] + 0.5]).astype(float)

    @property
    def boxes(self) -> np.ndarray:
        """Obstacles as few axis-aligned rectangles [xmin, ymin, xmax, ymax] plus the border.

        The obstacle cells are merged into maximal horizontal runs, then runs of equal span in
        consecutive rows are stacked; the union equals the union of the obstacle squares, so
        distances to these boxes are distances to the obstacle squares. Four unit-thick walls
        just outside the map close it.
        """
        b = self._cache.get("boxes")
        if b is None:
            rects = merge_rectangles(self.occupancy)
            w, h = float(self.width), float(self.height)
            border = np.array(
                [
                    [-1.0, -1.0, w + 1.0, 0.0],
                    [-1.0, h, w + 1.0, h + 1.0],
                    [-1.0, 0.0, 0.0, h],
                    [w, 0.0, w + 1.0, h],
                ]
            )
            b = np.vstack([rects, border]) if len(rects) else border
            b.setflags(write=False)
            self._cache["boxes"] = b
        return b

    @property
    def obstacle_rects(self) -> np.ndarray:
        """The merged obstacle rectangles alone (no border), (R, 4)."""
        return self.boxes[:-4]

    def check_point(self, point: Point, label: str = "point", clearance: float = 0.0) -> None:
        """Raise ValueError saying why a start/goal point is unusable, else return None."""
        x, y = _as_point(point, label)
        if not self.in_bounds((x, y)):
            raise ValueError(
                f"{label} ({x:g}, {y:g}) is off the map "
                f"(x must be in [0, {self.width}], y in [0, {self.height}])"
            )
        r, c = self.cell_of((x, y))
        from disinfect_env.geometry import points_distance

        d = float(points_distance(np.array([[x, y]]), self.boxes)[0])
        if self.occupancy[r, c] == 1 or d <= 0.0:
            raise ValueError(
                f"{label} ({x:g}, {y:g}) lies inside or on an obstacle (cell row {r}, col {c})"
            )
        if d <= clearance:
            raise ValueError(
                f"{label} ({x:g}, {y:g}) is {d:.3g} from an obstacle, not more than the "
                f"clearance {clearance:g}"
            )

    # ----------------------------------------------------------------- connectivity
    def components(self) -> np.ndarray:
        """Label array of 4-connected free regions (0 = obstacle).

        With clearance < 0.5 this is exactly the connectivity of the open free space under the
        geometry rule: two free cells that share only a corner cannot be crossed between
        (touching a corner is a collision) and every pair of edge-adjacent free centres is
        joined by a segment 0.5 away from all obstacles.
        """
        lab = self._cache.get("components")
        if lab is None:
            lab, _ = ndimage.label(self.occupancy == 0, structure=_FOUR)
            lab.setflags(write=False)
            self._cache["components"] = lab
        return lab

    def is_reachable(self, start: Point | None = None, goal: Point | None = None) -> bool:
        """True iff goal can be reached from start through free space (clearance < 0.5)."""
        start = self.start if start is None else start
        goal = self.goal if goal is None else goal
        if start is None or goal is None:
            raise ValueError("is_reachable needs a start and a goal")
        lab = self.components()
        a = lab[self.cell_of(start)]
        b = lab[self.cell_of(goal)]
        return bool(a != 0 and a == b)

    def validate_query(
        self, start: Point | None = None, goal: Point | None = None, clearance: float = 0.0
    ) -> tuple[Point, Point]:
        """Resolve start/goal (defaults from the map) and raise ValueError on a bad one."""
        start = self.start if start is None else start
        goal = self.goal if goal is None else goal
        if start is None:
            raise ValueError("no start given and the map has none")
        if goal is None:
            raise ValueError("no goal given and the map has none")
        start = _as_point(start, "start")
        goal = _as_point(goal, "goal")
        self.check_point(start, "start", clearance)
        self.check_point(goal, "goal", clearance)
        return start, goal

    def check_reachable(self, start: Point | None = None, goal: Point | None = None) -> None:
        """validate_query, then ValueError if the goal is unreachable from the start."""
        start, goal = self.validate_query(start, goal)
        if not self.is_reachable(start, goal):
            raise ValueError(
                f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start "
                f"({start[0]:g}, {start[1]:g})"
            )

    # ----------------------------------------------------------------- transforms
    def inflate(self, radius: float) -> GridMap:
        """Block every free cell whose centre lies within ``radius`` of an obstacle square.

        The map border counts as an obstacle. Start and goal are kept if still free, else
        dropped (set to None).
        """
        radius = check_positive("radius", radius, allow_zero=True, wrong_type=TypeError)
        if radius == 0:
            return self
        # the border is an obstacle, so no centre is farther than `deepest` from an obstacle:
        # a radius that reaches it blocks every cell; say so before allocating anything
        deepest = min((n - 1) // 2 for n in self.shape) + 0.5
        if radius >= deepest:
            raise ValueError(
                f"inflation radius {radius:g} blocks every cell of this {self.height}x"
                f"{self.width} map (no cell centre is more than {deepest:g} from the border)"
            )
        k = int(np.ceil(radius + 0.5))
        off = np.arange(-k, k + 1)
        dr, dc = np.meshgrid(off, off, indexing="ij")
        # distance from a cell centre to the square offset by (dr, dc) cells
        gap = np.hypot(np.maximum(np.abs(dr) - 0.5, 0), np.maximum(np.abs(dc) - 0.5, 0))
        footprint = gap <= radius
        padded = np.pad(self.occupancy == 1, k, constant_values=True)
        grown = ndimage.binary_dilation(padded, structure=footprint)[k:-k, k:-k]
        occ = grown.astype(np.int8)
        def keep(p: Point | None) -> Point | None:
            return p if p is not None and occ[self.cell_of(p)] == 0 else None

        start, goal = keep(self.start), keep(self.goal)
        return GridMap(occ, start, goal, self.cell_size, self.name + f"+inflate{radius:g}",
                       self.origin)

    # ----------------------------------------------------------------- output
    def to_text(self) -> str:
        """The map in the text format (row 0 first)."""
        chars = np.where(self.occupancy == 1, "#", ".").astype("<U1")
        for p, ch in ((self.start, "S"), (self.goal, "T")):
            if p is not None:
                chars[self.cell_of(p)] = ch
        return "\n".join("".join(row) for row in chars) + "\n"


def _as_point(p: object, label: str) -> Point:
    try:
        arr = np.asarray(p, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a pair of numbers (x, y), got {p!r}") from None
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise ValueError(f"{label} must be a pair of finite numbers (x, y), got {p!r}")
    return (float(arr[0]), float(arr[1]))


def _as_origin(value: object, label: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 3:
        raise ValueError(f"{label} must be a list [x, y, yaw] of 3 numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) or (
            not math.isfinite(v)
        ):
            raise ValueError(f"{label} must be a list [x, y, yaw] of 3 finite numbers, "
                             f"got {value!r}")
        out.append(float(v))
    return (out[0], out[1], out[2])


def merge_rectangles(occupancy: np.ndarray) -> np.ndarray:
    """Cover the obstacle cells with few disjoint rectangles, (R, 4) [xmin, ymin, xmax, ymax].

    Greedy: horizontal runs per row, extended upwards while the next row has the same run.
    """
    occ = np.ascontiguousarray(np.asarray(occupancy) == 1)
    out = np.empty((int(occ.sum()), 4), dtype=np.float64)
    n = _merge_rectangles_nb(occ, out)
    return out[:n].copy()


@njit(cache=True)
def _merge_rectangles_nb(occ, out):  # pragma: no cover - jitted
    h, w = occ.shape
    used = np.zeros((h, w), dtype=np.bool_)
    n = 0
    for r in range(h):
        c = 0
        while c < w:
            if not (occ[r, c] and not used[r, c]):
                c += 1
                continue
            c1 = c
            while c1 < w and occ[r, c1] and not used[r, c1]:
                c1 += 1
            r1 = r + 1
            while r1 < h:
                ok = True
                for cc in range(c, c1):
                    if not occ[r1, cc] or used[r1, cc]:
                        ok = False
                        break
                if not ok:
                    break
                r1 += 1
            for rr in range(r, r1):
                for cc in range(c, c1):
                    used[rr, cc] = True
            out[n, 0] = c
            out[n, 1] = r
            out[n, 2] = c1
            out[n, 3] = r1
            n += 1
            c = c1
    return n


# --------------------------------------------------------------------------- parsing
def parse_text_map(text: str, source: str = "<string>", cell_size: float = 1.0) -> GridMap:
    """Parse the text format (see module docstring)."""
    if not isinstance(text, str):
        raise TypeError(
            f"text must be a str, got {type(text).__name__}"
            + (" (decode it first, e.g. data.decode('utf-8'))" if isinstance(text, bytes) else "")
        )
    rows: list[list[int]] = []
    starts: list[tuple[int, int, int, int]] = []  # (row, col, line, column)
    goals: list[tuple[int, int, int, int]] = []
    width = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip("\r\n")
        if not line.strip():
            continue
        cells: list[tuple[str, int]] = []  # (char, 1-based column)
        sep = "," if "," in line else (" " if " " in line.strip() else None)
        if sep is None:
            stripped = line.rstrip()
            lead = len(stripped) - len(stripped.lstrip())
            if lead:
                raise MapFormatError(source, lineno, 1, "leading white space in a row")
            cells = [(ch, i + 1) for i, ch in enumerate(stripped)]
        else:
            col = 1
            tokens = line.rstrip().split(sep)
            for tok in tokens:
                t = tok.strip() if sep == "," else tok
                if len(t) != 1:
                    what = "an empty cell" if not t else f"{t!r} (one character per cell)"
                    raise MapFormatError(source, lineno, col, f"expected one cell, found {what}")
                cells.append((t, col + (len(tok) - len(tok.lstrip()) if sep == "," else 0)))
                col += len(tok) + 1
        r = len(rows)
        values = []
        for c, (ch, column) in enumerate(cells):
            if ch in _FREE:
                values.append(0)
            elif ch in _BLOCKED:
                values.append(1)
            elif ch == "S":
                values.append(0)
                starts.append((r, c, lineno, column))
            elif ch == "T":
                values.append(0)
                goals.append((r, c, lineno, column))
            else:
                raise MapFormatError(
                    source, lineno, column, f"unknown cell character {ch!r} (use 0 . 1 # @ S T)"
                )
        if width is None:
            width = len(values)
        elif len(values) != width:
            raise MapFormatError(
                source, lineno, None, f"row has {len(values)} cells, the first row has {width}"
            )
        rows.append(values)
    if not rows:
        raise MapFormatError(source, None, None, "the map is empty")
    for label, found in (("S (start)", starts), ("T (target)", goals)):
        if len(found) > 1:
            _, _, ln, col = found[1]
            raise MapFormatError(source, ln, col, f"more than one {label} cell")
    start = GridMap.cell_center(*starts[0][:2]) if starts else None
    goal = GridMap.cell_center(*goals[0][:2]) if goals else None
    name = Path(source).stem if source != "<string>" else ""
    return GridMap(np.array(rows, dtype=np.int8), start, goal, cell_size, name)


def parse_movingai_map(text: str, source: str = "<string>", cell_size: float = 1.0) -> GridMap:
    """Parse a MovingAI ``.map`` file (first map row is y = 0)."""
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
    for key in ("height", "width"):
        if key not in header:
            raise MapFormatError(source, None, None, f"header has no '{key}'")
        if not header[key].isdigit() or int(header[key]) < 1:
            raise MapFormatError(source, None, None, f"bad {key} {header[key]!r}")
    h, w = int(header["height"]), int(header["width"])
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


def _read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise MapFormatError(
            str(path), None, None, f"not UTF-8 text (byte {e.start}: {e.reason})"
        ) from None


def load_map(
    path: str | os.PathLike,
    cell_size: float | None = None,
    *,
    unknown: str = "obstacle",
    downsample: int = 1,
) -> GridMap:
    """Load a ``.txt``, MovingAI ``.map`` or ROS ``.yaml``/``.yml`` map file.

    ``cell_size`` (metres per cell, default 1.0) applies to text and MovingAI maps; a ROS
    map takes it from its ``resolution`` (times ``downsample``). ``unknown`` and
    ``downsample`` are the options of :func:`load_ros_map` (ROS maps only).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"map file not found: {p}")
    if p.suffix.lower() in (".yaml", ".yml"):
        if cell_size is not None:
            raise ValueError("cell_size: a ROS map takes its cell size from 'resolution'")
        return load_ros_map(p, unknown=unknown, downsample=downsample)
    if unknown != "obstacle" or downsample != 1:
        raise ValueError("unknown and downsample apply to ROS (.yaml) maps only")
    cs = 1.0 if cell_size is None else check_positive("cell_size", cell_size, wrong_type=TypeError)
    text = _read_text(p)
    if p.suffix.lower() == ".map":
        return parse_movingai_map(text, str(p), cs)
    return parse_text_map(text, str(p), cs)


# --------------------------------------------------------------------------- ROS maps
_ROS_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_ROS_MODES = ("trinary", "scale", "raw")


def load_ros_map(
    path: str | os.PathLike, *, unknown: str = "obstacle", downsample: int = 1
) -> GridMap:
    """Load a ROS ``map_server`` map: a YAML file and the PGM/PNG image it names.

    Keys (after the ROS map_server documentation): ``image`` (path, relative to the YAML
    file), ``resolution`` (m per pixel, > 0), ``origin`` ([x, y, yaw]: pose of the image's
    lower-left pixel corner in the map frame) are required; ``negate`` (0/1, default 0),
    ``occupied_thresh`` (default 0.65), ``free_thresh`` (default 0.196, below
    occupied_thresh) and ``mode`` (``trinary`` default, ``scale`` or ``raw``) are optional;
    other keys are ignored. A colour image is averaged to grey.

    Cell classes, with v the pixel value in 0..255:

    * trinary and scale: p = (255 - v) / 255 (p = v / 255 if ``negate``); p > occupied_thresh
      is an obstacle, p < free_thresh free, anything else unknown; a transparent pixel
      (alpha 0) is unknown. (``scale`` differs from ``trinary`` in ROS only by the
      probabilities it gives the unknown band; a binary grid keeps the band unknown.)
    * raw: v is the occupancy in percent; v = 255 unknown, v >= 100 occupied_thresh obstacle,
      v <= 100 free_thresh free, else unknown.

    ``unknown`` = ``"obstacle"`` (default: a robot does not drive into unmapped space) or
    ``"free"``. ``downsample`` = f >= 1 merges f x f pixels into one cell, blocked if any of
    them is (a partial block at the right/bottom edge is padded with obstacles); the cell
    size becomes f * resolution. The YAML ``origin`` is kept (adjusted for padding) so
    :meth:`GridMap.to_map_frame` reports poses in the map frame. Image row 0 (top) is
    occupancy row 0 (DESIGN.md). Every problem is a :class:`MapFormatError` naming the file
    and the key.
    """
    if unknown not in ("obstacle", "free"):
        raise ValueError(f"unknown must be 'obstacle' or 'free', got {unknown!r}")
    if isinstance(downsample, bool) or not isinstance(downsample, int | np.integer) or (
        downsample < 1
    ):
        raise ValueError(f"downsample must be an integer >= 1, got {downsample!r}")
    p = Path(path)
    meta = _read_ros_yaml(p)
    src = str(p)

    def bad(key: str, msg: str) -> MapFormatError:
        return MapFormatError(src, None, None, f"key '{key}': {msg}")

    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError(src, None, None, f"missing required key '{key}'")
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise bad("image", f"must be a file name, got {image!r}")

    def num(key: str, default: float | None = None) -> float:
        v = meta.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise bad(key, f"must be a finite number, got {v!r}")
        return float(v)

    res = num("resolution")
    if res <= 0:
        raise bad("resolution", f"must be > 0, got {res:g}")
    try:
        origin = _as_origin(meta["origin"], "origin")
    except ValueError as e:
        raise bad("origin", str(e).removeprefix("origin ")) from None
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise bad("negate", f"must be 0 or 1, got {negate!r}")
    occ_t = num("occupied_thresh", 0.65)
    free_t = num("free_thresh", 0.196)
    for key, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not 0.0 <= v <= 1.0:
            raise bad(key, f"must be in [0, 1], got {v:g}")
    if not free_t < occ_t:
        raise bad("free_thresh", f"must be below occupied_thresh ({free_t:g} >= {occ_t:g})")
    mode = meta.get("mode", "trinary")
    if mode not in _ROS_MODES:
        raise bad("mode", f"must be one of {', '.join(_ROS_MODES)}, got {mode!r}")

    img_path = Path(image) if Path(image).is_absolute() else p.parent / image
    value, alpha = _read_image(img_path, src)
    if mode == "raw":
        unk = value == 255
        blocked = ~unk & (value >= 100.0 * occ_t)
        free = ~unk & (value <= 100.0 * free_t)
    else:
        prob = value / 255.0 if negate else (255.0 - value) / 255.0
        blocked = prob > occ_t
        free = prob < free_t
        if alpha is not None:
            transparent = alpha == 0
            blocked &= ~transparent
            free &= ~transparent
    unknown_cells = ~(blocked | free)
    occ = blocked | (unknown_cells if unknown == "obstacle" else False)
    h_src = occ.shape[0]
    f = int(downsample)
    if f > 1:
        hc, wc = -(-occ.shape[0] // f), -(-occ.shape[1] // f)
        padded = np.ones((hc * f, wc * f), dtype=bool)
        padded[: occ.shape[0], : occ.shape[1]] = occ
        occ = padded.reshape(hc, f, wc, f).any(axis=(1, 3))
        # the padded rows lie below the image's bottom row: move the origin down to them
        drop = (hc * f - h_src) * res
        ox, oy, yaw = origin
        origin = (ox + math.sin(yaw) * drop, oy - math.cos(yaw) * drop, yaw)
    return GridMap(occ.astype(np.int8), None, None, res * f, p.stem, origin)


def _read_ros_yaml(p: Path) -> dict:
    text = _read_text(p)
    try:
        import yaml
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise ImportError("ROS maps need PyYAML (pip install pyyaml)") from e
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = None if mark is None else mark.line + 1
        col = None if mark is None else mark.column + 1
        problem = getattr(e, "problem", None) or "invalid YAML"
        raise MapFormatError(str(p), line, col, f"not valid YAML: {problem}") from None
    if not isinstance(meta, dict):
        raise MapFormatError(str(p), None, None,
                             f"a ROS map YAML must be a mapping of keys, got {type(meta).__name__}")
    return meta


def _read_image(img_path: Path, src: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(grey value float64 in 0..255, alpha or None) of a PGM/PNG image."""
    from PIL import Image, UnidentifiedImageError

    if not img_path.is_file():
        raise MapFormatError(src, None, None, f"key 'image': no such file {str(img_path)!r}")
    try:
        with Image.open(img_path) as im:
            im.load()
            mode = im.mode
            if mode in ("1", "L", "P", "RGB", "LA", "RGBA", "PA"):
                if mode in ("1", "P"):
                    im = im.convert("RGBA" if "transparency" in im.info else "L")
                    mode = im.mode
                a = np.asarray(im)
                alpha = None
                if mode in ("LA", "RGBA", "PA"):
                    alpha = a[..., -1]
                    a = a[..., :-1]
                if a.ndim == 3:
                    a = a.astype(np.float64).mean(axis=2)
                return np.asarray(a, dtype=np.float64), alpha
            raise MapFormatError(
                src, None, None, f"key 'image': unsupported image mode {mode!r} of {img_path}"
                " (8-bit grey or colour PGM/PNG expected)"
            )
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as e:
        if isinstance(e, MapFormatError):
            raise
        raise MapFormatError(
            src, None, None, f"key 'image': cannot read {str(img_path)!r} as an image ({e})"
        ) from None


def save_ros_map(grid: GridMap, yaml_path: str | os.PathLike, image: str | None = None) -> Path:
    """Write ``grid`` as a ROS map (trinary PGM: 0 obstacle, 254 free) and its YAML file.

    Returns the YAML path. The resolution is ``grid.cell_size`` and the origin
    ``grid.origin`` (0, 0, 0 if None); :func:`load_ros_map` reads it back unchanged.
    """
    from PIL import Image

    yp = Path(yaml_path)
    image = image or yp.with_suffix(".pgm").name
    pix = np.where(grid.occupancy == 1, 0, 254).astype(np.uint8)
    Image.fromarray(pix).save(yp.parent / image)
    ox, oy, yaw = grid.origin if grid.origin is not None else (0.0, 0.0, 0.0)
    yp.write_text(
        f"image: {image}\nresolution: {grid.cell_size!r}\norigin: [{ox!r}, {oy!r}, {yaw!r}]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
    )
    return yp


# --------------------------------------------------------------------------- built-ins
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


# --------------------------------------------------------------------------- generators
def _with_endpoints(occ: np.ndarray, rng: np.random.Generator, name: str,
                    start: Point | None, goal: Point | None, cell_size: float) -> GridMap:
    """Attach start/goal (given, or drawn as a far-apart reachable pair) to an occupancy."""
    grid = GridMap(occ, None, None, cell_size, name)
    if start is not None and goal is not None:
        occ = occ.copy()
        for p in (start, goal):
            occ[grid.cell_of(p)] = 0
        grid = GridMap(occ, None, None, cell_size, name)
        return grid.replace(start=start, goal=goal)
    s, g = random_query(grid, rng)
    return grid.replace(start=s, goal=g)


def random_query(
    grid: GridMap, rng: np.random.Generator, min_distance: float | None = None
) -> tuple[Point, Point]:
    """Draw a reachable (start, goal) pair of free cell centres from ``rng``.

    Both lie in the largest free region; the goal is at least ``min_distance`` (default: a
    third of the map diagonal, relaxed if impossible) from the start.
    """
    lab = grid.components()
    if lab.max() == 0:
        raise ValueError("the map has no free cell")
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    big = int(np.argmax(sizes))
    cells = np.argwhere(lab == big)
    if len(cells) < 2:
        raise ValueError("the map has no two connected free cells")
    if min_distance is None:
        min_distance = np.hypot(grid.width, grid.height) / 3
    a = cells[rng.integers(len(cells))]
    d = np.hypot(*(cells - a).T)
    far = cells[d >= min_distance]
    pool = far if len(far) else cells[d == d.max()]
    b = pool[rng.integers(len(pool))]
    return GridMap.cell_center(*a), GridMap.cell_center(*b)


def random_blocks(
    height: int = 20,
    width: int = 20,
    density: float = 0.25,
    rng: np.random.Generator | None = None,
    max_block: int = 4,
    start: Point | None = None,
    goal: Point | None = None,
    cell_size: float = 1.0,
) -> GridMap:
    """Random rectangular blocks (1..max_block cells a side) until ``density`` is reached.

    With ``start``/``goal`` given those cells are kept free (the query may be unreachable);
    otherwise a reachable pair is drawn. Deterministic for a given ``rng`` state.
    """
    if not 0.0 <= density < 1.0:
        raise ValueError(f"density must be in [0, 1), got {density}")
    if height < 2 or width < 2:
        raise ValueError("a map needs at least 2 x 2 cells")
    rng = np.random.default_rng(0) if rng is None else rng
    occ = np.zeros((height, width), dtype=np.int8)
    target = density * height * width
    while occ.sum() < target:
        bh = rng.integers(1, min(max_block, height) + 1)
        bw = rng.integers(1, min(max_block, width) + 1)
        r = rng.integers(0, height - bh + 1)
        c = rng.integers(0, width - bw + 1)
        occ[r:r + bh, c:c + bw] = 1
    return _with_endpoints(occ, rng, f"blocks{height}x{width}", start, goal, cell_size)


def rooms(
    height: int = 30,
    width: int = 30,
    rng: np.random.Generator | None = None,
    room: int = 10,
    door: int = 2,
    furniture: float = 0.08,
    cell_size: float = 1.0,
) -> GridMap:
    """Rooms of about ``room`` cells joined by doors ``door`` cells wide, with furniture."""
    rng = np.random.default_rng(0) if rng is None else rng
    if room < door + 3:
        raise ValueError("room must be at least door + 3 cells")
    occ = np.zeros((height, width), dtype=np.int8)
    walls_r = list(range(room, height - 2, room))
    walls_c = list(range(room, width - 2, room))
    for r in walls_r:
        occ[r, :] = 1
    for c in walls_c:
        occ[:, c] = 1
    # one door in each wall segment between crossings
    rb = [-1, *walls_r, height]
    cb = [-1, *walls_c, width]
    for r in walls_r:
        for c0, c1 in zip(cb[:-1], cb[1:], strict=True):
            if c1 - c0 - 1 >= door:
                d = rng.integers(c0 + 1, c1 - door + 1)
                occ[r, d:d + door] = 0
    for c in walls_c:
        for r0, r1 in zip(rb[:-1], rb[1:], strict=True):
            if r1 - r0 - 1 >= door:
                d = rng.integers(r0 + 1, r1 - door + 1)
                occ[d:d + door, c] = 0
    # furniture: small blocks not touching walls or doors
    target = furniture * height * width + occ.sum()
    tries = 0
    while occ.sum() < target and tries < 1000:
        tries += 1
        bh, bw = rng.integers(1, 4, size=2)
        r = rng.integers(1, height - bh)
        c = rng.integers(1, width - bw)
        if occ[max(r - 1, 0):r + bh + 1, max(c - 1, 0):c + bw + 1].any():
            continue
        occ[r:r + bh, c:c + bw] = 1
    return _with_endpoints(occ, rng, f"rooms{height}x{width}", None, None, cell_size)


def maze(
    height: int = 21,
    width: int = 21,
    rng: np.random.Generator | None = None,
    cell_size: float = 1.0,
) -> GridMap:
    """A perfect maze (randomised depth-first carving on the odd cells)."""
    rng = np.random.default_rng(0) if rng is None else rng
    if height < 3 or width < 3:
        raise ValueError("a maze needs at least 3 x 3 cells")
    occ = np.ones((height, width), dtype=np.int8)
    nr, nc = (height - 1) // 2, (width - 1) // 2
    seen = np.zeros((nr, nc), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    occ[1, 1] = 0
    while stack:
        r, c = stack[-1]
        nbrs = [
            (r + dr, c + dc)
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= r + dr < nr and 0 <= c + dc < nc and not seen[r + dr, c + dc]
        ]
        if not nbrs:
            stack.pop()
            continue
        r2, c2 = nbrs[rng.integers(len(nbrs))]
        seen[r2, c2] = True
        occ[2 * r2 + 1, 2 * c2 + 1] = 0
        occ[r + r2 + 1, c + c2 + 1] = 0
        stack.append((r2, c2))
    start = GridMap.cell_center(1, 1)
    goal = GridMap.cell_center(2 * (nr - 1) + 1, 2 * (nc - 1) + 1)
    return GridMap(occ, start, goal, cell_size, f"maze{height}x{width}")


def ward(
    height: int = 200,
    width: int = 200,
    rng: np.random.Generator | None = None,
    cell_size: float = 0.1,
) -> GridMap:
    """A hospital ward: an east-west corridor with patient rooms on either side.

    Sizes are in metres, turned into cells with ``cell_size`` (0.1 m by default, so the
    default 200 x 200 cells is a 20 m x 20 m ward): walls 0.2 m thick (the outer wall too),
    a corridor about 2 m wide, rooms 3.6-4.8 m wide (the last one takes the remainder), each
    with a 1 m door on the corridor, one bed (0.9 m x 2.0 m, head to the outer wall) per
    full 2.4 m of width, a bedside cabinet (0.5 m) beside each bed head and a chair
    (0.5 m) placed at random in the room, away from the door. Trolleys (0.6 m x 1.0 m)
    stand along the corridor walls between doors. The start is at the corridor's west end,
    the goal in the middle of the free floor of the easternmost room on the far side.
    Deterministic for a given ``rng`` state.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    cs = check_positive("cell_size", cell_size, wrong_type=TypeError)

    def m(x: float) -> int:
        return max(1, int(round(x / cs)))

    wall, corr, door = m(0.2), m(2.0), m(1.0)
    depth_min = m(2.6)
    if height < 2 * wall + corr + 2 * (wall + depth_min) or width < 2 * wall + m(3.6):
        raise ValueError(
            f"a ward needs at least {2 * wall + corr + 2 * (wall + depth_min)} x "
            f"{2 * wall + m(3.6)} cells at cell_size {cs:g}, got {height} x {width}"
        )
    occ = np.zeros((height, width), dtype=np.int8)
    occ[:wall, :] = 1
    occ[-wall:, :] = 1
    occ[:, :wall] = 1
    occ[:, -wall:] = 1
    c0 = (height - corr) // 2  # first corridor row
    c1 = c0 + corr  # first row past the corridor
    occ[c0 - wall:c0, :] = 1
    occ[c1:c1 + wall, :] = 1
    # (first row, last row + 1, row of the room's side of its corridor wall, outer side)
    sides = [(wall, c0 - wall, "low"), (c1 + wall, height - wall, "high")]
    rooms_out = []
    for r_lo, r_hi, side in sides:
        x = wall
        while x < width - wall:
            w_room = m(float(rng.uniform(3.6, 4.8)))
            if width - wall - (x + w_room) < m(3.6):
                w_room = width - wall - x
            x1 = x + w_room
            if x1 < width - wall:
                occ[r_lo:r_hi, x1:x1 + wall] = 1
            rooms_out.append((r_lo, r_hi, x, x1, side))
            x = x1 + wall
    for r_lo, r_hi, x0, x1, side in rooms_out:
        span = x1 - x0
        d0 = int(rng.integers(x0 + m(0.3), max(x0 + m(0.3), x1 - door - m(0.3)) + 1))
        wall_rows = slice(r_hi, r_hi + wall) if side == "low" else slice(r_lo - wall, r_lo)
        occ[wall_rows, d0:d0 + door] = 0
        # beds: head against the outer wall, 0.9 m wide, 1.5 m apart centre to centre or more
        n_beds = max(1, int(span * cs // 2.4))
        bw, bl = m(0.9), m(2.0)
        pitch = span // n_beds
        for b in range(n_beds):
            bx = x0 + b * pitch + (pitch - bw) // 2
            if side == "low":
                rows = slice(r_lo, r_lo + bl)
                cab = slice(r_lo, r_lo + m(0.5))
            else:
                rows = slice(r_hi - bl, r_hi)
                cab = slice(r_hi - m(0.5), r_hi)
            occ[rows, bx:bx + bw] = 1
            cx = bx + bw + m(0.1)
            if cx + m(0.5) < x1 - m(0.6):
                occ[cab, cx:cx + m(0.5)] = 1
        # a chair somewhere free, 0.6 m from everything and not near the door
        ch = m(0.5)
        for _ in range(30):
            rr = int(rng.integers(r_lo + m(0.6), max(r_lo + m(0.6), r_hi - ch - m(0.6)) + 1))
            cc = int(rng.integers(x0 + m(0.6), max(x0 + m(0.6), x1 - ch - m(0.6)) + 1))
            pad = m(0.6)
            near_door = abs(cc - d0) < door + pad and (
                (side == "low" and rr + ch > r_hi - m(1.5))
                or (side == "high" and rr < r_lo + m(1.5))
            )
            if near_door or occ[rr - pad:rr + ch + pad, cc - pad:cc + ch + pad].any():
                continue
            occ[rr:rr + ch, cc:cc + ch] = 1
            break
    # trolleys along the corridor walls, not in front of a door
    tw, tl = m(0.6), m(1.0)
    door_free = np.zeros(width, dtype=bool)  # columns in front of some door (either side)
    for r_lo, r_hi, x0, x1, side in rooms_out:
        row = r_hi if side == "low" else r_lo - 1
        cols = np.flatnonzero(occ[row, x0:x1] == 0) + x0
        if len(cols):
            door_free[max(cols.min() - m(0.5), 0):cols.max() + m(0.5) + 1] = True
    n_trolleys = int(rng.integers(1, max(2, width * cs // 6) + 1))
    for _ in range(n_trolleys):
        for _ in range(20):
            cc = int(rng.integers(wall + m(1.5), width - wall - tl - m(0.5)))
            if door_free[cc:cc + tl].any():
                continue
            rows = slice(c0, c0 + tw) if rng.random() < 0.5 else slice(c1 - tw, c1)
            # keep the corridor passable: nothing else in it within 1.5 m along it
            if occ[c0:c1, cc - m(1.5):cc + tl + m(1.5)].any():
                continue
            occ[rows, cc:cc + tl] = 1
            break
    grid = GridMap(occ, None, None, cs, f"ward{height}x{width}")
    start = GridMap.cell_center((c0 + c1) // 2, wall + m(0.5))
    far = [r for r in rooms_out if r[4] == "high"][-1]
    r_lo, r_hi, x0, x1, _ = far
    free = np.argwhere(occ[r_lo:r_hi, x0:x1] == 0) + (r_lo, x0)
    centre = np.array([(r_lo + r_hi) / 2, (x0 + x1) / 2])
    goal_rc = free[np.argmin(np.hypot(*(free - centre).T))]
    goal = GridMap.cell_center(int(goal_rc[0]), int(goal_rc[1]))
    if occ[grid.cell_of(start)] == 1 or not grid.is_reachable(start, goal):
        start, goal = random_query(grid, rng)  # pragma: no cover - layouts always connect
    return grid.replace(start=start, goal=goal)


GENERATORS = {"blocks": random_blocks, "rooms": rooms, "maze": maze, "ward": ward}
