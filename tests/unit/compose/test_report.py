"""cosim report: every shipped results page is what its manifest and CSVs generate, byte
for byte, and a folder that is not a study is one line and exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from compose.cli.main import main

RESULTS = Path(__file__).resolve().parents[3] / "docs" / "results"

MANIFEST = """
title = "A small study"
summary = "What it is, in words."
commit = "0123456789abcdef0123456789abcdef01234567"
seeds = "1-3"
planners = ["paper"]
robots = ["kinematic"]

[[runs]]
command = "cosim sweep compose/scenarios/paper.toml --obstacles 1-2 --trials 3 --out out"
writes = ["summary.csv"]

[[tables]]
title = "Success (%)"
csv = "summary.csv"
rows = ["planner.name"]
columns = ["obstacles.count"]
scale = 100
"""
SUMMARY = "obstacles.count,planner.name,success\n1,paper,0.6667\n2,paper,0.3333\n1,vo,1\n"


def _study(folder: Path, manifest: str = MANIFEST, summary: str = SUMMARY) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "manifest.toml").write_text(manifest, encoding="utf-8")
    (folder / "summary.csv").write_text(summary, encoding="utf-8")
    return folder


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("cosim report: error: ")
    return err[0]


def test_every_shipped_page_regenerates_byte_for_byte(tmp_path: Path) -> None:
    studies = sorted(p.parent.name for p in RESULTS.glob("*/manifest.toml"))
    assert len(studies) >= 10
    assert main(["report", str(RESULTS), "--out", str(tmp_path)]) == 0
    pages = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("index.md"))
    assert pages == sorted([Path("index.md")] + [Path(s) / "index.md" for s in studies])
    for page in pages:
        assert (tmp_path / page).read_bytes() == (RESULTS / page).read_bytes(), (
            f"{page} is stale: run `cosim report docs/results`")


def test_a_pivot_shows_the_csv_numbers_in_its_order(tmp_path: Path) -> None:
    study = _study(tmp_path / "small")
    assert main(["report", str(study)]) == 0
    page = (study / "index.md").read_text(encoding="utf-8")
    assert ("| planner.name | 1 | 2 |\n|---|---|---|\n"
            "| paper | 66.7 | 33.3 |\n| vo | 100.0 | – |") in page
    assert "`0123456789abcdef0123456789abcdef01234567`" in page
    assert "```bash\ncosim sweep compose/scenarios/paper.toml --obstacles 1-2" in page


def test_check_names_a_page_its_csv_no_longer_gives(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _study(tmp_path / "small")
    assert main(["report", str(study)]) == 0
    assert main(["report", str(study), "--check"]) == 0
    (study / "summary.csv").write_text(SUMMARY.replace("0.6667", "0.7"), encoding="utf-8")
    capsys.readouterr()
    assert main(["report", str(study), "--check"]) == 2
    assert str(study / "index.md") in _one_line(capsys)


def test_a_folder_without_a_manifest_is_one_line_and_exit_2(tmp_path: Path) -> None:
    (tmp_path / "loose.csv").write_text(SUMMARY, encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "compose.cli.main", "report", str(tmp_path)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"cosim report: error: {tmp_path}: no manifest.toml (a study "
                                   "folder holds one, or a folder of studies holds one per "
                                   "subfolder)")
    assert not (tmp_path / "index.md").exists()


@pytest.mark.parametrize(("change", "says"), [
    (("robots = [\"kinematic\"]", "robots = [\"kinematic\"]\ncolour = \"red\""),
     "colour: unknown key"),
    (("planners = [\"paper\"]", "planners = [\"papr\"]"), "'papr' is not a built-in planner"),
    (("robots = [\"kinematic\"]", "robots = [\"tank\"]"), "'tank' is not a robot model"),
    (("columns = [\"obstacles.count\"]", "columns = [\"obstacles\"]"), "no column 'obstacles'"),
    (("writes = [\"summary.csv\"]", "writes = [\"fig.png\"]"), "'fig.png' is named but not in"),
    (("commit = \"0123456789abcdef0123456789abcdef01234567\"\n", ""),
     "missing required key 'commit'"),
])
def test_a_bad_manifest_is_one_line_naming_what(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        change: tuple[str, str], says: str) -> None:
    study = _study(tmp_path / "bad", MANIFEST.replace(*change))
    assert main(["report", str(study)]) == 2
    assert says in _one_line(capsys)
    assert not (study / "index.md").exists()


def test_rows_sharing_a_cell_are_refused_unless_averaged(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Dropping ``planner.name`` from the rows puts paper and vo at 1 obstacle in one cell."""
    by_count = MANIFEST.replace('rows = ["planner.name"]', 'rows = ["n"]')
    summary = SUMMARY.replace("obstacles.count,", "n,obstacles.count,").replace("\n1,", "\n3,1,")
    summary = summary.replace("\n2,", "\n3,2,")
    study = _study(tmp_path / "shared", by_count, summary)
    assert main(["report", str(study)]) == 2
    assert "several rows at {'n': '3', 'obstacles.count': '1'}" in _one_line(capsys)
    _study(study, by_count + "mean = true\n", summary)
    assert main(["report", str(study)]) == 0
    assert "| 3 | 83.3 | 33.3 |" in (study / "index.md").read_text(encoding="utf-8")
