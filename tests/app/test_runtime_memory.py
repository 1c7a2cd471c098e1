"""A live run keeps bounded memory: what it holds for the report is capped by count, however long
it runs (the soak benchmark's script: the whole pipeline, hand input, simulated clock)."""

from __future__ import annotations

import json

import pytest

from swarmpaint.app.runtime import Runtime
from swarmpaint.config import Config
from swarmpaint.experiments import bench_soak
from swarmpaint.experiments.bench_soak import LoopedFrames, retained_caps, retained_counts, soak
from swarmpaint.experiments.report import trace_capacity

MINUTES = 2.2
"""Two rounds of the script (the second lands at 128 s)."""


@pytest.fixture(scope="module")
def two_minutes() -> tuple[dict, object]:
    return soak(Config(), MINUTES, Runtime, sample_minutes=0.5)


def test_what_a_long_run_keeps_is_capped_by_count(two_minutes) -> None:
    figures, result = two_minutes
    ticks = figures["ticks"]
    assert ticks == 6600
    counts = retained_counts(result)
    caps = retained_caps(Config())
    assert counts.keys() == caps.keys()
    for name, count in counts.items():
        assert count <= caps[name], name
    # 6600 ticks went through a trace that holds 4096: it kept every 2nd tick
    assert counts["trace_ticks"] == 3300
    record = result.recorder.finish()
    assert record.stride == 2
    assert len(record.time_s) == 3300 + 1  # and the last tick
    # ...while the figures cover every tick
    assert result.recorder.stats.ticks == ticks


def test_the_soak_drives_the_real_session_with_the_hand(two_minutes) -> None:
    figures, result = two_minutes
    names = [c.name for c in result.session.commands]
    one_round = [
        "take_off", "draw_mode", "clear_path", "pen_down", "pen_up", "fly_path",
        "formation_mode", "triangle", "follow", "freeze", "back", "land",
    ]  # fmt: skip
    assert names[:12] == one_round
    assert names[12:24] == one_round  # the second round does the same
    assert figures["rounds"] == 1
    assert figures["dropped_frames"] == 2  # one degenerate frame per round started
    assert result.session.refusals == 0
    assert figures["frames"] == result.frames
    assert figures["snapshots"] == pytest.approx(MINUTES * 60 * bench_soak.PUBLISH_HZ, abs=1)
    json.dumps(figures, allow_nan=False)


def test_memory_is_sampled_at_each_interval(two_minutes) -> None:
    figures, _ = two_minutes
    assert [s["sim_minutes"] for s in figures["samples"]] == [0.5, 1.0, 1.5, 2.0]
    assert all(s["rss_mb"] > 0 and s["python_blocks"] > 0 for s in figures["samples"])
    assert figures["rss_growth_pct"] is not None
    assert figures["traced_growth_pct"] is None  # tracemalloc was off
    text = bench_soak.format_text(figures)
    assert "p99" in text
    assert "trace_ticks 3300 / 4096" in text


def test_the_looped_feed_plays_on_with_its_gap() -> None:
    frames = bench_soak.soak_round()
    feed = LoopedFrames(frames, gap_s=6.0, start_s=0.5)
    first = feed.poll(0.5)
    assert [f.timestamp_s for f in first] == [0.5]
    everything = feed.poll(0.5 + 2 * feed.round_s)
    assert feed.rounds == 2
    assert len(everything) == 2 * len(frames)  # the first frame of round 3 is due next
    assert feed.round_s == pytest.approx(frames[-1].timestamp_s + 6.0)
    assert not feed.exhausted


def test_the_trace_capacity_is_independent_of_the_run_length() -> None:
    assert trace_capacity(3) == retained_caps(Config())["trace_ticks"]
