"""The whole-room mission: tours that bring every reachable face to the target UV-C dose.

:func:`make_room_planner` builds a room planner by name (see :func:`room_planner_names`);
``.plan(grid, start)`` returns a :class:`~agents.room.tour.RoomPlan`.

* :mod:`agents.room.planners`: the planners (``lower-bound``, ``dwell-bound``, ``conroy``,
  ``sweep``, ``csa-room``) and the top-up plan.
* :mod:`agents.room.bound`: the squares and irradiance bounds under the bounds.
* :mod:`agents.room.travel`: the parts of ``lower-bound`` that charge for travel (geodesic
  lower bounds, the radial LP, the must-visit tour bound).
* :mod:`agents.room.tour`: the plan record, the free-cell graph and the open TSP.
"""

from agents.room.planners import (
    Conroy,
    CsaRoom,
    DwellBound,
    LowerBound,
    RoomPlanner,
    Sweep,
    make_room_planner,
    room_planner_names,
    top_up_plan,
)
from agents.room.tour import Dwell, RoomPlan, grid_graph, open_tsp

__all__ = ["Conroy", "CsaRoom", "Dwell", "DwellBound", "LowerBound", "RoomPlan", "RoomPlanner",
           "Sweep", "grid_graph", "make_room_planner", "open_tsp", "room_planner_names",
           "top_up_plan"]
