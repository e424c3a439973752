"""How far a track's predicted position is off 0.5 s and 1 s ahead, by predictor.

Records ``--episodes`` seeded episodes of ``--scenario`` (default: the rover's) at
``--obstacles`` with the UAV's tracker and the sampling planner. For every confirmed track
within 0.4 m of an obstacle at least ``--border`` m from the map's edges (so the world's
mirroring plays no part), it predicts the obstacle's position ahead with:

- the track's own state (constant velocity), and at 0.6 of its velocity;
- the obstacle's true velocity, and its true velocity and current acceleration (bounds);
- filterpy Kalman filters run on the detections the tracks carry (``Track.measurement``):
  constant velocity with white acceleration of ``sigma_a``, and constant acceleration
  whose acceleration drifts by ``A`` per second (uav_observer/kalman.py's models);
- filterpy's interacting multiple model (``IMMEstimator``) of two such constant-acceleration
  filters, one whose acceleration holds (a segment) and one whose acceleration jumps (a
  change of segment), predicting with and without its acceleration.

Prints the RMS error of each against the truth. For the README, never asserted.

    python benchmarks/prediction_error.py --episodes 10
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from filterpy.kalman import IMMEstimator

from compose.run.inprocess import run_episode
from protocol.messages import ObstacleTruth, TrackStatus
from protocol.scenario import load_scenario, with_overrides
from uav_observer.kalman import Kinematics, MotionModel, reference_filter, reference_update

ROVER = Path(__file__).resolve().parents[1] / "compose" / "scenarios" / "paper-rover.toml"
FILTERS: dict[str, tuple[Literal["cv", "ca"], float]] = {
    "CV, sigma_a 0.5": ("cv", 0.5), "CV, sigma_a 1": ("cv", 1.0), "CV, sigma_a 2": ("cv", 2.0),
    "CA, A 1": ("ca", 1.0), "CA, A 2": ("ca", 2.0), "CA, A 4": ("ca", 4.0)}
IMM = (0.2, 6.0, 0.05)
"""The IMM's two acceleration drifts (m/s² per s) and the chance per frame of leaving the
first model (the second is left five times as often)."""
IMM_NAME = "IMM, CA A 0.2 / 6"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=str(ROVER), help="default: paper-rover.toml")
    parser.add_argument("--obstacles", type=int, default=10,
                        help="obstacles per episode (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=10,
                        help="seeded episodes, seeds 1.. (default: %(default)s)")
    parser.add_argument("--border", type=float, default=2.5,
                        help="keep obstacles at least this far from the edges, m "
                             "(default: %(default)s)")
    return parser.parse_args(argv)


class _Filters:
    """One filterpy filter per model for one track, fed its new detections."""

    def __init__(self, z: tuple[float, ...], noise: float, dt: float) -> None:
        def start(m: MotionModel) -> Any:
            """A filter at the first detection, its derivatives unknown (variance 4)."""
            x0 = np.zeros(m.dim)
            x0[:2] = z
            return reference_filter(m, x0, np.diag([noise ** 2] * 2 + [4.0] * (m.dim - 2)))

        self.models = {name: Kinematics(kind, a, noise).motion_model(dt)
                       for name, (kind, a) in FILTERS.items()}
        self.kf: dict[str, Any] = {name: start(m) for name, m in self.models.items()}
        low, high, leave = IMM
        pair = [start(Kinematics("ca", a, noise).motion_model(dt)) for a in (low, high)]
        switch = np.array([[1.0 - leave, leave], [5.0 * leave, 1.0 - 5.0 * leave]])
        self.imm = IMMEstimator(pair, np.array([0.5, 0.5]), switch)

    def step(self, z: tuple[float, ...] | None) -> None:
        for name, kf in self.kf.items():
            kf.predict()
            if z is not None:
                reference_update(kf, np.asarray(z), self.models[name])
        self.imm.predict()
        if z is not None:  # each filter holds its own H and R; z as a (2, 1) column (F1)
            self.imm.update(np.asarray(z, dtype=np.float64).reshape(2, 1))

    def ahead(self, name: str, tau: float, accelerate: bool = True) -> tuple[float, float]:
        x = (self.imm.x if name == IMM_NAME else self.kf[name].x).ravel()
        ax, ay = (x[4], x[5]) if x.size == 6 and accelerate else (0.0, 0.0)
        return (x[0] + x[2] * tau + 0.5 * ax * tau * tau,
                x[1] + x[3] * tau + 0.5 * ay * tau * tau)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    base = load_scenario(args.scenario)
    dt = base.map.dt
    steps = (round(0.5 / dt), round(1.0 / dt))
    errors: dict[str, dict[int, list[float]]] = {}

    def add(name: str, k: int, guess: tuple[float, float], truth: ObstacleTruth) -> None:
        errors.setdefault(name, {s: [] for s in steps})[k].append(
            math.hypot(guess[0] - truth.x, guess[1] - truth.y))

    for seed in range(1, args.episodes + 1):
        scenario = with_overrides(base, {"obstacles.count": args.obstacles,
                                         "planner.name": "sampling",
                                         "sensor.perception": "tracker", "seed": seed})
        rec = run_episode(scenario, record=True).recording
        assert rec is not None
        width, height = scenario.map.width, scenario.map.height
        filters: dict[int, _Filters] = {}
        last: dict[int, tuple[float, ...]] = {}
        for i, tracks in enumerate(rec.tracks):
            for k in tracks.tracks:
                z = tuple(k.measurement) or None
                fresh = z if z is not None and last.get(k.id) != z else None
                if z is not None:
                    last[k.id] = z
                if k.id not in filters:
                    if z is not None:
                        filters[k.id] = _Filters(z, scenario.sensor.position_noise, dt)
                    continue
                filters[k.id].step(fresh)
            alive = {k.id for k in tracks.tracks}
            for gone in [g for g in filters if g not in alive]:
                del filters[gone]
            now, before = rec.truths[i].obstacles, rec.truths[max(i - 1, 0)].obstacles
            for k in tracks.tracks:
                if k.status is not TrackStatus.CONFIRMED or k.id not in filters:
                    continue
                o = min(now, key=lambda o: math.hypot(o.x - k.x, o.y - k.y))
                if (math.hypot(o.x - k.x, o.y - k.y) > 0.4
                        or min(o.x, o.y, width - o.x, height - o.y) < args.border):
                    continue
                p = next(q for q in before if q.id == o.id)
                ax, ay = (o.vx - p.vx) / dt, (o.vy - p.vy) / dt
                for s in steps:
                    if i + s >= len(rec.truths):
                        continue
                    f = next(q for q in rec.truths[i + s].obstacles if q.id == o.id)
                    if min(f.x, f.y, width - f.x, height - f.y) < o.radius + 0.05:
                        continue  # mirrored on the way
                    tau = s * dt
                    add("tracker, constant velocity", s, (k.x + k.vx * tau, k.y + k.vy * tau), f)
                    add("tracker, 0.6 of its velocity", s,
                        (k.x + 0.6 * k.vx * tau, k.y + 0.6 * k.vy * tau), f)
                    add("true velocity (bound)", s, (o.x + o.vx * tau, o.y + o.vy * tau), f)
                    add("true velocity and acceleration (bound)", s,
                        (o.x + o.vx * tau + 0.5 * ax * tau * tau,
                         o.y + o.vy * tau + 0.5 * ay * tau * tau), f)
                    for name in FILTERS:
                        add(f"filter on detections, {name}", s, filters[k.id].ahead(name, tau), f)
                    add(f"{IMM_NAME}, with its acceleration", s,
                        filters[k.id].ahead(IMM_NAME, tau), f)
                    add(f"{IMM_NAME}, at its velocity", s,
                        filters[k.id].ahead(IMM_NAME, tau, accelerate=False), f)
    print(f"{args.episodes} episodes of {Path(args.scenario).name} at {args.obstacles} "
          f"obstacles, obstacles >= {args.border} m from the edges")
    near, far = steps[0] * dt, steps[1] * dt
    print(f"| predictor | RMS, {near:.1f} s (m) | RMS, {far:.1f} s (m) | samples |")
    print("|---|---|---|---|")
    for name, by in errors.items():
        rms = [math.sqrt(float(np.mean(np.square(by[s])))) if by[s] else math.nan
               for s in steps]
        print(f"| {name} | {rms[0]:.3f} | {rms[1]:.3f} | {len(by[steps[1]])} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
