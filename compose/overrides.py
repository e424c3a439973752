"""``--set key=value`` overrides and ``--seed`` on top of a scenario file."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from typing import Any

from protocol.errors import ScenarioError
from protocol.scenario import Scenario, with_overrides

__all__ = ["apply_overrides", "parse_assignment", "parse_value"]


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
        raise ScenarioError(f"--set {text!r}: expected key=value, e.g. planner.critical_radius=4")
    return key.strip(), value.strip()


def apply_overrides(scenario: Scenario, assignments: Iterable[str] = (),
                    seed: int | None = None) -> Scenario:
    """Apply ``key=value`` strings and an optional seed to ``scenario``."""
    overrides: dict[str, Any] = {}
    for text in assignments:
        key, value = parse_assignment(text)
        overrides[key] = parse_value(value)
    if seed is not None:
        overrides["seed"] = seed
    return with_overrides(scenario, overrides) if overrides else scenario
