"""``--view`` of ``cosim up`` / ``cosim demo``: the view process (compose.record.view) beside a run.

Started before the run, connecting to the port world_sim will listen on, so it links as
soon as world_sim is up; after the run the launcher waits for it to finish showing the
episode (a lockstep run plays at the view's rate), then stops it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from compose.run.launcher import Child, spawn
from compose.run.toml_out import scenario_to_toml
from protocol.scenario import Scenario

__all__ = ["finish_view", "start_view", "view_timeout"]

LINGER = 5.0
"""Seconds the view keeps serving after it has shown the episode's end."""


def start_view(scenario: Scenario, run: str, port: int, view_port: int, rate: float,
               wait: float, logs: Path, log_level: str) -> Child:
    """Start the view process; it serves ws://127.0.0.1:view_port and, in lockstep,
    starts playing at the first client's subscription or after ``wait`` s without one."""
    file = logs / "view-scenario.toml"
    file.write_text(scenario_to_toml(scenario))
    return spawn("view", "compose.record.view",
                 ["--run", run, "--connect", f"tcp/127.0.0.1:{port}", "--scenario", str(file),
                  "--port", str(view_port), "--rate", str(rate), "--wait", str(wait),
                  "--linger", str(LINGER),
                  "--log-level", log_level], logs)


def view_timeout(wait: float, end: float, rate: float) -> float:
    """The longest the view may still need once the run is over: the wait for a client,
    the episode of ``end`` s at ``rate`` and the linger."""
    return wait + end / rate + LINGER


def finish_view(view: Child, ran: bool, timeout: float) -> int:
    """Wait for the view to show the episode (at most ``timeout`` s), then stop it."""
    if ran:
        try:
            view.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            print(f"view: still playing after {timeout:.0f} s; stopping it", file=sys.stderr)
    return view.stop()
