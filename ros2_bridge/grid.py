"""The drone's occupancy map (``uav/map``) as nav_msgs/OccupancyGrid on ``/map``.

The protocol's grid has rows along NED x (north) and columns along NED y (east) from the
corner ``origin``; ROS 2's is row-major with columns along the origin pose's x and rows
along its y. In ENU (x east, y north) those are the same two axes, so with the origin at
``enu(origin)`` and an identity orientation the cell order is the protocol's, unchanged:
``width`` = columns, ``height`` = rows, ``data[row * width + col]``. A cell is 100 when
known and occupied, 0 when known and free, -1 when unknown (``known`` unset): the map
publishes beliefs thresholded to two values, so no value in between appears.
"""

from __future__ import annotations

import numpy as np

from protocol.maps import OccupancyMap, unpack_cells
from ros2_bridge.convert import MAP, enu, stamp
from ros2_bridge.msgs import Header, MapMetaData, OccupancyGrid, Point, Pose

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "grid_of", "grid_values"]

OCCUPIED, FREE, UNKNOWN = 100, 0, -1
"""nav_msgs/OccupancyGrid cell values (occupancy probability in %, -1 unknown)."""


def grid_values(occupancy: OccupancyMap) -> list[int]:
    """The map's cells, row-major, as OccupancyGrid values (raises ValueError when the
    packed bits do not fit the shape)."""
    shape = tuple(occupancy.shape)
    occupied = unpack_cells(occupancy.occupied, shape)
    known = unpack_cells(occupancy.known, shape)
    values = np.where(known, np.where(occupied, OCCUPIED, FREE), UNKNOWN)
    return [int(v) for v in values.ravel()]


def grid_of(occupancy: OccupancyMap) -> OccupancyGrid:
    """nav_msgs/OccupancyGrid of ``occupancy`` in ``map``, stamped with its simulation time
    (``map_load_time`` too: when this version was made)."""
    rows, cols = (int(n) for n in occupancy.shape)
    x, y, _ = enu(*occupancy.origin)
    info = MapMetaData(map_load_time=stamp(occupancy.t), resolution=occupancy.resolution,
                       width=cols, height=rows, origin=Pose(position=Point(x=x, y=y)))
    return OccupancyGrid(header=Header(stamp=stamp(occupancy.t), frame_id=MAP), info=info,
                         data=grid_values(occupancy))
