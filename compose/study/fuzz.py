"""Fuzzing every entry point that takes bytes from the network or a file (hypothesis).

Entry points: the msgpack codec, the MAVLink parser (and the converters after it), the
scenario loader, and the inbox handler of each process shell (world_sim's commands, the
planner's telemetry and tracks, the observer's truth and UAV pose). Each gets, per
message kind, random bytes, valid payloads with bytes flipped, cut or spliced, and
random msgpack trees; world_sim's commands also get well-formed COMMAND_LONG and
COMMAND_INT frames of every command it answers (and any other id) with any float32 in
every parameter (NaN, infinities, subnormals, the largest), from any system. An
expected rejection (:class:`~protocol.errors.CosimError`) is fine; anything else raised
is a crash. Used by ``benchmarks/fuzz.py`` (10,000 cases per kind) and, a fixed-seed
slice, by the tests. Needs ``hypothesis`` (the test extra).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import zenoh
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.inprocess import run_episode
from compose.run.toml_out import scenario_to_toml
from protocol.codec import decode, encode
from protocol.errors import CosimError
from protocol.keys import RunKeys
from protocol.mavlink import (
    ARM_DISARM,
    PLANNER_SYSTEM,
    MavlinkParser,
    MavlinkWriter,
    command_from,
    state_from,
    velocity_command_from,
)
from protocol.messages import VehicleState, VelocityCommand
from protocol.scenario import Scenario, from_dict, load_scenario, parse_scenario, to_dict
from protocol.shell.session import Received, TransportOptions, zenoh_config
from uav_observer.process import ObserverShell
from uav_observer.shell.uav_source import ZenohUavSource
from ugv_planner.shell.link import UgvLink
from world_sim.process import WorldShell

__all__ = ["FuzzResult", "entry_points", "fuzz"]

ROOT = Path(__file__).resolve().parents[2]
KEYS = RunKeys("fuzz")
Target = Callable[[bytes], None]


@dataclass(slots=True)
class FuzzResult:
    """Cases run, crashes (unexpected exceptions) and the first crash's text."""

    entry: str
    kind: str
    cases: int = 0
    crashes: int = 0
    seconds: float = 0.0
    first_crash: str = ""
    kinds_of_crash: set[str] = field(default_factory=set)


def mutated(valid: list[bytes]) -> st.SearchStrategy[bytes]:
    """Valid payloads with bytes overwritten, cut short, or spliced with others."""
    edits = st.lists(st.tuples(st.integers(0, 4095), st.integers(0, 255)), max_size=6)

    def apply(base: bytes, changes: list[tuple[int, int]], cut: int, tail: bytes) -> bytes:
        data = bytearray(base)
        for where, value in changes:
            if data:
                data[where % len(data)] = value
        return bytes(data[:cut] if cut < len(data) else data) + tail

    return st.builds(apply, st.sampled_from(valid), edits, st.integers(0, 4096),
                     st.binary(max_size=32))


TREES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=6),
    max_leaves=24).map(lambda tree: msgpack.packb(tree, use_bin_type=True))


def payloads(valid: list[bytes]) -> st.SearchStrategy[bytes]:
    return st.binary(max_size=512) | mutated(valid) | TREES


ANSWERED_COMMANDS = (mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                     mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, ARM_DISARM,
                     mavlink2.MAV_CMD_DO_SET_MODE)
ANY_FLOAT = st.floats(width=32) | st.sampled_from(
    [float("nan"), float("inf"), float("-inf"), 1e-45, 3.4028235e38, -3.4028235e38, -1.0])


def _command_frame(kind: str, command: int, source: tuple[int, int], target: int,
                   params: list[float]) -> bytes:
    tx = mavlink2.MAVLink(None, srcSystem=source[0], srcComponent=source[1])
    if kind == "COMMAND_LONG":
        msg = tx.command_long_encode(target, 1, command, 0, *params)
    else:
        msg = tx.command_int_encode(target, 1, 0, command, 0, 0, *params[:4], 0, 0, params[6])
    return bytes(msg.pack(tx))


def command_floats(kind: str) -> st.SearchStrategy[bytes]:
    """Well-formed ``kind`` frames: an answered command (or any id), any float32 in every
    parameter, from any system and component, to either vehicle or all."""
    return st.builds(_command_frame, st.just(kind),
                     st.sampled_from(ANSWERED_COMMANDS) | st.integers(0, 65535),
                     st.tuples(st.integers(1, 255), st.integers(0, 255)),
                     st.sampled_from([0, 1, 2]), st.lists(ANY_FLOAT, min_size=7, max_size=7))


class Samples:
    """Valid payloads of every kind, from one in-process episode of the paper scenario."""

    def __init__(self) -> None:
        self.scenario = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
        scenario = self.scenario
        rec = run_episode(scenario, record=True).recording
        assert rec is not None
        self.msgpack = {"world_truth": [encode(t) for t in rec.truths[:20]],
                        "world_event": [encode(e) for e in rec.events] or [b"\x80"],
                        "track_list": [encode(t) for t in rec.tracks[:20]],
                        "plan_state": [encode(p) for p in rec.plans[:20]]}
        ugv, planner = MavlinkWriter(1, 1), MavlinkWriter(PLANNER_SYSTEM, 191)
        state = VehicleState(1.0, 2.0, 0.0, 0.5, 0.5, 0.0, 0.3)
        self.mavlink = {
            "HEARTBEAT": [ugv.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)],
            "LOCAL_POSITION_NED": [ugv.local_position(state, 0.1 * k) for k in range(5)],
            "ATTITUDE": [ugv.attitude(state, 0.2)],
            "SET_POSITION_TARGET_LOCAL_NED": [planner.velocity_setpoint(
                VelocityCommand(k, 0.1 * k, 1.0, -1.0)) for k in range(5)],
            "COMMAND_LONG": [planner.command_long(ARM_DISARM, (1.0,))],
            "COMMAND_ACK": [ugv.command_ack(ARM_DISARM, 0)]}
        self.telemetry = [ugv.local_position(state, 0.1 * k) + ugv.attitude(state, 0.1 * k)
                          for k in range(5)]
        self.toml = scenario_to_toml(scenario).encode()


def _converters(messages: list[Any]) -> None:
    for msg in messages:
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            state_from(msg)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            velocity_command_from(msg, 0.1)
        elif kind == "COMMAND_LONG":
            command_from(msg)


def _scenario_dict(data: bytes, base: Scenario) -> None:
    """A msgpack tree merged over the valid scenario's dict, then validated."""
    try:
        tree = msgpack.unpackb(data, raw=False, strict_map_key=False)
    except (ValueError, msgpack.UnpackException):
        return
    merged = to_dict(base)
    if isinstance(tree, dict):
        merged.update({str(k): v for k, v in tree.items()})
    from_dict(merged)


def _decoder(kind: str) -> Target:
    def target(data: bytes) -> None:
        decode(data, kind)
    return target


def _toml(data: bytes) -> None:
    parse_scenario(data.decode("utf-8", "replace"))


@contextmanager
def _shells(scenario: Scenario) -> Iterator[dict[str, Any]]:
    """The three shells' inbox handlers on a Zenoh session that talks to nobody."""
    options = TransportOptions(listen=(), connect=())
    log = logging.getLogger("fuzz")
    with zenoh.open(zenoh_config(options)) as session:
        stop = threading.Event()
        world = WorldShell(session, scenario, KEYS, stop, log)
        link = UgvLink(session, KEYS, scenario.map.dt, log)
        source = ZenohUavSource(world.intake.inbox.__class__(), scenario.map.dt)
        observer = ObserverShell(session, scenario, KEYS, stop, log, source)
        try:
            yield {"world": world, "link": link, "observer": observer, "source": source}
        finally:
            link.close()


def entry_points(samples: Samples, shells: dict[str, Any]) -> dict[str, dict[str, tuple[
        st.SearchStrategy[bytes], Target]]]:
    """entry point -> message kind -> (inputs, target)."""
    parser = MavlinkParser()
    world, link, observer = shells["world"], shells["link"], shells["observer"]
    source: ZenohUavSource = shells["source"]

    def feed(inbox: Any, key: str, handle: Callable[[], Any]) -> Target:
        def target(data: bytes) -> None:
            inbox.put(Received(key, data, time.time_ns(), "fuzz"))
            handle()
        return target

    def observe() -> None:
        observer.pump(0.0)
        observer.ready(True)
        del observer.pending[:-2]

    return {
        "codec.decode": {kind: (payloads(valid), _decoder(kind))
                         for kind, valid in samples.msgpack.items()},
        "mavlink.parse": {kind: (payloads(valid), lambda d: _converters(parser.parse(d)))
                          for kind, valid in samples.mavlink.items()},
        "scenario": {
            "toml": (mutated([samples.toml]) | st.binary(max_size=256), _toml),
            "dict": (TREES, lambda d: _scenario_dict(d, samples.scenario))},
        "world_sim.commands": {
            kind: (payloads(samples.mavlink[kind]),
                   feed(world.intake.inbox, KEYS.ugv_command, lambda: world.intake.poll(0.0)))
            for kind in ("SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG")} | {
            f"{kind} floats": (command_floats(kind), feed(
                world.intake.inbox, KEYS.ugv_command, lambda: world.intake.poll(0.0)))
            for kind in ("COMMAND_LONG", "COMMAND_INT")},
        "ugv_planner.inbox": {
            "telemetry": (payloads(samples.telemetry),
                          feed(link.inbox, KEYS.ugv_telemetry, lambda: link.pump(0.0))),
            "tracks": (payloads(samples.msgpack["track_list"]),
                       feed(link.inbox, KEYS.uav_tracks, lambda: link.pump(0.0)))},
        "uav_observer.inbox": {
            "truth": (payloads(samples.msgpack["world_truth"]),
                      feed(observer.inbox, KEYS.world_truth, observe)),
            "uav_pose": (payloads(samples.telemetry),
                         feed(source.inbox, KEYS.uav_mavlink, lambda: source.poll(0.0)))},
    }


def fuzz_one(entry: str, kind: str, inputs: st.SearchStrategy[bytes], target: Target,
             cases: int, seed_value: int) -> FuzzResult:
    """Run ``cases`` inputs through ``target``; count unexpected exceptions, never stop."""
    result = FuzzResult(entry, kind)

    @seed(seed_value)
    @settings(max_examples=cases, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(inputs)
    def case(data: bytes) -> None:
        result.cases += 1
        try:
            target(data)
        except CosimError:
            pass  # an expected, counted rejection
        except Exception as exc:  # noqa: BLE001 - a crash is what is being counted
            result.crashes += 1
            result.kinds_of_crash.add(type(exc).__name__)
            result.first_crash = result.first_crash or f"{type(exc).__name__}: {exc}"

    started = time.perf_counter()
    case()
    result.seconds = time.perf_counter() - started
    return result


def fuzz(cases: int, seed_value: int = 1,
         report: Callable[[FuzzResult], None] | None = None) -> list[FuzzResult]:
    """Every entry point and kind, ``cases`` each; the shells' drop warnings are muted."""
    samples = Samples()
    results = []
    previous = logging.root.manager.disable
    logging.disable(logging.WARNING)
    try:
        with _shells(samples.scenario) as shells:
            for entry, kinds in entry_points(samples, shells).items():
                for kind, (inputs, target) in kinds.items():
                    results.append(fuzz_one(entry, kind, inputs, target, cases, seed_value))
                    if report is not None:
                        report(results[-1])
    finally:
        logging.disable(previous)
    return results
