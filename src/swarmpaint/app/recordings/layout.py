"""The Foxglove layout shipped as ``docs/foxglove-layout.json``, built with ``foxglove-sdk``.

Three columns: the 3D scene (``/swarmpaint/scene`` in frame ``world``, camera behind the
operator); plots of the minimum separation against the safety distance, the fleet phase and the
gesture confidence; the command log (``/swarmpaint/log``) above the raw command messages
(``/swarmpaint/commands``). The same layout serves a live session (``--foxglove``) and an MCAP
recording. Regenerate the file with ``python -m swarmpaint.app.recordings.layout FILE``.
"""

from __future__ import annotations

import json
import sys

import foxglove.layouts as fl

from swarmpaint.app.recordings.messages import (
    PHASES,
    TOPIC_COMMANDS,
    TOPIC_FLEET,
    TOPIC_GESTURES,
)
from swarmpaint.app.recordings.views import FRAME_ID
from swarmpaint.app.recordings.writer import TOPIC_LOG, TOPIC_SCENE
from swarmpaint.files import write_text


def _plot(title: str, series: list[tuple[str, str]], y_min: float | None = None) -> fl.PlotPanel:
    paths = [fl.PlotSeries(value=value, label=label) for value, label in series]
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=paths, min_y_value=y_min))


def layout() -> fl.Layout:
    """The layout (module docstring)."""
    scene = fl.ThreeDeePanel(
        title="Swarm",
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME_ID,
            topics={TOPIC_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
            camera_state=fl.ThreeDeeCameraState(
                distance=6.0, perspective=True, phi=60.0, target=(0.0, 0.0, 1.0), theta_offset=0.0
            ),
        ),
    )
    plots = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                content=_plot(
                    "Minimum separation [m]",
                    [(f"{TOPIC_FLEET}.min_separation_m", "min separation")],
                    y_min=0.0,
                )
            ),
            fl.SplitItem(
                content=_plot(
                    f"Fleet phase ({', '.join(f'{i} {p}' for i, p in enumerate(PHASES))})",
                    [
                        (f"{TOPIC_FLEET}.phase_index", "phase"),
                        (f"{TOPIC_FLEET}.n_airborne", "airborne"),
                    ],
                )
            ),
            fl.SplitItem(
                content=_plot(
                    "Gesture confidence",
                    [(f"{TOPIC_GESTURES}.confidence", "confidence")],
                    y_min=0.0,
                )
            ),
        ],
    )
    commands = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                content=fl.LogPanel(
                    title="Commands", config=fl.LogConfig(topic_to_render=TOPIC_LOG)
                )
            ),
            fl.SplitItem(
                content=fl.RawMessagesPanel(
                    title="Command messages",
                    config=fl.RawMessagesConfig(topic_path=TOPIC_COMMANDS),
                )
            ),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=2, content=scene),
                fl.SplitItem(proportion=1, content=plots),
                fl.SplitItem(proportion=1, content=commands),
            ],
        )
    )


def layout_json() -> str:
    """The layout as the indented JSON of ``docs/foxglove-layout.json``."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    write_text(sys.argv[1], layout_json(), "Foxglove layout")
