"""Planners and learners for disinfect-nav, behind one interface (see agents.base)."""

from agents.base import (
    BasePlanner,
    NoPathError,
    Planner,
    PlanningBudgetError,
    PlanResult,
    Policy,
    make_planner,
    planner_names,
    planner_params,
)
from agents.room import make_room_planner, room_planner_names  # whole-room mission planners

__all__ = [
    "BasePlanner",
    "NoPathError",
    "PlanningBudgetError",
    "PlanResult",
    "Planner",
    "Policy",
    "make_planner",
    "make_room_planner",
    "planner_names",
    "planner_params",
    "room_planner_names",
]
