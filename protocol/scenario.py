"""The scenario: one TOML file, typed as frozen dataclasses, the single source of truth.

Defaults follow docs/paper.md (10 x 10 m, V = A = 2, dt = 0.1 s, radii 0.25 m, r_ca = 3 m).
Loading rejects unknown keys with a "did you mean" hint, wrong types and out-of-range
values, naming the dotted key (``obstacles.max_speed``) in a :class:`ScenarioError`.
A missing file raises; there is no silent fallback to defaults.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from protocol.errors import ScenarioError
from protocol.fleet import FleetConfig, check_fleet, lift_fleet
from protocol.links import LinksConfig
from protocol.maps import MappingConfig
from protocol.scenario_checks import check_ranges
from protocol.terrain import GlobalPathConfig, TerrainConfig, resolve_terrain

__all__ = [
    "FleetConfig",
    "GlobalPathConfig",
    "MapConfig",
    "ObstacleConfig",
    "OnboardConfig",
    "PlannerConfig",
    "Scenario",
    "SensorConfig",
    "TerrainConfig",
    "TimingConfig",
    "TrackerConfig",
    "UavConfig",
    "UgvConfig",
    "build_table",
    "from_dict",
    "load_scenario",
    "parse_scenario",
    "to_dict",
    "with_overrides",
]

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class MapConfig:
    """The drivable area: an axis-aligned rectangle [0, width] x [0, height] (m)."""

    width: float = 10.0
    height: float = 10.0
    dt: float = 0.1
    """Frame period (s), the paper's Δt."""
    timeout_per_metre: float = 3.0
    """Episode time limit per metre of global path (s/m): 30 s per 10 m leg."""


@dataclass(frozen=True, slots=True)
class UgvConfig:
    """The ground robot body and its autopilot."""

    start: Point = (0.0, 0.0)
    radius: float = 0.25
    model: Literal["kinematic", "rover"] = "kinematic"
    """``kinematic``: the paper's robot, the setpoint (clipped to ``max_speed``) is the
    velocity over the next frame; ``rover``: a real rover as an autopilot flies it, within
    ``max_acceleration`` and ``max_yaw_rate`` (world_sim/ugv.py)."""
    max_speed: float = 2.0
    max_acceleration: float = 2.0
    """Rover only (m/s²)."""
    max_yaw_rate: float = 1.5707963267948966
    """Rover only: fastest turn of the velocity's heading while moving (rad/s)."""
    setpoint_timeout: float = 1.0
    """Brake to a stop when no setpoint arrived for this long (s), as PX4's COM_OF_LOSS_T."""
    goal_tolerance: float = 0.2
    """A waypoint is reached when the centre is this close (m)."""


@dataclass(frozen=True, slots=True)
class UavConfig:
    """The helper drone body: hovers over a point, follows the UGV, or surveys the map."""

    mode: Literal["hover", "follow", "survey"] = "hover"
    """``survey``: a lawnmower over the whole map (lanes along x, ``survey_spacing`` apart,
    from ``survey_from``) at ``max_speed``, then to the hover point, so the
    observer can map the terrain before and while the UGV drives."""
    hover_point: Point = (5.0, 5.0)
    altitude: float = 12.0
    """Height above ground (m); the NED z is its negative."""
    max_speed: float = 8.0
    survey_spacing: float = 4.0
    """Distance between survey lanes (m); keep it below the footprint's width so lanes
    overlap."""
    survey_from: Literal["ugv", "origin"] = "ugv"
    """Where the survey begins: ``ugv``, over the UGV's start and then the lanes from the
    map corner nearest it, so the ground the waiting robot may step onto is mapped first;
    ``origin``, the lanes from the map's corner at the origin."""


@dataclass(frozen=True, slots=True)
class ObstacleConfig:
    """Dynamic obstacles on chained 2nd-order polynomial trajectories (Sec. II-B)."""

    count: int = 5
    radius: float = 0.25
    max_speed: float = 2.0
    """V of Eq. (3) (m/s)."""
    max_acceleration: float = 2.0
    """A of Eq. (4) (m/s²)."""
    segment_duration: Point = (1.0, 3.0)
    """Each quadratic segment lasts a uniform draw from this range (s)."""
    start_clearance: float = 1.0
    """Minimum gap (m) between an obstacle's body and the robot's body at its start and at
    every waypoint: centres are at least this plus both radii apart."""


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """How the helper drone perceives obstacles (uav_observer)."""

    perception: Literal["ideal", "tracker"] = "ideal"
    """``ideal`` passes the truth (the paper's assumption); ``tracker`` runs the UAV observer."""
    footprint: str = "circle"
    """Which sensor model places the frame: ``circle`` (a disc of ``sensing_radius``),
    ``camera`` (a nadir camera's square, ``field_of_view``), a ``"package.module:Class"``
    or a name in the ``uav_ugv_cosim.sensors`` entry point group. Checked when the sensor
    is built (uav_observer.sensors), not here: sensor models live outside ``protocol``."""
    params: dict[str, Any] = field(default_factory=dict)
    """The sensor model's own settings (its ``Params``); the built-ins take none."""
    sensing_radius: float = 8.0
    """Radius (m) of the circular footprint around the UAV's ground point."""
    field_of_view: float = 1.5707963267948966
    """Camera full field of view (rad) for the ``camera`` footprint."""
    position_noise: float = 0.05
    """Standard deviation of each detection's position (m)."""
    detection_probability: float = 0.95
    clutter_rate: float = 0.5
    """Mean number of false detections per sensor frame (Poisson), uniform in the footprint."""
    radius_noise: float = 0.0
    """Standard deviation of the measured radius (m); 0 reports the true radius."""
    rate: float = 10.0
    """Sensor frames per second."""
    latency: float = 0.0
    """Delay (s) between a sensor frame and the tracks computed from it."""


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """The multi-target Kalman tracker (uav_observer)."""

    model: Literal["cv", "ca"] = "cv"
    process_noise: float = 1.0
    """Process noise as a multiple of the obstacles' acceleration limit A: the CV model's
    white acceleration has σ = this x A, the CA model's acceleration drifts by this x A per
    second (uav_observer/kalman.py). Below 1 the velocity is smoother and lags a change of
    segment longer."""
    gate_probability: float = 0.99
    """Chi-square gate on the Mahalanobis distance."""
    confirm_hits: int = 3
    """M of the M-of-N confirmation rule."""
    confirm_window: int = 5
    """N of the M-of-N confirmation rule."""
    delete_misses: int = 3
    """K: consecutive misses after which a track is deleted."""
    max_position_variance: float = 4.0
    """Delete a track whose position variance (m²) grows past this."""
    publish_tentative: bool = False
    mirror_at_border: bool = False
    """Reflect a track's predicted state (position, velocity, acceleration, covariance) at
    the line r from each border where the world mirrors obstacles (Sec. II-B), so a track
    follows a bounce instead of predicting through the wall. Off by default: what it does
    to id switches and to success on the rover is measured in docs/results/planners/
    (``rover-sampling-tracker-mirror-summary.csv``)."""


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """The UGV's local planner (ugv_planner)."""

    name: str = "paper"
    """Which planner: a built-in short name (``paper``, ``straight``, ...), a
    ``"package.module:Class"`` or a name in the ``uav_ugv_cosim.planners`` entry point group.
    Checked when the planner is built (ugv_planner.registry), not here: plug-ins live outside
    ``protocol``."""
    params: dict[str, Any] = field(default_factory=dict)
    """The plug-in's own settings (``[planner.params]``), validated by the plug-in: the
    paper planner's r_ca and d_sz live here (``planner.params.critical_radius``), as every
    other plug-in's knobs do (docs/planners.md)."""
    speed: float = 2.0
    """Commanded cruise speed (m/s); the paper keeps it constant and high."""
    wait_while_blind: bool = False
    """Hold the UGV still while the track list it reads is ``blind`` (its source has had
    no sensor frame yet: an empty list then means "nothing seen", not "nothing there");
    off: plan on it as on any list."""


@dataclass(frozen=True, slots=True)
class OnboardConfig:
    """The UGV's own range sensor and which platforms' perception the planner reads.

    The paper's second source of detections: an onboard sensor whose sensing region is a
    circle of r_sensing^max, reporting range-bearing pairs [r, φ] (uav_observer/onboard.py).
    """

    platforms: Literal["drone", "onboard", "fused"] = "drone"
    """Whose tracks the planner reads: ``drone`` the helper drone's alone (the onboard
    sensor is not simulated at all), ``onboard`` the UGV's sensor alone, ``fused`` the
    drone's track list fused with the onboard tracks (uav_observer/fusion.py)."""
    perception: Literal["ideal", "tracker"] = "tracker"
    """``ideal``: every obstacle the sensor can see, as a confirmed track with its true
    state (no noise, misses or latency); ``tracker``: detections through the tracker."""
    max_range: float = 4.0
    """r_sensing^max (m): an obstacle's centre must lie within this of the UGV's centre."""
    field_of_view: float = 6.283185307179586
    """Full field of view (rad) centred on the UGV's heading; 2π sees all round."""
    occlusion: bool = True
    """Hide an obstacle whose line of sight from the UGV crosses another obstacle's body
    or the static terrain."""
    range_noise: float = 0.02
    """Standard deviation of the measured range r (m)."""
    bearing_noise: float = 0.005
    """Standard deviation of the measured bearing φ (rad)."""
    detection_probability: float = 0.95
    rate: float = 10.0
    """Sensor frames per second."""
    latency: float = 0.02
    """Delay (s) between a sensor frame and the tracks computed from it."""
    model: Literal["range_bearing", "lidar"] = "range_bearing"
    """``range_bearing``: one [r, φ] per visible obstacle centre; ``lidar``: a planar scan
    of ``beams`` beams out to ``max_range`` against the obstacles' discs and the terrain,
    its returns clustered into detections (uav_observer/lidar.py)."""
    beams: int = 360
    """Lidar beams spread evenly over ``field_of_view``."""
    cluster_gap: float = 0.2
    """Lidar: neighbouring returns closer than this (m) belong to one object."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    """The onboard tracker's own settings (``[onboard.tracker]``, the keys of
    ``[tracker]``, which is the drone's): a sensor this close and precise may want
    another confirmation rule or process noise."""
    fuse_tentative: bool = False
    """``fused``: the onboard tracks not yet confirmed enter the fusion too. Matched with a
    confirmed drone track they give it the onboard sensor's fresh position from the first
    hit; unmatched they stay tentative, which planners ignore."""


MOVED_KEYS = {f"planner.{key}": f"planner.params.{key}" for key in (
    "critical_radius", "safe_zone_distance", "approach", "track_input", "case_2_side",
    "latency_compensation", "static_speed", "hold_targets", "target_tolerance")}
"""Keys that left ``[planner]`` for the paper planner's ``[planner.params]``: refused,
naming the new home, rather than silently ignored."""


@dataclass(frozen=True, slots=True)
class TimingConfig:
    """Multi-process timing and failsafes."""

    mode: Literal["lockstep", "realtime"] = "lockstep"
    speed_factor: float = 1.0
    """Realtime mode: simulated seconds per wall second."""
    lockstep_timeout: float = 2.0
    """Lockstep: world_sim logs (and counts) every this long (s of wall time) it waits for a
    frame's setpoint; it never advances without it (world-sim ``--give-up`` ends the run)."""
    tracks_stale: float = 0.5
    """Realtime: the planner stops the UGV when its newest tracks are older than this (s).
    Lockstep waits for each frame's tracks, however long (a stall changes nothing)."""
    telemetry_stale: float = 0.5
    """Realtime: the planner stops the UGV when its own telemetry is older than this (s)."""


@dataclass(frozen=True, slots=True)
class Scenario:
    """Everything one episode needs; one seed fixes every random draw."""

    seed: int = 0
    waypoints: tuple[Point, ...] = ((10.0, 10.0),)
    """The global path after the UGV's start; the last one is the goal."""
    map: MapConfig = field(default_factory=MapConfig)
    ugv: UgvConfig = field(default_factory=UgvConfig)
    uav: UavConfig = field(default_factory=UavConfig)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    links: LinksConfig = field(default_factory=LinksConfig)
    """Channel models of the four links (protocol/links.py); all perfect by default."""
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    """Static geometry (protocol/terrain.py); none by default."""
    global_path: GlobalPathConfig = field(default_factory=GlobalPathConfig)
    """Waypoints planned around the terrain (ugv_planner/global_path.py); off by default."""
    onboard: OnboardConfig = field(default_factory=OnboardConfig)
    """The UGV's own sensor and the platforms the planner reads (drone only by default)."""
    mapping: MappingConfig = field(default_factory=MappingConfig)
    """The drone's terrain map and density estimate (protocol/maps.py), made in survey mode."""
    fleet: FleetConfig = field(default_factory=FleetConfig)
    """``[[ugvs]]``, ``[[uavs]]`` and ``[fleet]`` (protocol/fleet.py); none by default."""
    name: str = "scenario"

    @property
    def timeout(self) -> float:
        """Episode time limit (s): ``timeout_per_metre`` times the global path length."""
        return self.map.timeout_per_metre * self.path_length

    @property
    def path_length(self) -> float:
        """Length (m) of the polyline start -> waypoints."""
        points = (self.ugv.start, *self.waypoints)
        return sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))


# ---------------------------------------------------------------- loading and checking

def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: scenario file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    data.setdefault("name", path.stem)
    try:
        return from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def parse_scenario(text: str) -> Scenario:
    """Validate a scenario given as TOML text."""
    try:
        return from_dict(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}") from None


def from_dict(data: Mapping[str, Any]) -> Scenario:
    """Build a validated :class:`Scenario` from plain data (TOML or msgpack)."""
    scenario: Scenario = _build(Scenario, lift_fleet(data), "")
    check_ranges(scenario)
    scenario = resolve_terrain(scenario)
    check_fleet(scenario)
    return scenario


def to_dict(scenario: Scenario) -> dict[str, Any]:
    """Plain data (lists, dicts, numbers) that :func:`from_dict` turns back into ``scenario``."""
    data: dict[str, Any] = _plain(scenario)
    if dataclasses.is_dataclass(scenario) and data.get("fleet") == _plain(FleetConfig()):
        del data["fleet"]  # a one-vehicle scenario's data is what it always was
    return data


def with_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """Return a copy with dotted keys replaced, e.g. ``{"obstacles.count": 8}``.

    Under ``planner.params`` (the plug-in's free table) any key, and any sub-table
    (``planner.params.rover.margin``), may be set: the plug-in checks them when it is built.
    """
    data = to_dict(scenario)
    for key, value in overrides.items():
        _refuse_moved(key)
        node = data
        parts = key.split(".")
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None and i >= 2 and parts[:2] == ["planner", "params"]:
                child = node[part] = {}
            if not isinstance(child, dict):
                tables = [k for k, v in node.items() if isinstance(v, dict)]
                hint = _did_you_mean(part, tables) if tables else ""
                raise ScenarioError(f"{'.'.join(parts[: i + 1])}: not a table of the "
                                    f"scenario{hint}")
            node = child
        if parts[-1] not in node and parts[:2] != ["planner", "params"]:
            hint = _did_you_mean(parts[-1], list(node))
            raise ScenarioError(f"{key}: unknown key{hint}")
        node[parts[-1]] = value
    return from_dict(data)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _refuse_moved(key: str, moved: Mapping[str, str] = MOVED_KEYS) -> None:
    if key in moved:
        raise ScenarioError(f"{key}: moved to {moved[key]} (a planner's own settings live "
                            "in [planner.params])")


def _did_you_mean(name: str, options: list[str]) -> str:
    close = difflib.get_close_matches(name, options, n=1)
    return f" (did you mean {close[0]!r}?)" if close else f" (known keys: {', '.join(options)})"


@functools.cache
def _fields_of(cls: type[Any]) -> tuple[dict[str, Any], list[str]]:
    """Type hints and field names of a config dataclass (resolved once: sweeps build many)."""
    return typing.get_type_hints(cls), [f.name for f in dataclasses.fields(cls)]


def _build(cls: type[Any], data: Any, path: str,
           moved: Mapping[str, str] = MOVED_KEYS) -> Any:
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{path or 'scenario'}: expected a table, got {type(data).__name__}")
    hints, names = _fields_of(typing.cast(Any, cls))
    for key in data:
        if key not in names:
            where = f"{path}.{key}" if path else str(key)
            _refuse_moved(where, moved)
            raise ScenarioError(f"{where}: unknown key{_did_you_mean(str(key), names)}")
    kwargs = {}
    for name in names:
        if name in data:
            where = f"{path}.{name}" if path else name
            kwargs[name] = _coerce(hints[name], data[name], where)
    return cls(**kwargs)


def _coerce(hint: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, path)  # type: ignore[arg-type]
    if origin is Literal:
        allowed = typing.get_args(hint)
        if value not in allowed:
            raise ScenarioError(f"{path}: {value!r} is not one of {', '.join(map(repr, allowed))}")
        return value
    if origin is tuple:
        return _coerce_tuple(hint, value, path)
    if origin is dict:
        return _coerce_table(value, path)
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{path}: expected a number, got {value!r}")
        try:
            value = float(value)
        except OverflowError:
            raise ScenarioError(f"{path}: {value!r} is too large for a float") from None
        if not math.isfinite(value):
            raise ScenarioError(f"{path}: expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {value!r}")
        return value
    if isinstance(hint, types.UnionType) or origin is typing.Union:
        return _coerce_union(hint, value, path)
    raise ScenarioError(f"{path}: unsupported field type {hint!r}")  # pragma: no cover


def _coerce_union(hint: Any, value: Any, path: str) -> Any:
    """The first member of ``hint`` (``float | Literal["auto"]``, say) that takes ``value``."""
    for option in typing.get_args(hint):
        try:
            return _coerce(option, value, path)
        except ScenarioError:
            continue
    wanted = [" or ".join(map(repr, typing.get_args(o))) if typing.get_origin(o) is Literal
              else {float: "a number", int: "an integer", str: "a string",
                    bool: "true or false"}.get(o, str(o)) for o in typing.get_args(hint)]
    raise ScenarioError(f"{path}: expected {' or '.join(wanted)}, got {value!r}")


def _coerce_table(value: Any, path: str) -> dict[str, Any]:
    """A free table (``planner.params``): plain TOML values; its owner checks the keys."""
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{path}: expected a table, got {value!r}")
    return {str(k): _plain(v) for k, v in value.items()}


def build_table(cls: type[Any], data: Any, path: str,
                moved: Mapping[str, str] | None = None) -> Any:
    """Build the frozen dataclass ``cls`` from ``data`` with the scenario's checks (unknown
    keys with "did you mean", types), errors naming ``path.key``: for plug-in settings.

    ``moved`` maps retired dotted keys (``planner.params.rover_margin``) to their new
    home, so an old file gets one line saying where the key went."""
    return _build(cls, data, path, MOVED_KEYS if moved is None else moved)


def _coerce_tuple(hint: Any, value: Any, path: str) -> tuple[Any, ...]:
    if not isinstance(value, list | tuple):
        raise ScenarioError(f"{path}: expected an array, got {value!r}")
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_coerce(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
    if len(value) != len(args):
        raise ScenarioError(f"{path}: expected {len(args)} values, got {len(value)}")
    pairs = enumerate(zip(args, value, strict=True))
    return tuple(_coerce(a, v, f"{path}[{i}]") for i, (a, v) in pairs)
