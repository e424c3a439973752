"""Cosim-v0: the Gymnasium checker, seeded replays, rewards, rendering, and a policy that
runs the same as a planner plug-in."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from compose.cli.main import main
from compose.run.inprocess import run_episode
from compose.study.gym_env import CosimEnv, Reward
from compose.study.policy import head_for_goal, sidestep
from protocol.errors import ScenarioError
from protocol.scenario import load_scenario, with_overrides
from ugv_planner.registry import make_planner

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
POLICY_PLANNER = "compose.study.policy:PolicyPlanner"


def _rollout(env: CosimEnv, seed: int, policy: Callable[[Any], Any]
             ) -> tuple[list[dict[str, np.ndarray]], list[float], dict[str, Any]]:
    obs, _ = env.reset(seed=seed)
    observations, rewards, info = [obs], [], {}
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return observations, rewards, info


def test_passes_the_gymnasium_checker() -> None:
    env = gymnasium.make("compose.study.gym_env:Cosim-v0", render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


def test_made_by_id_after_importing_gymnasium_only() -> None:
    env = gymnasium.make("compose.study.gym_env:Cosim-v0", overrides={"obstacles.count": 2})
    obs, _ = env.reset(seed=5)
    assert obs["tracks"].shape == (16, 5)
    assert int(obs["mask"].sum()) == 2  # ideal perception: both obstacles are tracks
    env.close()


@pytest.mark.parametrize("perception", ["ideal", "tracker"])
def test_reset_with_a_seed_replays_the_episode(perception: str) -> None:
    env = CosimEnv(PAPER, overrides={"sensor.perception": perception})
    first, rewards_a, _ = _rollout(env, 11, sidestep)
    second, rewards_b, _ = _rollout(env, 11, sidestep)
    assert len(first) == len(second) > 10
    for a, b in zip(first, second, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert rewards_a == rewards_b
    other, _, _ = _rollout(env, 12, sidestep)
    assert any(not np.array_equal(a["tracks"], b["tracks"]) for a, b in zip(first, other,
                                                                           strict=False))


def test_rewards_follow_the_outcome() -> None:
    weights = Reward(goal=5.0, collision=3.0, time=0.5, clearance=0.0)
    env = CosimEnv(PAPER, overrides={"obstacles.count": 0}, reward=weights)
    _, rewards, info = _rollout(env, 1, head_for_goal)
    assert info["outcome"] == "success"
    assert rewards[:-1] == [-0.5] * (len(rewards) - 1)
    assert rewards[-1] == pytest.approx(5.0 - 0.5)
    crowded = CosimEnv(PAPER, overrides={"obstacles.count": 10}, reward=weights)
    seeds = (s for s in range(1, 50))
    info = {}
    while info.get("outcome") != "collision":
        _, rewards, info = _rollout(crowded, next(seeds), head_for_goal)
    assert rewards[-1] == pytest.approx(-3.0 - 0.5)


def test_stepping_after_the_end_is_refused() -> None:
    env = CosimEnv(PAPER, overrides={"obstacles.count": 0})
    _rollout(env, 1, head_for_goal)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))


def test_renders_the_episode_picture() -> None:
    env = CosimEnv(PAPER, render_mode="rgb_array")
    env.reset(seed=2)
    env.step(np.array([0.7, 0.7], dtype=np.float32))
    frame = env.render()
    assert frame is not None
    assert frame.dtype == np.uint8
    assert frame.ndim == 3
    assert frame.shape[2] == 3
    assert frame.std() > 0  # a picture, not a blank canvas


@pytest.mark.parametrize("perception", ["ideal", "tracker"])
def test_a_policy_runs_the_same_as_a_planner_plug_in(perception: str) -> None:
    base = with_overrides(load_scenario(PAPER), {"sensor.perception": perception,
                                                 "obstacles.count": 6})
    env = CosimEnv(base)
    for seed in (3, 4, 5):
        env.reset(seed=seed)
        _rollout(env, seed, sidestep)
        through_env = [(t.ugv.x, t.ugv.y) for t in env._truths]
        scenario = with_overrides(base, {"seed": seed, "planner.name": POLICY_PLANNER,
                                         "planner.params.policy": "compose.study.policy:sidestep"})
        result = run_episode(scenario, record=True)
        assert result.recording is not None
        as_planner = [(t.ugv.x, t.ugv.y) for t in result.recording.truths]
        assert as_planner == through_env


def test_policy_planner_from_the_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    env = CosimEnv(PAPER)
    _, _, info = _rollout(env, 7, sidestep)
    code = main(["run", str(PAPER), "--inprocess", "--seed", "7", "--set",
                 f"planner.name={POLICY_PLANNER}", "--set",
                 'planner.params.policy="compose.study.policy:sidestep"'])
    out = capsys.readouterr().out
    assert f"outcome={info['outcome']}" in out
    assert f"ticks={info['tick']}" in out
    assert code == (0 if info["outcome"] == "success" else 3)


def test_a_bad_policy_is_named() -> None:
    scenario = with_overrides(load_scenario(PAPER), {
        "planner.name": POLICY_PLANNER, "planner.params.policy": "compose.study.policy:nothing"})
    with pytest.raises(ScenarioError, match=r"planner\.params\.policy: cannot load"):
        make_planner(scenario)
