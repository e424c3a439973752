"""The channel model: loss rate and burst length, delay distribution, seeding, identity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from protocol.errors import ScenarioError
from protocol.links import Channel, Feed, LinkConfig, link_rng
from protocol.scenario import Scenario, with_overrides

N = 20_000
DT = 0.1


def _losses(config: LinkConfig, seed: int = 1, n: int = N) -> np.ndarray:
    channel: Channel[int] = Channel(config, link_rng(seed, "tracks"))
    return np.array([not channel.send(i, i * DT) for i in range(n)])


def _bursts(lost: np.ndarray) -> list[int]:
    runs, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            runs.append(run)
            run = 0
    return runs + ([run] if run else [])


def test_independent_loss_rate_is_within_its_binomial_bound() -> None:
    lost = _losses(LinkConfig(loss=0.2))
    bound = 4 * math.sqrt(0.2 * 0.8 / N)
    assert abs(lost.mean() - 0.2) < bound
    # independent: a loss after a loss is as likely as after a delivery
    after_loss = lost[1:][lost[:-1]].mean()
    assert abs(after_loss - 0.2) < 0.03


@pytest.mark.parametrize(("loss", "burst"), [(0.1, 4.0), (0.3, 2.5), (0.2, 8.0)])
def test_gilbert_elliott_loss_rate_and_mean_burst_length(loss: float, burst: float) -> None:
    n = 100_000
    lost = _losses(LinkConfig(loss=loss, burst_length=burst), n=n)
    runs = _bursts(lost)
    # a burst is geometric with mean B: its standard deviation is sqrt(B (B - 1))
    assert abs(np.mean(runs) - burst) < 4 * math.sqrt(burst * (burst - 1) / len(runs))
    # the chain's long-run share: bursts are correlated, so bound by the burst count
    assert abs(lost.mean() - loss) < 4 * burst * math.sqrt(loss * (1 - loss) / n) * 2
    assert abs(lost.mean() - loss) < 0.25 * loss


def test_delay_and_jitter_follow_the_shifted_exponential() -> None:
    config = LinkConfig(delay=0.2, jitter=0.05, reorder=True)
    channel: Channel[int] = Channel(config, link_rng(5, "tracks"))
    for i in range(3000):
        channel.send(i, 0.0)
    # every message sent at t = 0: its arrival time is its delay
    arrivals = [m.arrival for m in channel._in_flight]
    result = stats.kstest(np.array(arrivals) - 0.2, "expon", args=(0, 0.05))
    assert result.pvalue > 0.01
    assert min(arrivals) >= 0.2


def test_without_reorder_messages_arrive_in_order_and_with_it_some_overtake() -> None:
    def order(reorder: bool) -> list[int]:
        channel: Channel[int] = Channel(LinkConfig(delay=0.1, jitter=0.3, reorder=reorder),
                                        link_rng(2, "tracks"))
        got: list[int] = []
        for k in range(400):
            channel.send(k, k * DT)
            got.extend(channel.due(k * DT))
        return got

    fifo, mixed = order(False), order(True)
    assert fifo == sorted(fifo)
    assert mixed != sorted(mixed)


def test_same_seed_same_sequence_other_seed_another() -> None:
    config = LinkConfig(loss=0.3, burst_length=3.0, jitter=0.1, delay=0.05)
    assert (_losses(config, seed=7) == _losses(config, seed=7)).all()
    assert (_losses(config, seed=7) != _losses(config, seed=8)).any()


def test_zero_settings_are_the_identity() -> None:
    channel: Channel[int] = Channel(LinkConfig(), link_rng(1, "command"))
    for k in range(100):
        assert channel.send(k, k * DT)
        assert channel.due(k * DT) == [k]
    assert LinkConfig().perfect
    assert Scenario().links.perfect


def test_a_perfect_link_draws_nothing_from_its_stream_and_never_delivers_at_nan() -> None:
    rng = link_rng(1, "command")
    channel: Channel[int] = Channel(LinkConfig(), rng)
    for k in range(10):
        channel.send(k, k * DT)
        channel.due(k * DT)
    assert rng.random() == link_rng(1, "command").random()  # the stream is where it began
    channel.send(10, 1.0)
    assert channel.due(math.nan) == []  # NaN is never "due", as with several in flight
    assert channel.due(1.0) == [10]
    late: Channel[int] = Channel(LinkConfig(), link_rng(1, "command"))
    late.send(1, math.nan)
    assert late.due(5.0) == []
    assert late.pending == 1


def test_bandwidth_queues_and_drops_the_tail() -> None:
    # 1000 B/s, 400 B messages every 0.1 s: the link carries 2.5 per second of 10 offered
    channel: Channel[int] = Channel(LinkConfig(bandwidth=1000.0, queue=4),
                                    link_rng(1, "tracks"))
    sent = [channel.send(k, k * DT, size=400) for k in range(200)]
    assert channel.counts["overflow"] > 100
    assert not all(sent[10:])
    got: list[int] = []
    for k in range(400):
        got.extend(channel.due(k * DT))
    assert got == [k for k, ok in enumerate(sent) if ok]  # delivered in order, none lost


def test_feed_counts_late_and_reordered_and_keeps_the_newest() -> None:
    feed: Feed[int] = Feed(LinkConfig(delay=0.0, jitter=0.4, reorder=True),
                           link_rng(4, "tracks"), late_after=0.5)
    newest = []
    for k in range(300):
        held = feed.step(k, k * DT, k * DT)
        newest.append(-1 if held is None else held[1])
    counts = feed.summary()
    assert counts["reordered"] > 0
    assert counts["late"] > 0
    assert newest == sorted(newest)  # the newest held never goes back
    assert counts["delivered"] <= counts["sent"]


@pytest.mark.parametrize(("key", "value"), [("links.tracks.loss", 1.0),
                                            ("links.command.burst_length", 0.5),
                                            ("links.telemetry.jitter", -0.1),
                                            ("links.tracks.queue", 0)])
def test_bad_link_settings_name_the_key(key: str, value: float) -> None:
    with pytest.raises(ScenarioError, match=key):
        with_overrides(Scenario(), {key: value})


def test_gilbert_elliott_needs_a_feasible_entry_probability() -> None:
    with pytest.raises(ScenarioError, match="burst_length / "):
        with_overrides(Scenario(), {"links.tracks.loss": 0.8, "links.tracks.burst_length": 2.0})
