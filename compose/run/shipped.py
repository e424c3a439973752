"""A SCENARIO argument: a TOML file, or the name of a scenario shipped in compose/scenarios.

``cosim up paper`` runs ``compose/scenarios/paper.toml``: the names are those ``cosim
scenarios`` lists (each file's stem, which is its scenario's name). A path that exists
wins over a name, so a local ``paper`` file is still run as itself; anything else is one
line listing the shipped names (with the closest first).
"""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from protocol.errors import ScenarioError

if TYPE_CHECKING:
    from protocol.scenario import Scenario

__all__ = ["find_scenario", "load_named", "shipped"]


def shipped() -> dict[str, Path]:
    """Every shipped scenario file by name."""
    folder = Path(str(resources.files("compose") / "scenarios"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def find_scenario(text: str) -> Path:
    """The file ``text`` names: itself when it exists, else the shipped scenario of that
    name; raises ScenarioError (one line, with the names) for anything else."""
    path = Path(text)
    if path.exists():
        return path
    names = shipped()
    if text in names:
        return names[text]
    close = difflib.get_close_matches(path.stem, list(names), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ScenarioError(f"scenario {text!r}: file not found, nor a shipped scenario{hint}; "
                        f"shipped: {', '.join(names)}")


def load_named(text: str) -> Scenario:
    """:func:`protocol.scenario.load_scenario` of :func:`find_scenario`'s file."""
    from protocol.scenario import load_scenario

    return load_scenario(find_scenario(text))
