"""``swarmpaint bench bus``: the Zenoh bus between processes on this machine, measured in one run.

1. **Command latency.** A ``swarmpaint flight --backend bus`` process, a ``swarmpaint node``
   process flying its drones (simulated), and this process as their operator: each fleet command
   (``hover`` on a hovering swarm) is a Zenoh query to the flight process, run between two of its
   control ticks and answered; the commands are sent at phases spread evenly over the flight's
   tick (:data:`GOLDEN_FRACTION`). Two latencies from the query: to the answer (operator -> flight,
   which includes the wait for the flight's next tick, up to one control period), and to the
   arrival of the first setpoints the flight computed after running the command (operator ->
   flight -> node: this process subscribes to the node's setpoints as the node does, and the
   answer's ``applied_s`` says which setpoints came after; both processes read the machine's one
   monotonic clock).
2. **State fan-out.** For each size in ``--sizes``, one ``swarmpaint node`` process serves that
   many simulated drones and this process flies them as a :class:`BusBackend`, streaming
   setpoints at ``swarm.control_rate_hz`` for ``--seconds``: state messages received per second
   (the node's rate is the control rate when it keeps up), megabytes per second, and the share of
   ticks on time on this side (:func:`~swarmpaint.vehicles.clock.tick_lateness_s`).
"""

from __future__ import annotations

import argparse
import math
import socket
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
from swarmpaint.errors import ConfigError, DeviceError
from swarmpaint.files import write_text
from swarmpaint.vehicles.clock import LATE_TICK_PERIODS, tick_lateness_s

GOLDEN_FRACTION = 0.6180339887
"""Commands are sent at k * this fraction of a tick after the operator's own tick (mod 1): both
processes tick at the same rate on one clock, so without it every command would meet the flight's
loop at the same phase and the latency would measure that one phase."""
DESCRIPTION = "the bus across processes: command latency, state fan-out for 100-10 000 drones"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--commands``, ``--sizes``, ``--seconds``, ``--config``."""
    parser.add_argument(
        "--commands", type=number_type(int, 5, 100000), default=200, help="commands timed (200)"
    )
    parser.add_argument(
        "--sizes",
        default="100,1000,10000",
        help="drones per node, comma-separated (100,1000,10000)",
    )
    parser.add_argument(
        "--seconds", type=number_type(float, 1.0, 600.0, "s"), default=5.0, help="per size (5)"
    )
    parser.add_argument("--config", metavar="FILE", help="TOML configuration file")


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@contextmanager
def _children(argvs: list[list[str]], config_text: str) -> Iterator[Path]:
    """``swarmpaint`` child processes sharing one configuration file; yields that file."""
    with tempfile.TemporaryDirectory() as folder:
        path = write_text(Path(folder) / "bus.toml", config_text, "benchmark configuration")
        children = [
            subprocess.Popen(
                [sys.executable, "-m", "swarmpaint.app.cli", *argv, "--config", str(path)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for argv in argvs
        ]
        try:
            yield path
        finally:
            for child in children:
                child.terminate()
            for child in children:
                child.wait(timeout=60)


class _SetpointTap:
    """Arrival times [s, monotonic] of the setpoints sent to one node, by their send stamps."""

    def __init__(self) -> None:
        self._lock = threading.Condition()
        self._stamps_s: list[float] = []
        self._arrivals_s: list[float] = []

    def on_sample(self, sample: Any) -> None:
        from swarmpaint.bus.messages import decode_header

        arrived_s = time.monotonic()
        header = decode_header(sample.payload.to_bytes())
        with self._lock:
            self._stamps_s.append(header.t_s)
            self._arrivals_s.append(arrived_s)
            self._lock.notify_all()

    def first_after(self, stamp_s: float, timeout_s: float = 5.0) -> float:
        """When the first setpoints stamped after ``stamp_s`` arrived."""
        with self._lock:
            found = self._lock.wait_for(
                lambda: self._stamps_s and self._stamps_s[-1] > stamp_s, timeout_s
            )
            if not found:
                raise DeviceError(f"no setpoints reached the node within {timeout_s:g} s")
            k = int(np.searchsorted(self._stamps_s, stamp_s, side="right"))
            return self._arrivals_s[k]


def command_latency_s(cfg: Config, commands: int) -> tuple[np.ndarray, np.ndarray]:
    """Latencies [s] of ``commands`` hover commands to the answer and to the node (module doc, 1.)."""
    from swarmpaint.bus.remote import RemoteFleet
    from swarmpaint.bus.zenoh_session import open_session, setpoints_key

    endpoint = _free_endpoint()
    n = cfg.swarm.n_drones
    text = f'[swarm]\nn_drones = {n}\n[bus]\nendpoint = "{endpoint}"\n'
    node = ["node", "--name", "bench", "--drones", str(n)]
    with _children([["flight", "--backend", "bus"], node], text):
        operator = cfg.replace("bus", endpoint=endpoint, operator="bench", discover_timeout_s=120.0)
        bus = operator.bus
        fleet = RemoteFleet(operator)
        fleet.open()
        tap = _SetpointTap()
        session = open_session(bus, listen=False)
        subscriber = session.declare_subscriber(setpoints_key(bus.swarm, "bench"), tap.on_sample)
        try:
            fleet.take_off()
            answers, nodes = [], []
            period_s = 1.0 / cfg.swarm.control_rate_hz
            for k in range(commands):
                fleet.step(period_s)
                time.sleep(period_s * (k * GOLDEN_FRACTION % 1.0))  # spread over the flight's tick
                started = time.monotonic()
                fleet.hover()
                answers.append(time.monotonic() - started)
                nodes.append(tap.first_after(fleet.applied_s) - started)
        finally:
            subscriber.undeclare()
            session.close()
            fleet.close()
    return np.array(answers), np.array(nodes)


def fan_out(cfg: Config, n: int, seconds: float) -> dict[str, Any]:
    """State from one node of ``n`` drones to this process (module doc, 2.)."""
    from swarmpaint.bus.backend import BusBackend

    endpoint = _free_endpoint()
    side_m = math.ceil(math.sqrt(n)) * cfg.vehicle.floor_spacing_m + 1.0
    text = (
        f"[zone]\nsize_x_m = {side_m}\nsize_y_m = {side_m}\n[swarm]\nn_drones = {n}\n"
        f'[bus]\nendpoint = "{endpoint}"\n'
    )
    flying = cfg.replace("zone", size_x_m=side_m, size_y_m=side_m).replace("swarm", n_drones=n)
    flying = flying.replace("bus", endpoint=endpoint, discover_timeout_s=120.0)
    with _children([["node", "--name", "bench", "--drones", str(n)]], text):
        backend = BusBackend(flying)
        backend.open()
        try:
            hold = backend.state().positions_m
            rest, idle = np.zeros_like(hold), np.zeros(n, dtype=bool)
            period_s = 1.0 / cfg.swarm.control_rate_hz
            ticks = round(seconds * cfg.swarm.control_rate_hz)
            start_count, start_bytes = backend.received, backend.received_bytes
            starts_s = np.zeros(ticks)
            for k in range(ticks):
                starts_s[k] = time.perf_counter()
                backend.send_setpoints(hold, rest, idle)
                backend.advance(period_s)
            elapsed_s = time.perf_counter() - starts_s[0]
            late_s = tick_lateness_s(starts_s, period_s)
            count = backend.received - start_count
            size = backend.received_bytes - start_bytes
        finally:
            backend.close()
    return {
        "drones": n,
        "state_messages_per_s": round(count / elapsed_s, 1),
        "megabytes_per_s": round(size / elapsed_s / 1e6, 3),
        "bytes_per_message": round(size / max(count, 1)),
        "ticks_on_time": round(float(np.mean(late_s < LATE_TICK_PERIODS * period_s)), 4),
    }


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 1 or max(sizes) > 100000:
        raise ConfigError(f"--sizes {text!r}: expected drone counts 1-100000, e.g. 100,1000")
    return sizes


def _ms(seconds: float | np.floating[Any]) -> float:
    return round(float(seconds) * 1e3, 2)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Both measurements (module docstring)."""
    cfg = load(args.config)
    sizes = _sizes(args.sizes)
    answer_s, node_s = command_latency_s(cfg, args.commands)
    return {
        "control_rate_hz": cfg.swarm.control_rate_hz,
        "command_latency": {
            "commands": int(answer_s.size),
            "median_ms": _ms(np.median(answer_s)),
            "p99_ms": _ms(np.percentile(answer_s, 99)),
            "to_node_median_ms": _ms(np.median(node_s)),
            "to_node_p99_ms": _ms(np.percentile(node_s, 99)),
        },
        "fan_out": [fan_out(cfg, n, args.seconds) for n in sizes],
    }


def format_text(result: dict[str, Any]) -> str:
    """The figures as lines of text."""
    c = result["command_latency"]
    lines = [
        "Zenoh bus between processes on this machine",
        f"  command operator -> flight -> answer: median {c['median_ms']} ms, p99 {c['p99_ms']} ms "
        f"({c['commands']} commands; includes the wait for the flight's next tick)",
        f"  command operator -> flight -> node: median {c['to_node_median_ms']} ms, "
        f"p99 {c['to_node_p99_ms']} ms (first setpoints computed after the command)",
        f"  state fan-out, one node -> flight, at {result['control_rate_hz']:g} Hz:",
    ]
    for row in result["fan_out"]:
        lines.append(
            f"    {row['drones']:6d} drones: {row['state_messages_per_s']} messages/s, "
            f"{row['megabytes_per_s']} MB/s ({row['bytes_per_message']} B each), "
            f"{100 * row['ticks_on_time']:.1f} % of ticks on time"
        )
    return "\n".join(lines)
