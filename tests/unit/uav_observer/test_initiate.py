"""One-point initiation."""

from __future__ import annotations

import numpy as np
import pytest

from uav_observer.initiate import OnePointInitiator
from uav_observer.kalman import Kinematics
from uav_observer.sensor import Detections


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_new_tracks_sit_at_the_detections_at_rest(kind: str) -> None:
    kin = Kinematics(kind, position_noise=0.1)  # type: ignore[arg-type]
    model = kin.motion_model(0.1)
    detections = Detections.from_points(np.array([[1.0, 2.0], [3.0, 4.0]]), radius=0.3)
    tracks = OnePointInitiator(max_speed=2.0, max_acceleration=2.0)(detections, model, 7)
    assert tracks.ids.tolist() == [7, 8]
    np.testing.assert_array_equal(tracks.x[:, :2], detections.positions)
    np.testing.assert_array_equal(tracks.x[:, 2:], 0.0)
    expected = [0.01, 0.01, 2.0, 2.0] + ([2.0, 2.0] if kind == "ca" else [])
    np.testing.assert_allclose(np.diagonal(tracks.P, axis1=1, axis2=2), [expected] * 2)
    assert tracks.hits.tolist() == [1, 1]
    assert tracks.age.tolist() == [1, 1]
    assert not tracks.confirmed.any()
    assert tracks.radius.tolist() == [0.3, 0.3]


def test_one_hit_rule_confirms_at_once() -> None:
    model = Kinematics().motion_model(0.1)
    tracks = OnePointInitiator(confirm_hits=1)(Detections.from_points(np.zeros((1, 2))), model, 1)
    assert tracks.confirmed.tolist() == [True]
