"""COSIM_TRACE: the three processes of a lockstep mission mark each frame's steps on one
clock, in the order the frame passes through them (benchmarks/frame_trace.py reads this)."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import pytest

from compose.run.launcher import up
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")


def marks(path: Path) -> dict[int, dict[str, int]]:
    frames: dict[int, dict[str, int]] = defaultdict(dict)
    for tick, stage, ns in json.loads(path.read_text()):
        frames[tick][stage] = max(ns, frames[tick].get(stage, ns))
    return frames


def test_a_traced_lockstep_mission_marks_every_frame_in_causal_order(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        monkeypatch: pytest.MonkeyPatch) -> None:
    show_logs(tmp_path)
    monkeypatch.setenv("COSIM_TRACE", str(tmp_path / "trace"))  # the children inherit it
    scenario = with_overrides(PAPER, {"seed": 2, "sensor.perception": "ideal"})
    result = up(scenario, run_name, status=None, log_dir=tmp_path, start_timeout=60.0)
    assert result.exit_codes["world_sim"] == 0
    w, o, p = (marks(tmp_path / "trace" / f"{name}.json")
               for name in ("world_sim", "uav_observer", "ugv_planner"))
    answered = sorted(k for k in w if "got" in w[k])
    assert len(answered) >= 20
    for k in answered:
        assert w[k]["publish"] < w[k]["published"] < w[k]["got"]
        assert {"in truth", "in mavlink", "decode", "decoded", "pose", "posed", "updated",
                "encoded", "put"} <= set(o[k])
        assert {"in tracks", "in telemetry", "planned", "send", "put", "after"} <= set(p[k])
        # causal: each receiver's callback starts after its sender began to put
        assert w[k]["publish"] < o[k]["in truth"]
        assert o[k]["decode"] < o[k]["decoded"] < o[k]["updated"] < o[k]["encoded"]
        assert o[k]["encoded"] < p[k]["in tracks"] < p[k]["planned"] < p[k]["send"]
        assert p[k]["send"] < w[k]["in command"] < w[k]["got"]
