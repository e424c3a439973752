"""Finding and building sensor models by name (docs/extending/sensors.md).

A sensor model is a class with ``footprint(uav) -> Footprint`` (the :class:`Sensor`
protocol): where, for the drone's pose, one sensor frame looks. Detection, noise and
clutter are the same for every sensor (:func:`uav_observer.sensor.sense`); the footprint
is what differs. It is built from the ``[sensor]`` table and its own settings:
``cls(config, params)``, ``params`` being the frozen dataclass ``cls.Params`` filled from
``[sensor.params]`` with the scenario's checks (None when the class has no ``Params``).
``sensor.footprint`` is found, in this order, as a built-in short name, as
``"package.module:Class"``, or in the entry point group ``uav_ugv_cosim.sensors``. Every
failure is one :class:`ScenarioError` line naming ``sensor.footprint`` or the key.
"""

from __future__ import annotations

import inspect
import math
from typing import Any, Protocol

from protocol.errors import ScenarioError
from protocol.messages import VehicleState
from protocol.plugins import check_params, find_plugin
from protocol.scenario import SensorConfig, build_table
from uav_observer.footprint import Disc, Footprint, Square

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "CameraSensor", "CircleSensor", "Sensor",
           "find_sensor", "make_sensor"]

ENTRY_POINT_GROUP = "uav_ugv_cosim.sensors"


class Sensor(Protocol):
    """A sensor model: the footprint of one frame taken from ``uav``'s pose."""

    def footprint(self, uav: VehicleState) -> Footprint: ...


class CircleSensor:
    """A disc of radius ``sensor.sensing_radius`` (m) around the UAV's ground point."""

    def __init__(self, config: SensorConfig, params: None = None) -> None:
        self.radius = config.sensing_radius

    def footprint(self, uav: VehicleState) -> Footprint:
        return Disc(uav.x, uav.y, self.radius)


class CameraSensor:
    """A nadir (straight-down, gimbal-stabilised) camera with full field of view
    ``sensor.field_of_view`` and a square image: a square of half-side
    ``h = altitude tan(fov / 2)`` centred on the ground point and turned by the UAV's yaw.
    Altitude is ``-uav.z`` (NED, z < 0 is up); at or below the ground the footprint is
    empty. Roll and pitch are ignored (the gimbal levels the camera)."""

    def __init__(self, config: SensorConfig, params: None = None) -> None:
        self.half_angle = config.field_of_view / 2.0

    def footprint(self, uav: VehicleState) -> Footprint:
        altitude = -uav.z if uav.z < 0.0 else 0.0
        return Square(uav.x, uav.y, altitude * math.tan(self.half_angle), uav.yaw)


BUILTIN: dict[str, type[Any]] = {"circle": CircleSensor, "camera": CameraSensor}
"""Built-in short names for ``sensor.footprint``."""


def find_sensor(name: str) -> type[Any]:
    """The sensor class called ``name``, checked against the protocol."""
    where = f"sensor.footprint: {name!r}"
    cls = find_plugin(name, kind="sensor", where=where, group=ENTRY_POINT_GROUP,
                      builtin=BUILTIN)
    if not inspect.isclass(cls) or not callable(getattr(cls, "footprint", None)):
        raise ScenarioError(f"{where}: not a sensor class (it needs a footprint(uav) method)")
    check_params(cls, where)
    found: type[Any] = cls
    return found


def make_sensor(config: SensorConfig) -> Sensor:
    """The sensor named by ``config.footprint``, built with its checked ``[sensor.params]``."""
    cls = find_sensor(config.footprint)
    params_cls = getattr(cls, "Params", None)
    if params_cls is None:
        if config.params:
            key = next(iter(config.params))
            raise ScenarioError(f"sensor.params.{key}: unknown key (sensor "
                                f"{config.footprint!r} takes no params)")
        params = None
    else:
        try:
            params = build_table(params_cls, config.params, "sensor.params")
        except (ValueError, TypeError) as exc:  # the sensor's own range checks
            raise ScenarioError(f"sensor.params.{exc}") from None
    sensor: Sensor = cls(config, params)
    return sensor
