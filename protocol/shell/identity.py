"""Who serves a run: world_sim's identity token, so impostors and mismatches are caught.

world_sim declares ``cosim/<run>/identity/world_sim/<start_ns>/<zid>/<digest>`` beside its
``alive`` token: its start time, its Zenoh id and the digest of the scenario it serves.
A second world_sim on the same run sees the first one's token: the later one exits 2,
the earlier one logs a warning. The observer and the planner compare the digest of the
scenario they run (their own ``--scenario`` with its overrides) with world_sim's and exit
2 when they differ (it would not be the same episode).
Tokens can be forged on an unsecured run; under ``--secure`` only a holder of a run
certificate can declare one.
"""

from __future__ import annotations

import hashlib
import logging
import threading
from dataclasses import dataclass

import msgpack
import zenoh

from protocol.errors import CosimError
from protocol.keys import RunKeys
from protocol.scenario import Scenario, to_dict
from protocol.shell.session import Declarations

__all__ = ["Identity", "IdentityWatch", "check_digest", "impostor", "scenario_digest"]

WORLD = "world_sim"


def scenario_digest(scenario: Scenario) -> str:
    """16 hex digits of SHA-256 over the scenario's canonical msgpack."""
    packed = msgpack.packb(to_dict(scenario), use_bin_type=True)
    return hashlib.sha256(packed).hexdigest()[:16]


@dataclass(frozen=True, slots=True, order=True)
class Identity:
    """One world_sim of a run, as its token names it."""

    start_ns: int
    zid: str
    digest: str

    def key(self, keys: RunKeys) -> str:
        return f"{keys.prefix}/identity/{WORLD}/{self.start_ns}/{self.zid}/{self.digest}"

    @classmethod
    def parse(cls, keys: RunKeys, key: str) -> Identity:
        head = f"{keys.prefix}/identity/{WORLD}/"
        parts = key.removeprefix(head).split("/")
        if not key.startswith(head) or len(parts) != 3 or not parts[0].isdigit():
            raise CosimError(f"{key}: not a world_sim identity of run {keys.run}")
        return cls(int(parts[0]), parts[1], parts[2])


class IdentityWatch(Declarations):
    """The world_sim identities alive on a run (a liveliness subscriber with history)."""

    def __init__(self, session: zenoh.Session, keys: RunKeys) -> None:
        super().__init__()
        self.keys = keys
        self._alive: set[Identity] = set()
        self._seen: set[Identity] = set()
        self._changed = threading.Condition()
        self.declare(session.liveliness().declare_subscriber(
            f"{keys.prefix}/identity/{WORLD}/**", self._on_sample, history=True))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            identity = Identity.parse(self.keys, str(sample.key_expr))
        except CosimError:
            return  # not a well-formed identity: nobody's
        with self._changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(identity)
                self._seen.add(identity)
            else:
                self._alive.discard(identity)
            self._changed.notify_all()

    def others(self, me: Identity | None = None) -> list[Identity]:
        """Alive identities other than ``me``, oldest first."""
        with self._changed:
            return sorted(i for i in self._alive if i != me)

    def seen(self, me: Identity | None = None) -> list[Identity]:
        """Every identity other than ``me`` seen so far, gone or not, oldest first."""
        with self._changed:
            return sorted(i for i in self._seen if i != me)

    def wait_any(self, timeout: float) -> list[Identity]:
        """Wait up to ``timeout`` s for a world_sim identity; those alive then."""
        with self._changed:
            self._changed.wait_for(lambda: bool(self._alive), timeout)
            return sorted(self._alive)



def check_digest(watch: IdentityWatch, scenario: Scenario, timeout: float) -> str | None:
    """None when world_sim serves ``scenario`` (or is not seen within ``timeout`` s), else
    the one-line reason it does not."""
    digest = scenario_digest(scenario)
    worlds = watch.wait_any(timeout)
    differing = [w for w in worlds if w.digest != digest]
    if not differing:
        return None
    return (f"this scenario (digest {digest}) differs from the one world_sim {differing[0].zid} "
            f"serves on run {watch.keys.run} (digest {differing[0].digest}): same file, "
            "--seed and --mode on every process, or let it fetch world/scenario")


def impostor(watch: IdentityWatch, me: Identity, warned: set[Identity],
             log: logging.Logger) -> bool:
    """True when an older world_sim serves ``me``'s run (``me`` must go); a newer one is
    logged once (``warned`` remembers it)."""
    run = watch.keys.run
    for other in watch.others(me):
        if other < me:
            log.error("another world_sim (zid %s, scenario %s) already serves run %s: exiting",
                      other.zid, other.digest, run)
            return True
    for other in watch.seen(me):
        if other > me and other not in warned:
            warned.add(other)
            log.warning("a second world_sim (zid %s, scenario %s) joined run %s; it should "
                        "exit", other.zid, other.digest, run)
    return False
