"""2-D lidar: batched ray casting against the map's axis-aligned boxes (slab method).

Each ray i starts at the robot centre p with direction (cos a_i, sin a_i), where

    a_i = heading - pi + 2 pi i / N                      if fov = 360 deg (ray N/2 looks ahead),
    a_i = heading - fov/2 + fov i / (N - 1)              otherwise (a single ray looks ahead),

and returns the distance to the first obstacle box along it, capped at ``max_range``. The hit
distance against box [x0, x1] x [y0, y1] is the slab entry parameter (Kay & Kajiya 1986;
Williams et al. 2005, "An efficient and robust ray-box intersection algorithm"):

    t_x = sort((x0 - px) / dx, (x1 - px) / dx),   t_y likewise (a ray parallel to a slab
                                                   hits only from inside it),
    t_in = max(t_x[0], t_y[0]),   t_out = min(t_x[1], t_y[1]),
    hit iff t_in <= t_out and t_out >= 0, at distance max(t_in, 0)

(closed boxes: a ray grazing a corner or running along a face hits it). On maps with many
boxes a scan tests only the boxes within range of the bucket of a grid
(:class:`~disinfect_env.geometry.BoxIndex`) that holds the robot, kept as a plain list per
bucket (:meth:`Lidar.boxes_near`), or walks the grid's buckets along each ray where that
list would be long; the same per-box arithmetic either way, hence the same readings. The boxes are
``GridMap.boxes``: merged obstacle rectangles plus the border walls, the same shapes the pymunk
world holds, so pymunk's ``Space.segment_query_first`` is the ground truth
(:func:`pymunk_ranges`, used by the tests and the benchmark).

Optional noise: ``range + N(0, noise_std)``, drawn from a passed ``numpy.random.Generator``,
then clipped to [0, max_range].

Encoding of :meth:`Lidar.scan`: float32, ``range / max_range`` in [0, 1]; 1.0 means no
obstacle within ``max_range``; ray order as above. Distances are measured from the robot
centre (subtract ``radius / max_range`` for the gap to the robot's rim).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, types
from numba.extending import overload

from disinfect_env.checks import check_int, check_positive, check_real
from disinfect_env.geometry import BoxIndex

__all__ = ["LidarConfig", "Lidar", "cast_rays", "pymunk_ranges", "ray_offsets", "scan_kernel"]

#: maps with more boxes than this get the bucket index (below it a plain scan is as fast)
INDEX_MIN_BOXES = 64
#: on indexed maps, a bucket whose boxes within range number at most this many scans them
#: as a plain list (3x faster than walking the index on a floor plan); more use the index
NEAR_MAX_BOXES = 64


@dataclass(frozen=True)
class LidarConfig:
    """Lidar parameters (SI units; world units are cells of ``cell_size`` metres).

    Attributes:
        n_rays: number of rays N (>= 1).
        fov_deg: field of view, degrees, in (0, 360].
        max_range_m: maximum range, m (> 0).
        noise_std_m: standard deviation of additive Gaussian range noise, m (>= 0; 0 = none).
    """

    n_rays: int = 32
    fov_deg: float = 360.0
    max_range_m: float = 5.0
    noise_std_m: float = 0.0

    def __post_init__(self) -> None:
        check_int("LidarConfig.n_rays", self.n_rays, 1)
        check_real("LidarConfig.fov_deg", self.fov_deg, 0.0, 360.0, lo_open=True)
        check_positive("LidarConfig.max_range_m", self.max_range_m)
        check_positive("LidarConfig.noise_std_m", self.noise_std_m, allow_zero=True)


def ray_offsets(n_rays: int, fov_deg: float) -> np.ndarray:
    """Ray angles relative to the heading, rad (see the module docstring)."""
    if fov_deg >= 360.0:
        return -math.pi + 2.0 * math.pi * np.arange(n_rays) / n_rays
    fov = math.radians(fov_deg)
    if n_rays == 1:
        return np.zeros(1)
    return -fov / 2.0 + fov * np.arange(n_rays) / (n_rays - 1)


@njit(cache=True, fastmath=False)
def _first_hit(px, py, dx, dy, boxes, max_range):  # pragma: no cover - jitted
    """Distance along the unit ray (dx, dy) from (px, py) to the first closed box, capped."""
    best = max_range
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    for b in range(boxes.shape[0]):
        t = _box_hit(px, py, dx, dy, ix, iy, boxes, b)
        if t < best:
            best = t
    return best


@njit(cache=True, fastmath=False)
def _slab(lo, hi, p, d, inv):  # pragma: no cover - jitted
    """Ray parameters (t_enter, t_exit) of the slab lo <= p + t d <= hi along one axis
    (inv = 1 / d); a ray parallel to the axis is inside for all t or never (inf, -inf)."""
    if d != 0.0:
        t1 = (lo - p) * inv
        t2 = (hi - p) * inv
        if t1 > t2:
            return t2, t1
        return t1, t2
    if lo <= p and p <= hi:
        return -math.inf, math.inf
    return math.inf, -math.inf


@njit(cache=True, fastmath=False)
def _box_hit(px, py, dx, dy, ix, iy, boxes, b):  # pragma: no cover - jitted
    """Slab entry distance of the ray into box b (inf if it misses; ix, iy = 1 / dx, 1 / dy)."""
    t1, t2 = _slab(boxes[b, 0], boxes[b, 2], px, dx, ix)
    s1, s2 = _slab(boxes[b, 1], boxes[b, 3], py, dy, iy)
    t_in = t1 if t1 > s1 else s1
    t_out = t2 if t2 < s2 else s2
    if t_out >= 0.0 and t_in <= t_out:
        return t_in if t_in > 0.0 else 0.0
    return math.inf


@njit(cache=True, fastmath=False)
def _first_hit_idx(px, py, dx, dy, boxes, ptr, items, params, max_range):
    # pragma: no cover - jitted
    """_first_hit over the boxes of a BoxIndex: the buckets the ray crosses, column by
    column in the ray's direction, until the best hit lies before the next column. Every
    box holding a point of the ray is listed in that point's bucket, so the minimum is the
    same as over all boxes (same per-box arithmetic)."""
    ox = params[0]
    oy = params[1]
    s = params[2]
    nx = int(params[3])
    ny = int(params[4])
    eps = 1e-6
    best = max_range
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    xe = px + max_range * dx
    i_start = min(max(int(math.floor((px - ox) / s)), 0), nx - 1)
    i_end = min(max(int(math.floor((xe - ox) / s)), 0), nx - 1)
    step = 1 if i_end >= i_start else -1
    i = i_start
    while True:
        if dx > 0.0:
            ta = max((ox + i * s - px) * ix, 0.0)
            tb = min((ox + (i + 1) * s - px) * ix, best)
        elif dx < 0.0:
            ta = max((ox + (i + 1) * s - px) * ix, 0.0)
            tb = min((ox + i * s - px) * ix, best)
        else:
            ta = 0.0
            tb = best
        if ta > best + eps:
            break
        ya = py + ta * dy
        yb = py + tb * dy
        y0 = min(ya, yb) - eps
        y1 = max(ya, yb) + eps
        j0 = max(int(math.floor((y0 - oy) / s)), 0)
        j1 = min(int(math.floor((y1 - oy) / s)), ny - 1)
        for j in range(j0, j1 + 1):
            q = j * nx + i
            for p in range(ptr[q], ptr[q + 1]):
                t = _box_hit(px, py, dx, dy, ix, iy, boxes, items[p])
                if t < best:
                    best = t
        if i == i_end or best < tb - eps:
            break
        i += step
    return best


def _hit_any(px, py, dx, dy, boxes, max_range):  # pragma: no cover - replaced by numba
    raise NotImplementedError


@overload(_hit_any, jit_options={"cache": True})
def _hit_any_impl(px, py, dx, dy, boxes, max_range):
    """First hit against a (B, 4) box array (full scan) or BoxIndex.arrays (culled)."""
    if isinstance(boxes, types.Array):
        def plain(px, py, dx, dy, boxes, max_range):  # pragma: no cover - jitted
            return _first_hit(px, py, dx, dy, boxes, max_range)
        return plain
    if isinstance(boxes, types.BaseTuple):
        def culled(px, py, dx, dy, boxes, max_range):  # pragma: no cover - jitted
            return _first_hit_idx(px, py, dx, dy, boxes[0], boxes[1], boxes[2], boxes[3],
                                  max_range)
        return culled
    return None


@njit(cache=True, fastmath=False)
def _cast(px, py, heading, offsets, boxes, max_range, out):  # pragma: no cover - jitted
    for i in range(offsets.shape[0]):
        a = heading + offsets[i]
        out[i] = _hit_any(px, py, math.cos(a), math.sin(a), boxes, max_range)


@njit(cache=True, fastmath=False)
def scan_kernel(px, py, heading, offsets, boxes, max_range, noise, sigma, out):
    # pragma: no cover - jitted
    """Normalised readings into out[:N] (noise[i] standard normal, used iff sigma > 0).

    ``boxes`` is a (B, 4) array (every box tested) or a BoxIndex's ``arrays`` tuple
    (:attr:`Lidar.scan_boxes`: only the boxes along each ray; the same readings)."""
    inv = 1.0 / max_range
    for i in range(offsets.shape[0]):
        a = heading + offsets[i]
        r = _hit_any(px, py, math.cos(a), math.sin(a), boxes, max_range)
        if sigma > 0.0:
            r = min(max(r + sigma * noise[i], 0.0), max_range)
        out[i] = r * inv


def cast_rays(
    position: tuple[float, float],
    heading: float,
    offsets: np.ndarray,
    boxes: np.ndarray,
    max_range: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Exact ranges (float64, world units, capped at max_range) of rays at heading + offsets.

    ``boxes``: a (B, 4) array (full scan) or a BoxIndex's ``arrays`` (culled, same result).
    """
    offsets = np.ascontiguousarray(offsets, dtype=np.float64)
    if not isinstance(boxes, tuple):
        boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 4)
    if out is None:
        out = np.empty(len(offsets))
    _cast(float(position[0]), float(position[1]), float(heading), offsets, boxes,
          float(max_range), out)
    return out


def pymunk_ranges(
    space,
    position: tuple[float, float],
    heading: float,
    offsets: np.ndarray,
    max_range: float,
    shape_filter=None,
) -> np.ndarray:
    """Reference ranges from pymunk: one ``Space.segment_query_first`` per ray (slow)."""
    import pymunk

    if shape_filter is None:
        shape_filter = pymunk.ShapeFilter()
    px, py = float(position[0]), float(position[1])
    out = np.empty(len(offsets))
    for i, off in enumerate(offsets):
        a = heading + float(off)
        end = (px + max_range * math.cos(a), py + max_range * math.sin(a))
        hit = space.segment_query_first((px, py), end, 0.0, shape_filter)
        out[i] = max_range if hit is None else hit.alpha * max_range
    return out


class Lidar:
    """A lidar over a fixed set of boxes (world units), configured in SI units.

    Args:
        config: a LidarConfig.
        boxes: (B, 4) [xmin, ymin, xmax, ymax] obstacle boxes, world units (``GridMap.boxes``).
        cell_size: metres per world unit.
    """

    def __init__(self, config: LidarConfig, boxes: np.ndarray, cell_size: float = 1.0) -> None:
        if not isinstance(config, LidarConfig):
            raise ValueError(f"config must be a LidarConfig, got {type(config).__name__}")
        self.config = config
        self.cell_size = float(cell_size)
        self.boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 4)
        self.offsets = np.ascontiguousarray(ray_offsets(config.n_rays, config.fov_deg))
        self.n_rays = int(config.n_rays)
        self.max_range = float(config.max_range_m) / self.cell_size  # world units
        self.noise_std = float(config.noise_std_m) / self.cell_size  # world units
        self._noise = np.zeros(self.n_rays)
        # spatial culling on large maps: buckets about half the range wide (at least 2 cells)
        self.index = None
        if len(self.boxes) > INDEX_MIN_BOXES:
            size = min(max(2.0, 0.5 * self.max_range), 16.0)
            self.index = BoxIndex(self.boxes, margin=0.0, size=size)
        self._init_near()

    def _init_near(self) -> None:
        """An empty cache of near lists, one slot per index bucket (none without an index)."""
        self._near: list | None = None
        if self.index is not None:
            ox, oy, s, nx, ny = (float(v) for v in self.index.params[:5])
            self._grid = (ox, oy, s, int(nx), int(ny))
            self._near = [None] * (int(nx) * int(ny))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        if state.get("_near") is not None:  # the per-bucket lists are a cache: rebuilt on use
            state["_near"] = [None] * len(state["_near"])
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "_near" not in state:  # pickled before the near lists
            self._init_near()

    @property
    def scan_boxes(self):
        """What the compiled kernels take for this lidar: the box array, or on maps with more
        than INDEX_MIN_BOXES boxes the bucket index's arrays (same readings, fewer tests)."""
        return self.boxes if self.index is None else self.index.arrays

    def boxes_near(self, x: float, y: float):
        """What the kernels take for a scan from (x, y): on small maps the box array; on
        indexed maps the boxes within ``max_range`` of the index bucket holding (x, y), as a
        plain array (at most :data:`NEAR_MAX_BOXES`; else, or off the index, the index's
        arrays).

        The same readings as every box: a box met by a ray before ``max_range`` has a point
        closer than ``max_range`` to (x, y), hence to the bucket, so it is in the list, and a
        box left out can only return a hit at or beyond ``max_range``, which never lowers a
        reading (the kernels keep the least hit below ``max_range``, box by box, with the
        same arithmetic). The lists are built on a bucket's first scan and kept."""
        near = self._near
        if near is None:
            return self.boxes
        ox, oy, s, nx, ny = self._grid
        fi = (x - ox) / s
        fj = (y - oy) / s
        if not (0.0 <= fi < nx and 0.0 <= fj < ny):  # off the index (or not finite)
            return self.index.arrays
        i, j = int(fi), int(fj)
        q = j * nx + i
        got = near[q]
        if got is None:
            got = near[q] = self._near_list(i, j)
        return got

    def _near_list(self, i: int, j: int):
        """The boxes within max_range (plus a 1e-6 relative slack) of bucket (i, j)."""
        ox, oy, s, nx, ny = self._grid
        x0, y0 = ox + i * s, oy + j * s
        x1, y1 = x0 + s, y0 + s
        r = self.max_range * (1.0 + 1e-6) + 1e-6
        i0 = max(math.floor((x0 - r - ox) / s), 0)
        i1 = min(math.floor((x1 + r - ox) / s), nx - 1)
        j0 = max(math.floor((y0 - r - oy) / s), 0)
        j1 = min(math.floor((y1 + r - oy) / s), ny - 1)
        q = (np.arange(j0, j1 + 1)[:, None] * nx + np.arange(i0, i1 + 1)[None, :]).ravel()
        ptr = self.index.ptr
        counts = ptr[q + 1] - ptr[q]
        first = np.repeat(ptr[q] - (np.cumsum(counts) - counts), counts)
        cand = np.unique(self.index.items[first + np.arange(int(counts.sum()))])
        b = self.boxes[cand]
        gx = np.maximum(np.maximum(b[:, 0] - x1, x0 - b[:, 2]), 0.0)
        gy = np.maximum(np.maximum(b[:, 1] - y1, y0 - b[:, 3]), 0.0)
        keep = cand[gx * gx + gy * gy <= r * r]
        if len(keep) > NEAR_MAX_BOXES:
            return self.index.arrays
        return np.ascontiguousarray(self.boxes[keep])

    def ranges(self, position: tuple[float, float], heading: float) -> np.ndarray:
        """Noise-free ranges, float64 world units (capped at max_range)."""
        return cast_rays(position, heading, self.offsets,
                         self.boxes_near(float(position[0]), float(position[1])),
                         self.max_range)

    def scan(
        self,
        position: tuple[float, float],
        heading: float,
        rng: np.random.Generator | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Normalised float32 readings ``range / max_range`` in [0, 1] (module docstring).

        With ``noise_std_m > 0`` an ``rng`` is required; the noise is drawn from it. ``out``
        (float32, (N,)) is filled in place if given.
        """
        if out is None:
            out = np.empty(self.n_rays, dtype=np.float32)
        noise = self.draw_noise(rng)
        px, py = float(position[0]), float(position[1])
        scan_kernel(px, py, heading, self.offsets, self.boxes_near(px, py),
                    self.max_range, noise, self.noise_std, out)
        return out

    def draw_noise(self, rng: np.random.Generator | None) -> np.ndarray:
        """The standard-normal noise buffer for one scan, drawn from ``rng`` if noise is on."""
        if self.noise_std > 0.0:
            if rng is None:
                raise ValueError("a numpy Generator is needed for lidar noise")
            rng.standard_normal(out=self._noise)
        return self._noise
