"""The planner process refuses the links it does not apply, instead of ignoring them."""

from __future__ import annotations

import pytest

from protocol.errors import ScenarioError
from protocol.scenario import Scenario, with_overrides
from ugv_planner.process import check_links


@pytest.mark.parametrize("overrides", [
    {"links.command.loss": 0.1},
    {"links.uav_pose.delay": 0.1},
    {"links.tracks.delay": 0.1, "timing.mode": "realtime"},
])
def test_links_the_processes_do_not_apply_are_refused(overrides: dict[str, object]) -> None:
    with pytest.raises(ScenarioError, match="links"):
        check_links(with_overrides(Scenario(), overrides))


def test_lockstep_track_and_telemetry_links_are_accepted() -> None:
    scenario = with_overrides(Scenario(), {"links.tracks.loss": 0.2,
                                           "links.telemetry.delay": 0.1})
    assert check_links(scenario) is None
