"""Bounded inputs: MAVLink payloads, the scenario digest and the recorder's frame count."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.record.recorder import frames_published
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import FRAMES_PER_PAYLOAD, PAYLOAD_MAX, MavlinkParser, MavlinkWriter
from protocol.messages import VehicleState
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.identity import Identity, scenario_digest

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")


def test_a_payload_beyond_the_frame_bound_is_rejected_before_parsing() -> None:
    with pytest.raises(ProtocolError, match=f"exceeds {PAYLOAD_MAX}"):
        MavlinkParser().parse(bytes(8 * 1024 * 1024))


def test_too_many_frames_in_one_payload_are_rejected() -> None:
    tx = MavlinkWriter(1, 1)
    frames = [tx.local_position(VehicleState(0.0, 0.0), k * 0.1)
              for k in range(FRAMES_PER_PAYLOAD + 1)]
    parser = MavlinkParser()
    assert len(parser.parse(b"".join(frames[:-1]))) == FRAMES_PER_PAYLOAD
    with pytest.raises(ProtocolError, match="frames in one payload"):
        parser.parse(b"".join(frames))


def test_the_digest_names_the_scenario() -> None:
    assert scenario_digest(PAPER) == scenario_digest(with_overrides(PAPER, {}))
    assert scenario_digest(PAPER) != scenario_digest(with_overrides(PAPER, {"seed": 9}))


def test_identity_keys_round_trip() -> None:
    keys = RunKeys("r1")
    me = Identity(12, "abc", scenario_digest(PAPER))
    assert Identity.parse(keys, me.key(keys)) == me


@pytest.mark.parametrize(("ticks", "from_zero", "published"), [
    (set(), False, 0), ({0, 1, 2}, True, 3), ({5, 6, 9}, False, 5), ({5, 6}, True, 7)])
def test_frames_published(ticks: set[int], from_zero: bool, published: int) -> None:
    assert frames_published(ticks, from_zero) == published
