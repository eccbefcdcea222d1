"""Path planners: each turns a grid map, a start and a goal into a collision-free waypoint path.

Every planner here registers itself under a name with :func:`agents.base.register` and is
built by :func:`agents.make_planner`; the modules are imported on first use.

* :mod:`agents.planners.csa`: the paper's cuckoo search (``csa``, ``csa-memetic``).
* :mod:`agents.planners.pso`: ``pso``, ``nli-pso``, ``sa-pso`` and ``pso-dls``.
* :mod:`agents.planners.prm` and :mod:`agents.planners.rrt_star`: the sampling planners
  ``prm`` and ``rrt*`` (shared kernels in :mod:`agents.planners.sampling`).
* :mod:`agents.planners.grid_search`: ``dijkstra``, ``astar`` and ``theta*``;
  :mod:`agents.planners.grid_optimal`: ``grid-optimal``; both over the line-of-sight machinery of
  :mod:`agents.planners.visibility`.
* :mod:`agents.planners.tangent_graph`: ``optimal``, the exact continuous shortest path;
  :mod:`agents.planners.refine`: the continuous refinement of ``csa-memetic``'s path.
* :mod:`agents.planners.qlearning`: tabular ``q-learning``.
"""
