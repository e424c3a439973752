"""External detections: what is refused, and that they feed the tracker like sensed ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.errors import ProtocolError
from protocol.messages import Detection, Detections, VehicleState
from protocol.scenario import Scenario, with_overrides
from uav_observer.observer import TrackerObserver
from uav_observer.sensor import Detections as Sensed
from uav_observer.sensor import SensorFrame, footprint_of
from uav_observer.shell.detections import MAX_DETECTIONS, check_detections


@pytest.mark.parametrize(("detection", "reason"), [
    (Detection(math.nan, 1.0), "non-finite"), (Detection(1.0, math.inf), "non-finite"),
    (Detection(1.0, 1.0, 0.0), "radius"), (Detection(1.0, 1.0, 0.25, (1.0, 0.0)), "covariance"),
    (Detection(1.0, 1.0, 0.25, (-1.0, 0.0, 0.0, 1.0)), "negative variance")])
def test_bad_detections_are_refused_with_the_field(detection: Detection, reason: str) -> None:
    with pytest.raises(ProtocolError, match=reason):
        check_detections(Detections(0, 0.0, 0, (Detection(0.0, 0.0), detection)))


@pytest.mark.parametrize("t", [math.nan, -0.1])
def test_a_bad_time_is_refused(t: float) -> None:
    with pytest.raises(ProtocolError, match="Detections.t"):
        check_detections(Detections(0, t, 0, ()))


def test_too_many_detections_are_refused() -> None:
    with pytest.raises(ProtocolError, match="at most"):
        check_detections(Detections(0, 0.0, 0, (Detection(0.0, 0.0),) * (MAX_DETECTIONS + 1)))


@pytest.mark.parametrize(("detection", "field"), [
    (Detection(1e300, 1.0), "x"), (Detection(1.0, -1e6), "y"), (Detection(31.0, 5.0), "x"),
    (Detection(5.0, 5.0, 1e30), "radius")])
def test_absurd_but_finite_detections_are_refused_by_the_map(detection: Detection,
                                                             field: str) -> None:
    """A 10 x 10 m map takes detections within 10 m of its edge and radii up to 10 m."""
    world = Scenario().map
    check_detections(Detections(0, 0.0, 0, (Detection(-9.5, 19.5, 9.0),)), world)
    with pytest.raises(ProtocolError, match=rf"detections\[1\]\.{field}: .* m"):
        check_detections(Detections(0, 0.0, 0, (Detection(0.0, 0.0), detection)), world)


def test_external_frames_confirm_a_track_at_the_detected_place() -> None:
    """Five frames of one detection at (3, 4): M/N = 3/5 confirms a track there."""
    scenario = with_overrides(Scenario(), {"sensor.perception": "tracker"})
    observer = TrackerObserver(scenario)
    uav = VehicleState(5.0, 5.0, -12.0)
    tracks = None
    for k in range(5):
        frame = SensorFrame(k, 0.1 * k, Sensed(np.array([[3.0, 4.0]]), np.array([0.25]),
                                               np.array([-1])), footprint_of(scenario.sensor, uav))
        tracks = observer.update_external((frame,), k, 0.1 * k)
    assert tracks is not None
    confirmed = [t for t in tracks.tracks if t.status == "confirmed"]
    assert len(confirmed) == 1
    assert (confirmed[0].x, confirmed[0].y) == pytest.approx((3.0, 4.0), abs=0.05)
