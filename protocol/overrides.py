"""``--set KEY=VALUE``, ``--seed`` and ``--mode`` on top of a scenario file: the one override path.

``cosim run``, ``cosim up``, ``cosim sweep`` and every process started with its own
``--scenario`` apply overrides here; a process that fetches the scenario from world_sim
takes none (world_sim is the scenario's authority: :func:`refuse_on_fetched`).
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from typing import Any

from protocol.errors import ScenarioError
from protocol.scenario import Scenario, with_overrides

__all__ = ["apply_overrides", "parse_assignment", "parse_value", "refuse_on_fetched"]


def parse_value(text: str) -> Any:
    """A TOML value (``3``, ``2.5``, ``true``, ``[1, 2]``, ``"ca"``); bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignment(text: str) -> tuple[str, str]:
    """Split ``key=value``; the value stays text (a sweep splits it on commas)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(f"--set {text!r}: expected key=value, e.g. obstacles.count=8")
    return key.strip(), value.strip()


def apply_overrides(scenario: Scenario, assignments: Iterable[str] = (),
                    seed: int | None = None, mode: str | None = None) -> Scenario:
    """Apply ``key=value`` strings, then an optional seed and timing mode, to ``scenario``."""
    overrides: dict[str, Any] = {}
    for text in assignments:
        key, value = parse_assignment(text)
        overrides[key] = parse_value(value)
    if seed is not None:
        overrides["seed"] = seed
    if mode is not None:
        overrides["timing.mode"] = mode
    return with_overrides(scenario, overrides) if overrides else scenario


def refuse_on_fetched(assignments: Iterable[str] = (), seed: int | None = None,
                      mode: str | None = None) -> None:
    """Raise (exit 2) when overrides are given to a process without ``--scenario``."""
    flags = (("--set", list(assignments) or None), ("--seed", seed), ("--mode", mode))
    given = [flag for flag, value in flags if value is not None]
    if given:
        raise ScenarioError(f"{' and '.join(given)} without --scenario: this process takes "
                            "the scenario world_sim serves; override it there (world-sim "
                            "--scenario FILE --set KEY=VALUE)")
