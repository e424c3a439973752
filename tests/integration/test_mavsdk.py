"""MAVSDK (a real ground-station library, native core) drives world_sim's rover over UDP.

``world-sim --mavlink-out udpout:127.0.0.1:PORT`` with no planner; MAVSDK listens on
PORT, finds the rover (system 1), reads its position through ``telemetry``, arms it
through ``action``, streams ``offboard.set_velocity_ned`` (type_mask 0x09C7) north and
sees the rover go north; ``offboard.stop()`` (a mode change to HOLD) stops it.
"""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import Scenario, load_scenario, with_overrides

mavsdk = pytest.importorskip("mavsdk.asyncio", reason="mavsdk is in the [interop] extra")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 30.0
START = (5.0, 5.0)


def gcs_scenario() -> Scenario:
    """An empty 50 x 50 m yard in realtime with a long episode: a ground station's playground."""
    paper = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    return with_overrides(paper, {
        "obstacles.count": 0, "timing.mode": "realtime", "map.width": 50.0,
        "map.height": 50.0, "map.timeout_per_metre": 10.0, "ugv.start": list(START),
        "waypoints": [[40.0, 40.0]], "ugv.model": "rover"})


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


async def until(condition: Callable[[], Awaitable[bool]], what: str) -> None:
    """Poll ``condition`` (on telemetry, not on time) until it holds or DEADLINE passes."""
    async def loop() -> None:
        while not await condition():
            await asyncio.sleep(0.05)

    try:
        await asyncio.wait_for(loop(), DEADLINE)
    except TimeoutError:
        pytest.fail(f"not within {DEADLINE:.0f} s: {what}")


async def drive(port: int) -> dict[str, Any]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        systems: dict[int, Any] = {}

        async def found_rover() -> bool:
            systems.update({await s.get_system_id(): s for s in await m.get_systems()})
            return 1 in systems

        await until(found_rover, "MAVSDK sees system 1")
        rover = systems[1]
        telemetry, action = TelemetryAsync(rover), ActionAsync(rover)
        offboard = OffboardAsync(rover)
        pv: list[Any] = []

        async def position() -> bool:
            pv[:] = [await telemetry.position_velocity_ned()]
            return math.isfinite(pv[0].position.north_m)

        await until(position, "a position from LOCAL_POSITION_NED")
        start = (pv[0].position.north_m, pv[0].position.east_m)
        await action.arm()
        await offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))
        await offboard.start()
        await until(lambda: _moved(position, pv, start, 1.5), "the rover 1.5 m north")
        moving = pv[0]
        await offboard.stop()

        async def stopped() -> bool:
            await position()
            return math.hypot(pv[0].velocity.north_m_s, pv[0].velocity.east_m_s) < 0.01

        await until(stopped, "the rover at rest after offboard.stop()")
        rest = pv[0]
        await action.disarm()
        return {"start": start, "moving": moving, "rest": rest,
                "vehicle": str(await rover.vehicle_type())}


async def _moved(position: Callable[[], Awaitable[bool]], pv: list[Any],
                 start: tuple[float, float], metres: float) -> bool:
    await position()
    return bool(pv[0].position.north_m - start[0] >= metres)


def test_mavsdk_arms_and_drives_the_rover_offboard(cosim: Any) -> None:
    port = free_udp_port()
    path = cosim.scenario_file(gcs_scenario())
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(path), "--listen", "tcp/127.0.0.1:0", "--wait-for", "",
        "--mavlink-out", f"udpout:127.0.0.1:{port}"])
    cosim.liveliness().wait_alive(["world_sim"], [world])
    result = asyncio.run(drive(port))

    assert result["start"] == pytest.approx(START, abs=1e-3)
    moving = result["moving"]
    assert moving.velocity.north_m_s > 0.5
    assert abs(moving.position.east_m - START[1]) < 0.05  # north, as commanded
    rest = result["rest"]
    assert rest.position.north_m - moving.position.north_m < 1.0  # braked at 2 m/s^2
    assert world.stop() == 130  # stopped by the test, not by an episode end
    log = world.log()
    assert "commander is system 245 component 190" in log  # MAVSDK's GCS ids
    assert "mode HOLD" in log
    counts = world.counts()
    assert counts["setpoints"] > 0
    assert counts["rejected_setpoints"] == counts["forged"] == 0
