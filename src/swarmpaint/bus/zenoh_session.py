"""Opening a Zenoh session the SwarmPaint way, and the key expressions of one swarm.

Peer mode, multicast scouting off: a process either listens on ``bus.endpoint`` (the flight
process) or connects to it (nodes, retrying until it appears), so nothing listens beyond the
endpoint you choose; the default endpoint is on loopback. A lab network, TLS and access control
are set up by widening the endpoint and passing a Zenoh configuration file
(docs/several-machines.md).
"""

from __future__ import annotations

import json
import re
from typing import Any

from swarmpaint.config import BusConfig
from swarmpaint.errors import ConfigError, DeviceError

ROOT = "swarmpaint"
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_name(name: str, what: str) -> str:
    """``name`` when it can be one chunk of a key expression; ConfigError otherwise."""
    if not _NAME.match(name):
        raise ConfigError(f"{what} {name!r}: use 1-64 letters, digits, '-' or '_'")
    return name


def setpoints_key(swarm: str, node: str) -> str:
    """Where the flight process sends a node its drones' setpoints."""
    return f"{ROOT}/{swarm}/node/{node}/setpoints"


def state_key(swarm: str, node: str) -> str:
    """Where a node publishes its drones' state."""
    return f"{ROOT}/{swarm}/node/{node}/state"


def stop_key(swarm: str) -> str:
    """Where the flight process tells every node to stop its motors now."""
    return f"{ROOT}/{swarm}/stop"


def command_key(swarm: str) -> str:
    """Where operators send fleet commands (Zenoh queries) to the flight process."""
    return f"{ROOT}/{swarm}/flight/command"


def fleet_state_key(swarm: str) -> str:
    """Where the flight process publishes the fleet state each tick."""
    return f"{ROOT}/{swarm}/flight/state"


def heartbeat_key(swarm: str) -> str:
    """Where operators say, each tick, that they are still there."""
    return f"{ROOT}/{swarm}/operator/heartbeat"


def operator_token_key(swarm: str, operator: str) -> str:
    """An operator's liveliness token."""
    return f"{ROOT}/{swarm}/alive/operator/{operator}"


def operator_tokens(swarm: str) -> str:
    """Every operator token of a swarm."""
    return f"{ROOT}/{swarm}/alive/operator/*"


def node_token_key(swarm: str, node: str, offset: int, count: int, instance: str) -> str:
    """A node's liveliness token: it names the swarm-wide drones the node owns, and the node
    process (``instance``, random), so that two processes started with one name are told apart."""
    return f"{ROOT}/{swarm}/alive/node/{node}/{offset}/{count}/{instance}"


def node_tokens(swarm: str) -> str:
    """Every node token of a swarm."""
    return f"{ROOT}/{swarm}/alive/node/**"


def flight_token_key(swarm: str) -> str:
    """The flight process's liveliness token."""
    return f"{ROOT}/{swarm}/alive/flight"


def parse_node_token(key: str) -> tuple[str, int, int, str] | None:
    """(node, offset, count, instance) of a node token key, or None for another key."""
    parts = key.split("/")
    if len(parts) != 8 or parts[2:4] != ["alive", "node"]:
        return None
    try:
        return parts[4], int(parts[5]), int(parts[6]), parts[7]
    except ValueError:
        return None


def open_session(bus: BusConfig, listen: bool) -> Any:
    """A Zenoh peer session that listens on ``bus.endpoint`` (``listen``) or connects to it.

    ``bus.zenoh_config`` names a Zenoh configuration file (JSON5) to start from: TLS certificates,
    access control, ...; the mode, scouting and endpoints are then set as above.
    """
    import zenoh

    try:
        config = zenoh.Config.from_file(bus.zenoh_config) if bus.zenoh_config else zenoh.Config()
    except zenoh.ZError as exc:
        raise ConfigError(f"bus.zenoh_config = {bus.zenoh_config!r} cannot be read: {exc}") from exc
    endpoint = bus.endpoint
    try:
        config.insert_json5("mode", '"peer"')
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("listen/endpoints", json.dumps([endpoint] if listen else []))
        config.insert_json5("connect/endpoints", json.dumps([] if listen else [endpoint]))
    except zenoh.ZError as exc:
        raise ConfigError(
            f"bus.endpoint = {endpoint!r} is not a Zenoh endpoint ({_short(exc)}); write it as "
            "PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
        ) from None
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        role = "listen on" if listen else "connect to"
        raise DeviceError(
            f"cannot {role} the bus at {endpoint}: {_short(exc)}; check bus.endpoint "
            "(--endpoint), and that no other flight process listens there"
        ) from None


def _short(exc: Exception) -> str:
    """Zenoh's error text without its source locations (`` at /path/file.rs:61.``)."""
    text = re.sub(r" at \S+\.rs:\d+\.?", "", str(exc))
    return text.strip().rstrip(".")
