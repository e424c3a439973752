"""Architecture rules of docs/design.md, checked on the source with ``ast``.

- Components never import each other: world_sim, uav_observer and ugv_planner import only
  ``protocol`` (and libraries), never another component or ``compose``.
- ``protocol`` imports no component and not ``compose``.
- Functional core, thin shell: a component's core modules (all but ``process.py`` and
  anything under a ``shell`` or ``process`` name) import no I/O module, and neither does
  ``protocol``'s pure half (everything outside ``protocol/shell/``); no core imports a
  ``protocol.shell`` module either.
- Private stays private: no module of the project's packages or its benchmarks imports a
  ``_private`` name from another top-level package, or reads a ``_private`` attribute of
  anything but ``self``/``cls`` (tests are exempt: a unit test may look inside the one
  module it tests).

Every ``import`` and ``from ... import`` counts, wherever it is (inside functions, under
``if TYPE_CHECKING``, in ``try``), relative imports are resolved against the importing
module's package, and ``importlib.import_module("x")`` / ``__import__("x")`` with a literal
name count too. The packages may be partly written; the walk checks whatever exists.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
COMPONENTS = ("world_sim", "uav_observer", "ugv_planner", "ros2_bridge")
PROTOCOL = "protocol"
COMPOSE = "compose"
IO_MODULES = frozenset({"zenoh", "socket", "subprocess", "time", "logging", "os", "threading",
                        "asyncio"})
SHELL_NAMES = frozenset({"process", "shell"})
BEYOND_TOP = "<relative import beyond the top-level package>"


@dataclass(frozen=True, slots=True)
class Import:
    """``importer`` (a dotted module name) imports ``target`` at ``line``."""

    importer: str
    target: str
    line: int

    @property
    def top(self) -> str:
        return self.target.partition(".")[0]

    def __str__(self) -> str:
        return f"{self.importer}:{self.line} imports {self.target}"


@dataclass(frozen=True, slots=True)
class Module:
    name: str
    is_package: bool
    source: str


# ------------------------------------------------------------------ the checker

def _resolve(module: Module, level: int, name: str | None) -> list[str]:
    """Absolute base of ``from <level dots><name> import ...``; [] when it leaves the tree."""
    package = module.name.split(".") if module.is_package else module.name.split(".")[:-1]
    up = level - 1
    if up >= len(package):  # Python's "attempted relative import beyond top-level package"
        return []
    base = package[: len(package) - up]
    return [*base, *name.split(".")] if name else base


def _dynamic_target(node: ast.Call) -> str | None:
    func = node.func
    called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if called not in {"import_module", "__import__"} or not node.args:
        return None
    first = node.args[0]
    if isinstance(first, ast.Constant) and isinstance(first.value, str):
        return first.value.lstrip(".") or None
    return None


def imports_of(module: Module) -> Iterator[Import]:
    """Every import in ``module``'s source, as absolute dotted names."""
    for node in ast.walk(ast.parse(module.source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module.name, alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            yield from _from_imports(module, node)
        elif isinstance(node, ast.Call) and (target := _dynamic_target(node)):
            yield Import(module.name, target, node.lineno)


def _from_imports(module: Module, node: ast.ImportFrom) -> Iterator[Import]:
    if node.level == 0:
        yield Import(module.name, node.module or "", node.lineno)
        return
    base = _resolve(module, node.level, node.module)
    if node.module:
        target = ".".join(base) if base else BEYOND_TOP
        yield Import(module.name, target, node.lineno)
        if not base:  # ``from ..ugv_planner import x`` in world_sim: say which package
            yield Import(module.name, node.module, node.lineno)
        return
    prefix = ".".join(base)
    for alias in node.names:
        yield Import(module.name, f"{prefix}.{alias.name}" if prefix else alias.name,
                     node.lineno)
    if not base:
        yield Import(module.name, BEYOND_TOP, node.lineno)


def forbidden_tops(package: str) -> frozenset[str]:
    """Top-level packages that ``package`` must not import."""
    if package in COMPONENTS:
        return frozenset({*COMPONENTS, COMPOSE} - {package}) | {BEYOND_TOP}
    if package == PROTOCOL:
        return frozenset({*COMPONENTS, COMPOSE, BEYOND_TOP})
    return frozenset()


def dependency_violations(modules: list[Module]) -> list[Import]:
    found = []
    for module in modules:
        banned = forbidden_tops(module.name.partition(".")[0])
        found += [imp for imp in imports_of(module) if imp.top in banned]
    return found


def is_shell(module_name: str) -> bool:
    """``process.py``, or any module under a ``shell``/``process`` package or file name."""
    return any(part in SHELL_NAMES for part in module_name.split(".")[1:])


def _is_io(target: str) -> bool:
    return target.partition(".")[0] in IO_MODULES or is_shell(target) and target.startswith(
        f"{PROTOCOL}.")


def io_violations(modules: list[Module]) -> list[Import]:
    found = []
    for module in modules:
        if module.name.partition(".")[0] in {*COMPONENTS, PROTOCOL} and not is_shell(module.name):
            found += [imp for imp in imports_of(module) if _is_io(imp.target)]
    return found


OWN_TOPS = frozenset({*COMPONENTS, PROTOCOL, COMPOSE})
THIRD_PARTY_PRIVATE = frozenset({"_timestamp"})
"""Private attributes of libraries' objects that their own docs tell users to read
(pymavlink's message ``_timestamp``)."""


def private_violations(modules: list[Module]) -> list[Import]:
    """``from other_package import _x`` and ``obj._x`` on anything but ``self``/``cls``."""
    found = []
    for module in modules:
        top = module.name.partition(".")[0]
        for node in ast.walk(ast.parse(module.source)):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                theirs = node.module.partition(".")[0]
                found += [Import(module.name, f"{node.module}.{a.name}", node.lineno)
                          for a in node.names if _private(a.name)
                          and theirs in OWN_TOPS and theirs != top]
            elif (isinstance(node, ast.Attribute) and _private(node.attr)
                  and node.attr not in THIRD_PARTY_PRIVATE
                  and not (isinstance(node.value, ast.Name) and node.value.id in {"self", "cls"})):
                found.append(Import(module.name, f"{ast.unparse(node.value)}.{node.attr}",
                                    node.lineno))
    return found


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


# ------------------------------------------------------------------ walking the repository

def walk(package: str, root: Path = REPO_ROOT) -> list[Module]:
    """Every module of ``package`` under ``root`` (none if the package is not there yet)."""
    modules = []
    for path in sorted((root / package).rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        modules.append(Module(".".join(parts), is_package, path.read_text(encoding="utf-8")))
    return modules


def _report(title: str, imports: list[Import]) -> str:
    lines = "\n".join(f"  {imp}" for imp in imports)
    print(f"{title}:\n{lines or '  (none)'}")
    return f"{title}:\n{lines}"


# ------------------------------------------------------------------ the repository's rules

def test_the_walk_sees_the_protocol_package() -> None:
    names = {m.name for m in walk(PROTOCOL)}
    assert {"protocol", "protocol.codec", "protocol.messages"} <= names


@pytest.mark.parametrize("package", [*COMPONENTS, PROTOCOL])
def test_package_imports_no_other_component_nor_compose(package: str) -> None:
    modules = walk(package)
    violations = dependency_violations(modules)
    assert not violations, _report(f"{package} breaks the component rule", violations)


@pytest.mark.parametrize("package", [*COMPONENTS, PROTOCOL])
def test_cores_import_no_io_module(package: str) -> None:
    violations = io_violations(walk(package))
    cores = [m.name for m in walk(package) if not is_shell(m.name)]
    print(f"{package} cores checked: {', '.join(cores) or '(none yet)'}")
    assert not violations, _report(f"{package} cores import I/O modules", violations)


@pytest.mark.parametrize("package", [*COMPONENTS, PROTOCOL, COMPOSE, "benchmarks"])
def test_no_module_reaches_into_another_packages_private_names(package: str) -> None:
    violations = private_violations(walk(package))
    assert not violations, _report(f"{package} reaches into private names", violations)


# ------------------------------------------------------------------ the checker can fail

def _module(name: str, source: str, is_package: bool = False) -> Module:
    return Module(name, is_package, source)


@pytest.mark.parametrize(("name", "source", "is_package", "target"), [
    ("world_sim.world", "from ugv_planner import x", False, "ugv_planner"),
    ("world_sim", "import uav_observer.tracker", True, "uav_observer.tracker"),
    ("world_sim.world", "def f():\n    import compose.run.launcher\n", False,
     "compose.run.launcher"),
    ("world_sim.world", "class A:\n    def g(self):\n        from compose import x\n", False,
     "compose"),
    ("ugv_planner.planner", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
     "    from world_sim import World\n", False, "world_sim"),
    ("ugv_planner.planner", "try:\n    import uav_observer\nexcept ImportError:\n    raise\n",
     False, "uav_observer"),
    ("world_sim.world", "from ..ugv_planner import x", False, "ugv_planner"),
    ("world_sim", "from .. import uav_observer", True, "uav_observer"),
    ("world_sim.world", "import importlib\nm = importlib.import_module('ugv_planner.cases')\n",
     False, "ugv_planner.cases"),
    ("uav_observer.tracker", "m = __import__('world_sim')", False, "world_sim"),
    ("protocol.codec", "import world_sim", False, "world_sim"),
    ("protocol.shell.session", "from compose.run.launcher import run", False,
     "compose.run.launcher"),
    ("protocol", "from ugv_planner.planner import Planner", True, "ugv_planner.planner"),
    ("ugv_planner.cases.case1", "from ...ugv_planner import geometry", False, BEYOND_TOP),
])
def test_checker_reports_a_forbidden_import(name: str, source: str, is_package: bool,
                                            target: str) -> None:
    violations = dependency_violations([_module(name, source, is_package)])
    assert target in {v.target for v in violations}
    assert all(v.importer == name for v in violations)


@pytest.mark.parametrize(("name", "source", "is_package"), [
    ("world_sim.world", "from protocol.messages import WorldTruth\nimport numpy as np", False),
    ("world_sim", "from . import world\nfrom .world import World", True),
    ("world_sim.world", "from . import collision\nfrom .collision import collides", False),
    ("ugv_planner.cases.case1", "from .. import geometry\nfrom ..geometry import tangent",
     False),
    ("uav_observer.tracker", "import world_simulator\nimport composer", False),
    ("compose.run.inprocess", "import world_sim, uav_observer, ugv_planner", False),
])
def test_checker_accepts_allowed_imports(name: str, source: str, is_package: bool) -> None:
    assert dependency_violations([_module(name, source, is_package)]) == []


@pytest.mark.parametrize(("name", "source", "is_package", "target"), [
    ("world_sim.world", "from ugv_planner import x", False, "ugv_planner"),
    ("world_sim.world", "from .sibling import y", False, "world_sim.sibling"),
    ("world_sim", "from . import world", True, "world_sim.world"),
    ("ugv_planner.cases.case1", "from ..geometry import t", False, "ugv_planner.geometry"),
    ("ugv_planner.cases", "from ..geometry import t", True, "ugv_planner.geometry"),
    ("ugv_planner.cases", "from . import case1", True, "ugv_planner.cases.case1"),
])
def test_relative_imports_resolve_against_the_package(name: str, source: str,
                                                      is_package: bool, target: str) -> None:
    assert [i.target for i in imports_of(_module(name, source, is_package))] == [target]


@pytest.mark.parametrize(("name", "source", "module"), [
    ("world_sim.world", "import zenoh", "zenoh"),
    ("world_sim.world", "from time import perf_counter", "time"),
    ("world_sim.world", "import os.path", "os.path"),
    ("uav_observer.tracker", "def f():\n    import logging\n", "logging"),
    ("ugv_planner.planner", "import threading, socket", "threading"),
    ("ugv_planner.planner", "import asyncio as aio", "asyncio"),
    ("ugv_planner.planner", "from subprocess import run", "subprocess"),
    ("world_sim.adapters.tlog", "import socket", "socket"),
])
def test_checker_reports_io_in_a_core(name: str, source: str, module: str) -> None:
    violations = io_violations([_module(name, source)])
    assert module in {v.target for v in violations}


@pytest.mark.parametrize("name", ["world_sim.process", "uav_observer.shell",
                                  "ugv_planner.shell.zenoh_io", "world_sim.process.timers"])
def test_shells_may_do_io(name: str) -> None:
    assert is_shell(name)
    assert io_violations([_module(name, "import zenoh\nimport time\nimport logging")]) == []


@pytest.mark.parametrize("name", ["world_sim.world", "uav_observer.processing",
                                  "ugv_planner.shells_util", "world_sim"])
def test_other_modules_are_cores(name: str) -> None:
    assert not is_shell(name)


def test_protocol_shell_is_not_held_to_the_core_io_rule() -> None:
    shell = _module("protocol.shell.session", "import zenoh\nimport threading")
    assert io_violations([shell]) == []


@pytest.mark.parametrize(("name", "source", "target"), [
    ("protocol.codec", "import logging", "logging"),
    ("protocol.mavlink", "from protocol.shell.session import open_session",
     "protocol.shell.session"),
    ("ugv_planner.planner", "from protocol.shell import trace", "protocol.shell"),
])
def test_the_pure_half_and_cores_may_not_reach_io(name: str, source: str, target: str) -> None:
    assert [v.target for v in io_violations([_module(name, source)])] == [target]


@pytest.mark.parametrize(("name", "source", "found"), [
    ("compose.study.fuzz", "def f(observer):\n    observer._pump(0.0)\n", ["observer._pump"]),
    ("benchmarks.codec_speed", "from protocol.codec import _checker\n",
     ["protocol.codec._checker"]),
    ("compose.run.x", "from compose.study.sweep import _episode\n", []),
    ("ugv_planner.x", "class A:\n    def f(self):\n        return self._p, cls._q\n", []),
    ("ugv_planner.x", "def f(m):\n    return m._timestamp, m.__dict__\n", []),
])
def test_private_names_rule_can_fail(name: str, source: str, found: list[str]) -> None:
    assert [v.target for v in private_violations([_module(name, source)])] == found


def test_walk_reads_a_package_tree(tmp_path: Path) -> None:
    (tmp_path / "world_sim" / "shell").mkdir(parents=True)
    (tmp_path / "world_sim" / "__init__.py").write_text("from .world import World\n")
    (tmp_path / "world_sim" / "world.py").write_text("from ugv_planner import Planner\n")
    (tmp_path / "world_sim" / "shell" / "__init__.py").write_text("import zenoh\n")
    modules = walk("world_sim", tmp_path)
    assert [(m.name, m.is_package) for m in modules] == [
        ("world_sim", True), ("world_sim.shell", True), ("world_sim.world", False)]
    assert [str(v) for v in dependency_violations(modules)] == [
        "world_sim.world:1 imports ugv_planner"]
    assert io_violations(modules) == []
    assert walk("uav_observer", tmp_path) == []
