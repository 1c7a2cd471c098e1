"""Stop signals: SIGINT, SIGTERM and SIGHUP end a run as Ctrl-C does, and never cut a write in two.

A run stopped by a service manager (SIGTERM) or a closed terminal (SIGHUP) must land the fleet and
close its files exactly as after Ctrl-C. :func:`stop_on_signals` turns those signals into
:class:`Interrupted` in the main thread; :func:`signals_deferred` marks a block (a tick written to
a recording, a transaction of the study database) that a signal waits for instead of cutting it.
"""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType

log = logging.getLogger(__name__)


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP (or SIGINT) under :func:`stop_on_signals`: stop as Ctrl-C does."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name


STOP_SIGNALS = tuple(
    s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None
)
"""The signals that stop a run: Ctrl-C, a service manager's stop, a closed terminal."""


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """While inside, :data:`STOP_SIGNALS` raise :class:`Interrupted` in the main thread, once.

    So a ``kill`` stops a run exactly as Ctrl-C does: the loop ends, the fleet lands, the
    recording is closed and the run is reported. A second signal while that happens is only
    logged, so the landing and the files are finished. Outside the main thread it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[str] = []

    def handler(signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if received:
            log.warning("%s: already stopping (landing, closing files)", name)
            return
        received.append(name)
        if _deferral.depth:
            _deferral.pending = name
            return
        raise Interrupted(name)

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)
        _deferral.pending = None


@dataclass
class _Deferral:
    depth: int = 0
    pending: str | None = None


_deferral = _Deferral()
"""Open :func:`signals_deferred` blocks of the main thread, and the signal one of them holds."""


@contextmanager
def signals_deferred() -> Iterator[None]:
    """A block that a stop signal under :func:`stop_on_signals` does not cut in two: the signal
    raises :class:`Interrupted` where the block ends instead of wherever it came.

    The run loop hands each tick to its listeners (the recording, the live view) and its report
    inside one, so a recording stopped by a signal holds whole ticks: never a tick's hand frames
    without their gestures, nor half a message. Keep the block short; Ctrl-C waits for it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _deferral.depth += 1
    try:
        yield
    finally:
        _deferral.depth -= 1
    if _deferral.depth == 0 and _deferral.pending is not None:
        name, _deferral.pending = _deferral.pending, None
        raise Interrupted(name)
