"""The operator server: serves the web operator screen and links it to the running session.

The paper's operator watches the SwarmPaint interface (camera view, drawn path, swarm; paper III.A,
Fig. 2-3) and the swarm in a simulator view. Here that interface is a local web page: a Starlette
app run by uvicorn in a background thread serves the static page (three.js vendored, no CDN) and a
WebSocket at ``/ws``. The runtime calls :meth:`OperatorServer.publish` with each snapshot (any
thread); every connected page receives the newest one (latest wins, a slow page skips frames instead
of queueing them). Actions that pages send (buttons, keys, mouse-drawn paths) are validated and
queued for :meth:`OperatorServer.actions`.

Security (rules in :mod:`swarmpaint.ui.access`): binds 127.0.0.1 by default and then only answers
requests whose Host is a loopback address or exactly ``localhost`` (against DNS rebinding); any
other bind address needs an access token of 16+ URL-safe characters (or ``auto``: one is generated
and printed), checked on every HTTP request and WebSocket. The printed URL carries it once
(``?token=``); the page swaps it for an HttpOnly cookie and a redirect, so it leaves the address
bar, and the WebSocket uses the cookie. Wrong tokens lock the client address out for a while.
WebSockets whose Origin is not their Host are refused, so other web sites open in the same
browser cannot fly the swarm. Page messages are capped in size, parsed off the event loop and
each answered (:func:`swarmpaint.ui.protocol.reply_to`); the drawn path is sent once per change.
Pages that acknowledge snapshots get at most ``MAX_UNACKED`` ahead of them (flow control), so a
slow page shows the newest state instead of a growing backlog.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import errno
import logging
import math
import secrets
import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any

import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, PlainTextResponse, RedirectResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect

from swarmpaint.config import AUTO_TOKEN, check_ui_access, is_loopback_host
from swarmpaint.errors import ConfigError, SwarmPaintError
from swarmpaint.ui.access import (
    TOKEN_COOKIE,
    AttemptLimiter,
    is_wildcard,
    lan_addresses,
    presented_token,
    same_origin,
    split_host,
    token_matches,
)
from swarmpaint.ui.protocol import (
    ACK,
    MAX_MESSAGE_BYTES,
    MAX_UNACKED,
    decode_frame,
    encode_frame,
    encode_path,
    encode_snapshot,
    path_message,
    reply_to,
    same_value,
)

logger = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"
VENDOR_FILES = ("vendor/three/three.module.js", "vendor/three/addons/controls/OrbitControls.js")
MAX_QUEUED_ACTIONS = 1000
START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 5.0
GENERATED_TOKEN_BYTES = 24
"""Random bytes of a generated token (32 URL-safe characters)."""
WS_MAX_FRAME_BYTES = 4 * MAX_MESSAGE_BYTES
"""Messages up to this size get an error reply; larger ones close the socket (code 1009)."""
ACK_TIMEOUT_S = 1.0
"""A page silent this long after a snapshot is sent the newest again (a lost acknowledgement
must not freeze its view) [s]."""
REFUSED_LOG_EVERY_S = 5.0
"""At most one log line this often [s] for messages of the page that are refused."""


class UiAssetsMissingError(SwarmPaintError, FileNotFoundError):
    """The operator screen's static files (the vendored three.js) are not installed."""


def check_assets(static_dir: Path | None = None) -> None:
    """Raise UiAssetsMissingError when the page or the vendored three.js is missing."""
    static_dir = STATIC_DIR if static_dir is None else static_dir
    missing = [n for n in ("index.html", *VENDOR_FILES) if not (static_dir / n).is_file()]
    if missing:
        raise UiAssetsMissingError(
            f"the operator screen is not built: missing {', '.join(missing)} in {static_dir}; "
            "run scripts/setup.sh (or scripts/build_ui.sh) once to vendor three.js"
        )


class _AccessGuard:
    """ASGI middleware: loopback Host check, access token with lock-out, same-origin WebSockets."""

    def __init__(
        self, app: ASGIApp, token: str, loopback_only: bool, limiter: AttemptLimiter
    ) -> None:
        self.app = app
        self.token = token
        self.loopback_only = loopback_only
        self.limiter = limiter

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self._refusal(scope, dict(scope["headers"]))
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, reason = refusal
        if scope["type"] == "websocket":
            logger.warning("refused a WebSocket: %s", reason)
            await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
        else:
            await PlainTextResponse(reason, status_code=status)(scope, receive, send)

    def _refusal(self, scope: Scope, headers: dict[bytes, bytes]) -> tuple[int, str] | None:
        host = headers.get(b"host", b"").decode("latin-1")
        if self.loopback_only and not is_loopback_host(split_host(host)[0]):
            return 421, (
                f"host {host[:80]!r} refused: this server only answers on 127.0.0.1/localhost"
            )
        if self.token:
            refused = self._token_refusal(scope, headers)
            if refused is not None:
                return refused
        origin = headers.get(b"origin")
        if scope["type"] == "websocket" and origin is not None:
            text = origin.decode("latin-1")
            if not same_origin(text, host):
                return 403, f"cross-origin WebSocket from {text[:80]!r} refused"
        return None

    def _token_refusal(self, scope: Scope, headers: dict[bytes, bytes]) -> tuple[int, str] | None:
        address = str((scope.get("client") or ("unknown",))[0])
        wait_s = self.limiter.retry_after_s(address)
        if wait_s > 0:
            return 429, (
                f"too many wrong tokens from {address}: try again in {math.ceil(wait_s)} s"
            )
        given = presented_token(scope["path"], scope.get("query_string", b""), headers)
        if not given:
            return 401, (
                "access token missing: open the URL that swarmpaint printed (it ends in ?token=...)"
            )
        if not token_matches(given, self.token):
            self.limiter.failed(address, given)
            return 401, "wrong access token: open the URL that swarmpaint printed"
        self.limiter.succeeded(address)
        return None


class OperatorServer:
    """Serves the operator screen on ``http://host:port/`` from a background thread.

    ``port=0`` picks a free port (see :attr:`port` and :attr:`url` after :meth:`start`).
    ``token="auto"`` generates a strong token (see :attr:`token`). ``clock`` (monotonic seconds)
    times the lock-out of wrong tokens; ``addresses`` lists this machine's LAN addresses for
    :attr:`urls` when bound to every interface. Use as a context manager or call :meth:`start`
    and :meth:`stop`.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8765,
        token: str = "",
        *,
        clock: Callable[[], float] = time.monotonic,
        addresses: Callable[[], list[str]] = lan_addresses,
    ) -> None:
        check_ui_access(host, token)
        if not 0 <= port <= 65535:
            raise ConfigError(f"port {port} is out of range 0..65535")
        self.host = host
        self.requested_port = port
        self.token_generated = token == AUTO_TOKEN
        self.token = secrets.token_urlsafe(GENERATED_TOKEN_BYTES) if self.token_generated else token
        self._limiter = AttemptLimiter(clock)
        self._clock = clock
        self._refused_logged_s = -float("inf")
        self._refused_quiet = 0
        self._addresses = addresses
        self._lock = threading.Lock()
        self._frame: bytes | None = None
        self._path: Any = None
        self._path_version = 0
        self._path_json = "null"
        self._published = 0
        self._study_running = False
        self._actions: collections.deque[dict[str, Any]] = collections.deque(
            maxlen=MAX_QUEUED_ACTIONS
        )
        self._clients: set[asyncio.Event] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None
        self._parser: ThreadPoolExecutor | None = None
        self._failure: BaseException | None = None

    @property
    def port(self) -> int:
        """The port served on: the bound one once started, else the requested one."""
        return int(self._socket.getsockname()[1]) if self._socket else self.requested_port

    @property
    def urls(self) -> list[str]:
        """Addresses to open in a browser, with the access token when one is set.

        Bound to every interface (``0.0.0.0``), these are this machine's LAN addresses, the ones
        a tablet on the same network can open (127.0.0.1 when it has none).
        """
        hosts = (self._addresses() or ["127.0.0.1"]) if is_wildcard(self.host) else [self.host]
        query = f"?token={self.token}" if self.token else ""
        return [f"http://{_bracketed(h)}:{self.port}/{query}" for h in hosts]

    @property
    def url(self) -> str:
        """The first of :attr:`urls`."""
        return self.urls[0]

    def announcement(self) -> list[str]:
        """What to tell the user once serving: the URL to open, other addresses, the token."""
        lines = [f"SwarmPaint operator screen: {self.url}  (Ctrl-C to stop)"]
        lines += [f"  also at: {url}" for url in self.urls[1:]]
        if self.token_generated:
            lines.append(
                "  access token generated for this run (in the URL above); the page keeps it "
                "in a cookie and drops it from the address bar"
            )
        return lines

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

    @property
    def path_version(self) -> int:
        """How many times the published drawn path changed (the ``path_version`` of snapshots)."""
        return self._path_version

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
            ws_max_size=WS_MAX_FRAME_BYTES,
            timeout_graceful_shutdown=1,
            # no proxy stands in front: a local program's X-Forwarded-For must not choose the
            # address that wrong tokens are counted against (lock the tablet out, guess freely)
            proxy_headers=False,
        )
        self._server = uvicorn.Server(config)
        self._parser = ThreadPoolExecutor(1, thread_name_prefix="swarmpaint-ui-parse")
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
        if self._parser is not None:
            self._parser.shutdown(wait=False, cancel_futures=True)
        self._server = self._thread = self._socket = self._loop = self._parser = None

    def _warn_refused(self, reason: str) -> None:
        """Log a refused page message, one line per :data:`REFUSED_LOG_EVERY_S` at most: a page
        that floods wrong messages wrote 17 000 lines a second."""
        now_s = self._clock()
        with self._lock:
            if now_s - self._refused_logged_s < REFUSED_LOG_EVERY_S:
                self._refused_quiet += 1
                return
            quiet, self._refused_quiet, self._refused_logged_s = self._refused_quiet, 0, now_s
        more = f" ({quiet} more refused since the last line)" if quiet else ""
        logger.warning("ignored an action from the operator screen: %s%s", reason, more)

    def publish(self, snapshot: dict[str, Any]) -> None:
        """Send ``snapshot`` to every page (thread-safe; pages only get the newest one).

        Its ``path`` goes to each page only when it differs from the last one published; the
        snapshot text carries ``path_version`` instead. Study actions are accepted while the
        newest snapshot's ``study`` is not null (a user study is running).
        """
        path = snapshot.get("path")
        with self._lock:
            self._study_running = snapshot.get("study") is not None
            if not same_value(path, self._path):
                self._path = path
                self._path_version += 1
                self._path_json = encode_path(path)
            version = self._path_version
        frame = encode_frame(
            {**{k: v for k, v in snapshot.items() if k != "path"}, "path_version": version}
        )
        with self._lock:
            self._frame = frame
            self._published += 1
            loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._wake_clients)

    def latest(self) -> str | None:
        """The JSON text of the newest snapshot (without its path), or None before the first.

        Pages get it as a binary frame (:func:`~swarmpaint.ui.protocol.encode_frame`); this text
        is made on request, for the HTTP snapshot and for tools."""
        with self._lock:
            frame = self._frame
        return None if frame is None else encode_snapshot(decode_frame(frame))

    def latest_with_path(self) -> str | None:
        """The JSON text of the newest snapshot with its ``path``, or None before the first."""
        with self._lock:
            frame, path_json = self._frame, self._path_json
        if frame is None:
            return None
        return f'{{"path":{path_json},{encode_snapshot(decode_frame(frame))[1:]}'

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
        return _AccessGuard(app, self.token, is_loopback_host(self.host), self._limiter)

    async def _index(self, request: Request) -> Response:
        if self.token and "token" in request.query_params:
            response: Response = RedirectResponse("/", status_code=303)
            response.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="lax")
            return response
        return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})

    async def _snapshot(self, request: Request) -> Response:
        latest = self.latest_with_path()
        if latest is None:
            return Response(status_code=204)
        return Response(latest, media_type="application/json")

    def _wake_clients(self) -> None:
        for wake in self._clients:
            wake.set()

    async def _socket_endpoint(self, websocket: WebSocket) -> None:
        await websocket.accept()
        link = _PageLink()
        self._clients.add(link.wake)
        if self._frame is not None:
            link.wake.set()
        sender = asyncio.create_task(self._send_latest(websocket, link))
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                await self._answer(websocket, link, message.get("text"), message.get("bytes"))
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass
        finally:
            self._clients.discard(link.wake)
            sender.cancel()

    async def _send_latest(self, websocket: WebSocket, link: _PageLink) -> None:
        with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
            while True:
                try:
                    await asyncio.wait_for(link.wake.wait(), ACK_TIMEOUT_S)
                except TimeoutError:
                    link.unacked = 0
                link.wake.clear()
                with self._lock:
                    frame, number = self._frame, self._published
                    version, path_json = self._path_version, self._path_json
                if frame is None or number == link.sent or not link.may_send():
                    continue
                if version != link.path_version:
                    await websocket.send_text(path_message(version, path_json))
                    link.path_version = version
                await websocket.send_bytes(frame)
                link.sent_one(number)

    async def _answer(
        self, websocket: WebSocket, link: _PageLink, text: str | None, data: bytes | None
    ) -> None:
        """Validate one page message off the event loop, queue its action, send the reply."""
        parser = self._parser
        if parser is None:
            return
        loop = asyncio.get_running_loop()
        with self._lock:
            study_running = self._study_running
        reply, action = await loop.run_in_executor(parser, reply_to, text, data, study_running)
        if action == ACK or reply is None:
            link.acknowledged()
            return
        if action is None:
            self._warn_refused(str(reply["reason"]))
        else:
            with self._lock:
                if len(self._actions) == self._actions.maxlen:
                    logger.warning("operator action queue full; dropping the oldest action")
                self._actions.append(action)
        await websocket.send_json(reply)


class _PageLink:
    """What the server knows of one connected page: what it was sent and has acknowledged.

    A page that has acknowledged a snapshot once is sent at most ``MAX_UNACKED`` snapshots
    that it has not acknowledged yet; a page that never acknowledges is sent every newest
    snapshot as it comes (plain WebSocket clients, tests).
    """

    def __init__(self) -> None:
        self.wake = asyncio.Event()
        self.sent = -1
        self.path_version = 0
        self.acks = False
        self.unacked = 0

    def may_send(self) -> bool:
        return not self.acks or self.unacked < MAX_UNACKED

    def sent_one(self, number: int) -> None:
        self.sent = number
        self.unacked += 1

    def acknowledged(self) -> None:
        self.acks = True
        self.unacked = max(0, self.unacked - 1)
        self.wake.set()


def _bracketed(host: str) -> str:
    return f"[{host.strip('[]')}]" if ":" in host else host
