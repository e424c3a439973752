"""A fake detector on ``uav/detections`` drives the observer's tracker; bad payloads are counted.

``uav-observer --detections external`` with ``examples/detector_publisher.py`` (a real
Zenoh process that stands in for a camera pipeline: truth plus seeded noise) in a
lockstep mission. The tracks must follow the obstacles; three bad payloads the test
publishes (not msgpack, a NaN position, a 3-value covariance) are dropped and counted.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Any

import pytest

from protocol.codec import encode
from protocol.messages import Detection, Detections
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION_DEADLINE = 90.0
NEAR = 0.5
"""How close (m) a confirmed track must be to an obstacle of its frame (noise 5 cm)."""


def test_a_fake_detector_drives_the_tracker_and_bad_payloads_are_counted(cosim: Any) -> None:
    paper = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    scenario = with_overrides(paper, {"seed": 3, "sensor.perception": "tracker"})
    path = cosim.scenario_file(scenario)
    tap, live = cosim.tap(), cosim.liveliness()
    world = cosim.world(path)
    observer = cosim.start("uav_observer", "uav_observer.process",
                           ["--detections", "external"])
    planner = cosim.planner()
    detector = cosim.start("detector", "examples.detector_publisher", ["--range", "100"])
    live.wait_alive(["world_sim", "uav_observer", "ugv_planner"], [world, observer, planner])
    for bad in (b"not msgpack", encode(Detections(0, 0.0, 0, (Detection(math.nan, 1.0),))),
                encode(Detections(0, 0.0, 0, (Detection(1.0, 1.0, 0.25, (1.0, 0.0, 1.0)),)))):
        cosim.session.put(cosim.keys.uav_detections, bad)
    cosim.declare_tester()
    try:
        assert world.popen.wait(MISSION_DEADLINE) in (0, 3), world.log()  # the episode ran
    except subprocess.TimeoutExpired:
        pytest.fail(f"the mission did not end within {MISSION_DEADLINE:.0f} s")
    detector.check_running()
    assert observer.stop() in (0, world.popen.returncode)  # stopped, or ended with the episode

    truths = {t.tick: t for t in tap.truths()}
    confirmed = [(tl.tick, tr) for tl in tap.tracks() for tr in tl.tracks
                 if tr.status == "confirmed"]
    assert len(confirmed) > len(truths)  # several obstacles tracked over most frames
    far = [(tick, tr.id) for tick, tr in confirmed if min(
        math.hypot(tr.x - o.x, tr.y - o.y) for o in truths[tick].obstacles) > NEAR]
    assert len(far) <= 0.05 * len(confirmed), far[:10]
    counts = observer.counts()
    assert counts["bad_detections"] == 3
    assert counts["detection_frames"] > 0.8 * len(truths)
    assert "observing (external detections" in observer.log()
    assert "(1 so far): Detections: not valid msgpack" in observer.log()  # the first is logged
