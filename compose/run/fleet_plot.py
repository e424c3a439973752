"""A fleet episode drawn: each UGV's path in its own colour, the obstacles' faint.

Start (circle) and goal (star) of every UGV, a cross where one collided, each drone's
ground track dotted; what ``cosim run fleet --plot`` (in-process or as processes: then
from its recording, :func:`recorded_fleet`) and the gallery draw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from compose.run.fleet_inprocess import FleetResult, VehicleResult
from compose.run.fleet_report import VehicleEnd
from protocol.codec import decode
from protocol.fleet import uav_ids, ugv_ids, ugv_scenarios
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser
from protocol.messages import VehicleState, WorldTruth
from protocol.scenario import Scenario
from world_sim.fleet_world import FleetTruth

__all__ = ["draw_fleet", "fleet_facts", "fleet_thumbnail", "recorded_fleet"]


def recorded_fleet(scenario: Scenario, mcap: Path, run: str, outcome: str,
                   ends: Sequence[VehicleEnd]) -> FleetResult:
    """A fleet run's frames as its recording holds them, for :func:`draw_fleet`: the
    obstacles from ``world/truth`` (which lists the robots after them), each vehicle's
    pose from its own LOCAL_POSITION_NED (float32), ``ends`` as the vehicles' outcomes."""
    from mcap.reader import make_reader

    keys = RunKeys(run)
    poses = {keys.of_vehicles(u).ugv_telemetry: ("ugv", i)
             for i, u in enumerate(ugv_ids(scenario))}
    poses |= {keys.of_vehicles("", d).uav_mavlink: ("uav", j)
              for j, d in enumerate(uav_ids(scenario))}
    states: dict[tuple[str, int], dict[int, VehicleState]] = {v: {} for v in poses.values()}
    truths: dict[int, WorldTruth] = {}
    parser, dt = MavlinkParser(), scenario.map.dt
    with mcap.open("rb") as f:
        for _, channel, m in make_reader(f).iter_messages(topics=[keys.world_truth, *poses]):
            if channel.topic == keys.world_truth:
                truth = decode(m.data, WorldTruth)
                truths.setdefault(truth.tick, truth)
                continue
            for frame in parser.parse(m.data):
                if frame.get_type() == "LOCAL_POSITION_NED":
                    tick = round(frame.time_boot_ms / 1000 / dt)
                    states[poses[channel.topic]][tick] = VehicleState(frame.x, frame.y, frame.z)
    count, last = scenario.obstacles.count, {v: min(own.items())[1] if own else
                                                VehicleState(math.nan, math.nan)
                                                for v, own in states.items()}
    frames = []
    for k, tr in sorted(truths.items()):
        last |= {v: own[k] for v, own in states.items() if k in own}  # else the newest
        frames.append(FleetTruth(
            k, tr.t, tr.obstacles[:count],
            tuple(last["ugv", i] for i in range(len(ugv_ids(scenario)))),
            tuple(last["uav", j] for j in range(len(uav_ids(scenario)))), ()))
    vehicles = tuple(VehicleResult(e.id, e.outcome, e.time, math.nan, math.nan, e.hit)
                     for e in ends)
    return FleetResult(outcome, frames[-1].t if frames else 0.0, len(frames), vehicles,
                       0.0, 0.0, "", truths=tuple(frames))


def draw_fleet(scenario: Scenario, result: FleetResult, out: Path, dpi: int = 100,
               legend: bool = True) -> None:
    """Write the drawing of a recorded ``result`` of ``scenario`` to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truths = result.truths
    fig, ax = plt.subplots(figsize=(6.0, 6.0))
    for k in range(len(truths[0].obstacles)):
        ax.plot([t.obstacles[k].x for t in truths], [t.obstacles[k].y for t in truths],
                color="0.75", lw=0.8)
    for j in range(len(truths[0].uavs)):
        ax.plot([t.uavs[j].x for t in truths], [t.uavs[j].y for t in truths], ":",
                color="tab:blue", lw=1.0)
    colours = [f"C{k}" for k in range(10)]
    for i, (vid, v, r) in enumerate(zip(ugv_ids(scenario), ugv_scenarios(scenario),
                                        result.vehicles, strict=True)):
        c = colours[i % len(colours)]
        ax.plot([t.ugvs[i].x for t in truths], [t.ugvs[i].y for t in truths], color=c,
                lw=1.8, label=f"{vid}: {r.outcome} at {r.time:.1f} s")
        ax.plot(*v.ugv.start, "o", color=c)
        ax.plot(*v.waypoints[-1], "*", color=c, markersize=12)
        if r.outcome == "collision":
            end = truths[-1].ugvs[i]
            ax.plot(end.x, end.y, "x", color="black", markersize=10, mew=2)
    m = scenario.map
    ax.set_xlim(-0.5, m.width + 0.5)
    ax.set_ylim(-0.5, m.height + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{scenario.name} seed {scenario.seed}: {result.outcome}, "
                 f"{result.reached}/{len(result.vehicles)} reached")
    if legend:
        ax.legend(loc="upper left", fontsize="small", framealpha=0.8)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def fleet_facts(scenario: Scenario) -> str:
    """One line of what a fleet scenario holds (``cosim scenarios``, the gallery)."""
    from protocol.fleet import uav_scenarios

    s, drones = scenario, uav_scenarios(scenario)
    models = sorted({v.ugv.model for v in ugv_scenarios(s)})
    modes = sorted({d.uav.mode for d in drones})
    return (f"{s.map.width:g} x {s.map.height:g} m, {len(ugv_ids(s))} UGVs "
            f"({', '.join(models)}), {len(drones)} UAVs ({', '.join(modes)}), "
            f"{s.obstacles.count} obstacles (V {s.obstacles.max_speed:g} m/s), "
            f"{s.sensor.perception} perception")


def fleet_thumbnail(scenario: Scenario, out: Path) -> str:
    """Run the fleet's episode and draw it for the gallery; return its outcome line."""
    from compose.run.fleet_inprocess import run_fleet_episode

    result = run_fleet_episode(scenario, record=True)
    draw_fleet(scenario, result, out, dpi=70, legend=False)
    gap = min(v.min_separation for v in result.vehicles)
    return (f"{result.outcome} ({result.reached}/{len(result.vehicles)} reached) at "
            f"{result.time:.1f} s, closest gap {gap:.2f} m")
