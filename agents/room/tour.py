"""The pieces of a room tour: the plan record, the free-cell graph, the open TSP and the
stop-and-dwell tour builder shared by the room planners."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix

from disinfect_env.maps import GridMap

__all__ = ["Dwell", "RoomPlan", "grid_graph", "open_tsp"]


@dataclass
class Dwell:
    """Stops of a tour: ``points`` (M, 2), ``seconds`` (M,), ``s`` (M,) arc length on the tour."""

    points: np.ndarray
    seconds: np.ndarray
    s: np.ndarray

    @property
    def total_s(self) -> float:
        return float(np.sum(self.seconds))

    def __len__(self) -> int:
        return len(self.seconds)


@dataclass
class RoomPlan:
    """A whole-room plan.

    Attributes:
        tour: (N, 2) world points, first = start (a single point for the bounds).
        segment_times_s: (N - 1,) driving seconds on each tour segment (dwell excluded).
        dwell: the stops (points, seconds, arc length).
        total_time_s: predicted mission time = driving + dwell (turning in place ignored).
        coverage: predicted share of the reachable faces at the target dose.
        lower_bound_s: the certified lower bound of :class:`LowerBound` on this map
            (``info["bound_parts"]`` its parts; ``info["centre_lp_s"]`` holds the cell-centre
            dwell LP, margin 0, which is not a bound).
        reachable: (T,) bool, the faces that count.
        method, plan_time_s, info: name, planning wall time, method-specific details.
    """

    tour: np.ndarray
    segment_times_s: np.ndarray
    dwell: Dwell
    total_time_s: float
    coverage: float
    lower_bound_s: float
    reachable: np.ndarray
    method: str = ""
    plan_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def path_length(self) -> float:
        d = np.diff(self.tour, axis=0)
        return float(np.sum(np.hypot(d[:, 0], d[:, 1]))) if len(d) else 0.0

    @property
    def executable(self) -> bool:
        return len(self.tour) >= 2 or len(self.dwell) > 0


# ---------------------------------------------------------------------------- graph + TSP
def grid_graph(grid: GridMap, nodes: np.ndarray):
    """Sparse 8-connected graph over the cell centres ``nodes`` (K, 2) (edge 1 or sqrt 2; a
    diagonal needs both side cells free) and the (H, W) map from cells to node indices."""
    idx = np.full(grid.shape, -1, dtype=np.int64)
    cells = np.floor(nodes[:, ::-1]).astype(np.int64)  # (row, col)
    idx[cells[:, 0], cells[:, 1]] = np.arange(len(nodes))
    free = idx >= 0
    rows, cols, wts = [], [], []

    def link(a, b, ok, w):
        rows.append(a[ok])
        cols.append(b[ok])
        wts.append(np.full(int(ok.sum()), w))

    link(idx[:, :-1], idx[:, 1:], free[:, :-1] & free[:, 1:], 1.0)
    link(idx[:-1, :], idx[1:, :], free[:-1, :] & free[1:, :], 1.0)
    occ_free = grid.occupancy == 0
    ok = free[:-1, :-1] & free[1:, 1:] & occ_free[1:, :-1] & occ_free[:-1, 1:]
    link(idx[:-1, :-1], idx[1:, 1:], ok, math.sqrt(2.0))
    ok = free[:-1, 1:] & free[1:, :-1] & occ_free[:-1, :-1] & occ_free[1:, 1:]
    link(idx[:-1, 1:], idx[1:, :-1], ok, math.sqrt(2.0))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    w = np.concatenate(wts)
    n = len(nodes)
    g = coo_matrix((np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                   shape=(n, n)).tocsr()
    return g, idx


def open_tsp(dist: np.ndarray, start: int = 0, improve: int = 0) -> list[int]:
    """Order of all nodes of an open TSP path from ``start`` (OR-Tools routing: a dummy end
    node joined at cost 0 from every node; path-cheapest-arc, then greedy-descent local search,
    or with ``improve > 0`` guided local search stopped after that many solutions; both
    deterministic, no wall-clock limit). Returns a permutation of range(n) beginning with
    ``start``."""
    d = np.asarray(dist, dtype=float)
    n = len(d)
    if d.shape != (n, n) or n == 0:
        raise ValueError(f"dist must be a non-empty square matrix, got shape {d.shape}")
    if not 0 <= start < n:
        raise ValueError(f"start must index a node (0..{n - 1}), got {start}")
    if not np.isfinite(d).all() or d.min() < 0:
        raise ValueError("dist must be finite and >= 0 (every node reachable)")
    if n <= 2:
        return [start] + [i for i in range(n) if i != start]
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    cost = np.zeros((n + 1, n + 1), dtype=np.int64)
    scale = 1000.0
    cost[:n, :n] = np.rint(d * scale).astype(np.int64)
    cost[n, :] = int(d.max() * scale * n + 1)  # never leave the dummy end
    cost[:, n] = 0
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, [int(start)], [n])
    routing = pywrapcp.RoutingModel(manager)
    cb = routing.RegisterTransitMatrix(cost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    meta = routing_enums_pb2.LocalSearchMetaheuristic
    if improve > 0:
        params.local_search_metaheuristic = meta.GUIDED_LOCAL_SEARCH
        params.solution_limit = int(improve)
    else:
        params.local_search_metaheuristic = meta.GREEDY_DESCENT
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise RuntimeError("OR-Tools found no TSP tour")
    order = []
    i = routing.Start(0)
    while not routing.IsEnd(i):
        order.append(manager.IndexToNode(i))
        i = sol.Value(routing.NextVar(i))
    return order


def _chain(pred: np.ndarray, src: int, dst: int) -> list[int]:
    out = [dst]
    while out[-1] != src:
        p = int(pred[out[-1]])
        if p < 0:
            raise RuntimeError("no grid path between two stops")
        out.append(p)
    return out[::-1]


def _simplify(points: np.ndarray) -> np.ndarray:
    """Drop interior points where the polyline goes straight on (keeps the ends)."""
    if len(points) <= 2:
        return points
    keep = [0]
    for i in range(1, len(points) - 1):
        a, b, c = points[keep[-1]], points[i], points[i + 1]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if abs(cross) > 1e-9:
            keep.append(i)
    keep.append(len(points) - 1)
    return points[keep]


def _arc(points: np.ndarray) -> np.ndarray:
    d = np.diff(points, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])


def _stop_tour(stops, t, nodes, order, pred, pts: list, s0: float, v: float):
    """(tour, segment times, Dwell) of a stop-and-dwell tour: ``pts`` (the tour so far, ending
    at the first stop ``nodes[order[0]]``, at arc length ``s0``), then the shortest grid legs
    (``pred`` from the Dijkstra over ``nodes``) through the stops in ``order``, driven at ``v``,
    dwelling ``t[k]`` at each stop (at the first only where t > 0)."""
    first = nodes[order[0]]
    s_acc = s0
    dwell_pts, dwell_t, dwell_s = [], [], []
    if t[first] > 1e-6:
        dwell_pts.append(stops[first])
        dwell_t.append(t[first])
        dwell_s.append(s_acc)
    for a, b in zip(order[:-1], order[1:]):
        leg = _simplify(stops[_chain(pred[a], nodes[a], nodes[b])])
        s_acc += float(_arc(leg)[-1])
        pts.append(leg[1:])
        dwell_pts.append(stops[nodes[b]])
        dwell_t.append(t[nodes[b]])
        dwell_s.append(s_acc)
    tour = np.vstack(pts)
    seg = np.hypot(*np.diff(tour, axis=0).T) / v
    return tour, seg, Dwell(np.array(dwell_pts).reshape(-1, 2), np.array(dwell_t),
                            np.array(dwell_s))

