"""Fixed-seed digests of every built-in planner on the paper scenario, per robot model.

A refactor of the planners (their params, registry, plan records) must not move a single
trajectory: each case runs seeded in-process episodes and hashes their outcomes and, frame
by frame, the robot's motion and the planner's commands and decisions, every float as its
``repr`` (full precision). The golden digests live in ``digests.toml`` beside this file.

When a change is meant to move a planner's behaviour, rewrite the golden file on purpose
and re-run the studies the failure names (their ``docs/results/<study>/manifest.toml``)::

    PYTHONPATH=. python tests/regression/test_digest.py --write
"""

from __future__ import annotations

import hashlib
import sys
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("digests.toml")
RESULTS = ROOT / "docs" / "results"
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
REWRITE = "PYTHONPATH=. python tests/regression/test_digest.py --write"
MODELS = ("kinematic", "rover")


@dataclass(frozen=True, slots=True)
class Case:
    """One planner on one robot model: ``seeds`` episodes of the paper scenario."""

    planner: str
    model: str
    perception: str = "ideal"
    seeds: int = 20
    variant: str = ""
    """A name for a non-default setting of the planner's knobs (the ``overrides``)."""
    overrides: Mapping[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return "/".join(p for p in (self.planner, self.model, self.perception, self.variant) if p)


def _cases() -> list[Case]:
    cases = [Case(name, model) for name in ("paper", "straight", "orca", "vo", "sampling",
                                            "oracle") for model in MODELS]
    cases += [Case(name, model, "tracker") for name in ("paper", "sampling") for model in MODELS]
    # every knob the paper planner has, away from its default, so moving them is checked
    knobs = {"planner.params.critical_radius": 4.0, "planner.params.safe_zone_distance": 0.4,
             "planner.params.approach": "literal", "planner.params.case_2_side": "away",
             "planner.params.static_speed": 0.1, "planner.params.hold_targets": True,
             "planner.params.target_tolerance": 0.3}
    cases += [Case("paper", model, variant="knobs", seeds=10, overrides=knobs)
              for model in MODELS]
    late = {"sensor.latency": 0.3}
    cases += [Case("paper", "kinematic", "tracker", 10, "latency-compensation",
                   {**late, "planner.params.latency_compensation": True}),
              Case("paper", "kinematic", "tracker", 10, "measured",
                   {"planner.params.track_input": "measured"}),
              Case("sampling", "rover", "tracker", 6, "latency", late),
              Case("sampling", "rover", "tracker", 4, "branches",
                   {"planner.params.rover.branches": 4}),
              Case("orca", "kinematic", seeds=10, variant="neighbors",
                   overrides={"planner.params.neighbor_distance": 2.0})]
    return cases


CASES = _cases()


def _floats(values: Iterable[float]) -> str:
    return ",".join(repr(float(v)) for v in values)


def episode_lines(case: Case, seed: int) -> list[str]:
    """The recorded episode as text: outcome first, then one line per frame."""
    from compose.run.inprocess import run_episode
    from protocol.scenario import load_scenario, with_overrides

    scenario = with_overrides(load_scenario(PAPER), {
        "seed": seed, "planner.name": case.planner, "ugv.model": case.model,
        "sensor.perception": case.perception, **case.overrides})
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    lines = [f"{result.outcome} {result.ticks} {result.time!r} {result.path_length!r} "
             f"{result.min_separation!r} {result.solvable}"]
    for truth in result.recording.truths:
        u = truth.ugv
        lines.append(f"u{truth.tick} {_floats((u.x, u.y, u.vx, u.vy, u.yaw))}")
    for p in result.recording.plans:
        lines.append(f"p{p.tick} {p.case} {p.most_critical_obstacle} {p.waypoint_index} "
                     f"{_floats(p.intermediate_target)} {_floats((p.vx, p.vy))}")
    return lines


def digest(case: Case) -> str:
    """sha256 over the case's episodes, seeds 0 .. ``seeds - 1`` in order."""
    h = hashlib.sha256()
    for seed in range(case.seeds):
        for line in episode_lines(case, seed):
            h.update(line.encode())
            h.update(b"\n")
    return h.hexdigest()


def studies_to_rerun(planner: str, model: str, results: Path = RESULTS) -> str:
    """The studies whose manifest lists ``planner`` and ``model``, as one sentence."""
    manifests = sorted(results.glob("*/manifest.toml"))
    if not manifests:
        return f"no study manifest exists yet under {_shown(results)}/ (none to re-run)"
    hits = []
    for path in manifests:
        with path.open("rb") as f:
            data = tomllib.load(f)
        if planner in data.get("planners", []) and model in data.get("robots", []):
            hits.append(str(path.relative_to(results.parent.parent)))
    if not hits:
        return f"no study under {_shown(results)}/ lists planner {planner!r} with robot {model!r}"
    return "the studies to re-run: " + ", ".join(hits)


def _shown(results: Path) -> Path:
    return results.relative_to(results.parent.parent)


def _golden() -> dict[str, str]:
    with GOLDEN.open("rb") as f:
        return dict(tomllib.load(f)["digests"])


@pytest.mark.parametrize("case", CASES, ids=[c.key for c in CASES])
def test_digest_holds(case: Case) -> None:
    expected = _golden().get(case.key)
    assert expected is not None, f"{case.key}: no golden digest; write it with: {REWRITE}"
    got = digest(case)
    assert got == expected, (
        f"planner {case.planner!r} on robot model {case.model!r} ({case.key}, "
        f"{case.seeds} seeds) no longer gives its golden trajectories; "
        f"{studies_to_rerun(case.planner, case.model)}; if the change is meant, "
        f"rewrite the golden file: {REWRITE}")


def test_golden_file_has_no_stale_cases() -> None:
    assert sorted(_golden()) == sorted(c.key for c in CASES)


def test_studies_to_rerun_reads_the_manifests(tmp_path: Path) -> None:
    results = tmp_path / "docs" / "results"
    assert "no study manifest exists yet" in studies_to_rerun("paper", "rover", results)
    for name, planners, robots in (("fig5", ["paper"], ["kinematic", "rover"]),
                                   ("peers", ["orca", "vo"], ["rover"])):
        (results / name).mkdir(parents=True)
        (results / name / "manifest.toml").write_text(
            f'title = "{name}"\ncommit = "abc"\nseeds = 10\nplanners = {planners}\n'
            f'robots = {robots}\n[[runs]]\ncommand = "cosim sweep"\n')
    assert studies_to_rerun("paper", "rover", results) == (
        "the studies to re-run: docs/results/fig5/manifest.toml")
    assert "docs/results/peers" in studies_to_rerun("vo", "rover", results)
    assert "no study" in studies_to_rerun("vo", "kinematic", results)


def _write() -> None:
    lines = ["# Golden digests of tests/regression/test_digest.py; rewrite on purpose with:",
             f"#   {REWRITE}", "", "[digests]"]
    for case in CASES:
        lines.append(f'"{case.key}" = "{digest(case)}"')
        print(lines[-1], flush=True)
    GOLDEN.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: {REWRITE}")
    sys.path.insert(0, str(ROOT))
    _write()
