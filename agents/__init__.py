"""Planners and learners for disinfect-nav, behind one interface (see agents.base)."""

from agents.base import (
    BasePlanner,
    NoPathError,
    Planner,
    PlanResult,
    Policy,
    make_planner,
    planner_names,
    planner_params,
)

__all__ = [
    "BasePlanner",
    "NoPathError",
    "PlanResult",
    "Planner",
    "Policy",
    "make_planner",
    "planner_names",
    "planner_params",
]
