"""cosim-ros2 process: a run on a DDS domain as ROS 2 nodes see it, /cmd_vel back in.

It joins the run over Zenoh like any other process and a DDS domain like a ROS 2 node
(``rt/`` topic names, ROS 2 type names, CDR, ROS 2's QoS; docs/ros2.md). It publishes, in
simulation time, /clock, /tf, /tf_static, /ugv/odom, /uav/pose, /uav/tracks, /ugv/plan
and, on scenarios with terrain, the drone's map on /map. With ``--command`` it is the
UGV's commander instead of ugv_planner: it arms the UGV and answers every frame with the
/cmd_vel in force as a MAVLink setpoint, signed with ``--mavlink-key``; the other
processes then run with ``--commander ros2_bridge`` (lockstep waits for the bridge; under
``--secure`` only the bridge's certificate may put commands).
Exit status: 0 stopped cleanly, 2 bad input (or the UGV follows another commander),
5 world_sim or the DDS readers never came, 130 stopped before it started.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from protocol.shell.process import Process, add_common_arguments, argument_type, run_process
from protocol.shell.signing_key import read_key
from protocol.signing import Signing

__all__ = ["main"]

ATTACH = """\
attach to a run started elsewhere (cosim up prints its run name; world_sim listens on
the endpoint given to it, tcp/127.0.0.1:7447 by default):
  cosim-ros2 --run RUN --connect tcp/127.0.0.1:PORT --domain 0
the scenario is fetched from world_sim. On a --secure run add --secure CERTS (the
ros2_bridge certificate; the endpoint is then tls/). To drive the UGV from /cmd_vel the
run must not have a planner: cosim up SCENARIO --ros2 0 --commander ros2 starts it so,
with the run's signing key, and every process with --commander ros2_bridge. A
TwistStamped stamped in simulation time is in force from its stamp, a Twist from its
arrival; either holds 0.5 s. DDS discovery and interfaces come from CYCLONEDDS_URI, as
for any ROS 2 node on rmw_cyclonedds (docs/ros2.md has a loopback-only configuration)."""
DOMAIN_MAX = 232
"""Highest DDS domain id whose RTPS ports fit in 16 bits (DDSI-RTPS 9.6.1.1)."""


def parse_domain(text: str) -> int:
    """A DDS domain id, 0..DOMAIN_MAX."""
    try:
        domain = int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer DDS domain id") from None
    if not 0 <= domain <= DOMAIN_MAX:
        raise ValueError(f"{domain} is outside 0..{DOMAIN_MAX} (the RTPS port range)")
    return domain


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="cosim-ros2", description=__doc__.splitlines()[0],
                                epilog=ATTACH,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_arguments(p)
    p.add_argument("--domain", type=argument_type(parse_domain), default=0,
                   help="DDS domain id, as ROS_DOMAIN_ID (default: %(default)s)")
    p.add_argument("--command", action=argparse.BooleanOptionalAction, default=False,
                   help="drive the UGV from /cmd_vel (geometry_msgs/Twist or TwistStamped): "
                        "arm it and send one setpoint per frame; the run must have no "
                        "ugv_planner (default: listen only)")
    p.add_argument("--mavlink-key", type=argument_type(read_key), metavar="FILE",
                   help="with --command: MAVLink 2 signing key (32 bytes, or 64 hex digits; "
                        "mode 0600), the run's (cosim up makes one): sign the ARM and every "
                        "setpoint, for a world_sim that obeys only signed frames "
                        "(default: unsigned)")
    p.add_argument("--wait-readers", type=int, default=0, metavar="N",
                   help="before going live (world_sim waits for it), wait until N DDS "
                        "readers match /clock, /tf, /ugv/odom, /uav/pose and /uav/tracks, "
                        "so they see frame 0 (default: %(default)s)")
    p.add_argument("--start-timeout", type=float, default=60.0,
                   help="give up on the readers or the ARM after this many s (default: 60)")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)

    def body(ctx: Process) -> int:
        from ros2_bridge.shell.dds import DdsSide  # Cyclone DDS only once the run is up
        from ros2_bridge.shell.loop import BridgeShell

        dds = DdsSide(args.domain, args.command)
        signing = None if args.mavlink_key is None else Signing(args.mavlink_key)
        return BridgeShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log, dds,
                           args.command, signing).run(args.wait_readers, args.start_timeout)

    return run_process("ros2_bridge", args, body)


if __name__ == "__main__":
    raise SystemExit(main())
