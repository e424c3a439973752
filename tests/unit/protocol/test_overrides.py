"""The one override path: --set/--seed/--mode on a --scenario file, none on a fetched one."""

from __future__ import annotations

from typing import Any

import pytest

from protocol.errors import ScenarioError
from protocol.overrides import apply_overrides, refuse_on_fetched
from protocol.scenario import Scenario


def test_set_seed_and_mode_apply_in_that_order() -> None:
    s = apply_overrides(Scenario(), ["obstacles.count=8", "seed=3", "timing.mode=lockstep"],
                        seed=5, mode="realtime")
    assert (s.obstacles.count, s.seed, s.timing.mode) == (8, 5, "realtime")


def test_nothing_to_apply_returns_the_scenario_itself() -> None:
    base = Scenario()
    assert apply_overrides(base, [], None, None) is base


@pytest.mark.parametrize(("kwargs", "named"), [
    ({"assignments": ["obstacles.count=8"]}, "--set"),
    ({"seed": 0}, "--seed"),  # 0 is a seed, not "no seed"
    ({"mode": "realtime"}, "--mode"),
    ({"assignments": ["a=1"], "seed": 2, "mode": "lockstep"}, "--set and --seed and --mode"),
])
def test_a_fetching_process_refuses_every_override(kwargs: dict[str, Any],
                                                   named: str) -> None:
    with pytest.raises(ScenarioError, match=f"^{named} without --scenario"):
        refuse_on_fetched(**kwargs)


def test_a_fetching_process_without_overrides_passes() -> None:
    refuse_on_fetched([], None, None)
