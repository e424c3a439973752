"""A link's channel as a list of stages: the built-in ones draw as the one-piece channel
did, "perfect" is a channel without a stage, and a user's fault has its own stream."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from protocol.errors import ScenarioError
from protocol.link_stages import Offer
from protocol.links import Channel, Feed, LinkConfig, check_links, link_rng, link_stages
from protocol.scenario import Scenario, with_overrides


def reference_arrivals(config: LinkConfig, rng: np.random.Generator,
                       sends: list[tuple[float, int]]) -> list[float | None]:
    """The channel's formulae written out in one piece (the module docstring's order)."""
    bad = bool(rng.random() < config.loss) if config.burst_length > 1 else False
    tx_ends: list[float] = []
    tx_free, last, out = -math.inf, -math.inf, []
    for t, size in sends:
        u_loss, u_jitter = rng.random(2)
        end = t
        if config.bandwidth > 0:
            tx_ends = [e for e in tx_ends if e > t]
            if len(tx_ends) >= config.queue:
                out.append(None)
                continue
            end = max(t, tx_free) + size / config.bandwidth
            tx_free = end
            tx_ends.append(end)
        if config.burst_length <= 1:
            lost = u_loss < config.loss
        else:
            r = 1.0 / config.burst_length
            bad = u_loss >= r if bad else u_loss < config.loss * r / (1.0 - config.loss)
            lost = bad
        if lost:
            out.append(None)
            continue
        arrival = end + config.delay - config.jitter * math.log1p(-float(u_jitter))
        if not config.reorder:
            arrival = max(arrival, last)
        last = max(last, arrival)
        out.append(arrival)
    return out


CONFIGS = [LinkConfig(delay=0.1, jitter=0.05), LinkConfig(loss=0.2),
           LinkConfig(loss=0.3, burst_length=4.0, jitter=0.1, reorder=True),
           LinkConfig(bandwidth=400.0, queue=2, delay=0.02),
           LinkConfig(burst_length=3.0, delay=0.2),  # a burst length without loss
           LinkConfig(bandwidth=900.0, loss=0.1, burst_length=2.0, delay=0.1, jitter=0.2)]


@pytest.mark.parametrize("config", CONFIGS)
def test_the_stages_draw_and_deliver_as_the_formulae(config: LinkConfig) -> None:
    sends = [(round(0.1 * k, 9), 40 + 7 * (k % 5)) for k in range(400)]
    channel: Channel[int] = Channel(config, link_rng(4, "tracks"))
    got: list[float | None] = []
    for k, (t, size) in enumerate(sends):
        got.append(channel._in_flight[-1].arrival if channel.send(k, t, size) else None)
    assert got == reference_arrivals(config, link_rng(4, "tracks"), sends)


def test_perfect_is_a_link_without_a_stage() -> None:
    assert LinkConfig().perfect
    assert LinkConfig(reorder=True, burst_length=3.0, queue=2).perfect  # nothing to act on
    assert not LinkConfig(jitter=0.01).perfect
    assert not LinkConfig(faults={"delay_spikes:DelaySpikes": {}}).perfect
    assert Channel(LinkConfig(), link_rng(1, "tracks")).perfect


def test_a_perfect_feed_hands_each_message_over_in_its_own_frame() -> None:
    feed: Feed[object] = Feed(LinkConfig(), link_rng(2, "command"), 0.5)
    items = [object() for _ in range(20)]
    for k, item in enumerate(items):
        newest = feed.step(item, k * 0.1, k * 0.1)
        assert newest is not None
        assert newest[1] is item
    assert feed.summary() == {"sent": 20, "lost": 0, "overflow": 0, "delivered": 20,
                              "late": 0, "reordered": 0}


class Blackout:
    """Drops every message sent in [start, stop) (s); draws its own stream once each."""

    drop_count, reorders, needs_size = "lost", False, False

    @dataclass(frozen=True, slots=True)
    class Params:
        start: float = 1.0
        stop: float = 2.0

    def __init__(self, params: Blackout.Params, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        self.rng.random()
        return None if self.params.start <= offer.t < self.params.stop else arrival


FAULT = f"{__name__}:Blackout"


def _lost(scenario: Scenario) -> list[bool]:
    feed: Feed[int] = Feed(scenario.links.tracks, link_rng(scenario.seed, "tracks"), 1.0,
                           link_stages(scenario, "tracks", link_rng(scenario.seed, "tracks")))
    return [not feed.channel.send(k, round(0.1 * k, 9)) for k in range(60)]


def test_a_users_fault_adds_its_drops_and_leaves_the_other_draws() -> None:
    lossy = with_overrides(Scenario(), {"links.tracks.loss": 0.2, "seed": 9})
    faulted = with_overrides(lossy, {"links.tracks.faults": {FAULT: {"start": 2.0,
                                                                     "stop": 3.0}}})
    plain, dark = _lost(lossy), _lost(faulted)
    assert dark[20:30] == [True] * 10
    assert dark[:20] + dark[30:] == plain[:20] + plain[30:]


def test_a_bad_fault_is_one_line_naming_it() -> None:
    bad = with_overrides(Scenario(), {"links.command.faults": {FAULT: {"stat": 1.0}}})
    with pytest.raises(ScenarioError) as err:
        check_links(bad)
    assert str(err.value).startswith(f"links.command.faults.{FAULT}.stat: unknown key "
                                     "(did you mean 'start'?)")
    unknown = with_overrides(Scenario(), {"links.tracks.faults": {"blackuot": {}}})
    with pytest.raises(ScenarioError, match=r"links.tracks.faults.blackuot: unknown link fault"):
        check_links(unknown)
