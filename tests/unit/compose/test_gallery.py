"""``cosim scenarios`` and the gallery page: every shipped scenario, its purpose, its picture."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main
from compose.record.gallery import builtin, purpose_of, write_gallery

DOCS = Path(__file__).resolve().parents[3] / "docs"


def test_purpose_is_the_first_sentence_of_the_leading_comment() -> None:
    text = "# The paper's setting (Sec. III: V = 2): a 10 x 10 m area,\n# one leg.\nname = 'x'\n"
    assert purpose_of(text) == "The paper's setting (Sec. III: V = 2)"
    assert purpose_of("# A crowd of 30, corner to corner. More.\n# x") == (
        "A crowd of 30, corner to corner")
    assert purpose_of("name = 'bare'\n") == ""


def test_at_least_six_scenarios_each_with_a_purpose(capsys: pytest.CaptureFixture[str]) -> None:
    entries = builtin()
    names = {e.scenario.name for e in entries}
    assert {"paper", "patrol", "crossing", "crowd", "corridor", "follow-camera"} <= names
    assert all(len(e.purpose) > 20 for e in entries)
    assert max(e.scenario.obstacles.count for e in entries) >= 20  # the dense crowd
    assert main(["scenarios"]) == 0
    listed = capsys.readouterr().out
    assert all(f"{e.scenario.name} " in listed and e.purpose in listed for e in entries)


def test_the_gallery_page_shows_every_scenario_with_its_thumbnail() -> None:
    page = (DOCS / "scenarios.md").read_text()
    for entry in builtin():
        name = entry.scenario.name
        assert f"![{name}](scenarios/{name}.png)" in page
        assert (DOCS / "scenarios" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_write_gallery_makes_the_page_and_the_pictures(tmp_path: Path) -> None:
    page = write_gallery(tmp_path)
    text = page.read_text()
    assert text.startswith("# Scenarios")
    assert sorted(p.stem for p in (tmp_path / "scenarios").glob("*.png")) == sorted(
        e.scenario.name for e in builtin())
    assert text.count("\n## ") == len(builtin())
