"""The drone's survey: its published map against the truth, its versions, its density."""

from __future__ import annotations

from protocol.maps import unpack_cells
from protocol.messages import Track, TrackList, TrackStatus, VehicleState
from protocol.scenario import Scenario, with_overrides
from protocol.terrain import TerrainItem, TerrainMap
from uav_observer.survey import Surveyor, map_geometry, true_cells

SCENARIO = with_overrides(Scenario(), {"map.width": 10.0, "map.height": 10.0,
                                       "uav.altitude": 12.0, "seed": 5})
TERRAIN = TerrainMap(0, 0.0, 0, (TerrainItem("terrain.discs[0]", "disc", (3.0, 7.0), 1.0),
                                 TerrainItem("terrain.walls[0]", "wall",
                                             (6.0, 1.0, 6.0, 6.0), 0.3)), 10.0, 10.0)
OVER_MAP = VehicleState(x=5.0, y=5.0, z=-12.0)
"""The default 8 m footprint over the middle of the 10 m map sees every cell."""


def _tracks(tick: int, points: list[tuple[float, float]]) -> TrackList:
    tracks = tuple(Track(i, x, y, 0.0, 0.0, (0.0,) * 16, 0.25, TrackStatus.CONFIRMED, 1, 1, ())
                   for i, (x, y) in enumerate(points))
    return TrackList(tick=tick, t=tick * 0.1, stamp_ns=0, tracks=tracks, source_tick=tick,
                     source_t=tick * 0.1)


def _run(scenario: Scenario, frames: int, points: list[tuple[float, float]] | None = None
         ) -> tuple[Surveyor, list]:
    survey, out = Surveyor(scenario, TERRAIN), []
    for k in range(frames):
        out.append(survey.update(OVER_MAP, _tracks(k, points or []), k, k * 0.1))
    return survey, out


def test_true_cells_are_the_centres_inside_terrain() -> None:
    cells = true_cells(TERRAIN, map_geometry(SCENARIO))
    r = SCENARIO.mapping.resolution
    assert cells[int(3.0 / r), int(7.0 / r)]  # the disc's centre cell
    assert cells[int(6.0 / r), int(3.0 / r)]  # on the wall
    assert not cells[0, 0]
    assert 0.05 < cells.mean() < 0.15


def test_the_published_map_agrees_with_the_truth_on_what_it_covers() -> None:
    survey, out = _run(SCENARIO, 30)
    last = [o.map for o in out if o.map is not None][-1]
    occupied = unpack_cells(last.occupied, last.shape)
    known = unpack_cells(last.known, last.shape)
    assert known.all()
    agreement = (occupied[known] == survey.truth[known]).mean()
    assert agreement >= 0.99
    assert occupied.sum() > 0  # it is not an empty map that agrees on free cells


def test_cells_need_their_looks_before_they_are_published() -> None:
    _, out = _run(with_overrides(SCENARIO, {"mapping.min_looks": 5}), 11)
    first, second = out[0].map, out[10].map
    assert first is not None
    assert second is not None
    assert not unpack_cells(first.known, first.shape).any()  # one look of five
    assert unpack_cells(second.known, second.shape).all()


def test_the_map_goes_out_on_every_beat_and_its_version_moves_only_when_it_changes() -> None:
    _, out = _run(SCENARIO, 41)
    maps = [o.map for o in out if o.map is not None]
    assert [m.tick for m in maps] == [0, 10, 20, 30, 40]
    versions = [m.version for m in maps]
    assert versions[0] == 1
    for a, b in zip(maps, maps[1:], strict=False):
        same = (a.occupied, a.known) == (b.occupied, b.known)
        assert b.version == a.version + (0 if same else 1)


def test_the_same_seed_gives_the_same_maps_and_another_seed_other_ones() -> None:
    one = [o.map for o in _run(SCENARIO, 21)[1] if o.map is not None]
    again = [o.map for o in _run(SCENARIO, 21)[1] if o.map is not None]
    other = [o.map for o in _run(with_overrides(SCENARIO, {"seed": 6}), 21)[1]
             if o.map is not None]
    assert one == again
    assert [m.occupied for m in one] != [m.occupied for m in other] or (
        [m.known for m in one] != [m.known for m in other])


def test_the_density_counts_confirmed_tracks_over_the_free_area_seen() -> None:
    survey, out = _run(SCENARIO, 21, [(1.0, 1.0), (8.0, 8.0), (2.0, 4.0)])
    densities = [o.density for o in out if o.density is not None]
    assert densities[0].value == -1.0  # one frame: no estimate yet
    free = (~survey.truth).sum() * SCENARIO.mapping.resolution ** 2
    assert abs(densities[-1].value - 3 / free) < 0.1 * 3 / free
    assert densities[-1].frames == 21
    assert survey.last_density == densities[-1]


def test_a_cell_mapped_occupied_stays_so_while_its_belief_favours_occupied() -> None:
    # a poor detector: two misses take a saturated cell below the threshold, but not to 0
    scenario = with_overrides(SCENARIO, {"mapping.hit_probability": 0.6})
    survey, last, held = Surveyor(scenario, TERRAIN), None, 0
    threshold = scenario.mapping.occupied_log_odds
    for k in range(400):
        m = survey.update(OVER_MAP, _tracks(k, []), k, k * 0.1).map
        if m is None:
            continue
        occupied = unpack_cells(m.occupied, m.shape)
        log_odds = survey.belief.log_odds
        if last is not None:
            wavering = last & (log_odds > 0.0) & (log_odds <= threshold)
            held += int(wavering.sum())
            assert occupied[wavering].all()  # not shown free while believed occupied
            assert not occupied[last & (log_odds <= 0.0)].any()  # the belief turned: free
        last = occupied
    assert held > 0  # the case arose: cells below the threshold kept on the map
