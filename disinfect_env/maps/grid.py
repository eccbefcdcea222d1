"""The core of the map package: :class:`GridMap` (occupancy, start/goal, cell size, origin,
inflation, connectivity, text export), :class:`MapFormatError`, the ``Point`` alias, the
obstacle-rectangle cover :func:`merge_rectangles` and :func:`random_query`, which draws a
reachable start/goal pair on a map. Coordinates as in :mod:`disinfect_env.maps`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import ndimage

from disinfect_env.checks import check_positive

Point = tuple[float, float]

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
