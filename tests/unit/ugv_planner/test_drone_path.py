"""The global path on the drone's map: waiting for it, planning on it, replanning."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, box

from protocol.errors import NoGlobalPath, ScenarioError
from protocol.maps import DensityEstimate, OccupancyMap, pack_cells
from protocol.messages import Track, TrackList, TrackStatus, VehicleState
from protocol.scenario import Scenario, with_overrides
from ugv_planner.drone_path import (
    LOCAL_CLEARANCE,
    MIN_COVERAGE,
    WIDEST_TOLERANCE,
    DroneMapPlanner,
    drone_terrain,
)
from ugv_planner.registry import make_planner

SCENARIO = with_overrides(Scenario(), {
    "map.width": 10.0, "map.height": 10.0, "ugv.start": [1.0, 5.0], "waypoints": [[9.0, 5.0]],
    "uav.mode": "survey", "global_path.enabled": True, "global_path.map": "drone",
    "planner.name": "straight"})
R = 0.25
SHAPE = (40, 40)
REACH = R * math.sqrt(2) / 2
"""How far an item's corner can reach beyond its cells' squares: half a cell's diagonal."""
NO_TRACKS = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_tick=0, source_t=0.0)


def _map(version: int, occupied: np.ndarray, known: np.ndarray | None = None) -> OccupancyMap:
    known = np.ones(SHAPE, bool) if known is None else known
    return OccupancyMap(tick=0, t=0.0, stamp_ns=0, version=version, resolution=R,
                        origin=(0.0, 0.0), shape=SHAPE, occupied=pack_cells(occupied),
                        known=pack_cells(known))


def _wall(x: float, y0: float, y1: float) -> np.ndarray:
    """Cells of a wall across x = ``x`` from y0 to y1 (rows along x, columns along y)."""
    cells = np.zeros(SHAPE, bool)
    cells[int(x / R), int(y0 / R):int(y1 / R)] = True
    return cells


def _plan(planner: DroneMapPlanner, x: float = 1.0, y: float = 5.0, tick: int = 0):
    return planner.plan(NO_TRACKS, VehicleState(x=x, y=y), tick, tick * 0.1)


def test_it_holds_the_ugv_until_a_map_covers_the_grid() -> None:
    planner = DroneMapPlanner(SCENARIO)
    command, plan = _plan(planner)
    assert (command.vx, command.vy, planner.path) == (0.0, 0.0, ())  # station at the start
    half = np.zeros(SHAPE, bool)
    half[:20] = True  # half the grid seen: not enough
    planner.see_map(_map(1, np.zeros(SHAPE, bool), half))
    command, plan = _plan(planner)
    assert (command.vx, command.vy, planner.path) == (0.0, 0.0, ())
    planner.see_map(_map(2, np.zeros(SHAPE, bool)))
    command, plan = _plan(planner)
    assert command.vx > 0.0  # straight for the goal on an empty map
    assert planner.path == ((9.0, 5.0),)


def test_the_path_goes_around_what_the_drone_mapped() -> None:
    planner = DroneMapPlanner(SCENARIO)
    planner.see_map(_map(1, _wall(5.0, 2.0, 8.0)))
    _plan(planner)
    line = LineString([(1.0, 5.0), *planner.path])
    assert not line.intersects(box(5.0, 2.0, 5.0 + R, 8.0).buffer(SCENARIO.ugv.radius))
    assert planner.path[-1] == (9.0, 5.0)
    assert len(planner.path) > 1


def test_a_new_version_that_blocks_the_leg_replans_and_one_that_does_not_keeps_it() -> None:
    planner = DroneMapPlanner(SCENARIO)
    planner.see_map(_map(1, np.zeros(SHAPE, bool)))
    _plan(planner)
    assert (planner.replans, planner.path) == (1, ((9.0, 5.0),))
    far = np.zeros(SHAPE, bool)
    far[2, 35] = True  # a new cell far off the straight leg
    planner.see_map(_map(2, far))
    _plan(planner, tick=1)
    assert planner.replans == 1  # nothing on the way: the path stands
    planner.see_map(_map(3, far | _wall(6.0, 3.0, 7.0)))
    _plan(planner, x=2.0, tick=2)
    assert planner.replans == 2
    assert planner.path != ((9.0, 5.0),)
    planner.see_map(_map(3, np.zeros(SHAPE, bool)))  # an old version is ignored
    _plan(planner, x=2.0, tick=3)
    assert planner.replans == 2


@pytest.mark.parametrize(("y", "searches"), [(6.5, 1), (5.75, 2)])
def test_a_version_that_keeps_the_path_still_reaches_the_local_planners_view(
        y: float, searches: int) -> None:
    """A cell mapped beside the leg, off its corridor (no search) or in it (a search that
    keeps the path): either way the local planner's view has it from that version on."""
    planner = DroneMapPlanner(dataclasses.replace(
        SCENARIO, planner=dataclasses.replace(SCENARIO.planner, name="sampling")))
    planner.see_map(_map(1, _wall(5.0, 7.0, 9.5)))
    _plan(planner)
    assert (planner.replans, planner.path) == (1, ((9.0, 5.0),))
    beside = _wall(5.0, 7.0, 9.5)
    beside[int(5.0 / R), int(y / R)] = True
    planner.see_map(_map(2, beside))
    _plan(planner, x=2.0, tick=1)
    assert (planner.searches, planner.replans, planner.path) == (searches, 1, ((9.0, 5.0),))
    view = planner._inner._terrain  # the local planner's view of the map
    assert view is not None
    inside = view.inside(np.array([[complex(5.1, y + 0.1), 5.1 + 7.5j, 5.1 + 2.0j]]))
    assert inside.tolist() == [[True, True, False]]


def test_drone_terrain_is_the_occupied_squares_grown_round_on_request() -> None:
    cells = np.zeros(SHAPE, bool)
    cells[8, 8] = True  # the square [2, 2.25] x [2, 2.25]
    terrain = drone_terrain(_map(1, cells), 10.0, 10.0)
    assert len(terrain.items) == 1
    xs, ys = terrain.items[0].points[::2], terrain.items[0].points[1::2]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((2.0, 2.25, 2.0, 2.25))
    assert terrain.source == "drone"
    grown = drone_terrain(_map(1, cells), 10.0, 10.0, growth=0.125).items[0].points
    xy = np.reshape(grown, (-1, 2))
    assert (xy.min(axis=0), xy.max(axis=0)) == (pytest.approx((1.875,) * 2),
                                                pytest.approx((2.375,) * 2))
    # round: the corner is grown by 0.125 m along its diagonal, not by 0.125 * sqrt(2)
    corner = np.hypot(xy[:, 0] - 2.25, xy[:, 1] - 2.25)[(xy[:, 0] > 2.25) & (xy[:, 1] > 2.25)]
    assert corner.max() == pytest.approx(0.125, abs=1e-9)


AUTO = with_overrides(Scenario(), {"mapping.enabled": True, "planner.name": "paper",
                                   "planner.params.critical_radius": "auto"})


def test_auto_radius_follows_the_density_through_the_shipped_table() -> None:
    planner = make_planner(AUTO)
    plan = planner.plan(NO_TRACKS, VehicleState(x=0.0, y=0.0), 0, 0.0)[1]
    assert (plan.critical_radius, plan.density) == (3.0, -1.0)  # the fallback, no estimate
    planner.see_density(DensityEstimate(tick=1, t=0.1, stamp_ns=0, value=0.01, error=0.001,
                                        frames=2))
    plan = planner.plan(NO_TRACKS, VehicleState(x=0.0, y=0.0), 1, 0.1)[1]
    assert (plan.critical_radius, plan.density) == (4.0, 0.01)  # Fig. 5's best at n = 1
    planner.see_density(DensityEstimate(tick=2, t=0.2, stamp_ns=0, value=-1.0, error=-1.0,
                                        frames=1))
    assert planner.plan(NO_TRACKS, VehicleState(x=0.0, y=0.0), 2, 0.2)[1].critical_radius == 4.0


def test_auto_radius_without_a_density_is_one_line_naming_the_key() -> None:
    with pytest.raises(ScenarioError, match=r'^planner\.params\.critical_radius: "auto" needs'):
        make_planner(with_overrides(AUTO, {"mapping.enabled": False}))
    with pytest.raises(ScenarioError, match=r"critical_radius: expected a number or 'auto'"):
        make_planner(with_overrides(AUTO, {"planner.params.critical_radius": "fast"}))


def test_a_replan_keeps_the_paper_planners_obstacle_memory() -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "paper"})
    planner = DroneMapPlanner(scenario)
    planner.see_map(_map(1, np.zeros(SHAPE, bool)))
    _plan(planner)
    inner = planner._inner
    walker = TrackList(tick=1, t=0.1, stamp_ns=0, source_tick=1, source_t=0.1, tracks=(
        Track(7, 4.0, 5.0, 0.0, 0.0, (0.0,) * 16, 0.25, TrackStatus.CONFIRMED),))
    planner.plan(walker, VehicleState(x=1.5, y=5.0), 1, 0.1)
    assert 7 in inner.state.memory
    planner.see_map(_map(2, _wall(6.0, 3.0, 7.0)))
    later = dataclasses.replace(walker, tick=2, t=0.2, source_tick=2, source_t=0.2)
    planner.plan(later, VehicleState(x=2.0, y=5.0), 2, 0.2)
    assert planner.replans == 2
    assert planner._inner is inner  # the same local planner, on the new waypoints
    assert len(inner.state.memory[7]) == 2
    assert inner.state.waypoint_index == 0


def test_waiting_for_the_map_sampling_steps_out_of_a_walkers_way() -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "sampling"})
    planner = DroneMapPlanner(scenario)
    quiet = _plan(planner)[0]
    assert (quiet.vx, quiet.vy) == (0.0, 0.0)  # nothing near: it stays at the start
    # a walker 1 m away heading straight at the waiting UGV
    walker = TrackList(tick=1, t=0.1, stamp_ns=0, source_tick=1, source_t=0.1, tracks=(
        Track(3, 2.0, 5.0, -1.5, 0.0, (0.0,) * 16, 0.25, TrackStatus.CONFIRMED),))
    command, _ = planner.plan(walker, VehicleState(x=1.0, y=5.0), 1, 0.1)
    assert math.hypot(command.vx, command.vy) > 0.5
    assert planner.path == ()  # still no global path: it only dodged


def test_a_change_away_from_the_path_is_not_searched_one_in_its_corridor_is() -> None:
    planner = DroneMapPlanner(SCENARIO)
    planner.see_map(_map(1, np.zeros(SHAPE, bool)))
    _plan(planner)
    assert (planner.searches, planner.path) == (1, ((9.0, 5.0),))
    planner.see_map(_map(2, _wall(5.0, 8.0, 9.5)))  # 3 m beside the leg
    _plan(planner, tick=1)
    assert (planner.searches, planner.path) == (1, ((9.0, 5.0),))
    # a cell whose square comes within the path's clearance of the leg
    near = _wall(5.0, 8.0, 9.5)
    near[int(5.0 / R), int(5.25 / R)] = True
    planner.see_map(_map(3, near))
    _plan(planner, tick=2)
    assert planner.searches == 2
    assert planner.replans == 2
    assert len(planner.path) > 1


def test_a_ugv_pushed_off_the_path_behind_a_mapped_box_is_searched_again() -> None:
    """The box is on the map from the first version; the UGV leaves the path (out of a
    walker's way) to where the straight leg to its waypoint runs through the box. The next
    version changes a cell far from both, and the path is searched again from the UGV."""
    planner = DroneMapPlanner(SCENARIO)
    boxed = np.zeros(SHAPE, bool)
    boxed[int(4.0 / R):int(6.0 / R), int(3.0 / R):int(4.25 / R)] = True
    planner.see_map(_map(1, boxed))
    _plan(planner)
    assert (planner.searches, planner.path) == (1, ((9.0, 5.0),))
    far = boxed.copy()
    far[2, 35] = True
    planner.see_map(_map(2, far))
    _plan(planner, x=3.0, y=3.5, tick=1)
    assert planner.searches == 2
    assert planner.replans == 2
    legs = LineString([(3.0, 3.5), *planner.path])
    assert not legs.intersects(box(4.0, 3.0, 6.0, 4.25).buffer(SCENARIO.ugv.radius))


def _gap(width: float) -> np.ndarray:
    """A wall across x = 5 with a gap of ``width`` (m) at y = 5."""
    return _wall(5.0, 0.0, 5.0 - width / 2) | _wall(5.0, 5.0 + width / 2, 10.0)


def test_a_gap_shut_at_the_full_clearance_is_crossed_by_the_widest_path_open_to_sampling(
) -> None:
    sampling = with_overrides(SCENARIO, {"planner.name": "sampling",
                                         "global_path.margin": 0.4})
    # the margin beyond the squares grown by half a cell's diagonal, the local planner's view
    full = sampling.ugv.radius + sampling.global_path.margin + REACH
    # four free cells (1 m) between the squares: shut at the full clearance (2 x 0.775 m);
    # grown by half a cell first (0.75 m) it was shut at the narrow one (2 x 0.38 m)
    planner = DroneMapPlanner(sampling)
    planner.see_map(_map(1, _gap(1.0)))
    _plan(planner)
    assert planner.path[-1] == (9.0, 5.0)
    # the widest: the search grid's centres pass 0.45 m from the squares
    assert 0.45 - WIDEST_TOLERANCE <= planner._path_clearance < full
    legs = LineString([(1.0, 5.0), *planner.path])
    squares = box(5.0, 0.0, 5.25, 4.5).union(box(5.0, 5.5, 5.25, 10.0))
    assert legs.distance(squares) >= planner._path_clearance - 1e-3
    # sampling's view keeps the path's legs open (its squares grown by what is left)
    assert not planner._inner._terrain.blocked.intersects(legs)
    wide = DroneMapPlanner(sampling)
    wide.see_map(_map(1, _gap(2.0)))
    _plan(wide)
    assert wide._path_clearance == full
    # at the full clearance sampling's squares are grown by half a cell's diagonal, the
    # farthest a box's corner can reach beyond them
    grown, keep = wide._inner._terrain.blocked, sampling.ugv.radius + LOCAL_CLEARANCE
    assert grown.contains(shapely.Point(5.125, 4.0 + REACH + keep - 0.01))
    assert not grown.contains(shapely.Point(5.125, 4.0 + REACH + keep + 0.01))


def test_the_path_keeps_the_margin_beyond_the_local_planners_view() -> None:
    """As on the true map: what the local planner keeps (its view, the squares grown by
    half a cell's diagonal, plus its 0.02 m) and the margin beyond it, so that a robot that reached
    a waypoint within the goal tolerance still finds the next leg open."""
    sampling = with_overrides(SCENARIO, {"planner.name": "sampling"})
    planner = DroneMapPlanner(sampling)
    planner.see_map(_map(1, _wall(5.0, 2.0, 8.0)))
    _plan(planner)
    legs = LineString([(1.0, 5.0), *planner.path])
    margin = sampling.global_path.margin
    assert legs.distance(box(5.0, 2.0, 5.0 + R, 8.0)) >= (
        sampling.ugv.radius + REACH + margin - 1e-3)
    view = planner._inner._terrain.blocked  # the grown squares plus radius + 0.02 m
    assert legs.distance(view) >= margin - LOCAL_CLEARANCE - 1e-3


def test_the_local_view_covers_a_box_corner_poking_diagonally_into_a_free_cell() -> None:
    """A cell is occupied when its centre is in an item, so a box's corner can reach half
    a cell's diagonal beyond its squares' corner: the robot touched one grown by half a
    cell."""
    cells = np.zeros(SHAPE, bool)
    cells[int(5.0 / R):int(6.0 / R), int(7.0 / R):int(8.0 / R)] = True  # [5, 6] x [7, 8]
    planner = DroneMapPlanner(with_overrides(SCENARIO, {"planner.name": "sampling"}))
    planner.see_map(_map(1, cells))
    _plan(planner)
    keep = SCENARIO.ugv.radius + LOCAL_CLEARANCE
    view = planner._inner._terrain.blocked
    for corner, out in (((6.0, 7.0), (1, -1)), ((5.0, 7.0), (-1, -1))):
        d = (REACH + keep - 0.005) / math.sqrt(2)
        assert view.contains(shapely.Point(corner[0] + out[0] * d, corner[1] + out[1] * d))


@pytest.mark.parametrize(("spare", "growth"), [
    (0.40, REACH),                # a full path: the diagonal, with room to spare
    (REACH + 0.05, REACH),        # just the slack beyond the diagonal
    (0.20, 0.15),                 # what leaves the slack, above half a cell
    (0.174, R / 2),               # less: half a cell (the robot 4 cm off the leg moves on)
    (0.10, 0.10),                 # the widest path's narrowest: what it leaves
])
def test_the_local_view_grows_to_the_diagonal_only_where_the_legs_keep_a_slack(
        spare: float, growth: float) -> None:
    planner = DroneMapPlanner(SCENARIO)
    clearance = SCENARIO.ugv.radius + LOCAL_CLEARANCE + spare
    assert planner._local_growth(_map(1, np.zeros(SHAPE, bool)), clearance) == (
        pytest.approx(growth))


def test_a_gap_too_narrow_for_the_body_at_the_edges_worst_is_no_path() -> None:
    # three free cells (0.75 m): the body fits only within 0.125 m of the middle, where
    # the search grid has no centre; the edge may lie half a cell beyond the squares
    planner = DroneMapPlanner(with_overrides(SCENARIO, {"planner.name": "sampling"}))
    planner.see_map(_map(1, _gap(0.75)))
    with pytest.raises(NoGlobalPath):
        _plan(planner)


def test_while_waiting_sampling_is_given_the_mapped_cells_and_the_unseen_ground() -> None:
    sampling = with_overrides(SCENARIO, {"planner.name": "sampling"})
    planner = DroneMapPlanner(sampling)
    _plan(planner)
    seen = np.zeros(SHAPE, bool)
    seen[:, :22] = True  # y < 5.5 seen, the rest not yet: too little for a path
    assert seen.mean() < MIN_COVERAGE
    occupied = np.zeros(SHAPE, bool)
    occupied[4:8, 16:18] = True  # a block at x in [1, 2], y in [4, 4.5]
    planner.see_map(_map(1, occupied, seen))
    _plan(planner, tick=1)
    assert planner.path == ()
    keeper = planner._station
    points = np.array([1.5 + 4.2j, 1.0 + 6.0j, 1.0 + 5.0j, 1.0 + 5.05j, 3.0 + 5.0j])
    # the mapped block is terrain to it; the unseen ground is charged, bar the disc the
    # scenario keeps free round the start; ground the drone saw free is neither
    assert keeper._terrain.inside(points).tolist() == [True, False, False, False, False]
    assert keeper._unseen.inside(points).tolist() == [False, True, False, False, False]


def test_waiting_sampling_steps_onto_seen_ground_rather_than_unseen() -> None:
    sampling = with_overrides(SCENARIO, {"planner.name": "sampling"})
    planner = DroneMapPlanner(sampling)
    _plan(planner)
    seen = np.zeros(SHAPE, bool)
    seen[:, :20] = True  # y < 5 seen free, y > 5 not yet
    planner.see_map(_map(1, np.zeros(SHAPE, bool), seen))
    # a walker 1 m away heading straight at the waiting UGV: either side is a way out
    walker = TrackList(tick=1, t=0.1, stamp_ns=0, source_tick=1, source_t=0.1, tracks=(
        Track(3, 2.0, 5.0, -1.5, 0.0, (0.0,) * 16, 0.25, TrackStatus.CONFIRMED),))
    command, _ = planner.plan(walker, VehicleState(x=1.0, y=5.0), 1, 0.1)
    assert math.hypot(command.vx, command.vy) > 0.5
    assert command.vy < 0.0  # onto the ground the drone saw


def test_a_replan_hands_sampling_the_new_waypoints_and_keeps_its_state() -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "sampling"})
    planner = DroneMapPlanner(scenario)
    planner.see_map(_map(1, np.zeros(SHAPE, bool)))
    _plan(planner)
    inner, accel = planner._inner, planner._inner._accel
    planner.see_map(_map(2, _wall(6.0, 3.0, 7.0)))
    command, plan = _plan(planner, x=2.0, tick=1)
    assert planner.replans == 2
    assert planner._inner is inner
    assert inner._accel is accel
    assert plan.waypoint_index == 0
    first = planner.path[0]
    heading = math.atan2(first[1] - 5.0, first[0] - 2.0)
    assert abs(math.atan2(command.vy, command.vx) - heading) < 0.5  # towards the new one
