"""Particle swarm path planners: basic PSO, NLI-PSO and SA-PSO (paper Sec. 4.1, Table 1).

The paper compares its cuckoo search against the three PSO variants of its reference [10]
(Nie et al.); that reference is not at hand, so these are the standard published forms of
the classic PSO path-planning formulation, with no local search (unlike the CSA's Dijkstra
step), so Table 1 compares like with like.

Encoding and fitness
--------------------
A particle is ``D`` waypoints in continuous map coordinates, ``x in [0, W] x [0, H]``
(``2 D`` dimensions). For evaluation each waypoint is snapped to a free cell centre (the
centre of its cell, or of the nearest usable cell when that one is blocked; docs/design.md: grid
planners put their waypoints at free cell centres; with ``clearance > 0`` only centres farther
than the clearance from every obstacle are usable). With ``P = S, c_1 .. c_D, T`` the
fitness to minimise is

    f(x) = sum_i |P_{i+1} - P_i|  +  penalty * sum_{i : P_i P_{i+1} collides} (1 + l_i)

with ``l_i`` the length of segment i inside obstacles (Liang-Barsky clipping against the
disjoint obstacle boxes): path length (paper Eq. 2) plus the usual exterior penalty, whose
penetration part gives the swarm a slope out of the obstacles (a count alone is flat;
tried: more failures). ``penalty`` defaults to ``W + H`` world units. Collision is the exact
geometry rule (:func:`disinfect_env.geometry.segment_distances`), cached per directed pair of
nodes; all particles are evaluated at once.

Swarm update (Kennedy & Eberhart 1995; Shi & Eberhart 1998 inertia form), per dimension:

    v <- w(t) v + c1 r1 (p_i - x) + c2 r2 (g - x),    r1, r2 ~ U(0, 1)
    v <- clip(v, -v_max, v_max),  v_max = v_max_frac * (W, H)
    x <- x + v   (clipped to the map; the velocity component that left it is zeroed)

* ``pso``: constant inertia ``w = 0.729`` and ``c1 = c2 = 1.49445``, the values equivalent
  to Clerc & Kennedy's (2002) constriction factor (chi = 0.7298 with phi = 4.1).
* ``nli-pso``: nonlinearly decreasing inertia (Chatterjee & Siarry 2006),
  ``w(t) = w_min + (w_max - w_min) * (1 - t / T)^k`` with ``w_max = 0.9``, ``w_min = 0.4``,
  ``k = 1.2`` and ``t = 0 .. T-1`` the iteration; the same ``c1 = c2 = 1.49445``.
* ``sa-pso``: the common SA-PSO hybrid, simulated annealing (Kirkpatrick et al. 1983) in
  the choice of the social attractor. Each iteration draws one personal best ``p_j`` by
  roulette with Boltzmann weights ``exp(-(f(p_j) - f(g)) / T_t)`` and every particle uses it in
  place of ``g`` in the velocity update (constant ``w = 0.729``, ``c1 = c2 = 1.49445``, i.e.
  the constriction form ``chi = 0.7298``, ``c = 2.05``); at high temperature any personal best
  can lead the swarm (escaping the gbest basin), as ``T`` falls the choice concentrates on the
  best. Geometric cooling ``T_{t+1} = cooling * T_t`` (``cooling = 0.95``), initial temperature
  ``T_0 = f(g_0) / ln 5`` (g_0 = best initial particle) unless ``t0`` is given. Personal and
  global bests are greedy (elitist). (A Metropolis rule on the personal-best updates was tried
  too: on paper20 and rooms30 it came out worse than basic PSO, 20 seeds.)

Initial positions: a fraction ``init_line_frac = 0.2`` of the particles put their waypoints
evenly on the segment S-T plus Gaussian noise of ``init_sigma = 0.05`` map diagonals, the
rest uniformly on the map (seeding part of a swarm near the straight line is a common PSO
path-planning initialisation); each particle's waypoints are then ordered by their
projection on the S-T axis. Initial velocities are uniform in ``[-v_max, v_max]``.
Default ``D = 4`` (with line seeding, fewer waypoints gave shorter paths and fewer failures
than 6 or 8 on paper20, rooms30 and small random maps; the restarts add waypoints).

Post-processing and failure
---------------------------
The best particle's snapped path loses its repeated consecutive points (a waypoint snapped
onto the start, the goal or its neighbour's cell). If it still collides, the swarm is
restarted from scratch (fresh particles from the same generator) with ``ceil(growth * D)``
waypoints (``growth = 1.5``), at most ``restarts = 3`` times; if every run ends colliding,
:class:`~agents.base.NoPathError` (an honest failure to find a path: PSO is not complete).
A query with no path at all (``grid.is_reachable`` is False, exact for clearance < 0.5) is a
NoPathError at once. A colliding path is never returned.

``info``: ``convergence`` (best fitness after each iteration of the final run; the first
entry is the initial swarm), ``n_evals`` (fitness evaluations, all runs), ``runs``,
``n_waypoints`` (D of the final run), ``best_fitness``, ``collisions`` (colliding segments of
the final best; 0 on success).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from agents.base import BasePlanner, NoPathError, register
from disinfect_env.checks import check_int, check_real
from disinfect_env.geometry import points_distance, segments_free_nb
from disinfect_env.maps import GridMap, Point

__all__ = ["AnnealedRoulette", "ConstantInertia", "GlobalBest", "NLIPSOPlanner",
           "NonlinearInertia", "PSODLSPlanner", "PSOPlanner", "SAPSOPlanner", "SwarmPlanner"]

_DENSE_CACHE_MAX = 3000  # nodes; above this the segment cache is a dict


def _penetration(p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Length of each segment p0[i] -> p1[i] inside the (disjoint) boxes, (S,).

    Liang-Barsky clipping of the segment against each box; the merged obstacle rectangles and
    the border walls do not overlap, so the per-box lengths add up.
    """
    out = np.zeros(len(p0))
    step = max(1, (1 << 20) // max(len(boxes), 1))
    for i in range(0, len(p0), step):
        a = p0[i:i + step, None, :]
        d = (p1 - p0)[i:i + step, None, :]
        lo = boxes[None, :, :2]
        hi = boxes[None, :, 2:]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - a) / d
            t2 = (hi - a) / d
        flat = d == 0.0
        inside = (a >= lo) & (a <= hi)
        tlo = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
        thi = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        t_in = np.maximum(np.maximum(tlo[..., 0], tlo[..., 1]), 0.0)
        t_out = np.minimum(np.minimum(thi[..., 0], thi[..., 1]), 1.0)
        frac = np.maximum(t_out - t_in, 0.0).sum(axis=1)
        out[i:i + step] = frac * np.hypot(d[:, 0, 0], d[:, 0, 1])
    return out


class _Problem:
    """Usable cell centres, the snapping table and the cached segment costs of one query.

    Per directed node pair the cache holds the collision penalty units of the segment:
    0 if it is collision-free (exact geometry rule), else 1 + its length inside obstacles.
    """

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float) -> None:
        self.W, self.H = grid.width, grid.height
        self.boxes = np.ascontiguousarray(grid.boxes, dtype=float)
        self.clearance = clearance
        cells = grid.free_cells()
        centres = grid.free_centers()
        if clearance > 0 and len(centres):
            ok = points_distance(centres, self.boxes) > clearance
            cells, centres = cells[ok], centres[ok]
        if len(centres) == 0:
            raise NoPathError("no cell centre is usable at this clearance")
        self.K = len(centres)
        # nodes: usable centres 0..K-1, then the start (K) and the goal (K + 1)
        self.nodes = np.vstack([centres, np.asarray(start, float), np.asarray(goal, float)])
        self.start_idx, self.goal_idx = self.K, self.K + 1
        index = np.full(grid.shape, -1, dtype=np.int64)
        index[cells[:, 0], cells[:, 1]] = np.arange(self.K)
        usable = index >= 0
        if usable.all():
            self.lut = index
        else:
            rr, cc = ndimage.distance_transform_edt(
                ~usable, return_distances=False, return_indices=True
            )
            self.lut = index[rr, cc]
        n = self.K + 2
        self._dense = n <= _DENSE_CACHE_MAX
        if self._dense:
            self._cost = np.full((n, n), np.nan)  # nan = not yet computed
            np.fill_diagonal(self._cost, 0.0)
        else:
            self._dict: dict[int, float] = {}
        self.n_nodes = n

    def snap(self, pts: np.ndarray) -> np.ndarray:
        """Node index of the usable centre each continuous waypoint snaps to; pts (..., 2)."""
        c = np.clip(np.floor(pts[..., 0]).astype(np.int64), 0, self.W - 1)
        r = np.clip(np.floor(pts[..., 1]).astype(np.int64), 0, self.H - 1)
        return self.lut[r, c]

    def _compute(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        p0, p1 = self.nodes[a], self.nodes[b]
        # the geometry rule's compiled test (distance > clearance; the same decisions as
        # segment_distances, tests/test_geometry.py)
        free = segments_free_nb(p0, p1, self.boxes, float(self.clearance))
        cost = np.zeros(len(a))
        hit = ~free & (a != b)
        if hit.any():
            cost[hit] = 1.0 + _penetration(p0[hit], p1[hit], self.boxes)
        return cost

    def cost(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Collision units of the directed segments node a -> node b (0 = free), a's shape."""
        shape = a.shape
        a = a.ravel()
        b = b.ravel()
        n = self.n_nodes
        if self._dense:
            m = self._cost[a, b]
            unknown = np.isnan(m)
            if unknown.any():
                code = np.unique(a[unknown] * n + b[unknown])
                ua, ub = np.divmod(code, n)
                self._cost[ua, ub] = self._compute(ua, ub)
                m = self._cost[a, b]
            return m.reshape(shape)
        code = a * n + b
        out = np.empty(len(code))
        todo = []
        for i, k in enumerate(code.tolist()):
            v = self._dict.get(k)
            if v is None:
                todo.append(i)
            else:
                out[i] = v
        if todo:
            idx = np.array(todo)
            uniq, inv = np.unique(code[idx], return_inverse=True)
            ua, ub = np.divmod(uniq, n)
            res = self._compute(ua, ub)
            self._dict.update(zip(uniq.tolist(), res.tolist()))
            out[idx] = res[inv]
        return out.reshape(shape)

    def sequences(self, x: np.ndarray) -> np.ndarray:
        """(N, D + 2) node sequences S, snapped waypoints, T of particles x (N, 2 D)."""
        n = len(x)
        wp = self.snap(x.reshape(n, -1, 2))
        s = np.full((n, 1), self.start_idx)
        t = np.full((n, 1), self.goal_idx)
        return np.hstack([s, wp, t])

    def evaluate(self, x: np.ndarray, penalty: float) -> tuple[np.ndarray, np.ndarray]:
        """Fitness (N,) and number of colliding segments (N,) of particles x (N, 2 D)."""
        seq = self.sequences(x)
        a, b = seq[:, :-1], seq[:, 1:]
        seg = self.nodes[b] - self.nodes[a]
        length = np.hypot(seg[..., 0], seg[..., 1]).sum(axis=1)
        c = self.cost(a, b)
        return length + penalty * c.sum(axis=1), (c > 0).sum(axis=1)


# =========================================================================== strategies
@dataclass(frozen=True)
class ConstantInertia:
    """w(t) = w (basic PSO, SA-PSO)."""

    w: float = 0.729

    def __post_init__(self) -> None:
        check_real("w", self.w, 0.0, 1.0, hi_open=True)

    def __call__(self, t: int, iterations: int) -> float:
        return self.w


@dataclass(frozen=True)
class NonlinearInertia:
    """w(t) = w_min + (w_max - w_min) (1 - t / T)^exponent (Chatterjee & Siarry 2006)."""

    w_max: float = 0.9
    w_min: float = 0.4
    exponent: float = 1.2

    def __post_init__(self) -> None:
        check_real("w_max", self.w_max, 0.0, 1.0, hi_open=True)
        check_real("w_min", self.w_min, 0.0, self.w_max)
        check_real("exponent", self.exponent, 0.0, lo_open=True)

    def __call__(self, t: int, iterations: int) -> float:
        return self.w_min + (self.w_max - self.w_min) * (1.0 - t / iterations) ** self.exponent


class GlobalBest:
    """The social attractor is the global best (basic PSO)."""

    def start(self, f_g0: float) -> GlobalBest:
        """A per-run chooser (stateless here)."""
        return self

    def __call__(self, pbest: np.ndarray, pf: np.ndarray, gbest: np.ndarray, gf: float,
                 rng: np.random.Generator) -> np.ndarray:
        return gbest

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GlobalBest)

    def __hash__(self) -> int:
        return hash(GlobalBest)

    def __repr__(self) -> str:
        return "GlobalBest()"


@dataclass(frozen=True)
class AnnealedRoulette:
    """SA-PSO's attractor: one personal best drawn per iteration by roulette with Boltzmann
    weights exp(-(f(p_j) - f(g)) / T_t), T_0 = t0 or f(g_0) / ln 5, T_{t+1} = cooling T_t."""

    t0: float | None = None
    cooling: float = 0.95

    def __post_init__(self) -> None:
        if self.t0 is not None:
            check_real("t0", self.t0, 0.0, lo_open=True)
        check_real("cooling", self.cooling, 0.0, 1.0, lo_open=True, hi_open=True)

    def start(self, f_g0: float) -> _Annealing:
        temp = self.t0 if self.t0 is not None else max(f_g0, 1e-12) / math.log(5.0)
        return _Annealing(temp, self.cooling)


class _Annealing:
    """The running state of :class:`AnnealedRoulette` (one per swarm run)."""

    def __init__(self, temp: float, cooling: float) -> None:
        self.temp = temp
        self.cooling = cooling

    def __call__(self, pbest: np.ndarray, pf: np.ndarray, gbest: np.ndarray, gf: float,
                 rng: np.random.Generator) -> np.ndarray:
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            weight = np.exp(-(pf - gf) / self.temp)  # in (0, 1], 1 at the global best
        weight = np.nan_to_num(weight, nan=0.0)  # inf - inf (no feasible particle yet)
        cum = np.cumsum(weight)
        if not cum[-1] > 0:
            j = 0
        else:
            j = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
        self.temp *= self.cooling
        return pbest[min(j, len(pbest) - 1)]


# =========================================================================== encodings
class _DLSProblem:
    """pso-dls: CSA's encoding (D waypoints snapped to the centres of CSA's waypoint domain,
    ``waypoint_domain="auto"``: the free centres of the start's component, or the medial-axis
    ones on a map whose clearance spans a cell; agents.planners.csa.fitness) and CSA's
    Dijkstra local-search fitness, inf when no path uses them."""

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float) -> None:
        from agents.planners.csa import Problem as CSAProblem

        self.inner = CSAProblem(grid, start, goal, clearance, "auto")
        self.W, self.H = grid.width, grid.height

    def evaluate(self, x: np.ndarray, penalty: float,
                 bound: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(fitness, 1 where infinite); ``bound`` as in CSA's Problem.evaluate (a particle not
        below its bound gets inf)."""
        idx = self.inner.snap(x.reshape(len(x), -1, 2))
        f = self.inner.evaluate(idx, bound)
        return f, (~np.isfinite(f)).astype(np.int64)


# =========================================================================== the swarm
_COMMON: dict[str, Any] = {
    "n_particles": 50, "n_waypoints": 4, "iterations": 200, "c1": 1.49445, "c2": 1.49445,
    "v_max_frac": 0.2, "penalty": None, "restarts": 3, "growth": 1.5, "init_line_frac": 0.2,
    "init_sigma": 0.05, "max_evaluations": None,
}
_ENCODINGS = ("penalty", "dls")


class SwarmPlanner(BasePlanner):
    """One particle swarm; the variants differ by their ``inertia`` schedule (a callable
    ``(t, T) -> w``), their social ``attractor`` (an object with ``start(f_g0)`` returning a
    per-run chooser ``(pbest, pf, gbest, gf, rng) -> attractor``) and their ``encoding``
    ("penalty": the module docstring's penalty fitness; "dls": CSA's encoding and Dijkstra
    local search). The registered planners build these from their own keyword parameters.

    ``max_evaluations`` (None: no cap) caps the fitness evaluations (particles scored): a
    run needs N for its initial swarm and N per iteration, so a run does
    ``min(iterations, (left - N) // N)`` iterations, and a restart happens only if at least
    N evaluations are left; hence ``info["evaluations"] <= max_evaluations``. The final
    re-scoring of the best particle (to count its collisions) is not counted: its fitness is
    already known.
    """

    grid_based = True

    def __init__(self, *, seed: int | None = None, clearance: float = 0.0,
                 inertia: Any = None, attractor: Any = None, encoding: str = "penalty",
                 **common: Any) -> None:
        super().__init__(seed=seed, clearance=clearance)
        unknown = set(common) - set(_COMMON)
        if unknown:
            raise TypeError(f"unknown swarm parameter(s) {sorted(unknown)}")
        p = {**_COMMON, **common}
        self.n_particles = check_int("n_particles", p["n_particles"], 2)
        self.n_waypoints = check_int("n_waypoints", p["n_waypoints"], 1)
        self.iterations = check_int("iterations", p["iterations"], 1)
        self.c1 = check_real("c1", p["c1"], 0.0)
        self.c2 = check_real("c2", p["c2"], 0.0)
        self.v_max_frac = check_real("v_max_frac", p["v_max_frac"], 0.0, 1.0, lo_open=True)
        self.penalty = None if p["penalty"] is None else check_real(
            "penalty", p["penalty"], 0.0, lo_open=True)
        self.restarts = check_int("restarts", p["restarts"], 0)
        self.growth = check_real("growth", p["growth"], 1.0)
        self.init_line_frac = check_real("init_line_frac", p["init_line_frac"], 0.0, 1.0)
        self.init_sigma = check_real("init_sigma", p["init_sigma"], 0.0)
        self.max_evaluations = None if p["max_evaluations"] is None else check_int(
            "max_evaluations", p["max_evaluations"], self.n_particles)
        if encoding not in _ENCODINGS:
            raise ValueError(f"encoding must be one of {_ENCODINGS}, got {encoding!r}")
        self.encoding = encoding
        self.inertia = ConstantInertia() if inertia is None else inertia
        self.attractor = GlobalBest() if attractor is None else attractor

    # ---------------------------------------------------------------------------------
    def _initial(self, prob: Any, start: Point, goal: Point, N: int, D: int,
                 rng: np.random.Generator) -> np.ndarray:
        """(N, 2 D) initial positions (see the module docstring; "dls": random centres of
        CSA's waypoint domain, as CSA's random nests)."""
        if self.encoding == "dls":
            pool = prob.inner.sample_idx
            return prob.inner.coords(pool[rng.integers(len(pool), size=(N, D))]).reshape(N, 2 * D)
        size = np.array([prob.W, prob.H], dtype=float)
        s = np.asarray(start, float)
        axis = np.asarray(goal, float) - s
        x = rng.random((N, D, 2)) * size
        n_line = int(round(self.init_line_frac * N))
        if n_line:
            t = (np.arange(1, D + 1) / (D + 1))[None, :, None]
            sigma = self.init_sigma * float(np.hypot(*size))
            x[:n_line] = np.clip(s + t * axis + sigma * rng.standard_normal((n_line, D, 2)),
                                 0.0, size)
        order = np.argsort((x - s) @ axis, axis=1, kind="stable")
        return np.take_along_axis(x, order[..., None], axis=1).reshape(N, 2 * D)

    def _run(
        self, prob: Any, start: Point, goal: Point, D: int, penalty: float,
        rng: np.random.Generator, iterations: int,
    ) -> tuple[np.ndarray, float, int, list[float], int]:
        N, T = self.n_particles, iterations
        span = np.tile([float(prob.W), float(prob.H)], D)
        v_max = self.v_max_frac * span
        x = self._initial(prob, start, goal, N, D, rng)
        v = (2.0 * rng.random((N, 2 * D)) - 1.0) * v_max
        f, _ = prob.evaluate(x, penalty)
        n_evals = N
        pbest, pf = x.copy(), f.copy()
        g = int(np.argmin(f))
        gbest, gf = x[g].copy(), float(f[g])
        choose = self.attractor.start(gf)
        curve = [gf]
        for t in range(T):
            w = self.inertia(t, T)  # the schedule spans this run (T < iterations on a budget)
            social = choose(pbest, pf, gbest, gf, rng)
            r1 = rng.random((N, 2 * D))
            r2 = rng.random((N, 2 * D))
            v = w * v + self.c1 * r1 * (pbest - x) + self.c2 * r2 * (social - x)
            np.clip(v, -v_max, v_max, out=v)
            x = x + v
            out = (x < 0.0) | (x > span)
            if out.any():
                np.clip(x, 0.0, span, out=x)
                v[out] = 0.0
            # pbest and gbest change only where f < pf (gf <= every pf), so the dls fitness
            # may stop early elsewhere: the same decisions
            f, _ = (prob.evaluate(x, penalty, pf) if self.encoding == "dls"
                    else prob.evaluate(x, penalty))
            n_evals += N
            acc = f < pf
            pbest[acc] = x[acc]
            pf[acc] = f[acc]
            i = int(np.argmin(f))
            if f[i] < gf:
                gbest, gf = x[i].copy(), float(f[i])
            curve.append(gf)
        _, hits = prob.evaluate(gbest[None, :], penalty)
        return gbest, gf, int(hits[0]), curve, n_evals

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if start == goal:
            return np.array([start, goal], dtype=float), {
                "convergence": [], "evaluations": 0, "n_evals": 0, "runs": 0,
                "n_waypoints": 0, "best_fitness": 0.0, "collisions": 0,
            }
        if self.clearance < 0.5 and not grid.is_reachable(start, goal):
            raise NoPathError(f"{self.name}: the goal is not reachable from the start")
        if self.encoding == "dls":
            prob: Any = _DLSProblem(grid, start, goal, self.clearance)
            D = _dls_waypoints(self.n_waypoints, prob.inner.component_cells)
        else:
            prob = _Problem(grid, start, goal, self.clearance)
            D = self.n_waypoints
        penalty = float(grid.width + grid.height) if self.penalty is None else self.penalty
        budget = math.inf if self.max_evaluations is None else self.max_evaluations
        N = self.n_particles
        D0 = D
        n_evals = 0
        run = 0
        for run in range(self.restarts + 1):  # noqa: B007 - `run` is reported in info
            if self.encoding == "dls":  # CSA's graph rule, chosen by the first run's D
                prob.inner.set_radius(_dls_radius(self.n_waypoints, prob.inner.component_cells,
                                                  D, D0))
            left = budget - n_evals
            iters = int(min(self.iterations, (left - N) // N))
            gbest, gf, hits, curve, ne = self._run(prob, start, goal, D, penalty, rng, iters)
            n_evals += ne
            if hits == 0 or budget - n_evals < N:
                break
            if run < self.restarts:
                D = math.ceil(self.growth * D)
        info = {
            "convergence": curve,
            "evaluations": int(n_evals),
            "n_evals": int(n_evals),
            "runs": run + 1,
            "n_waypoints": D,
            "best_fitness": gf,
            "collisions": hits,
            "encoding": self.encoding,
        }
        if self.encoding == "dls":
            info["waypoint_domain"] = prob.inner.domain
        if hits:
            what = ("no particle's waypoints admit a path" if self.encoding == "dls" else
                    f"best path still has {hits} colliding segment(s)")
            raise NoPathError(
                f"{self.name}: {what} after {run + 1} run(s), {n_evals} evaluations "
                f"(PSO found no collision-free path)"
            )
        if self.encoding == "dls":
            idx = prob.inner.snap(gbest.reshape(-1, 2))
            _, pts = prob.inner.path_points(idx, gf)
            return pts, info
        seq = prob.sequences(gbest[None, :])[0]
        pts = prob.nodes[seq]
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[keep]  # the last kept point equals the goal exactly
        if len(pts) < 2:  # start == goal
            pts = np.vstack([pts[0], pts[0]])
        return pts, info


def _dls_config(n_waypoints: int) -> Any:
    """The CSAConfig whose rules pso-dls follows (its defaults but n_waypoints)."""
    from agents.planners.csa import CSAConfig

    return CSAConfig(n_waypoints=n_waypoints)


def _dls_radius(n_waypoints: int, free_cells: int, d: int, d0: int) -> float:
    """The graph pso-dls ranks particles of ``d`` waypoints on: CSA's rule
    (CSAConfig.graph_radius) applied to the first run's ``d0``, so a plan keeps one kind of
    graph (a restart that grows D past ``complete_max`` on a small map stays on the complete
    graph); on the radius graph, R follows the current D."""
    from agents.planners.csa import CSAConfig

    if not math.isfinite(_dls_config(n_waypoints).graph_radius(free_cells, d0)):
        return math.inf
    return CSAConfig(n_waypoints=n_waypoints, graph="radius").graph_radius(free_cells, d)


def _dls_waypoints(n_waypoints: int, free_cells: int) -> int:
    """pso-dls uses CSA's waypoint rule (CSAConfig.waypoints_for, growth 0.5)."""
    return _dls_config(n_waypoints).waypoints_for(free_cells)


# =========================================================================== registered
def _variant(name: str, cls_name: str, extra: dict[str, Any], build: Any,
             defaults: dict[str, Any] | None = None, encoding: str = "penalty",
             doc: str = "") -> type[SwarmPlanner]:
    """Register a swarm variant: its keyword parameters are the common ones (with this
    variant's ``defaults``) plus ``extra`` (name -> default), which ``build(**extra)`` turns
    into the (inertia, attractor) pair."""
    common = {**_COMMON, **(defaults or {})}

    def __init__(self, *, seed: int | None = None, clearance: float = 0.0, **kw: Any) -> None:
        own = {k: kw.pop(k) for k in list(kw) if k in extra}
        unknown = set(kw) - set(common)
        if unknown:
            raise TypeError(f"{name} got unknown parameter(s) {sorted(unknown)}")
        own = {**extra, **own}
        inertia, attractor = build(**own)
        SwarmPlanner.__init__(self, seed=seed, clearance=clearance, inertia=inertia,
                              attractor=attractor, encoding=encoding, **{**common, **kw})
        for k, v in own.items():
            setattr(self, k, v)

    kwonly = inspect.Parameter.KEYWORD_ONLY
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD),
              inspect.Parameter("seed", kwonly, default=None),
              inspect.Parameter("clearance", kwonly, default=0.0)]
    params += [inspect.Parameter(k, kwonly, default=v) for k, v in {**common, **extra}.items()]
    __init__.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    cls = type(cls_name, (SwarmPlanner,),
               {"__init__": __init__, "__doc__": doc, "__module__": __name__})
    return register(name)(cls)


PSOPlanner = _variant(
    "pso", "PSOPlanner", {"w": 0.729}, lambda w: (ConstantInertia(w), GlobalBest()),
    doc="Basic PSO with constant inertia (Clerc-Kennedy constriction-equivalent constants).")
NLIPSOPlanner = _variant(
    "nli-pso", "NLIPSOPlanner", {"w_max": 0.9, "w_min": 0.4, "exponent": 1.2},
    lambda w_max, w_min, exponent: (NonlinearInertia(w_max, w_min, exponent), GlobalBest()),
    doc="PSO with a nonlinearly decreasing inertia weight (Chatterjee & Siarry 2006).")
SAPSOPlanner = _variant(
    "sa-pso", "SAPSOPlanner", {"w": 0.729, "t0": None, "cooling": 0.95},
    lambda w, t0, cooling: (ConstantInertia(w), AnnealedRoulette(t0, cooling)),
    doc="PSO whose social attractor is drawn from the personal bests by annealed roulette.")
PSODLSPlanner = _variant(
    "pso-dls", "PSODLSPlanner", {"w": 0.729}, lambda w: (ConstantInertia(w), GlobalBest()),
    defaults={"n_particles": 20, "n_waypoints": 48, "iterations": 150, "restarts": 2},
    encoding="dls",
    doc="""Basic PSO over CSA's waypoint encoding with CSA's Dijkstra local-search fitness
    (the fair control for ``csa``): a particle is D continuous waypoints snapped to the
    centres of CSA's waypoint domain (``waypoint_domain="auto"``: the free centres of the
    start's component, the medial-axis ones when the clearance spans a cell; D and, when the
    first run's D exceeds ``complete_max``, the radius graph from CSA's rules), its
    fitness the shortest path through any subset of them (inf if none), so no penalty is
    needed. Initial particles are random centres of that domain (CSA's random nests); a
    particle's search stops once it cannot beat its personal best (the same updates);
    constant inertia 0.729,
    c1 = c2 = 1.49445. A run whose best has no path restarts with ``growth`` times the
    waypoints (``restarts`` times). Defaults: 20 particles x 150 iterations, about the
    evaluations of ``csa``'s default (3000); n_waypoints = 48 as csa (bench/tune_csa.py).""")
