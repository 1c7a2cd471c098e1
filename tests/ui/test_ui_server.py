"""OperatorServer over real HTTP and WebSocket connections (no browser).

Checks the contract the runtime relies on: latest-wins snapshot broadcast, validated actions
drained in order, loopback by default, access token off loopback (HTTP and WebSocket), refused
foreign Host headers and cross-origin WebSockets, and clear errors for a busy port or a missing
three.js build.
"""

from __future__ import annotations

import json
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

import swarmpaint.ui.server as server_module
from swarmpaint.errors import ConfigError
from swarmpaint.ui.protocol import ACK, MAX_UNACKED, read_message
from swarmpaint.ui.server import OperatorServer, UiAssetsMissingError, check_assets


def _ws_url(server: OperatorServer, query: str = "") -> str:
    return f"ws://127.0.0.1:{server.port}/ws{query}"


def _connect(url: str, **kwargs: Any) -> ClientConnection:
    ws: ClientConnection = connect(url, proxy=None, open_timeout=5, **kwargs)
    return ws


def _next_snapshot(ws: ClientConnection) -> dict[str, Any]:
    while True:
        message = read_message(ws.recv(timeout=5))
        if message.get("type") != "action_result":
            return message  # type: ignore[no-any-return]


@pytest.fixture
def server() -> Iterator[OperatorServer]:
    with OperatorServer(port=0) as running:
        yield running


@pytest.fixture
def http() -> Iterator[httpx.Client]:
    with httpx.Client(trust_env=False, timeout=5) as client:
        yield client


def test_serves_page_and_vendored_three_on_loopback(
    server: OperatorServer, http: httpx.Client
) -> None:
    assert server.url == f"http://127.0.0.1:{server.port}/"
    page = http.get(server.url)
    assert page.status_code == 200
    assert 'src="static/app.js"' in page.text
    three = http.get(f"http://127.0.0.1:{server.port}/static/vendor/three/three.module.js")
    assert three.status_code == 200
    assert "three.core.js" in three.text
    assert http.get(f"http://127.0.0.1:{server.port}/api/snapshot").status_code == 204


def test_refuses_foreign_host_header_on_loopback(
    server: OperatorServer, http: httpx.Client
) -> None:
    response = http.get(server.url, headers={"Host": f"attacker.example:{server.port}"})
    assert response.status_code == 421
    assert "127.0.0.1" in response.text
    assert http.get(server.url, headers={"Host": f"localhost:{server.port}"}).status_code == 200


def test_new_client_gets_the_latest_snapshot_with_numpy_and_nan(server: OperatorServer) -> None:
    server.publish({"t_s": 1.0, "drones": {"positions_m": np.zeros((2, 3))}})
    server.publish(
        {
            "t_s": np.float64(2.5),
            "drones": {"positions_m": np.array([[0.0, 1.0, 2.0]]), "airborne": np.array([True])},
            "status": {"min_separation_m": float("inf"), "n_drones": np.int64(1)},
        }
    )
    with _connect(_ws_url(server)) as ws:
        snap = _next_snapshot(ws)
    assert snap["t_s"] == 2.5
    assert snap["drones"] == {"positions_m": [[0.0, 1.0, 2.0]], "airborne": [True]}
    assert snap["status"] == {"min_separation_m": None, "n_drones": 1}


def test_broadcast_is_latest_wins_and_reaches_every_client(server: OperatorServer) -> None:
    with _connect(_ws_url(server)) as a, _connect(_ws_url(server)) as b:
        server.publish({"t_s": -1.0})
        assert _next_snapshot(a)["t_s"] == -1.0
        assert _next_snapshot(b)["t_s"] == -1.0
        for i in range(300):
            server.publish({"t_s": float(i)})
        for ws in (a, b):
            seen = [_next_snapshot(ws)["t_s"]]
            while seen[-1] != 299.0:
                seen.append(_next_snapshot(ws)["t_s"])
            assert seen == sorted(seen)
            assert len(seen) <= 300
    assert server.published == 301


def test_publish_is_thread_safe(server: OperatorServer) -> None:
    def publish_many(k: int) -> None:
        for i in range(200):
            server.publish({"t_s": float(i), "writer": k})

    threads = [threading.Thread(target=publish_many, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert server.published == 800
    latest = json.loads(server.latest() or "{}")
    assert latest["t_s"] == 199.0


def test_actions_are_validated_queued_in_order_and_acknowledged(server: OperatorServer) -> None:
    path = [[10.0, 20.0, 0.0], [30.5, 40.0, 0.1], [50.0, 60.0, 0.2]]
    messages = [
        {"type": "take_off"},
        {"type": "fly_to_the_moon"},
        {"type": "mouse_path", "points_px": path, "extra": 1},
        {"type": "mouse_path", "points_px": [[1.0, 2.0]]},
        {"type": "mouse_path", "points_px": [[1, 2, 0.5], [3, 4, 0.1]]},
        {"type": "emergency_land"},
    ]
    with _connect(_ws_url(server)) as ws:
        for message in messages:
            ws.send(json.dumps(message))
        ws.send("not json")
        results = [read_message(ws.recv(timeout=5)) for _ in range(len(messages) + 1)]
    assert [r["ok"] for r in results] == [True, False, True, False, False, True, False]
    assert "fly_to_the_moon" in results[1]["reason"]
    assert "t_s must not decrease" in results[4]["reason"]
    assert server.actions() == [
        {"type": "take_off"},
        {"type": "mouse_path", "points_px": path},
        {"type": "emergency_land"},
    ]
    assert server.actions() == []


def test_cross_origin_websocket_is_refused(server: OperatorServer) -> None:
    with pytest.raises(InvalidStatus):
        _connect(_ws_url(server), origin="http://attacker.example")
    with _connect(_ws_url(server), origin=f"http://127.0.0.1:{server.port}") as ws:
        ws.send(json.dumps({"type": "land"}))
        assert read_message(ws.recv(timeout=5))["ok"] is True


def test_off_loopback_needs_a_token() -> None:
    with pytest.raises(ConfigError, match="access token"):
        OperatorServer(host="0.0.0.0", port=0)


def test_token_is_checked_on_http_and_websocket(http: httpx.Client) -> None:
    token = "s3cret-but-long-enough"
    with OperatorServer(host="0.0.0.0", port=0, token=token, addresses=list) as server:
        base = f"http://127.0.0.1:{server.port}"
        assert server.url == f"http://127.0.0.1:{server.port}/?token={token}"
        assert http.get(f"{base}/").status_code == 401
        assert http.get(f"{base}/static/app.js").status_code == 401
        assert http.get(f"{base}/?token=nope").status_code == 401
        page = http.get(f"{base}/?token={token}", follow_redirects=True)
        assert page.status_code == 200
        assert page.url == f"{base}/"
        assert http.cookies.get("swarmpaint_token") == token
        assert http.get(f"{base}/static/app.js").status_code == 200
        bearer = httpx.get(
            f"{base}/api/snapshot", headers={"Authorization": f"Bearer {token}"}, trust_env=False
        )
        assert bearer.status_code == 204
        with pytest.raises(InvalidStatus):
            _connect(_ws_url(server))
        with pytest.raises(InvalidStatus):
            _connect(_ws_url(server), additional_headers={"Cookie": "swarmpaint_token=nope"})
        server.publish({"t_s": 7.0})
        cookie = {"Cookie": f"swarmpaint_token={token}"}
        with _connect(_ws_url(server), additional_headers=cookie) as ws:
            assert _next_snapshot(ws)["t_s"] == 7.0


def test_busy_port_names_the_port_and_suggests_another() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        server = OperatorServer(port=port)
        with pytest.raises(ConfigError, match=rf"port {port} .*in use.*--port"):
            server.start()
        assert not server.running


def test_missing_three_build_says_to_run_setup(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "index.html").write_text("<html></html>", encoding="utf-8")
    with pytest.raises(UiAssetsMissingError, match=r"scripts/setup\.sh"):
        check_assets(tmp_path)
    monkeypatch.setattr(server_module, "STATIC_DIR", tmp_path)
    server = OperatorServer(port=0)
    with pytest.raises(UiAssetsMissingError, match=r"three\.module\.js"):
        server.start()
    assert not server.running


def test_restart_on_the_same_port_and_stop_twice(http: httpx.Client) -> None:
    first = OperatorServer(port=0)
    first.start()
    port = first.port
    with _connect(f"ws://127.0.0.1:{port}/ws"):
        pass
    first.stop()
    first.stop()
    assert not first.running
    with OperatorServer(port=port) as second:
        assert http.get(second.url).status_code == 200


def test_an_acknowledging_page_gets_the_newest_snapshot_not_a_backlog(
    server: OperatorServer,
) -> None:
    with _connect(_ws_url(server)) as ws:
        server.publish({"seq": 0})
        assert _next_snapshot(ws)["seq"] == 0
        ws.send(json.dumps(ACK))
        for seq in range(1, MAX_UNACKED + 1):
            server.publish({"seq": seq})
            assert _next_snapshot(ws)["seq"] == seq
        for seq in range(MAX_UNACKED + 1, 101):
            server.publish({"seq": seq})
        ws.send(json.dumps(ACK))
        assert _next_snapshot(ws)["seq"] == 100
        ws.send(json.dumps({"type": "land"}))
        reply = read_message(ws.recv(timeout=5))
    assert reply == {"type": "action_result", "ok": True, "action": "land"}
    assert server.actions() == [{"type": "land"}]
