"""``swarmpaint bench crazyflie``: the Crazyflie link measured over the emulator, in one run.

The emulator runs in a process of its own (``swarmpaint crazyflie emulate``), as a radio's drones
would, and the real cflib talks to it over udp on this machine.

1. **Round trip.** One drone on the floor; cflib streams full-state setpoints at the control rate,
   each with a new target x (1 mm apart), and logs the firmware's ``ctrltarget.x`` at 100 Hz. A
   setpoint's round trip is from its send to the first log packet that carries it: uplink, the
   firmware's handling, the wait for the next log period, downlink. Median and p99.
2. **Streaming capacity.** For each size in ``--sizes``, the :class:`CrazyflieBackend` streams one
   setpoint per drone per tick at ``swarm.control_rate_hz`` for ``--seconds``. A size keeps up when
   at least 98 % of the ticks are on time (:func:`~swarmpaint.vehicles.clock.tick_lateness_s`)
   and no drone is lost (a state log older than ``crazyflie.link_timeout_s``); the largest size
   that keeps up is reported.
   Both processes share this machine's cores, so the figure is a floor for a radio setup.
"""

from __future__ import annotations

import argparse
import logging
import math
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from swarmpaint.config import Config, load, number_type
from swarmpaint.errors import DeviceError
from swarmpaint.files import write_text
from swarmpaint.vehicles.clock import LATE_TICK_PERIODS, tick_lateness_s
from swarmpaint.vehicles.crazyflie import CrazyflieBackend, init_drivers, stop_link_statistics

DESCRIPTION = (
    "Crazyflie link over the emulator: setpoint-to-state round trip, drones streamed at 50 Hz"
)
ON_TIME_SHARE = 0.98
"""A size keeps up when at least this share of its ticks are on time."""
MARKER_STEP_M = 0.001
"""Each round-trip setpoint's target x is this much past the previous one [m]."""
_LOG_PERIOD_MS = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--samples``, ``--sizes``, ``--seconds``, ``--config``."""
    parser.add_argument(
        "--samples",
        type=number_type(int, 10, 100000),
        default=500,
        help="setpoints timed for the round trip (500)",
    )
    parser.add_argument(
        "--sizes",
        default="5,10,20,40",
        help="drone counts to stream to, comma-separated, smallest first (5,10,20,40)",
    )
    parser.add_argument(
        "--seconds",
        type=number_type(float, 1.0, 600.0, "s"),
        default=5.0,
        help="streaming time per size [s] (5)",
    )
    parser.add_argument(
        "--config", metavar="FILE", help="TOML configuration file (its zone is sized per run)"
    )


def zone_side_m(n_drones: int, cfg: Config) -> float:
    """Side [m] of a square zone whose floor holds ``n_drones`` on the start grid."""
    columns = math.ceil(math.sqrt(n_drones))
    return round((columns - 1) * cfg.vehicle.floor_spacing_m + 2 * cfg.zone.margin_m + 0.5, 1)


@contextmanager
def emulator_process(n_drones: int, side_m: float) -> Iterator[list[str]]:
    """``n_drones`` emulated Crazyflies in a child process on free udp ports, in a square zone of
    ``side_m``; yields their URIs."""
    with tempfile.TemporaryDirectory() as folder:
        config = write_text(
            Path(folder) / "zone.toml",
            f"[zone]\nsize_x_m = {side_m}\nsize_y_m = {side_m}\n",
            "emulator configuration",
        )
        argv = [sys.executable, "-m", "swarmpaint.app.cli", "crazyflie", "emulate"]
        argv += ["--drones", str(n_drones), "--port", "0", "--config", str(config)]
        child = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert child.stdout is not None
            uris = []
            for line in child.stdout:
                if line.startswith("udp://"):
                    uris.append(line.strip())
                if len(uris) == n_drones:
                    break
            if len(uris) != n_drones:
                error = child.stderr.read() if child.stderr else ""
                raise DeviceError(f"the emulator did not start: {error.strip()[-300:]}")
            yield uris
        finally:
            child.terminate()
            child.wait(timeout=10)


def round_trip_s(uri: str, samples: int, rate_hz: float) -> np.ndarray:
    """Round trips [s] of ``samples`` setpoints streamed to ``uri`` at ``rate_hz`` (module doc)."""
    init_drivers()
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.log import LogConfig
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    sent_s: dict[int, float] = {}
    trips: list[float] = []
    seen = threading.Condition()

    def received(_t_ms: int, data: dict[str, float], _block: Any) -> None:
        marker = round(data["ctrltarget.x"] / MARKER_STEP_M)
        with seen:
            if marker in sent_s:
                trips.append(time.perf_counter() - sent_s.pop(marker))
                seen.notify_all()

    with SyncCrazyflie(uri, cf=Crazyflie(rw_cache=None)) as scf:
        cf = scf.cf
        block = LogConfig(name="round_trip", period_in_ms=_LOG_PERIOD_MS)
        block.add_variable("ctrltarget.x", "float")
        cf.log.add_config(block)
        block.data_received_cb.add_callback(received)
        block.start()
        cf.supervisor.send_arming_request(True)
        period_s = 1.0 / rate_hz
        next_s = time.perf_counter()
        for k in range(1, samples + 1):
            with seen:
                sent_s[k] = time.perf_counter()
            x_m = k * MARKER_STEP_M
            cf.commander.send_full_state_setpoint(
                (x_m, 0.0, 0.0), (0, 0, 0), (0, 0, 0), (0, 0, 0, 1), 0, 0, 0
            )
            next_s += period_s
            time.sleep(max(0.0, next_s - time.perf_counter()))
        with seen:
            seen.wait_for(lambda: not sent_s or len(trips) >= samples, timeout=1.0)
        cf.commander.send_stop_setpoint()
        block.stop()
        stop_link_statistics(cf)
    return np.array(trips)


def stream(cfg: Config, uris: list[str], seconds: float, side_m: float) -> dict[str, Any]:
    """Stream setpoints to every drone of ``uris`` for ``seconds`` (module doc, 2.)."""
    cfg = cfg.replace("crazyflie", uris=uris, connect_timeout_s=120.0)
    cfg = cfg.replace("zone", size_x_m=side_m, size_y_m=side_m)
    rate_hz = cfg.swarm.control_rate_hz
    period_s = 1.0 / rate_hz
    with CrazyflieBackend(cfg) as backend:
        hold = backend.state().positions_m
        velocities = np.zeros_like(hold)
        active = np.ones(len(uris), dtype=bool)
        ticks = round(seconds * rate_hz)
        starts_s = np.zeros(ticks)
        for k in range(ticks):
            starts_s[k] = time.perf_counter()
            backend.send_setpoints(hold, velocities, active)
            backend.advance(period_s)
        late_s = tick_lateness_s(starts_s, period_s)
        state = backend.state()
        backend.send_setpoints(hold, velocities, ~active)
    lost = 0 if state.withdrawn is None else int(state.withdrawn.sum())
    on_time = float(np.mean(late_s < LATE_TICK_PERIODS * period_s))
    return {
        "drones": len(uris),
        "ticks": ticks,
        "on_time_share": round(on_time, 4),
        "late_p99_ms": round(float(np.percentile(late_s, 99)) * 1e3, 2),
        "lost_drones": lost,
        "keeps_up": on_time >= ON_TIME_SHARE and lost == 0,
    }


def _sizes(text: str) -> list[int]:
    from swarmpaint.errors import ConfigError

    try:
        sizes = sorted({int(part) for part in text.split(",") if part.strip()})
    except ValueError:
        sizes = []
    if not sizes or sizes[0] < 1 or sizes[-1] > 1000:
        raise ConfigError(f"--sizes {text!r}: expected drone counts 1-1000, e.g. 5,10,20")
    return sizes


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Both measurements (module docstring)."""
    cfg = load(args.config)
    sizes = _sizes(args.sizes)
    logging.getLogger("cflib").setLevel(logging.CRITICAL)
    with emulator_process(1, zone_side_m(1, cfg)) as uris:
        trips_s = round_trip_s(uris[0], args.samples, cfg.swarm.control_rate_hz)
    streamed = []
    for n in sizes:
        side_m = zone_side_m(n, cfg)
        with emulator_process(n, side_m) as uris:
            streamed.append(stream(cfg, uris, args.seconds, side_m))
        if not streamed[-1]["keeps_up"]:
            break
    kept = [s["drones"] for s in streamed if s["keeps_up"]]
    return {
        "round_trip": {
            "samples": int(trips_s.size),
            "sent": args.samples,
            "median_ms": round(float(np.median(trips_s)) * 1e3, 2) if trips_s.size else None,
            "p99_ms": round(float(np.percentile(trips_s, 99)) * 1e3, 2) if trips_s.size else None,
            "log_period_ms": _LOG_PERIOD_MS,
        },
        "control_rate_hz": cfg.swarm.control_rate_hz,
        "streaming": streamed,
        "most_drones_kept_up": max(kept) if kept else 0,
    }


def format_text(result: dict[str, Any]) -> str:
    """The figures as lines of text."""
    trip = result["round_trip"]
    lines = [
        "Crazyflie link over the emulator (another process, udp on this machine)",
        f"  setpoint -> state round trip: median {trip['median_ms']} ms, p99 {trip['p99_ms']} ms "
        f"({trip['samples']} of {trip['sent']} setpoints seen; log period {trip['log_period_ms']}"
        " ms)",
        f"  streaming at {result['control_rate_hz']:g} Hz:",
    ]
    for s in result["streaming"]:
        lines.append(
            f"    {s['drones']:4d} drones: {100 * s['on_time_share']:.1f} % of ticks on time, "
            f"late p99 {s['late_p99_ms']} ms, {s['lost_drones']} lost -> "
            + ("keeps up" if s["keeps_up"] else "falls behind")
        )
    lines.append(
        f"  most drones one process streams to at the control rate: {result['most_drones_kept_up']}"
    )
    return "\n".join(lines)
