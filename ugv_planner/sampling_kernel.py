"""The sampling planner's hot loops compiled with numba when it is installed, and the
array forms they stand for.

The rover's rollout steps every setpoint through its autopilot one ``step`` at a time, and
the intrusion depths compare every rollout point with every disc: as array code each is a
few dozen small numpy calls per frame, as a loop (ugv_planner/sampling_loops.py) a single
call. The loops give the array forms' numbers to the bit, compiled or run by Python
(tests/unit/ugv_planner/test_sampling_kernel.py), and run only where seeded probes confirm
it on this machine (``compiled``); without numba (the ``fast`` extra) or where a probe
disagrees, every call takes the array form, as fast as it ever was.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from protocol.compiled import compile_loop
from ugv_planner.sampling_loops import (
    ComplexArray,
    FloatArray,
    arrival_loops,
    centres_loops,
    depth_loops,
    disc_loops,
    gap_loops,
    kinematic_loops,
    mean_loops,
    rover_loops,
    weighted_loops,
)

__all__ = ["arrival_time", "compiled", "disc_depth", "disc_depth_arrays", "disc_radii",
           "first_frame_gap", "kinematic_rollout", "mean_of_sets", "predicted_centres",
           "rover_rollout", "rover_rollout_arrays", "weighted_sum"]

_rover_compiled, _NUMBA = compile_loop(rover_loops)
_depth_compiled, _ = compile_loop(depth_loops)
_mean_compiled, _ = compile_loop(mean_loops)
_centres_compiled, _ = compile_loop(centres_loops)
_gap_compiled, _ = compile_loop(gap_loops)
_kinematic_compiled, _ = compile_loop(kinematic_loops)
_arrival_compiled, _ = compile_loop(arrival_loops)
_disc_compiled, _ = compile_loop(disc_loops)
_weighted_compiled, _ = compile_loop(weighted_loops)


def rover_rollout_arrays(p: ComplexArray, v: ComplexArray, target: ComplexArray,
                         steps: int, h: float, a_max: float, turn_c: float, turn_s: float,
                         v_max: float, width: float, height: float
                         ) -> tuple[ComplexArray, ComplexArray]:
    """``rover_rollout`` in array form, all setpoints at once, one step at a time."""
    turn_left = complex(turn_c, turn_s)
    points = np.empty((target.size, steps), dtype=np.complex128)
    # no step moves a centre by more than ``reach``: the first ``clear`` cannot meet a wall
    reach = max(v_max, float(np.abs(v).max())) * h
    room = min(float(p.real.min()), width - float(p.real.max()),
               float(p.imag.min()), height - float(p.imag.max()))
    clear = int(room // reach)
    for k in range(steps):
        dv = target - v
        v1 = v + dv * np.minimum(1.0, a_max * h / np.maximum(np.abs(dv), 1e-12))
        # turn limit: v1 conj(v) = |v1| |v| e^{i turn}; past ω_max h, v1 keeps its speed
        # and takes v's heading turned by ω_max h towards it, only while moving before
        # and after (world_sim/ugv.py's limit_turn)
        c = v1 * np.conj(v)
        limited = c.real < np.abs(c) * turn_c
        if limited.any():
            speed0, speed1 = np.abs(v), np.abs(v1)
            limited &= (speed0 > 1e-9) & (speed1 > 1e-9)
            turn = np.where(c.imag >= 0.0, turn_left, turn_left.conjugate())
            v1 = np.where(limited, v * (speed1 / np.maximum(speed0, 1e-12)) * turn, v1)
        speed = np.abs(v1)
        if speed.max() > v_max:
            v1 = v1 * np.minimum(1.0, v_max / np.maximum(speed, 1e-12))
        p = p + 0.5 * (v + v1) * h
        v = v1
        x, y = p.real, p.imag
        if k >= clear and (x.min() < 0.0 or x.max() > width
                           or y.min() < 0.0 or y.max() > height):
            # the border is a wall, as the world has it: the centre clamped, the outward
            # velocity dropped (so a setpoint into the wall crawls along it, as it does)
            vx = np.where(x < 0.0, np.maximum(v.real, 0.0),
                          np.where(x > width, np.minimum(v.real, 0.0), v.real))
            vy = np.where(y < 0.0, np.maximum(v.imag, 0.0),
                          np.where(y > height, np.minimum(v.imag, 0.0), v.imag))
            p = (np.minimum(np.maximum(x, 0.0), width)
                 + 1j * np.minimum(np.maximum(y, 0.0), height))
            v = vx + 1j * vy
        points[:, k] = p
    return points, v


def rover_rollout(p: ComplexArray, v: ComplexArray, target: ComplexArray, steps: int,
                  h: float, a_max: float, turn_c: float, turn_s: float, v_max: float,
                  width: float, height: float) -> tuple[ComplexArray, ComplexArray]:
    """Robot centres ``(M, steps)`` (complex x + iy) after each step of ``h`` s for each
    setpoint ``target`` held from ``p``, ``v``, and the velocities they end with, as the
    rover's autopilot flies it (world_sim/ugv.py): Δv clipped to a_max h, the heading
    turned by at most ω_max h (``turn_c``, ``turn_s`` = cos, sin ω_max h), the speed
    clipped to v_max, p += (v + v1) h / 2, then the border's wall."""
    if not compiled():
        return rover_rollout_arrays(p, v, target, steps, h, a_max, turn_c, turn_s, v_max,
                                    width, height)
    out: tuple[ComplexArray, ComplexArray] = _rover_compiled(
        np.ascontiguousarray(p), np.ascontiguousarray(v), np.ascontiguousarray(target),
        steps, h, a_max, turn_c, turn_s, v_max, width, height)
    return out


def disc_depth_arrays(points: ComplexArray, centres: ComplexArray,
                      radius: FloatArray) -> FloatArray:
    """``disc_depth`` in array form. Only the (step, disc) pairs some point can reach are
    computed: by the triangle inequality about the points' mean at that step, a centre
    farther than the points' spread plus its radius is missed by all, an exact zero."""
    anchor = points.mean(axis=0)  # (K,)
    spread = np.abs(points - anchor).max(axis=0)
    near = (np.abs(centres - anchor[:, None]) - spread[:, None]) < radius + 1e-9  # (K, N)
    if near.all():
        dense: FloatArray = np.maximum(radius[None] - np.abs(points[:, :, None] - centres[None]),
                                       0.0)
        return dense
    out = np.zeros((*points.shape, centres.shape[1]))
    k, n = np.nonzero(near)
    out[:, k, n] = np.maximum(radius[k, n] - np.abs(points[:, k] - centres[k, n]), 0.0)
    return out


def disc_depth(points: ComplexArray, centres: ComplexArray, radius: FloatArray) -> FloatArray:
    """Intrusion ``max(radius - |point - centre|, 0)`` of each of ``(M, K)`` rollout points
    into each of ``(K, N)`` discs, ``(M, K, N)``."""
    if not compiled():
        return disc_depth_arrays(points, centres, radius)
    out: FloatArray = _depth_compiled(np.ascontiguousarray(points),
                                      np.ascontiguousarray(centres),
                                      np.ascontiguousarray(radius, dtype=np.float64))
    return out


def mean_of_sets(depth: FloatArray, n: int) -> FloatArray:
    """The mean ``(M, K, n)`` of the depths ``(M, K, S n)`` into ``S`` sets of ``n`` discs
    (the scenarios of each track)."""
    if not compiled():
        sets = depth.shape[2] // n
        mean: FloatArray = depth.reshape(*depth.shape[:2], sets, n).sum(axis=2) / float(sets)
        return mean
    out: FloatArray = _mean_compiled(np.ascontiguousarray(depth), n)
    return out


def predicted_centres(p: FloatArray, v: FloatArray, accel: FloatArray, radius: FloatArray,
                      gain: FloatArray, tau: FloatArray, age: float, accel_horizon: float,
                      v_limit: float, width: float, height: float) -> ComplexArray:
    """``SamplingPlanner._centres`` compiled (numba only): the tracks' predicted centres
    ``(k, n)`` at each look-ahead ``tau``, folded into the map."""
    c = np.ascontiguousarray
    out: ComplexArray = _centres_compiled(c(p), c(v), c(accel), c(radius), c(gain), c(tau),
                                          age, accel_horizon, v_limit, width, height)
    return out


def first_frame_gap(robot_x: float, robot_y: float, end: ComplexArray, p: FloatArray,
                    v: FloatArray, gain: FloatArray) -> FloatArray:
    """``SamplingPlanner._first_frame_gap`` compiled (numba only), ``gain`` the tracks'
    velocity scale times the step."""
    c = np.ascontiguousarray
    out: FloatArray = _gap_compiled(robot_x, robot_y, c(end), c(p), c(v), c(gain))
    return out


def kinematic_rollout(p: ComplexArray, target: ComplexArray, steps: int, h: float,
                      width: float, height: float) -> ComplexArray:
    """The kinematic robot's centres ``(M, steps)`` (numba only): p0 + v τ, kept in the map."""
    c = np.ascontiguousarray
    out: ComplexArray = _kinematic_compiled(c(p), c(target), steps, h, width, height)
    return out


def arrival_time(paths: ComplexArray, goal_x: float, goal_y: float, tau: FloatArray,
                 tolerance: float, speed: float) -> FloatArray:
    """``SamplingPlanner._arrival`` compiled (numba only)."""
    out: FloatArray = _arrival_compiled(np.ascontiguousarray(paths), goal_x, goal_y, tau,
                                        tolerance, speed)
    return out


def disc_radii(radius: FloatArray, sigma_p: FloatArray, sigma_v: FloatArray,
               tau: FloatArray, age: float, robot_radius: float, stale: float,
               margin: float, z: float, accel: float, with_velocity: bool) -> FloatArray:
    """Each track's disc ``(k, n)`` at each look-ahead τ (``age`` + τ after its sensor
    frame): both radii + ``stale`` + ``margin`` + z σ + 0.5 accel (age + τ)², σ the position's
    spread, grown by the velocity's (``with_velocity``)."""
    if compiled():
        c = np.ascontiguousarray
        out: FloatArray = _disc_compiled(c(radius), c(sigma_p), c(sigma_v), c(tau), age,
                                         robot_radius, stale, margin, z, 0.5 * accel,
                                         with_velocity)
        return out
    seen = tau[:, None] + age
    touch = radius + robot_radius
    spread = (z * np.sqrt(sigma_p ** 2 + (sigma_v * seen) ** 2) if with_velocity
              else z * sigma_p)
    arrays: FloatArray = touch + stale + margin + spread + 0.5 * accel * seen * seen
    return arrays


def weighted_sum(depth: FloatArray, weight: FloatArray) -> FloatArray:
    """Σ_k weight_k Σ_n depth_mkn per rollout ``(M,)``: ``einsum("mkn,k->m")``, which
    with one track (n = 1) sums as a dot product instead, left to it."""
    if depth.shape[2] > 1 and compiled():
        out: FloatArray = _weighted_compiled(np.ascontiguousarray(depth), weight)
        return out
    summed: FloatArray = np.einsum("mkn,k->m", depth, weight)
    return summed


@functools.cache
def compiled() -> bool:
    """Whether the compiled loops run: numba is installed and, on seeded probes run once
    per process (which also compiles or loads every loop), they give this machine's
    numpy results to the bit; else every call takes the array forms."""
    if not _NUMBA:
        return False
    rng = np.random.default_rng(0)
    m, k, n = 24, 6, 11

    def cplx(*shape: int) -> ComplexArray:
        out: ComplexArray = rng.uniform(-2, 2, shape) + 1j * rng.uniform(-2, 2, shape)
        return out

    p, v, target = cplx(m) + (1 + 1j), cplx(m), cplx(m)
    rollout = (k, 0.1, 2.0, math.cos(0.15), math.sin(0.15), 1.0, 3.0, 3.0)
    points, end = _rover_compiled(p, v, target, *rollout)
    want_points, want_end = rover_rollout_arrays(p, v, target, *rollout)
    centres, radius = cplx(k, n) + (1 + 1j), rng.uniform(0.5, 2.0, (k, n))
    depth = _depth_compiled(points, centres, radius)
    weight = rng.uniform(0.1, 1.0, k)
    pair, tau = rng.uniform(-1, 1, (n, 2)), rng.uniform(0.1, 1.0, k)
    _kinematic_compiled(p, target, k, 0.1, 3.0, 3.0)
    _arrival_compiled(points, 1.0, 1.0, tau, 0.5, 1.0)
    _centres_compiled(pair, pair, pair, radius[0], radius[0], tau, 0.1, 1.0, 1.0, 3.0, 3.0)
    _gap_compiled(0.0, 0.0, end, pair, pair, radius[0])
    _mean_compiled(depth, 1)
    for with_velocity in (True, False):
        _disc_compiled(radius[0], radius[0], radius[0], tau, 0.1, 0.25, 0.0, 0.2, 1.0, 0.15,
                       with_velocity)
    return bool(np.array_equal(points, want_points) and np.array_equal(end, want_end)
                and np.array_equal(depth, disc_depth_arrays(points, centres, radius))
                and np.array_equal(_weighted_compiled(depth, weight),
                                   np.einsum("mkn,k->m", depth, weight)))
