"""``swarmpaint bench ui`` on a small run: its figures hold together (not how fast they are).

The page runs in its own process. A slow page that acknowledges skips snapshots and stays near
the newest; one that does not works through every snapshot and falls far behind; a burst always
ends with the newest snapshot delivered. Nothing here depends on how fast this machine is.
"""

from __future__ import annotations

import argparse

import pytest

from swarmpaint.ui import bench_ui


@pytest.mark.slow
def test_bench_ui_figures_are_consistent() -> None:
    args = argparse.Namespace(drones=[3, 100], frames=45, page_ms=100.0)
    result = bench_ui.run(args)
    assert [e["n_drones"] for e in result["encode"]] == [3, 100]
    small, large = result["encode"]
    assert small["frame_kb"] < large["frame_kb"]
    # 100 drones: 3 float32 per position and per target and a byte for airborne (about 2.4 kB)
    # instead of their digits in JSON.
    assert large["frame_kb"] < 0.5 * large["json_kb"]
    lat = result["latency"]
    assert 0 < lat["received"] <= lat["published"] == 45
    assert 0 < lat["median_ms"] <= lat["p95_ms"]
    slow, no_acks = result["slow_page"], result["slow_page_no_acks"]
    assert slow["last_received"]
    assert no_acks["last_received"]
    assert slow["received"] < slow["published"]
    # 45 frames of 100 ms each: the page that never acknowledges ends ~30 frames behind.
    assert no_acks["max_frames_behind"] > max(slow["max_frames_behind"], 10)
    burst = result["burst"]
    assert burst["last_received"]
    assert 1 <= burst["received"] <= burst["published"]
    text = bench_ui.format_text(result)
    assert "slow page, acknowledging" in text
    assert "newest delivered: True" in text
