"""The sensor model's disc loop against its array form, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import SensorConfig
from uav_observer.footprint import Disc
from uav_observer.sensor import _loop_agrees, sense
from uav_observer.sensor_loops import disc_detections, disc_detections_loops

disc_detections_kernel, COMPILED = disc_detections()


@pytest.mark.parametrize("loop", [disc_detections_loops, disc_detections_kernel],
                         ids=["python", "compiled"])
@pytest.mark.parametrize("seed", range(4))
def test_the_loop_gives_the_array_form_s_bytes(loop: object, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.integers(1, 16))
        table = rng.normal(0.0, 4.0, (n, 5))
        table[rng.integers(0, n), 4] = float(rng.choice([-0.0, np.nan, -1.0, 0.0]))
        states, radii = table[:, :4], table[:, 4]
        ids = rng.permutation(n).astype(np.int64)
        detected = rng.random(n) < 0.7
        noise = rng.normal(0.0, 0.2, (n, 2))
        radius_noise = np.where(rng.random(n) < 0.2, 0.0, rng.normal(0.0, 0.1, n))
        cx, cy = rng.normal(0.0, 2.0, 2).tolist()
        disc = Disc(cx, cy, float(rng.uniform(0.5, 6.0)))
        got = loop(states, radii, ids, detected, noise, radius_noise,  # type: ignore[operator]
                   disc.x, disc.y, disc.radius**2)
        keep = detected & disc.contains(states[:, :2])
        want = (states[keep, :2] + noise[keep],
                np.maximum(radii[keep] + radius_noise[keep], 0.0), ids[keep])
        for a, b in zip(got, want, strict=True):
            assert (a.shape, a.dtype) == (b.shape, b.dtype)
            assert a.tobytes() == b.tobytes()


def test_a_frame_takes_the_loop_where_it_is_compiled_and_keeps_the_detections() -> None:
    assert _loop_agrees() == COMPILED
    obstacles = tuple(ObstacleTruth(i, 1.0 * i, 2.0, 0.1, 0.0, 0.25) for i in range(8))
    config = SensorConfig(sensing_radius=2.5, detection_probability=1.0, clutter_rate=0.0,
                          position_noise=0.01)
    detections, footprint = sense(obstacles, VehicleState(3.0, 2.0, -10.0), config,
                                  np.random.default_rng(4), 0.25)
    assert type(footprint) is Disc
    assert detections.truth_ids.tolist() == [1, 2, 3, 4, 5]
    assert np.abs(detections.positions - [[i, 2.0] for i in range(1, 6)]).max() < 0.1
