"""Range and cross-field checks of a scenario: each failure names the dotted key(s), the
value and why.

Cross-field checks refuse settings that would be silently ignored or cannot work
together, naming both keys: the sensor model's ``sensor.latency``, noise, ``p_d`` and
clutter under ``sensor.perception = "ideal"`` (which passes the truth and uses none of
them). A planner's own knobs (``[planner.params]``) are checked by the planner when it
is built (ugv_planner.registry), the paper's r_ca against the footprint included.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from protocol.errors import ScenarioError

if TYPE_CHECKING:
    from protocol.scenario import MapConfig, Point, Scenario, SensorConfig, TrackerConfig

__all__ = ["IDEAL_IGNORES", "check_cross_fields", "check_ranges"]

IDEAL_IGNORES = ("latency", "position_noise", "radius_noise", "detection_probability",
                 "clutter_rate")
"""Sensor-model fields ``sensor.perception = "ideal"`` does not use."""


def _require(ok: bool, key: str, value: Any, why: str) -> None:
    if not ok:
        raise ScenarioError(f"{key}: {value!r} {why}")


def _inside(point: Point, m: MapConfig) -> bool:
    return 0.0 <= point[0] <= m.width and 0.0 <= point[1] <= m.height


def check_ranges(s: Scenario) -> None:
    """Raise :class:`ScenarioError` naming the first key whose value is out of range."""
    m, u, o, p = s.map, s.ugv, s.obstacles, s.planner
    _require(0 <= s.seed < 2**63, "seed", s.seed, "must be in [0, 2**63)")
    _require(m.width > 0, "map.width", m.width, "must be > 0")
    _require(m.height > 0, "map.height", m.height, "must be > 0")
    _require(0 < m.dt <= 1.0, "map.dt", m.dt, "must be in (0, 1] s")
    _require(m.timeout_per_metre > 0, "map.timeout_per_metre", m.timeout_per_metre, "must be > 0")
    _require(len(s.waypoints) >= 1, "waypoints", s.waypoints, "must hold at least one point")
    _require(_inside(u.start, m), "ugv.start", u.start, "must lie inside the map")
    for i, w in enumerate(s.waypoints):
        _require(_inside(w, m), f"waypoints[{i}]", w, "must lie inside the map")
    for key, value in (("ugv.radius", u.radius), ("ugv.max_speed", u.max_speed),
                       ("ugv.max_acceleration", u.max_acceleration),
                       ("ugv.max_yaw_rate", u.max_yaw_rate),
                       ("ugv.setpoint_timeout", u.setpoint_timeout),
                       ("ugv.goal_tolerance", u.goal_tolerance),
                       ("obstacles.radius", o.radius), ("obstacles.max_speed", o.max_speed),
                       ("obstacles.max_acceleration", o.max_acceleration),
                       ("uav.altitude", s.uav.altitude), ("uav.max_speed", s.uav.max_speed),
                       ("planner.speed", p.speed),
                       ("sensor.sensing_radius", s.sensor.sensing_radius),
                       ("sensor.rate", s.sensor.rate),
                       ("timing.speed_factor", s.timing.speed_factor),
                       ("timing.lockstep_timeout", s.timing.lockstep_timeout),
                       ("timing.tracks_stale", s.timing.tracks_stale),
                       ("timing.telemetry_stale", s.timing.telemetry_stale)):
        _require(value > 0, key, value, "must be > 0")
    _require(0 <= o.count <= 10_000, "obstacles.count", o.count, "must be in [0, 10000]")
    lo, hi = o.segment_duration
    _require(0 < lo <= hi, "obstacles.segment_duration", o.segment_duration,
             "must be [min, max] with 0 < min <= max")
    _require(o.start_clearance >= 0, "obstacles.start_clearance", o.start_clearance, "must be >= 0")
    _require(s.uav.survey_spacing > 0, "uav.survey_spacing", s.uav.survey_spacing, "must be > 0")
    _check_sensor(s.sensor)
    _check_tracker(s.tracker)
    _check_links(s)
    _check_onboard(s)
    _check_mapping(s)
    check_cross_fields(s)


def _check_mapping(s: Scenario) -> None:
    """``[mapping]`` ranges, and the drone's map asked for without the survey that makes it."""
    m = s.mapping
    _require(m.resolution > 0, "mapping.resolution", m.resolution, "must be > 0")
    _require(0 < m.false_probability < m.hit_probability < 1, "mapping.hit_probability",
             (m.hit_probability, m.false_probability),
             "with mapping.false_probability must satisfy 0 < false < hit < 1")
    _require(m.min_looks >= 1, "mapping.min_looks", m.min_looks, "must be >= 1")
    _require(m.publish_every > 0, "mapping.publish_every", m.publish_every, "must be > 0")
    _require(m.density_window > 0, "mapping.density_window", m.density_window, "must be > 0")
    if s.global_path.map == "drone":
        _require(s.uav.mode == "survey", "global_path.map", "drone",
                 f'needs uav.mode = "survey" (the drone maps only while it surveys), not '
                 f"{s.uav.mode!r}")
        _require(s.global_path.enabled, "global_path.map", "drone",
                 "needs global_path.enabled = true (there is no path to plan otherwise)")


def check_cross_fields(s: Scenario) -> None:
    """Raise :class:`ScenarioError` naming both keys of two settings that do not go together."""
    from protocol.scenario import SensorConfig  # the module that imports this one

    c = s.sensor
    if c.perception == "ideal":
        default = SensorConfig()
        for name in IDEAL_IGNORES:
            value = getattr(c, name)
            _require(value == getattr(default, name), f"sensor.{name}", value,
                     f'is ignored by sensor.perception = "ideal" (it passes the truth); set '
                     f'sensor.perception = "tracker" or leave sensor.{name} at its default '
                     f"{getattr(default, name)!r}")


def _check_sensor(c: SensorConfig) -> None:
    _require(0 < c.field_of_view < math.pi, "sensor.field_of_view", c.field_of_view,
             "must be in (0, pi) rad")
    _require(c.position_noise >= 0, "sensor.position_noise", c.position_noise, "must be >= 0")
    _require(0 <= c.detection_probability <= 1, "sensor.detection_probability",
             c.detection_probability, "must be in [0, 1]")
    _require(c.clutter_rate >= 0, "sensor.clutter_rate", c.clutter_rate, "must be >= 0")
    _require(c.radius_noise >= 0, "sensor.radius_noise", c.radius_noise, "must be >= 0")
    _require(c.latency >= 0, "sensor.latency", c.latency, "must be >= 0")


def _check_onboard(s: Scenario) -> None:
    c = s.onboard
    _require(c.max_range > 0, "onboard.max_range", c.max_range, "must be > 0")
    _require(0 < c.field_of_view <= 2 * math.pi, "onboard.field_of_view", c.field_of_view,
             "must be in (0, 2 pi] rad")
    for name in ("range_noise", "bearing_noise", "latency"):
        value = getattr(c, name)
        _require(value >= 0, f"onboard.{name}", value, "must be >= 0")
    _require(0 <= c.detection_probability <= 1, "onboard.detection_probability",
             c.detection_probability, "must be in [0, 1]")
    _require(c.rate > 0, "onboard.rate", c.rate, "must be > 0")
    _require(c.beams >= 1, "onboard.beams", c.beams, "must be >= 1")
    _require(c.cluster_gap > 0, "onboard.cluster_gap", c.cluster_gap, "must be > 0")
    _check_tracker(c.tracker, "onboard.tracker")


def _check_tracker(c: TrackerConfig, key: str = "tracker") -> None:
    _require(c.process_noise > 0, f"{key}.process_noise", c.process_noise, "must be > 0")
    _require(0 < c.gate_probability < 1, f"{key}.gate_probability", c.gate_probability,
             "must be in (0, 1)")
    _require(c.confirm_window >= 1, f"{key}.confirm_window", c.confirm_window, "must be >= 1")
    _require(1 <= c.confirm_hits <= c.confirm_window, f"{key}.confirm_hits", c.confirm_hits,
             f"must be in [1, {key}.confirm_window = {c.confirm_window}]")
    _require(c.delete_misses >= 1, f"{key}.delete_misses", c.delete_misses, "must be >= 1")
    _require(c.max_position_variance > 0, f"{key}.max_position_variance",
             c.max_position_variance, "must be > 0")


def _check_links(s: Scenario) -> None:
    for name in ("tracks", "command", "telemetry", "uav_pose"):
        c, key = getattr(s.links, name), f"links.{name}"
        for part in ("delay", "jitter", "bandwidth"):
            _require(getattr(c, part) >= 0, f"{key}.{part}", getattr(c, part), "must be >= 0")
        _require(0 <= c.loss < 1, f"{key}.loss", c.loss, "must be in [0, 1)")
        _require(c.burst_length >= 1, f"{key}.burst_length", c.burst_length,
                 "must be >= 1 (1 = independent losses)")
        # Gilbert-Elliott needs P(good -> bad) = loss / (burst_length (1 - loss)) <= 1
        _require(c.burst_length == 1 or c.loss <= c.burst_length / (1 + c.burst_length),
                 f"{key}.loss", c.loss,
                 f"must be <= burst_length / (1 + burst_length) with bursts of {c.burst_length}")
        _require(c.queue >= 1, f"{key}.queue", c.queue, "must be >= 1")
