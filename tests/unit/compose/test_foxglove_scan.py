"""The UGV's lidar on the Foxglove ``/ugv/scan`` channel (foxglove.LaserScan)."""

from __future__ import annotations

import math

import pytest

from compose.record.foxglove_channels import TOPICS, FoxgloveConverter
from compose.record.foxglove_scan import SCAN_TOPIC, laser_scan, scan_frame
from protocol.messages import ObstacleTruth, VehicleState, WorldTruth
from protocol.scenario import Scenario, with_overrides

LIDAR = with_overrides(Scenario(), {"onboard.model": "lidar", "onboard.beams": 8})


def _truth(yaw: float = 0.0) -> WorldTruth:
    ahead = ObstacleTruth(1, 7.0, 5.0, 0.0, 0.0, 0.9)  # 2 m north of the UGV
    return WorldTruth(3, 0.3, 0, (ahead,), VehicleState(5.0, 5.0, yaw=yaw),
                      VehicleState(5.0, 5.0, -12.0))


def test_the_scan_is_a_laser_scan_at_the_ugv_with_one_range_per_beam() -> None:
    scan = scan_frame(_truth(), LIDAR)
    assert len(scan.ranges) == 8
    # beams centred in 8 sectors of 2π from the heading: ±π/8 hit the disc ahead
    assert scan.start_angle == pytest.approx(-7 * math.pi / 8)
    assert scan.end_angle == pytest.approx(7 * math.pi / 8)
    hit = [math.isfinite(r) for r in scan.ranges]
    assert hit == [False, False, False, True, True, False, False, False]
    assert all(1.0 <= r <= 1.5 for r in scan.ranges[3:5])
    assert (scan.x, scan.y, scan.t) == (5.0, 5.0, 0.3)
    assert len(laser_scan(scan).encode()) > 8 * 4  # the ranges go out as a protobuf


def test_the_scan_turns_with_the_heading() -> None:
    east = scan_frame(_truth(yaw=math.pi / 2), LIDAR)
    # the disc is now on its left: the beams at -3π/8 and -5π/8 from the heading see it
    assert [math.isfinite(r) for r in east.ranges] == [False, True, True, False, False,
                                                       False, False, False]
    assert east.yaw == math.pi / 2


def test_the_converter_writes_scans_only_for_a_lidar() -> None:
    assert TOPICS[SCAN_TOPIC].schema_name == "foxglove.LaserScan"
    with_lidar = {o.topic for o in FoxgloveConverter(LIDAR).convert(_truth())}
    without = {o.topic for o in FoxgloveConverter(Scenario()).convert(_truth())}
    assert SCAN_TOPIC in with_lidar
    assert SCAN_TOPIC not in without
    assert with_lidar - without == {SCAN_TOPIC}
