"""The operator server: serves the web operator screen and links it to the running session.

The paper's operator watches the SwarmPaint interface (camera view, drawn path, swarm; paper III.A,
Fig. 2-3) and the swarm in a simulator view. Here that interface is a local web page: a Starlette
app run by uvicorn in a background thread serves the static page (three.js vendored, no CDN) and a
WebSocket at ``/ws``. The runtime calls :meth:`OperatorServer.publish` with each snapshot (any
thread); every connected page receives the newest one (latest wins, a slow page skips frames instead
of queueing them). Actions that pages send (buttons, keys, mouse-drawn paths) are validated and
queued for :meth:`OperatorServer.actions`.

Security: binds 127.0.0.1 by default and then only answers requests whose Host is a loopback name
(against DNS rebinding); any other bind address needs a non-empty access token, checked on every
HTTP request and WebSocket (``?token=``, a cookie set by the first page load, or a Bearer header).
WebSockets whose Origin differs from their Host are refused, so other web sites open in the same
browser cannot fly the swarm.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import errno
import hmac
import logging
import socket
import threading
import time
from http.cookies import SimpleCookie
from pathlib import Path
from types import TracebackType
from typing import Any
from urllib.parse import parse_qs, urlsplit

import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect

from swarmpaint.errors import ConfigError, InputDataError, SwarmPaintError
from swarmpaint.ui.protocol import encode_snapshot, parse_action

logger = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"
VENDOR_FILES = ("vendor/three/three.module.js", "vendor/three/addons/controls/OrbitControls.js")
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
TOKEN_COOKIE = "swarmpaint_token"
MAX_QUEUED_ACTIONS = 1000
START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 5.0


class UiAssetsMissingError(SwarmPaintError, FileNotFoundError):
    """The operator screen's static files (the vendored three.js) are not installed."""


def is_loopback(host: str) -> bool:
    """True when ``host`` (a bind address or Host header name) only reaches this machine."""
    return host.strip("[]").lower() in LOOPBACK_HOSTS or host.startswith("127.")


def check_assets(static_dir: Path | None = None) -> None:
    """Raise UiAssetsMissingError when the page or the vendored three.js is missing."""
    static_dir = STATIC_DIR if static_dir is None else static_dir
    missing = [n for n in ("index.html", *VENDOR_FILES) if not (static_dir / n).is_file()]
    if missing:
        raise UiAssetsMissingError(
            f"the operator screen is not built: missing {', '.join(missing)} in {static_dir}; "
            "run scripts/setup.sh (or scripts/build_ui.sh) once to vendor three.js"
        )


def _host_name(header: str) -> str:
    """The name part of a Host header value (``[::1]:8765`` -> ``::1``)."""
    return urlsplit(f"//{header}").hostname or ""


class _AccessGuard:
    """ASGI middleware: loopback Host check, access token, and same-origin WebSockets."""

    def __init__(self, app: ASGIApp, token: str, loopback_only: bool) -> None:
        self.app = app
        self.token = token
        self.loopback_only = loopback_only

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        reason = self._refusal(scope, headers)
        if reason is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            logger.warning("refused a WebSocket: %s", reason)
            await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
        else:
            status = 421 if reason.startswith("host") else 401
            await PlainTextResponse(reason, status_code=status)(scope, receive, send)

    def _refusal(self, scope: Scope, headers: dict[str, str]) -> str | None:
        host = headers.get("host", "")
        if self.loopback_only and not is_loopback(_host_name(host)):
            return f"host {host!r} refused: this server only answers on 127.0.0.1/localhost"
        if self.token and not hmac.compare_digest(_given_token(scope, headers), self.token):
            return (
                "missing or wrong access token: open the URL that swarmpaint printed "
                "(it ends in ?token=...)"
            )
        origin = headers.get("origin")
        if scope["type"] == "websocket" and origin and urlsplit(origin).netloc != host:
            return f"cross-origin WebSocket from {origin!r} refused"
        return None


def _given_token(scope: Scope, headers: dict[str, str]) -> str:
    """The token a request carries: query ``token``, the cookie, or ``Authorization: Bearer``."""
    raw_query: bytes = scope.get("query_string", b"")
    query = parse_qs(raw_query.decode("latin-1"))
    if query.get("token"):
        return query["token"][0]
    cookie = SimpleCookie(headers.get("cookie", ""))
    if TOKEN_COOKIE in cookie:
        return str(cookie[TOKEN_COOKIE].value)
    auth = headers.get("authorization", "")
    return auth[7:] if auth.lower().startswith("bearer ") else ""


class OperatorServer:
    """Serves the operator screen on ``http://host:port/`` from a background thread.

    ``port=0`` picks a free port (see :attr:`port` and :attr:`url` after :meth:`start`).
    Use as a context manager or call :meth:`start` and :meth:`stop`.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, token: str = "") -> None:
        if not is_loopback(host) and not token:
            raise ConfigError(
                f"serving the operator screen on {host!r} needs an access token: set ui.token "
                "in the config file (or --token), or keep the default host 127.0.0.1"
            )
        if not 0 <= port <= 65535:
            raise ConfigError(f"port {port} is out of range 0..65535")
        self.host = host
        self.requested_port = port
        self.token = token
        self._lock = threading.Lock()
        self._latest: str | None = None
        self._published = 0
        self._actions: collections.deque[dict[str, Any]] = collections.deque(
            maxlen=MAX_QUEUED_ACTIONS
        )
        self._clients: set[asyncio.Event] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None
        self._failure: BaseException | None = None

    @property
    def port(self) -> int:
        """The port served on: the bound one once started, else the requested one."""
        return int(self._socket.getsockname()[1]) if self._socket else self.requested_port

    @property
    def url(self) -> str:
        """The address to open in a browser, with the access token when one is set."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        query = f"?token={self.token}" if self.token else ""
        return f"http://{host}:{self.port}/{query}"

    @property
    def running(self) -> bool:
        """True between a successful :meth:`start` and :meth:`stop`."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def n_clients(self) -> int:
        """Pages connected over WebSocket now."""
        return len(self._clients)

    @property
    def published(self) -> int:
        """Snapshots published so far."""
        return self._published

    def __enter__(self) -> OperatorServer:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def start(self) -> None:
        """Bind the port and serve in a background thread; returns once the server accepts."""
        if self.running:
            return
        check_assets()
        self._socket = self._bind()
        config = uvicorn.Config(
            self._app(),
            log_level="warning",
            access_log=False,
            lifespan="off",
            ws="websockets-sansio",
            timeout_graceful_shutdown=1,
        )
        self._server = uvicorn.Server(config)
        self._failure = None
        self._thread = threading.Thread(
            target=self._run, args=(self._server, self._socket), name="swarmpaint-ui", daemon=True
        )
        self._thread.start()
        self._wait_started()
        logger.info("operator screen at %s", self.url)

    def stop(self) -> None:
        """Close every page connection and stop serving; safe to call twice."""
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(STOP_TIMEOUT_S)
            if self._thread.is_alive():
                logger.warning("operator server thread did not stop within %s s", STOP_TIMEOUT_S)
        if self._socket is not None:
            self._socket.close()
        self._server = self._thread = self._socket = self._loop = None

    def publish(self, snapshot: dict[str, Any]) -> None:
        """Send ``snapshot`` to every page (thread-safe; pages only get the newest one)."""
        text = encode_snapshot(snapshot)
        with self._lock:
            self._latest = text
            self._published += 1
            loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._wake_clients)

    def latest(self) -> str | None:
        """The JSON text of the newest snapshot, or None before the first."""
        with self._lock:
            return self._latest

    def actions(self) -> list[dict[str, Any]]:
        """Drain the validated operator actions received since the last call, oldest first."""
        with self._lock:
            drained = list(self._actions)
            self._actions.clear()
        return drained

    def _bind(self) -> socket.socket:
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host.strip("[]"), self.requested_port))
            sock.listen(64)
        except OSError as exc:
            sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise ConfigError(
                    f"port {self.requested_port} on {self.host} is already in use (another "
                    "swarmpaint?); stop that program or choose another port with --port N"
                ) from exc
            raise ConfigError(f"cannot serve on {self.host}:{self.requested_port}: {exc}") from exc
        sock.setblocking(False)
        return sock

    def _run(self, server: uvicorn.Server, sock: socket.socket) -> None:
        try:
            asyncio.run(self._serve(server, sock))
        except BaseException as exc:
            self._failure = exc
            logger.exception("operator server stopped with an error")

    async def _serve(self, server: uvicorn.Server, sock: socket.socket) -> None:
        with self._lock:
            self._loop = asyncio.get_running_loop()
        await server.serve(sockets=[sock])

    def _wait_started(self) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while self._server is not None and not self._server.started:
            thread_alive = self._thread is not None and self._thread.is_alive()
            if not thread_alive or time.monotonic() > deadline:
                failure = self._failure
                self.stop()
                raise SwarmPaintError(
                    f"the operator server on {self.host}:{self.requested_port} did not start"
                    + (f": {failure}" if failure else "")
                    + "; see the log above"
                )
            time.sleep(0.005)

    def _app(self) -> ASGIApp:
        routes = [
            Route("/", self._index),
            Route("/api/snapshot", self._snapshot),
            WebSocketRoute("/ws", self._socket_endpoint),
            Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
        ]
        app = Starlette(routes=routes)
        return _AccessGuard(app, self.token, loopback_only=is_loopback(self.host))

    async def _index(self, request: Request) -> Response:
        response = FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})
        if self.token:
            response.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="strict")
        return response

    async def _snapshot(self, request: Request) -> Response:
        latest = self.latest()
        if latest is None:
            return Response(status_code=204)
        return Response(latest, media_type="application/json")

    def _wake_clients(self) -> None:
        for wake in self._clients:
            wake.set()

    async def _socket_endpoint(self, websocket: WebSocket) -> None:
        await websocket.accept()
        wake = asyncio.Event()
        self._clients.add(wake)
        if self.latest() is not None:
            wake.set()
        sender = asyncio.create_task(self._send_latest(websocket, wake))
        try:
            while True:
                text = await websocket.receive_text()
                await self._receive_action(websocket, text)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            self._clients.discard(wake)
            sender.cancel()

    async def _send_latest(self, websocket: WebSocket, wake: asyncio.Event) -> None:
        with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
            while True:
                await wake.wait()
                wake.clear()
                latest = self.latest()
                if latest is not None:
                    await websocket.send_text(latest)

    async def _receive_action(self, websocket: WebSocket, text: str) -> None:
        try:
            action = parse_action(text)
        except InputDataError as exc:
            logger.warning("ignored an action from the operator screen: %s", exc)
            await websocket.send_json({"type": "action_result", "ok": False, "reason": str(exc)})
            return
        with self._lock:
            if len(self._actions) == self._actions.maxlen:
                logger.warning("operator action queue full; dropping the oldest action")
            self._actions.append(action)
        await websocket.send_json({"type": "action_result", "ok": True, "action": action["type"]})
