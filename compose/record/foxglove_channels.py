"""Foxglove-schema channels built from the decoded protocol messages (recorder, view, replay).

The raw channels stay the bit-exact record; these are a view of them that the Foxglove
app decodes natively: protobuf ``foxglove.SceneUpdate`` / ``FrameTransforms`` /
``PosesInFrame`` (schemas and encoders from foxglove-sdk) and JSON-schema channels for
the plan state, events and per-frame metrics. Log time is simulation time (ns from the
episode's t = 0), so a lockstep episode spans its simulated duration.

Frames: data are drawn in ``ned`` (the protocol's local NED plane, numbers as in the
logs); ``/tf`` places ``ned`` in the display frame ``map`` (ENU, z up), and ``ugv`` and
``uav`` in ``ned``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import shapely
from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from compose.record.foxglove_scan import SCAN_TOPIC, ScanView
from compose.record.recorder import sim_ns
from compose.record.terrain_layer import planned_waypoints, scenario_terrain
from protocol.fleet import is_fleet, ugv_scenarios
from protocol.messages import (
    EventKind,
    PlanState,
    TrackList,
    VehicleState,
    WorldEvent,
    WorldTruth,
)
from protocol.scenario import Scenario
from protocol.terrain import item_geometry
from uav_observer import footprint_of

__all__ = ["TOPICS", "FoxgloveConverter", "Out", "Topic", "sim_ns"]

NED = "ned"
MAP = "map"
TRAIL = 600
"""UGV poses kept on ``/ugv/path`` (60 s at dt = 0.1 s)."""
ELLIPSE_POINTS = 24


@dataclass(frozen=True, slots=True)
class Topic:
    """A channel's description: what a sink registers once."""

    name: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes


@dataclass(frozen=True, slots=True)
class Out:
    """One message for a Foxglove channel; ``log_time`` in ns of simulation time."""

    topic: str
    data: bytes
    log_time: int


def _json_schema(title: str, fields: dict[str, str]) -> bytes:
    props = {name: {"type": kind} for name, kind in fields.items()}
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


def _protobuf(name: str, cls: Any) -> Topic:
    schema = cls.get_schema()
    return Topic(name, "protobuf", schema.name, schema.encoding, bytes(schema.data))


def _json(name: str, title: str, fields: dict[str, str]) -> Topic:
    return Topic(name, "json", title, "jsonschema", _json_schema(title, fields))


TOPICS: dict[str, Topic] = {t.name: t for t in (
    _protobuf("/world/scene", SceneUpdate),
    _protobuf("/world/collisions", SceneUpdate),
    _protobuf("/tf", FrameTransforms),
    _protobuf("/ugv/path", PosesInFrame),
    _protobuf(SCAN_TOPIC, LaserScan),  # onboard.model = "lidar" (compose.record.foxglove_scan)
    _protobuf("/uav/tracks", SceneUpdate),
    _protobuf("/ugv/plan/scene", SceneUpdate),
    _json("/ugv/plan", "cosim.PlanState",
          {"tick": "integer", "t": "number", "case": "integer",
           "most_critical_obstacle": "integer", "intermediate_target": "array",
           "waypoint_index": "integer", "vx": "number", "vy": "number"}),
    _json("/world/events", "cosim.WorldEvent",
          {"tick": "integer", "t": "number", "kind": "string", "obstacle_id": "integer",
           "waypoint_index": "integer", "distance": "number"}),
    _json("/metrics", "cosim.Metrics",
          {"tick": "integer", "t": "number", "min_separation": "number",
           "goal_distance": "number", "ugv_speed": "number", "tracks": "integer",
           "track_latency": "number", "case": "integer"}),
)}
"""Every Foxglove channel the converter writes, by topic."""


def _stamp(t: float) -> Timestamp:
    ns = sim_ns(t)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _rgba(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def _yaw(yaw: float) -> Quaternion:
    # Rotation about the frame's z axis (NED: down, so yaw from north towards east).
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_yaw(yaw))


def _loop(points: Sequence[tuple[float, float]], color: Color, z: float = 0.0,
          thickness: float = 0.04) -> LinePrimitive:
    return LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=_pose(0, 0),
                         thickness=thickness, points=[Point3(x=x, y=y, z=z) for x, y in points],
                         color=color)


def _disc(x: float, y: float, radius: float, color: Color, height: float = 0.3
          ) -> CylinderPrimitive:
    # NED z is down: the body stands on the ground, centred at -height / 2.
    return CylinderPrimitive(pose=_pose(x, y, -height / 2), color=color,
                             size=Vector3(x=2 * radius, y=2 * radius, z=height))


def _ellipse(x: float, y: float, cov: Sequence[float]) -> list[tuple[float, float]]:
    """The 2-sigma ellipse of the (x, y) block of a 4x4 covariance, as points."""
    a, b, d = cov[0], cov[1], cov[5]
    mean, diff = (a + d) / 2, math.hypot((a - d) / 2, b)
    l1, l2 = max(mean + diff, 0.0), max(mean - diff, 0.0)
    angle = 0.5 * math.atan2(2 * b, a - d)
    c, s = math.cos(angle), math.sin(angle)
    pts = []
    for i in range(ELLIPSE_POINTS):
        phi = 2 * math.pi * i / ELLIPSE_POINTS
        u, v = 2 * math.sqrt(l1) * math.cos(phi), 2 * math.sqrt(l2) * math.sin(phi)
        pts.append((x + u * c - v * s, y + u * s + v * c))
    return pts


def _static_parts(s: Scenario) -> tuple[list[LinePrimitive], list[tuple[float, float]]]:
    """Each terrain item's outline (grey) and the route through the planned waypoints."""
    if s.terrain.empty:
        return [], [s.ugv.start, *s.waypoints]
    terrain = scenario_terrain(s)
    outlines = []
    for item in terrain.items:
        core, radius = item_geometry(item)
        shape = core.buffer(radius, quad_segs=8) if radius > 0 else core
        for part in getattr(shape, "geoms", [shape]):
            ring = shapely.get_coordinates(part.exterior)[:-1]
            outlines.append(_loop([(float(x), float(y)) for x, y in ring],
                                  _rgba(0.45, 0.45, 0.45), z=-0.02, thickness=0.06))
    return outlines, [s.ugv.start, *planned_waypoints(s, terrain)]


@dataclass(slots=True)
class FoxgloveConverter:
    """Turns protocol messages into Foxglove messages; keeps what later frames need."""

    scenario: Scenario | None = None
    trail: list[Pose] = field(default_factory=list)
    last_truth: WorldTruth | None = None
    last_tracks: TrackList | None = None
    last_case: int = 0
    static: tuple[list[LinePrimitive], list[tuple[float, float]]] | None = None
    """The terrain outlines and the planned route, computed once per scenario."""
    scan: ScanView | None = None
    """The UGV's lidar scans (``onboard.model = "lidar"``)."""
    routes: list[list[tuple[float, float]]] | None = None
    """A fleet's routes, one per UGV (start, waypoints), computed once."""

    def convert(self, message: Any) -> list[Out]:
        """The Foxglove messages for one decoded protocol message (none for others)."""
        if isinstance(message, WorldTruth):
            return self._truth(message)
        if isinstance(message, TrackList):
            return self._tracks(message)
        if isinstance(message, PlanState):
            return self._plan(message)
        if isinstance(message, WorldEvent):
            return self._event(message)
        return []

    def _truth(self, tr: WorldTruth) -> list[Out]:
        self.last_truth = tr
        ns = sim_ns(tr.t)
        if self.scenario is not None and is_fleet(self.scenario):
            return self._fleet_truth(tr, ns)
        self.trail = [*self.trail[-(TRAIL - 1):], _pose(tr.ugv.x, tr.ugv.y, 0.0, tr.ugv.yaw)]
        path = PosesInFrame(timestamp=_stamp(tr.t), frame_id=NED, poses=self.trail)
        outs = [Out("/world/scene", SceneUpdate(entities=self._scene(tr)).encode(), ns),
                Out("/tf", self._transforms(tr).encode(), ns),
                Out("/ugv/path", path.encode(), ns),
                Out("/metrics", json.dumps(self._metrics(tr)).encode(), ns)]
        if self.scenario is not None and self.scenario.onboard.model == "lidar":
            self.scan = self.scan or ScanView(self.scenario)
            outs.append(Out(SCAN_TOPIC, self.scan.encoded(tr), ns))
        return outs

    def _fleet_truth(self, tr: WorldTruth, ns: int) -> list[Out]:
        """A fleet's truth: the obstacles (its robots, listed after them, and its drones
        have channels of their own: compose.record.foxglove_fleet) and the map."""
        assert self.scenario is not None
        real = tr.obstacles[:self.scenario.obstacles.count]
        obstacles = self._scene(dataclasses.replace(tr, obstacles=real))[0]
        scene = SceneUpdate(entities=[obstacles, self._fleet_map(_stamp(tr.t))])
        return [Out("/world/scene", scene.encode(), ns),
                Out("/tf", self._transforms(tr, bodies=False).encode(), ns)]

    def _fleet_map(self, stamp: Timestamp) -> SceneEntity:
        """The map with every UGV's route (start, waypoints) and goal."""
        assert self.scenario is not None
        if self.routes is None:
            self.routes = [[v.ugv.start, *v.waypoints] for v in ugv_scenarios(self.scenario)]
        if self.static is None:
            self.static = _static_parts(self.scenario)
        w, h = self.scenario.map.width, self.scenario.map.height
        border = _loop([(0, 0), (w, 0), (w, h), (0, h)], _rgba(0.5, 0.5, 0.5))
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0, 0),
                               thickness=0.03, color=_rgba(0.2, 0.4, 0.9, 0.8),
                               points=[Point3(x=x, y=y, z=-0.01) for x, y in route])
                 for route in self.routes]
        goals = [SpherePrimitive(pose=_pose(*route[-1], -0.1), size=Vector3(x=0.3, y=0.3, z=0.3),
                                 color=_rgba(1.0, 0.8, 0.0)) for route in self.routes]
        return SceneEntity(timestamp=stamp, frame_id=NED, id="map",
                           lines=[border, *self.static[0], *lines], spheres=goals)

    def _scene(self, tr: WorldTruth) -> list[SceneEntity]:
        stamp = _stamp(tr.t)
        obstacles = SceneEntity(
            timestamp=stamp, frame_id=NED, id="obstacles",
            cylinders=[_disc(o.x, o.y, o.radius, _rgba(0.1, 0.1, 0.1, 0.85))
                       for o in tr.obstacles],
            texts=[TextPrimitive(pose=_pose(o.x, o.y, -0.5), billboard=True, font_size=12,
                                 scale_invariant=True, color=_rgba(1, 1, 1), text=f"o{o.id}")
                   for o in tr.obstacles])
        s = self.scenario
        radius = s.ugv.radius if s else 0.25
        ugv = SceneEntity(timestamp=stamp, frame_id=NED, id="ugv",
                          cylinders=[_disc(tr.ugv.x, tr.ugv.y, radius, _rgba(0.1, 0.7, 0.2))])
        uav = SceneEntity(timestamp=stamp, frame_id=NED, id="uav", spheres=[SpherePrimitive(
            pose=_pose(tr.uav.x, tr.uav.y, tr.uav.z), size=Vector3(x=0.6, y=0.6, z=0.2),
            color=_rgba(0.6, 0.2, 0.8))])
        entities = [obstacles, ugv, uav]
        if s is not None:
            entities += [self.footprint_entity(tr.uav, stamp), self._map(stamp)]
        return entities

    def footprint_entity(self, uav: VehicleState, stamp: Timestamp) -> SceneEntity:
        """The drone's sensor footprint at pose ``uav`` (also per drone of a fleet)."""
        assert self.scenario is not None
        outline = footprint_of(self.scenario.sensor, uav).outline()
        pts = [(float(x), float(y)) for x, y in outline]
        return SceneEntity(timestamp=stamp, frame_id=NED, id="uav_footprint",
                           lines=[_loop(pts, _rgba(0.6, 0.2, 0.8, 0.8), z=-0.01)])

    def _map(self, stamp: Timestamp) -> SceneEntity:
        assert self.scenario is not None
        s = self.scenario
        w, h = s.map.width, s.map.height
        if self.static is None:
            self.static = _static_parts(s)
        outlines, route = self.static
        path = LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0, 0),
                             thickness=0.03, color=_rgba(0.2, 0.4, 0.9, 0.8),
                             points=[Point3(x=x, y=y, z=-0.01) for x, y in route])
        goals = [SpherePrimitive(pose=_pose(x, y, -0.1), size=Vector3(x=0.3, y=0.3, z=0.3),
                                 color=_rgba(1.0, 0.8, 0.0)) for x, y in s.waypoints]
        border = _loop([(0, 0), (w, 0), (w, h), (0, h)], _rgba(0.5, 0.5, 0.5))
        return SceneEntity(timestamp=stamp, frame_id=NED, id="map",
                           lines=[border, path, *outlines], spheres=goals)

    def _transforms(self, tr: WorldTruth, bodies: bool = True) -> FrameTransforms:
        stamp = _stamp(tr.t)
        # NED -> ENU: a half turn about (1, 1, 0) / sqrt 2 (north -> y, east -> x, down -> -z).
        half = math.sqrt(0.5)
        ned = FrameTransform(timestamp=stamp, parent_frame_id=MAP, child_frame_id=NED,
                             translation=Vector3(x=0, y=0, z=0),
                             rotation=Quaternion(x=half, y=half, z=0, w=0))
        if not bodies:
            return FrameTransforms(transforms=[ned])
        placed = [FrameTransform(timestamp=stamp, parent_frame_id=NED, child_frame_id=name,
                                 translation=Vector3(x=v.x, y=v.y, z=v.z), rotation=_yaw(v.yaw))
                  for name, v in (("ugv", tr.ugv), ("uav", tr.uav))]
        return FrameTransforms(transforms=[ned, *placed])

    def _metrics(self, tr: WorldTruth) -> dict[str, Any]:
        gaps = [math.dist((tr.ugv.x, tr.ugv.y), (o.x, o.y)) - o.radius
                - (self.scenario.ugv.radius if self.scenario else 0.25) for o in tr.obstacles]
        out: dict[str, Any] = {"tick": tr.tick, "t": tr.t,
                               "min_separation": min(gaps, default=math.inf),
                               "ugv_speed": math.hypot(tr.ugv.vx, tr.ugv.vy),
                               "case": self.last_case}
        if self.scenario is not None:
            wps = self.scenario.waypoints
            goal = wps[min(tr.waypoint_index, len(wps) - 1)]
            out["goal_distance"] = math.dist((tr.ugv.x, tr.ugv.y), goal)
        tl = self.last_tracks
        if tl is not None:
            dt = self.scenario.map.dt if self.scenario else 0.1
            out["tracks"] = len(tl.tracks)
            out["track_latency"] = (tl.tick - tl.source_tick) * dt
        if math.isinf(out["min_separation"]):
            del out["min_separation"]
        return out

    def _tracks(self, tl: TrackList) -> list[Out]:
        self.last_tracks = tl
        color = _rgba(1.0, 0.55, 0.0, 0.9)
        entity = SceneEntity(
            timestamp=_stamp(tl.t), frame_id=NED, id="tracks",
            lines=[_loop(_ellipse(t.x, t.y, t.covariance), color, z=-0.02)
                   for t in tl.tracks if len(t.covariance) == 16],
            spheres=[SpherePrimitive(pose=_pose(t.x, t.y, -0.05), color=color,
                                     size=Vector3(x=0.12, y=0.12, z=0.12)) for t in tl.tracks],
            texts=[TextPrimitive(pose=_pose(t.x, t.y, -0.6), billboard=True, font_size=12,
                                 scale_invariant=True, color=color, text=f"T{t.id}")
                   for t in tl.tracks])
        return [Out("/uav/tracks", SceneUpdate(entities=[entity]).encode(), sim_ns(tl.t))]

    def _plan(self, p: PlanState) -> list[Out]:
        self.last_case = p.case
        ns = sim_ns(p.t)
        state = {"tick": p.tick, "t": p.t, "case": p.case,
                 "most_critical_obstacle": p.most_critical_obstacle,
                 "intermediate_target": list(p.intermediate_target),
                 "waypoint_index": p.waypoint_index, "vx": p.vx, "vy": p.vy}
        return [Out("/ugv/plan", json.dumps(state).encode(), ns),
                Out("/ugv/plan/scene", SceneUpdate(entities=[self._plan_entity(p)]).encode(),
                    ns)]

    def _plan_entity(self, p: PlanState) -> SceneEntity:
        red = _rgba(0.9, 0.1, 0.1)
        spheres, lines = [], []
        if len(p.intermediate_target) == 2:
            tx, ty = p.intermediate_target
            spheres.append(SpherePrimitive(pose=_pose(tx, ty, -0.05), color=_rgba(0.5, 0, 0.6),
                                           size=Vector3(x=0.2, y=0.2, z=0.2)))
            if self.last_truth is not None:
                u = self.last_truth.ugv
                lines.append(LinePrimitive(
                    type=LinePrimitiveLineType.LineStrip, pose=_pose(0, 0), thickness=0.03,
                    color=_rgba(0.5, 0, 0.6), points=[Point3(x=u.x, y=u.y, z=-0.05),
                                                      Point3(x=tx, y=ty, z=-0.05)]))
        critical = [t for t in (self.last_tracks.tracks if self.last_tracks else ())
                    if t.id == p.most_critical_obstacle]
        for t in critical:  # the most critical obstacle: a red ring around its track
            r = t.radius + 0.15
            lines.append(_loop([(t.x + r * math.cos(a), t.y + r * math.sin(a))
                                for a in (2 * math.pi * i / 32 for i in range(32))],
                               red, z=-0.03, thickness=0.06))
        return SceneEntity(timestamp=_stamp(p.t), frame_id=NED, id="plan", spheres=spheres,
                           lines=lines)

    def _event(self, e: WorldEvent) -> list[Out]:
        ns = sim_ns(e.t)
        body = {"tick": e.tick, "t": e.t, "kind": str(e.kind), "obstacle_id": e.obstacle_id,
                "waypoint_index": e.waypoint_index, "distance": e.distance}
        out = [Out("/world/events", json.dumps(body).encode(), ns)]
        if e.kind == EventKind.COLLISION and self.last_truth is not None:
            u = self.last_truth.ugv
            mark = SceneEntity(timestamp=_stamp(e.t), frame_id=NED, id=f"collision-{e.tick}",
                               spheres=[SpherePrimitive(pose=_pose(u.x, u.y, -0.3),
                                                        size=Vector3(x=0.8, y=0.8, z=0.8),
                                                        color=_rgba(1, 0, 0, 0.6))])
            out.append(Out("/world/collisions", SceneUpdate(entities=[mark]).encode(), ns))
        return out
