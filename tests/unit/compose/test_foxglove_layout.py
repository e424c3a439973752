"""The shipped Foxglove layout is the builder's output and shows only channels that exist."""

from __future__ import annotations

import json

from compose.record.foxglove_channels import TOPICS
from compose.record.foxglove_layout import LAYOUT_FILE, PLOTTED, SCENES, build_layout


def test_the_shipped_layout_is_current() -> None:
    assert LAYOUT_FILE.read_text() == build_layout(), "run python -m compose.record.foxglove_layout"


def test_the_layout_opens_the_3d_panel_and_plots_existing_fields() -> None:
    layout = json.loads(build_layout())
    scene, plots = (item["content"] for item in layout["content"]["items"])
    assert scene["panelType"] == "ThreeDee"
    assert set(scene["config"]["topics"]) == {*SCENES, "/ugv/path"}
    assert set(scene["config"]["topics"]) <= set(TOPICS)
    paths = [p["config"]["paths"][0]["value"] for p in (i["content"] for i in plots["items"])]
    assert paths == [p for p, _ in PLOTTED]
    for path in paths:
        topic, field = path.rsplit(".", 1)
        schema = json.loads(TOPICS[topic].schema_data)
        assert field in schema["properties"], path
