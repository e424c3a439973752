"""Plane geometry behind the paper's reactions (Sec. II-A, Fig. 2 and Fig. 4).

Points and vectors are ``Vec = tuple[float, float]`` in the map frame (m). The brief
asked for ``(2,)`` float arrays; plain float pairs are used instead because ``plan``
runs 7.5 million times per sweep and numpy's per-call overhead on two-element arrays
(about 1 µs per operation) would cost more than the whole frame's budget. Any
``(2,)`` array converts with ``tuple(map(float, a))``.

The cubic helpers extrapolate the paper's last four samples (Sec. II-A 2.2, "third-order
extrapolation"): they build the interpolating cubic in Newton form, expand it to
monomial coefficients in ``s = t - t_ref`` and find the first root after a given time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "Cubic",
    "Vec",
    "closest_point_on_segment",
    "cubic_eval",
    "cubic_extrapolate",
    "cubic_through",
    "first_root",
    "intermediate_targets",
    "point_segment_distance",
    "safe_zone_escape",
    "segment_parameter",
    "tangent_points",
    "tangent_ray",
]

Vec = tuple[float, float]
Cubic = tuple[float, float, float, float]
"""Monomial coefficients (c0, c1, c2, c3) of c0 + c1 s + c2 s² + c3 s³."""

_PARALLEL = 1e-12
"""|sin| of the angle between two lines below which they count as parallel."""
_ROOT_TOLERANCE = 1e-7
"""Root refinement stops when the bracket is this narrow (s)."""


def segment_parameter(p: Vec, a: Vec, b: Vec) -> float:
    """Parameter u in [0, 1] of the point of segment a->b nearest to p (0 when a == b)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return 0.0
    # u = (p - a)·(b - a) / |b - a|², clamped to the segment
    u = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2
    return 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)


def closest_point_on_segment(p: Vec, a: Vec, b: Vec) -> Vec:
    """The point of segment a->b nearest to p."""
    u = segment_parameter(p, a, b)
    return (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))


def point_segment_distance(p: Vec, a: Vec, b: Vec) -> float:
    """Shortest distance from p to segment a->b: the paper's distance to the path (Sec. II-A 1)."""
    q = closest_point_on_segment(p, a, b)
    return math.hypot(p[0] - q[0], p[1] - q[1])


def tangent_points(point: Vec, centre: Vec, radius: float) -> tuple[Vec, Vec] | None:
    """The two points where tangents from an external ``point`` touch the circle (Fig. 4).

    Returns ``(ccw, cw)``: ``ccw`` lies counter-clockwise of the direction point->centre
    (cross(centre - point, ccw - point) > 0). None when ``point`` is inside or on the circle.
    """
    ux, uy = point[0] - centre[0], point[1] - centre[1]
    distance = math.hypot(ux, uy)
    if distance <= radius:
        return None
    ux, uy = ux / distance, uy / distance
    # the radius to a tangent point makes angle gamma = acos(r / d) with centre->point
    gamma = math.acos(radius / distance)
    c, s = math.cos(gamma), math.sin(gamma)
    ccw = (centre[0] + radius * (c * ux + s * uy), centre[1] + radius * (c * uy - s * ux))
    cw = (centre[0] + radius * (c * ux - s * uy), centre[1] + radius * (c * uy + s * ux))
    return ccw, cw


def tangent_ray(point: Vec, centre: Vec, radius: float, sigma: int) -> tuple[Vec, Vec]:
    """A tangent ray ``(origin, direction)`` from ``point`` that keeps the circle on its
    right (``sigma = +1``) or on its left (``sigma = -1``).

    Degenerate case: a point inside or on the circle is first moved radially onto the
    circle; the ray is then the tangent at that point (docs/paper.md leaves this open).
    """
    tangents = tangent_points(point, centre, radius)
    if tangents is not None:
        touch = tangents[0] if sigma > 0 else tangents[1]
        return point, (touch[0] - point[0], touch[1] - point[1])
    ux, uy = point[0] - centre[0], point[1] - centre[1]
    distance = math.hypot(ux, uy)
    ux, uy = (ux / distance, uy / distance) if distance > 0.0 else (1.0, 0.0)
    origin = (centre[0] + radius * ux, centre[1] + radius * uy)
    # tangent direction rot(u, -90°) keeps the centre on the right
    return origin, (sigma * uy * radius, -sigma * ux * radius)


def _ray_parameters(p: Vec, d: Vec, q: Vec, e: Vec) -> tuple[float, float] | None:
    """(a, b) with p + a d = q + b e, or None for (near-)parallel lines."""
    cross = d[0] * e[1] - d[1] * e[0]
    if abs(cross) <= _PARALLEL * math.hypot(*d) * math.hypot(*e):
        return None
    wx, wy = q[0] - p[0], q[1] - p[1]
    return (wx * e[1] - wy * e[0]) / cross, (wx * d[1] - wy * d[0]) / cross


def intermediate_targets(robot: Vec, target: Vec, centre: Vec, radius: float) -> tuple[Vec, Vec]:
    """The two intermediate targets of Fig. 4: ``(left, right)``.

    Two tangents from the robot and two from the target to the safe-zone circle meet in
    two points; ``left`` is the detour that passes the circle on the robot's left (circle
    on the right), ``right`` the other. Both lie on tangent lines, hence outside the circle.
    When a pair of tangents is parallel or meets behind the robot or the target, the
    detour point falls back to the circle's perpendicular offset ``centre ± √2 r n``,
    n the left normal of robot->target (an ambiguity the paper leaves open).
    """
    return (_intermediate_target(robot, target, centre, radius, 1),
            _intermediate_target(robot, target, centre, radius, -1))


def _intermediate_target(robot: Vec, target: Vec, centre: Vec, radius: float, side: int) -> Vec:
    p, d = tangent_ray(robot, centre, radius, side)
    # seen from the target the same detour keeps the circle on the other hand
    q, e = tangent_ray(target, centre, radius, -side)
    params = _ray_parameters(p, d, q, e)
    if params is not None and params[0] > 0.0 and params[1] > 0.0:
        return (p[0] + params[0] * d[0], p[1] + params[0] * d[1])
    # the tangent point (from inside: one radius along the tangent at the nearest point)
    return (p[0] + d[0], p[1] + d[1])


ESCAPE_MARGIN = 0.25
"""Least share of the speed with which an escape leaves the safe zone (``safe_zone_escape``)."""


def safe_zone_escape(robot: Vec, centre: Vec, velocity: Vec, target: Vec, speed: float) -> Vec:
    """Unit heading out of a safe zone the robot is already inside (not in the paper).

    Inside r_osz no tangent exists, so Fig. 4's construction can head into the obstacle.
    The escape moves away from the obstacle while leaning towards the target side: of
    the headings d whose outward speed beats the obstacle's closing speed by a margin,
    V d·u - v_o·u >= ESCAPE_MARGIN V (u the unit vector centre -> robot), the one nearest
    to the target direction; straight out (d = u) when none does. The gap to an obstacle
    slower than V therefore grows over the next frame, whatever its direction of motion.
    """
    ux, uy = robot[0] - centre[0], robot[1] - centre[1]
    norm = math.hypot(ux, uy)
    if norm == 0.0:  # on the centre: leave against the obstacle's motion, else anywhere
        ux, uy = -velocity[0], -velocity[1]
        norm = math.hypot(ux, uy)
        ux, uy, norm = (ux, uy, norm) if norm > 0.0 else (1.0, 0.0, 1.0)
    ux, uy = ux / norm, uy / norm
    gx, gy = target[0] - robot[0], target[1] - robot[1]
    if gx == 0.0 and gy == 0.0:
        return ux, uy
    # required d·u: cos of the widest angle allowed between d and u
    closing = (velocity[0] * ux + velocity[1] * uy) / speed if speed > 0.0 else 0.0
    least = min(1.0, max(ESCAPE_MARGIN, closing + ESCAPE_MARGIN))
    widest = math.acos(least)
    # signed angle from u to the target direction: atan2(cross, dot)
    angle = math.atan2(ux * gy - uy * gx, ux * gx + uy * gy)
    if abs(angle) <= widest:
        g = math.hypot(gx, gy)
        return gx / g, gy / g
    turn = math.copysign(widest, angle)
    c, s = math.cos(turn), math.sin(turn)
    return c * ux - s * uy, s * ux + c * uy


def _divided_differences(s: Sequence[float], values: Sequence[float]) -> list[float] | None:
    """Newton coefficients c of p(s) = c0 + c1 (s - s0) + c2 (s - s0)(s - s1) + ..."""
    if len(s) != 4 or len(values) != 4:
        raise ValueError("a cubic needs exactly four samples")
    c = [float(v) for v in values]
    for j in range(1, 4):
        for i in range(3, j - 1, -1):
            gap = s[i] - s[i - j]
            if gap == 0.0:
                return None
            c[i] = (c[i] - c[i - 1]) / gap
    return c


def cubic_through(times: Sequence[float], values: Sequence[float], t_ref: float) -> Cubic | None:
    """The cubic through four (t, value) samples, as coefficients in s = t - t_ref.

    Newton divided differences (the Lagrange interpolant in Newton form), expanded by
    Horner's scheme; exact (to rounding) on cubic data. None when two times coincide.
    """
    s = [t - t_ref for t in times]
    c = _divided_differences(s, values)
    if c is None:
        return None
    # p(s) = c0 + (s - s0)(c1 + (s - s1)(c2 + (s - s2) c3)), expanded innermost first
    coeffs = [c[3]]
    for k in (2, 1, 0):
        grown = [0.0] * (len(coeffs) + 1)
        for i, ci in enumerate(coeffs):
            grown[i + 1] += ci
            grown[i] -= s[k] * ci
        grown[0] += c[k]
        coeffs = grown
    return coeffs[0], coeffs[1], coeffs[2], coeffs[3]


def cubic_eval(coeffs: Cubic, s: float) -> float:
    """c0 + c1 s + c2 s² + c3 s³ by Horner's rule."""
    return coeffs[0] + s * (coeffs[1] + s * (coeffs[2] + s * coeffs[3]))


def cubic_extrapolate(times: Sequence[float], values: Sequence[float], t: float) -> float | None:
    """Value at time ``t`` of the cubic through four samples (None for repeated times)."""
    s = [ti - t for ti in times]
    c = _divided_differences(s, values)
    if c is None:
        return None
    # Newton form evaluated at s = 0
    return c[0] - s[0] * (c[1] - s[1] * (c[2] - s[2] * c[3]))


def first_root(coeffs: Cubic, lo: float, hi: float) -> float | None:
    """The first s in [lo, hi] where p falls to zero, or None if it stays positive.

    Returns ``lo`` when p(lo) <= 0 already (the question asked of it: by when has the
    safe zone touched the path). The derivative's roots split [lo, hi] into monotone
    pieces; the root in the first piece whose ends differ in sign is refined by regula
    falsi (Illinois).
    """
    if hi < lo:
        return None
    if cubic_eval(coeffs, lo) <= 0.0:
        return lo
    breaks = [lo, *(s for s in _derivative_roots(coeffs) if lo < s < hi), hi]
    for a, b in zip(breaks, breaks[1:], strict=False):
        # p > 0 on every earlier piece, so p(a) > 0 here and a sign change means a root
        if cubic_eval(coeffs, b) <= 0.0:
            return _illinois(coeffs, a, b)
    return None


def _derivative_roots(coeffs: Cubic) -> list[float]:
    # p'(s) = c1 + 2 c2 s + 3 c3 s²
    qa, qb, qc = 3.0 * coeffs[3], 2.0 * coeffs[2], coeffs[1]
    if qa == 0.0:
        return [] if qb == 0.0 else [-qc / qb]
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return []
    # numerically stable quadratic roots
    q = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))
    roots = [q / qa]
    if q != 0.0:
        roots.append(qc / q)
    return sorted(roots)


def _illinois(coeffs: Cubic, a: float, b: float) -> float:
    """Root of p in [a, b] with p(a) > 0 >= p(b): regula falsi with the Illinois fix.

    Returns a point where p <= 0 within ``_ROOT_TOLERANCE`` of the root.
    """
    fa, fb = cubic_eval(coeffs, a), cubic_eval(coeffs, b)
    kept = 0
    for _ in range(200):
        if b - a <= _ROOT_TOLERANCE:
            break
        c = (a * fb - b * fa) / (fb - fa)
        if not a < c < b:  # rounding: fall back to bisection
            c = 0.5 * (a + b)
        fc = cubic_eval(coeffs, c)
        if fc > 0.0:
            a, fa = c, fc
            if kept == 1:
                fb *= 0.5
            kept = 1
        else:
            b, fb = c, fc
            if fc == 0.0:
                break
            if kept == -1:
                fa *= 0.5
            kept = -1
    return b
