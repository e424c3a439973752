"""The planner never reads ``world/truth``: it sees the world through tracks and telemetry.

Checked on a live planner process with Zenoh's matching status: a publisher declared by
the test on ``world/truth`` matches only when some remote subscriber covers the key.
"""

from __future__ import annotations

import ast
import time
from pathlib import Path
from typing import Any

import pytest

from protocol.mavlink import ARM_DISARM, UGV_SYSTEM, MavlinkWriter
from protocol.scenario import load_scenario

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
ACCEPTED = 0
WINDOW = 1.5
"""Observation window (s) of the negative check, after the planner's other subscriptions
are visible here: declarations propagate in about 0.5 s on this machine."""


def wait_matching(publisher: Any, nodes: list[Any], what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not publisher.matching_status.matching:
        for node in nodes:
            node.check_running()
        assert time.monotonic() < deadline, f"no remote subscriber on {what} after {timeout} s"
        time.sleep(0.02)  # polling interval, not a synchronisation sleep


def test_a_live_planner_does_not_subscribe_to_world_truth(cosim: Any) -> None:
    keys = cosim.keys
    scenario = cosim.scenario_file(PAPER)
    truth = cosim.session.declare_publisher(keys.world_truth)
    telemetry = cosim.session.declare_publisher(keys.ugv_telemetry)
    live = cosim.liveliness()
    planner = cosim.planner(scenario)

    # Play the autopilot's ACK so the planner arms and declares itself alive.
    ack = MavlinkWriter(UGV_SYSTEM, 1)
    deadline = time.monotonic() + 30.0
    while not live.alive_within("ugv_planner", 0.0):
        planner.check_running()
        assert time.monotonic() < deadline, "the planner never armed"
        telemetry.put(ack.command_ack(ARM_DISARM, ACCEPTED))
        live.alive_within("ugv_planner", 0.2)  # resend until the planner's token appears
    # positive control: the planner's own subscriptions are visible from here
    wait_matching(telemetry, [planner], keys.ugv_telemetry)
    end = time.monotonic() + WINDOW
    while time.monotonic() < end:
        assert not truth.matching_status.matching, "something subscribed to world/truth"
        planner.check_running()
        time.sleep(0.05)
    assert live.is_alive("ugv_planner")

    # positive control: an observer does subscribe to world/truth
    observer = cosim.observer(scenario)
    live.wait_alive(["uav_observer"], [observer, planner])
    wait_matching(truth, [observer, planner], keys.world_truth)


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def test_planner_sources_never_reference_world_truth() -> None:
    sources = sorted((ROOT / "ugv_planner").rglob("*.py"))
    assert len(sources) > 5
    offences = []
    for path in sources:
        tree = ast.parse(path.read_text(), str(path))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.Attribute) and node.attr == "world_truth":
                offences.append(f"{where}: .world_truth")
            elif isinstance(node, ast.Name) and node.id in ("WorldTruth", "world_truth"):
                offences.append(f"{where}: {node.id}")
            elif isinstance(node, ast.alias) and node.name.split(".")[-1] == "WorldTruth":
                offences.append(f"{where}: import WorldTruth")
            elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and id(node) not in docs and "world/truth" in node.value):
                offences.append(f"{where}: {node.value!r}")
    assert offences == []
