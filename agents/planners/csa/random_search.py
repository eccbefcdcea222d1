"""``random-search``: the control for the cuckoo operators of ``csa`` (issue "controls").

Same encoding, fitness and evaluation budget as ``csa``, no Levy flight and no discovery:
every candidate is D waypoints drawn uniformly (with replacement) from ``csa``'s waypoint
domain (the free cell centres of the start's component; medial-axis centres when the
clearance spans a cell, ``waypoint_domain``), exactly as ``csa`` draws its initial nests
(:class:`~agents.planners.csa.fitness.Problem` ``sample_idx``), scored by the same Sec. 2.3
Dijkstra local search (:meth:`Problem.evaluate`, one *fitness evaluation* per candidate, as
``csa`` counts them), and the best candidate is kept (the first one on a tie). D, the graph
the candidates are ranked on (complete, or the radius graph at scale) and the returned path
(the best candidate's local-search path on the complete graph) are those of ``csa`` with the
same settings.

Budget: ``csa`` with ``n_nests`` N, ``max_iter`` I and discovery fraction ``pa`` scores
N initial nests, N Levy eggs per iteration and the nests it discovers, each of the N - 1
nests other than the best with probability ``pa``: N + I N + I pa (N - 1) evaluations in
expectation, its actual count varying by the binomial spread of its discoveries (about
0.7 % at the defaults). ``random-search`` spends that expectation, rounded to an integer
(:func:`csa_budget`; 2950 at the defaults), or ``max_evaluations`` if that is smaller. With
``max_evaluations`` below what either would spend in ``max_iter`` iterations both spend
exactly ``max_evaluations`` (``csa`` cuts its last batch to fit): the comparison at an equal
budget to the evaluation. Candidates are scored in batches of N (the batch size changes
nothing but memory: each candidate is independent).

``result.info``: ``evaluations`` (= ``n_evals``), ``budget``, ``n_nests``, ``n_waypoints``,
``best_fitness`` (the best fitness after each batch), ``fitness`` (the returned path's
length, complete graph), ``search_fitness`` (the best candidate's fitness on the graph the
search ranked by), ``improved`` (candidates shorter than the best of the batches before
theirs: each batch is scored against that best, the others stop early), ``graph``,
``graph_radius``, ``los_tests``, ``waypoint_domain``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.base import BasePlanner, NoPathError, register
from agents.planners.csa.algorithm import CSAConfig
from agents.planners.csa.fitness import Problem
from disinfect_env.checks import check_int, check_real

__all__ = ["RandomSearchPlanner", "csa_budget"]


def csa_budget(n_nests: int, max_iter: int, pa: float) -> int:
    """The expected fitness evaluations of ``csa`` run for ``max_iter`` iterations with
    ``n_nests`` nests and discovery fraction ``pa`` (no budget cap, no early stop):
    N + I N + I pa (N - 1), rounded to the nearest integer (module docstring)."""
    n = check_int("n_nests", n_nests, 2)
    it = check_int("max_iter", max_iter, 1)
    p = check_real("pa", pa, 0.0, 1.0)
    return n + it * n + int(round(it * p * (n - 1)))


@register("random-search")
class RandomSearchPlanner(BasePlanner):
    """Uniform random nests of ``csa``'s encoding, scored by its fitness, best kept; the
    budget of ``csa`` with the same ``n_nests``, ``max_iter`` and ``pa`` (module docstring).
    The defaults are ``csa``'s."""

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        n_nests: int = CSAConfig.n_nests,
        n_waypoints: int = CSAConfig.n_waypoints,
        max_iter: int = CSAConfig.max_iter,
        pa: float = CSAConfig.pa,
        max_evaluations: int | None = None,
        waypoint_growth: float = CSAConfig.waypoint_growth,
        graph: str = CSAConfig.graph,
        complete_max: int = CSAConfig.complete_max,
        graph_neighbours: float = CSAConfig.graph_neighbours,
        waypoint_domain: str = CSAConfig.waypoint_domain,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        # csa's own validation and its rules for D and the graph radius
        self._config = CSAConfig(n_nests=n_nests, n_waypoints=n_waypoints, max_iter=max_iter,
                                 pa=pa, max_evaluations=max_evaluations,
                                 waypoint_growth=waypoint_growth, graph=graph,
                                 complete_max=complete_max,
                                 graph_neighbours=graph_neighbours,
                                 waypoint_domain=waypoint_domain)
        for k in ("n_nests", "n_waypoints", "max_iter", "pa", "max_evaluations",
                  "waypoint_growth", "graph", "complete_max", "graph_neighbours",
                  "waypoint_domain"):
            setattr(self, k, getattr(self._config, k))

    @property
    def budget(self) -> int:
        """Fitness evaluations a plan spends (module docstring)."""
        b = csa_budget(self.n_nests, self.max_iter, self.pa)
        return b if self.max_evaluations is None else min(b, self.max_evaluations)

    def _plan(self, grid, start, goal, rng):
        cfg = self._config
        if not grid.is_reachable(start, goal):
            raise NoPathError("start and goal lie in different free regions")
        prob = Problem(grid, start, goal, self.clearance, cfg.waypoint_domain)
        pool = prob.sample_idx
        d = cfg.waypoints_for(prob.component_cells)
        prob.set_radius(cfg.graph_radius(prob.component_cells, d))
        budget = self.budget
        best_fit = math.inf
        best_idx: np.ndarray | None = None
        history: list[float] = []
        done = improved = 0
        while done < budget:
            m = min(cfg.n_nests, budget - done)
            idx = pool[rng.integers(len(pool), size=(m, d))]
            fit = prob.evaluate(idx, best_fit)  # only a candidate below the best counts
            done += m
            improved += int(np.isfinite(fit).sum())
            k = int(np.argmin(fit))
            if fit[k] < best_fit:
                best_fit, best_idx = float(fit[k]), idx[k].copy()
            history.append(best_fit)
        if best_idx is None:
            raise NoPathError(f"{self.name} found no collision-free path in {done} evaluations")
        length, pts = prob.path_points(best_idx, best_fit)
        info: dict[str, Any] = {
            "evaluations": int(done),
            "n_evals": int(done),
            "budget": int(budget),
            "n_nests": cfg.n_nests,
            "n_waypoints": d,
            "best_fitness": history,
            "fitness": length,
            "search_fitness": best_fit,
            "improved": improved,
            "graph": "complete" if prob.radius == math.inf else "radius",
            "graph_radius": None if prob.radius == math.inf else float(prob.radius),
            "los_tests": prob.los_tests,
            "waypoint_domain": prob.domain,
        }
        return pts, info
