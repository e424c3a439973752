"""The paper planner's knobs as its own ``[planner.params]`` (ugv_planner/paper_params.py):
typed and checked like every plug-in's, and the old ``[planner]`` keys refused with one
line naming their new home."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from compose.cli.main import main as cosim
from protocol.errors import ScenarioError
from protocol.scenario import MOVED_KEYS, Scenario, parse_scenario, with_overrides
from ugv_planner import PaperPlanner
from ugv_planner.paper_params import PaperParams
from ugv_planner.registry import make_planner, resolved_params

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")
KNOBS = ("critical_radius", "safe_zone_distance", "approach", "track_input", "case_2_side",
         "latency_compensation", "static_speed", "hold_targets", "target_tolerance")


def _built_error(overrides: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        make_planner(with_overrides(Scenario(), overrides))
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("knob", KNOBS)
def test_an_old_planner_key_in_a_file_names_its_new_home(knob: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(f"[planner]\n{knob} = 1\n")
    assert str(info.value) == (f"planner.{knob}: moved to planner.params.{knob} (a planner's "
                               "own settings live in [planner.params])")


@pytest.mark.parametrize("knob", KNOBS)
def test_an_old_planner_key_in_an_override_names_its_new_home(knob: str) -> None:
    with pytest.raises(ScenarioError, match=f"^planner.{knob}: moved to planner.params.{knob} "):
        with_overrides(Scenario(), {f"planner.{knob}": 4})


def test_every_knob_left_planner_config() -> None:
    assert set(MOVED_KEYS) == {f"planner.{k}" for k in KNOBS}
    assert set(KNOBS) == set(PaperParams.__dataclass_fields__)


@pytest.mark.parametrize("argv", [["run", PAPER, "--inprocess"], ["up", PAPER]])
def test_cli_old_key_is_exit_2_and_one_line(argv: list[str],
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim([*argv, "--set", "planner.critical_radius=4"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "planner.critical_radius: moved to planner.params.critical_radius" in err


def test_the_knobs_reach_the_planner() -> None:
    planner = make_planner(with_overrides(Scenario(), {
        "planner.params.critical_radius": 4.5, "planner.params.case_2_side": "away",
        "planner.speed": 1.5}))
    assert isinstance(planner, PaperPlanner)
    assert planner._params == PaperParams(critical_radius=4.5, case_2_side="away")
    assert planner._speed == 1.5


@pytest.mark.parametrize(("overrides", "start"), [
    ({"planner.params.critical_radius": 0.1},
     "planner.params.critical_radius: 0.1 must be >= ugv.radius (0.25)"),
    ({"planner.params.safe_zone_distance": 0.1},
     "planner.params.safe_zone_distance: 0.1 must be >= ugv.radius / 2 (0.125)"),
    ({"planner.params.static_speed": -0.01}, "planner.params.static_speed: must be >= 0"),
    ({"planner.params.target_tolerance": 0.0}, "planner.params.target_tolerance: must be > 0"),
    ({"planner.params.approach": "sideways"}, "planner.params.approach: 'sideways' is not one"),
    ({"planner.params.critical_radius": "big"},
     "planner.params.critical_radius: expected a number"),
    ({"planner.params.latency_compensation": True, "planner.params.track_input": "measured"},
     'planner.params.latency_compensation: True needs track_input = "state"'),
    ({"sensor.perception": "tracker", "planner.params.critical_radius": 9.0},
     "planner.params.critical_radius: 9.0 must be <= sensor.sensing_radius (8.0)"),
])
def test_a_bad_knob_is_one_line_naming_it(overrides: dict[str, Any], start: str) -> None:
    assert _built_error(overrides).startswith(start)


def test_boundary_values_are_accepted() -> None:
    edge = with_overrides(Scenario(), {"planner.params.critical_radius": 0.25,
                                       "planner.params.safe_zone_distance": 0.125,
                                       "planner.params.latency_compensation": True})
    assert isinstance(make_planner(edge), PaperPlanner)
    # the footprint only bounds r_ca under the tracker's circular footprint
    assert make_planner(with_overrides(Scenario(), {"planner.params.critical_radius": 9.0}))


def test_resolved_params_fill_the_defaults() -> None:
    params = resolved_params(with_overrides(Scenario(), {"planner.params.hold_targets": True}))
    assert params["critical_radius"] == 3.0
    assert params["hold_targets"] is True
    assert resolved_params(with_overrides(Scenario(), {"planner.name": "straight"})) == {}


def test_sampling_rover_knobs_are_a_sub_table() -> None:
    rover = with_overrides(Scenario(), {"planner.name": "sampling", "ugv.model": "rover",
                                        "planner.params.rover.margin": 0.5})
    planner = make_planner(rover)
    assert planner._knobs.margin == 0.5
    assert planner._knobs.scenarios == 3.0  # the rover's default
    kinematic = make_planner(with_overrides(rover, {"ugv.model": "kinematic"}))
    assert (kinematic._knobs.margin, kinematic._knobs.scenarios) == (0.2, 0.0)
    with pytest.raises(ScenarioError, match=r"^planner\.params\.rover_margin: moved to "
                                            r"planner\.params\.rover\.margin "):
        make_planner(with_overrides(rover, {"planner.params.rover_margin": 0.5}))
    with pytest.raises(ScenarioError, match=r"^planner\.params\.rover\.margn: unknown key "
                                            r"\(did you mean 'margin'\?\)"):
        make_planner(with_overrides(rover, {"planner.params.rover.margn": 0.5}))
    with pytest.raises(ScenarioError, match=r"^planner\.params\.rover\.margin: must be >= 0"):
        make_planner(with_overrides(rover, {"planner.params.rover.margin": -0.5}))


def test_orca_no_longer_reads_the_paper_planners_radius() -> None:
    orca = with_overrides(Scenario(), {"planner.name": "orca"})
    assert make_planner(orca)._neighbors == 3.0
    assert make_planner(with_overrides(orca, {"planner.params.neighbor_distance": 5.0})
                        )._neighbors == 5.0
