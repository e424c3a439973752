"""The examples of docs/extending/: a sensor and a link fault of one's own, each run in an
in-process episode as a user would run them (the example's folder on the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compose.run.inprocess import run_episode
from protocol.errors import ScenarioError
from protocol.messages import VehicleState
from protocol.scenario import Scenario, load_scenario, with_overrides
from uav_observer.sensors import make_sensor

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "compose" / "scenarios"


@pytest.fixture
def examples(monkeypatch: pytest.MonkeyPatch) -> None:
    for folder in ("sensors", "link_faults"):
        monkeypatch.syspath_prepend(str(ROOT / "examples" / folder))


def _rows(scenario: Scenario) -> list[tuple[float, float]]:
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    return [(tr.ugv.x, tr.ugv.y) for tr in result.recording.truths]


def test_the_rect_camera_sees_wider_across_the_heading(examples: None) -> None:
    camera = with_overrides(Scenario(), {"sensor.footprint": "rect_camera:RectCamera"})
    uav = VehicleState(x=0.0, y=0.0, z=-2.0, yaw=0.0)
    footprint = make_sensor(camera.sensor).footprint(uav)
    # 2 m up, 90 degrees along: 2 m either way along (x), 8/3 m across (y)
    inside = footprint.contains(np.array([(0.0, 2.5), (2.5, 0.0), (1.9, -2.6)]))
    assert inside.tolist() == [True, False, True]
    assert footprint.area == pytest.approx(4.0 * 16.0 / 3.0)
    assert np.allclose(np.abs(footprint.outline()).max(axis=0), (2.0, 8.0 / 3.0))


def test_the_rect_camera_runs_an_episode_and_refuses_a_bad_aspect(examples: None) -> None:
    base = load_scenario(SCENARIOS / "follow-camera.toml")
    scenario = with_overrides(base, {"sensor.footprint": "rect_camera:RectCamera",
                                     "sensor.params": {"aspect": 2.0}})
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    assert any(tl.tracks for tl in result.recording.tracks)
    assert _rows(scenario) == [(tr.ugv.x, tr.ugv.y) for tr in result.recording.truths]
    assert _rows(scenario) != _rows(base)  # it sees more than the square camera
    bad = with_overrides(scenario, {"sensor.params": {"aspect": -1.0}})
    with pytest.raises(ScenarioError, match=r"^sensor.params.aspect: -1.0 must be > 0$"):
        run_episode(bad)


def test_delay_spikes_make_tracks_late_and_leave_the_rest_alone(examples: None) -> None:
    base = with_overrides(load_scenario(SCENARIOS / "paper.toml"),
                          {"sensor.perception": "tracker", "links.tracks.loss": 0.1})
    spike = 2.0 * base.timing.tracks_stale
    spiked = with_overrides(base, {"links.tracks.faults": {
        "delay_spikes:DelaySpikes": {"probability": 0.3, "spike": spike}}})
    plain = run_episode(base)
    result = run_episode(spiked)
    assert result.links["links_tracks_late"] > 0 == plain.links["links_tracks_late"]
    # own stream: the loss stage's draws are as without the fault
    assert result.links["links_tracks_lost"] > 0
    never = with_overrides(base, {"links.tracks.faults": {
        "delay_spikes:DelaySpikes": {"probability": 0.0, "spike": spike}}})
    assert _rows(never) == _rows(base)
    assert _rows(spiked) != _rows(base)
