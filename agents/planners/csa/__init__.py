"""The paper's planner: cuckoo search (Levy flights) with a Dijkstra local search.

Read :mod:`~agents.planners.csa.algorithm` first: it is Algorithm 1 top to bottom (the Levy
flight, the discovery, greedy replacement, elitism, the budget) and the three registered
planners, ``csa`` (as published), ``csa-seeded`` (with the Dijkstra-seeded nest) and
``csa-memetic``. The machinery under it, each in its own module:

* :mod:`~agents.planners.csa.fitness`: a nest's fitness, the Sec. 2.3 local search, and the
  per-query :class:`~agents.planners.csa.fitness.Problem` (snapping, the kernel inputs).
* :mod:`~agents.planners.csa.kernels`: the numba line-of-sight kernels and their caches.
* :mod:`~agents.planners.csa.graph`: the radius graph that ranks nests on large maps.
* :mod:`~agents.planners.csa.memetic`: the waypoint-move step of ``csa-memetic``.
* :mod:`~agents.planners.csa.random_search`: ``random-search``, the control without the
  cuckoo operators (csa's encoding, fitness and budget).
"""

from agents.planners.csa.algorithm import (
    CSAConfig,
    CSAMemeticPlanner,
    CSAPlanner,
    CSASeededPlanner,
    discovery,
    levy_steps,
    mantegna_sigma,
)
from agents.planners.csa.fitness import Problem, dijkstra_waypoints
from agents.planners.csa.random_search import RandomSearchPlanner, csa_budget

__all__ = ["CSAConfig", "CSAMemeticPlanner", "CSAPlanner", "CSASeededPlanner", "Problem",
           "RandomSearchPlanner", "csa_budget", "dijkstra_waypoints", "discovery", "levy_steps",
           "mantegna_sigma"]
