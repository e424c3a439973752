"""``cosim planners``: every planner plug-in found, with its capabilities and params.

The built-ins (ugv_planner.registry.BUILTIN) and the ``uav_ugv_cosim.planners`` entry
points, each with what it declares (``capabilities``) and its ``[planner.params]``: key,
type, default and the field's docstring, read from the plug-in's own source, so the
listing is the code's documentation and cannot drift from it.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
from collections.abc import Iterator
from importlib.metadata import entry_points
from typing import Any

from protocol.errors import ExitCode, ScenarioError

__all__ = ["add_parser", "describe", "param_rows", "planner_names"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "planners", help="list the planner plug-ins, their capabilities and params",
        description="List every planner cosim can find: the built-ins and the plug-ins "
                    "installed in the 'uav_ugv_cosim.planners' entry point group. For each: "
                    "where its class lives, its capabilities (privileged: runs in-process "
                    "only; solvable: reports whether a path existed) and its "
                    "[planner.params] keys with type, default and meaning. Set them in a "
                    "scenario's [planner.params] table or with --set planner.params.KEY=V.")
    p.add_argument("names", nargs="*", metavar="NAME",
                   help="only these planners (a built-in or entry point name, or "
                        "package.module:Class)")
    p.add_argument("--brief", action="store_true",
                   help="one line per planner: name, class, capabilities")
    p.set_defaults(handler=run)


def planner_names() -> list[str]:
    """Built-in names, then installed entry point names (each once)."""
    from ugv_planner.registry import BUILTIN, ENTRY_POINT_GROUP

    names = list(BUILTIN)
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        if ep.name not in names:
            names.append(ep.name)
    return names


def _field_docs(cls: type[Any]) -> dict[str, str]:
    """The docstring under each field of dataclass ``cls`` (``""`` where there is none)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):  # no source (built dynamically, frozen app)
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, after in zip(body, [*body[1:], None], strict=True):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def param_rows(params_cls: type[Any] | None, prefix: str = "") -> Iterator[tuple[str, ...]]:
    """(key, type, default, doc) per field, nested dataclasses as ``table.key``."""
    if params_cls is None:
        return
    docs = _field_docs(params_cls)
    default = params_cls()
    for f in dataclasses.fields(params_cls):
        value = getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            yield (f"{prefix}{f.name}", "table", "", docs.get(f.name, ""))
            yield from param_rows(type(value), f"{prefix}{f.name}.")
            continue
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        yield (f"{prefix}{f.name}", kind, repr(value), docs.get(f.name, ""))


def describe(name: str, brief: bool = False) -> list[str]:
    """The listing of planner ``name``; raises :class:`ScenarioError` if it cannot load."""
    from ugv_planner.registry import capabilities_of, find_planner

    cls = find_planner(name)
    where = f"{cls.__module__}:{cls.__qualname__}"
    caps = ", ".join(sorted(c.value for c in capabilities_of(cls))) or "none"
    lines = [f"{name:<10} {where}  [capabilities: {caps}]"]
    if brief:
        return lines
    summary = (inspect.getdoc(cls) or "").split("\n\n")[0]
    lines += [f"    {line}" for line in textwrap.wrap(" ".join(summary.split()), 88)]
    rows = list(param_rows(getattr(cls, "Params", None)))
    if not rows:
        lines.append("    [planner.params]: none")
    for key, kind, value, doc in rows:
        head = f"    planner.params.{key}" + (f" ({kind}) = {value}" if kind != "table" else "")
        lines.append(head)
        lines += [f"        {line}" for line in textwrap.wrap(doc, 84)]
    return lines


def run(args: argparse.Namespace) -> int:
    names = args.names or planner_names()
    for i, name in enumerate(names):
        try:
            lines = describe(name, args.brief)
        except ScenarioError as exc:
            if args.names:  # asked for by name: a bad one is bad input
                raise
            lines = [f"{name:<10} cannot be loaded: {exc}"]
        if i and not args.brief:
            print()
        print("\n".join(lines))
    return ExitCode.SUCCESS
