"""A study's page, made from its files: ``manifest.toml`` + its CSVs -> ``index.md``.

A study lives in one folder under ``docs/results/``. Its manifest says what the study is
(``title``, ``summary``), what produced it (``commit``, ``seeds``, ``planners``,
``robots``, the exact ``[[runs]]`` commands and the files each wrote), and how to show
it: ``[[tables]]`` that pivot a CSV (``rows`` x ``columns`` -> ``value``) or list some of
its ``fields``, and ``[[figures]]``. Numbers reach the page only through these tables, so
a page can never say what its CSVs do not; regenerating it gives the same bytes (fixed
number formatting, rows in the CSV's order, no clock), which a test checks for every
shipped page.
"""

from __future__ import annotations

import csv
import math
import posixpath
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol.errors import CosimError

__all__ = ["MANIFEST", "PAGE", "Manifest", "load_manifest", "render_index", "render_study",
           "report", "stale_pages", "studies_in"]

MANIFEST = "manifest.toml"
PAGE = "index.md"
ROBOTS = ("kinematic", "rover")
PLANNERS = ("paper", "straight", "vo", "orca", "sampling", "oracle")
"""The built-in planner names a study may depend on (ugv_planner's, and the oracle)."""
MISSING = "–"
"""How an empty CSV cell (a metric the setting does not have) is shown."""


@dataclass(frozen=True, slots=True)
class Run:
    """One command of the study and the files (in the study folder) it produced."""

    command: str
    writes: tuple[str, ...]
    note: str = ""
    commit: str = ""
    """Where this run was made, when not at the study's ``commit``."""


@dataclass(frozen=True, slots=True)
class Table:
    """A CSV shown as a table: pivoted when ``columns`` is given, else its ``fields``."""

    title: str
    csv: str
    rows: tuple[str, ...] = ()
    columns: tuple[str, ...] = ()
    value: str = "success"
    fields: tuple[str, ...] = ()
    where: tuple[tuple[str, str], ...] = ()
    scale: float = 1.0
    """Every number is multiplied by this before formatting (100 for a ratio in %)."""
    digits: int = 1
    row_title: str = ""
    column_format: str = "{}"
    mean: bool = False
    """Average the rows that fall in one cell (each row weighs the same: the mean over the
    keys left out of ``rows`` and ``columns``), instead of refusing them."""
    note: str = ""


@dataclass(frozen=True, slots=True)
class Figure:
    file: str
    caption: str


@dataclass(frozen=True, slots=True)
class Manifest:
    title: str
    summary: str
    commit: str
    seeds: str
    planners: tuple[str, ...]
    robots: tuple[str, ...]
    runs: tuple[Run, ...]
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()
    notes: tuple[str, ...] = ()


def _take(data: Mapping[str, Any], where: str, cls: type[Any]) -> dict[str, Any]:
    """``data``'s keys checked against ``cls``'s fields: unknown keys are refused by name,
    lists become tuples, inline ``where`` tables become sorted pairs."""
    known = set(cls.__dataclass_fields__)
    for key in data:
        if key not in known:
            raise CosimError(f"{where}.{key}: unknown key (known: {', '.join(sorted(known))})")
    taken: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            value = tuple(sorted((str(k), str(v)) for k, v in value.items()))
        elif isinstance(value, list):
            value = tuple(value)
        taken[key] = value
    return taken


def _build(cls: type[Any], data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise CosimError(f"{where}: expected a table, got {data!r}")
    try:
        return cls(**_take(data, where, cls))
    except TypeError as exc:  # a required key is missing
        missing = str(exc).split("argument")[-1].strip(": ")
        raise CosimError(f"{where}: missing required key {missing}") from None


def load_manifest(folder: Path) -> Manifest:
    """The study folder's manifest, checked: every key known, the planners and robots
    built-in names, every file a run, table or figure names present in the folder."""
    path = folder / MANIFEST
    if not path.is_file():
        raise CosimError(f"{folder}: no {MANIFEST} (a study folder holds one, or a folder "
                         f"of studies holds one per subfolder)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CosimError(f"{path}: not TOML: {exc}") from None
    where = str(path)
    parts = {key: tuple(_build(cls, item, f"{where}: {key}[{i}]")
                        for i, item in enumerate(data.pop(key, [])))
             for key, cls in (("runs", Run), ("tables", Table), ("figures", Figure))}
    manifest: Manifest = _build(Manifest, {**data, **parts}, where)
    _check(folder, manifest, where)
    return manifest


def _check(folder: Path, manifest: Manifest, where: str) -> None:
    for name in manifest.planners:
        if name not in PLANNERS:
            raise CosimError(f"{where}: planners: {name!r} is not a built-in planner "
                             f"({', '.join(PLANNERS)})")
    for robot in manifest.robots:
        if robot not in ROBOTS:
            raise CosimError(f"{where}: robots: {robot!r} is not a robot model "
                             f"({', '.join(ROBOTS)})")
    if not manifest.runs:
        raise CosimError(f"{where}: runs: a study needs at least one [[runs]] command")
    named = [f for run in manifest.runs for f in run.writes]
    named += [t.csv for t in manifest.tables] + [f.file for f in manifest.figures]
    for name in named:
        if not (folder / name).is_file():
            raise CosimError(f"{where}: {name!r} is named but not in {folder}")


def _number(text: str, scale: float, digits: int) -> str:
    """A CSV cell as the page shows it: numbers scaled and fixed to ``digits`` decimals
    (a count, unscaled, as written), an empty cell as a dash, anything else as written."""
    if text == "":
        return MISSING
    if scale == 1 and re.fullmatch(r"-?\d+", text):
        return text
    try:
        value = float(text)
    except ValueError:
        return text
    if not math.isfinite(value):
        return text
    shown = f"{value * scale:.{digits}f}"
    return "0" + shown[2:] if shown.startswith("-0") and float(shown) == 0 else shown


def _read_csv(path: Path, table: Table) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    header = set(rows[0]) if rows else set()
    wanted = (*table.rows, *table.columns, *(k for k, _ in table.where), *table.fields)
    if table.columns:
        wanted = (*wanted, table.value)
    for key in wanted:
        if key not in header:
            raise CosimError(f"{path.name}: table {table.title!r}: no column {key!r} "
                             f"(columns: {', '.join(sorted(header))})")
    return [r for r in rows if all(_same(r[k], v) for k, v in table.where)]


def _same(cell: str, wanted: str) -> bool:
    if cell == wanted:
        return True
    try:
        return float(cell) == float(wanted)
    except ValueError:
        return False


def _mean(values: list[str]) -> str:
    """One cell's value: the row's own text, or the mean of several (floats summed in
    the CSV's order, so the same file gives the same digits)."""
    if len(values) == 1:
        return values[0]
    try:
        return repr(math.fsum(float(v) for v in values) / len(values))
    except ValueError:
        raise CosimError(f"cannot average {values!r}: not numbers") from None


def _markdown(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in body]


def _pivot(rows: list[dict[str, str]], table: Table) -> list[str]:
    """``rows`` x ``columns`` -> ``value``, keys in their first CSV appearance."""
    def key(r: dict[str, str], names: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(r[n] for n in names)

    row_keys = list(dict.fromkeys(key(r, table.rows) for r in rows))
    col_keys = list(dict.fromkeys(key(r, table.columns) for r in rows))
    grouped: dict[tuple[tuple[str, ...], tuple[str, ...]], list[str]] = {}
    for r in rows:
        cell = (key(r, table.rows), key(r, table.columns))
        if cell in grouped and not table.mean:
            at = dict(zip(table.rows + table.columns, cell[0] + cell[1], strict=True))
            raise CosimError(f"{table.csv}: table {table.title!r}: several rows at {at}; "
                             "narrow it with `where`, or average them with `mean = true`")
        grouped.setdefault(cell, []).append(r[table.value])
    cells = {cell: _number(_mean(values), table.scale, table.digits)
             for cell, values in grouped.items()}
    header = [table.row_title or " / ".join(table.rows)]
    header += [table.column_format.format(" / ".join(c)) for c in col_keys]
    body = [[" / ".join(rk)] + [cells.get((rk, ck), MISSING) for ck in col_keys]
            for rk in row_keys]
    return _markdown(header, body)


def render_table(folder: Path, table: Table) -> list[str]:
    rows = _read_csv(folder / table.csv, table)
    if table.columns:
        lines = _pivot(rows, table)
    else:
        names = table.fields or tuple(rows[0]) if rows else table.fields
        body = [[_number(r[n], table.scale, table.digits) if n not in table.rows else r[n]
                 for n in names] for r in rows]
        lines = _markdown(names, body)
    out = [f"### {table.title}", ""] + lines + ["", f"From [{table.csv}]({table.csv})."]
    return out + (["", table.note] if table.note else [])


def render_study(folder: Path, manifest: Manifest) -> str:
    """The study's page, the same bytes for the same files."""
    lines = [f"# {manifest.title}", "", manifest.summary.strip(), ""]
    lines += _markdown(["", ""], [
        ["commit", f"`{manifest.commit}`"], ["seeds", manifest.seeds],
        ["planners", ", ".join(f"`{p}`" for p in manifest.planners) or MISSING],
        ["robots", ", ".join(f"`{r}`" for r in manifest.robots) or MISSING]])
    lines += ["", "## Reproduce", ""]
    for run in manifest.runs:
        lines += ["```bash", run.command.strip(), "```", ""]
        writes = ", ".join(f"[{f}]({f})" for f in run.writes)
        lines += [f"Writes {writes}." if writes else "Writes nothing kept here."]
        if run.commit and run.commit != manifest.commit:
            lines[-1] += f" Run at commit `{run.commit}`."
        lines += ["", run.note.strip(), ""] if run.note else [""]
    if manifest.tables or manifest.figures:
        lines += ["## Results", ""]
    for figure in manifest.figures:
        lines += [f"![{figure.caption}]({figure.file})", "", f"*{figure.caption}*", ""]
    for table in manifest.tables:
        lines += render_table(folder, table) + [""]
    if manifest.notes:
        lines += ["## Reading", ""]
        for note in manifest.notes:
            lines += [note.strip(), ""]
    files = sorted(p.name for p in folder.iterdir() if p.is_file() and p.name != PAGE)
    lines += ["## Files", ""] + [f"- [{name}]({name})" for name in files]
    return "\n".join(lines) + "\n"


def studies_in(root: Path) -> list[Path]:
    """``root`` itself when it is a study, else its study subfolders, sorted by name."""
    if (root / MANIFEST).is_file():
        return [root]
    if not root.is_dir():
        raise CosimError(f"{root}: not a folder")
    found = sorted(p for p in root.iterdir() if (p / MANIFEST).is_file())
    if not found:
        load_manifest(root)  # raises the one-line "no manifest" error
    return found


def render_index(studies: Sequence[tuple[str, Manifest]]) -> str:
    """The results' front page: one line per study, its title linked, its summary."""
    lines = ["# Results", "",
             "Every study below is a folder with its manifest (the commands, seeds and "
             "commit that produced it), its CSVs and figures; its page is generated from "
             "them by `cosim report docs/results`.", ""]
    for name, manifest in studies:
        first = manifest.summary.strip().split("\n\n")[0].replace("\n", " ")
        lines += [f"- [{manifest.title}]({name}/{PAGE}): {_relink(first, name)}"]
    return "\n".join(lines) + "\n"


def _relink(text: str, folder: str) -> str:
    """A study's prose as seen from the folder above it: its relative links re-rooted."""
    def move(match: re.Match[str]) -> str:
        target = match.group(1)
        if "://" in target or target.startswith("#"):
            return match.group(0)
        return f"]({posixpath.normpath(posixpath.join(folder, target))})"

    return re.sub(r"\]\(([^)\s]+)\)", move, text)


def _pages(root: Path) -> dict[Path, str]:
    """Every page ``root`` generates, keyed by its path relative to ``root``."""
    folders = studies_in(root)
    loaded = [(folder, load_manifest(folder)) for folder in folders]
    if folders == [root]:
        return {Path(PAGE): render_study(root, loaded[0][1])}
    pages = {Path(f.name) / PAGE: render_study(f, m) for f, m in loaded}
    pages[Path(PAGE)] = render_index([(f.name, m) for f, m in loaded])
    return pages


def report(root: Path, out: Path | None = None) -> list[Path]:
    """Write the pages of ``root`` (a study, or a folder of studies) under ``out``
    (default: in place); the paths written, sorted."""
    written = []
    for rel, text in sorted(_pages(root).items()):
        target = (out or root) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(text.encode("utf-8"))
        written.append(target)
    return written


def stale_pages(root: Path) -> list[Path]:
    """The pages under ``root`` that differ from what their files generate."""
    return [root / rel for rel, text in sorted(_pages(root).items())
            if not (root / rel).is_file() or (root / rel).read_bytes() != text.encode()]
