"""Measures the operator server: snapshot encoding cost, publish-to-page latency, slow pages.

Run with ``swarmpaint bench ui [--drones 3 100 1000 16000] [--frames 150] [--json]``. It starts an
:class:`~swarmpaint.ui.server.OperatorServer` on a free loopback port and reads it from a page
that runs in a separate process, as a browser would (a page thread inside this process would
share the interpreter lock with the publisher and the server, and the figure would measure that
contention instead of the server). It reports, all in one run on this machine:

- the time to encode one SNAPSHOT-shaped dict with ``n`` drones to the binary frame the pages
  get (:func:`~swarmpaint.ui.protocol.encode_frame`) and to all-JSON text, and their sizes (the
  drawn path, sent once per change, is not part of it);
- the latency from :meth:`OperatorServer.publish` to the page receiving the text, at a 30 Hz
  publish rate (the operator screen's rate), median and 95th percentile;
- a slow page: snapshots of the largest swarm published at 30 Hz to a page that takes
  ``--page-ms`` (plus its own parsing) to handle each one, once acknowledging each snapshot as
  the operator screen does, once not. With acknowledgements latest wins: the page receives
  what it can take at its own pace and is never more than ``MAX_UNACKED`` frames behind; without,
  it works through a queue of old snapshots and falls ever further behind (the socket buffers
  hold seconds of them);
- a burst: the same snapshots published back to back as fast as they can be encoded; the page
  gets the newest one and as many before it as it can take in the meantime.

Times are taken with ``time.monotonic`` (CLOCK_MONOTONIC on Linux, one clock for both processes).
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from swarmpaint.config import number_type
from swarmpaint.ui.protocol import ACK, encode_frame, encode_snapshot, read_message
from swarmpaint.ui.server import OperatorServer

logger = logging.getLogger(__name__)

DESCRIPTION = "operator server: snapshot encoding, publish-to-page latency, slow page, burst"
PAGE_TIMEOUT_S = 10.0
"""Longest wait for a message at the page before it gives up [s]."""
ACK_TEXT = json.dumps(ACK)
"""What the page sends once it has handled a snapshot, as the operator screen does."""
RATE_HZ = 30.0
"""Publish rate of the latency and slow-page measurements (the operator screen's rate) [Hz]."""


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


def encode_cost(n_drones: int, repeats: int = 20) -> dict[str, float]:
    """Median encode time [ms] and size [kB] of one snapshot (without its path): as the binary
    frame pages get, and as all-JSON text (what pages got before, and what ``/api/snapshot``
    serves)."""
    snap = {k: v for k, v in snapshot_for(n_drones).items() if k != "path"}
    out: dict[str, float] = {"n_drones": n_drones}
    for name, encode in (("frame", encode_frame), ("json", encode_snapshot)):
        times_s = []
        for _ in range(repeats):
            start = time.perf_counter()
            data = encode(snap)
            times_s.append(time.perf_counter() - start)
        out[f"{name}_ms"] = 1e3 * float(np.median(times_s))
        out[f"{name}_kb"] = len(data) / 1024
    return out


def page(url: str, results: Connection, page_s: float, last_seq: int, acks: bool = True) -> None:
    """A page in its own process: receive snapshots, take ``page_s`` over each, acknowledge it.

    Sends ``"ready"`` once connected, then a list of ``(seq, monotonic receive time)`` after the
    snapshot ``last_seq`` (or after :data:`PAGE_TIMEOUT_S` without a message). Snapshots without
    a ``seq`` of 0 or more (the path, the one left from the measurement before) are skipped.
    """
    arrivals: list[tuple[int, float]] = []
    with connect(url, proxy=None, open_timeout=5, max_size=None) as ws:
        results.send("ready")
        try:
            while True:
                message = read_message(ws.recv(timeout=PAGE_TIMEOUT_S))
                if message.get("type") == "path":
                    continue
                seq = int(message.get("seq", -1))
                if seq >= 0:
                    arrivals.append((seq, time.monotonic()))
                    if seq == last_seq:
                        break
                    time.sleep(page_s)
                if acks:
                    ws.send(ACK_TEXT)
        except (TimeoutError, ConnectionClosed):
            pass
    results.send(arrivals)


def _with_page(
    server: OperatorServer, page_s: float, frames: int, publish_all: Any, acks: bool = True
) -> tuple[list[float], list[tuple[int, float]]]:
    """Run a page process, call ``publish_all()`` (returns publish times), collect arrivals."""
    server.publish({"seq": -1})
    context = multiprocessing.get_context("spawn")
    ours, theirs = context.Pipe()
    url = f"ws://127.0.0.1:{server.port}/ws"
    process = context.Process(
        target=page, args=(url, theirs, page_s, frames - 1, acks), daemon=True
    )
    process.start()
    try:
        if not ours.poll(30.0) or ours.recv() != "ready":
            raise TimeoutError("the benchmark page process did not connect")
        published: list[float] = publish_all()
        arrivals: list[tuple[int, float]] = ours.recv() if ours.poll(60.0) else []
    finally:
        process.join(10)
        if process.is_alive():
            process.terminate()
    return published, arrivals


def _paced(server: OperatorServer, snap: dict[str, Any], frames: int) -> Any:
    def publish_all() -> list[float]:
        times: list[float] = []
        start = time.monotonic()
        for i in range(frames):
            time.sleep(max(0.0, start + i / RATE_HZ - time.monotonic()))
            times.append(time.monotonic())
            server.publish({**snap, "seq": i})
        return times

    return publish_all


def latency(server: OperatorServer, frames: int) -> dict[str, float]:
    """Publish-to-receive latency [ms] of small snapshots published at :data:`RATE_HZ`."""
    published, arrivals = _with_page(server, 0.0, frames, _paced(server, {"t_s": 0.0}, frames))
    delays_ms = np.array([1e3 * (t - published[seq]) for seq, t in arrivals])
    return {
        "rate_hz": RATE_HZ,
        "received": len(arrivals),
        "published": frames,
        "median_ms": float(np.median(delays_ms)) if delays_ms.size else float("nan"),
        "p95_ms": float(np.percentile(delays_ms, 95)) if delays_ms.size else float("nan"),
    }


def _staleness(published: list[float], arrivals: list[tuple[int, float]]) -> int:
    """Most frames by which a received snapshot was behind the newest one published by then."""
    times = np.asarray(published)
    behind = [int(np.searchsorted(times, t, side="right")) - 1 - seq for seq, t in arrivals]
    return max(behind, default=0)


def slow_page(
    server: OperatorServer, frames: int, n_drones: int, page_ms: float, acks: bool
) -> dict[str, Any]:
    """A page that takes ``page_ms`` per snapshot, fed at :data:`RATE_HZ`."""
    snap = snapshot_for(n_drones)
    publish_all = _paced(server, snap, frames)
    published, arrivals = _with_page(server, page_ms / 1e3, frames, publish_all, acks)
    span_s = arrivals[-1][1] - arrivals[0][1] if len(arrivals) > 1 else float("nan")
    behind = _staleness(published, arrivals)
    return {
        "n_drones": n_drones,
        "page_ms": page_ms,
        "acks": acks,
        "rate_hz": RATE_HZ,
        "published": frames,
        "received": len(arrivals),
        "page_rate_hz": (len(arrivals) - 1) / span_s if span_s > 0 else float("nan"),
        "max_frames_behind": behind,
        "max_behind_ms": 1e3 * behind / RATE_HZ,
        "last_received": bool(arrivals) and arrivals[-1][0] == frames - 1,
    }


def burst(server: OperatorServer, frames: int, n_drones: int) -> dict[str, Any]:
    """``frames`` snapshots published back to back to a page that takes no time per snapshot."""
    snap = snapshot_for(n_drones)

    def publish_all() -> list[float]:
        times = []
        for i in range(frames):
            times.append(time.monotonic())
            server.publish({**snap, "seq": i})
        return times

    published, arrivals = _with_page(server, 0.0, frames, publish_all)
    elapsed_s = max(published[-1] - published[0], 1e-9)
    return {
        "n_drones": n_drones,
        "published": frames,
        "received": len(arrivals),
        "publish_rate_hz": (frames - 1) / elapsed_s,
        "max_frames_behind": _staleness(published, arrivals),
        "last_received": bool(arrivals) and arrivals[-1][0] == frames - 1,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the measurement."""
    parser.add_argument(
        "--drones",
        type=number_type(int, 1, 1_000_000),
        nargs="+",
        default=[3, 100, 1000, 16000],
        help="swarm sizes of the encoded snapshots",
    )
    parser.add_argument(
        "--frames",
        type=number_type(int, 1, 1_000_000),
        default=150,
        help="snapshots per measurement",
    )
    parser.add_argument(
        "--page-ms",
        type=number_type(float, 0.0, 60_000.0),
        default=50.0,
        help="time the slow page takes per snapshot [ms]",
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """All measurements of this module, in one run."""
    drones: list[int] = args.drones
    logger.info("measuring the operator server with %s drones", drones)
    with OperatorServer(port=0) as server:
        return {
            "encode": [encode_cost(n) for n in drones],
            "latency": latency(server, args.frames),
            "slow_page": slow_page(server, args.frames, drones[-1], args.page_ms, acks=True),
            "slow_page_no_acks": slow_page(
                server, args.frames, drones[-1], args.page_ms, acks=False
            ),
            "burst": burst(server, args.frames, drones[-1]),
        }


def format_text(result: dict[str, Any]) -> str:
    """The measurements as a short table."""
    lines = ["snapshot encoding (path sent apart):"]
    lines += [
        f"  {e['n_drones']:>6} drones: binary frame {e['frame_ms']:7.3f} ms, "
        f"{e['frame_kb']:8.1f} kB; all JSON {e['json_ms']:7.3f} ms, {e['json_kb']:8.1f} kB "
        f"({e['json_ms'] / max(e['frame_ms'], 1e-9):.1f}x the time)"
        for e in result["encode"]
    ]
    lat = result["latency"]
    lines.append(
        f"publish -> page (another process) over loopback WebSocket at {lat['rate_hz']:.0f} Hz: "
        f"median {lat['median_ms']:.2f} ms, p95 {lat['p95_ms']:.2f} ms "
        f"({lat['received']} of {lat['published']} received)"
    )
    for key, how in (("slow_page", "acknowledging"), ("slow_page_no_acks", "not acknowledging")):
        s = result[key]
        lines.append(
            f"slow page, {how} ({s['page_ms']:.0f} ms a snapshot, {s['n_drones']} drones, "
            f"{s['rate_hz']:.0f} Hz): received {s['received']} of {s['published']} at "
            f"{s['page_rate_hz']:.1f} Hz, at most {s['max_frames_behind']} frame(s) "
            f"({s['max_behind_ms']:.0f} ms) behind, newest delivered: {s['last_received']}"
        )
    b = result["burst"]
    lines.append(
        f"burst of {b['published']} snapshots ({b['n_drones']} drones) at "
        f"{b['publish_rate_hz']:.0f} Hz: page received {b['received']}, at most "
        f"{b['max_frames_behind']} frame(s) behind, newest delivered: {b['last_received']}"
    )
    return "\n".join(lines)
