"""The operator screen during a 2000-drone show flown by the scripted hand (``demo --show``).

The bundled ring-star-heart show for 2000 drones runs through the whole pipeline (scripted hand,
classifier, operator session, show fleet, simulator) as fast as the CPU allows and publishes to a
real :class:`OperatorServer`; once the show clock runs, Chromium shows the swarm in its first
keyframe and the test takes a screenshot. Every wait is on a condition of the run or the page.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.config import Config
from swarmpaint.ui.server import OperatorServer

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(900)]

N_DRONES = 2000
SHOW = Path(__file__).parents[2] / "src" / "swarmpaint" / "data" / "shows" / "ring-star-heart.toml"


class ShowWatcher:
    """Passes snapshots to the server; sets ``in_show`` once the show clock has run 2 s, then
    holds the run loop until ``resume`` (the simulation would otherwise starve the browser's
    driver of the interpreter while it takes the screenshot)."""

    def __init__(self, server: OperatorServer) -> None:
        self.server = server
        self.fleets: list[Any] = []
        self.in_show = threading.Event()
        self.resume = threading.Event()
        self.positions: np.ndarray | None = None

    def publish(self, snapshot: dict[str, Any]) -> None:
        self.server.publish(snapshot)
        fleet = self.fleets[0] if self.fleets else None
        t_s = None if fleet is None else fleet.show_time_s
        if t_s is not None and t_s >= 2.0 and not self.in_show.is_set():
            self.positions = np.asarray(snapshot["drones"]["positions_m"], dtype=float)
            self.in_show.set()
            self.resume.wait(300)

    def actions(self) -> list[dict[str, Any]]:
        return self.server.actions()


def test_a_2000_drone_show_is_drawn_on_the_operator_screen(page: Any, artifacts_dir: Path) -> None:
    runtime = pytest.importorskip("swarmpaint.app.runtime")
    show_runs = pytest.importorskip("swarmpaint.app.show_runs")
    demo = pytest.importorskip("swarmpaint.experiments.make_demo_recording")
    clock = pytest.importorskip("swarmpaint.vehicles.clock")
    cfg = Config().replace("swarm", n_drones=N_DRONES)
    plan, cfg = show_runs.load_checked_show(SHOW, cfg, N_DRONES)
    frames = demo.render(show_runs.show_demo_script(plan, cfg))
    make = show_runs.show_fleet_factory(plan)
    stop = threading.Event()
    with OperatorServer(port=0) as server:
        watcher = ShowWatcher(server)

        def factory(c: Config) -> Any:
            fleet = make(c)
            watcher.fleets.append(fleet)
            return fleet

        def run() -> None:
            with factory(cfg) as fleet:
                loop = runtime.Runtime(
                    cfg, fleet, runtime.ScheduledFrames(frames), clock.SimClock(),
                    publisher=watcher, publish_hz=2.0,
                )  # fmt: skip
                loop.run(until=lambda _: stop.is_set())

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        try:
            assert watcher.in_show.wait(600), "the show clock never started"
            # The page opens on the paused run: it draws one snapshot, the newest (software
            # WebGL would otherwise fall far behind drawing 2000 drones at every snapshot).
            page.goto(server.url)
            page.wait_for_function(
                f"window.swarmpaint.dronePositions().length === {N_DRONES} && "
                "window.swarmpaint.lastSnapshot.phase === 'formation'"
            )
            # Software WebGL (SwiftShader) needs tens of seconds for a frame of 2000 drones.
            page.screenshot(path=str(artifacts_dir / "show-2000.png"), timeout=300_000)
        finally:
            stop.set()
            watcher.resume.set()
            thread.join(120)
    assert watcher.positions is not None
    radius = np.linalg.norm(
        watcher.positions[:, :2] - watcher.positions[:, :2].mean(axis=0), axis=1
    )
    # The ring: two circles filled by the even-odd rule leave its middle empty.
    assert radius.min() > 0.4 * radius.max()
