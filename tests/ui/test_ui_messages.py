"""Hostile and careless WebSocket messages against a real uvicorn, and the drawn path sent once.

Every message, whatever its bytes, gets one reply and the connection stays open: binary frames,
integers past Python's digit limit, JSON nested 100 000 deep, oversized messages, paths whose
points are strings or booleans. A hypothesis fuzz feeds random bytes and random JSON to the
message handler, and a shorter one to a live socket.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from swarmpaint.ui.protocol import (
    ACK,
    MAX_MESSAGE_BYTES,
    MAX_PATH_POINTS,
    MAX_REASON_CHARS,
    read_message,
    reply_to,
)
from swarmpaint.ui.server import WS_MAX_FRAME_BYTES, OperatorServer


@pytest.fixture(scope="module")
def server() -> Iterator[OperatorServer]:
    with OperatorServer(port=0) as running:
        yield running


@pytest.fixture
def ws(server: OperatorServer) -> Iterator[ClientConnection]:
    server.actions()
    with connect(
        f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5, max_size=None
    ) as client:
        yield client


def _reply(ws: ClientConnection) -> dict[str, Any]:
    """The next action_result, skipping snapshots and path messages."""
    while True:
        message: dict[str, Any] = read_message(ws.recv(timeout=10))
        if message.get("type") == "action_result":
            return message


def _close_code(ws: ClientConnection) -> int | None:
    """Read until the server closes ``ws``; the close code it sent."""
    try:
        while True:
            ws.recv(timeout=10)
    except ConnectionClosed as closed:
        return None if closed.rcvd is None else closed.rcvd.code


def _still_works(ws: ClientConnection, server: OperatorServer) -> None:
    ws.send(json.dumps({"type": "land"}))
    assert _reply(ws) == {"type": "action_result", "ok": True, "action": "land"}
    assert server.actions() == [{"type": "land"}]


HOSTILE = [
    (b"\x00\xff binary", "binary WebSocket frames"),
    ('{"type": "take_off", "n": ' + "9" * 5000 + "}", "5000 digits"),
    ('{"type": "mouse_path", "points_px": [[' + "1" * 5000 + ", 2, 0], [3, 4, 1]]}", "5000 digits"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"type": "take_off", "x": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
    ('{"type": "mouse_path", "points_px": [["1", "2", "0"], ["3", "4", "1"]]}', "non-numeric"),
    ('{"type": "mouse_path", "points_px": [[true, false, 0], [1, 1, 1]]}', "non-numeric"),
    ('{"type": "mouse_path", "points_px": [[1, 2, 0], [3, 4, null]]}', "non-numeric"),
    ('{"type": "mouse_path", "points_px": [[1e400, 2, 0], [3, 4, 1]]}', "NaN or infinite"),
    ('{"type": ["take_off"]}', "unknown action of type list"),
    ('{"type": "' + "x" * 10_000 + '"}', "unknown action"),
    ("{'type': 'land'}", "not valid JSON"),
    ("", "not valid JSON"),
]


@pytest.mark.parametrize(("message", "needle"), HOSTILE, ids=[n for _, n in HOSTILE])
def test_hostile_messages_get_an_error_reply_and_the_socket_stays_open(
    ws: ClientConnection, server: OperatorServer, message: str | bytes, needle: str
) -> None:
    ws.send(message)
    reply = _reply(ws)
    assert reply["ok"] is False
    assert needle.split(" digits")[0] in reply["reason"]
    assert len(reply["reason"]) <= MAX_REASON_CHARS
    assert server.actions() == []
    _still_works(ws, server)


def test_a_message_over_the_cap_is_refused_with_a_reply(
    ws: ClientConnection, server: OperatorServer
) -> None:
    ws.send('{"type": "land", "pad": "' + "x" * MAX_MESSAGE_BYTES + '"}')
    reply = _reply(ws)
    assert reply["ok"] is False
    assert f"larger than {MAX_MESSAGE_BYTES} bytes" in reply["reason"]
    _still_works(ws, server)


def test_a_message_past_the_frame_limit_closes_that_socket_only(server: OperatorServer) -> None:
    url = f"ws://127.0.0.1:{server.port}/ws"
    with connect(url, proxy=None) as other, connect(url, proxy=None, max_size=None) as hog:
        hog.send("x" * (WS_MAX_FRAME_BYTES + 1))
        assert _close_code(hog) == 1009
        _still_works(other, server)


def test_longest_allowed_path_is_accepted_and_one_more_point_is_not(
    ws: ClientConnection, server: OperatorServer
) -> None:
    points = [[float(k % 640), float(k % 480), k / 1000] for k in range(MAX_PATH_POINTS)]
    text = json.dumps({"type": "mouse_path", "points_px": points})
    assert len(text) <= MAX_MESSAGE_BYTES
    ws.send(text)
    assert _reply(ws)["ok"] is True
    assert len(server.actions()[0]["points_px"]) == MAX_PATH_POINTS
    ws.send(json.dumps({"type": "mouse_path", "points_px": [*points, [0.0, 0.0, 9.0]]}))
    reply = _reply(ws)
    assert reply["ok"] is False
    assert f"2 to {MAX_PATH_POINTS}" in reply["reason"]


def _check_reply(reply: dict[str, Any] | None, action: dict[str, Any] | None) -> None:
    if action == ACK:
        assert reply is None, "an acknowledgement is answered by the next snapshot"
        return
    assert reply is not None
    assert reply["type"] == "action_result"
    if action is None:
        assert reply["ok"] is False
        assert isinstance(reply["reason"], str)
        assert 0 < len(reply["reason"]) <= MAX_REASON_CHARS
        assert "\n" not in reply["reason"]
    else:
        assert reply == {"type": "action_result", "ok": True, "action": action["type"]}
    json.dumps(reply, allow_nan=False)


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["take_off", "land", "mouse_path", "emergency_land", "clear_path"]),
    lambda children: (
        st.lists(children, max_size=6)
        | st.dictionaries(
            st.sampled_from(["type", "points_px", "x"]) | st.text(max_size=4), children
        )
    ),
    max_leaves=40,
)
actions_like = st.fixed_dictionaries(
    {"type": st.sampled_from(["mouse_path", "take_off", "warp"])},
    optional={"points_px": st.lists(st.lists(json_values, max_size=4), max_size=6)},
)


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=512))
def test_fuzz_random_bytes_as_text_and_binary_frames(data: bytes) -> None:
    _check_reply(*reply_to(None, data))
    _check_reply(*reply_to(data.decode("utf-8", "surrogateescape"), None))


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow])
@given(json_values | actions_like)
def test_fuzz_random_json(value: Any) -> None:
    text = json.dumps(value)
    reply, action = reply_to(text, None)
    _check_reply(reply, action)
    if action is not None and action["type"] == "mouse_path":
        points = action["points_px"]
        assert all(len(p) == 3 and all(type(v) is float for v in p) for p in points)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.one_of(st.binary(max_size=64), st.text(max_size=64), json_values.map(json.dumps)))
def test_fuzz_a_live_socket_answers_every_message(
    ws: ClientConnection, server: OperatorServer, message: bytes | str
) -> None:
    if isinstance(message, str):
        assume(reply_to(message, None)[1] != ACK)
    ws.send(message)
    reply = _reply(ws)
    assert reply["type"] == "action_result"
    assert reply["ok"] is (len(server.actions()) == 1)


def test_the_drawn_path_goes_to_a_page_once_per_change(server: OperatorServer) -> None:
    path_points = [[float(k), float(k), 0.01 * k] for k in range(2000)]

    def snapshot(t_s: float, points: list[list[float]]) -> dict[str, Any]:
        return {
            "t_s": t_s,
            "path": {
                "strokes_px": [[p[:2] for p in points]],
                "processed_m": [list(p) for p in points],
            },
        }

    server.publish(snapshot(0.0, path_points))
    with connect(f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5) as ws:
        first = read_message(ws.recv(timeout=5))
        assert first["type"] == "path"
        assert first["path"]["processed_m"] == path_points
        version = first["version"]
        snap = read_message(ws.recv(timeout=5))
        assert snap["path_version"] == version
        assert "path" not in snap
        sizes = []
        for i in range(1, 30):
            server.publish(snapshot(float(i), path_points))
            message = ws.recv(timeout=5)
            sizes.append(len(message))
            assert read_message(message).get("type") is None
        assert max(sizes) < 100
        changed = [*path_points, [9.0, 9.0, 99.0]]
        server.publish(snapshot(99.0, changed))
        update = read_message(ws.recv(timeout=5))
        assert update["type"] == "path"
        assert update["version"] == version + 1
        assert update["path"]["processed_m"][-1] == [9.0, 9.0, 99.0]
        assert read_message(ws.recv(timeout=5))["path_version"] == version + 1
    full = json.loads(server.latest_with_path() or "{}")
    assert full["path"]["processed_m"][-1] == [9.0, 9.0, 99.0]
    assert full["t_s"] == 99.0


def test_a_flood_of_refused_messages_is_one_log_line_per_interval(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Each refused page message was a warning line: 3 s of flooding wrote 51 000 lines."""
    from swarmpaint.ui.server import REFUSED_LOG_EVERY_S

    now = [100.0]
    with OperatorServer(port=0, clock=lambda: now[0]) as server, connect(
        f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5
    ) as client, caplog.at_level(logging.WARNING, "swarmpaint.ui.server"):  # fmt: skip
        for _ in range(50):
            client.send('{"type": "x"}')
            assert _reply(client)["ok"] is False
        now[0] += REFUSED_LOG_EVERY_S
        client.send('{"type": "y"}')
        assert _reply(client)["ok"] is False
    lines = [r.getMessage() for r in caplog.records if "ignored an action" in r.getMessage()]
    assert len(lines) == 2
    assert "unknown action 'x'" in lines[0]
    assert "unknown action 'y'" in lines[1]
    assert lines[1].endswith("(49 more refused since the last line)")
