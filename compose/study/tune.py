"""Tuning any scenario field by Optuna over seeded mini-sweeps, then a held-out check.

The paper names this as future work: "the hyperparameters of the algorithm, the velocity
of the robot, and the radius of the critical area can be optimized". Each Optuna trial
runs the same fixed tuning seeds (common random numbers: trials differ by their
settings, not by luck); the objective is an arithmetic expression of the pooled episode
figures. The best settings are then run on seeds the study never saw, beside the
defaults, so overfitting to the tuning seeds shows.
"""

from __future__ import annotations

import ast
import contextlib
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from compose.study.stats import wilson_interval
from protocol.errors import ScenarioError
from protocol.overrides import parse_value
from protocol.scenario import Scenario, to_dict, with_overrides
from ugv_planner.registry import make_planner, resolved_params

__all__ = [
    "DEFAULT_OBJECTIVE",
    "METRICS",
    "ParamSpace",
    "aggregate",
    "compile_objective",
    "current_value",
    "overlay_toml",
    "parse_param",
    "success_interval",
]

METRICS = {
    "success": "share of episodes that reached the goal (0-1)",
    "collision": "share that ended in a collision (0-1)",
    "timeout": "share that timed out (0-1)",
    "time": "mean time to goal of the successful episodes (s); the timeout when none",
    "path_length": "mean path length of the successful episodes (m); 0 when none",
    "min_separation": "mean over episodes of the closest body-to-body gap (m)",
}
"""The names an objective expression may use, pooled over every episode of a trial."""

DEFAULT_OBJECTIVE = "success - 0.001 * time"
"""Success ratio, ties broken by time to goal: 0.001/s cannot outweigh one episode in
1,000 unless the times differ by a second, so success always comes first."""


@dataclass(frozen=True, slots=True)
class ParamSpace:
    """One tuned scenario field: a float or int range (optionally log), or choices."""

    key: str
    kind: Literal["float", "int", "categorical"]
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()

    def distribution(self) -> Any:
        """The Optuna distribution of this field."""
        from optuna import distributions as d

        if self.kind == "categorical":
            return d.CategoricalDistribution(list(self.choices))
        if self.kind == "int":
            return d.IntDistribution(int(self.low), int(self.high), log=self.log)
        return d.FloatDistribution(self.low, self.high, log=self.log)


def parse_param(text: str, base: Scenario) -> ParamSpace:
    """``key=LO:HI[:log]`` (int when both ends are integers) or ``key=A,B,C`` (choices).

    The key and both ends are checked against ``base`` at once, naming the key.
    """
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ScenarioError(f"--param {text!r}: expected KEY=LO:HI or KEY=A,B,C, e.g. "
                            "planner.params.critical_radius=1:6")
    if ":" in spec:
        space = _range(key, spec, current_value(base, key))
        ends: Sequence[Any] = (space.low, space.high)
        if space.kind == "int":
            ends = (int(space.low), int(space.high))
    else:
        choices = tuple(parse_value(p.strip()) for p in spec.split(",") if p.strip())
        if len(choices) < 2:
            raise ScenarioError(f"--param {key}: give at least two choices, e.g. a,b")
        space, ends = ParamSpace(key, "categorical", choices=choices), choices
    for value in ends:
        changed = with_overrides(base, {key: value})  # raises naming the key and the value
        if key.startswith("planner."):
            make_planner(changed, privileged=True)  # a plug-in checks its own params
    return space


def current_value(base: Scenario, key: str) -> Any:
    """The value of dotted ``key`` in ``base`` (None when it is not there yet); a planner's
    ``planner.params.*`` reads as its plug-in resolves it, defaults included."""
    node: Any = to_dict(base)
    if key.startswith("planner.params."):
        node["planner"]["params"] = resolved_params(base)
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _range(key: str, spec: str, current: Any) -> ParamSpace:
    parts = spec.split(":")
    log = parts[-1].strip() == "log"
    if log:
        parts = parts[:-1]
    if len(parts) != 2:
        raise ScenarioError(f"--param {key}={spec}: expected LO:HI or LO:HI:log")
    lo, hi = (parse_value(p.strip()) for p in parts)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (lo, hi)):
        raise ScenarioError(f"--param {key}={spec}: the ends must be numbers")
    if not lo < hi:
        raise ScenarioError(f"--param {key}={spec}: expected LO < HI")
    if log and lo <= 0:
        raise ScenarioError(f"--param {key}={spec}: a log range needs LO > 0")
    # the field's own type decides: 1:6 on a float field is a float range
    whole = isinstance(lo, int) and isinstance(hi, int)
    kind: Literal["float", "int"] = "int" if whole and not isinstance(current, float) \
        else "float"
    return ParamSpace(key, kind, float(lo), float(hi), log)


_OPS: dict[type, Callable[..., float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}
_FUNCTIONS: dict[str, Callable[..., float]] = {"min": min, "max": max, "abs": abs}


def compile_objective(text: str) -> Callable[[Mapping[str, float]], float]:
    """An arithmetic expression of :data:`METRICS` (``+ - * / **``, min, max, abs), checked
    now so a typo fails before any episode runs."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ScenarioError(f"--objective {text!r}: not an expression ({exc.msg})") from None

    def ev(node: ast.AST, values: Mapping[str, float]) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body, values)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in METRICS:
            return values[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left, values), ev(node.right, values))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand, values))
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in _FUNCTIONS and not node.keywords):
            return _FUNCTIONS[node.func.id](*(ev(a, values) for a in node.args))
        name = node.id if isinstance(node, ast.Name) else type(node).__name__
        raise ScenarioError(f"--objective {text!r}: {name!r} is not allowed (names: "
                            f"{', '.join(METRICS)}; functions: {', '.join(_FUNCTIONS)})")

    # a valid expression may still divide by zero on the probe's values
    with contextlib.suppress(ZeroDivisionError):
        ev(tree, dict.fromkeys(METRICS, 1.0))
    return lambda values: ev(tree, values)


def aggregate(rows: Sequence[Mapping[str, str]], timeout: float) -> dict[str, float]:
    """The :data:`METRICS` of a trial's episode rows (all cells pooled)."""
    n = len(rows)
    if n == 0:
        raise ValueError("no episodes to aggregate")
    wins = [r for r in rows if r["outcome"] == "success"]
    out = {o: sum(r["outcome"] == o for r in rows) / n
           for o in ("success", "collision", "timeout")}
    out["time"] = sum(float(r["time"]) for r in wins) / len(wins) if wins else timeout
    out["path_length"] = (sum(float(r["path_length"]) for r in wins) / len(wins)
                          if wins else 0.0)
    out["min_separation"] = sum(float(r["min_separation"]) for r in rows) / n
    return out


def success_interval(metrics: Mapping[str, float], episodes: int) -> tuple[float, float]:
    """95 % Wilson interval of the pooled success ratio."""
    return wilson_interval(round(metrics["success"] * episodes), episodes)


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} to TOML")
        return repr(value)
    text = str(value)
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def overlay_toml(settings: Mapping[str, Any], header: str = "") -> str:
    """The tuned ``settings`` (dotted keys) as TOML tables, to merge into a scenario."""
    tables: dict[str, list[str]] = {}
    top: list[str] = []
    for key, value in settings.items():
        table, _, name = key.rpartition(".")
        (tables.setdefault(table, []) if table else top).append(f"{name} = {_scalar(value)}")
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines += top
    for table, entries in tables.items():
        lines += ["", f"[{table}]", *entries]
    return "\n".join(lines).lstrip("\n") + "\n"
