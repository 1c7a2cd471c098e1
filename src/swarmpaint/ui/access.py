"""Who may use the operator screen: Host and Origin names, access tokens, failed-attempt limits.

The rules, in one place for every HTTP request and WebSocket of :mod:`swarmpaint.ui.server`:

- A server bound to loopback answers only requests whose Host is a loopback address or exactly
  ``localhost`` (:func:`swarmpaint.config.is_loopback_host` parses the name), so a web page whose
  name an attacker re-points at 127.0.0.1 (DNS rebinding) gets nothing.
- With a token, every request carries it as raw bytes: the cookie set by the first page load, an
  ``Authorization: Bearer`` header, or (on the page address alone) ``?token=``. Bytes are
  compared in constant time, so a guess in any script cannot make the check fail.
- Wrong guesses are counted per client address; :data:`MAX_FAILED_ATTEMPTS` within
  :attr:`AttemptLimiter.WINDOW_S` lock that address out for :attr:`AttemptLimiter.LOCKOUT_S`.
- A WebSocket whose Origin is not the very host and port it was opened on is refused.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import hmac
import ipaddress
import socket
import struct
import time
from collections.abc import Callable
from urllib.parse import unquote_to_bytes, urlsplit

TOKEN_COOKIE = "swarmpaint_token"
MAX_FAILED_ATTEMPTS = 5
"""Wrong tokens from one address within :attr:`AttemptLimiter.WINDOW_S` before it is locked out."""
_SIOCGIFADDR = 0x8915


def split_host(header: str) -> tuple[str, int | None]:
    """Name and port of a Host header value or URL netloc (``[::1]:8765`` -> ``("::1", 8765)``).

    An unparsable value, or one with more than a host and port (``user@127.0.0.1``,
    ``127.0.0.1/x``, ``127.0.0.1#x``), gives ``("", None)``, which no rule accepts.
    """
    try:
        parts = urlsplit(f"//{header.strip()}")
        extra = parts.path or parts.query or parts.fragment or "@" in parts.netloc
        return ("", None) if extra else (parts.hostname or "", parts.port)
    except ValueError:
        return ("", None)


def same_origin(origin: str, host_header: str) -> bool:
    """True when an Origin header is exactly ``http://`` and the host and port of the Host header.

    The page is served over plain HTTP, and a browser sends its origin as scheme, host and port
    alone: an ``https://`` origin, a path (even ``/``), a query or a user name is another page's.
    """
    try:
        parts = urlsplit(origin)
        origin_port = parts.port
    except ValueError:
        return False
    extra = parts.path or parts.query or parts.fragment or "@" in parts.netloc
    if parts.scheme != "http" or not parts.hostname or extra:
        return False
    name, port = split_host(host_header)
    return parts.hostname == name and (origin_port or 80) == (port or 80)


def presented_token(path: str, query: bytes, headers: dict[bytes, bytes]) -> bytes:
    """The token a request carries, as raw bytes: ``?token=`` on ``/``, Bearer header, or cookie.

    The token in a URL is only taken on the page address, where the server swaps it for the
    cookie and redirects; WebSockets and other requests must use the cookie or the header. A
    token in the page address wins over an old cookie (the URL printed by a new run).
    """
    if path == "/":
        value = _query_value(query, b"token")
        if value:
            return value
    auth = headers.get(b"authorization", b"")
    if auth[:7].lower() == b"bearer ":
        return auth[7:].strip()
    return _cookie(headers.get(b"cookie", b""), TOKEN_COOKIE.encode()) or b""


def _query_value(query: bytes, name: bytes) -> bytes | None:
    """The first value of ``name`` in a raw query string, percent-decoded to bytes."""
    for part in query.split(b"&"):
        key, sep, value = part.partition(b"=")
        if sep and unquote_to_bytes(key.replace(b"+", b" ")) == name:
            return unquote_to_bytes(value.replace(b"+", b" "))
    return None


def _cookie(header: bytes, name: bytes) -> bytes | None:
    for part in header.split(b";"):
        key, sep, value = part.strip().partition(b"=")
        if sep and key == name:
            return value.strip().strip(b'"')
    return None


def token_matches(presented: bytes, token: str) -> bool:
    """Constant-time comparison of the presented bytes with the configured (ASCII) token."""
    return hmac.compare_digest(presented, token.encode("ascii"))


class AttemptLimiter:
    """Counts wrong tokens per client address and locks an address out after too many.

    Only different wrong tokens count: a page that keeps reconnecting with an old cookie is
    one failure, a guesser is many. ``clock`` is a monotonic time source in seconds (injected
    by tests). At most ``max_addresses`` addresses are remembered; the least recently seen are
    forgotten first.
    """

    WINDOW_S = 60.0
    """Failures older than this no longer count [s]."""
    LOCKOUT_S = 60.0
    """How long an address is refused after too many failures [s]."""

    def __init__(
        self,
        clock: Callable[[], float] = time.monotonic,
        max_failures: int = MAX_FAILED_ATTEMPTS,
        max_addresses: int = 4096,
    ) -> None:
        self.clock = clock
        self.max_failures = max_failures
        self.max_addresses = max_addresses
        self._failures: collections.OrderedDict[str, dict[bytes, float]] = collections.OrderedDict()
        self._locked_until: dict[str, float] = {}

    def __len__(self) -> int:
        return len(self._failures)

    def retry_after_s(self, address: str) -> float:
        """Seconds until ``address`` may try again; 0 when it is not locked out."""
        until = self._locked_until.get(address)
        if until is None:
            return 0.0
        left = until - self.clock()
        if left <= 0:
            del self._locked_until[address]
        return max(0.0, left)

    def failed(self, address: str, guess: bytes = b"") -> None:
        """Count the wrong token ``guess`` from ``address``; lock it out at ``max_failures``."""
        now = self.clock()
        digest = hashlib.sha256(guess).digest()[:8]
        recent = {
            d: t for d, t in self._failures.pop(address, {}).items() if now - t < self.WINDOW_S
        }
        recent[digest] = now
        self._failures[address] = recent
        if len(recent) >= self.max_failures:
            self._locked_until[address] = now + self.LOCKOUT_S
            self._failures[address] = {}
        while len(self._failures) > self.max_addresses:
            oldest, _ = self._failures.popitem(last=False)
            self._locked_until.pop(oldest, None)

    def succeeded(self, address: str) -> None:
        """Forget the failures of ``address`` after a right token."""
        self._failures.pop(address, None)


def lan_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback, read from its interfaces (no traffic).

    On Linux each interface is asked for its address; elsewhere the host name is resolved.
    """
    found = _interface_addresses()
    if not found:
        with contextlib.suppress(OSError):
            found = socket.gethostbyname_ex(socket.gethostname())[2]
    return [a for a in dict.fromkeys(found) if not ipaddress.ip_address(a).is_loopback]


def _interface_addresses() -> list[str]:
    try:
        import fcntl
    except ImportError:
        return []
    found: list[str] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        for _, name in socket.if_nameindex():
            with contextlib.suppress(OSError):
                packed = struct.pack("256s", name.encode()[:15])
                reply = fcntl.ioctl(probe.fileno(), _SIOCGIFADDR, packed)
                found.append(socket.inet_ntoa(reply[20:24]))
    return found


def is_wildcard(host: str) -> bool:
    """True for a bind address that listens on every interface (``0.0.0.0``, ``::``)."""
    try:
        return ipaddress.ip_address(host.strip("[]")).is_unspecified
    except ValueError:
        return False
