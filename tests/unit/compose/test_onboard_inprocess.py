"""The robot's own perception in the in-process loop (``onboard.platforms``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.run.inprocess import run_episode
from protocol.scenario import Scenario, load_scenario, with_overrides
from ugv_planner.paper_params import PaperParams

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
R_CA = PaperParams().critical_radius


def _paper(seed: int, **overrides: object) -> Scenario:
    return with_overrides(load_scenario(PAPER), {"seed": seed, "obstacles.count": 10,
                                                 **overrides})


def _onboard_at(max_range: float, seed: int) -> Scenario:
    return _paper(seed, **{"onboard.platforms": "onboard", "onboard.perception": "ideal",
                           "onboard.occlusion": False, "onboard.max_range": max_range})


def _decisions(scenario: Scenario) -> list[tuple[float, float, int, int]]:
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    return [(p.vx, p.vy, p.case, p.most_critical_obstacle) for p in result.recording.plans]


@pytest.mark.parametrize("seed", range(4))
def test_onboard_at_r_ca_sees_exactly_the_critical_area(seed: int) -> None:
    """The paper's premise: a circular sensing region of r_sensing^max = r_ca gives the
    planner every obstacle of its critical area, so the paper planner decides exactly as
    it does when it sees the whole map; one a little shorter does not."""
    full = _decisions(_paper(seed))
    assert _decisions(_onboard_at(R_CA, seed)) == full


def test_a_range_short_of_r_ca_changes_the_decisions() -> None:
    changed = [_decisions(_onboard_at(R_CA - 0.5, seed)) != _decisions(_paper(seed))
               for seed in range(4)]
    assert any(changed)


def test_drone_only_is_the_default_and_never_builds_the_onboard_sensor() -> None:
    scenario = _paper(3)
    assert scenario.onboard.platforms == "drone"
    a, b = run_episode(scenario), run_episode(_paper(3, **{"onboard.max_range": 1.0}))
    assert (a.outcome, a.ticks, a.path_length) == (b.outcome, b.ticks, b.path_length)


def test_fused_runs_are_seeded() -> None:
    fused = _paper(1, **{"onboard.platforms": "fused", "sensor.perception": "tracker"})
    a, b = run_episode(fused), run_episode(fused)
    assert (a.outcome, a.ticks, a.path_length) == (b.outcome, b.ticks, b.path_length)


@pytest.mark.parametrize("platforms", ["drone", "fused"])
def test_wait_while_blind_holds_the_robot_until_its_list_has_seen(platforms: str) -> None:
    """The drone's tracks 0.3 s late: its list is blind for frames 0-2. Waiting, the
    robot stands still in exactly the frames its own list is blind; by default it drives
    off at once (on an empty list that means "nothing seen yet")."""
    late = _paper(2, **{"sensor.perception": "tracker", "sensor.latency": 0.3,
                        "onboard.platforms": platforms})
    held = run_episode(with_overrides(late, {"planner.wait_while_blind": True}), record=True)
    plain = run_episode(late, record=True)
    assert held.recording is not None
    assert plain.recording is not None
    blind_frames = {"drone": 3, "fused": 1}[platforms]  # fused: the onboard frame 0's latency
    assert [p.case for p in held.recording.plans[:blind_frames + 1]] == [-1] * blind_frames + [
        held.recording.plans[blind_frames].case]
    assert held.recording.plans[blind_frames].case != -1
    assert all((t.ugv.x, t.ugv.y) == (0.0, 0.0)
               for t in held.recording.truths[:blind_frames + 1])
    assert all(p.case != -1 for p in plain.recording.plans[:blind_frames])
    assert (plain.recording.truths[1].ugv.x, plain.recording.truths[1].ugv.y) != (0.0, 0.0)


def test_a_lost_drone_link_leaves_the_fused_robot_on_its_own_sensor() -> None:
    """``links.tracks`` is the drone's radio link: drone only, its losses stale the
    planner's list and stop the robot; fused, the drone's list crosses it into the robot's
    perception, which goes on with its own sensor while the drone's is stale (the planner
    reads on board, over no link), so it never stops after the first frame."""
    lossy = {"sensor.perception": "tracker", "links.tracks.loss": 0.5,
             "links.tracks.burst_length": 8.0}
    drone = run_episode(_paper(2, **lossy), record=True)
    fused = run_episode(_paper(2, **lossy, **{"onboard.platforms": "fused"}), record=True)
    assert drone.recording is not None
    assert fused.recording is not None
    assert sum(p.case == -1 for p in drone.recording.plans) > 5
    assert all(p.case != -1 for p in fused.recording.plans)
    assert fused.links["links_tracks_lost"] > 5
