"""Finding a plug-in class by name: the one lookup behind planners, sensors and link faults.

A name is a built-in short name, a ``"package.module:Class"`` path, or the name of an
entry point in the plug-in kind's group (what ``pip install`` of a user's package adds).
Every failure is one :class:`ScenarioError` line that says where the name came from
(``where``), what was wrong, and what names exist, with a "did you mean".
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import inspect
from collections.abc import Mapping
from importlib.metadata import entry_points
from typing import Any

from protocol.errors import ScenarioError

__all__ = ["check_params", "find_plugin", "load_path"]


def find_plugin(name: str, *, kind: str, where: str, group: str,
                builtin: Mapping[str, str | type[Any]]) -> Any:
    """The object ``name`` stands for (not yet checked against the kind's protocol)."""
    if name in builtin:
        target = builtin[name]
        return load_path(target, where) if isinstance(target, str) else target
    if ":" in name:
        return load_path(name, where)
    found = [ep for ep in entry_points(group=group) if ep.name == name]
    if not found:
        installed = sorted(ep.name for ep in entry_points(group=group))
        known = [*builtin, *installed]
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        listed = ", ".join(known) if known else "none installed"
        raise ScenarioError(f"{where}: unknown {kind} ({hint}known: {listed}; or "
                            "'package.module:Class')")
    try:
        return found[0].load()
    except Exception as exc:  # a broken plug-in package: one line, not a traceback
        raise ScenarioError(f"{where}: entry point {found[0].value!r} failed to load: "
                            f"{type(exc).__name__}: {exc}") from None


def load_path(path: str, where: str) -> Any:
    """``"package.module:Class"`` imported, or one line saying which part failed."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ScenarioError(f"{where}: expected 'package.module:Class'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ScenarioError(f"{where}: cannot import {module_name!r}: {exc}") from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ScenarioError(f"{where}: module {module_name!r} has no {attr!r}") from None


def check_params(cls: Any, where: str) -> None:
    """A plug-in's ``Params``, if it has one, must be a dataclass (its table's schema)."""
    params = getattr(cls, "Params", None)
    if params is not None and not (inspect.isclass(params) and dataclasses.is_dataclass(params)):
        raise ScenarioError(f"{where}: {cls.__qualname__}.Params must be a dataclass")
