"""The realtime sending side: payloads held until due on the wall clock, as encoded."""

from __future__ import annotations

import threading
import time

from protocol.links import HeldMessages, LinkConfig, link_rng
from protocol.scenario import Scenario, with_overrides
from protocol.shell.link_shim import LinkShim, shim_put


class FakeClock:
    def __init__(self) -> None:
        self.now = 50.0

    def __call__(self) -> float:
        return self.now


def test_payloads_are_put_when_due_and_unchanged() -> None:
    clock, sent = FakeClock(), list[bytes]()
    held: HeldMessages[bytes] = HeldMessages(LinkConfig(delay=0.3), link_rng(1, "tracks"), 1.0)
    shim = LinkShim("tracks", sent.append, held, clock, thread=False)
    shim.put(b"stamp=1")
    clock.now += 0.1
    shim.put(b"stamp=2")
    assert shim.put_due() == 0
    clock.now = 50.3
    assert shim.put_due() == 1
    assert sent == [b"stamp=1"]
    clock.now = 51.0
    shim.put_due()
    assert sent == [b"stamp=1", b"stamp=2"]
    assert shim.summary()["links_tracks_delivered"] == 2


def test_lost_payloads_are_never_put() -> None:
    clock, sent = FakeClock(), list[bytes]()
    held: HeldMessages[bytes] = HeldMessages(LinkConfig(loss=0.5), link_rng(3, "command"), 1.0)
    shim = LinkShim("command", sent.append, held, clock, thread=False)
    for k in range(200):
        shim.put(bytes([k]))
        shim.put_due()
        clock.now += 0.1
    counts = shim.summary()
    assert counts["links_command_lost"] > 50
    assert len(sent) == 200 - counts["links_command_lost"]
    assert sent == sorted(sent)


def test_the_thread_puts_held_payloads_on_the_real_clock() -> None:
    got: list[bytes] = []
    arrived = threading.Event()

    def put(payload: bytes) -> None:
        got.append(payload)
        if len(got) == 3:
            arrived.set()

    held: HeldMessages[bytes] = HeldMessages(LinkConfig(delay=0.05), link_rng(1, "tracks"),
                                             1.0)
    shim = LinkShim("tracks", put, held)
    start = time.monotonic()
    for k in range(3):
        shim.put(bytes([k]))
    assert arrived.wait(30.0)
    assert time.monotonic() - start >= 0.05  # none before its delay
    shim.close()
    assert got == [b"\x00", b"\x01", b"\x02"]


def test_a_perfect_link_or_lockstep_keeps_the_plain_put() -> None:
    def put(_payload: bytes) -> None:
        return None

    assert shim_put(Scenario(), "tracks", put) == (put, None)
    lockstep = with_overrides(Scenario(), {"links.tracks.loss": 0.1})
    assert shim_put(lockstep, "tracks", put) == (put, None)
    realtime = with_overrides(lockstep, {"timing.mode": "realtime"})
    wrapped, shim = shim_put(realtime, "tracks", put)
    assert shim is not None
    assert wrapped == shim.put
    shim.close()
