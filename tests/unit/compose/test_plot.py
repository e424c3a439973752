"""Fig. 6 style trajectory pictures of recorded episodes."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
from matplotlib.figure import Figure

from compose.record.plot import plot_episode
from compose.run.inprocess import EpisodeResult, run_episode
from protocol.scenario import Scenario, load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
PATROL = ROOT / "compose" / "scenarios" / "patrol.toml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def recorded(scenario: Scenario) -> EpisodeResult:
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    return result


@pytest.fixture
def kept_figures(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Figure]]:
    """The figures plot_episode draws, kept open so the test can look at them."""
    figures: list[Figure] = []
    monkeypatch.setattr(plt, "close", figures.append)
    yield figures
    monkeypatch.undo()
    for fig in figures:
        plt.close(fig)


def legend_labels(fig: Figure) -> set[str]:
    legend = fig.axes[0].get_legend()
    assert legend is not None
    return {t.get_text() for t in legend.get_texts()}


def test_plot_episode_writes_a_png_sized_to_the_map(tmp_path: Path) -> None:
    scenario = load_scenario(PAPER)
    rec = recorded(scenario).recording
    assert rec is not None
    out = plot_episode(tmp_path / "sub" / "ep.png", scenario, rec.truths, rec.events, rec.plans)
    assert out == tmp_path / "sub" / "ep.png"
    width, height = png_size(out)
    assert width == 840  # 7 in at 120 dpi
    assert height >= width  # a square map plus title and legend
    assert out.stat().st_size > 10_000


def test_plot_episode_with_and_without_tracks(tmp_path: Path,
                                              kept_figures: list[Figure]) -> None:
    scenario = load_scenario(PATROL)
    rec = recorded(scenario).recording
    assert rec is not None
    assert any(tl.tracks for tl in rec.tracks)
    bare = plot_episode(tmp_path / "bare.png", scenario, rec.truths, rec.events, rec.plans)
    tracked = plot_episode(tmp_path / "tracks.png", scenario, rec.truths, rec.events, rec.plans,
                           rec.tracks)
    assert png_size(bare) == png_size(tracked)
    square = load_scenario(PAPER)
    other = plot_episode(tmp_path / "square.png", square, rec.truths[:1])
    # Same width; the 20 x 12 m yard is 0.4 map-widths less tall than the 10 x 10 m area.
    assert png_size(other)[0] == png_size(bare)[0]
    assert png_size(other)[1] - png_size(bare)[1] == pytest.approx(0.4 * 840, abs=2)
    assert bare.read_bytes() != tracked.read_bytes()
    bare_fig, tracked_fig, _ = kept_figures
    assert "tracks" not in legend_labels(bare_fig)
    assert "tracks" in legend_labels(tracked_fig)
    assert len(tracked_fig.axes[0].patches) > len(bare_fig.axes[0].patches)  # ellipses


def test_plot_episode_marks_a_collision(tmp_path: Path, kept_figures: list[Figure]) -> None:
    scenario = with_overrides(load_scenario(PAPER), {"seed": 1, "obstacles.count": 8,
                                                     "planner.name": "straight"})
    result = recorded(scenario)
    assert result.outcome == "collision"
    rec = result.recording
    assert rec is not None
    plot_episode(tmp_path / "hit.png", scenario, rec.truths, rec.events, rec.plans,
                 title="hit")
    fig, = kept_figures
    assert "collision" in legend_labels(fig)
    assert fig.axes[0].get_title() == "hit"


def test_plot_episode_without_collision_has_no_cross(tmp_path: Path,
                                                     kept_figures: list[Figure]) -> None:
    scenario = with_overrides(load_scenario(PAPER), {"obstacles.count": 0})
    rec = recorded(scenario).recording
    assert rec is not None
    plot_episode(tmp_path / "ok.png", scenario, rec.truths, rec.events, rec.plans)
    fig, = kept_figures
    labels = legend_labels(fig)
    assert "collision" not in labels
    assert {"UGV (per frame)", "waypoints", "start"} <= labels
    assert fig.axes[0].get_title() == f"{scenario.name}\nr_ca 3 m"  # the plans' r_ca


def test_the_picture_has_time_colours_and_the_closest_approach(
        tmp_path: Path, kept_figures: list[Figure]) -> None:
    scenario = load_scenario(PAPER)
    result = recorded(scenario)
    rec = result.recording
    assert rec is not None
    plot_episode(tmp_path / "ep.png", scenario, rec.truths, rec.events, rec.plans)
    fig, = kept_figures
    assert fig.axes[1].get_ylabel() == "time (s)"  # the colour bar
    labels = legend_labels(fig)
    closest = next(label for label in labels if label.startswith("closest gap"))
    # The gap drawn is the episode's minimum separation.
    assert closest.startswith(f"closest gap {result.min_separation:.2f} m")
    assert {"UAV (hovering)", "UGV at closest approach"} <= labels


def _footprint_entries(fig: Figure) -> list[str]:
    legend = fig.axes[0].get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts() if "footprint" in t.get_text()]


def test_the_legend_lists_the_footprint_only_when_it_is_in_the_picture() -> None:
    from compose.record.plot import episode_figure

    # the demo's 8 m disc over the 10 x 10 m map from its centre lies wholly outside it
    wide = with_overrides(load_scenario(PAPER), {"sensor.perception": "tracker"})
    result = recorded(wide)
    assert result.recording is not None
    fig = episode_figure(wide, result.recording.truths)
    assert _footprint_entries(fig) == []
    plt.close(fig)
    narrow = with_overrides(wide, {"sensor.sensing_radius": 4.0,
                                   "planner.params.critical_radius": 3.0})
    fig = episode_figure(narrow, result.recording.truths)
    assert _footprint_entries(fig) == ["UAV footprint at closest approach"]
    plt.close(fig)


def test_a_survey_episode_draws_the_drones_map_and_its_global_path(
        tmp_path: Path, kept_figures: list[Figure]) -> None:
    scenario = with_overrides(load_scenario(PAPER.parent / "terrain-random.toml"),
                              {"obstacles.count": 1})
    rec = recorded(scenario).recording
    assert rec is not None
    assert rec.maps
    plot_episode(tmp_path / "map.png", scenario, rec.truths, rec.events, rec.plans,
                 maps=rec.maps)
    fig, = kept_figures
    labels = legend_labels(fig)
    assert f"drone's map (occupied, v{rec.maps[-1].version})" in labels
    assert {"terrain", "global path"} <= labels
    # the drone's occupied cells as one image over the map, at the map's extent
    image, = fig.axes[0].get_images()
    assert image.get_extent() == [0.0, scenario.map.width, 0.0, scenario.map.height]
    assert image.get_array().shape[:2] == rec.maps[-1].shape[::-1]
