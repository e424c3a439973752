"""Who may command the UGV: whoever armed it, and the configured GCS."""

from __future__ import annotations

import logging

import pytest

from world_sim.shell.authority import Authority, parse_source

PLANNER, FORGER, GCS = (245, 191), (42, 1), (255, 190)


def test_the_first_to_arm_commands_and_others_are_counted() -> None:
    authority = Authority(logging.getLogger("test"))
    assert authority.may_arm(PLANNER, arm=True)
    assert authority.may_command(PLANNER, "setpoint")
    assert not authority.may_command(FORGER, "setpoint")
    assert not authority.may_arm(FORGER, arm=False)
    assert authority.forged == 2
    assert authority.commander == PLANNER


def test_nobody_commands_by_disarming_first() -> None:
    authority = Authority(logging.getLogger("test"))
    assert not authority.may_arm(FORGER, arm=False)
    assert authority.commander is None


def test_the_gcs_may_disarm_and_then_only_it_may_arm() -> None:
    authority = Authority(logging.getLogger("test"), gcs=GCS)
    assert authority.may_arm(PLANNER, arm=True)
    assert authority.may_arm(GCS, arm=False)
    assert not authority.may_arm(PLANNER, arm=True)
    assert authority.may_arm(GCS, arm=True)


@pytest.mark.parametrize("text", ["255", "255/x", "0/1", "256/1", "1/256"])
def test_bad_sources_are_refused(text: str) -> None:
    with pytest.raises(ValueError, match="SYSTEM/COMPONENT|system must be"):
        parse_source(text)
