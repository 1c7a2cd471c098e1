"""The live Foxglove view and a killed recording, with a real WebSocket client and real processes.

The client speaks Foxglove's WebSocket protocol (subprotocol ``foxglove.sdk.v1``): the server
advertises its channels in JSON, the client subscribes, and each message arrives as a binary
frame: opcode 1, subscription id (uint32), log time (uint64 ns), payload.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

from swarmpaint.app.recordings.messages import CHANNELS, TOPIC_COMMANDS, TOPIC_FLEET
from swarmpaint.app.recordings.reader import read_session
from swarmpaint.app.recordings.recorder import SessionRecorder
from swarmpaint.app.recordings.replay import compare, from_landmarks, replay_config, rerun
from swarmpaint.app.recordings.writer import (
    FLUSH_S,
    TOPIC_LOG,
    TOPIC_SCENE,
    LiveOptions,
    SessionWriter,
)
from swarmpaint.config import Config
from swarmpaint.errors import OutputError
from swarmpaint.experiments.make_demo_recording import bundled_demo_path
from swarmpaint.files import PARTIAL_SUFFIX
from swarmpaint.vehicles.clock import SimClock

SUBPROTOCOL = Subprotocol("foxglove.sdk.v1")
TIMEOUT_S = 60.0
"""Longest wait for one WebSocket message or one line of output (a hang fails, never a pass)."""


@contextmanager
def foxglove_client(url: str) -> Iterator[ClientConnection]:
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=TIMEOUT_S) as ws:
        yield ws


def advertised(ws: ClientConnection, topics: set[str]) -> dict[str, dict[str, Any]]:
    """The advertised channels by topic, read until every topic of ``topics`` was advertised."""
    channels: dict[str, dict[str, Any]] = {}
    while not topics <= set(channels):
        message = ws.recv(timeout=TIMEOUT_S)
        if isinstance(message, str):
            op = json.loads(message)
            if op.get("op") == "advertise":
                channels.update({c["topic"]: c for c in op["channels"]})
    return channels


def subscribe(ws: ClientConnection, channels: dict[str, dict[str, Any]], topics: list[str]) -> None:
    subscriptions = [{"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)]
    ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))


def message_data(frame: bytes) -> tuple[int, int, bytes]:
    """``(subscription id, log time ns, payload)`` of a binary message-data frame."""
    assert frame[0] == 1
    sub, t_ns = struct.unpack_from("<IQ", frame, 1)
    return sub, t_ns, frame[13:]


def test_the_live_server_advertises_every_channel_and_streams_the_scene_and_plots() -> None:
    cfg = Config()
    recording = from_landmarks(bundled_demo_path(), cfg)
    writer = SessionWriter(cfg, live=LiveOptions(port=0)).open()
    try:
        assert writer.url is not None
        assert writer.url.startswith("ws://127.0.0.1:")
        with foxglove_client(writer.url) as ws:
            channels = advertised(ws, {*CHANNELS, TOPIC_SCENE, TOPIC_LOG})
            assert channels[TOPIC_SCENE]["schemaName"] == "foxglove.SceneUpdate"
            assert channels[TOPIC_LOG]["schemaName"] == "foxglove.Log"
            assert channels[TOPIC_FLEET]["schemaName"] == "swarmpaint.FleetState"
            assert channels[TOPIC_FLEET]["encoding"] == "json"
            topics = [TOPIC_FLEET, TOPIC_SCENE, TOPIC_COMMANDS]
            subscribe(ws, channels, topics)
            received = _collect(ws, topics, writer, recording, cfg)
    finally:
        writer.close()
    fleet = [json.loads(p) for _, p in received[TOPIC_FLEET]]
    assert fleet[-1]["phase"] == "landed"
    assert max(f["n_airborne"] for f in fleet) == cfg.swarm.n_drones
    assert all(f["min_separation_m"] is None or f["min_separation_m"] > 0.3 for f in fleet)
    assert [json.loads(p)["name"] for _, p in received[TOPIC_COMMANDS]][-1] == "land"
    scenes = received[TOPIC_SCENE]
    assert len(scenes) >= 10
    for name in (b"zone", b"drones", b"trails", b"targets", b"path", b"hand"):
        assert name in scenes[-1][1]
    times = [t for t, _ in received[TOPIC_FLEET]]
    assert times == sorted(times)


def _collect(
    ws: ClientConnection, topics: list[str], writer: SessionWriter, recording: Any, cfg: Config
) -> dict[str, list[tuple[int, bytes]]]:
    """Run the session into ``writer`` while a thread reads the client's messages until the
    last fleet state of the run has arrived."""
    received: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    done = threading.Event()
    last_ns: list[int] = []

    def read() -> None:
        while not (
            last_ns and received[TOPIC_FLEET] and received[TOPIC_FLEET][-1][0] >= last_ns[0]
        ):
            try:
                frame = ws.recv(timeout=TIMEOUT_S)
            except (TimeoutError, ConnectionClosed):
                break
            if isinstance(frame, bytes):
                sub, t_ns, payload = message_data(frame)
                received[topics[sub]].append((t_ns, payload))
        done.set()

    reader = threading.Thread(target=read)
    reader.start()
    run = rerun(recording, cfg, SimClock(), listeners=(SessionRecorder(writer),))
    last_ns.append(writer.log_time_ns(run.result.duration_s - 1.0 / cfg.swarm.control_rate_hz))
    assert done.wait(TIMEOUT_S)
    reader.join()
    return received


def _start_demo(tmp_path: Path, record: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "swarmpaint.app.cli", "demo", "--no-browser", "--port", "0"]
    command += ["--record", str(record), "--foxglove", "--foxglove-port", "0"]
    return subprocess.Popen(
        command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def _foxglove_url(process: subprocess.Popen[str]) -> str:
    assert process.stdout is not None
    for line in process.stdout:
        found = re.search(r"ws://127\.0\.0\.1:\d+", line)
        if found:
            return found.group(0)
    pytest.fail(f"the demo printed no Foxglove address (exit {process.wait()})")


def test_a_killed_demo_leaves_a_recording_that_replays_up_to_a_second_before_the_kill(
    tmp_path: Path,
) -> None:
    record = tmp_path / "session.mcap"
    partial = record.with_name(record.name + PARTIAL_SUFFIX)
    process = _start_demo(tmp_path, record)
    try:
        with foxglove_client(_foxglove_url(process)) as ws:
            channels = advertised(ws, {TOPIC_FLEET})
            subscribe(ws, channels, [TOPIC_FLEET])
            reached_s = 0.0
            while reached_s < 8.5 or partial.stat().st_size < 100_000:  # the file has grown
                frame = ws.recv(timeout=TIMEOUT_S)
                if isinstance(frame, bytes):
                    reached_s = json.loads(message_data(frame)[2])["time_s"]
            process.send_signal(signal.SIGKILL)
            process.wait(timeout=TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert not record.exists()
    recording = read_session(partial)
    assert recording.truncated
    assert recording.end_s >= reached_s - FLUSH_S - 0.05
    run = rerun(recording, replay_config(recording), SimClock())
    comparison = compare(recording, run)
    assert comparison.commands_match
    assert comparison.phases_match
    assert [c.name for c in comparison.recorded][:2] == ["take_off", "draw_mode"]
    assert comparison.recorded_phases == ["landed", "taking_off", "hovering"]
    assert run.result.frames == len(recording.of("/swarmpaint/hands"))


def test_a_live_run_stopped_by_sigterm_names_its_recording_and_it_replays(
    tmp_path: Path, fixtures_dir: Path
) -> None:
    """``run --camera VIDEO --record FILE.mcap``: real MediaPipe tracking of a real hand video."""
    video = fixtures_dir / "video" / "asl_hand.25fps.mp4"
    record = tmp_path / "live.mcap"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "swarmpaint.app.cli", "run", "--camera", str(video)]
    command += ["--no-browser", "--port", "0", "--record", str(record)]
    process = subprocess.Popen(
        command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: list[str] = []
    try:
        assert process.stdout is not None
        for line in process.stdout:
            lines.append(line)
            ended = re.search(r"video \S+ ended after (\d+) frames", line)
            if ended:
                tracked = int(ended.group(1))
                process.send_signal(signal.SIGTERM)
                break
        lines += process.stdout.readlines()
        assert process.wait(timeout=TIMEOUT_S) == 0, "".join(lines)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert any(f"to {record}" in line for line in lines), "".join(lines)
    assert not record.with_name(record.name + PARTIAL_SUFFIX).exists()
    recording = read_session(record)
    assert not recording.truncated
    assert recording.meta["source"] == "camera"
    hands = recording.of("/swarmpaint/hands")
    assert 0 < len(hands) <= tracked
    assert sum(1 for h in hands if h.frame.hands) > len(hands) // 2
    assert recording.counts["/swarmpaint/gestures"] == len(hands)
    run = rerun(recording, replay_config(recording), SimClock())
    comparison = compare(recording, run)
    assert comparison.commands_match
    assert comparison.phases_match
    assert run.result.frames == len(hands)


def test_a_taken_foxglove_port_is_one_clear_error() -> None:
    first = SessionWriter(Config(), live=LiveOptions(port=0)).open()
    try:
        port = first.server.port
        with pytest.raises(
            OutputError, match=f"cannot serve Foxglove on 127.0.0.1:{port}.*another"
        ):
            SessionWriter(Config(), live=LiveOptions(port=port)).open()
    finally:
        first.close()
