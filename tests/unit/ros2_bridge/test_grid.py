"""The drone's map as nav_msgs/OccupancyGrid: cell order, values, geometry in ENU."""

import numpy as np
import pytest

from protocol.maps import OccupancyMap, pack_cells
from ros2_bridge.grid import grid_of, grid_values
from ros2_bridge.msgs import OccupancyGrid


def occupancy(occupied: np.ndarray, known: np.ndarray) -> OccupancyMap:
    return OccupancyMap(tick=30, t=3.0, stamp_ns=0, version=2, resolution=0.25,
                        origin=(1.0, 2.0), shape=occupied.shape,
                        occupied=pack_cells(occupied), known=pack_cells(known))


def test_cells_are_100_occupied_0_free_minus_1_unknown_in_row_major_order() -> None:
    # 2 rows (along north) x 3 columns (along east)
    occupied = np.array([[1, 0, 0], [0, 0, 1]], dtype=bool)
    known = np.array([[1, 1, 0], [0, 1, 1]], dtype=bool)
    assert grid_values(occupancy(occupied, known)) == [100, 0, -1, -1, 0, 100]


def test_geometry_is_enu_width_along_east_height_along_north() -> None:
    grid = grid_of(occupancy(np.zeros((2, 3), bool), np.ones((2, 3), bool)))
    info = grid.info
    assert (info.width, info.height, info.resolution) == (3, 2, 0.25)
    # the NED corner (x north 1, y east 2) is ENU (2, 1)
    assert (info.origin.position.x, info.origin.position.y) == (2.0, 1.0)
    assert info.origin.orientation.w == 1.0
    assert grid.header.frame_id == "map"
    assert (grid.header.stamp.sec, info.map_load_time.sec) == (3, 3)


def test_cell_col_row_lies_at_the_ned_cell_it_came_from() -> None:
    occupied = np.zeros((4, 5), bool)
    occupied[3, 1] = True  # NED x in [1.75, 2.0), y in [2.25, 2.5)
    grid = grid_of(occupancy(occupied, np.ones((4, 5), bool)))
    index = grid.data.index(100)
    row, col = divmod(index, grid.info.width)
    east = grid.info.origin.position.x + (col + 0.5) * grid.info.resolution
    north = grid.info.origin.position.y + (row + 0.5) * grid.info.resolution
    assert (north, east) == (1.875, 2.375)


def test_the_grid_round_trips_through_cdr() -> None:
    grid = grid_of(occupancy(np.eye(3, dtype=bool), np.ones((3, 3), bool)))
    back = OccupancyGrid.deserialize(grid.serialize())
    assert list(back.data) == grid.data
    assert back.info.width == 3


def test_bits_that_do_not_fit_the_shape_are_refused() -> None:
    bad = OccupancyMap(tick=0, t=0.0, stamp_ns=0, version=1, resolution=0.25,
                       origin=(0.0, 0.0), shape=(100, 100), occupied=b"\x00",
                       known=b"\x00")
    with pytest.raises(ValueError, match="cannot hold"):
        grid_values(bad)
