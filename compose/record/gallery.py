"""The built-in scenarios: what each is for, and a gallery page with a thumbnail each.

A scenario's purpose is the first sentence of the comment block at the top of its TOML
file (punctuation inside parentheses does not end it), so the files stay the one place
where a scenario is described. Thumbnails are the episode picture (compose.record.plot) of one
in-process episode with the scenario's own seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from protocol.scenario import Scenario, load_scenario

__all__ = ["Entry", "builtin", "purpose_of", "write_gallery"]


@dataclass(frozen=True, slots=True)
class Entry:
    """One scenario file, loaded, with its purpose."""

    path: Path
    scenario: Scenario
    purpose: str

    def facts(self) -> str:
        s = self.scenario
        from protocol.fleet import is_fleet

        if is_fleet(s):
            from compose.run.fleet_plot import fleet_facts

            return fleet_facts(s)
        return (f"{s.map.width:g} x {s.map.height:g} m, {len(s.waypoints)} waypoint"
                f"{'s' if len(s.waypoints) > 1 else ''}, {s.obstacles.count} obstacles "
                f"(V {s.obstacles.max_speed:g} m/s), {s.ugv.model} UGV, UAV {s.uav.mode}, "
                f"{s.sensor.perception} perception")


def purpose_of(text: str) -> str:
    """The first sentence of the leading ``#`` comment block (ends at ". " or ":")."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    block = " ".join(lines) + " "
    depth = 0
    for i, ch in enumerate(block):
        depth += (ch == "(") - (ch == ")")
        if depth == 0 and (ch == ":" or (ch == "." and block[i + 1] == " ")):
            return block[:i].strip()
    return block.strip()


def builtin() -> list[Entry]:
    """Every scenario shipped in compose/scenarios, by name."""
    folder = Path(str(resources.files("compose") / "scenarios"))
    entries = [Entry(p, load_scenario(p), purpose_of(p.read_text()))
               for p in sorted(folder.glob("*.toml"))]
    return sorted(entries, key=lambda e: e.scenario.name)


def _thumbnail(entry: Entry, out: Path) -> str:
    """Run the episode and draw it; return its outcome line."""
    import matplotlib.pyplot as plt

    from compose.record.plot import episode_figure
    from compose.run.inprocess import run_episode

    s = entry.scenario
    from protocol.fleet import is_fleet

    if is_fleet(s):
        from compose.run.fleet_plot import fleet_thumbnail

        return fleet_thumbnail(s, out)
    result = run_episode(s, record=True)
    rec = result.recording
    assert rec is not None
    tracks = rec.tracks if s.sensor.perception == "tracker" else ()
    fig = episode_figure(s, rec.truths, rec.events, rec.plans, tracks,
                         title=f"{s.name} seed {s.seed}: {result.outcome} at {result.time:.1f} s",
                         legend=False, maps=rec.maps)
    fig.savefig(out, dpi=70)
    plt.close(fig)
    return f"{result.outcome} at {result.time:.1f} s, closest gap {result.min_separation:.2f} m"


def write_gallery(docs: Path) -> Path:
    """``docs/scenarios.md`` and ``docs/scenarios/<name>.png``; returns the page."""
    images = docs / "scenarios"
    images.mkdir(parents=True, exist_ok=True)
    lines = ["# Scenarios", "",
             "The scenarios shipped in `compose/scenarios/` (`cosim scenarios` lists them). "
             "Each thumbnail is one in-process episode with the scenario's own seed, drawn "
             "by `cosim scenarios --gallery docs` (which wrote this page): dots coloured by "
             "time (the colour bar), dashed outlines where the obstacles were at the closest "
             "approach and a red line for the gap, the UAV's footprint dotted, static "
             "terrain filled grey, the drone's map (where the scenario surveys) as red "
             "cells and the global path's waypoints as blue diamonds; "
             "`cosim run ... --plot` draws the same picture with its legend.", ""]
    for entry in builtin():
        name = entry.scenario.name
        outcome = _thumbnail(entry, images / f"{name}.png")
        lines += [f"## {name}", "", f"{entry.purpose}.", "",
                  f"`cosim run compose/scenarios/{entry.path.name} --inprocess --plot "
                  f"{name}.png`: {entry.facts()}; seed {entry.scenario.seed}: {outcome}.", "",
                  f"![{name}](scenarios/{name}.png)", ""]
    page = docs / "scenarios.md"
    page.write_text("\n".join(lines))
    return page
