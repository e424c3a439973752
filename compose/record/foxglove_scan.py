"""The UGV's lidar as a Foxglove ``foxglove.LaserScan`` channel (``/ugv/scan``).

A view of the recorded messages, like the other Foxglove channels: with
``onboard.model = "lidar"`` each ``world/truth`` frame gives the scan the robot's lidar
makes from the UGV's pose (uav_observer.lidar.lidar_scan: the same beams against the same
discs and terrain), noise-free, since the noisy draws belong to the robot's own process.
Beams that meet nothing carry ``inf``, which Foxglove leaves out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from foxglove.messages import LaserScan, Pose, Quaternion, Timestamp, Vector3

from compose.record.recorder import sim_ns
from compose.record.terrain_layer import scenario_terrain
from protocol.messages import WorldTruth
from protocol.scenario import Scenario
from uav_observer.lidar import lidar_scan
from uav_observer.onboard import terrain_blockers

if TYPE_CHECKING:
    from uav_observer.onboard import Blockers

__all__ = ["SCAN_TOPIC", "ScanFrame", "ScanView", "laser_scan", "scan_frame"]

SCAN_TOPIC = "/ugv/scan"


@dataclass(frozen=True, slots=True)
class ScanFrame:
    """What one LaserScan message says, as plain numbers (map plane, at the UGV)."""

    t: float
    x: float
    y: float
    yaw: float
    start_angle: float
    end_angle: float
    ranges: list[float]
    """m per beam, ``inf`` where the beam met nothing."""


def scan_frame(truth: WorldTruth, scenario: Scenario,
               blockers: Blockers | None = None) -> ScanFrame:
    """The lidar scan of ``truth``'s frame (yaw = the UGV's heading)."""
    scan = lidar_scan(truth.obstacles, truth.ugv, scenario.onboard, blockers)
    ranges = [r if h != -1 else math.inf for r, h in zip(scan.ranges.tolist(),
                                                         scan.hits.tolist(), strict=True)]
    return ScanFrame(truth.t, truth.ugv.x, truth.ugv.y, truth.ugv.yaw,
                     float(scan.angles[0]), float(scan.angles[-1]), ranges)


def laser_scan(frame: ScanFrame, frame_id: str = "ned") -> LaserScan:
    """``frame`` as a ``foxglove.LaserScan`` (angles counter-clockwise about z from x)."""
    half = frame.yaw / 2.0
    pose = Pose(position=Vector3(x=frame.x, y=frame.y, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
    sec, nsec = divmod(sim_ns(frame.t), 1_000_000_000)
    return LaserScan(timestamp=Timestamp(sec=sec, nsec=nsec), frame_id=frame_id, pose=pose,
                     start_angle=frame.start_angle, end_angle=frame.end_angle,
                     ranges=frame.ranges)


class ScanView:
    """The scans of one scenario's frames (its terrain made once)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.blockers = terrain_blockers(scenario_terrain(scenario))

    def encoded(self, truth: WorldTruth) -> bytes:
        return bytes(laser_scan(scan_frame(truth, self.scenario, self.blockers)).encode())
