"""MkDocs hook: the reference pages written from the code at every build, so they cannot
drift from it.

- ``guide/scenario-reference.md``: every scenario key, from ``protocol/scenario.py``'s
  (and ``protocol/links.py``'s) frozen dataclasses: the annotation, the default and the
  field's own docstring.
- ``guide/cli-reference.md``: every ``cosim`` subcommand's and every process's
  ``--help``, from their argparse parsers, and the exit statuses from ``ExitCode``.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import importlib
import inspect
import io
import os
import textwrap
from typing import Any

PROCESSES = ("world_sim.process", "uav_observer.process", "ugv_planner.process",
             "compose.run.router")


def _attribute_docs(cls: type[Any]) -> dict[str, str]:
    """A class's attribute docstrings (the string right after ``name: type = ...``)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in zip(body, body[1:] + [None], strict=True):
        targets = ([node.target] if isinstance(node, ast.AnnAssign)
                   else node.targets if isinstance(node, ast.Assign) else [])
        if (len(targets) == 1 and isinstance(targets[0], ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[targets[0].id] = " ".join(after.value.value.split())
    return docs


def _annotations(cls: type[Any]) -> dict[str, str]:
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    return {n.target.id: ast.unparse(n.annotation)
            for n in tree.body[0].body  # type: ignore[attr-defined]
            if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _section(cls: type[Any], prefix: str) -> list[str]:
    """The table of ``cls``'s plain fields under ``[prefix]``, then its nested sections."""
    docs, notes = _attribute_docs(cls), _annotations(cls)
    title = f"`[{prefix}]`" if prefix else "Top level"
    lines = [f"## {title}", "", " ".join((inspect.getdoc(cls) or "").split()), "",
             "| key | type | default | what |", "|---|---|---|---|"]
    nested = []
    for f in dataclasses.fields(cls):
        value = _default(f)
        if dataclasses.is_dataclass(value):
            nested.append((type(value), f"{prefix}.{f.name}" if prefix else f.name))
            continue
        shown = "required" if value is dataclasses.MISSING else f"`{value!r}`"
        key = f"{prefix}.{f.name}" if prefix else f.name
        lines.append(f"| `{key}` | `{_cell(notes.get(f.name, ''))}` | {_cell(shown)} | "
                     f"{_cell(docs.get(f.name, ''))} |")
    lines.append("")
    for sub, name in nested:
        lines += _section(sub, name)
    return lines


def scenario_reference() -> str:
    from protocol.scenario import Scenario

    head = ["# Scenario reference", "",
            "Generated from `protocol/scenario.py` at every build of this site: every key a "
            "scenario TOML file may hold, its type, its default and what it means. Unknown "
            "keys are refused with a \"did you mean\"; wrong types and out-of-range values "
            "name the key. `--set KEY=VALUE` overrides any of them.", ""]
    return "\n".join(head + _section(Scenario, "")) + "\n"


def _help_of(parser: argparse.ArgumentParser) -> str:
    return parser.format_help().rstrip()


def _process_help(module_name: str) -> str:
    module = importlib.import_module(module_name)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        module.main(["--help"])
    return out.getvalue().rstrip()


def _exit_codes() -> list[str]:
    from protocol.errors import ExitCode

    docs = _attribute_docs(ExitCode)
    lines = ["| status | name | meaning |", "|---|---|---|"]
    return lines + [f"| {c.value} | `{c.name}` | {_cell(docs.get(c.name, ''))} |"
                    for c in ExitCode]


def cli_reference() -> str:
    from compose.cli.main import build_parser

    parser = build_parser(full=True)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    lines = ["# Command reference", "",
             "Generated at every build of this site from the argparse parsers in "
             "`compose/cli/` and the processes' shells, and from `protocol.ExitCode`.", "",
             "## Exit statuses", "",
             "The same for every command and process:", ""] + _exit_codes()
    lines += ["", "## cosim", "", "```text", _help_of(parser), "```", ""]
    for name, child in sorted(sub.choices.items()):
        lines += [f"### cosim {name}", "", "```text", _help_of(child), "```", ""]
    lines += ["## The processes", ""]
    for module_name in PROCESSES:
        text = _process_help(module_name)
        lines += [f"### {text.split()[1] if text.startswith('usage:') else module_name}",
                  "", "```text", text, "```", ""]
    return "\n".join(lines) + "\n"


def on_files(files: Any, config: Any) -> Any:
    """Add the generated pages to the site (mkdocs is imported here only, so the
    generators above run without it)."""
    from mkdocs.structure.files import File

    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal's width: fix it
    for uri, text in (("guide/scenario-reference.md", scenario_reference()),
                      ("guide/cli-reference.md", cli_reference())):
        files.append(File.generated(config, uri, content=text))
    return files
