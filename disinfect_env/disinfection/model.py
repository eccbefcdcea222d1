"""The dose model itself: :class:`DoseModel`, the UV-C dose (and spray deposit) accumulated on
the obstacle-edge targets of a grid map, with coverage and mean dose, on the numba kernels
or on the pure numpy reference (``backend="numpy"``).
"""

from __future__ import annotations

import math

import numpy as np

from disinfect_env.disinfection.config import SprayConfig, UVConfig
from disinfect_env.disinfection.kernels import (
    DoseParams,
    KernelStatus,
    _accumulate_kernel,
    _irradiance_kernel,
    scratch_for,
)
from disinfect_env.disinfection.occlusion import _geometry
from disinfect_env.geometry import segment_distances
from disinfect_env.maps.grid import GridMap


class DoseModel:
    """UV-C dose (and spray deposit) on the obstacle-edge targets of a grid map.

    Args:
        grid: the map; targets and occluders come from its occupancy, SI units from
            ``grid.cell_size`` (metres per world unit).
        uv: lamp parameters.
        spray: spray parameters (off by default).
        backend: ``"numba"`` (fast kernel, default) or ``"numpy"`` (slow reference, for tests
            and benchmarks).

    Attributes (read-only arrays; :meth:`reset` clears the dose):
        targets: (T, 2) float64 target midpoints, world units.
        normals: (T, 2) float64 outward unit normals.
        cells: (T, 2) int64 (row, col) of each target's obstacle cell.
        dose: (T,) accumulated UV dose, J/m^2.
        deposit: (T,) accumulated spray deposit (zeros when spray is disabled).
    """

    def __init__(
        self,
        grid: GridMap,
        uv: UVConfig = UVConfig(),  # noqa: B008 - frozen, immutable default
        spray: SprayConfig = SprayConfig(),  # noqa: B008
        *,
        backend: str = "numba",
    ) -> None:
        if not isinstance(grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {type(grid).__name__}")
        if not isinstance(uv, UVConfig):
            raise ValueError(f"uv must be a UVConfig, got {type(uv).__name__}")
        if not isinstance(spray, SprayConfig):
            raise ValueError(f"spray must be a SprayConfig, got {type(spray).__name__}")
        if backend not in ("numba", "numpy"):
            raise ValueError(f"backend must be 'numba' or 'numpy', got {backend!r}")
        self.grid = grid
        self.uv = uv
        self.spray = spray
        self.backend = backend
        self.cell_size = float(grid.cell_size)
        self._coef = float(uv.power_w) / (4.0 * math.pi)

        # the lists must reach every target the kernels may light or spray (world units)
        reach_m = float(uv.range_m)
        if spray.enabled and spray.line_of_sight:
            reach_m = max(reach_m, float(spray.radius_m))
        self._reach = reach_m / self.cell_size
        self._geo = _geometry(grid, self._reach)
        geo = self._geo
        mid, nrm, cells = geo.mid, geo.nrm, geo.cells
        n = len(mid)
        self._tgt = geo.tgt  # (T, 4): midpoint x, y, normal x, y
        self.targets = _readonly(mid)
        self.normals = _readonly(nrm)
        self.cells = _readonly(cells)
        self._params = DoseParams(
            cell_size=self.cell_size,
            coef=self._coef,
            dmin_m=float(uv.min_distance_m),
            uv_target=float(uv.target_dose),
            spray_r_m=float(spray.radius_m),
            spray_rate=float(spray.rate),
            spray_target=float(spray.target_deposit),
            uv_on=bool(uv.enabled),
            spray_on=bool(spray.enabled),
            spray_los=bool(spray.line_of_sight),
            range_m=float(uv.range_m),
        )
        self._acc = np.zeros((2, n))
        self.dose = _readonly_view(self._acc[0])
        self.deposit = _readonly_view(self._acc[1])
        self._stats = np.zeros(4)
        self._scratch = scratch_for(n)  # the kernel's work rows (not state: not pickled)

        # the numpy reference occludes with unit squares: every obstacle cell + the border
        occ_cells = np.argwhere(grid.occupancy == 1)
        squares = np.column_stack(
            [occ_cells[:, 1], occ_cells[:, 0], occ_cells[:, 1] + 1, occ_cells[:, 0] + 1]
        ).astype(float)
        self._squares = np.vstack([squares.reshape(-1, 4), grid.boxes[-4:]])
        square_of = np.full(grid.shape, -1, dtype=np.int64)
        square_of[occ_cells[:, 0], occ_cells[:, 1]] = np.arange(len(occ_cells))
        self._own_square = square_of[cells[:, 0], cells[:, 1]]

    # ----------------------------------------------------------------- state
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["dose"], state["deposit"]  # views of _acc: rebuilt on unpickling
        del state["_scratch"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.dose = _readonly_view(self._acc[0])
        self.deposit = _readonly_view(self._acc[1])
        self._scratch = scratch_for(self._acc.shape[1])
        if len(self._stats) < 4:  # pickled before the sufficiency sum was kept
            h_t = self.uv.target_dose
            self._stats = np.append(self._stats[:3],
                                    float(np.sum(np.minimum(self._acc[0], h_t) / h_t)))

    @property
    def n_targets(self) -> int:
        return int(self._tgt.shape[0])

    def reset(self) -> None:
        """Clear the accumulated dose and deposit."""
        self._acc[:] = 0.0
        self._stats[:] = 0.0

    @property
    def coverage(self) -> float:
        """Fraction of targets with dose >= uv.target_dose (1.0 on a map without targets)."""
        n = self._tgt.shape[0]
        return float(self._stats[0]) / n if n else 1.0

    @property
    def spray_coverage(self) -> float:
        """Fraction of targets with deposit >= spray.target_deposit.

        0.0 with spray disabled; 1.0 with spray enabled on a map without targets.
        """
        if not self.spray.enabled:
            return 0.0
        n = self._tgt.shape[0]
        return float(self._stats[1]) / n if n else 1.0

    @property
    def dose_sufficiency(self) -> float:
        """Mean over targets of min(H, H_target) / H_target (:func:`disinfect_env.metrics.
        dose_sufficiency`, the results column of that name); 1.0 on a map without targets."""
        n = self._tgt.shape[0]
        if not n:
            return 1.0
        # a running sum: a fully covered map can round to a hair above 1
        return min(1.0, float(self._stats[3]) / n)

    @property
    def mean_dose(self) -> float:
        """Mean UV dose over the targets, J/m^2 (0.0 on a map without targets)."""
        n = self._tgt.shape[0]
        return float(self._stats[2]) / n if n else 0.0

    def covered(self) -> np.ndarray:
        """(T,) bool: dose >= uv.target_dose."""
        return self._acc[0] >= self.uv.target_dose

    def sprayed(self) -> np.ndarray:
        """(T,) bool: deposit >= spray.target_deposit (all False with spray disabled)."""
        if not self.spray.enabled:
            return np.zeros(self.n_targets, dtype=bool)
        return self._acc[1] >= self.spray.target_deposit

    # ----------------------------------------------------------------- physics
    def _kernel_irradiance(self, lx: float, ly: float) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty(self.n_targets)
        vis = np.empty(self.n_targets, dtype=np.bool_)
        geo = self._geo
        while not _irradiance_kernel(lx, ly, geo.geo, geo.state, self._params, out, vis):
            geo.prepare(lx, ly)
        return out, vis

    def visible(self, position) -> np.ndarray:
        """(T,) bool: target in front of a lamp at ``position``, not occluded (occlusion:
        :mod:`disinfect_env.disinfection`) and
        within ``uv.range_m``."""
        lx, ly = _as_position(position)
        if self.backend == "numpy":
            vis = self._visible_ref(lx, ly)
            d = np.hypot(lx - self._tgt[:, 0], ly - self._tgt[:, 1]) * self.cell_size
            return vis & (d <= self.uv.range_m)
        return self._kernel_irradiance(lx, ly)[1]

    def irradiance(self, position) -> np.ndarray:
        """(T,) irradiance E, W/m^2, from the lamp at world point ``position`` = (x, y).

        Zeros when the lamp is disabled. Returns a new array.
        """
        lx, ly = _as_position(position)
        if not self.uv.enabled:
            return np.zeros(self.n_targets)
        if self.backend == "numpy":
            return self._irradiance_ref(lx, ly)
        return self._kernel_irradiance(lx, ly)[0]

    def accumulate(self, positions: np.ndarray, dt: float) -> None:
        """Add the dose of K lamp positions (K, 2), each held for ``dt`` seconds, in order.

        One call with K positions gives the same doses, bit for bit, as K calls with one
        position each (``mean_dose`` and ``dose_sufficiency`` are running sums: the same to
        rounding).
        Raises ValueError for a wrong shape, a non-finite position, or dt not finite >= 0
        (the state is then unchanged).
        """
        if not (dt >= 0.0 and dt < math.inf):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        pos = positions
        if not (type(pos) is np.ndarray and pos.dtype == np.float64 and pos.flags.c_contiguous):
            pos = np.ascontiguousarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise ValueError(f"positions must have shape (K, 2), got {pos.shape}")
        if self.backend == "numpy":
            self._accumulate_ref(pos, float(dt))
            return
        geo = self._geo
        k = 0
        while True:
            k = _accumulate_kernel(pos, k, float(dt), geo.geo, geo.state, self._params,
                                   self._acc, self._stats, self._scratch)
            if k == KernelStatus.DONE:
                return
            if k == KernelStatus.NOT_FINITE:
                raise ValueError("positions must be finite")
            geo.prepare(pos[k, 0], pos[k, 1])  # first visit of this cell (once per map)

    # ----------------------------------------------------------------- numpy reference
    def _visible_ref(self, lx: float, ly: float) -> np.ndarray:
        """Reference visibility: in front, and the closed segment [L, M] at a positive distance
        from every obstacle unit square except the target's own, and from the border walls."""
        ux = lx - self._tgt[:, 0]
        uy = ly - self._tgt[:, 1]
        front = ux * self._tgt[:, 2] + uy * self._tgt[:, 3] > 0.0
        vis = np.zeros(self.n_targets, dtype=bool)
        sq = self._squares
        keep = np.ones(len(sq), dtype=bool)
        lamp = np.array([[lx, ly]])
        for t in np.flatnonzero(front):
            keep[:] = True
            keep[self._own_square[t]] = False
            vis[t] = segment_distances(lamp, self.targets[t:t + 1], sq[keep])[0] > 0.0
        return vis

    def _irradiance_ref(self, lx: float, ly: float) -> np.ndarray:
        ux = lx - self._tgt[:, 0]
        uy = ly - self._tgt[:, 1]
        proj = ux * self._tgt[:, 2] + uy * self._tgt[:, 3]
        vis = self._visible_ref(lx, ly)
        dist = np.sqrt(ux * ux + uy * uy)
        vis &= dist * self.cell_size <= self.uv.range_m
        with np.errstate(divide="ignore", invalid="ignore"):
            d_m = np.maximum(dist * self.cell_size, self.uv.min_distance_m)
            e = self._coef * (proj / dist) / (d_m * d_m)
        return np.where(vis, e, 0.0)

    def _accumulate_ref(self, pos: np.ndarray, dt: float) -> None:
        if not np.isfinite(pos).all():
            raise ValueError("positions must be finite")
        dose, deposit = self._acc
        for lx, ly in pos:
            lx, ly = float(lx), float(ly)
            if self.uv.enabled:
                dose += self._irradiance_ref(lx, ly) * dt
            if self.spray.enabled:
                ux = lx - self._tgt[:, 0]
                uy = ly - self._tgt[:, 1]
                near = np.sqrt(ux * ux + uy * uy) * self.cell_size <= self.spray.radius_m
                if self.spray.line_of_sight:
                    near &= self._visible_ref(lx, ly)
                deposit[near] += self.spray.rate * dt
        self._stats[0] = np.count_nonzero(dose >= self.uv.target_dose)
        self._stats[1] = np.count_nonzero(deposit >= self.spray.target_deposit)
        self._stats[2] = float(np.sum(dose))
        h_t = self.uv.target_dose
        self._stats[3] = float(np.sum(np.minimum(dose, h_t) / h_t))


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a).copy()
    a.setflags(write=False)
    return a


def _readonly_view(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


def _as_position(position) -> tuple[float, float]:
    p = np.asarray(position, dtype=float).reshape(-1)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ValueError(f"position must be a finite (x, y) pair, got {position!r}")
    return float(p[0]), float(p[1])
