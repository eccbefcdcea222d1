"""The occupancy-dependent precomputation of the dose model: ``_Geometry`` (targets, own
boxes, and the per-cell occluder candidate lists, built lazily and capped in memory) and
the cache that shares one of them among all DoseModels of the same occupancy and reach.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict

import numpy as np

from disinfect_env.disinfection.kernels import _SWEEP, CellLists, DoseGeometry, _build_cell
from disinfect_env.disinfection.targets import edge_targets
from disinfect_env.geometry import BoxIndex
from disinfect_env.maps.grid import GridMap, merge_rectangles


class _Geometry:
    """Occupancy-dependent precomputation shared by the DoseModels of one map and list reach
    (cached).

    ``tgt`` (T, 4) targets, ``own`` (T, 3) [own box, row, col], and per-block occluder
    candidate lists, built on a lamp's first visit to each block of ``block`` x ``block``
    cells (:meth:`prepare`; ``block`` is ``BLOCK_M`` metres in cells, at least 1, so a lamp
    on a fine map does not rebuild lists at every cell it enters): ``slot[(r // block) * bw
    + c // block]`` is a slot s; ``act[act_rng[s, 0]:act_rng[s, 1]]`` are the targets in
    front of some point of the block and within ``reach`` (world units) of it, and active
    entry a has the candidate boxes ``pool[aptr[a]:aptr[a + 1]]`` (every box that can meet a
    segment from the block to the target, so the verdicts are the same for any block size).
    Slot 0 (_SWEEP) means "no lists: column sweep over the occupancy grid, all targets"; it
    serves lamps outside the map, blocks visited once the lists would exceed MEMORY_BYTES,
    and (without a cut-off) maps where building one block's lists (T x B box tests) would
    exceed MAX_BUILD.

    The kernels take ``lists`` (a :class:`CellLists`), republished as a whole when a buffer
    grows (slot copy-on-write; entries are only ever appended, and a slot is set only after
    its entries are written), so a call always sees a consistent snapshot; without growth
    the slot is set in place (the snapshot's buffers already hold the entries).
    """

    MEMORY_BYTES = 1 << 25
    # With the shadow cull, building a cell's lists costs about 10 ms at 256^2 (23k targets,
    # 2k boxes) and 60-90 ms at 512^2, once per cell, against the column sweep's 25-60 ms at
    # every control step there; bench/dose_model.py shows the whole effect on rooms256 (a
    # first walk with every cell built: 0.8 s with lists, 12.8 s with the sweep). So lists
    # are on up to maps far beyond 512^2.
    MAX_BUILD = 4_000_000_000
    # drop the targets one box shadows from the whole cell (exact; False only to measure
    # what it saves, bench/dose_model.py)
    shadow_cull = True

    #: side of a lamp block in metres (``block`` = this over the cell size, rounded, >= 1)
    BLOCK_M = 0.25

    #: side of the box index's buckets that :func:`_build_cell` walks, in metres (at least 4
    #: cells): on a 0.05 m floor plan 16-cell buckets build a block's lists in half the time
    #: of 4-cell ones (fewer buckets along each hull; the same lists, since the buckets only
    #: choose which boxes are tested)
    INDEX_M = 0.8

    @classmethod
    def index_cells(cls, cell_size: float) -> float:
        """The bucket side of the box index, in cells: ``INDEX_M`` over the cell size, >= 4."""
        return max(4.0, cls.INDEX_M / float(cell_size))

    @classmethod
    def block_for(cls, cell_size: float) -> int:
        """The default block side in cells: ``BLOCK_M`` over the cell size, rounded, >= 1."""
        return max(1, int(round(cls.BLOCK_M / float(cell_size))))

    def __init__(self, grid: GridMap, reach: float = math.inf, block: int | None = None) -> None:
        self.mid, self.nrm, self.cells = edge_targets(grid.occupancy)
        n_t = len(self.mid)
        self.tgt = np.ascontiguousarray(np.hstack([self.mid, self.nrm]), dtype=np.float64)
        self.boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
        self.occ = np.ascontiguousarray(grid.occupancy, dtype=np.int8)
        self.width, self.height = grid.width, grid.height
        self.reach = float(reach)
        rects = merge_rectangles(grid.occupancy)
        if len(rects) != len(self.boxes) - 4 or not np.array_equal(rects, self.boxes[:-4]):
            raise RuntimeError("GridMap.boxes does not start with merge_rectangles(occupancy)")
        cell_box = np.full(grid.shape, -1, dtype=np.int64)
        for i, (x0, y0, x1, y1) in enumerate(rects.astype(np.int64)):
            cell_box[y0:y1, x0:x1] = i
        own_box = cell_box[self.cells[:, 0], self.cells[:, 1]]
        self.own = np.ascontiguousarray(np.column_stack([own_box, self.cells]), dtype=np.int64)
        self.geo = DoseGeometry(self.tgt, self.own, self.boxes, self.occ)
        self._row_windows()
        self.index = BoxIndex(self.boxes, margin=0.0, size=self.index_cells(grid.cell_size)).arrays
        self.block = self.block_for(grid.cell_size) if block is None else int(block)
        self.bw = -(-self.width // self.block)  # blocks per row
        self.slot = np.full(self.bw * -(-self.height // self.block), -1, dtype=np.int32)
        self.act_rng = np.zeros((8, 2), dtype=np.int32)
        self.aptr = np.zeros(64, dtype=np.int32)
        self.pool = np.zeros(64, dtype=np.int32)
        self.act = np.zeros(max(64, 4 * n_t), dtype=np.int32)
        self.n_slots = self.n_pool = self.n_act = 0
        self.lists = math.isfinite(self.reach) or n_t * len(self.boxes) <= self.MAX_BUILD
        self._idx = np.empty(64, dtype=np.int32)
        self._ptr = np.empty(n_t + 1, dtype=np.int32)
        self._act = np.empty(n_t, dtype=np.int32)
        self._stamp = np.zeros(len(self.boxes), dtype=np.int64)
        self._add(np.zeros(n_t + 1, np.int32), self._idx[:0], np.arange(n_t))  # slot 0: sweep
        self._publish()

    def _row_windows(self) -> None:
        """Targets are row-major by cell (edge_targets): the first target of each cell row
        (``row_ptr``) and each target's cell column (``tcol``) let _build_cell visit only the
        rows and columns within reach."""
        rows = np.ascontiguousarray(self.cells[:, 0], dtype=np.int64)
        self.tcol = np.ascontiguousarray(self.cells[:, 1], dtype=np.int64)
        if len(rows) and np.any(np.diff(rows * (self.width + 1) + self.tcol) < 0):
            raise RuntimeError("edge_targets are not row-major by cell")
        self.row_ptr = np.searchsorted(rows, np.arange(self.height + 1)).astype(np.int64)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "row_ptr" not in state:  # pickled before the row windows
            self._row_windows()

    def _publish(self) -> None:
        self.state = CellLists(self.slot, self.aptr, self.pool, self.act_rng, self.act,
                               self.block)

    def _bytes(self) -> int:
        return 4 * (2 * self.n_act + self.n_pool + 2 * self.n_slots)

    def _add(self, ptr: np.ndarray, idx: np.ndarray, act: np.ndarray) -> int:
        if self.n_slots == len(self.act_rng):
            self.act_rng = np.concatenate([self.act_rng, np.zeros_like(self.act_rng)])
        self.aptr = _append(self.aptr, self.n_act, ptr[: len(act)] + self.n_pool)
        self.aptr = _append(self.aptr, self.n_act + len(act), ptr[len(act):len(act) + 1]
                            + self.n_pool)
        self.pool = _append(self.pool, self.n_pool, idx)
        self.act = _append(self.act, self.n_act, act)
        self.act_rng[self.n_slots] = (self.n_act, self.n_act + len(act))
        self.n_pool += len(idx)
        self.n_act += len(act)
        self.n_slots += 1
        return self.n_slots - 1

    def prepare(self, lx: float, ly: float) -> None:
        """Give the block holding the lamp (lx, ly), inside the map, a slot."""
        w, h, k = self.width, self.height, self.block
        c = min(int(math.floor(lx)), w - 1) // k
        r = min(int(math.floor(ly)), h - 1) // k
        if self.slot[r * self.bw + c] >= 0:
            return
        slot = _SWEEP
        before = (self.act_rng, self.aptr, self.pool, self.act)
        if self.lists:
            while True:
                self._stamp[:] = 0
                n, n_act = _build_cell(float(c * k), float(r * k), float(min((c + 1) * k, w)),
                                       float(min((r + 1) * k, h)), self.geo, self.reach,
                                       self.index, self._ptr, self._idx, self._act, self._stamp,
                                       self.shadow_cull, self.row_ptr, self.tcol)
                if n >= 0:
                    break
                self._idx = np.empty(2 * len(self._idx), dtype=np.int32)  # full: retry bigger
            if self._bytes() + 4 * (2 * n_act + n + 2) <= self.MEMORY_BYTES:
                slot = self._add(self._ptr[: n_act + 1], self._idx[:n], self._act[:n_act])
        if all(a is b for a, b in zip(before, (self.act_rng, self.aptr, self.pool, self.act),
                                      strict=True)):
            # no buffer was reallocated: the published snapshot already holds the new
            # entries (appended past its ends), so the slot can be set in place
            self.slot[r * self.bw + c] = slot
            return
        new_slot = self.slot.copy()
        new_slot[r * self.bw + c] = slot
        self.slot = new_slot
        self._publish()


def _append(buf: np.ndarray, n: int, values: np.ndarray) -> np.ndarray:
    """buf[n:n + len(values)] = values, growing buf (doubling) if needed; returns buf."""
    end = n + len(values)
    if end > len(buf):
        grown = np.zeros(max(end, 2 * len(buf)), dtype=buf.dtype)
        grown[:n] = buf[:n]
        buf = grown
    buf[n:end] = values
    return buf


_GEOMETRY_CACHE: OrderedDict[tuple, _Geometry] = OrderedDict()
_GEOMETRY_CACHE_SIZE = 32


def _geometry(grid: GridMap, reach: float = math.inf) -> _Geometry:
    occ = grid.occupancy
    key = (f"{occ.shape}:" + hashlib.sha256(np.ascontiguousarray(occ).tobytes()).hexdigest(),
           float(reach), _Geometry.block_for(grid.cell_size))
    geo = _GEOMETRY_CACHE.get(key)
    if geo is None:
        geo = _Geometry(grid, reach)
        _GEOMETRY_CACHE[key] = geo
        while len(_GEOMETRY_CACHE) > _GEOMETRY_CACHE_SIZE:
            _GEOMETRY_CACHE.popitem(last=False)
    else:
        _GEOMETRY_CACHE.move_to_end(key)
    return geo
