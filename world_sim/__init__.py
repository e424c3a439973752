"""world_sim: ground truth for the co-simulation (obstacles, UGV and UAV bodies, outcome).

The core is pure (no I/O, clock or globals): build a :class:`World` from a scenario and
call :meth:`World.step` once per frame.
"""

from world_sim.collision import closest_approach, separation
from world_sim.trajectory import ObstacleField, ObstacleTrajectory, Segment, mirror, obstacle_rng
from world_sim.uav import initial_uav, uav_step
from world_sim.ugv import UgvBody, arm_ugv, failsafe_active, initial_ugv, ugv_step
from world_sim.world import Outcome, World, segment_point_distance

__all__ = [
    "ObstacleField",
    "ObstacleTrajectory",
    "Outcome",
    "Segment",
    "UgvBody",
    "World",
    "arm_ugv",
    "closest_approach",
    "failsafe_active",
    "initial_uav",
    "initial_ugv",
    "mirror",
    "obstacle_rng",
    "segment_point_distance",
    "separation",
    "uav_step",
    "ugv_step",
]
