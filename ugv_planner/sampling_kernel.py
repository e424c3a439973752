"""The sampling planner's two hot loops, compiled with numba when it is installed.

The rover's rollout steps every setpoint through its autopilot one ``step`` at a time, and
the intrusion depths compare every rollout point with every disc: as array code each is a
few dozen small numpy calls per frame, as one loop each is a single call. The loops use
only + - * / and ``hypot`` on float64 (the turn's sine and cosine come in precomputed),
each written in the order numpy's complex arithmetic computes it, so the compiled loops,
their plain-Python form and the array forms below give the same numbers to the bit
(tests/unit/ugv_planner/test_sampling_kernel.py). Without numba (the ``fast`` extra) the
planner runs the array forms, as fast as they ever were.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

__all__ = ["arrival_time", "compiled", "disc_depth", "disc_depth_arrays", "disc_radii",
           "first_frame_gap", "kinematic_rollout", "mean_of_sets", "predicted_centres",
           "rover_rollout", "rover_rollout_arrays", "weighted_sum"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
F = TypeVar("F", bound=Callable[..., Any])


def _compile(func: F) -> tuple[F, bool]:
    """``func`` compiled (cached on disk when its folder is writable), or ``func`` itself
    when numba is not installed."""
    try:
        import numba
    except ImportError:
        return func, False
    try:
        return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(func)), True
    except RuntimeError:  # no writable cache folder: compile in every process instead
        return cast(F, numba.njit(cache=False, fastmath=False, nogil=True)(func)), True


def _fma_exact(a: float, b: float, c: float) -> float:
    """a b + c rounded once, as an FMA unit computes it (exact rationals, for Python)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _fma_factory() -> Callable[[float, float, float], float]:
    """The hardware's fused multiply-add, compiled (also callable from Python)."""
    try:
        import numba
        from numba.extending import intrinsic
    except ImportError:
        return _fma_exact

    @intrinsic
    def fused(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
        sig = numba.types.float64(numba.types.float64, numba.types.float64,
                                  numba.types.float64)
        return sig, lambda context, builder, signature, args: builder.fma(*args)

    def fma(a: float, b: float, c: float) -> float:
        out: float = fused(a, b, c)  # type: ignore[call-arg]
        return out

    return _compile(fma)[0]


_fma = _fma_factory()


def _magnitude(re: float, im: float) -> float:
    """|re + i im| as numpy's complex ``absolute`` computes it (its SIMD loop): the larger
    part times sqrt(1 + ratio²), the square added fused; not libm's hypot."""
    a, b = abs(re), abs(im)
    larger, smaller = max(a, b), min(a, b)
    if larger == 0.0:
        return 0.0
    ratio = smaller / larger
    return math.sqrt(_fma(ratio, ratio, 1.0)) * larger


def _rover_loops(p: ComplexArray, v: ComplexArray, target: ComplexArray, steps: int,
                 h: float, a_max: float, turn_c: float, turn_s: float, v_max: float,
                 width: float, height: float) -> tuple[ComplexArray, ComplexArray]:
    """``rover_rollout`` as one loop per setpoint; see there. A complex product is
    numpy's: (fma(a_re, b_re, -a_im b_im), fma(a_re, b_im, a_im b_re))."""
    m = target.size
    points = np.empty((m, steps), dtype=np.complex128)
    end = np.empty(m, dtype=np.complex128)
    ah = a_max * h
    for i in range(m):
        px, py, vx, vy = p[i].real, p[i].imag, v[i].real, v[i].imag
        tx, ty = target[i].real, target[i].imag
        for k in range(steps):
            dvx, dvy = tx - vx, ty - vy
            f = min(1.0, ah / max(_magnitude(dvx, dvy), 1e-12))
            wx, wy = vx + dvx * f, vy + dvy * f
            # c = w conj(v); turned past ω_max h: |w| on v's heading turned by ω_max h
            cr, ci = _fma(wx, vx, -(wy * -vy)), _fma(wx, -vy, wy * vx)
            if cr < _magnitude(cr, ci) * turn_c:
                s0, s1 = _magnitude(vx, vy), _magnitude(wx, wy)
                if s0 > 1e-9 and s1 > 1e-9:
                    s = turn_s if ci >= 0.0 else -turn_s
                    g = s1 / max(s0, 1e-12)
                    gx, gy = vx * g, vy * g
                    wx, wy = _fma(gx, turn_c, -(gy * s)), _fma(gx, s, gy * turn_c)
            speed = _magnitude(wx, wy)
            if speed > v_max:
                f = min(1.0, v_max / max(speed, 1e-12))
                wx, wy = wx * f, wy * f
            # p += (v + w) h / 2, as numpy's complex product by 0.5, then by h
            px, py = px + (vx + wx) * 0.5 * h, py + (vy + wy) * 0.5 * h
            vx, vy = wx, wy
            # the border is a wall: the centre clamped, the outward velocity dropped
            if px < 0.0:
                vx = max(vx, 0.0)
            elif px > width:
                vx = min(vx, 0.0)
            if py < 0.0:
                vy = max(vy, 0.0)
            elif py > height:
                vy = min(vy, 0.0)
            px, py = min(max(px, 0.0), width), min(max(py, 0.0), height)
            points[i, k] = complex(px, py)
        end[i] = complex(vx, vy)
    return points, end


def _depth_loops(points: ComplexArray, centres: ComplexArray,
                 radius: FloatArray) -> FloatArray:
    """``disc_depth`` as loops; a disc beyond the bounding box of a step's points is
    skipped, its depths an exact zero."""
    m, k_steps = points.shape
    n = centres.shape[1]
    out = np.zeros((m, k_steps, n))
    for k in range(k_steps):
        x0 = x1 = points[0, k].real
        y0 = y1 = points[0, k].imag
        for i in range(1, m):
            x, y = points[i, k].real, points[i, k].imag
            x0, x1, y0, y1 = min(x0, x), max(x1, x), min(y0, y), max(y1, y)
        for j in range(n):
            cx, cy, r = centres[k, j].real, centres[k, j].imag, radius[k, j]
            if cx + r < x0 or cx - r > x1 or cy + r < y0 or cy - r > y1:
                continue
            for i in range(m):
                dx, dy = points[i, k].real - cx, points[i, k].imag - cy
                if abs(dx) < r and abs(dy) < r:  # else |d| >= r: depth 0
                    out[i, k, j] = max(r - _magnitude(dx, dy), 0.0)
    return out


def _mean_loops(depth: FloatArray, n: int) -> FloatArray:
    """``mean_of_sets`` as loops, summed in numpy's order (the first set, then each next)."""
    m, k_steps, every = depth.shape
    sets = every // n
    out = np.empty((m, k_steps, n))
    for i in range(m):
        for k in range(k_steps):
            for j in range(n):
                total = depth[i, k, j]
                for s in range(1, sets):
                    total = total + depth[i, k, s * n + j]
                out[i, k, j] = total / sets
    return out


def _fold(x: float, lo: float, hi: float) -> float:
    """protocol/border.py's ``fold`` of one coordinate (Python's float ``%`` is numpy's
    ``mod``: fmod, moved onto the divisor's sign)."""
    span = max(hi - lo, 1e-9)
    s = (x - lo) % (2.0 * span)
    return lo + (2.0 * span - s if s > span else s)


def _centres_loops(p: FloatArray, v: FloatArray, accel: FloatArray, radius: FloatArray,
                   gain: FloatArray, tau: FloatArray, age: float, accel_horizon: float,
                   v_limit: float, width: float, height: float) -> ComplexArray:
    """``SamplingPlanner._centres`` as one loop per track; see there."""
    k_steps, n = tau.size, radius.size
    seen = np.empty(k_steps + 2)
    seen[0], seen[1] = 0.0, age
    for j in range(k_steps):
        seen[j + 2] = age + tau[j]
    out = np.empty((k_steps, n), dtype=np.complex128)
    for i in range(n):
        sx, sy = p[i, 0] - v[i, 0] * age, p[i, 1] - v[i, 1] * age  # the sensor-frame centre
        slower = 1.0 - gain[i]
        lo, hi_x, hi_y = radius[i], width - radius[i], height - radius[i]
        mx = my = m0x = m0y = ux = uy = 0.0
        for j in range(k_steps + 2):
            pushed = min(seen[j], accel_horizon)
            wx, wy = v[i, 0] + accel[i, 0] * pushed, v[i, 1] + accel[i, 1] * pushed
            f = min(1.0, v_limit / max(math.sqrt(wx * wx + wy * wy), 1e-12))
            wx, wy = wx * f, wy * f
            if j > 0:  # trapezoidal step, summed from the sensor frame on
                h = seen[j] - seen[j - 1]
                mx, my = mx + 0.5 * (wx + ux) * h, my + 0.5 * (wy + uy) * h
                if j == 1:
                    m0x, m0y = mx, my
                else:
                    x = sx + mx - slower * (mx - m0x)
                    y = sy + my - slower * (my - m0y)
                    out[j - 2, i] = complex(_fold(x, lo, hi_x), _fold(y, lo, hi_y))
            ux, uy = wx, wy
    return out


def _gap_loops(robot_x: float, robot_y: float, end: ComplexArray, p: FloatArray,
               v: FloatArray, gain: FloatArray) -> FloatArray:
    """``SamplingPlanner._first_frame_gap`` as loops; see there."""
    m, n = end.size, gain.size
    out = np.empty((m, n))
    for j in range(n):
        dx, dy = p[j, 0] - robot_x, p[j, 1] - robot_y
        ox, oy = v[j, 0] * gain[j], v[j, 1] * gain[j]
        for i in range(m):
            ex, ey = ox - (end[i].real - robot_x), oy - (end[i].imag - robot_y)
            s = min(max(-(dx * ex + dy * ey) / ((ex * ex + ey * ey) + 1e-12), 0.0), 1.0)
            gx, gy = dx + s * ex, dy + s * ey
            out[i, j] = math.sqrt(gx * gx + gy * gy)
    return out


def _kinematic_loops(p: ComplexArray, target: ComplexArray, steps: int, h: float,
                     width: float, height: float) -> ComplexArray:
    """``SamplingPlanner._rollout`` of the kinematic robot as loops: p0 + v τ, clipped."""
    m = target.size
    out = np.empty((m, steps), dtype=np.complex128)
    for i in range(m):
        px, py, tx, ty = p[i].real, p[i].imag, target[i].real, target[i].imag
        for k in range(steps):
            tau = h * (k + 1)
            out[i, k] = complex(min(max(px + tx * tau, 0.0), width),
                                min(max(py + ty * tau, 0.0), height))
    return out


def _arrival_loops(paths: ComplexArray, goal_x: float, goal_y: float, tau: FloatArray,
                   tolerance: float, speed: float) -> FloatArray:
    """``SamplingPlanner._arrival`` as loops; see there."""
    m, k_steps = paths.shape
    out = np.empty(m)
    for i in range(m):
        first = math.inf
        remaining = 0.0
        for k in range(k_steps):
            dx, dy = paths[i, k].real - goal_x, paths[i, k].imag - goal_y
            remaining = math.sqrt(dx * dx + dy * dy)
            if remaining <= tolerance and first == math.inf:
                first = tau[k]
        out[i] = min(first, tau[k_steps - 1] + remaining / speed)
    return out


def _disc_loops(radius: FloatArray, sigma_p: FloatArray, sigma_v: FloatArray,
                tau: FloatArray, age: float, robot_radius: float, stale: float,
                margin: float, z: float, half_accel: float,
                with_velocity: bool) -> FloatArray:
    """``disc_radii`` as loops, summed in the array form's order; see there."""
    k_steps, n = tau.size, radius.size
    out = np.empty((k_steps, n))
    for k in range(k_steps):
        s = tau[k] + age
        grow = half_accel * s * s
        for j in range(n):
            if with_velocity:
                w = sigma_v[j] * s
                spread = z * math.sqrt(sigma_p[j] * sigma_p[j] + w * w)
            else:
                spread = z * sigma_p[j]
            out[k, j] = radius[j] + robot_radius + stale + margin + spread + grow
    return out


def _weighted_loops(depth: FloatArray, weight: FloatArray) -> FloatArray:
    """``weighted_sum`` in numpy's ``einsum("mkn,k->m")`` order: each step's depths summed
    in two lanes (eight at a time as (0+2)+(4+6), (1+3)+(5+7), then two at a time), the
    lanes added, times the step's weight, added up step by step."""
    m, k_steps, n = depth.shape
    out = np.empty(m)
    for i in range(m):
        total = 0.0
        for k in range(k_steps):
            lane0 = lane1 = 0.0
            j = 0
            while n - j >= 8:
                lane0 = ((depth[i, k, j] + depth[i, k, j + 2])
                         + (depth[i, k, j + 4] + depth[i, k, j + 6])) + lane0
                lane1 = ((depth[i, k, j + 1] + depth[i, k, j + 3])
                         + (depth[i, k, j + 5] + depth[i, k, j + 7])) + lane1
                j += 8
            while n - j > 0:
                lane0 = depth[i, k, j] + lane0
                lane1 = (depth[i, k, j + 1] if j + 1 < n else 0.0) + lane1
                j += 2
            total = total + weight[k] * (lane0 + lane1)
        out[i] = total
    return out


_rover_compiled, _NUMBA = _compile(_rover_loops)
_depth_compiled, _ = _compile(_depth_loops)
_mean_compiled, _ = _compile(_mean_loops)
# called from the compiled loops, so compiled before their first call
_fold = _compile(_fold)[0]
_magnitude = _compile(_magnitude)[0]
_centres_compiled, _ = _compile(_centres_loops)
_gap_compiled, _ = _compile(_gap_loops)
_kinematic_compiled, _ = _compile(_kinematic_loops)
_arrival_compiled, _ = _compile(_arrival_loops)
_disc_compiled, _ = _compile(_disc_loops)
_weighted_compiled, _ = _compile(_weighted_loops)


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
