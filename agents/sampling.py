"""Sampling-based planners in continuous free space: PRM and RRT* (paper Sec. 4.2, Table 2).

Both sample points of the free space (farther than ``clearance`` from every obstacle square,
the map border included) and join them by straight segments that are collision-free under
the DESIGN.md geometry rule, so their paths are not tied to cell centres (``grid_based`` is
False; their optimality gap may dip slightly below 0).

Collision tests run in a small numba kernel that repeats the closed-slab / corner-distance
computation of :mod:`disinfect_env.geometry` and is conservative by ``1e-9`` world units (a
segment is accepted only if its distance to every box exceeds ``clearance + 1e-9``), so
whatever it accepts the exact test accepts too.

PRM (Kavraki, Svestka, Latombe & Overmars 1996)
-----------------------------------------------
``n_samples`` uniform free points (default: one per free cell) plus start and goal; each
node is joined to its ``k``
nearest neighbours (``connection="knn"``) or to every node within ``radius``
(``connection="radius"``) found with :class:`scipy.spatial.cKDTree`, start and goal also to
each other, by every candidate edge that is collision-free; the query is Dijkstra's
algorithm on the roadmap (edge weight = Euclidean length).

RRT* (Karaman & Frazzoli 2011)
------------------------------
Each iteration samples a free point (the goal itself with probability ``goal_bias``), steers
from the nearest node by at most ``step`` (eta), and if the segment is free inserts the new
node with the parent that minimises its cost among the nodes within

    r_n = min(gamma * sqrt(log n / n), step)

(``n`` = tree size; ``gamma`` defaults to 1.1 times the bound
``gamma* = sqrt(3 * mu_free / pi)`` of Karaman & Frazzoli for d = 2, ``mu_free`` = free area),
then rewires every node of that ball through it when that is shorter (costs propagate to the
subtree). Nodes within ``goal_radius`` (default ``step``) of the goal that see it are goal
candidates; the path is the tree path to the best candidate plus the exact segment to the
goal. The run does not stop at the first solution: it always spends ``max_iter`` iterations
improving (default: ``max(3000, 8 * free cells)``). The loop runs in numba (the random
samples are drawn beforehand from the planner's Generator, so runs are bit-reproducible).

Budgets, failure and post-processing
------------------------------------
A query with no path (``grid.is_reachable`` is False: exact for clearance < 0.5) raises
:class:`~agents.base.NoPathError` at once. Otherwise the budget grows until a path is found:
PRM doubles its sample count up to ``max_rounds`` times; RRT*, still without a path after its
budget, doubles the number of iterations up to ``max_extensions`` times (stopping at the end
of the extension in which the goal was first reached). If PRM still fails on a query that is
reachable (clearance < 0.5), its roadmap is densified once with the usable free cell centres,
each joined to its 8 neighbours (a completeness fallback; ``info["fallback"]``); for
clearance < 0.5 that lattice is connected exactly as ``grid.components`` says. A
NoPathError is then raised only if even that fails (or the budget is spent at clearance >= 0.5).

Paths are returned raw (as the paper reports them); ``shortcut=True`` post-processes them
with greedy line-of-sight shortcutting (from each kept point jump to the farthest later point
it sees).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from agents.base import BasePlanner, NoPathError, register
from disinfect_env.geometry import seg_free_nb
from disinfect_env.maps import GridMap, Point

__all__ = ["PRMPlanner", "RRTStarPlanner", "shortcut_path"]

MARGIN = 1e-9  # conservative margin of the numba collision kernel (world units)


# --------------------------------------------------------------------------- numba kernels
@njit(cache=True, inline="always")
def _point_box(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> float:
    dx = max(max(x0 - px, px - x1), 0.0)
    dy = max(max(y0 - py, py - y1), 0.0)
    return math.hypot(dx, dy)


@njit(cache=True)
def _seg_clear(ax: float, ay: float, bx: float, by: float, boxes: np.ndarray,
               thr: float) -> bool:  # pragma: no cover - jitted
    """True iff segment a-b is farther than ``thr`` from every box (geometry's kernel)."""
    return seg_free_nb(ax, ay, bx, by, boxes, thr)


@njit(cache=True)
def _segs_clear(p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray, thr: float) -> np.ndarray:
    out = np.empty(p0.shape[0], dtype=np.bool_)
    for i in range(p0.shape[0]):
        out[i] = _seg_clear(p0[i, 0], p0[i, 1], p1[i, 0], p1[i, 1], boxes, thr)
    return out


@njit(cache=True)
def _points_clear(p: np.ndarray, boxes: np.ndarray, thr: float) -> np.ndarray:
    out = np.empty(p.shape[0], dtype=np.bool_)
    for i in range(p.shape[0]):
        ok = True
        for j in range(boxes.shape[0]):
            if _point_box(p[i, 0], p[i, 1], boxes[j, 0], boxes[j, 1], boxes[j, 2],
                          boxes[j, 3]) <= thr:
                ok = False
                break
        out[i] = ok
    return out


@njit(cache=True)
def _rrt_extend(nodes, parent, cost, child_head, child_next, n, samples, boxes, thr, step,
                gamma, gx, gy, goal_r, cand, n_cand, dgoal, curve, near, stack):
    """Run one RRT* iteration per row of ``samples``; returns (n, n_cand).

    Arrays are preallocated for ``n + len(samples)`` nodes; ``curve[s]`` receives the best
    goal cost after iteration s (inf before the first solution).
    """
    best = np.inf
    for c in range(n_cand):
        v = cost[cand[c]] + dgoal[cand[c]]
        if v < best:
            best = v
    for s in range(samples.shape[0]):
        xr = samples[s, 0]
        yr = samples[s, 1]
        inear = 0
        bd = np.inf
        for i in range(n):
            ddx = nodes[i, 0] - xr
            ddy = nodes[i, 1] - yr
            d2 = ddx * ddx + ddy * ddy
            if d2 < bd:
                bd = d2
                inear = i
        dist = math.sqrt(bd)
        if dist == 0.0:
            curve[s] = best
            continue
        if dist > step:
            xn = nodes[inear, 0] + (xr - nodes[inear, 0]) * (step / dist)
            yn = nodes[inear, 1] + (yr - nodes[inear, 1]) * (step / dist)
        else:
            xn = xr
            yn = yr
        if not _seg_clear(nodes[inear, 0], nodes[inear, 1], xn, yn, boxes, thr):
            curve[s] = best
            continue
        m = n + 1
        r = min(gamma * math.sqrt(math.log(m) / m), step)
        r2 = r * r
        nn = 0
        for i in range(n):
            ddx = nodes[i, 0] - xn
            ddy = nodes[i, 1] - yn
            if ddx * ddx + ddy * ddy <= r2:
                near[nn] = i
                nn += 1
        # choose parent
        p = inear
        cmin = cost[inear] + math.hypot(xn - nodes[inear, 0], yn - nodes[inear, 1])
        for k in range(nn):
            j = near[k]
            if j == inear:
                continue
            cj = cost[j] + math.hypot(xn - nodes[j, 0], yn - nodes[j, 1])
            if cj < cmin and _seg_clear(nodes[j, 0], nodes[j, 1], xn, yn, boxes, thr):
                p = j
                cmin = cj
        new = n
        nodes[new, 0] = xn
        nodes[new, 1] = yn
        parent[new] = p
        cost[new] = cmin
        child_head[new] = -1
        child_next[new] = child_head[p]
        child_head[p] = new
        n += 1
        # rewire
        for k in range(nn):
            j = near[k]
            if j == p:
                continue
            cj = cmin + math.hypot(xn - nodes[j, 0], yn - nodes[j, 1])
            if cj < cost[j] and _seg_clear(xn, yn, nodes[j, 0], nodes[j, 1], boxes, thr):
                old = parent[j]
                # unlink j from its old parent's children
                prev = -1
                c = child_head[old]
                while c != j:
                    prev = c
                    c = child_next[c]
                if prev == -1:
                    child_head[old] = child_next[j]
                else:
                    child_next[prev] = child_next[j]
                parent[j] = new
                child_next[j] = child_head[new]
                child_head[new] = j
                delta = cj - cost[j]
                cost[j] = cj
                top = 0
                c = child_head[j]
                while c != -1:
                    stack[top] = c
                    top += 1
                    c = child_next[c]
                while top > 0:
                    top -= 1
                    u = stack[top]
                    cost[u] += delta
                    c = child_head[u]
                    while c != -1:
                        stack[top] = c
                        top += 1
                        c = child_next[c]
        dg = math.hypot(gx - xn, gy - yn)
        if dg <= goal_r and _seg_clear(xn, yn, gx, gy, boxes, thr):
            cand[n_cand] = new
            dgoal[new] = dg
            n_cand += 1
        best = np.inf
        for c in range(n_cand):
            v = cost[cand[c]] + dgoal[cand[c]]
            if v < best:
                best = v
        curve[s] = best
    return n, n_cand


# --------------------------------------------------------------------------- helpers
def _check_int(name: str, value: object, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _check_pos(name: str, value: object, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not (
        math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _sample_free(rng: np.random.Generator, m: int, W: int, H: int, boxes: np.ndarray,
                 thr: float) -> np.ndarray:
    """``m`` uniform points of the free space (distance > thr to every box), rejection."""
    out = []
    have = 0
    scale = np.array([W, H], dtype=float)
    while have < m:
        cand = rng.random((max(2 * (m - have), 64), 2)) * scale
        ok = cand[_points_clear(cand, boxes, thr)]
        out.append(ok)
        have += len(ok)
    return np.vstack(out)[:m] if out else np.empty((0, 2))


_WARM = False


def _warmup() -> None:
    """Load (or compile) the numba kernels once per process, outside the timed plan()."""
    global _WARM
    if _WARM:
        return
    boxes = np.array([[1.0, 1.0, 2.0, 2.0]])
    p = np.array([[0.5, 0.5], [2.5, 0.5]])
    _segs_clear(p[:1], p[1:], boxes, MARGIN)
    _points_clear(p, boxes, MARGIN)
    z = np.zeros(4)
    i = np.full(4, -1, dtype=np.int64)
    nodes = np.zeros((4, 2))
    nodes[0] = (0.5, 0.5)
    _rrt_extend(nodes, i.copy(), z.copy(), i.copy(), i.copy(), 1, p.copy(), boxes, MARGIN, 1.0,
                1.0, 2.5, 0.5, 1.0, np.zeros(4, dtype=np.int64), 0, z.copy(), np.empty(2),
                np.empty(4, dtype=np.int64), np.empty(4, dtype=np.int64))
    _WARM = True


def _free_area(grid: GridMap) -> float:
    return float((grid.occupancy == 0).sum())


def shortcut_path(points: np.ndarray, boxes: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """Greedy line-of-sight shortcutting: from each kept point, jump to the farthest later
    point it sees (conservative numba test). The result is valid if the input is."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    bx = np.array(boxes, dtype=float)
    thr = clearance + MARGIN
    out = [pts[0]]
    i = 0
    last = len(pts) - 1
    while i < last:
        j = last
        while j > i + 1 and not _seg_clear(pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], bx, thr):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    out = pts[keep]
    return out if len(out) >= 2 else np.vstack([pts[0], pts[-1]])


def _unreachable(grid: GridMap, start: Point, goal: Point, clearance: float, name: str) -> None:
    if clearance < 0.5 and not grid.is_reachable(start, goal):
        raise NoPathError(f"{name}: the goal is not reachable from the start")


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
        shortcut: bool = False,
        max_rounds: int = 4,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.n_samples = None if n_samples is None else _check_int("n_samples", n_samples, 1)
        self.k = _check_int("k", k, 1)
        if connection not in ("knn", "radius"):
            raise ValueError(f"connection must be 'knn' or 'radius', got {connection!r}")
        self.connection = connection
        self.radius = _check_pos("radius", radius)
        self.shortcut = bool(shortcut)
        self.max_rounds = _check_int("max_rounds", max_rounds, 0)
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
        return np.unique(e, axis=0)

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

    def _query(self, pts: np.ndarray, edges: np.ndarray, boxes: np.ndarray, thr: float):
        edges = np.unique(np.sort(edges, axis=1), axis=0)  # coo_matrix would sum duplicates
        edges = edges[edges[:, 0] != edges[:, 1]]
        ok = _segs_clear(pts[edges[:, 0]], pts[edges[:, 1]], boxes, thr)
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
        _unreachable(grid, start, goal, self.clearance, self.name)
        boxes = np.array(grid.boxes, dtype=float)  # writable: one numba signature
        thr = self.clearance + MARGIN
        W, H = grid.width, grid.height
        ends = np.array([start, goal], dtype=float)
        samples = np.empty((0, 2))
        target = int((grid.occupancy == 0).sum()) if self.n_samples is None else self.n_samples
        path = None
        fallback = False
        n_edges = 0
        rounds = 0
        while rounds <= self.max_rounds:
            rounds += 1
            samples = np.vstack([samples, _sample_free(rng, target - len(samples), W, H, boxes,
                                                       thr)])
            pts = np.vstack([ends, samples])
            path, n_edges = self._query(pts, self._candidate_edges(pts), boxes, thr)
            if path is not None:
                break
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
            path, n_edges = self._query(pts, edges, boxes, thr)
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
            path = shortcut_path(path, boxes, self.clearance)
        return _dedupe(path), info


# --------------------------------------------------------------------------- RRT*
@register("rrt*")
class RRTStarPlanner(BasePlanner):
    """RRT* with goal bias, choose-parent and rewiring in a shrinking ball."""

    grid_based = False

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        max_iter: int | None = None,
        step: float = 1.0,
        goal_bias: float = 0.05,
        gamma: float | None = None,
        goal_radius: float | None = None,
        shortcut: bool = False,
        max_extensions: int = 6,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.max_iter = None if max_iter is None else _check_int("max_iter", max_iter, 1)
        self.step = _check_pos("step", step)
        if isinstance(goal_bias, bool) or not (
            isinstance(goal_bias, int | float) and 0.0 <= goal_bias < 1.0
        ):
            raise ValueError(f"goal_bias must be in [0, 1), got {goal_bias!r}")
        self.goal_bias = float(goal_bias)
        self.gamma = _check_pos("gamma", gamma, allow_none=True)
        self.goal_radius = _check_pos("goal_radius", goal_radius, allow_none=True)
        self.shortcut = bool(shortcut)
        self.max_extensions = _check_int("max_extensions", max_extensions, 0)
        _warmup()

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        _unreachable(grid, start, goal, self.clearance, self.name)
        boxes = np.array(grid.boxes, dtype=float)  # writable: one numba signature
        thr = self.clearance + MARGIN
        W, H = grid.width, grid.height
        gamma = (1.1 * math.sqrt(3.0 * _free_area(grid) / math.pi)
                 if self.gamma is None else self.gamma)
        goal_r = self.step if self.goal_radius is None else self.goal_radius
        gx, gy = float(goal[0]), float(goal[1])
        cap = 1
        nodes = np.zeros((cap, 2))
        nodes[0] = start
        parent = np.full(cap, -1, dtype=np.int64)
        cost = np.zeros(cap)
        child_head = np.full(cap, -1, dtype=np.int64)
        child_next = np.full(cap, -1, dtype=np.int64)
        cand = np.zeros(cap, dtype=np.int64)
        dgoal = np.zeros(cap)
        n, n_cand = 1, 0
        if math.hypot(gx - start[0], gy - start[1]) <= goal_r and _seg_clear(
            start[0], start[1], gx, gy, boxes, thr
        ):
            cand[0] = 0
            dgoal[0] = math.hypot(gx - start[0], gy - start[1])
            n_cand = 1
        curves = []
        done = 0
        n_free = int((grid.occupancy == 0).sum())
        budget = self.max_iter if self.max_iter is not None else max(3000, 8 * n_free)
        extensions = 0
        while True:
            m = budget - done
            flags = rng.random(m) < self.goal_bias
            samples = _sample_free(rng, m, W, H, boxes, thr)
            samples[flags] = (gx, gy)
            grow = n + m - len(nodes)
            if grow > 0:
                nodes = np.vstack([nodes, np.zeros((grow, 2))])
                parent, cost, child_head, child_next, cand, dgoal = (
                    np.concatenate([a, np.full(grow, f, dtype=a.dtype)])
                    for a, f in ((parent, -1), (cost, 0), (child_head, -1), (child_next, -1),
                                 (cand, 0), (dgoal, 0))
                )
            curve = np.empty(m)
            near = np.empty(len(nodes), dtype=np.int64)
            stack = np.empty(len(nodes), dtype=np.int64)
            n, n_cand = _rrt_extend(nodes, parent, cost, child_head, child_next, n, samples,
                                    boxes, thr, self.step, gamma, gx, gy, goal_r, cand, n_cand,
                                    dgoal, curve, near, stack)
            curves.append(curve)
            done = budget
            if n_cand > 0 or extensions >= self.max_extensions:
                break
            extensions += 1
            budget *= 2
        curve = np.concatenate(curves)
        if n_cand == 0:
            raise NoPathError(
                f"{self.name}: goal not reached in {done} iterations ({n} nodes)"
            )
        cs = cand[:n_cand]
        totals = cost[cs] + dgoal[cs]
        b = int(cs[int(np.argmin(totals))])
        idx = [b]
        while parent[idx[-1]] >= 0:
            idx.append(int(parent[idx[-1]]))
        path = np.vstack([nodes[idx[::-1]], [gx, gy]])
        found = np.isfinite(curve)
        first = int(np.argmax(found))
        info: dict[str, Any] = {
            "iterations": done,
            "extensions": extensions,
            "n_nodes": n,
            "first_solution_iter": first + 1,
            "cost_curve": curve[first:].tolist(),
            "tree_cost": float(totals.min()),
        }
        if self.shortcut:
            path = shortcut_path(path, boxes, self.clearance)
        return _dedupe(path), info
