"""Range checks for the ``[planner.params]`` dataclasses, one message shape for all.

The registry turns the ``ValueError`` into a one-line scenario error naming
``planner.params.<key>`` (ugv_planner/registry.py), so a check here only says the rule.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["check_bounds"]


def check_bounds(params: Any, *, positive: Iterable[str] = (),
                 non_negative: Iterable[str] = (),
                 at_least: Mapping[str, float] | None = None) -> None:
    """Raise ``ValueError("<key>: must be ..., got <value>")`` for the first field out of
    its range: ``positive`` > 0, ``non_negative`` >= 0, ``at_least[key]`` >= that bound."""
    rules = [(name, 0.0, "> 0") for name in positive]
    rules += [(name, 0.0, ">= 0") for name in non_negative]
    rules += [(name, float(low), f">= {low}") for name, low in (at_least or {}).items()]
    for name, low, text in rules:
        value = getattr(params, name)
        if value < low or (text == "> 0" and value == low):
            raise ValueError(f"{name}: must be {text}, got {value}")
