"""A stand-in for a real detector: publishes map-frame detections on ``uav/detections``.

A real detector (a camera pipeline on the drone) would publish what it sees in its
images; this one looks at ``world/truth`` instead and adds seeded Gaussian noise, so
``uav-observer --detections external`` can be tried without a camera:

    world-sim --scenario compose/scenarios/paper.toml --run ext &
    uav-observer --run ext --detections external &
    ugv-planner --run ext &
    python examples/detector_publisher.py --run ext --connect tcp/127.0.0.1:7447

Each truth frame gives one :class:`~protocol.messages.Detections` with the obstacles
within ``--range`` of the drone, stamped with the frame's tick and simulation time, and
a diagonal covariance of ``--noise`` squared. Stop it with Ctrl-C.
"""

from __future__ import annotations

import argparse
import logging
import queue
import time
from collections.abc import Sequence

import numpy as np
import zenoh

from protocol.codec import decode, encode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.messages import Detection, Detections, WorldTruth
from protocol.shell.session import TransportOptions, zenoh_config


def detect(truth: WorldTruth, rng: np.random.Generator, noise: float, reach: float
           ) -> Detections:
    """The obstacles within ``reach`` of the drone, each position plus N(0, noise^2)."""
    seen = [o for o in truth.obstacles
            if np.hypot(o.x - truth.uav.x, o.y - truth.uav.y) <= reach]
    variance = noise * noise
    return Detections(truth.tick, truth.t, time.time_ns(), tuple(
        Detection(float(o.x + rng.normal(0.0, noise)), float(o.y + rng.normal(0.0, noise)),
                  o.radius, (variance, 0.0, 0.0, variance)) for o in seen))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", default="default")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--noise", type=float, default=0.05, help="position sigma (m)")
    p.add_argument("--range", type=float, default=8.0, dest="reach",
                   help="how far from the drone obstacles are seen (m)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--log-level", default="INFO")
    args = p.parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(asctime)s detector %(message)s")
    keys, rng = RunKeys(args.run), np.random.default_rng(args.seed)
    frames: queue.Queue[bytes] = queue.Queue(maxsize=64)

    def on_truth(sample: zenoh.Sample) -> None:  # no work in the callback: hand it over
        if not frames.full():
            frames.put_nowait(sample.payload.to_bytes())

    options = TransportOptions(connect=tuple(args.connect or ["tcp/127.0.0.1:7447"]))
    with zenoh.open(zenoh_config(options)) as session:
        pub = session.declare_publisher(keys.uav_detections,
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        session.declare_subscriber(keys.world_truth, on_truth)
        logging.info("publishing detections on %s", keys.uav_detections)
        try:
            while True:
                payload = frames.get()
                try:
                    truth = decode(payload, WorldTruth)
                except ProtocolError:
                    continue
                pub.put(encode(detect(truth, rng, args.noise, args.reach)))
        except KeyboardInterrupt:
            return 0


if __name__ == "__main__":
    raise SystemExit(main())
