"""A sensor model of one's own: a nadir camera with a 4:3 image instead of a square one.

The whole sensor is this class. ``footprint`` says where one frame looks for the drone's
pose; :class:`uav_observer.footprint.ConvexPolygon` answers "is this point inside", draws
the clutter uniformly over it and gives the outline that every picture draws. Detection,
noise and clutter come from the ``[sensor]`` table as for the built-in sensors.

Use it with ``sensor.footprint = "rect_camera:RectCamera"`` (this folder on the path),
or register it in a package's ``pyproject.toml``::

    [project.entry-points."uav_ugv_cosim.sensors"]
    rect-camera = "rect_camera:RectCamera"

and write ``sensor.footprint = "rect-camera"``. Its settings go in ``[sensor.params]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.messages import VehicleState
from protocol.scenario import SensorConfig
from uav_observer.footprint import ConvexPolygon, Footprint


class RectCamera:
    """A gimbal-levelled nadir camera whose image is ``aspect`` times wider across the
    heading than it is long along it; ``sensor.field_of_view`` is the full angle along."""

    @dataclass(frozen=True, slots=True)
    class Params:
        aspect: float = 4.0 / 3.0
        """Image width across the heading over its length along it."""

        def __post_init__(self) -> None:
            if not self.aspect > 0:
                raise ValueError(f"aspect: {self.aspect!r} must be > 0")

    def __init__(self, config: SensorConfig, params: RectCamera.Params) -> None:
        self.tan_half = math.tan(config.field_of_view / 2.0)
        self.aspect = params.aspect

    def footprint(self, uav: VehicleState) -> Footprint:
        altitude = max(-uav.z, 0.0)
        along = altitude * self.tan_half
        across = along * self.aspect
        c, s = math.cos(uav.yaw), math.sin(uav.yaw)
        corners = [(u * along, v * across) for u, v in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        # body (along, across) -> map (x north, y east)
        return ConvexPolygon(np.array([(uav.x + u * c - v * s, uav.y + u * s + v * c)
                                       for u, v in corners]))
