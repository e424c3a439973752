"""The drone's map as a Foxglove grid: the recording's ``/uav/map`` cells are the map's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from compose.record.foxglove_grid import GRID_TOPIC, grid_of, read_grid
from compose.record.recorder import McapRecorder
from compose.run.inprocess import run_episode
from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.maps import OccupancyMap, pack_cells, unpack_cells
from protocol.scenario import load_scenario, with_overrides

KEYS = RunKeys("unit")
ROOT = Path(__file__).resolve().parents[3]


def _map(occupied: np.ndarray, known: np.ndarray) -> OccupancyMap:
    return OccupancyMap(tick=10, t=1.0, stamp_ns=0, version=3, resolution=0.5,
                        origin=(1.0, 2.0), shape=occupied.shape, occupied=pack_cells(occupied),
                        known=pack_cells(known))


def test_a_grid_holds_the_cells_as_the_map_indexes_them() -> None:
    rng = np.random.default_rng(7)
    occupied, known = rng.random((5, 3)) < 0.3, rng.random((5, 3)) < 0.8
    back = read_grid(grid_of(_map(occupied, known)).encode())
    assert back[0].shape == (5, 3)  # (along x, along y), not transposed
    assert np.array_equal(back[0], occupied)
    assert np.array_equal(back[1], known)


def test_a_recording_of_a_survey_carries_each_map_as_a_grid(tmp_path: Path) -> None:
    shipped = load_scenario(ROOT / "compose" / "scenarios" / "terrain-random.toml")
    result = run_episode(with_overrides(shipped, {"obstacles.count": 1}), record=True)
    assert result.recording is not None
    assert result.recording.maps
    out = tmp_path / "run.mcap"
    rec = McapRecorder(out, KEYS)
    for m in result.recording.maps:
        rec.write(KEYS.uav_map, encode(m), 0)
    rec.close()
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {ch.topic: summary.schemas[ch.schema_id].name
                   for ch in summary.channels.values() if ch.schema_id}
        grids = [m.data for _, _, m in reader.iter_messages(topics=[GRID_TOPIC])]
    assert schemas[GRID_TOPIC] == "foxglove.Grid"
    assert len(grids) == len(result.recording.maps)
    for data, m in zip(grids, result.recording.maps, strict=True):
        occupied, known = read_grid(data)
        assert np.array_equal(occupied, unpack_cells(m.occupied, m.shape))
        assert np.array_equal(known, unpack_cells(m.known, m.shape))
    assert unpack_cells(result.recording.maps[-1].occupied, m.shape).any()  # terrain seen
