"""The drone's map and density on the wire: packed cells, the codec, the beat, the
PlanState fields older recordings lack."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from protocol.codec import decode, encode
from protocol.errors import DecodeError, ScenarioError
from protocol.maps import (
    DensityEstimate,
    OccupancyMap,
    map_beat,
    pack_cells,
    unpack_cells,
)
from protocol.messages import PlanState
from protocol.scenario import Scenario, with_overrides


def _map(shape: tuple[int, int] = (7, 9)) -> tuple[OccupancyMap, np.ndarray]:
    cells = np.random.default_rng(1).random(shape) < 0.3
    m = OccupancyMap(tick=10, t=1.0, stamp_ns=5, version=3, resolution=0.25,
                     origin=(0.0, 0.0), shape=shape, occupied=pack_cells(cells),
                     known=pack_cells(~cells))
    return m, cells


def test_cells_survive_packing_and_the_codec_bit_for_bit() -> None:
    m, cells = _map()
    back = decode(encode(m), OccupancyMap)
    assert back == m
    assert (unpack_cells(back.occupied, back.shape) == cells).all()
    assert len(m.occupied) == (7 * 9 + 7) // 8  # one bit per cell


def test_a_payload_that_does_not_fit_the_shape_is_refused() -> None:
    m, _ = _map()
    with pytest.raises(ValueError, match="cannot hold a grid of shape"):
        unpack_cells(m.occupied, (20, 20))


def test_cells_that_are_not_bytes_are_a_decode_error_naming_the_field() -> None:
    raw = msgpack.unpackb(encode(_map()[0]))
    raw["known"] = "ones"
    with pytest.raises(DecodeError, match=r"OccupancyMap\.known: expected bytes"):
        decode(msgpack.packb(raw), OccupancyMap)


def test_density_round_trips() -> None:
    d = DensityEstimate(tick=3, t=0.3, stamp_ns=0, value=0.05, error=0.002, frames=4)
    assert decode(encode(d), DensityEstimate) == d


def test_the_beat_is_frame_zero_and_each_period_after() -> None:
    beats = [k for k in range(0, 35) if map_beat(k, 0.1, 1.0)]
    assert beats == [0, 10, 20, 30]
    assert [k for k in range(0, 12) if map_beat(k, 0.1, 0.5)] == [0, 5, 10]


def test_plan_records_without_the_radius_fields_still_decode() -> None:
    plan = PlanState(tick=1, t=0.1, case=2, critical_radius=3.0, density=0.04)
    assert decode(encode(plan), PlanState) == plan
    raw = msgpack.unpackb(encode(plan))
    del raw["critical_radius"], raw["density"]  # a recording made before they existed
    old = decode(msgpack.packb(raw), PlanState)
    assert (old.critical_radius, old.density) == (0.0, -1.0)
    del raw["case"]  # a field that was always there is still required
    with pytest.raises(DecodeError, match=r"PlanState\.case: missing field"):
        decode(msgpack.packb(raw), PlanState)


def test_the_drones_map_without_a_survey_is_one_line_naming_the_key() -> None:
    base = with_overrides(Scenario(), {"global_path.enabled": True})
    with pytest.raises(ScenarioError, match=r'^global_path\.map: .*needs uav\.mode = "survey"'):
        with_overrides(base, {"global_path.map": "drone"})
    with pytest.raises(ScenarioError, match=r"^mapping\.min_looks: 0 must be >= 1"):
        with_overrides(base, {"mapping.min_looks": 0})
