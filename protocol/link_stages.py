"""The stages of a link's channel: each fault is one stage, applied in order per message.

A stage takes a message's arrival time so far and returns its new one, or None when it
drops the message (docs/extending/link-faults.md). The built-in stages come from the
fields of ``[links.<name>]``, in this order, and only when their setting is not zero:
:class:`Bandwidth` (drop-tail queue), :class:`Loss` (independent or Gilbert-Elliott
bursts), :class:`Delay`, :class:`Jitter`; then the user's own faults from
``[links.<name>.faults.<fault>]``, in the order written, each found by name as
``"package.module:Class"`` or in the entry point group ``uav_ugv_cosim.link_faults``.
A channel without a stage is the identity: that is what a perfect link is.

Randomness. Every message of a link with a stage consumes the two uniforms of its
:class:`Offer` from the link's stream (``default_rng([seed, LINK_STREAM, i])``) whatever
happens to it (a link without a stage draws nothing): slot 0 is the
loss stage's, slot 1 the jitter stage's, so a seed's loss pattern never depends on sizes
or other settings and the built-in stages draw as they always have. Every other stage
gets its own stream, ``default_rng([seed, LINK_STREAM, i, crc32(name)])``
(:func:`stage_rng`): adding or removing it leaves the other stages' draws as they were.
"""

from __future__ import annotations

import inspect
import math
import zlib
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from protocol.errors import ScenarioError
from protocol.plugins import check_params, find_plugin

if TYPE_CHECKING:
    from protocol.links import LinkConfig

__all__ = ["ENTRY_POINT_GROUP", "Bandwidth", "Delay", "Jitter", "Loss", "Offer", "Stage",
           "builtin_stages", "fault_stages", "stage_rng"]

ENTRY_POINT_GROUP = "uav_ugv_cosim.link_faults"
LINK_STREAM = 7
"""Second entry of every link's seed sequence."""


@dataclass(frozen=True, slots=True)
class Offer:
    """One message offered to the channel: sent at ``t`` (s), ``size`` bytes (0 unless a
    stage ``needs_size``), and the link stream's two uniforms drawn for it."""

    t: float
    size: int
    draws: tuple[float, float]


class Stage(Protocol):
    """One fault on a link. ``drop_count`` names the count its drops go under (``lost``,
    ``overflow``); ``reorders`` lets a message overtake an earlier one (otherwise the
    channel keeps arrivals in order); ``needs_size`` asks for the message's size."""

    drop_count: str
    reorders: bool
    needs_size: bool

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        """The message's arrival (s) after this stage, None when the stage drops it."""
        ...


class Bandwidth:
    """A transmitter of ``bandwidth`` bytes per second behind a drop-tail queue of
    ``queue`` messages (waiting or in transmission): a message that finds it full is
    dropped (``overflow``); the others arrive at the end of their transmission."""

    drop_count, reorders, needs_size = "overflow", False, True

    def __init__(self, bandwidth: float, queue: int) -> None:
        self.bandwidth, self.queue = bandwidth, queue
        self._tx_ends: deque[float] = deque()
        self._tx_free = -math.inf

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        while self._tx_ends and self._tx_ends[0] <= offer.t:
            self._tx_ends.popleft()
        if len(self._tx_ends) >= self.queue:
            return None
        end = max(arrival, self._tx_free) + offer.size / self.bandwidth
        self._tx_free = end
        self._tx_ends.append(end)
        return end


class Loss:
    """Loss on the air, long-run share ``loss``. ``burst_length`` = 1 draws each loss
    independently; above 1 a Gilbert-Elliott chain (Gilbert's special case: the bad state
    loses everything, the good state nothing) with P(bad -> good) = 1 / burst_length and
    P(good -> bad) = loss / (burst_length (1 - loss)), so the share lost is ``loss`` and a
    burst lasts ``burst_length`` messages on average (geometric). Uses slot 0."""

    drop_count, reorders, needs_size = "lost", False, False

    def __init__(self, loss: float, burst_length: float, bad: bool) -> None:
        self.loss, self.burst_length, self._bad = loss, burst_length, bad

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        u = offer.draws[0]
        if self.burst_length <= 1:
            return None if u < self.loss else arrival
        r = 1.0 / self.burst_length
        p = self.loss * r / (1.0 - self.loss)
        self._bad = u >= r if self._bad else u < p
        return None if self._bad else arrival


class Delay:
    """A fixed one-way ``delay`` (s)."""

    drop_count, reorders, needs_size = "lost", False, False

    def __init__(self, delay: float) -> None:
        self.delay = delay

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        return arrival + self.delay


class Jitter:
    """An exponential extra delay of mean ``jitter`` (s): one-sided, as a radio's queueing
    and retries add delay, never remove it. Uses slot 1."""

    drop_count, reorders, needs_size = "lost", False, False

    def __init__(self, jitter: float) -> None:
        self.jitter = jitter

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        # inverse CDF of the exponential: J = -jitter ln(1 - U)
        return arrival - self.jitter * math.log1p(-offer.draws[1])


def builtin_stages(config: LinkConfig, rng: np.random.Generator | None) -> list[Stage]:
    """The stages ``config``'s fields ask for; with ``rng`` (the link's stream) the
    Gilbert-Elliott chain starts in its stationary distribution (P(bad) = loss), a draw
    made whenever ``burst_length`` > 1, as the stream has always been laid out."""
    bad = False
    if rng is not None and config.burst_length > 1:
        bad = bool(rng.random() < config.loss)
    stages: list[Stage] = []
    if config.bandwidth > 0:
        stages.append(Bandwidth(config.bandwidth, config.queue))
    if config.loss > 0:
        stages.append(Loss(config.loss, config.burst_length, bad))
    if config.delay > 0:
        stages.append(Delay(config.delay))
    if config.jitter > 0:
        stages.append(Jitter(config.jitter))
    return stages


def stage_rng(seed: int, link: int, name: str) -> np.random.Generator:
    """The own stream of fault ``name`` on link number ``link`` for the scenario ``seed``."""
    return np.random.default_rng([seed, LINK_STREAM, link, zlib.crc32(name.encode())])


def fault_stages(config: LinkConfig, where: str, seed: int, link: int) -> list[Stage]:
    """The user's faults of ``[<where>.faults]``, built in order with their checked
    params and own streams; errors are one line naming ``<where>.faults.<name>``."""
    from protocol.scenario import build_table  # scenario imports this module's users

    stages: list[Stage] = []
    for name, raw in config.faults.items():
        at = f"{where}.faults.{name}"
        cls = find_fault(name, at)
        params_cls = getattr(cls, "Params", None)
        if not isinstance(raw, dict) or (params_cls is None and raw):
            raise ScenarioError(f"{at}: expected a table of {cls.__qualname__}'s params")
        try:
            params = None if params_cls is None else build_table(params_cls, raw, at)
        except (ValueError, TypeError) as exc:  # the fault's own range checks
            raise ScenarioError(f"{at}.{exc}") from None
        stages.append(cls(params, stage_rng(seed, link, name)))
    return stages


def find_fault(name: str, where: str) -> type[Any]:
    """The stage class called ``name``: ``"package.module:Class"`` or an entry point."""
    cls = find_plugin(name, kind="link fault", where=where, group=ENTRY_POINT_GROUP,
                      builtin={})
    if not inspect.isclass(cls) or not callable(getattr(cls, "pass_message", None)):
        raise ScenarioError(f"{where}: not a link fault (it needs pass_message(arrival, offer))")
    check_params(cls, where)
    found_cls: type[Any] = cls
    return found_cls
