"""A seeded channel model per link: delay, jitter, bursty loss, reordering, bandwidth.

The four links of the co-simulation (``[links.tracks]`` observer -> planner,
``[links.command]`` planner -> autopilot, ``[links.telemetry]`` autopilot -> planner,
``[links.uav_pose]`` drone -> observer) each pass their messages through one
:class:`Channel`. It is pure (no clock, no I/O): time is simulation time, given by the
caller, so the in-process runner and the process shells apply the same model to the same
sequence of messages and get the same deliveries.

Per message, in this order:

1. **Drop-tail queue** (``bandwidth`` > 0): the message waits for the transmitter, which
   sends ``bandwidth`` bytes per second; one that finds ``queue`` messages still waiting
   or in transmission is dropped (counted as ``overflow``).
2. **Loss on the air**: ``burst_length`` = 1 draws each loss independently with
   probability ``loss``; above 1 a Gilbert-Elliott chain (Gilbert's special case: the bad
   state loses everything, the good state nothing) with P(bad -> good) = 1 / burst_length
   and P(good -> bad) = loss / (burst_length (1 - loss)), so the long-run share lost is
   ``loss`` and a loss burst lasts ``burst_length`` messages on average (geometric).
3. **Delay**: arrival = end of transmission + ``delay`` + J, with J exponential of mean
   ``jitter`` (one-sided: a radio's queueing and retries add delay, never remove it).
   Without ``reorder`` a message never overtakes an earlier one (arrival is at least the
   previous arrival: FIFO); with it each keeps its own draw.

Every message consumes two uniform draws whatever happens to it, so the loss pattern of a
seed does not depend on the sizes or on the other settings. The stream of link ``i`` is
``default_rng([seed, LINK_STREAM, i])``: it never touches the obstacle (stream 0), sensor
(1) or layout (3) streams, so zero settings leave every episode as it was.

Where each link is consumed, frame by frame (lockstep and in-process, simulation time):
:class:`PlannerLinks` (tracks, telemetry: the planner), :class:`CommandLink` (the
autopilot), :class:`PoseLink` (the observer). In realtime mode a :class:`HeldMessages`
on the sending side says which messages are due at wall time ``now``
(:mod:`protocol.shell.link_shim` puts them then).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from protocol.codec import encode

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
    "PlannerLinks",
    "PoseLink",
    "georeferenced",
    "held_messages",
    "late_after",
    "link_rng",
    "message_size",
    "setpoint_size",
    "state_size",
]

T = TypeVar("T")
LINK_STREAM = 7
"""Second entry of every link's seed sequence."""
LINK_NAMES = ("tracks", "command", "telemetry", "uav_pose")
TIME_EPSILON = 1e-9
"""A message due at a frame's time (to rounding) is delivered in that frame."""


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """One link's channel (``[links.<name>]``); all zero is a perfect link."""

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

    @property
    def perfect(self) -> bool:
        """True when the link delivers every message at once, in order (the identity)."""
        return (self.delay == 0 and self.jitter == 0 and self.loss == 0
                and self.bandwidth == 0)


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
    """One link's channel: :meth:`send` messages, collect them with :meth:`due`."""

    def __init__(self, config: LinkConfig, rng: np.random.Generator) -> None:
        self.config, self._rng = config, rng
        # Gilbert-Elliott: start in the stationary distribution (P(bad) = loss)
        self._bad = bool(rng.random() < config.loss) if config.burst_length > 1 else False
        self._tx_ends: deque[float] = deque()
        self._tx_free = -math.inf
        self._last_arrival = -math.inf
        self._in_flight: list[_InFlight[T]] = []
        self._order = 0
        self.counts = {"sent": 0, "lost": 0, "overflow": 0}

    def send(self, item: T, t: float, size: int = 0) -> bool:
        """Offer ``item`` at time ``t`` (s), ``size`` bytes; False when it is dropped."""
        c = self.config
        u_loss, u_jitter = self._rng.random(2)
        self.counts["sent"] += 1
        end = t
        if c.bandwidth > 0:
            while self._tx_ends and self._tx_ends[0] <= t:
                self._tx_ends.popleft()
            if len(self._tx_ends) >= c.queue:
                self.counts["overflow"] += 1
                return False
            end = max(t, self._tx_free) + size / c.bandwidth
            self._tx_free = end
            self._tx_ends.append(end)
        if self._lost(float(u_loss)):
            self.counts["lost"] += 1
            return False
        # inverse CDF of the exponential: J = -jitter ln(1 - U)
        arrival = end + c.delay - c.jitter * math.log1p(-float(u_jitter))
        if not c.reorder:
            arrival = max(arrival, self._last_arrival)
        self._last_arrival = max(self._last_arrival, arrival)
        self._in_flight.append(_InFlight(arrival, self._order, item))
        self._order += 1
        return True

    def _lost(self, u: float) -> bool:
        c = self.config
        if c.burst_length <= 1:
            return u < c.loss
        r = 1.0 / c.burst_length
        p = c.loss * r / (1.0 - c.loss)
        self._bad = u >= r if self._bad else u < p
        return self._bad

    @property
    def next_arrival(self) -> float | None:
        """Arrival time (s) of the next message in flight, None when none is."""
        return min((m.arrival for m in self._in_flight), default=None)

    def due(self, now: float) -> list[T]:
        """Messages that have arrived by ``now`` (s), in order of arrival."""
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

    def __init__(self, config: LinkConfig, rng: np.random.Generator, late_after: float) -> None:
        self.channel: Channel[tuple[float, T]] = Channel(config, rng)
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


class PlannerLinks:
    """The planner's two incoming links (tracks, own telemetry), as the planner uses them.

    Frame by frame (time ``t``) the newest messages sent by then go in; out come the
    newest delivered ones when they are fresh (``timing.tracks_stale``,
    ``telemetry_stale``), or the failsafe's reason. Shared by the in-process runner and
    the ``ugv-planner`` shell, so both stop the UGV in the same frames."""

    def __init__(self, scenario: Scenario) -> None:
        links, self.timing = scenario.links, scenario.timing
        self.tracks: Feed[TrackList] | None = None
        self.telemetry: Feed[VehicleState] | None = None
        if not links.tracks.perfect:
            self.tracks = Feed(links.tracks, link_rng(scenario.seed, "tracks"),
                               late_after(scenario, "tracks"))
        if not links.telemetry.perfect:
            self.telemetry = Feed(links.telemetry, link_rng(scenario.seed, "telemetry"),
                                  late_after(scenario, "telemetry"))
        self.bandwidth = links.tracks.bandwidth > 0
        self.telemetry_bandwidth = links.telemetry.bandwidth > 0

    def plan_inputs(self, tracks: TrackList, ugv: VehicleState, t: float
                    ) -> tuple[TrackList | None, VehicleState | None, str]:
        """What the planner has at ``t``: fresh tracks and state, or the failsafe reason."""
        if self.telemetry is not None:
            self.telemetry.step(ugv, t, t, state_size(ugv, t) if self.telemetry_bandwidth else 0)
            fresh_state = self.telemetry.fresh(t, self.timing.telemetry_stale)
            if fresh_state is None:
                return None, None, "telemetry stale (link)"
            ugv = fresh_state
        if self.tracks is not None:
            size = message_size(tracks) if self.bandwidth else 0
            self.tracks.step(tracks, tracks.t, t, size)
            fresh_tracks = self.tracks.fresh(t, self.timing.tracks_stale)
            if fresh_tracks is None:
                return None, None, "tracks stale (link)"
            tracks = fresh_tracks
        return tracks, ugv, ""


class CommandLink:
    """The command link as the UGV's autopilot receives it (lockstep and in-process).

    Frame by frame the planner's setpoint for the frame goes in, stamped with its own
    time; out comes the setpoint that reached the autopilot this frame, or None when no
    newer one did (the one in force then stays until ``ugv.setpoint_timeout``). Shared by
    the in-process runner and ``world-sim``, so both drive the UGV the same way."""

    def __init__(self, scenario: Scenario) -> None:
        config = scenario.links.command
        self.feed: Feed[VelocityCommand] | None = None
        if not config.perfect:
            self.feed = Feed(config, link_rng(scenario.seed, "command"),
                             late_after(scenario, "command"))
        self.bandwidth = config.bandwidth > 0

    def deliver(self, command: VelocityCommand | None, t: float) -> VelocityCommand | None:
        """The setpoint that reaches the autopilot at ``t``; ``command`` None is a frame
        the planner sent nothing for (what is in flight still arrives)."""
        if self.feed is None:
            return command
        held = self.feed.newest
        if command is None:
            newest = self.feed.collect(t)
        else:
            size = setpoint_size(command) if self.bandwidth else 0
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
        config = scenario.links.uav_pose
        self.feed: Feed[VehicleState] | None = None
        if not config.perfect:
            self.feed = Feed(config, link_rng(scenario.seed, "uav_pose"),
                             late_after(scenario, "uav_pose"))
        self.bandwidth = config.bandwidth > 0

    def pose(self, uav: VehicleState, t: float) -> VehicleState | None:
        """The pose the observer holds at ``t``, the drone having sent ``uav`` at ``t``."""
        if self.feed is None:
            return uav
        newest = self.feed.step(uav, t, t, state_size(uav, t) if self.bandwidth else 0)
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
                 speed_factor: float = 1.0) -> None:
        self.channel: Channel[tuple[float, T]] = Channel(config, rng)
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


def held_messages(scenario: Scenario, name: str) -> HeldMessages[bytes] | None:
    """The realtime sending side of link ``name``, None for a perfect link."""
    config = getattr(scenario.links, name)
    if config.perfect:
        return None
    return HeldMessages(config, link_rng(scenario.seed, name), late_after(scenario, name),
                        scenario.timing.speed_factor)
