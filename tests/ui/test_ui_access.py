"""Who may use the operator screen, over real HTTP and WebSocket connections to a real uvicorn.

DNS rebinding (Host and Origin names that only look like loopback), tokens (bytes compared, any
character in a guess, checked length and alphabet on load, generated when asked), failed-attempt
lock-out on an injected clock, the token dropped from the address bar and from the WebSocket URL,
and the address printed for a tablet when the server listens on every interface.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

from swarmpaint import config
from swarmpaint.errors import ConfigError
from swarmpaint.ui.access import MAX_FAILED_ATTEMPTS, AttemptLimiter, lan_addresses
from swarmpaint.ui.protocol import read_message
from swarmpaint.ui.server import OperatorServer

TOKEN = "correct-horse-battery-staple"
REBINDING_NAMES = [
    "127.evil.example",
    "127.0.0.1.evil.example",
    "127.0.0.1.nip.io",
    "localhost.evil.example",
    "evil-localhost",
    "localhost.",
    "127.1",
    "0x7f000001",
    "2130706433",
    "::ffff:127.0.0.1",
]


class FakeClock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


@pytest.fixture
def http() -> Iterator[httpx.Client]:
    with httpx.Client(trust_env=False, timeout=5, follow_redirects=True) as client:
        yield client


@pytest.fixture
def loopback() -> Iterator[OperatorServer]:
    with OperatorServer(port=0) as running:
        yield running


def _host_header(name: str, port: int) -> str:
    return f"[{name}]:{port}" if ":" in name else f"{name}:{port}"


def _ws_as(name: str, port: int, **kwargs: Any) -> ClientConnection:
    """A WebSocket to 127.0.0.1:port that names ``name`` in its Host header (as a rebound page)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    try:
        ws: ClientConnection = connect(
            f"ws://{_host_header(name, port)}/ws", sock=sock, open_timeout=5, **kwargs
        )
    except BaseException:
        sock.close()
        raise
    return ws


def _next_of(ws: ClientConnection, kind: str | None) -> dict[str, Any]:
    """The next message of type ``kind`` (None: the next snapshot)."""
    while True:
        message: dict[str, Any] = read_message(ws.recv(timeout=5))
        if message.get("type") == kind:
            return message


@pytest.mark.parametrize("name", REBINDING_NAMES)
def test_rebinding_host_names_get_no_snapshot(
    loopback: OperatorServer, http: httpx.Client, name: str
) -> None:
    loopback.publish({"t_s": 1.0})
    base = f"http://127.0.0.1:{loopback.port}"
    response = http.get(f"{base}/api/snapshot", headers={"Host": _host_header(name, loopback.port)})
    assert response.status_code == 421, response.text
    assert "t_s" not in response.text


@pytest.mark.parametrize(
    "host", ["user@127.0.0.1", "127.0.0.1#evil", "127.0.0.1/evil", "127.0.0.1?x"]
)
def test_host_values_with_more_than_a_host_and_port_are_refused(
    loopback: OperatorServer, http: httpx.Client, host: str
) -> None:
    loopback.publish({"t_s": 1.0})
    response = http.get(f"http://127.0.0.1:{loopback.port}/api/snapshot", headers={"Host": host})
    assert response.status_code == 421, response.text


@pytest.mark.parametrize("name", REBINDING_NAMES)
def test_rebinding_names_cannot_open_a_command_websocket(
    loopback: OperatorServer, name: str
) -> None:
    origin = f"http://{_host_header(name, loopback.port)}"
    with pytest.raises(InvalidStatus):
        _ws_as(name, loopback.port, origin=origin)
    assert loopback.actions() == []


@pytest.mark.parametrize("name", ["127.0.0.1", "localhost", "LOCALHOST", "::1", "127.0.0.2"])
def test_real_loopback_names_are_served(
    loopback: OperatorServer, http: httpx.Client, name: str
) -> None:
    loopback.publish({"t_s": 2.0})
    host = _host_header(name, loopback.port)
    response = http.get(f"http://127.0.0.1:{loopback.port}/api/snapshot", headers={"Host": host})
    assert response.status_code == 200
    assert response.json()["t_s"] == 2.0
    with _ws_as(name, loopback.port, origin=f"http://{host}") as ws:
        ws.send(json.dumps({"type": "land"}))
        assert _next_of(ws, "action_result")["ok"] is True


def test_origin_must_name_the_same_host_and_port(loopback: OperatorServer) -> None:
    port = loopback.port
    for origin in (
        f"http://127.0.0.1:{port + 1}",
        "http://127.0.0.1",
        f"http://localhost:{port}",
        "null",
        f"ftp://127.0.0.1:{port}",
        # the page is plain HTTP and a browser's Origin has no path, query or user name
        f"https://127.0.0.1:{port}",
        f"http://127.0.0.1:{port}/",
        f"http://127.0.0.1:{port}?x",
        f"http://u@127.0.0.1:{port}",
    ):
        with pytest.raises(InvalidStatus):
            _ws_as("127.0.0.1", port, origin=origin)


@pytest.mark.parametrize("guess", ["pässwörd-0123456789", "токен", "\u00ff" * 20, "😀"])
def test_non_ascii_guesses_are_refused_not_crashed(http: httpx.Client, guess: str) -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN) as server:
        base = f"http://127.0.0.1:{server.port}"
        assert http.get(f"{base}/", params={"token": guess}).status_code == 401
        for name, value in ((b"Cookie", b"swarmpaint_token="), (b"Authorization", b"Bearer ")):
            headers = {name: value + guess.encode()}
            assert http.get(f"{base}/api/snapshot", headers=headers).status_code == 401
        assert http.get(f"{base}/", params={"token": TOKEN}).status_code == 200


@pytest.mark.parametrize(
    ("token", "needle"),
    [
        ("päss-wörd-0123456789", "ui.token"),
        ("short", "at least 16"),
        ("has spaces in it 0123", "ui.token"),
        ("semi;colon;0123456789", "ui.token"),
    ],
)
def test_bad_configured_tokens_are_refused_on_load(token: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        config.from_dict({"ui": {"host": "0.0.0.0", "token": token}})
    with pytest.raises(ConfigError, match=needle):
        OperatorServer(host="0.0.0.0", port=0, token=token)


@pytest.mark.parametrize(
    "host",
    ["not a host!", "", "127.0.0.1:8765", "a..b", "[localhost]", "-x.example", "256.1.1.1", "10.1"],
)
def test_a_host_that_is_no_address_or_name_is_refused_on_load(host: str) -> None:
    """256.1.1.1 was taken for a host name: the run asked for a token, then failed to serve."""
    with pytest.raises(ConfigError, match=r"is not an IP address or host name"):
        config.from_dict({"ui": {"host": host, "token": "auto"}})


@pytest.mark.parametrize(
    "host", ["0.0.0.0", "::", "[::1]", "localhost", "lab-pc.example.org", "fe80::1"]
)
def test_addresses_and_host_names_are_accepted(host: str) -> None:
    assert config.from_dict({"ui": {"host": host, "token": "auto"}}).ui.host == host


def test_off_loopback_without_a_token_is_refused_on_load() -> None:
    with pytest.raises(ConfigError, match=r"ui\.host = '0\.0\.0\.0' needs an access token"):
        config.from_dict({"ui": {"host": "0.0.0.0"}})
    assert config.from_dict({"ui": {"host": "::1"}}).ui.host == "::1"


def test_auto_token_is_generated_strong_and_in_the_printed_url() -> None:
    with OperatorServer(host="0.0.0.0", port=0, token="auto") as server:
        assert len(server.token) >= 24
        assert server.token != "auto"
        assert f"?token={server.token}" in server.url
    with OperatorServer(host="0.0.0.0", port=0, token="auto") as other:
        assert other.token != server.token


def test_token_in_the_address_is_swapped_for_a_cookie_and_a_redirect(http: httpx.Client) -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN) as server:
        base = f"http://127.0.0.1:{server.port}"
        first = http.get(f"{base}/", params={"token": TOKEN}, follow_redirects=False)
        assert first.status_code == 303
        assert first.headers["location"] == "/"
        cookie = first.headers["set-cookie"].lower()
        assert "httponly" in cookie
        assert "samesite=lax" in cookie
        page = http.get(f"{base}/")
        assert page.status_code == 200
        assert 'src="static/app.js"' in page.text


def test_websocket_takes_the_cookie_not_a_url_token(http: httpx.Client) -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN) as server:
        url = f"ws://127.0.0.1:{server.port}/ws"
        with pytest.raises(InvalidStatus):
            connect(f"{url}?token={TOKEN}", proxy=None, open_timeout=5)
        server.publish({"t_s": 4.0})
        cookie = {"Cookie": f"swarmpaint_token={TOKEN}"}
        with connect(url, proxy=None, open_timeout=5, additional_headers=cookie) as ws:
            assert _next_of(ws, None)["t_s"] == 4.0


def test_page_script_never_puts_the_token_in_the_websocket_url(http: httpx.Client) -> None:
    with OperatorServer(port=0) as server:
        script = http.get(f"http://127.0.0.1:{server.port}/static/app.js").text
    assert "token" not in script


def test_failed_attempts_lock_an_address_out_for_a_while(http: httpx.Client) -> None:
    clock = FakeClock()
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN, clock=clock) as server:
        base = f"http://127.0.0.1:{server.port}"
        for k in range(MAX_FAILED_ATTEMPTS):
            assert http.get(f"{base}/", params={"token": f"wrong-guess-{k:08d}"}).status_code == 401
        locked = http.get(f"{base}/", params={"token": TOKEN})
        assert locked.status_code == 429
        assert "too many wrong tokens" in locked.text
        with pytest.raises(InvalidStatus):
            connect(
                f"ws://127.0.0.1:{server.port}/ws",
                proxy=None,
                open_timeout=5,
                additional_headers={"Cookie": f"swarmpaint_token={TOKEN}"},
            )
        clock.now_s += AttemptLimiter.LOCKOUT_S + 1.0
        assert http.get(f"{base}/", params={"token": TOKEN}).status_code == 200


def test_a_forwarded_for_header_does_not_choose_the_address_that_is_counted(
    http: httpx.Client,
) -> None:
    """A local program could lock the operator's tablet out by naming its address in
    X-Forwarded-For, and guess without limit by naming a new address each time."""
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN, clock=FakeClock()) as server:
        base = f"http://127.0.0.1:{server.port}"
        for k in range(MAX_FAILED_ATTEMPTS):
            forged = {"X-Forwarded-For": f"192.0.2.{k + 1}"}
            wrong = http.get(f"{base}/", params={"token": f"wrong-guess-{k:08d}"}, headers=forged)
            assert wrong.status_code == 401
        assert http.get(f"{base}/", params={"token": TOKEN}).status_code == 429


def test_missing_token_is_no_failed_attempt(http: httpx.Client) -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN, clock=FakeClock()) as server:
        base = f"http://127.0.0.1:{server.port}"
        for _ in range(3 * MAX_FAILED_ATTEMPTS):
            assert http.get(f"{base}/").status_code == 401
        assert http.get(f"{base}/", params={"token": TOKEN}).status_code == 200


def test_limiter_forgets_old_failures_and_keeps_bounded_memory() -> None:
    clock = FakeClock()
    limiter = AttemptLimiter(clock=clock, max_addresses=8)
    for k in range(MAX_FAILED_ATTEMPTS - 1):
        limiter.failed("192.0.2.1", b"guess-%d" % k)
    clock.now_s += AttemptLimiter.WINDOW_S + 1.0
    limiter.failed("192.0.2.1", b"one more")
    assert limiter.retry_after_s("192.0.2.1") == 0.0
    for k in range(MAX_FAILED_ATTEMPTS - 1):
        limiter.failed("192.0.2.1", b"again-%d" % k)
    assert limiter.retry_after_s("192.0.2.1") == AttemptLimiter.LOCKOUT_S
    for k in range(100):
        limiter.failed(f"198.51.100.{k}", b"x")
    assert len(limiter) <= 8


def test_the_same_stale_cookie_again_and_again_is_one_failure(http: httpx.Client) -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN, clock=FakeClock()) as server:
        base = f"http://127.0.0.1:{server.port}"
        stale = {"Cookie": "swarmpaint_token=token-of-the-run-before-this-one"}
        for _ in range(4 * MAX_FAILED_ATTEMPTS):
            assert http.get(f"{base}/api/snapshot", headers=stale).status_code == 401
        assert http.get(f"{base}/", params={"token": TOKEN}).status_code == 200


def test_url_for_every_interface_names_an_address_a_tablet_can_open() -> None:
    with OperatorServer(host="0.0.0.0", port=0, token=TOKEN) as server:
        host = urlsplit(server.url).hostname
        assert host not in ("0.0.0.0", None)
        assert host in [*lan_addresses(), "127.0.0.1"]
        assert all(urlsplit(u).hostname != "0.0.0.0" for u in server.urls)
    fixed = OperatorServer(host="0.0.0.0", port=0, token=TOKEN, addresses=lambda: ["192.0.2.7"])
    with fixed:
        assert fixed.url == f"http://192.0.2.7:{fixed.port}/?token={TOKEN}"


def test_lan_addresses_are_this_machines_and_not_loopback() -> None:
    found = lan_addresses()
    assert all(not a.startswith("127.") for a in found)
    for address in found:
        with socket.socket() as probe:
            probe.bind((address, 0))
