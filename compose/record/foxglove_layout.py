"""The Foxglove layout shipped in compose/foxglove/: the 3D scene and the run's plots.

Built with foxglove-sdk's layout types, so it stays valid for the SDK's app version;
``python -m compose.record.foxglove_layout`` rewrites compose/foxglove/cosim-layout.json (a
test checks the file is this function's output). Foxglove app: Layouts -> Import.
"""

from __future__ import annotations

import sys
from pathlib import Path

import foxglove.layouts as fl

__all__ = ["LAYOUT_FILE", "PLOTTED", "build_layout"]

LAYOUT_FILE = Path(__file__).parents[1] / "foxglove" / "cosim-layout.json"
PLOTTED = (("/ugv/plan.case", "case (1-6; 0 none, -1 failsafe stop)"),
           ("/metrics.min_separation", "nearest obstacle gap (m)"),
           ("/metrics.track_latency", "track latency (s)"),
           ("/metrics.goal_distance", "distance to waypoint (m)"))
"""Message paths on the plots: topic, field."""
SCENES = ("/world/scene", "/world/collisions", "/uav/tracks", "/ugv/plan/scene")


def _plot(path: str, label: str) -> fl.SplitItem:
    return fl.SplitItem(content=fl.PlotPanel(title=label, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path, label=label, timestamp_method="receiveTime")],
        show_legend=True, x_axis_val="timestamp")))


def build_layout() -> str:
    """The layout as JSON text."""
    topics: dict[str, fl.BaseRendererTopicSettings] = {
        t: fl.BaseRendererSceneUpdateTopicSettings(visible=True) for t in SCENES}
    topics["/ugv/path"] = fl.BaseRendererPosesTopicSettings(visible=True)
    scene = fl.ThreeDeePanel(title="co-simulation (map: ENU, data in ned)",
                             config=fl.ThreeDeeConfig(follow_tf="map", fixed_frame="map",
                                                      follow_mode="follow-none",
                                                      topics=topics))
    plots = fl.SplitContainer(direction="column", items=[_plot(p, lab) for p, lab in PLOTTED])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=scene), fl.SplitItem(proportion=1, content=plots)]))
    return layout.to_json() + "\n"


if __name__ == "__main__":
    LAYOUT_FILE.write_text(build_layout())
    sys.exit(0)
