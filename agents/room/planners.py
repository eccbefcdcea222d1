"""Whole-room disinfection planners: a tour, the time on each piece of it, and dwell stops.

Every planner answers the same question for :class:`disinfect_env.envs.room.DisinfectRoomEnv`:
bring every reachable face (visible from some candidate stop, the free cell centres of the
start's region) to the target UV-C dose, fast. ``make_room_planner(name, seed=..., **kw)``
builds one; ``.plan(grid, start)`` returns a :class:`RoomPlan`.

* ``lower-bound``: the certified bound, the largest of the dwell bound, the radial LP, the
  must-visit tour bound and dwell plus weighted travel (``info["bound_parts"]``, seconds per
  part; proofs in :class:`LowerBound` and :mod:`agents.room.travel`). No collision-free
  trajectory with this lamp and speed limit is faster. Every plan's ``lower_bound_s`` is
  this bound, and its ``plan_time_s`` leaves out the bound's computation
  (``info["lower_bound_time_s"]``).
* ``dwell-bound``: the dwell bound alone, a dwell-only LP with travel ignored, ``min sum
  t_q`` subject to ``sum_q U_j(q) t_q >= H_target`` for every reachable face j, over squares
  q of the free space (``bound_split`` x ``bound_split`` per free cell) with ``U_j(q)`` an
  upper bound of face j's irradiance anywhere in q at least the robot's radius from the
  obstacles (proof in :class:`DwellBound`). The same LP over the cell centres only (the
  first version's bound, ``info["centre_lp_s"]`` of every plan) is not a bound: a lamp
  passing closer to a face than a cell centre gives it more, and a dense dwell plan 0.3 from
  the walls beats it.
* ``conroy``: stop-and-dwell after Conroy, Thierauf, Rule, Krause, Akitaya, Gonczi, Korman
  and Scheutz (Tufts; ICRA 2021, "Robot development and path planning for indoor ultraviolet
  light disinfection"): the dwell LP over
  the candidate stops (cell centres) picks the stops with t > 0 (with the margin), a TSP
  (OR-Tools routing, open path from the start) orders them over shortest-grid-path distances,
  the legs are those shortest 8-connected grid paths (Dijkstra over free cell centres, no corner
  cutting) at v_max, and the robot dwells t_k at each stop. Dose while driving is not counted in
  the plan.
* ``sweep``: a boustrophedon (lawn-mower) route through every reachable cell centre, row by
  row in alternating directions (gaps joined by shortest grid paths), driven at one constant
  speed, then stop-and-dwell (as ``conroy``, from the route's end) for the faces the pass
  leaves short. ``speed_rule="auto"`` (default) takes the speed, from v_max down by factors
  of sqrt 2, with the least predicted pass time plus dwell-LP time; ``"cover"`` is the one
  speed that brings every face the route sees to the target (capped at v_max), no stops:
  the pure sweep, far slower on rooms maps (one barely seen face sets the speed).
* ``csa-room`` (ours): viewpoints that the tour must visit, by default a greedy set cover
  (every reachable face gets a stop from which it reaches the target within
  ``cover_dwell_s`` = 10 s of dwell; ``viewpoints="lp"`` takes the LP's stops instead), the
  same TSP order, every leg planned by the CSA path
  planner (``agents.make_planner(leg_planner)``; a leg whose straight segment is free is
  that segment, every planner's optimum), the whole tour smoothed by the segmented
  B-spline, and the speed along it set by the dose-optimal LP of :mod:`agents.execution.dose_speed`
  (it may slow down or dwell anywhere), so the dose gathered while driving counts.
  The defaults (``cover_dwell_s``, ``margin``, no TSP local search, no pruning of viewpoints
  that a v_max pass makes redundant) were chosen on generated ``rooms`` and ``random_blocks``
  maps, never the bench maps; the README's room section gives the tuning runs.

Predicted times ignore turning in place (the polyline tours of ``conroy`` and ``sweep`` turn
at every corner); ``experiments.room.execute_room`` measures them in physics.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import OrderedDict
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from agents.execution.dose_speed import (
    dose_optimal_profile,
    irradiance_matrix,
    min_time_lp,
    point_irradiance_matrix,
)
from agents.execution.smoothing import SmoothingConfig, smooth_path
from agents.room.bound import bound_regions, region_irradiance_bound
from agents.room.tour import (
    Dwell,
    RoomPlan,
    _arc,
    _chain,
    _simplify,
    _stop_tour,
    grid_graph,
    open_tsp,
)
from agents.room.travel import Geodesic, must_visit_bound, radial_bound, weighted_travel_bound
from disinfect_env.checks import check_int, check_positive, check_real
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.geometry import polyline_free
from disinfect_env.maps import GridMap

__all__ = [
    "RoomPlanner",
    "LowerBound",
    "DwellBound",
    "Conroy",
    "Sweep",
    "CsaRoom",
    "make_room_planner",
    "room_planner_names",
    "top_up_plan",
]


_BOUND_CACHE: OrderedDict = OrderedDict()  # (part, map, start, radius, split, lamp) -> bound


def _cache_put(key, value) -> None:
    _BOUND_CACHE[key] = value
    while len(_BOUND_CACHE) > 16:
        _BOUND_CACHE.popitem(last=False)


def _travel_parts(p: dict[str, Any], dwell: float, robot_radius_m: float,
                  dose_step_s: float) -> dict[str, float]:
    """Every part of the certified bound (seconds): dwell, radial, must_visit,
    weighted_travel."""
    grid = p["grid"]
    sq, _ = p["lb_regions"]
    U = p["lb_U"]
    req = np.where(p["reachable"], p["target"], 0.0)
    geo = Geodesic(grid.boxes, robot_radius_m / grid.cell_size)
    dist = geo.point_to_squares(p["start"], sq)
    radial = radial_bound(U, req, dist, p["v"], dose_step_s)
    b0, _ = must_visit_bound(U, req, sq, p["start"], geo, p["v"], lo=dwell)
    b1, _ = weighted_travel_bound(U, req, sq, p["start"], geo, p["v"], dose_step_s,
                                  lo=max(dwell, radial, b0))
    return {"dwell": dwell, "radial": radial, "must_visit": b0, "weighted_travel": b1}


# ---------------------------------------------------------------------------- planners
class RoomPlanner:
    """Shared set-up of the room planners (keyword arguments are validated by name)."""

    name = ""
    _PARAMS: dict[str, Any] = {}
    _COMMON = {
        "clearance": 0.4,
        "uv": None,
        "v_max": 0.5,
        "a_max": 1.0,
        "robot_radius": 0.3,
        "margin": 0.02,
        "tsp_improve": 0,
        "bound_split": 4,
        "dose_step_s": 0.025,
    }

    def __init__(self, seed: int | None = None, **kw: Any) -> None:
        valid = {**self._COMMON, **self._PARAMS}
        unknown = [k for k in kw if k not in valid]
        if unknown:
            raise TypeError(
                f"room planner {self.name!r} got unknown parameter(s) "
                f"{', '.join(map(repr, unknown))}; valid: {', '.join(valid)}"
            )
        self.seed = seed
        self.params = {**valid, **kw}
        uv = self.params["uv"]
        if uv is None:
            uv = UVConfig()
        elif isinstance(uv, dict):
            uv = UVConfig(**uv)
        if not isinstance(uv, UVConfig):
            raise TypeError(f"uv must be a UVConfig, a dict or None, got {type(uv).__name__}")
        self.uv = uv
        for k in ("v_max", "a_max"):
            check_positive(k, self.params[k])
        check_int("bound_split", self.params["bound_split"], 1, 8)
        # the env's physics step: the travel parts of the bound are valid for any value at
        # least that step (a larger one only loosens them), so it must be > 0
        check_real("dose_step_s", self.params["dose_step_s"], 0.0, 10.0, lo_open=True)
        check_real("margin", self.params["margin"], 0.0, 1.0, hi_open=True)

    # -------------------------------------------------------------- shared problem
    def _setup(self, grid: GridMap, start) -> dict[str, Any]:
        if not isinstance(grid, GridMap):
            raise TypeError(f"grid must be a GridMap, got {type(grid).__name__}")
        if start is None:
            start = grid.start
        if start is None:
            raise ValueError("start is required (the map has none)")
        start = (float(start[0]), float(start[1]))
        grid.check_point(start, "start", clearance=float(self.params["clearance"]))
        from disinfect_env.envs.room import candidate_stops  # (no env import for `import agents`)

        radius = float(self.params["robot_radius"]) / grid.cell_size
        dm = DoseModel(grid, self.uv, SprayConfig())
        stops = candidate_stops(grid, start, radius)
        G = point_irradiance_matrix(dm, stops).tocsr()  # (T, K)
        reachable = np.asarray(G.sum(axis=1)).ravel() > 0
        if not reachable.any():
            raise ValueError("nothing to disinfect: no face is visible from the start's region")
        cs = float(grid.cell_size)
        return {
            "grid": grid, "start": start, "dm": dm, "stops": stops, "G": G,
            "reachable": reachable, "v": float(self.params["v_max"]) / cs,
            "a": float(self.params["a_max"]) / cs, "target": float(self.uv.target_dose),
        }

    def _dwell_lp(self, p: dict[str, Any], margin: float) -> np.ndarray:
        req = np.where(p["reachable"], p["target"] * (1.0 + margin), 0.0)
        t, info = min_time_lp(p["G"], np.zeros(p["G"].shape[1]), req)
        p["lp_info"] = info
        return t

    def _centre_lp(self, p: dict[str, Any]) -> float:
        """The dwell-only LP over the candidate stops (cell centres), margin 0."""
        if "centre_lp" not in p:
            t = self._dwell_lp(p, 0.0)
            p["centre_lp"] = float(t.sum())
            p["centre_t"] = t
        return p["centre_lp"]

    def _bound_key(self, p: dict[str, Any]) -> tuple:
        grid = p["grid"]
        return (hashlib.sha256(np.ascontiguousarray(grid.occupancy).tobytes()).hexdigest(),
                grid.shape, float(grid.cell_size), p["start"],
                float(self.params["robot_radius"]) / grid.cell_size,
                int(self.params["bound_split"]), repr(self.uv))

    def _dwell_bound(self, p: dict[str, Any]) -> float:
        """The dwell bound: the dwell-only LP over squares of free space with the irradiance
        bounded from above on each square (:class:`DwellBound`'s docstring)."""
        if "dwell_lb" not in p:
            t0 = time.perf_counter()
            grid = p["grid"]
            radius = float(self.params["robot_radius"]) / grid.cell_size
            split = int(self.params["bound_split"])
            key = ("dwell", *self._bound_key(p))
            hit = _BOUND_CACHE.get(key)
            if hit is None:
                sq = bound_regions(grid, p["start"], radius, split)
                U = region_irradiance_bound(p["dm"], sq, radius).tocsr()
                req = np.where(p["reachable"], p["target"], 0.0)
                t, _ = min_time_lp(U, np.zeros(U.shape[1]), req)
                hit = (float(t.sum()) * (1.0 - 1e-6), sq, t, U)
                _cache_put(key, hit)
            p["dwell_lb"] = hit[0]
            p["lb_regions"] = (hit[1], hit[2])
            p["lb_U"] = hit[3]
            p["dwell_lb_time_s"] = time.perf_counter() - t0
        return p["dwell_lb"]

    def _lower_bound(self, p: dict[str, Any]) -> float:
        """The certified bound: the largest of its parts (:class:`LowerBound`'s docstring);
        ``p["bound_parts"]`` holds them (seconds)."""
        if "lb" not in p:
            t0 = time.perf_counter()
            dwell = self._dwell_bound(p)
            key = ("best", float(self.params["v_max"]), float(self.params["dose_step_s"]),
                   *self._bound_key(p))
            hit = _BOUND_CACHE.get(key)
            if hit is None:
                hit = _travel_parts(p, dwell, float(self.params["robot_radius"]),
                                    float(self.params["dose_step_s"]))
                _cache_put(key, hit)
            p["bound_parts"] = dict(hit)
            p["lb"] = max(hit.values())
            p["lb_time_s"] = time.perf_counter() - t0
        return p["lb"]

    def _ordered_stops(self, p: dict[str, Any], t: np.ndarray, eps: float = 1e-6):
        """Stops with t > eps, in open-TSP order from the start, with leg paths."""
        stops = p["stops"]
        sel = np.flatnonzero(t > eps)
        g, idx = grid_graph(p["grid"], stops)
        s_cell = p["grid"].cell_of(p["start"])
        s_node = int(idx[s_cell])
        nodes = [s_node] + [int(k) for k in sel if k != s_node]
        dist, pred = dijkstra(g, directed=False, indices=nodes, return_predecessors=True)
        sub = dist[:, nodes]
        order = open_tsp(sub, 0, improve=int(self.params["tsp_improve"]))
        return nodes, order, sub, pred, g, idx

    def plan(self, grid: GridMap, start=None) -> RoomPlan:
        t0 = time.perf_counter()
        p = self._setup(grid, start)
        out = self._plan(p)
        out.plan_time_s = time.perf_counter() - t0
        if not self.name.endswith("bound"):
            # the bound is measured, not planned with: its seconds are not planning time
            out.plan_time_s -= float(p.get("lb_time_s") or 0.0)
        if "bound_parts" in p:
            out.info.setdefault("bound_parts", dict(p["bound_parts"]))
        out.method = self.name
        out.reachable = p["reachable"]
        out.info.setdefault("n_candidates", int(len(p["stops"])))
        out.info.setdefault("n_reachable", int(p["reachable"].sum()))
        out.info.setdefault("n_faces", int(len(p["reachable"])))
        out.info.setdefault("centre_lp_s", self._centre_lp(p))
        out.info.setdefault("lower_bound_time_s", p.get("lb_time_s"))
        return out

    def _plan(self, p: dict[str, Any]) -> RoomPlan:  # pragma: no cover - abstract
        raise NotImplementedError


class DwellBound(RoomPlanner):
    """The dwell bound: no collision-free trajectory with this lamp covers the room faster.

    A dwell-only LP with travel ignored, over regions instead of points: the robot's centre
    stays in the squares of :func:`bound_regions` (the free cells of its region, each cut
    into ``bound_split`` x ``bound_split`` squares, at least the robot's radius from every
    obstacle) and ``U[j, q]`` bounds face j's irradiance from above everywhere in square q
    (:func:`region_irradiance_bound`). A trajectory that spends ``tau_q`` seconds in square q
    (each instant counted in one square; the env integrates the dose per physics step, each
    step's position in some square) gives face j at most ``sum_q U[j, q] tau_q``; covering
    every reachable face needs that to reach H_target, so ``tau`` is feasible for ``min
    sum_q tau_q s.t. U tau >= H_target`` and the trajectory's time ``sum_q tau_q`` is at
    least the LP's optimum (taken 1e-6 below HiGHS's, its tolerance). Moving or dwelling,
    near a wall or not, nothing escapes the bound; driving between squares only adds time.

    The first version's bound was the same LP over the cell centres (``info["centre_lp_s"]``).
    That is a bound only for a lamp that dwells at cell centres: a lamp that passes closer to
    a face than a cell centre (down to the robot's radius) gives it more irradiance than any
    centre can, so a real tour could in principle beat it. It is still reported beside the
    true bound; the true bound is lower (its squares reach closer to the faces and occlusion
    is only credited when it is certain).
    """

    name = "dwell-bound"

    def _bound(self, p) -> float:
        return self._dwell_bound(p)

    def _plan(self, p):
        lb = self._bound(p)
        sq, t = p["lb_regions"]
        sel = np.flatnonzero(t > 1e-6)
        centres = 0.5 * (sq[sel, :2] + sq[sel, 2:])
        start = np.array([p["start"]])
        return RoomPlan(
            tour=start, segment_times_s=np.zeros(0),
            dwell=Dwell(centres, t[sel], np.zeros(len(sel))),
            total_time_s=lb, coverage=1.0, lower_bound_s=self._lower_bound(p),
            reachable=p["reachable"],
            info={"n_stops": int(len(sel)), "executable": False, "n_regions": int(len(sq)),
                  "dwell_lp_stops": "the dwell LP's squares (travel ignored)"},
        )


class LowerBound(DwellBound):
    """The certified bound: the largest of the dwell bound and two bounds that charge for
    travel. No collision-free trajectory of this robot and lamp (speed <= ``v_max``, dose
    added per ``dose_step_s`` physics step at the step's position) covers every reachable
    face in less time. ``info["bound_parts"]`` gives each part in seconds:

    * ``dwell``: the dwell bound (:class:`DwellBound`, also the planner ``dwell-bound``).
    * ``radial``: the dwell LP with the time spent at geodesic distance >= rho from the start
      capped at ``T - rho / v_max + dose_step_s`` for 24 levels rho, minimising T
      (:func:`agents.room.travel.radial_bound`, proof there): the robot cannot be rho away
      before rho / v_max.
    * ``must_visit`` (B0): a T is infeasible when the shortest path from the start through
      one point of each face's set ``{squares with U[j, q] >= H / T}`` (12 faces chosen
      farthest-first, exact Held-Karp over lower bounds of the set-to-set geodesic
      distances) is longer than ``v_max T``; the largest such T found by bisection
      (:func:`agents.room.travel.must_visit_bound`, proof there).
    * ``weighted_travel`` (B1): the dwell LP's dual weights mu (``phi = U^T mu <= 1``) turn
      any trajectory's time into ``sum mu H + integral (1 - phi) dt``; the second term is at
      least the must-visit tour's length, priced by ``1 - phi`` level by level (travel
      inside ``{phi >= 1 - lam}`` free), over v_max. A T is infeasible when that sum exceeds
      it; the largest such T over 3, 4, 6 and 8 faces
      (:func:`agents.room.travel.weighted_travel_bound`, proof there).

    The geodesic lower bounds (:class:`agents.room.travel.Geodesic`) go round the obstacle
    boxes dilated by r / sqrt 2 through their corners' visibility graph; a straight piece is
    ruled out only where one box provably meets it. Every relaxation is on the safe side:
    distances underestimated, irradiance overestimated, constraints dropped. The bound's
    dwell stops (``dwell``, not executable) are the dwell LP's.
    """

    name = "lower-bound"

    def _bound(self, p) -> float:
        return self._lower_bound(p)


class Conroy(RoomPlanner):
    name = "conroy"

    def _plan(self, p):
        lb = self._lower_bound(p)
        t = self._dwell_lp(p, float(self.params["margin"]))
        nodes, order, _, pred, _, _ = self._ordered_stops(p, t)
        stops = p["stops"]
        tour, seg, dwell = _stop_tour(stops, t, nodes, order, pred,
                                      [stops[nodes[order[0]]][None]], 0.0, p["v"])
        return RoomPlan(
            tour=tour, segment_times_s=seg, dwell=dwell,
            total_time_s=float(seg.sum() + dwell.total_s), coverage=1.0, lower_bound_s=lb,
            reachable=p["reachable"],
            info={"n_stops": len(dwell), "travel_time_s": float(seg.sum()),
                  "dwell_time_s": dwell.total_s},
        )


class Sweep(RoomPlanner):
    name = "sweep"
    _PARAMS = {"segment_length": 0.1, "speed_rule": "auto"}

    def _plan(self, p):
        lb = self._lower_bound(p)
        stops = p["stops"]
        g, idx = grid_graph(p["grid"], stops)
        cells = np.floor(stops[:, ::-1]).astype(np.int64)
        # boustrophedon order: rows bottom-up, alternating direction
        key = np.where(cells[:, 0] % 2 == 0, cells[:, 1], -cells[:, 1])
        order = np.lexsort((key, cells[:, 0]))
        s_node = int(idx[p["grid"].cell_of(p["start"])])
        # start at the start cell's place in the sweep, sweep on, then come back for the rest
        k0 = int(np.flatnonzero(order == s_node)[0])
        seq = np.concatenate([order[k0:], order[:k0][::-1]])
        pts = [stops[seq[0]][None]]
        for a, b in zip(seq[:-1], seq[1:]):
            if abs(stops[a] - stops[b]).max() <= 1.0 and g[a, b] > 0:
                pts.append(stops[b][None])
                continue
            _, pred = dijkstra(g, directed=False, indices=int(a), return_predecessors=True)
            pts.append(stops[_chain(pred, int(a), int(b))][1:])
        tour = _simplify(np.vstack(pts))
        # the pass: one constant speed along the whole route
        from agents.execution.dose_speed import segment_boundaries

        sb, bpts = segment_boundaries(tour, None, float(self.params["segment_length"]))
        A = irradiance_matrix(p["dm"], bpts).tocsr()
        dose_vmax = A @ (np.diff(sb) / p["v"])
        need = p["target"] * (1.0 + float(self.params["margin"]))
        reach = p["reachable"]
        seen = reach & (dose_vmax > 0)
        length = float(_arc(tour)[-1])
        rule = self.params["speed_rule"]
        if rule not in ("auto", "cover"):
            raise ValueError(f"speed_rule must be 'auto' or 'cover', got {rule!r}")
        v_cover = p["v"] * min(1.0, float(np.min(dose_vmax[seen] / need)) if seen.any() else 1.0)
        if rule == "cover":
            v = v_cover
        else:
            # fastest predicted mission over a geometric grid of speeds: the pass plus the
            # dwell LP (travel ignored) for what the pass leaves short
            best = None
            for k in range(0, 13):
                vk = max(p["v"] * 2.0 ** (-k / 2.0), v_cover)
                short = reach & (dose_vmax * (p["v"] / vk) < need * (1 - 1e-6))
                extra = 0.0
                if short.any():
                    req = np.where(short, need - dose_vmax * (p["v"] / vk), 0.0)
                    extra = float(min_time_lp(p["G"], np.zeros(p["G"].shape[1]), req)[0].sum())
                cand = length / vk + extra
                if best is None or cand < best[0] - 1e-9:
                    best = (cand, vk)
                if vk <= v_cover:
                    break
            v = best[1]
        seg = np.hypot(*np.diff(tour, axis=0).T) / v
        dose = dose_vmax * (p["v"] / v)
        # (deficits below 1e-6 of the need are rounding, and would make the LP ill-posed)
        short = np.flatnonzero(reach & (dose < need * (1 - 1e-6)))
        dwell = Dwell(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
        n_pass = len(tour)
        if len(short):
            tail = top_up_plan(p["grid"], tour[-1], p["dm"], short, need - dose[short],
                               stops, v_max=p["v"], clearance=float(self.params["clearance"]),
                               tsp_improve=int(self.params["tsp_improve"]))
            t_pts = tail.tour
            gap = np.hypot(*(t_pts[0] - tour[-1]))
            if gap < 1e-9:
                t_pts, t_seg = t_pts[1:], tail.segment_times_s
            else:
                t_seg = np.concatenate([[gap / p["v"]], tail.segment_times_s])
            dwell = Dwell(tail.dwell.points, tail.dwell.seconds,
                          tail.dwell.s + length + (gap if gap >= 1e-9 else 0.0))
            if len(t_pts):
                tour = np.vstack([tour, t_pts])
                seg = np.concatenate([seg, t_seg])
            dose = dose + tail_dose(p["G"], p["stops"], tail)
        cov = float(np.mean(dose[reach] >= p["target"] * (1 - 1e-9)))
        return RoomPlan(
            tour=tour, segment_times_s=seg, dwell=dwell,
            total_time_s=float(seg.sum() + dwell.total_s), coverage=cov, lower_bound_s=lb,
            reachable=reach,
            info={"speed_mps": v * p["grid"].cell_size, "speed_rule": rule,
                  "pass_time_s": float(seg[:n_pass - 1].sum()), "n_stops": len(dwell),
                  "cover_speed_mps": v_cover * p["grid"].cell_size,
                  "unseen_reachable": np.flatnonzero(reach & ~seen).tolist()},
        )


def tail_dose(G, stops: np.ndarray, plan: RoomPlan) -> np.ndarray:
    """Dose (per face) of a plan's dwell stops alone (stops that are candidate points)."""
    out = np.zeros(G.shape[0])
    for pt, sec in zip(plan.dwell.points, plan.dwell.seconds):
        k = int(np.argmin(np.hypot(stops[:, 0] - pt[0], stops[:, 1] - pt[1])))
        out += np.asarray(G[:, k].toarray()).ravel() * float(sec)
    return out


def greedy_cover(G, reachable: np.ndarray, target: float, dwell_s: float) -> np.ndarray:
    """Stops (column indices of G, (T, K) irradiance) picked greedily so that every reachable
    face has a picked stop that alone brings it to ``target`` within ``dwell_s`` seconds (or,
    for a face that no stop can, its brightest stop). Ties go to the lowest index."""
    G = G.tocsc()
    good = (G >= target / dwell_s).tocsc().astype(np.int8)
    good = good[np.flatnonzero(reachable)]
    left = np.ones(good.shape[0], dtype=bool)
    rowwise = good.tocsr()
    can = np.asarray(rowwise.sum(axis=1)).ravel() > 0
    picked: list[int] = []
    left &= can
    while left.any():
        counts = np.asarray(good[left].sum(axis=0)).ravel()
        k = int(np.argmax(counts))
        picked.append(k)
        left &= ~(rowwise[:, k].toarray().ravel() > 0)
    rows = np.flatnonzero(reachable)[~can]
    if len(rows):
        best = np.asarray(G[rows].argmax(axis=1)).ravel()
        picked.extend(int(b) for b in best)
    return np.array(sorted(set(picked)), dtype=np.int64)


class CsaRoom(RoomPlanner):
    name = "csa-room"
    _PARAMS = {"leg_planner": "csa", "leg_params": None, "segment_length": 0.1,
               "kmax": 1.0, "c": 0.5, "dwell_ratio": 0.1, "viewpoints": "cover",
               "cover_dwell_s": 10.0, "proxy_planner": "theta*", "margin": 0.05}

    def _viewpoint_weights(self, p, tau: float) -> np.ndarray:
        w = np.zeros(len(p["stops"]))
        w[greedy_cover(p["G"], p["reachable"], p["target"], tau)] = 1.0
        return w

    def _plan(self, p):
        lb = self._lower_bound(p)
        mode = self.params["viewpoints"]
        if mode == "lp":
            candidates = [("lp", self._dwell_lp(p, float(self.params["margin"])))]
        elif mode == "cover":
            taus = self.params["cover_dwell_s"]
            taus = [taus] if isinstance(taus, int | float) else list(taus)
            if not taus or any(not (isinstance(x, int | float) and x > 0) for x in taus):
                raise ValueError(f"cover_dwell_s must be > 0 (or a list of them), got {taus!r}")
            candidates = [(float(x), self._viewpoint_weights(p, float(x))) for x in taus]
        else:
            raise ValueError(f"viewpoints must be 'cover' or 'lp', got {mode!r}")
        trials = []
        if len(candidates) > 1:
            # pick the viewpoint set by the predicted time of a quick proxy tour
            for key, w in candidates:
                plan = self._tour(p, w, str(self.params["proxy_planner"]), lb)
                trials.append((plan.total_time_s, key, w))
            trials.sort(key=lambda x: (x[0], str(x[1])))
            key, w = trials[0][1], trials[0][2]
        else:
            key, w = candidates[0]
        out = self._tour(p, w, str(self.params["leg_planner"]), lb)
        out.info["viewpoint_rule"] = key
        out.info["proxy_times_s"] = {str(k): float(t) for t, k, _ in trials}
        return out

    def _tour(self, p, t, leg_planner: str, lb: float) -> RoomPlan:
        from agents.base import NoPathError, make_planner

        nodes, order, _, pred, _, _ = self._ordered_stops(p, t)
        stops = p["stops"]
        grid = p["grid"]
        leg_kw = dict(self.params["leg_params"] or {}) if leg_planner == self.params[
            "leg_planner"] else {}
        planner = make_planner(leg_planner, seed=self.seed,
                               clearance=float(self.params["clearance"]), **leg_kw)
        pts = [stops[nodes[order[0]]][None]]
        evals = 0
        fallback = 0
        for a, b in zip(order[:-1], order[1:]):
            pa, pb = stops[nodes[a]], stops[nodes[b]]
            if polyline_free(np.array([pa, pb]), grid.boxes, float(self.params["clearance"])):
                pts.append(pb[None])  # a straight free leg is every planner's optimum
                continue
            try:
                res = planner.plan(grid, start=tuple(pa), goal=tuple(pb))
                leg = np.asarray(res.waypoints, dtype=float)
                evals += int(res.info.get("evaluations", 0) or 0)
            except NoPathError:
                leg = _simplify(stops[_chain(pred[a], nodes[a], nodes[b])])
                fallback += 1
            pts.append(leg[1:])
        poly = np.vstack(pts)
        if len(poly) < 2:
            poly = np.vstack([poly, poly + [[1e-3, 0.0]]])
        # a little extra clearance: the LP's 0.1-unit chords cut the curves' insides
        sc = SmoothingConfig(kmax=float(self.params["kmax"]), c=float(self.params["c"]),
                             clearance=float(self.params["clearance"]) + 0.01)
        path = smooth_path(poly, sc, boxes=grid.boxes)
        sp = dose_optimal_profile(
            path, p["dm"], v_max=p["v"], a_max=p["a"], mode="min-time",
            segment_length=float(self.params["segment_length"]),
            margin=float(self.params["margin"]), dwell_ratio=float(self.params["dwell_ratio"]),
        )
        k = np.flatnonzero(sp.dwell_s > 0)
        # a stop at its segment's chord midpoint (where the speed plan's dose columns sample
        # the segment), with its arc length on the tour polyline: the tour is sp.points and
        # the tracker stops by that polyline's arc, whose chords are shorter than sp.s's
        # spline arcs (by sp.s the stops drifted up to 1 m along a 400 m tour)
        s_poly = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(sp.points, axis=0).T))])
        dwell = Dwell(0.5 * (sp.points[k] + sp.points[k + 1]), sp.dwell_s[k],
                      0.5 * (s_poly[k] + s_poly[k + 1]))
        seg = sp.lengths / sp.move_speed
        reach = p["reachable"]
        cov = float(np.mean(sp.dose[reach] >= p["target"] * (1 - 1e-9)))
        return RoomPlan(
            tour=sp.points, segment_times_s=seg, dwell=dwell, total_time_s=sp.total_time_s,
            coverage=cov, lower_bound_s=lb, reachable=reach,
            info={"n_viewpoints": int(len(nodes)), "travel_time_s": float(seg.sum()),
                  "leg_planner": leg_planner,
                  "dwell_time_s": dwell.total_s, "evaluations": evals,
                  "leg_fallbacks": fallback, "max_curvature": path.max_curvature,
                  "unseen_reachable": np.flatnonzero(reach & ~sp.visible).tolist(),
                  "lp_solve_time_s": sp.info.get("solve_time_s")},
        )


def top_up_plan(grid: GridMap, position, dose_model, faces, deficit, stops: np.ndarray, *,
                v_max: float, clearance: float = 0.4, tsp_improve: int = 0) -> RoomPlan:
    """A short stop-and-dwell tour that gives ``faces`` the extra dose ``deficit`` (J/m^2).

    The closed-loop top-up of :func:`experiments.room.execute_room`: after a tour is driven,
    the faces still below the target (measured, so tracking error included) get it here. Same
    rule as ``conroy`` on the few faces left: the dwell LP ``min sum t_k`` s.t. ``sum_k E_j(p_k)
    t_k >= deficit_j`` over the candidate ``stops`` (cell centres), the stops with t > 0 in
    open-TSP order from the candidate nearest to ``position``, shortest grid legs at ``v_max``
    (world units per second). The tour starts at ``position`` (the robot) unless it is within
    0.05 of that first candidate; a straight first leg needs to be free at ``clearance``, else
    the nearest candidate with a free segment is used.
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1)
    need = np.asarray(deficit, dtype=float).reshape(-1)
    if faces.shape != need.shape or not len(faces):
        raise ValueError("faces and deficit must be non-empty and of the same length")
    if not np.isfinite(need).all() or need.min() <= 0:
        raise ValueError("deficit must be finite and > 0")
    stops = np.asarray(stops, dtype=float).reshape(-1, 2)
    pos = np.asarray(position, dtype=float).reshape(-1)[:2]
    G = point_irradiance_matrix(dose_model, stops).tocsr()[faces]
    t, _ = min_time_lp(G, np.zeros(len(stops)), need)
    # the first node: the nearest candidate joined to the robot by a free segment
    d = np.hypot(stops[:, 0] - pos[0], stops[:, 1] - pos[1])
    first = None
    for k in np.argsort(d, kind="stable")[:16]:
        if d[k] < 0.05 or polyline_free(np.array([pos, stops[k]]), grid.boxes, clearance):
            first = int(k)
            break
    if first is None:
        first = int(np.argmin(d))
    g, _ = grid_graph(grid, stops)
    sel = [int(k) for k in np.flatnonzero(t > 1e-6) if k != first]
    nodes = [first] + sel
    dist, pred = dijkstra(g, directed=False, indices=nodes, return_predecessors=True)
    order = open_tsp(dist[:, nodes], 0, improve=int(tsp_improve))
    pts = [pos[None]] if d[first] >= 0.05 else []
    pts.append(stops[first][None])
    s0 = float(d[first]) if d[first] >= 0.05 else 0.0
    tour, seg, dwell = _stop_tour(stops, t, nodes, order, pred, pts, s0, float(v_max))
    return RoomPlan(
        tour=tour, segment_times_s=seg, dwell=dwell,
        total_time_s=float(seg.sum() + dwell.total_s), coverage=1.0, lower_bound_s=math.nan,
        reachable=np.zeros(0, dtype=bool), method="top-up",
        info={"n_stops": len(dwell), "faces": faces.tolist()},
    )


_ROOM_PLANNERS: dict[str, type[RoomPlanner]] = {
    "conroy": Conroy,
    "sweep": Sweep,
    "csa-room": CsaRoom,
    "lower-bound": LowerBound,
    "dwell-bound": DwellBound,
}


def room_planner_names() -> list[str]:
    """Names accepted by :func:`make_room_planner`."""
    return list(_ROOM_PLANNERS)


def make_room_planner(name: str, seed: int | None = None, **kw: Any) -> RoomPlanner:
    """Build a room planner by name; unknown keywords are a TypeError."""
    if name not in _ROOM_PLANNERS:
        raise ValueError(f"unknown room planner {name!r}; known: {', '.join(_ROOM_PLANNERS)}")
    return _ROOM_PLANNERS[name](seed=seed, **kw)

