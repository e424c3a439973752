"""Sensor models by name: built-ins, 'module:Class', entry points, and one-line refusals."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from protocol.errors import ScenarioError
from protocol.messages import VehicleState
from protocol.scenario import Scenario, SensorConfig, with_overrides
from uav_observer import make_observer
from uav_observer.footprint import Disc, Square
from uav_observer.sensors import ENTRY_POINT_GROUP, make_sensor

UAV = VehicleState(x=5.0, y=4.0, z=-3.0, yaw=0.5)


def test_the_built_ins_give_a_disc_and_a_turned_square() -> None:
    assert make_sensor(SensorConfig(sensing_radius=2.5)).footprint(UAV) == Disc(5.0, 4.0, 2.5)
    square = make_sensor(SensorConfig(footprint="camera")).footprint(UAV)
    assert isinstance(square, Square)
    assert (square.x, square.y, square.yaw) == (5.0, 4.0, 0.5)
    assert square.half_side == pytest.approx(3.0)  # 3 m up, 90 degrees full view


def test_an_unknown_name_is_one_line_with_did_you_mean() -> None:
    with pytest.raises(ScenarioError) as err:
        make_sensor(SensorConfig(footprint="camra"))
    message = str(err.value)
    assert message.startswith("sensor.footprint: 'camra': unknown sensor (did you mean 'camera'?")
    assert "\n" not in message


def test_ideal_perception_still_refuses_an_unknown_sensor() -> None:
    """The pictures draw the footprint of every run, so a bad name fails at the start."""
    with pytest.raises(ScenarioError, match="sensor.footprint: 'Circle'"):
        make_observer(with_overrides(Scenario(), {"sensor.footprint": "Circle"}))


def _plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A sensor package installed the way pip leaves one: a module and its dist-info with
    the entry point, on the path."""
    (tmp_path / "strip_sensor.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        import numpy as np
        from uav_observer.footprint import ConvexPolygon

        class StripSensor:
            @dataclass(frozen=True, slots=True)
            class Params:
                width: float = 1.0

            def __init__(self, config, params):
                self.width = params.width

            def footprint(self, uav):
                w = self.width / 2
                return ConvexPolygon(np.array([(uav.x - 10, uav.y - w), (uav.x + 10, uav.y - w),
                                               (uav.x + 10, uav.y + w), (uav.x - 10, uav.y + w)]))
    '''))
    info = tmp_path / "strip_sensor-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: strip-sensor\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nstrip = strip_sensor:StripSensor\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "strip_sensor", raising=False)


def test_an_entry_point_sensor_is_found_with_its_params(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    _plugin(tmp_path, monkeypatch)
    sensor = make_sensor(SensorConfig(footprint="strip", params={"width": 2.0}))
    assert sensor.footprint(UAV).area == pytest.approx(40.0)
    with pytest.raises(ScenarioError) as err:
        make_sensor(SensorConfig(footprint="strip", params={"widht": 2.0}))
    assert str(err.value).startswith("sensor.params.widht: unknown key (did you mean 'width'?)")
    with pytest.raises(ScenarioError, match="did you mean 'strip'"):
        make_sensor(SensorConfig(footprint="stripe"))


def test_a_built_in_takes_no_params() -> None:
    with pytest.raises(ScenarioError, match=r"sensor.params.size: unknown key \(sensor 'circle'"):
        make_sensor(SensorConfig(params={"size": 1.0}))


def test_a_class_without_footprint_is_refused() -> None:
    with pytest.raises(ScenarioError, match="not a sensor class"):
        make_sensor(SensorConfig(footprint="protocol.messages:VehicleState"))
