"""Tracked figures, each from the function of benchmarks/ that measures it by hand.

asv runs this checkout's suite against each commit's installed packages; a benchmark
script imported here holds only the measuring code, so every commit is measured the
same way. Kept quick (few repeats, short missions): the history is for trends and
> 20 % steps (benchmarks/asv_regressions.py), not for the last per cent.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))
ROOT = HERE.parent
SCENARIOS = ROOT / "compose" / "scenarios"
PLANNERS = ["paper", "straight", "vo", "orca", "sampling"]
ROBOTS = {"kinematic": "paper.toml", "rover": "paper-rover.toml"}


class Codec:
    """Encode and decode of every frame's payloads (benchmarks/codec_speed.py)."""

    params = (["WorldTruth", "TrackList"], [10, 100])
    param_names = ["message", "items"]
    repeat = (3, 5, 2.0)

    def setup(self, message: str, items: int) -> None:
        from codec_speed import samples

        from protocol.codec import encode
        self.msg = samples(items)[0 if message == "WorldTruth" else 1]
        self.payload = encode(self.msg)

    def time_encode(self, message: str, items: int) -> None:
        from protocol.codec import encode
        encode(self.msg)

    def time_decode(self, message: str, items: int) -> None:
        from protocol.codec import decode
        decode(self.payload, type(self.msg))


class MavlinkHot:
    """The three MAVLink messages of every frame: the drone's pose in, the setpoint out
    and in (benchmarks/frame_trace.py times the same calls in its in-process table)."""

    repeat = (3, 5, 2.0)

    def setup(self) -> None:
        from protocol.mavlink import MavlinkParser, MavlinkWriter
        from protocol.messages import VehicleState, VelocityCommand
        self.state, self.cmd = VehicleState(1.0, 2.0, -5.0, 0.1, 0.2), VelocityCommand(
            3, 0.3, 1.0, -0.5)
        self.writer, self.parser = MavlinkWriter(245, 191), MavlinkParser()
        uav = MavlinkWriter(2, 1)
        self.pose = uav.local_position(self.state, 0.3) + uav.attitude(self.state, 0.3)
        self.setpoint = self.writer.velocity_setpoint(self.cmd)

    def time_pack_setpoint(self) -> None:
        self.writer.velocity_setpoint(self.cmd)

    def time_parse_pose(self) -> None:
        from protocol.mavlink import state_from
        by_type = {m.get_type(): m for m in self.parser.parse(self.pose)}
        state_from(by_type["LOCAL_POSITION_NED"], by_type.get("ATTITUDE"))

    def time_parse_setpoint(self) -> None:
        from protocol.mavlink import velocity_command_from
        velocity_command_from(self.parser.parse(self.setpoint)[0], 0.1)


class PlannerFrame:
    """Median plan() per frame of each built-in planner and robot model, on a recorded
    episode at 10 obstacles (benchmarks/planner_time.py; orca needs pyrvo, in the
    environment through asv.conf.json's matrix)."""

    params = (PLANNERS, list(ROBOTS))
    param_names = ["planner", "robot"]
    unit = "us"
    repeat, number, rounds, timeout = 1, 1, 1, 600

    def track_plan_median(self, planner: str, robot: str) -> float:
        from planner_time import parse_args, time_case
        args = parse_args(["--episodes", "1", "--obstacles", "10", "--planners", planner])
        return float(time_case(str(SCENARIOS / ROBOTS[robot]), None, args)[0]["median_us"])


class TrackerUpdate:
    """Median per sensor frame (benchmarks/tracker_update.py): the observer's whole frame
    (sensor model, tracker, messages) and ``Tracker.update`` alone."""

    params = [10, 100, 1000]
    param_names = ["obstacles"]
    unit = "ms"
    repeat, number, rounds, timeout = 1, 1, 1, 600

    def track_update_median(self, obstacles: int) -> float:
        from tracker_update import parse_args, time_observer
        return float(time_observer(obstacles, parse_args(["--frames", "30", "--warmup", "10"]))[0])

    def track_tracker_median(self, obstacles: int) -> float:
        from tracker_update import parse_args, time_tracker
        return float(time_tracker(obstacles, parse_args(["--frames", "30", "--warmup", "10"]))[0])


class Lockstep:
    """Lockstep frames/s at 10 obstacles: the stack as three processes on one CPU
    (benchmarks/lockstep_rate.py; world_sim's own count)."""

    unit = "frames/s"
    repeat, number, rounds, timeout = 1, 1, 1, 600

    def track_frames_per_s(self) -> float:
        from lockstep_rate import bench_scenario, mission

        from compose.run.launcher import stack_cpu
        scenario = bench_scenario(10, "lockstep", 600)
        return mission(scenario, "asv", True, stack_cpu(scenario)).per_s


class Sweep:
    """Sweep episodes/s on one worker, the first 6 cells of the Fig. 5 grid, ideal
    perception and the drone's tracker (benchmarks/sweep_throughput.py)."""

    params = ["ideal", "tracker"]
    param_names = ["perception"]
    unit = "episodes/s"
    repeat, number, rounds, timeout = 1, 1, 1, 600

    def setup(self, perception: str) -> None:
        """One untimed episode first: the compiled loops' first call compiles them (or
        loads them from numba's cache, which a freshly installed commit does not have),
        a cost of the process, not of the sweep's episodes."""
        from sweep_throughput import GRID, SCENARIO, measure

        from compose.study.sweep import tasks_of
        from protocol.scenario import load_scenario, with_overrides
        self.base = with_overrides(load_scenario(SCENARIO), {"sensor.perception": perception})
        self.tasks = tasks_of(self.base, GRID, 1)[:6]
        measure(self.base, self.tasks[:1], 1)

    def track_episodes_per_s(self, perception: str) -> float:
        from sweep_throughput import measure

        wall, _ = measure(self.base, self.tasks, 1)
        return len(self.tasks) / wall
