"""Measures the operator server: snapshot encoding cost and publish-to-page latency.

Run with ``swarmpaint ui-bench [--drones 3 100 1000] [--frames 150] [--json]``. It starts an
:class:`~swarmpaint.ui.server.OperatorServer` on a free loopback port, connects one WebSocket client
in the same process, and reports (all in one run, on this machine):

- the time to encode one SNAPSHOT-shaped dict with ``n`` drones to strict JSON, and its size;
- the latency from :meth:`OperatorServer.publish` to the client receiving the text, at a 30 Hz
  publish rate (the operator screen's rate), median and 95th percentile;
- under a burst (publishing as fast as possible), the share of snapshots a page receives: latest
  wins, so a slow page skips frames instead of falling behind.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from typing import Any

import numpy as np
from websockets.sync.client import connect

from swarmpaint.config import number_type
from swarmpaint.ui.protocol import encode_snapshot
from swarmpaint.ui.server import OperatorServer

logger = logging.getLogger(__name__)

DESCRIPTION = "operator server: snapshot encoding cost, publish-to-page latency, burst delivery"


def snapshot_for(n_drones: int, t_s: float = 0.0) -> dict[str, Any]:
    """A SNAPSHOT-shaped dict with ``n_drones`` drones, a hand and a 200-point path."""
    rng = np.random.default_rng(0)
    positions = rng.uniform(-1.0, 1.0, (n_drones, 3))
    return {
        "t_s": t_s,
        "mode": "draw",
        "phase": "following_path",
        "camera": {
            "width_px": 640,
            "height_px": 480,
            "image_jpeg_b64": None,
            "hands": [{"landmarks_px": rng.uniform(0, 480, (21, 2)), "handedness": "right"}],
        },
        "gesture": {"name": "one", "confidence": 0.97, "stable": "one", "held_s": 1.0},
        "pending": None,
        "path": {"strokes_px": [rng.uniform(0, 480, (200, 2))], "processed_m": positions[:200]},
        "drones": {"positions_m": positions, "airborne": np.ones(n_drones, dtype=bool)},
        "targets_m": positions,
        "status": {"airborne": n_drones, "n_drones": n_drones, "min_separation_m": 0.4},
        "zone": {"size_m": [2.0, 2.0, 2.0]},
        "events": ["take_off", "draw_mode"],
    }


def encode_cost(n_drones: int, repeats: int = 50) -> dict[str, float]:
    """Median encode time [ms] and size [kB] of one snapshot with ``n_drones`` drones."""
    snap = snapshot_for(n_drones)
    times_s = []
    for _ in range(repeats):
        start = time.perf_counter()
        text = encode_snapshot(snap)
        times_s.append(time.perf_counter() - start)
    return {
        "n_drones": n_drones,
        "encode_ms": 1e3 * float(np.median(times_s)),
        "size_kb": len(text) / 1024,
    }


def latency(server: OperatorServer, frames: int, rate_hz: float = 30.0) -> dict[str, float]:
    """Publish-to-receive latency [ms] over a loopback WebSocket at ``rate_hz``."""
    url = f"ws://127.0.0.1:{server.port}/ws"
    sent: dict[int, float] = {}
    delays_ms: list[float] = []
    with connect(url, proxy=None, open_timeout=5) as ws:
        for i in range(frames):
            sent[i] = time.perf_counter()
            server.publish({"t_s": float(i), "seq": i})
            message = json.loads(ws.recv(timeout=5))
            delays_ms.append(1e3 * (time.perf_counter() - sent[message["seq"]]))
            time.sleep(max(0.0, 1.0 / rate_hz - (time.perf_counter() - sent[i])))
    arr = np.asarray(delays_ms)
    return {
        "rate_hz": rate_hz,
        "median_ms": float(np.median(arr)),
        "p95_ms": float(np.percentile(arr, 95)),
    }


def burst(server: OperatorServer, frames: int, n_drones: int) -> dict[str, float]:
    """Share of snapshots one page receives when ``frames`` are published back to back."""
    received: list[int] = []
    done = threading.Event()
    with connect(f"ws://127.0.0.1:{server.port}/ws", proxy=None, open_timeout=5) as ws:
        server.publish({"seq": -1})
        json.loads(ws.recv(timeout=5))

        def reader() -> None:
            while not done.is_set():
                seq = json.loads(ws.recv(timeout=5))["seq"]
                received.append(seq)
                if seq == frames - 1:
                    done.set()

        thread = threading.Thread(target=reader, daemon=True)
        thread.start()
        start = time.perf_counter()
        snap = snapshot_for(n_drones)
        for i in range(frames):
            server.publish({**snap, "seq": i})
        elapsed_s = time.perf_counter() - start
        done.wait(10)
        thread.join(5)
    return {
        "n_drones": n_drones,
        "published": frames,
        "received": len(received),
        "publish_rate_hz": frames / elapsed_s,
        "last_received": received[-1] == frames - 1,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the measurement."""
    parser.add_argument(
        "--drones",
        type=number_type(int, 1, 1_000_000),
        nargs="+",
        default=[3, 100, 1000],
        help="swarm sizes of the encoded snapshots",
    )
    parser.add_argument(
        "--frames",
        type=number_type(int, 1, 1_000_000),
        default=150,
        help="snapshots per measurement",
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """All measurements of this module, in one run."""
    drones: list[int] = args.drones
    logger.info("measuring the operator server with %s drones", drones)
    with OperatorServer(port=0) as server:
        return {
            "encode": [encode_cost(n) for n in drones],
            "latency": latency(server, args.frames),
            "burst": burst(server, args.frames, drones[-1]),
        }


def format_text(result: dict[str, Any]) -> str:
    """The measurements as a short table."""
    lines = ["snapshot encoding (strict JSON):"]
    lines += [
        f"  {e['n_drones']:>6} drones: {e['encode_ms']:7.3f} ms, {e['size_kb']:8.1f} kB"
        for e in result["encode"]
    ]
    lat = result["latency"]
    lines.append(
        f"publish -> page over loopback WebSocket at {lat['rate_hz']:.0f} Hz: "
        f"median {lat['median_ms']:.2f} ms, p95 {lat['p95_ms']:.2f} ms"
    )
    b = result["burst"]
    lines.append(
        f"burst of {b['published']} snapshots ({b['n_drones']} drones) at "
        f"{b['publish_rate_hz']:.0f} Hz: page received {b['received']} "
        f"(latest wins; newest delivered: {b['last_received']})"
    )
    return "\n".join(lines)
