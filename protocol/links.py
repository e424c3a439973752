"""A seeded channel model per link: delay, jitter, bursty loss, reordering, bandwidth.

The four links of the co-simulation (``[links.tracks]`` observer -> planner,
``[links.command]`` planner -> autopilot, ``[links.telemetry]`` autopilot -> planner,
``[links.uav_pose]`` drone -> observer) each pass their messages through one
:class:`Channel`. It is pure (no clock, no I/O): time is simulation time, given by the
caller, so the in-process runner and the process shells apply the same model to the same
sequence of messages and get the same deliveries.

Per message, the channel's stages (:mod:`protocol.link_stages`) in this order:

1. **Drop-tail queue** (``bandwidth`` > 0): the message waits for the transmitter, which
   sends ``bandwidth`` bytes per second; one that finds ``queue`` messages still waiting
   or in transmission is dropped (counted as ``overflow``).
2. **Loss on the air** (``loss`` > 0): independent, or in bursts of ``burst_length``
   messages on average (Gilbert-Elliott).
3. **Delay** (``delay``) and **jitter** (``jitter``, exponential, one-sided).
4. The user's own faults (``[links.<name>.faults.<fault>]``), in the order written.

Without ``reorder`` (or a stage that reorders) a message never overtakes an earlier one
(arrival is at least the previous arrival: FIFO); with it each keeps its own draw. A link
with no stage is perfect: every consumer below runs the same code for it, and the
identity channel hands each message over in the frame it was sent.

Every message offered to a link with a stage consumes two uniform draws whatever happens
to it, so the loss pattern of a seed does not depend on the sizes or on the other
settings; a link without a stage draws nothing (only stages read the stream). The
stream of link ``i`` is ``default_rng([seed, LINK_STREAM, i])``: it never touches the
obstacle (stream 0), sensor (1) or layout (3) streams, so zero settings leave every
episode as it was.

Where each link is consumed, frame by frame (lockstep and in-process, simulation time):
:class:`PlannerLinks` (tracks, telemetry: the planner), :class:`CommandLink` (the
autopilot), :class:`PoseLink` (the observer). In realtime mode a :class:`HeldMessages`
on the sending side says which messages are due at wall time ``now``
(:mod:`protocol.shell.link_shim` puts them then).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from protocol.codec import encode
from protocol.link_stages import LINK_STREAM, Offer, Stage, builtin_stages, fault_stages

if TYPE_CHECKING:
    from protocol.messages import ObstacleTruth, TrackList, VehicleState, VelocityCommand
    from protocol.scenario import Scenario

__all__ = [
    "LINK_NAMES",
    "LINK_STREAM",
    "Channel",
    "CommandLink",
    "Feed",
    "HeldMessages",
    "LinkConfig",
    "LinksConfig",
    "Offer",
    "PlannerLinks",
    "PoseLink",
    "Stage",
    "check_links",
    "georeferenced",
    "held_messages",
    "late_after",
    "link_feed",
    "link_rng",
    "link_stages",
    "message_size",
    "planner_side",
    "setpoint_size",
    "state_size",
]

T = TypeVar("T")
LINK_NAMES = ("tracks", "command", "telemetry", "uav_pose")
TIME_EPSILON = 1e-9
"""A message due at a frame's time (to rounding) is delivered in that frame."""


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """One link's channel (``[links.<name>]``); all zero (no stage) is a perfect link."""

    delay: float = 0.0
    """Fixed one-way delay (s)."""
    jitter: float = 0.0
    """Mean of the exponential extra delay (s); 0 = none."""
    loss: float = 0.0
    """Long-run share of messages lost, in [0, 1)."""
    burst_length: float = 1.0
    """Mean number of consecutive messages per loss burst; 1 = independent losses,
    above 1 = Gilbert-Elliott."""
    reorder: bool = False
    """Let a message with a shorter draw overtake an earlier one."""
    bandwidth: float = 0.0
    """Bytes per second through the link; 0 = unlimited."""
    queue: int = 8
    """Drop-tail capacity (messages waiting or in transmission) when ``bandwidth`` > 0."""
    faults: dict[str, Any] = field(default_factory=dict)
    """The user's own stages, ``[links.<name>.faults.<fault>]`` with each one's params
    (docs/extending/link-faults.md); checked when the channel is built."""

    @property
    def perfect(self) -> bool:
        """No stage: the link delivers every message at once, in order (the identity).
        Derived from the stages; the consumers never branch on it, only what is reported
        (the ``links_*`` columns) does."""
        return not builtin_stages(self, None) and not self.faults


@dataclass(frozen=True, slots=True)
class LinksConfig:
    """The four links of an episode (``[links]``)."""

    tracks: LinkConfig = field(default_factory=LinkConfig)
    """uav_observer -> ugv_planner (``uav/tracks``)."""
    command: LinkConfig = field(default_factory=LinkConfig)
    """ugv_planner -> the UGV's autopilot (setpoints on ``ugv/mavlink/command``)."""
    telemetry: LinkConfig = field(default_factory=LinkConfig)
    """The UGV's autopilot -> ugv_planner (``ugv/mavlink/telemetry``)."""
    uav_pose: LinkConfig = field(default_factory=LinkConfig)
    """The drone -> uav_observer (``uav/mavlink``)."""

    @property
    def perfect(self) -> bool:
        return all(getattr(self, name).perfect for name in LINK_NAMES)


def link_rng(seed: int, name: str) -> np.random.Generator:
    """The random stream of link ``name`` for the scenario seed ``seed``."""
    return np.random.default_rng([seed, LINK_STREAM, LINK_NAMES.index(name)])


def link_stages(scenario: Scenario, name: str, rng: np.random.Generator) -> list[Stage]:
    """The stages of link ``name``: the built-in ones (from ``rng``, the link's stream),
    then the user's faults on their own streams."""
    config: LinkConfig = getattr(scenario.links, name)
    return [*builtin_stages(config, rng),
            *fault_stages(config, f"links.{name}", scenario.seed, LINK_NAMES.index(name))]


def check_links(scenario: Scenario) -> None:
    """Build every link's stages once, so a bad fault fails before anything starts."""
    for name in LINK_NAMES:
        link_stages(scenario, name, link_rng(scenario.seed, name))


def late_after(scenario: Scenario, name: str) -> float:
    """Age (s) above which a message of link ``name`` counts ``late`` on arrival: the
    receiver's own threshold (``timing.tracks_stale``, ``ugv.setpoint_timeout``,
    ``timing.telemetry_stale`` for the UGV's telemetry and the drone's pose)."""
    if name == "tracks":
        return scenario.timing.tracks_stale
    if name == "command":
        return scenario.ugv.setpoint_timeout
    return scenario.timing.telemetry_stale


@dataclass(slots=True)
class _InFlight(Generic[T]):
    arrival: float
    order: int
    item: T


class Channel(Generic[T]):
    """One link's channel: :meth:`send` messages, collect them with :meth:`due`.

    ``stages`` default to the ones ``config``'s fields ask for (:func:`link_stages` adds
    the user's faults)."""

    def __init__(self, config: LinkConfig, rng: np.random.Generator,
                 stages: list[Stage] | None = None) -> None:
        self.config, self._rng = config, rng
        self.stages = builtin_stages(config, rng) if stages is None else stages
        self.keeps_order = not (config.reorder or any(s.reorders for s in self.stages))
        self.needs_size = any(s.needs_size for s in self.stages)
        self._last_arrival = -math.inf
        self._in_flight: list[_InFlight[T]] = []
        self._order = 0
        self.counts = {"sent": 0, "lost": 0, "overflow": 0}

    @property
    def perfect(self) -> bool:
        """No stage: the identity."""
        return not self.stages

    def send(self, item: T, t: float, size: int = 0) -> bool:
        """Offer ``item`` at time ``t`` (s), ``size`` bytes; False when it is dropped.

        A link without stages takes no draw: its stream is its own and only stages read
        it (a lockstep frame passes three or four such links in each process)."""
        self.counts["sent"] += 1
        arrival = t
        if self.stages:
            u_loss, u_jitter = self._rng.random(2)
            offer = Offer(t, size, (float(u_loss), float(u_jitter)))
            for stage in self.stages:
                passed = stage.pass_message(arrival, offer)
                if passed is None:
                    self.counts[stage.drop_count] = self.counts.get(stage.drop_count, 0) + 1
                    return False
                arrival = passed
        if self.keeps_order:
            arrival = max(arrival, self._last_arrival)
        self._last_arrival = max(self._last_arrival, arrival)
        self._in_flight.append(_InFlight(arrival, self._order, item))
        self._order += 1
        return True

    @property
    def next_arrival(self) -> float | None:
        """Arrival time (s) of the next message in flight, None when none is."""
        return min((m.arrival for m in self._in_flight), default=None)

    def due(self, now: float) -> list[T]:
        """Messages that have arrived by ``now`` (s), in order of arrival."""
        if len(self._in_flight) == 1:  # the common case, without the sort
            only = self._in_flight[0]
            if not only.arrival <= now + TIME_EPSILON:  # NaN is never due, as below
                return []
            self._in_flight = []
            return [only.item]
        ready = [m for m in self._in_flight if m.arrival <= now + TIME_EPSILON]
        if not ready:
            return []
        self._in_flight = [m for m in self._in_flight if m.arrival > now + TIME_EPSILON]
        ready.sort(key=lambda m: (m.arrival, m.order))
        return [m.item for m in ready]

    @property
    def pending(self) -> int:
        """Messages in flight (sent, not yet due)."""
        return len(self._in_flight)


class Feed(Generic[T]):
    """A link as its receiver uses it: the newest message delivered so far, and counts.

    Each message goes in with the sender's stamp ``t``; :meth:`step` returns the newest
    by that stamp among all delivered. A delivery older than one already held is counted
    ``reordered`` (and not used); one older than ``late_after`` on arrival ``late``."""

    def __init__(self, config: LinkConfig, rng: np.random.Generator, late_after: float,
                 stages: list[Stage] | None = None) -> None:
        self.channel: Channel[tuple[float, T]] = Channel(config, rng, stages)
        self.late_after = late_after
        self.newest: tuple[float, T] | None = None
        self.counts = {"delivered": 0, "late": 0, "reordered": 0}

    def step(self, item: T, t: float, now: float, size: int = 0) -> tuple[float, T] | None:
        """Send ``item`` stamped ``t``, collect what arrived by ``now``: the newest held."""
        self.channel.send((t, item), t, size)
        return self.collect(now)

    def _take(self, sent: float, got: T, now: float) -> None:
        self.counts["delivered"] += 1
        if now - sent > self.late_after + TIME_EPSILON:
            self.counts["late"] += 1
        if self.newest is not None and sent < self.newest[0]:
            self.counts["reordered"] += 1
            return
        self.newest = (sent, got)

    def collect(self, now: float) -> tuple[float, T] | None:
        """Collect what arrived by ``now`` without sending (a frame the sender missed)."""
        for sent, got in self.channel.due(now):
            self._take(sent, got, now)
        return self.newest

    def fresh(self, now: float, stale: float) -> T | None:
        """The newest message when it is at most ``stale`` old at ``now``, else None."""
        if self.newest is None or now - self.newest[0] > stale + TIME_EPSILON:
            return None
        return self.newest[1]

    def summary(self) -> dict[str, int]:
        """``sent, lost, overflow, delivered, late, reordered`` of this link so far."""
        return {**self.channel.counts, **self.counts}


def message_size(message: Any) -> int:
    """Bytes on the wire for the bandwidth model; the wall-clock stamp is left out, so a
    process and the in-process runner count the same size."""
    return len(encode(dataclasses.replace(message, stamp_ns=0)))


def setpoint_size(command: VelocityCommand) -> int:
    """Bytes of the SET_POSITION_TARGET_LOCAL_NED frame that carries ``command``."""
    from protocol.mavlink import MavlinkWriter  # pymavlink only when bandwidth is modelled

    return len(MavlinkWriter(1, 1).velocity_setpoint(command))


def state_size(state: VehicleState, t: float) -> int:
    """Bytes of the LOCAL_POSITION_NED + ATTITUDE frames that carry a vehicle's state."""
    from protocol.mavlink import MavlinkWriter

    writer = MavlinkWriter(1, 1)
    return len(writer.local_position(state, t) + writer.attitude(state, t))


def link_feed(scenario: Scenario, name: str) -> Feed[Any]:
    """Link ``name`` as its receiver uses it, on the link's stream, with every stage."""
    rng = link_rng(scenario.seed, name)
    return Feed(getattr(scenario.links, name), rng, late_after(scenario, name),
                link_stages(scenario, name, rng))


def planner_side(scenario: Scenario) -> Scenario:
    """The links as the planner meets them: reading the robot's own list
    (``onboard.platforms`` not ``drone``), its tracks come on board over no radio link;
    the drone's list crossed ``links.tracks`` into the robot's perception instead."""
    if scenario.onboard.platforms == "drone":
        return scenario
    return dataclasses.replace(scenario, links=dataclasses.replace(scenario.links,
                                                                   tracks=LinkConfig()))


class PlannerLinks:
    """The planner's two incoming links (tracks, own telemetry), as the planner uses them.

    Frame by frame (time ``t``) the newest messages sent by then go in; out come the
    newest delivered ones when they are fresh (``timing.tracks_stale``,
    ``telemetry_stale``), or the failsafe's reason. Shared by the in-process runner and
    the ``ugv-planner`` shell, so both stop the UGV in the same frames."""

    def __init__(self, scenario: Scenario) -> None:
        self.timing = scenario.timing
        self.tracks: Feed[TrackList] = link_feed(planner_side(scenario), "tracks")
        self.telemetry: Feed[VehicleState] = link_feed(scenario, "telemetry")

    def plan_inputs(self, tracks: TrackList, ugv: VehicleState, t: float
                    ) -> tuple[TrackList | None, VehicleState | None, str]:
        """What the planner has at ``t``: fresh tracks and state, or the failsafe reason."""
        sized = self.telemetry.channel.needs_size
        self.telemetry.step(ugv, t, t, state_size(ugv, t) if sized else 0)
        fresh_state = self.telemetry.fresh(t, self.timing.telemetry_stale)
        if fresh_state is None:
            return None, None, "telemetry stale (link)"
        size = message_size(tracks) if self.tracks.channel.needs_size else 0
        self.tracks.step(tracks, tracks.t, t, size)
        fresh_tracks = self.tracks.fresh(t, self.timing.tracks_stale)
        if fresh_tracks is None:
            return None, None, "tracks stale (link)"
        return fresh_tracks, fresh_state, ""


class CommandLink:
    """The command link as the UGV's autopilot receives it (lockstep and in-process).

    Frame by frame the planner's setpoint for the frame goes in, stamped with its own
    time; out comes the setpoint that reached the autopilot this frame, or None when no
    newer one did (the one in force then stays until ``ugv.setpoint_timeout``). Shared by
    the in-process runner and ``world-sim``, so both drive the UGV the same way."""

    def __init__(self, scenario: Scenario) -> None:
        self.feed: Feed[VelocityCommand] = link_feed(scenario, "command")

    def deliver(self, command: VelocityCommand | None, t: float) -> VelocityCommand | None:
        """The setpoint that reaches the autopilot at ``t``; ``command`` None is a frame
        the planner sent nothing for (what is in flight still arrives)."""
        held = self.feed.newest
        if command is None:
            newest = self.feed.collect(t)
        else:
            size = setpoint_size(command) if self.feed.channel.needs_size else 0
            newest = self.feed.step(command, command.t, t, size)
        return None if newest is None or newest is held else newest[1]


class PoseLink:
    """The drone's pose link as the observer receives it (lockstep and in-process).

    Frame by frame the drone's pose of the frame goes in; the observer holds the newest
    pose that has arrived and places its sensor frame with it: the camera sees from where
    the drone really is, its detections land where the held pose says
    (:func:`georeferenced`), so a stale pose shifts them by how far the drone moved
    meanwhile. Before the first pose arrives it cannot place a frame and senses nothing.
    Shared by the in-process runner and ``uav-observer``."""

    def __init__(self, scenario: Scenario) -> None:
        self.feed: Feed[VehicleState] = link_feed(scenario, "uav_pose")

    def pose(self, uav: VehicleState, t: float) -> VehicleState | None:
        """The pose the observer holds at ``t``, the drone having sent ``uav`` at ``t``."""
        size = state_size(uav, t) if self.feed.channel.needs_size else 0
        newest = self.feed.step(uav, t, t, size)
        return None if newest is None else newest[1]

    def observe(self, obstacles: tuple[ObstacleTruth, ...], uav: VehicleState, t: float
                ) -> tuple[tuple[ObstacleTruth, ...], VehicleState] | None:
        """What the observer's sensor model gets at ``t``: the obstacles as placed with
        the held pose, and that pose; None before any pose has arrived."""
        held = self.pose(uav, t)
        if held is None:
            return None
        return georeferenced(obstacles, uav, held), held


def georeferenced(obstacles: tuple[ObstacleTruth, ...], true_pose: VehicleState,
                  held_pose: VehicleState) -> tuple[ObstacleTruth, ...]:
    """``obstacles`` as a sensor on the drone at ``true_pose`` places them on the map with
    ``held_pose``: the rigid motion (translation and yaw) from one pose to the other, so
    what lies in the true footprint lies in the held one. Equal poses: unchanged."""
    if (held_pose.x, held_pose.y, held_pose.yaw) == (true_pose.x, true_pose.y, true_pose.yaw):
        return obstacles
    turn = held_pose.yaw - true_pose.yaw
    c, s = math.cos(turn), math.sin(turn)
    placed = []
    for o in obstacles:
        dx, dy = o.x - true_pose.x, o.y - true_pose.y
        placed.append(dataclasses.replace(
            o, x=held_pose.x + c * dx - s * dy, y=held_pose.y + s * dx + c * dy,
            vx=c * o.vx - s * o.vy, vy=s * o.vx + c * o.vy))
    return tuple(placed)


class HeldMessages(Generic[T]):
    """Realtime mode: the sending side of a link, on the wall clock (``now`` passed in).

    :meth:`offer` a message when it would be put; :meth:`due` gives the ones whose
    arrival time has come (put them then, as they are: the sender's stamps stay, so the
    receiver's age is honest); :meth:`next_due` is when the next one will be. Times are
    wall seconds; the link's delays are simulated seconds, so ``speed_factor``
    (simulated seconds per wall second) scales them."""

    def __init__(self, config: LinkConfig, rng: np.random.Generator, late_after: float,
                 speed_factor: float = 1.0, stages: list[Stage] | None = None) -> None:
        self.channel: Channel[tuple[float, T]] = Channel(config, rng, stages)
        self.late_after, self.speed = late_after, speed_factor
        self._newest_sent = -math.inf
        self.counts = {"delivered": 0, "late": 0, "reordered": 0}

    def offer(self, item: T, now: float, size: int = 0) -> bool:
        """Send ``item`` at wall time ``now``; False when the link drops it."""
        return self.channel.send((now * self.speed, item), now * self.speed, size)

    def due(self, now: float) -> list[T]:
        """The messages to put at wall time ``now``, in order of arrival."""
        ready = self.channel.due(now * self.speed)
        for sent, _item in ready:
            self.counts["delivered"] += 1
            if now * self.speed - sent > self.late_after + TIME_EPSILON:
                self.counts["late"] += 1
            if sent < self._newest_sent:
                self.counts["reordered"] += 1
            self._newest_sent = max(self._newest_sent, sent)
        return [item for _sent, item in ready]

    def next_due(self) -> float | None:
        """Wall time of the next message in flight, None when none is."""
        arrival = self.channel.next_arrival
        return None if arrival is None else arrival / self.speed

    def summary(self) -> dict[str, int]:
        """``sent, lost, overflow, delivered, late, reordered`` of this link so far."""
        return {**self.channel.counts, **self.counts}


def held_messages(scenario: Scenario, name: str) -> HeldMessages[bytes]:
    """The realtime sending side of link ``name``, with every stage."""
    rng = link_rng(scenario.seed, name)
    return HeldMessages(getattr(scenario.links, name), rng, late_after(scenario, name),
                        scenario.timing.speed_factor, link_stages(scenario, name, rng))
