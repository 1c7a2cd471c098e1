"""Motion capture: every drone's pose from a motion-capture system, handed on as it arrives.

The ``motioncapture`` package (the one Crazyswarm2 uses) speaks to Vicon, OptiTrack, Qualisys,
VRPN, ... (``mocap.type``); its ``mock`` type serves fixed bodies for tests. A
:class:`MocapStream` reads frames in its own thread and calls ``send(drone, position_m,
quaternion_xyzw)`` for each drone's rigid body in each frame; the Crazyflie backend sends that to the
drone as its external pose. :meth:`MocapStream.ages_s` says how old each drone's last pose is, so a
body that the cameras lose (or a system that stops) is noticed within ``mocap.lost_after_s``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from swarmpaint.config import MocapConfig
from swarmpaint.errors import DeviceError

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
PoseSink = Callable[[int, FloatArray, FloatArray], None]
"""``send(drone, position_m (3,), quaternion_xyzw (4,))``."""

_MAX_NORM_ERROR = 0.1
"""A quaternion further than this from unit length is no rotation (an occluded body's zeros):
the body is taken as unseen in that frame. One within it is normalized before it is sent."""


def body_names(cfg: MocapConfig, n_drones: int) -> list[str]:
    """The rigid body of each drone: ``mocap.rigid_bodies``, or ``cf1`` ... ``cfN``."""
    return list(cfg.rigid_bodies) if cfg.rigid_bodies else [f"cf{i + 1}" for i in range(n_drones)]


class MocapStream:
    """Poses of ``bodies`` (one name per drone) from the system ``cfg`` names, in a thread."""

    def __init__(
        self,
        cfg: MocapConfig,
        bodies: Sequence[str],
        send: PoseSink,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self._cfg = cfg
        self._index = {name: i for i, name in enumerate(bodies)}
        self._send = send
        self._monotonic = monotonic
        self._seen_s = np.full(len(bodies), -np.inf)
        self._frames = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def start(self, timeout_s: float = 10.0) -> None:
        """Connect to the system and start reading; DeviceError when it cannot be reached, or
        does not answer within ``timeout_s`` (a client that blocks while holding Python's lock,
        as motioncapture's Vicon client does for a host with no server, cannot be timed out)."""
        options = {"hostname": self._cfg.hostname}
        if self._cfg.type == "mock":
            options = {"rigid_bodies": self._cfg.mock_rigid_bodies}
        import motioncapture  # a compiled extension: loaded only when a system is configured

        result: list[object] = []

        def connect() -> None:
            try:
                result.append(motioncapture.connect(self._cfg.type, options))
            except Exception as exc:  # motioncapture raises RuntimeError and others
                result.append(exc)

        connecting = threading.Thread(target=connect, name="mocap-connect", daemon=True)
        connecting.start()
        connecting.join(timeout_s)
        where = f" at {self._cfg.hostname}" if self._cfg.hostname else ""
        what = f"the {self._cfg.type} motion-capture system{where}"
        hint = "check mocap.type and mocap.hostname and that the system is streaming"
        if not result:
            raise DeviceError(f"no answer from {what} within {timeout_s:g} s; {hint}")
        if isinstance(result[0], Exception):
            raise DeviceError(f"cannot connect to {what}: {result[0]}; {hint}") from result[0]
        self._thread = threading.Thread(
            target=self._read, args=(result[0],), name="mocap", daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        """Stop reading (the thread ends after the frame it waits for)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    @property
    def frames(self) -> int:
        """Frames read so far."""
        return self._frames

    def ages_s(self) -> FloatArray:
        """``(n,)`` seconds since each drone's last pose; ``inf`` for a body never seen."""
        with self._lock:
            seen = self._seen_s.copy()
        return self._monotonic() - seen

    def _read(self, system: object) -> None:
        try:
            while not self._stop.is_set():
                system.waitForNextFrame()  # type: ignore[attr-defined]
                self._deliver(system.rigidBodies)  # type: ignore[attr-defined]
        except Exception:  # the stream ends; ages_s grows and the backend lands the swarm
            log.exception("motion capture stopped")

    def _deliver(self, bodies: dict[str, object]) -> None:
        now_s = self._monotonic()
        self._frames += 1
        for name, body in bodies.items():
            i = self._index.get(name)
            if i is None:
                continue
            position = np.asarray(body.position, dtype=np.float64)  # type: ignore[attr-defined]
            q = body.rotation  # type: ignore[attr-defined]
            quaternion = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
            length = float(np.linalg.norm(quaternion))
            if not (np.all(np.isfinite(position)) and abs(length - 1.0) < _MAX_NORM_ERROR):
                continue  # a system reports a body it cannot see as NaN, or as zeros
            quaternion /= length
            with self._lock:
                self._seen_s[i] = now_s
            self._send(i, position, quaternion)
