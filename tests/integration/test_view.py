"""``cosim up --view``: a plain WebSocket client sees the run's Foxglove channels live."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import websockets

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
DEADLINE = 60.0
EXPECTED = {"/world/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms",
            "/ugv/path": "foxglove.PosesInFrame", "/uav/tracks": "foxglove.SceneUpdate",
            "/ugv/plan": "cosim.PlanState", "/metrics": "cosim.Metrics"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


async def connect(port: int, proc: subprocess.Popen[bytes]) -> Any:
    """Retry until the view's server accepts (readiness, not a fixed sleep)."""
    deadline = time.monotonic() + DEADLINE
    while True:
        assert proc.poll() is None, f"cosim up exited with {proc.returncode}"
        try:
            return await websockets.connect(f"ws://127.0.0.1:{port}",
                                            subprotocols=["foxglove.sdk.v1"])
        except OSError:
            assert time.monotonic() < deadline, "the view never listened"
            await asyncio.sleep(0.05)


async def watch(port: int, proc: subprocess.Popen[bytes]) -> tuple[dict[str, Any], bytes]:
    ws = await connect(port, proc)
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        channels: dict[str, Any] = {}
        while not set(EXPECTED) <= set(channels):
            message = json.loads(await asyncio.wait_for(ws.recv(), DEADLINE))
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels["/world/scene"]["id"]}]}))
        while True:
            data = await asyncio.wait_for(ws.recv(), DEADLINE)
            if isinstance(data, bytes):
                return channels, data


def test_cosim_up_view_advertises_the_channels_and_streams_binary_data(tmp_path: Path) -> None:
    port = free_port()
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "compose.cli.main", "up", str(PAPER), "--seed", "4", "--quiet",
         "--view", "--view-port", str(port), "--view-rate", "4", "--log-dir", str(logs)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        channels, data = asyncio.run(watch(port, proc))
        out, _ = proc.communicate(timeout=DEADLINE)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if proc.stdout is not None:  # a failure must not leave the pipe to a later test's GC
            proc.stdout.close()
        for log in sorted(logs.glob("*.log")):
            print(f"--- {log.name}\n{log.read_text(errors='replace')[-2000:]}")
    # frame 0 waited for the view, so a fast lockstep episode cannot end before it listens
    assert "alive/view" in (logs / "world_sim.log").read_text()
    for topic, schema in EXPECTED.items():
        assert channels[topic]["schemaName"] == schema
    assert channels["/world/scene"]["encoding"] == "protobuf"
    assert channels["/metrics"]["encoding"] == "json"
    # Binary message data: opcode 1, then the subscription id (uint32 LE).
    assert data[0] == 1
    assert int.from_bytes(data[1:5], "little") == 7
    text = out.decode()
    assert f"view: ws://127.0.0.1:{port}" in text
    assert proc.returncode == 0, text
