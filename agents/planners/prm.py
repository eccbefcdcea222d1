"""``prm``: the probabilistic roadmap (Kavraki, Svestka, Latombe & Overmars 1996).

PRM (Kavraki, Svestka, Latombe & Overmars 1996)
-----------------------------------------------
``n_samples`` uniform free points (default: one per free cell, and on maps finer than 0.1 m
one per 0.1 m x 0.1 m of free floor, :func:`agents.planners.sampling.free_at_ref`) plus
start and goal; each
node is joined to its ``k``
nearest neighbours (``connection="knn"``) or to every node within ``radius``
(``connection="radius"``) found with :class:`scipy.spatial.cKDTree`, start and goal also to
each other, by every candidate edge that is collision-free; the query is Dijkstra's
algorithm on the roadmap (edge weight = Euclidean length). The roadmap path is then
shortcut by line of sight (``shortcut=True``, the default; ``shortcut=False`` returns it
raw); ``info["roadmap_length"]`` is the raw path's length either way.

Budgets, failure and shortcutting: :mod:`agents.planners.sampling`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from agents.base import BasePlanner, NoPathError, register
from agents.planners.sampling import (
    MARGIN,
    _Clock,
    _dedupe,
    _index,
    _sample_free,
    _segs_clear,
    _unique_rows,
    _warmup,
    free_at_ref,
    shortcut_path,
)
from disinfect_env.checks import check_bool, check_int, check_positive, optional
from disinfect_env.maps import GridMap, Point

__all__ = ["PRMPlanner"]


# --------------------------------------------------------------------------- PRM
@register("prm")
class PRMPlanner(BasePlanner):
    """Probabilistic roadmap (k-nearest or radius connections) queried with Dijkstra."""

    grid_based = False

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        n_samples: int | None = None,
        k: int = 10,
        connection: str = "knn",
        radius: float = 3.0,
        shortcut: bool = True,
        max_rounds: int = 4,
        time_limit_s: float | None = 60.0,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.n_samples = None if n_samples is None else check_int("n_samples", n_samples, 1)
        self.k = check_int("k", k, 1)
        if connection not in ("knn", "radius"):
            raise ValueError(f"connection must be 'knn' or 'radius', got {connection!r}")
        self.connection = connection
        self.radius = check_positive("radius", radius)
        self.shortcut = check_bool("shortcut", shortcut)
        self.max_rounds = check_int("max_rounds", max_rounds, 0)
        self.time_limit_s = optional(check_positive)("time_limit_s", time_limit_s)
        _warmup()

    def _candidate_edges(self, pts: np.ndarray) -> np.ndarray:
        tree = cKDTree(pts)
        n = len(pts)
        if self.connection == "knn":
            kk = min(self.k + 1, n)
            _, idx = tree.query(pts, k=kk)
            idx = idx.reshape(n, kk)
            i = np.repeat(np.arange(n), kk - 1)
            j = idx[:, 1:].ravel()
        else:
            pairs = tree.query_pairs(self.radius, output_type="ndarray")
            i, j = pairs[:, 0], pairs[:, 1]
        e = np.column_stack([np.minimum(i, j), np.maximum(i, j)])
        e = np.vstack([e, [[0, 1]]])
        e = e[e[:, 0] != e[:, 1]]
        return _unique_rows(e)

    @staticmethod
    def _lattice_edges(grid: GridMap, offset: int, usable: np.ndarray) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
        """Centres of usable cells (appended at ``offset``) and their 8-neighbour edges."""
        cells = np.argwhere(usable)
        index = np.full(grid.shape, -1, dtype=np.int64)
        index[cells[:, 0], cells[:, 1]] = np.arange(len(cells)) + offset
        edges = []
        H, W = grid.shape
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r2 = cells[:, 0] + dr
            c2 = cells[:, 1] + dc
            ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
            a = index[cells[ok, 0], cells[ok, 1]]
            b = index[r2[ok], c2[ok]]
            good = b >= 0
            edges.append(np.column_stack([a[good], b[good]]))
        centres = np.column_stack([cells[:, 1] + 0.5, cells[:, 0] + 0.5]).astype(float)
        return centres, np.vstack(edges)

    def _query(self, pts: np.ndarray, edges: np.ndarray, idx, thr: float):
        edges = _unique_rows(np.sort(edges, axis=1))  # coo_matrix would sum duplicates
        edges = edges[edges[:, 0] != edges[:, 1]]
        ok = _segs_clear(pts[edges[:, 0]], pts[edges[:, 1]], idx, thr)
        e = edges[ok]
        w = np.hypot(*(pts[e[:, 1]] - pts[e[:, 0]]).T)
        w = np.maximum(w, 1e-12)  # csgraph drops explicit zeros
        n = len(pts)
        g = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
        dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return None, int(ok.sum())
        path = [1]
        while path[-1] != 0:
            path.append(int(pred[path[-1]]))
        return pts[path[::-1]], int(ok.sum())

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        clock = _Clock(self.name, self.time_limit_s)
        thr = self.clearance + MARGIN
        idx = _index(grid, thr)
        W, H = grid.width, grid.height
        ends = np.array([start, goal], dtype=float)
        samples = np.empty((0, 2))
        target = free_at_ref(grid) if self.n_samples is None else self.n_samples
        path = None
        fallback = False
        n_edges = 0
        rounds = 0
        while rounds <= self.max_rounds:
            rounds += 1
            samples = np.vstack([samples, _sample_free(rng, target - len(samples), W, H, idx,
                                                       thr)])
            pts = np.vstack([ends, samples])
            path, n_edges = self._query(pts, self._candidate_edges(pts), idx, thr)
            if path is not None:
                break
            clock.check(f"round {rounds}, {len(samples)} samples")
            target *= 2
        if path is None and self.clearance < 0.5:
            fallback = True
            pts = np.vstack([ends, samples])
            centres_ok = grid.occupancy == 0
            centres, lattice = self._lattice_edges(grid, len(pts), centres_ok)
            # start and goal also to the centres of their cell and its 8 neighbours
            near_ends = []
            for e, p in enumerate((start, goal)):
                r, c = grid.cell_of(p)
                d = np.abs(centres - (c + 0.5, r + 0.5)).max(axis=1)
                js = np.flatnonzero(d <= 1.0) + len(pts)
                near_ends.append(np.column_stack([np.full(len(js), e), js]))
            pts = np.vstack([pts, centres])
            edges = np.vstack([self._candidate_edges(pts), lattice, *near_ends])
            path, n_edges = self._query(pts, edges, idx, thr)
        if path is None:
            raise NoPathError(
                f"{self.name}: no path in a roadmap of {len(samples)} samples "
                f"({rounds} round(s))"
            )
        info: dict[str, Any] = {
            "n_samples": len(samples),
            "rounds": rounds,
            "n_edges": n_edges,
            "fallback": fallback,
            "roadmap_length": float(np.hypot(*np.diff(path, axis=0).T).sum()),
        }
        if self.shortcut:
            path = shortcut_path(path, grid.boxes, self.clearance)
        return _dedupe(path), info

