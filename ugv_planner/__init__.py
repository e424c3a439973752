"""The UGV's local planner core (pure, no I/O): the paper's decision algorithm
(Guvenkaya, Iz, Unel 2024, Sec. II-A) and a straight-line baseline, behind :class:`Planner`.
"""

from ugv_planner.cases import (
    Case,
    Reaction,
    classify,
    collision_estimate,
    in_region_ii,
    react,
)
from ugv_planner.critical import RobotPath, make_path, most_critical_obstacle
from ugv_planner.geometry import Vec, intermediate_targets
from ugv_planner.memory import Observation, update_memory
from ugv_planner.paper_params import PaperParams
from ugv_planner.planner import (
    Capability,
    Decision,
    HeldTarget,
    PaperPlanner,
    PaperState,
    Planner,
    StraightPlanner,
    paper_step,
)
from ugv_planner.registry import find_planner, make_planner
from ugv_planner.waypoints import advance_waypoint, at_goal

__all__ = [
    "Capability",
    "Case",
    "Decision",
    "HeldTarget",
    "Observation",
    "PaperParams",
    "PaperPlanner",
    "PaperState",
    "Planner",
    "Reaction",
    "RobotPath",
    "StraightPlanner",
    "Vec",
    "advance_waypoint",
    "at_goal",
    "classify",
    "find_planner",
    "collision_estimate",
    "in_region_ii",
    "intermediate_targets",
    "make_path",
    "make_planner",
    "most_critical_obstacle",
    "paper_step",
    "react",
    "update_memory",
]
