"""The launcher's compact store: every truth comes back equal, track lists stay bounded."""

from __future__ import annotations

import sys
from pathlib import Path

from compose.run.compact import ThinnedPayloads, TruthFrames
from compose.run.inprocess import run_episode
from protocol.codec import encode
from protocol.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                          {"obstacles.count": 30})


def test_every_truth_comes_back_as_it_arrived() -> None:
    truths = run_episode(SCENARIO, record=True).recording.truths
    frames = TruthFrames()
    for truth in truths:
        frames.append(truth)
    assert list(frames) == list(truths)
    assert frames.frame(-1) == truths[-1]


def test_the_compact_store_is_smaller_than_the_payloads() -> None:
    truths = run_episode(SCENARIO, record=True).recording.truths
    frames = TruthFrames()
    for truth in truths:
        frames.append(truth)
    kept = sum(sys.getsizeof(a) for a in frames._obstacles)  # data included: owned arrays
    raw = sum(sys.getsizeof(encode(t)) for t in truths)
    assert kept < 0.8 * raw


def test_track_lists_stay_bounded_and_evenly_spread() -> None:
    store = ThinnedPayloads(limit=8)
    for i in range(1000):
        store.append(i.to_bytes(2, "big"))
    kept = [int.from_bytes(p, "big") for p in store._kept]
    assert len(kept) < 8
    assert kept[0] == 0
    gaps = {b - a for a, b in zip(kept, kept[1:], strict=False)}
    assert gaps == {store.stride // 2} or gaps == {store.stride}


def test_a_short_run_keeps_every_track_list() -> None:
    store = ThinnedPayloads(limit=512)
    for i in range(100):
        store.append(bytes([i]))
    assert [p[0] for p in store._kept] == list(range(100))
