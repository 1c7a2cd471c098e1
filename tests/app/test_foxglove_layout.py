"""The shipped Foxglove layout is the one the code builds, and shows only recorded topics."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarmpaint.app.recordings.layout import layout_json
from swarmpaint.app.recordings.messages import CHANNELS
from swarmpaint.app.recordings.writer import TOPIC_LOG, TOPIC_SCENE

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"


def _panels(node: Any) -> list[dict[str, Any]]:
    if node.get("type") == "panel":
        return [node]
    return [p for item in node.get("items", []) for p in _panels(item["content"])]


def test_the_shipped_layout_is_the_built_one() -> None:
    assert LAYOUT.read_text(encoding="utf-8") == layout_json(), (
        "regenerate it: python -m swarmpaint.app.recordings.layout docs/foxglove-layout.json"
    )


def test_the_layout_has_a_3d_panel_a_separation_plot_and_the_commands() -> None:
    panels = _panels(json.loads(LAYOUT.read_text(encoding="utf-8"))["content"])
    by_type: dict[str, list[dict[str, Any]]] = {}
    for panel in panels:
        by_type.setdefault(panel["panelType"], []).append(panel)
    assert list(by_type["ThreeDee"][0]["config"]["topics"]) == [TOPIC_SCENE]
    plotted = [s["value"] for p in by_type["Plot"] for s in p["config"]["paths"]]
    assert "/swarmpaint/fleet.min_separation_m" in plotted
    for path in plotted:
        topic, field = path.split(".", 1)
        assert field in CHANNELS[topic].properties
    assert by_type["RawMessages"][0]["config"]["topicPath"] == "/swarmpaint/commands"
    assert by_type["Log"][0]["config"]["topicToRender"] == TOPIC_LOG
