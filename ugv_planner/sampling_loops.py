"""The sampling planner's hot loops, as plain Python loops over float64 arrays in the
subset numba compiles (ugv_planner/sampling_kernel.py compiles them and chooses between
them and the array forms).

Each loop spells out the order in which numpy computes the array form it stands for: a
complex product is (fma(a_re, b_re, -a_im b_im), fma(a_re, b_im, a_im b_re)), a complex
absolute is the larger part times sqrt(fma(r, r, 1)) (numpy's SIMD loops, not libm's
hypot), an ``einsum`` sums in two lanes; everything else is + - * / and sqrt, rounded alike
compiled or not. No sine, cosine or exponential runs inside: they come in precomputed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import compile_loop, fma

__all__ = ["arrival_loops", "centres_loops", "depth_loops", "disc_loops", "gap_loops",
           "kinematic_loops", "magnitude", "mean_loops", "rover_loops", "weighted_loops"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def magnitude(re: float, im: float) -> float:
    """|re + i im| as numpy's complex ``absolute`` computes it (its SIMD loop): the larger
    part times sqrt(1 + ratio²), the square added fused; not libm's hypot."""
    a, b = abs(re), abs(im)
    larger, smaller = max(a, b), min(a, b)
    if larger == 0.0:
        return 0.0
    ratio = smaller / larger
    return math.sqrt(fma(ratio, ratio, 1.0)) * larger


# called from the compiled loops, so compiled before their first call
magnitude = compile_loop(magnitude)[0]


def rover_loops(p: ComplexArray, v: ComplexArray, target: ComplexArray, steps: int,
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
            f = min(1.0, ah / max(magnitude(dvx, dvy), 1e-12))
            wx, wy = vx + dvx * f, vy + dvy * f
            # c = w conj(v); turned past ω_max h: |w| on v's heading turned by ω_max h
            cr, ci = fma(wx, vx, -(wy * -vy)), fma(wx, -vy, wy * vx)
            if cr < magnitude(cr, ci) * turn_c:
                s0, s1 = magnitude(vx, vy), magnitude(wx, wy)
                if s0 > 1e-9 and s1 > 1e-9:
                    s = turn_s if ci >= 0.0 else -turn_s
                    g = s1 / max(s0, 1e-12)
                    gx, gy = vx * g, vy * g
                    wx, wy = fma(gx, turn_c, -(gy * s)), fma(gx, s, gy * turn_c)
            speed = magnitude(wx, wy)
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


def depth_loops(points: ComplexArray, centres: ComplexArray,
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
                    out[i, k, j] = max(r - magnitude(dx, dy), 0.0)
    return out


def mean_loops(depth: FloatArray, n: int) -> FloatArray:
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


_fold = compile_loop(_fold)[0]


def centres_loops(p: FloatArray, v: FloatArray, accel: FloatArray, radius: FloatArray,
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


def gap_loops(robot_x: float, robot_y: float, end: ComplexArray, p: FloatArray,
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


def kinematic_loops(p: ComplexArray, target: ComplexArray, steps: int, h: float,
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


def arrival_loops(paths: ComplexArray, goal_x: float, goal_y: float, tau: FloatArray,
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


def disc_loops(radius: FloatArray, sigma_p: FloatArray, sigma_v: FloatArray,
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


def weighted_loops(depth: FloatArray, weight: FloatArray) -> FloatArray:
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
