"""cosim tune: search spaces, the objective expression, aggregation, overlay, a tiny study."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from compose.cli.main import main
from compose.study.tune import (
    ParamSpace,
    aggregate,
    compile_objective,
    overlay_toml,
    parse_param,
)
from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


def test_ranges_take_the_fields_type(paper: Scenario) -> None:
    assert parse_param("planner.params.critical_radius=1:6", paper) == ParamSpace(
        "planner.params.critical_radius", "float", 1.0, 6.0)
    assert parse_param("obstacles.count=2:8", paper).kind == "int"
    assert parse_param("planner.speed=0.5:2:log", paper).log
    space = parse_param("planner.params.case_2_side=target,away", paper)
    assert (space.kind, space.choices) == ("categorical", ("target", "away"))


@pytest.mark.parametrize(("text", "message"), [
    ("planner.params.critical_radiu=1:6", "did you mean 'critical_radius'"),
    ("planner.params.critical_radius=6:1", "LO < HI"),
    ("planner.speed=0:2:log", "LO > 0"),
    ("planner.params.safe_zone_distance=0.01:1", "safe_zone_distance"),  # below r_robot / 2
    ("planner.params.case_2_side=target,sideways", "'sideways' is not one of"),
    ("planner.params.critical_radius", "expected KEY=LO:HI"),
    ("planner.params.case_2_side=away", "at least two choices"),
])
def test_bad_params_name_the_key(paper: Scenario, text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_param(text, paper)


def test_objective_is_arithmetic_over_the_metrics() -> None:
    f = compile_objective("success - 0.001 * time + min(0, min_separation) / 2")
    assert f({"success": 0.9, "time": 8.0, "min_separation": -0.2}) == pytest.approx(
        0.9 - 0.008 - 0.1)
    assert compile_objective("success / collision")  # dividing by zero is only a probe value


@pytest.mark.parametrize("text", ["__import__('os')", "success.real", "speed", "success +",
                                  "lambda: 1"])
def test_objective_rejects_anything_else(text: str) -> None:
    with pytest.raises(ScenarioError, match="--objective"):
        compile_objective(text)


def test_aggregate_pools_the_episodes() -> None:
    rows = [{"outcome": "success", "time": "7", "path_length": "14", "min_separation": "0.5"},
            {"outcome": "success", "time": "9", "path_length": "16", "min_separation": "0.3"},
            {"outcome": "collision", "time": "3", "path_length": "6", "min_separation": "-0.1"},
            {"outcome": "timeout", "time": "30", "path_length": "5", "min_separation": "1.1"}]
    m = aggregate(rows, timeout=42.0)
    assert (m["success"], m["collision"], m["timeout"]) == (0.5, 0.25, 0.25)
    assert (m["time"], m["path_length"]) == (8.0, 15.0)
    assert m["min_separation"] == pytest.approx(0.45)
    assert aggregate(rows[2:], timeout=42.0)["time"] == 42.0


def test_overlay_reads_back_onto_the_scenario(paper: Scenario) -> None:
    settings: dict[str, Any] = {"planner.params.critical_radius": 2.5,
                                "planner.params.case_2_side": "away",
                                "obstacles.count": 7, "planner.params.hold_targets": True}
    data = tomllib.loads(overlay_toml(settings, header="a study\nof two lines"))

    def flatten(node: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
        return out

    flat = flatten(data)
    assert flat == settings
    assert with_overrides(paper, flat).planner.params["case_2_side"] == "away"


def _tune(out: Path, trials: int) -> int:
    return main(["tune", str(PAPER), "--obstacles", "4", "--param",
                 "planner.params.critical_radius=1.5:5", "--param",
                 "planner.params.case_2_side=target,away",
                 "--trials", str(trials), "--episodes", "4", "--eval-episodes", "4",
                 "--workers", "1", "--out", str(out)])


def test_tiny_study_resumes_writes_the_overlay_and_evaluates(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tune"
    assert _tune(out, 2) == 0
    assert _tune(out, 3) == 0  # one more trial on top of the two stored
    captured = capsys.readouterr()
    assert "resuming study 'cosim-tune': 2 trials stored" in captured.err
    with (out / "trials.csv").open() as f:
        trials = list(csv.DictReader(f))
    assert [t["trial"] for t in trials] == ["1", "2", "3"]
    assert len({t["planner.params.critical_radius"] for t in trials}) == 3  # no repeated start
    best = tomllib.loads((out / "best.toml").read_text())["planner"]["params"]
    assert 1.5 <= best["critical_radius"] <= 5.0
    assert best["case_2_side"] in ("target", "away")
    with (out / "evaluation.csv").open() as f:
        evaluation = list(csv.DictReader(f))
    assert [(r["settings"], r["seeds"]) for r in evaluation] == [
        ("default", "tuning (100001+)"), ("default", "held-out (200001+)"),
        ("tuned", "tuning (100001+)"), ("tuned", "held-out (200001+)")]
    assert evaluation[0]["value:planner.params.critical_radius"] == "3.0"
    assert "| tuned | held-out (200001+) | 4 |" in captured.out


def test_changed_ranges_on_a_stored_study_are_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tune"
    assert _tune(out, 1) == 0
    code = main(["tune", str(PAPER), "--param", "planner.params.critical_radius=1:2",
                 "--trials", "2",
                 "--episodes", "2", "--eval-episodes", "0", "--workers", "1", "--out", str(out)])
    assert code == 2
    assert "was made with other --param ranges" in capsys.readouterr().err


def test_the_best_trial_has_the_number_its_progress_line_had(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tune"
    assert main(["tune", str(PAPER), "--obstacles", "4", "--param",
                 "planner.params.critical_radius=1.5:5", "--trials", "3", "--episodes", "3",
                 "--eval-episodes", "0", "--workers", "1", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    progress = dict(re.findall(r"^trial (\d+)/3: .* objective (\S+) \(best", captured.err,
                               re.MULTILINE))
    assert sorted(progress) == ["1", "2", "3"]
    best = re.search(r"^best \(trial (\d+)\)", captured.out, re.MULTILINE)
    assert best is not None
    assert float(progress[best[1]]) == max(float(v) for v in progress.values())
    assert f"(trial {best[1]})" in (out / "best.toml").read_text()
    with (out / "trials.csv").open() as f:
        assert [row["trial"] for row in csv.DictReader(f)] == ["1", "2", "3"]
    assert sorted(p.name for p in (out / "trials").iterdir()) == ["0001", "0002", "0003"]


def test_without_optuna_tune_names_the_extra_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "tune"
    shim = ("import sys; sys.modules['optuna'] = None; "  # import optuna -> ImportError
            "from compose.cli.main import main; sys.exit(main(sys.argv[1:]))")
    done = subprocess.run(
        [sys.executable, "-c", shim, "tune", str(PAPER), "--param",
         "planner.params.critical_radius=1:6", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == ('cosim tune: error: cosim tune needs Optuna: '
                                   'pip install -e ".[tune]"')
    assert not out.exists()
