"""``swarmpaint crazyflie scan|check|emulate``: find Crazyflies, check them before a flight, emulate them.

- ``scan`` lists the Crazyflies in reach of the radio (and emulators on udp ports 19850-19859);
- ``check`` connects to every drone of ``--uris`` (or ``crazyflie.uris``) and runs the pre-flight
  check that every take-off runs: links, batteries, estimators, motion capture, geofence and
  separation. It prints one line per problem and exits 1 when there is one, 0 when all are ready;
- ``emulate`` serves ``--drones N`` emulated Crazyflies on udp ports from ``--port`` (19850), so
  every Crazyflie command runs without hardware; faults can be injected by flag.
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from swarmpaint.app.commands.demo import add_backend_arguments, load_config
from swarmpaint.config import number_type

EMULATOR_BASE_PORT = 19850
"""First udp port of the emulator: the first that cflib's scan probes."""


def register(sub: Any) -> None:
    """Add the ``crazyflie`` sub-command and its actions."""
    parser = sub.add_parser(
        "crazyflie", help="find, check or emulate Crazyflies", description=__doc__
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    scan = actions.add_parser("scan", help="list the Crazyflies in reach")
    scan.set_defaults(func=_scan)
    check = actions.add_parser("check", help="connect and run the pre-flight check")
    check.add_argument("--config", metavar="FILE", help="TOML configuration file")
    add_backend_arguments(check, choose=False)
    check.set_defaults(func=_check, backend="crazyflie")
    emulate = actions.add_parser("emulate", help="serve emulated Crazyflies on udp ports")
    emulate.add_argument("--config", metavar="FILE", help="TOML configuration file")
    emulate.add_argument(
        "--drones", type=number_type(int, 1, 1000), default=1, help="number of drones (1)"
    )
    emulate.add_argument(
        "--port",
        type=number_type(int, 0, 65535),
        default=EMULATOR_BASE_PORT,
        help=f"udp port of the first drone, the others follow; 0: any free ports "
        f"({EMULATOR_BASE_PORT})",
    )
    emulate.add_argument(
        "--packet-loss",
        type=number_type(float, 0.0, 0.9),
        default=0.0,
        help="fraction of packets dropped each way (0)",
    )
    emulate.add_argument(
        "--latency",
        type=number_type(float, 0.0, 1.0, "s"),
        default=0.0,
        metavar="SECONDS",
        help="extra delay on every packet to the client [s] (0)",
    )
    emulate.add_argument(
        "--drop-link",
        action="append",
        default=[],
        metavar="DRONE@SECONDS",
        help="drone DRONE (0-based) goes silent SECONDS after its motors start; repeatable",
    )
    emulate.add_argument(
        "--battery-drain",
        type=number_type(float, 0.0, 1.0, "V/s"),
        default=0.0,
        metavar="V_PER_S",
        help="battery drain while the motors run [V/s] (0)",
    )
    emulate.set_defaults(func=_emulate)


def _scan(args: argparse.Namespace) -> int:
    from swarmpaint.vehicles.crazyflie import scan

    found = scan()
    for uri in found:
        print(uri)
    if not found:
        print("no Crazyflie found (is the Crazyradio plugged in and the drone switched on?)")
    return 0 if found else 1


def _check(args: argparse.Namespace) -> int:
    from swarmpaint.swarm.safety import layout_problems
    from swarmpaint.vehicles.crazyflie import CrazyflieBackend

    cfg = load_config(args)
    with CrazyflieBackend(cfg) as backend:
        state = backend.state()
        problems = [*backend.problems(), *layout_problems(state.positions_m, cfg)]
        for info, p, v in zip(backend.info, state.positions_m, backend.batteries_v, strict=True):
            print(
                f"{info.uri}: protocol {info.protocol_version}, firmware {info.firmware_revision}, "
                f"battery {v:.2f} V, at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m"
            )
    for line in problems:
        print(f"problem: {line}")
    print(
        f"pre-flight check failed: {len(problems)} problem(s)"
        if problems
        else f"pre-flight check passed: {backend.n_drones} Crazyflies ready to take off"
    )
    return 1 if problems else 0


def _drop_links(specs: list[str]) -> dict[int, float]:
    """``["2@5.0", ...]`` as ``{2: 5.0}``; ConfigError naming a malformed one."""
    from swarmpaint.errors import ConfigError, SwarmPaintError
    from swarmpaint.parsing import parse_number

    drops: dict[int, float] = {}
    for spec in specs:
        drone, _, seconds = spec.partition("@")
        try:
            index, after_s = int(drone), float(parse_number(seconds))
        except (ValueError, SwarmPaintError):
            index, after_s = -1, -1.0
        if index < 0 or not after_s >= 0:
            raise ConfigError(
                f"--drop-link {spec!r}: expected DRONE@SECONDS, e.g. 2@5 (drone 2, 5 s after "
                "its motors start)"
            )
        drops[index] = after_s
    return drops


def _emulate(args: argparse.Namespace) -> int:
    from swarmpaint.signals import Interrupted, stop_on_signals
    from swarmpaint.vehicles.emulator import CrazyflieEmulator, EmulatorFaults

    cfg = load_config(args)
    faults = EmulatorFaults(
        packet_loss=args.packet_loss,
        latency_s=args.latency,
        drop_link=_drop_links(args.drop_link),
        battery_drain_v_per_s=args.battery_drain,
    )
    with CrazyflieEmulator(args.drones, cfg, base_port=args.port, faults=faults) as emulator:
        for uri in emulator.uris:
            print(uri, flush=True)
        print(f"emulating {args.drones} Crazyflies; Ctrl-C stops", flush=True)
        try:
            with stop_on_signals():
                threading.Event().wait()
        except (Interrupted, KeyboardInterrupt):
            pass
    return 0
