"""The small fleets the fleet tests run, and the helpers that start them and read their ends.

Every fleet is built by :func:`fleet_toml` from the same robots (:data:`UGV_ENDS`: paths
that cross in the middle of a 10 x 10 m map) and drones; a test's fleet that differs on
purpose (fewer robots, other drones, no sensor section) says so in its arguments.
:data:`SMALL_FLEET` is the 5-UGV, 2-UAV fleet the process and recording tests share.
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from compose.run.fleet_up import fleet_children
from world_sim.shell.fleet_node import default_waits

if TYPE_CHECKING:
    from compose.run.fleet_inprocess import FleetResult
    from protocol.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

UGV_ENDS: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "a": ((0.0, 0.0), (10.0, 10.0)),
    "b": ((10.0, 0.0), (0.0, 10.0)),
    "c": ((0.0, 5.0), (10.0, 5.0)),
    "d": ((5.0, 0.0), (5.0, 10.0)),
    "e": ((10.0, 10.0), (0.0, 0.0)),
}
"""Each UGV's start and goal [m]: corner to corner, side to side, all through the centre."""


@dataclass(frozen=True)
class Drone:
    id: str
    hover_point: tuple[float, float]
    serves: tuple[str, ...] = ()
    """The UGVs it sends tracks to; none: a hovering drone's default, every UGV."""


def _point(xy: Sequence[float]) -> str:
    return "[" + ", ".join(repr(float(v)) for v in xy) + "]"


def fleet_toml(name: str, *, seed: int, ugvs: str, uavs: Sequence[Drone],
               map_size: float | None = 10.0, obstacles: int | None = None,
               planner: str | None = None, perception: str | None = None,
               sensing_radius: float | None = None) -> str:
    """A fleet scenario's TOML text: the UGVs named in ``ugvs`` (from :data:`UGV_ENDS`)
    and the drones ``uavs``; a section whose settings are all None is left out, so the
    scenario's defaults hold there. ``map_size`` [m] is the square map's side."""
    lines = [f'name = "{name}"', f"seed = {seed}"]

    def section(table: str, **values: str | None) -> None:
        given = {k: v for k, v in values.items() if v is not None}
        if given:
            lines.extend(["", f"[{table}]", *(f"{k} = {v}" for k, v in given.items())])

    size = None if map_size is None else repr(float(map_size))
    section("map", width=size, height=size)
    section("obstacles", count=None if obstacles is None else str(obstacles))
    section("planner", name=None if planner is None else f'"{planner}"')
    section("sensor", perception=None if perception is None else f'"{perception}"',
            sensing_radius=None if sensing_radius is None else repr(float(sensing_radius)))
    for ugv in ugvs:
        start, goal = UGV_ENDS[ugv]
        lines.extend(["", "[[ugvs]]", f'id = "{ugv}"', f"start = {_point(start)}",
                      f"goal = {_point(goal)}"])
    for uav in uavs:
        lines.extend(["", "[[uavs]]", f'id = "{uav.id}"',
                      f"hover_point = {_point(uav.hover_point)}"])
        if uav.serves:
            lines.append("serves = [" + ", ".join(f'"{u}"' for u in uav.serves) + "]")
    return "\n".join(lines) + "\n"


SMALL_FLEET = fleet_toml(
    "fleet-small", seed=3, ugvs="abcde",
    uavs=(Drone("west", (2.5, 5.0), ("a", "b", "c")), Drone("east", (7.5, 5.0), ("c", "d", "e"))),
    obstacles=4, planner="sampling", perception="tracker", sensing_radius=7.0)
"""The paper's fleet shrunk to 10 x 10 m and 4 obstacles: the robots' paths still meet
in the middle, and UGV c, served by both drones, plans on their fused lists."""


def write_fleet(directory: Path, text: str = SMALL_FLEET,
                file: str = "fleet-small.toml") -> Path:
    """``text`` written to ``directory/file``, for the processes to read."""
    path = directory / file
    path.write_text(text)
    return path


DIGEST = re.compile(r"fleet digest ([0-9a-f]{64})")
"""The fleet digest line world_sim and ``cosim up`` print (world_sim.fleet_world)."""
VEHICLE_END = re.compile(r"^  (\w+): outcome=(\w+) time=([0-9.]+)s", re.MULTILINE)
"""A vehicle's line under the outcome line: (id, outcome, time to 0.1 s)."""


def vehicle_ends(twin: FleetResult) -> list[tuple[str, str, str]]:
    """What :data:`VEHICLE_END` finds in the output of a run that ended as ``twin``."""
    return [(v.id, v.outcome, f"{v.time:.1f}") for v in twin.vehicles]


def start_cosim(*args: str) -> subprocess.Popen[str]:
    """``python -m compose ARGS`` from the checkout, stdout and stderr in one text pipe."""
    return subprocess.Popen([sys.executable, "-m", "compose", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def start_fleet(cosim: Any, path: Path, scenario: Scenario, also_wait: str) -> list[Any]:
    """On the ``cosim`` fixture: world_sim, its frame 0 waiting for the fleet's processes
    and ``also_wait``, then every vehicle's process. The nodes, world_sim first."""
    world = cosim.world(path, wait_for=[*default_waits(scenario), also_wait])
    return [world] + [cosim.start(name, module, own)
                      for name, module, own in fleet_children(scenario)]
