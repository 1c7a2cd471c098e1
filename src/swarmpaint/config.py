"""One typed configuration for every stage, loaded from TOML and validated on load.

Each section is a frozen dataclass; every numeric field declares its unit and allowed range with
:func:`param`. Defaults reproduce the paper (SwarmPaint, sections III.A-III.E). Loading a bad
value raises :class:`~swarmpaint.errors.ConfigError` naming the field, the value and the range.

A TOML file only needs the fields it changes::

    [zone]
    size_x_m = 3.0

    [swarm]
    n_drones = 5
"""

from __future__ import annotations

import argparse
import dataclasses
import ipaddress
import math
import re
import tomllib
import typing
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from swarmpaint.errors import ConfigError, SwarmPaintError
from swarmpaint.files import read_text
from swarmpaint.parsing import parse_number

T = TypeVar("T")


def param(
    default: Any,
    *,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    choices: tuple[str, ...] | None = None,
    doc: str = "",
) -> Any:
    """A config field with its unit, inclusive range or allowed choices, and a description."""
    meta = {"unit": unit, "lo": lo, "hi": hi, "choices": choices, "doc": doc}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ZoneConfig:
    """The flight zone: a box with its floor centre at the world origin (x right, y depth, z up)."""

    size_x_m: float = param(2.0, unit="m", lo=0.5, hi=1000.0, doc="L_x, width")
    size_y_m: float = param(2.0, unit="m", lo=0.5, hi=1000.0, doc="L_y, depth")
    size_z_m: float = param(2.0, unit="m", lo=0.5, hi=500.0, doc="L_z, height")
    margin_m: float = param(0.1, unit="m", lo=0.0, hi=10.0, doc="geofence inset from the walls")


@dataclass(frozen=True)
class ScreenConfig:
    """The operator screen (camera image) that Eq. 1 maps to the flight zone."""

    width_px: int = param(640, unit="px", lo=16, hi=16384, doc="F_x")
    height_px: int = param(480, unit="px", lo=16, hi=16384, doc="F_y")
    palm_min_px: float = param(40.0, unit="px", lo=1.0, hi=10000.0, doc="smallest palm size")
    palm_max_px: float = param(200.0, unit="px", lo=2.0, hi=10000.0, doc="h_s max, largest palm")


SMOOTHERS = ("arc", "paper", "one_euro", "savgol", "spline", "corner", "none")
"""Names of the trajectory smoothers (see :mod:`swarmpaint.trajectory.filters`)."""


@dataclass(frozen=True)
class TrajectoryConfig:
    """Trajectory processing (paper III.C)."""

    method: str = param(
        "arc",
        choices=SMOOTHERS,
        doc="smoother of hand-drawn paths; 'paper' is the paper's alpha-beta filter",
    )
    mouse_method: str = param(
        "arc", choices=SMOOTHERS, doc="smoother of mouse-drawn paths ('paper': the paper's)"
    )
    arc_sigma_px: float = param(
        20.0, unit="px", lo=0.0, hi=10000.0, doc="Gaussian width along the path of the arc smoother"
    )
    alpha: float = param(0.7, lo=0.0, hi=1.0, doc="alpha-beta filter coefficient")
    cutoff_hz: float = param(
        0.5, unit="Hz", lo=0.05, hi=15.0, doc="cut-off of the spline, savgol and corner smoothers"
    )
    one_euro_min_cutoff_hz: float = param(
        0.2, unit="Hz", lo=0.01, hi=15.0, doc="One Euro filter cut-off at rest"
    )
    one_euro_beta: float = param(
        0.002, unit="1/px", lo=0.0, hi=100.0, doc="One Euro filter speed coefficient"
    )
    corner_angle_deg: float = param(
        70.0, unit="deg", lo=10.0, hi=170.0, doc="turn that the corner smoother keeps sharp"
    )
    spacing_m: float = param(0.05, unit="m", lo=0.001, hi=10.0, doc="resampled point spacing")
    speed_mps: float = param(0.3, unit="m/s", lo=0.01, hi=10.0, doc="flight speed along a path")
    erase_radius_px: float = param(25.0, unit="px", lo=1.0, hi=1000.0, doc="eraser radius")
    shape_assist: str = param(
        "suggest",
        choices=("off", "suggest", "automatic"),
        doc="shape assist at the end of a stroke: off, suggest the fitted shape, or take it",
    )
    assist_hold_s: float = param(
        0.6, unit="s", lo=0.05, hi=10.0, doc="pen held still this long ends a stroke for the assist"
    )
    snap_right_angle_deg: float = param(
        10.0, unit="deg", lo=0.0, hi=45.0, doc="fitted corners this close to 90 deg become square"
    )
    snap_grid_m: float = param(
        0.0, unit="m", lo=0.0, hi=100.0, doc="fitted sizes snap to this grid when close (0: off)"
    )


@dataclass(frozen=True)
class SwarmConfig:
    """Potential-field swarm control (paper III.D) and the safety envelope."""

    n_drones: int = param(3, lo=1, hi=100000, doc="number of drones")
    k_a: float = param(1.0, lo=0.0, hi=1000.0, doc="attraction constant")
    k_r: float = param(30.0, lo=0.0, hi=10000.0, doc="repulsion constant")
    r0_m: float = param(0.45, unit="m", lo=0.01, hi=100.0, doc="repulsion range")
    safety_distance_m: float = param(0.30, unit="m", lo=0.01, hi=100.0, doc="minimum separation")
    spacing_m: float = param(0.6, unit="m", lo=0.05, hi=100.0, doc="default formation spacing")
    max_speed_mps: float = param(1.0, unit="m/s", lo=0.01, hi=50.0, doc="speed limit")
    max_accel_mps2: float = param(2.0, unit="m/s^2", lo=0.01, hi=100.0, doc="acceleration limit")
    takeoff_height_m: float = param(1.0, unit="m", lo=0.1, hi=100.0, doc="hover height")
    control_rate_hz: float = param(50.0, unit="Hz", lo=1.0, hi=1000.0, doc="control rate")
    avoidance: str = param(
        "safe",
        choices=("safe", "paper"),
        doc="'paper': potential field only; 'safe': plus safety filter and right-hand passing",
    )
    safety_margin_m: float = param(
        0.05, unit="m", lo=0.0, hi=10.0, doc="safety filter keeps safety_distance_m plus this"
    )
    barrier_rate_per_s: float = param(
        2.0, unit="1/s", lo=0.01, hi=100.0, doc="safety filter: closing speed allowed per m of gap"
    )
    pass_speed_mps: float = param(
        0.3, unit="m/s", lo=0.0, hi=50.0, doc="right-hand-rule sidestep speed of head-on pairs"
    )
    leash_m: float = param(
        0.3, unit="m", lo=0.01, hi=100.0, doc="farthest a setpoint leads its drone"
    )
    goal_margin_m: float = param(
        0.05, unit="m", lo=0.0, hi=10.0, doc="goals stay this far inside the geofence"
    )
    land_settle_s: float = param(
        3.0, unit="s", lo=0.0, hi=60.0, doc="landing: longest wait for a drone to settle"
    )
    on_drone_lost: str = param(
        "hover",
        choices=("continue", "hover", "land"),
        doc="when a drone drops out (link lost, battery low): the others carry on, hover or land",
    )
    synchronized_transitions: bool = param(
        True,
        doc="formation changes fly synchronized straight lines where that is provably clear (CAPT)",
    )


@dataclass(frozen=True)
class VehicleConfig:
    """Quadrotor model (paper III.E) with Crazyflie 2.x-like defaults."""

    mass_kg: float = param(0.027, unit="kg", lo=0.001, hi=100.0, doc="mass")
    thrust_to_weight: float = param(2.25, lo=1.01, hi=20.0, doc="max thrust / weight")
    max_tilt_deg: float = param(20.0, unit="deg", lo=1.0, hi=60.0, doc="roll/pitch limit")
    drag_coeff_per_s: float = param(0.3, unit="1/s", lo=0.0, hi=100.0, doc="linear drag / mass")
    physics_rate_hz: float = param(200.0, unit="Hz", lo=10.0, hi=10000.0, doc="integration rate")
    kp_per_s2: float = param(12.0, unit="1/s^2", lo=0.0, hi=1000.0, doc="position PID: P gain")
    ki_per_s3: float = param(2.0, unit="1/s^3", lo=0.0, hi=1000.0, doc="position PID: I gain")
    kd_per_s: float = param(7.0, unit="1/s", lo=0.0, hi=1000.0, doc="position PID: D gain")
    integral_limit_m_s: float = param(0.3, unit="m*s", lo=0.0, hi=100.0, doc="PID anti-windup")
    attitude_tau_s: float = param(0.04, unit="s", lo=0.001, hi=1.0, doc="attitude time constant")
    disturbance_mps2: float = param(0.02, unit="m/s^2", lo=0.0, hi=10.0, doc="random gusts, std")
    floor_spacing_m: float = param(0.5, unit="m", lo=0.1, hi=100.0, doc="start grid spacing")
    landing_speed_mps: float = param(0.4, unit="m/s", lo=0.05, hi=5.0, doc="descent speed")
    emergency_speed_mps: float = param(0.8, unit="m/s", lo=0.1, hi=5.0, doc="emergency descent")
    backend: str = param(
        "simulator",
        choices=("simulator", "crazyflie", "bus"),
        doc="what flies: the quadrotor simulator, Crazyflies over cflib ([crazyflie] uris), or the "
        "drones of node processes on the bus ([bus])",
    )


CONTROLLERS = {"pid": 1, "mellinger": 2, "brescianini": 4}
"""Crazyflie firmware controllers by name: the values of its ``stabilizer.controller`` parameter."""
ESTIMATORS = {"complementary": 1, "kalman": 2}
"""Crazyflie firmware estimators by name: the values of its ``stabilizer.estimator`` parameter."""


@dataclass(frozen=True)
class CrazyflieConfig:
    """Real Crazyflies over cflib (``vehicle.backend = "crazyflie"``; docs/crazyflie.md)."""

    uris: tuple[str, ...] = param(
        (),
        doc="one cflib URI per drone, e.g. radio://0/80/2M/E7E7E7E701 or udp://127.0.0.1:19850",
    )
    connect_timeout_s: float = param(
        15.0, unit="s", lo=0.5, hi=300.0, doc="longest wait for every link to be fully connected"
    )
    link_timeout_s: float = param(
        0.5, unit="s", lo=0.05, hi=10.0, doc="no state from a drone for this long: it is lost"
    )
    log_rate_hz: float = param(
        100.0, unit="Hz", lo=50.0, hi=500.0, doc="position and velocity log rate"
    )
    min_battery_v: float = param(
        3.7, unit="V", lo=2.5, hi=4.5, doc="pre-flight: lowest battery voltage to take off"
    )
    land_battery_v: float = param(
        3.3, unit="V", lo=2.5, hi=4.5, doc="in flight: a drone below this lands on its own"
    )
    estimator: str = param("kalman", choices=tuple(ESTIMATORS), doc="firmware state estimator")
    controller: str = param("pid", choices=tuple(CONTROLLERS), doc="firmware controller")
    converge_timeout_s: float = param(
        10.0, unit="s", lo=0.5, hi=120.0, doc="longest wait for the estimators to converge"
    )
    converged_variance_m2: float = param(
        0.001, unit="m^2", lo=1e-6, hi=1.0, doc="position variance below which it has converged"
    )
    toc_cache_dir: str = param(
        "",
        doc="folder where cflib keeps the drones' log and parameter tables, so links connect "
        "faster; '' = the user cache folder ($XDG_CACHE_HOME or ~/.cache)/swarmpaint/crazyflie",
    )


@dataclass(frozen=True)
class BusConfig:
    """Processes on several machines over Eclipse Zenoh (docs/several-machines.md)."""

    swarm: str = param("default", doc="swarm name: key expressions live under swarmpaint/<swarm>/")
    endpoint: str = param(
        "tcp/127.0.0.1:7447",
        doc="where the flight process listens and nodes connect (loopback unless you widen it)",
    )
    node_timeout_s: float = param(
        0.5, unit="s", lo=0.05, hi=60.0, doc="flight: a node silent this long has lost its drones"
    )
    hold_after_s: float = param(
        0.5, unit="s", lo=0.05, hi=60.0, doc="node: no setpoints this long: hover where they are"
    )
    land_after_s: float = param(
        5.0, unit="s", lo=0.1, hi=600.0, doc="node: no setpoints this long: land"
    )
    discover_timeout_s: float = param(
        20.0, unit="s", lo=0.5, hi=600.0, doc="flight: longest wait for nodes to cover every drone"
    )
    operator_timeout_s: float = param(
        0.5, unit="s", lo=0.05, hi=60.0, doc="flight: the flying operator silent this long: hover"
    )
    operator_land_after_s: float = param(
        30.0, unit="s", lo=1.0, hi=3600.0,
        doc="flight: no operator command this long after that hover: land",
    )  # fmt: skip
    operator: str = param(
        "", doc="this process is an operator on the bus with this name ('' = fly in-process)"
    )
    takeover: bool = param(False, doc="operator: take the swarm over from another operator")
    zenoh_config: str = param(
        "", doc="a Zenoh configuration file (JSON5) to start from: TLS, access control, ..."
    )


MOCAP_TYPES = (
    "none",
    "vicon",
    "optitrack",
    "optitrack_closed_source",
    "qualisys",
    "vrpn",
    "motionanalysis",
    "nokov",
    "fzmotion",
    "mock",
)
"""``mocap.type`` choices: the systems of the ``motioncapture`` package, ``none`` for no mocap."""


@dataclass(frozen=True)
class MocapConfig:
    """Motion capture: each drone's pose sent to it as external position (docs/crazyflie.md)."""

    type: str = param("none", choices=MOCAP_TYPES, doc="motion-capture system (motioncapture)")
    hostname: str = param("", doc="the motion-capture server's host name or address")
    rigid_bodies: tuple[str, ...] = param(
        (),
        doc="one rigid-body name per drone, in the order of crazyflie.uris (default cf1, cf2, ...)",
    )
    mock_rigid_bodies: str = param(
        "",
        doc="type mock only: fixed bodies, 'cf1(x,y,z,qw,qx,qy,qz);...' (motioncapture's format)",
    )
    send_orientation: bool = param(True, doc="send the full pose (extpose), not the position only")
    lost_after_s: float = param(
        0.3, unit="s", lo=0.02, hi=10.0, doc="no pose of a drone for this long: the swarm lands"
    )


@dataclass(frozen=True)
class GestureConfig:
    """Gesture recognition and the hold-to-confirm rules (docs/gestures.md)."""

    min_confidence: float = param(
        0.8,
        lo=0.0,
        hi=1.0,
        doc="rejection threshold: the lowest that accepts at most 1 % of real none hands of "
        "people never seen (swarmpaint bench gestures)",
    )
    smoothing_s: float = param(0.15, unit="s", lo=0.0, hi=5.0, doc="probability smoothing")
    leave_confidence: float = param(
        0.45, lo=0.0, hi=1.0, doc="hysteresis: a stable gesture is kept while above this"
    )
    confirm_updates: int = param(
        2, lo=1, hi=100, doc="consecutive frames before the stable gesture changes"
    )
    hold_s: float = param(0.5, unit="s", lo=0.0, hi=10.0, doc="hold for a mode command")
    takeoff_hold_s: float = param(1.0, unit="s", lo=0.0, hi=10.0, doc="hold to take off")
    land_hold_s: float = param(1.5, unit="s", lo=0.0, hi=10.0, doc="hold to land")
    hand_lost_s: float = param(0.2, unit="s", lo=0.0, hi=5.0, doc="hover after losing the hand")
    mirror: bool = param(True, doc="selfie view: flip the camera image left-right")
    model: str = param(
        "", doc="gesture model file (.npz, e.g. a personal one from calibrate); empty: shipped"
    )
    calibration_out: str = param(
        "swarmpaint-personal-model.npz",
        doc="where the operator screen's Calibrate button saves the personal model (.npz)",
    )


_COMMAND_GESTURES = ("one", "two", "three", "four", "five", "okay", "rock", "thumbs_up")
"""Gestures a session command may be mapped to (``none`` never triggers anything)."""


@dataclass(frozen=True)
class SessionConfig:
    """Operator session (paper III.A, docs/gestures.md): the gesture map per mode, and how the
    hand pose drives a formation. Map fields are named ``<mode>_<command>`` and hold a gesture."""

    landed_take_off: str = param("thumbs_up", choices=_COMMAND_GESTURES, doc="landed: take off")
    hover_land: str = param("thumbs_up", choices=_COMMAND_GESTURES, doc="hover: land")
    hover_draw: str = param("one", choices=_COMMAND_GESTURES, doc="hover: drawing mode")
    hover_formation: str = param("rock", choices=_COMMAND_GESTURES, doc="hover: formation mode")
    draw_pen_down: str = param("one", choices=_COMMAND_GESTURES, doc="draw: pen down at index tip")
    draw_pen_up: str = param("two", choices=_COMMAND_GESTURES, doc="draw: pen up")
    draw_erase: str = param("three", choices=_COMMAND_GESTURES, doc="draw: erase near index tip")
    draw_fly: str = param("okay", choices=_COMMAND_GESTURES, doc="draw: fly the drawn path")
    draw_clear: str = param("five", choices=_COMMAND_GESTURES, doc="draw: clear the path")
    draw_back: str = param("thumbs_up", choices=_COMMAND_GESTURES, doc="draw/flying: back to hover")
    draw_accept_shape: str = param(
        "four", choices=_COMMAND_GESTURES, doc="draw: take the suggested shape for the stroke"
    )
    draw_keep_stroke: str = param(
        "rock", choices=_COMMAND_GESTURES, doc="draw: keep the stroke as drawn, not the shape"
    )
    formation_line: str = param("two", choices=_COMMAND_GESTURES, doc="formation: line")
    formation_triangle: str = param("three", choices=_COMMAND_GESTURES, doc="formation: triangle")
    formation_square: str = param("four", choices=_COMMAND_GESTURES, doc="formation: square")
    formation_follow: str = param("five", choices=_COMMAND_GESTURES, doc="formation: follow hand")
    formation_freeze: str = param("okay", choices=_COMMAND_GESTURES, doc="formation: freeze")
    formation_back: str = param("thumbs_up", choices=_COMMAND_GESTURES, doc="formation: back")
    formation_figure: str = param(
        "one",
        choices=_COMMAND_GESTURES,
        doc="formation: draw a figure for the swarm at the index tip, for as long as it is shown",
    )
    formation_fly_figure: str = param(
        "rock", choices=_COMMAND_GESTURES, doc="formation: fly the figure drawn (while offered)"
    )
    figure_fill: bool = param(
        False,
        doc="formation mode: drones fill a closed figure drawn (else they stand on its outline)",
    )
    edit_hold_s: float = param(
        0.2,
        unit="s",
        lo=0.0,
        hi=10.0,
        doc="hold for pen down/up/erase, accept/keep shape, draw/fly figure",
    )
    pen_still_px: float = param(
        8.0,
        unit="px",
        lo=0.5,
        hi=200.0,
        doc="pen within this of one spot for trajectory.assist_hold_s ends the stroke",
    )
    pose_smoothing_s: float = param(
        0.25, unit="s", lo=0.0, hi=10.0, doc="time constant of hand-pose smoothing"
    )
    min_spacing_m: float = param(0.5, unit="m", lo=0.05, hi=100.0, doc="smallest hand spacing")
    max_spacing_m: float = param(1.0, unit="m", lo=0.05, hi=100.0, doc="largest hand spacing")
    pinch_min_ratio: float = param(
        0.5, lo=0.0, hi=10.0, doc="thumb-index / palm size giving min_spacing_m"
    )
    pinch_max_ratio: float = param(
        1.5, lo=0.0, hi=10.0, doc="thumb-index / palm size giving max_spacing_m"
    )
    max_rotation_rad: float = param(
        1.2, unit="rad", lo=0.0, hi=3.15, doc="largest formation rotation from hand roll"
    )
    path_shape: str = param(
        "line", choices=("line", "triangle", "square", "circle", "grid"), doc="formation on paths"
    )
    draw_depth: bool = param(False, doc="drawn paths take depth from palm size (else y = 0)")
    path_rotation_rad: float = param(
        1.5708, unit="rad", lo=-3.15, hi=3.15, doc="path formation turn (pi/2: line in depth)"
    )
    min_height_m: float = param(0.3, unit="m", lo=0.0, hi=500.0, doc="lowest hand-set formation")
    hand_lost_land_s: float = param(
        30.0, unit="s", lo=5.0, hi=3600.0, doc="failsafe: land when no hand (or camera) this long"
    )


@dataclass(frozen=True)
class UiConfig:
    """The web operator screen."""

    host: str = param("127.0.0.1", doc="bind address; any other than loopback needs a token")
    port: int = param(8765, lo=1, hi=65535, doc="HTTP port")
    token: str = param(
        "", doc="access token (16+ of A-Z a-z 0-9 - _ . ~, or auto); needed off loopback"
    )


MIN_TOKEN_CHARS = 16
"""Shortest access token accepted for the operator screen."""
AUTO_TOKEN = "auto"
"""``ui.token`` value that makes the server generate a strong token and print it."""
_TOKEN_CHARS = re.compile(r"[A-Za-z0-9._~-]+")


def is_loopback_host(name: str) -> bool:
    """True when ``name`` is a loopback IP address (``127.x.y.z``, ``::1``) or exactly ``localhost``.

    Names are parsed, not matched by prefix: ``127.evil.example`` or ``localhost.evil.example``
    are names a DNS-rebinding attacker controls and are not loopback. Brackets of an IPv6
    address (``[::1]``) are allowed.
    """
    bare = name.strip().lower()
    if bare.startswith("[") and bare.endswith("]"):
        bare = bare[1:-1]
    if bare == "localhost":
        return True
    try:
        return ipaddress.ip_address(bare).is_loopback
    except ValueError:
        return False


_HOST_LABEL = r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
_HOST_NAME = re.compile(rf"(?=.{{1,253}}$){_HOST_LABEL}(\.{_HOST_LABEL})*\.?")


def _is_host(name: str) -> bool:
    """True for an IP address (IPv6 with or without brackets) or a DNS host name."""
    bare = name[1:-1] if name.startswith("[") and name.endswith("]") else name
    try:
        ipaddress.ip_address(bare)
    except ValueError:
        dotted_digits = name.replace(".", "").isdigit()  # 256.1.1.1: a mistyped address
        return bare == name and not dotted_digits and _HOST_NAME.fullmatch(name) is not None
    return True


def check_ui_access(host: str, token: str) -> None:
    """Raise ConfigError unless ``ui.host`` is an address or host name, ``ui.token`` is usable
    and a non-loopback ``ui.host`` has one."""
    if not _is_host(host):
        raise ConfigError(
            f"ui.host = {host[:80]!r} is not an IP address or host name: give the address to "
            "serve the operator screen on, such as 127.0.0.1 (this machine only) or 0.0.0.0"
        )
    if token and token != AUTO_TOKEN:
        if not _TOKEN_CHARS.fullmatch(token):
            raise ConfigError(
                "ui.token may only hold the letters A-Z a-z, digits and - _ . ~ (it travels "
                'in URLs and cookies); use ui.token = "auto" to have one generated'
            )
        if len(token) < MIN_TOKEN_CHARS:
            raise ConfigError(
                f"ui.token has {len(token)} characters: use at least {MIN_TOKEN_CHARS}, "
                'or ui.token = "auto" (--token auto) to have a strong one generated'
            )
    if not token and not is_loopback_host(host):
        raise ConfigError(
            f"ui.host = {host!r} needs an access token: pass --token auto (or --token TOKEN, "
            "or set ui.token in the config file), or keep the default host 127.0.0.1"
        )


@dataclass(frozen=True)
class RecordingConfig:
    """Limits on landmark recordings read for replay (``demo --recording``)."""

    max_gap_s: float = param(
        300.0, unit="s", lo=0.01, hi=86400.0, doc="longest time between two recorded frames"
    )
    max_duration_s: float = param(
        86400.0, unit="s", lo=1.0, hi=604800.0, doc="longest recording (first to last frame)"
    )


@dataclass(frozen=True)
class Config:
    """Every section; ``Config()`` is the paper's setup."""

    zone: ZoneConfig = field(default_factory=ZoneConfig)
    screen: ScreenConfig = field(default_factory=ScreenConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    swarm: SwarmConfig = field(default_factory=SwarmConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    gestures: GestureConfig = field(default_factory=GestureConfig)
    ui: UiConfig = field(default_factory=UiConfig)
    session: SessionConfig = field(default_factory=SessionConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)
    crazyflie: CrazyflieConfig = field(default_factory=CrazyflieConfig)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    bus: BusConfig = field(default_factory=BusConfig)

    def replace(self, section: str, **changes: Any) -> Config:
        """A copy with fields of one section changed, validated like a loaded file."""
        tables = to_dict(self)
        return from_dict({**tables, section: {**tables[section], **changes}})


def _check_value(where: str, f: dataclasses.Field[Any], value: Any) -> Any:
    kind = _field_type(f)
    meta = f.metadata
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: expected true or false")
        return value
    if kind is _STRINGS:
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where} = {_short(value)}: expected a list of strings")
        return tuple(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r}: expected a string")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{where} = {value!r}: allowed values are {', '.join(choices)}")
        return value
    return check_number(where, value, kind, meta.get("lo"), meta.get("hi"), meta.get("unit", ""))


def check_number(
    where: str, value: Any, kind: type, lo: float | None, hi: float | None, unit: str = ""
) -> Any:
    """``value`` as ``kind`` (int or float) when it is a finite number in ``[lo, hi]``.

    The one range check of every numeric setting, from a file or a command-line flag; the
    :class:`ConfigError` names ``where``, the value and the allowed range.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where} = {_short(value)}: expected a number")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r}: expected a finite number")
    if kind is int and isinstance(value, float) and not value.is_integer():
        raise ConfigError(f"{where} = {value!r}: expected a whole number")
    u = f" {unit}" if unit else ""
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        allowed = (
            f"allowed range is [{lo}, {hi}]{u}"
            if lo is not None and hi is not None
            else f"must be at least {lo}{u}"
            if lo is not None
            else f"must be at most {hi}{u}"
        )
        raise ConfigError(f"{where} = {_short(value)}{u}: {allowed}")
    if isinstance(value, int) and abs(value) > _LARGEST_INT:
        raise ConfigError(f"{where} = {_short(value)}: out of range")
    return int(value) if kind is int else float(value)


_LARGEST_INT = 2**53


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, int) or abs(value) < 10**20 else "a huge integer"
    return text if len(text) <= 60 else text[:57] + "..."


def cli_type(name: str) -> Callable[[str], Any]:
    """An ``argparse`` type for a flag that sets the field ``name`` (``"section.field"``).

    The text is parsed strictly (:func:`swarmpaint.parsing.parse_number`) and checked against
    the field's range, so a flag accepts exactly what the configuration file accepts.
    """
    section, _, key = name.partition(".")
    fields = {f.name: f for f in dataclasses.fields(typing.get_type_hints(Config)[section])}
    f = fields[key]
    meta = f.metadata
    return number_type(_field_type(f), meta.get("lo"), meta.get("hi"), meta.get("unit", ""), name)


def number_type(
    kind: type, lo: float | None = None, hi: float | None = None, unit: str = "", name: str = ""
) -> Callable[[str], Any]:
    """An ``argparse`` type for a numeric flag: strict parsing and the range ``[lo, hi]``."""

    def parse(text: str) -> Any:
        where = name or "value"
        try:
            value: float | int = parse_number(text)
            if kind is int and float(value).is_integer():
                value = int(value)
            return check_number(where, value, kind, lo, hi, unit)
        except SwarmPaintError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = kind.__name__
    return parse


_STRINGS = tuple[str, ...]
"""The one sequence type a configuration field may have (URIs, rigid-body names)."""


def _field_type(f: dataclasses.Field[Any]) -> Any:
    hints = {"float": float, "int": int, "str": str, "bool": bool, "tuple[str, ...]": _STRINGS}
    name = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    return hints.get(name, f.type)


def _build(cls: type[T], data: Any, where: str) -> T:
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}] must be a table, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        place = f"[{where}]" if where else "the file's top level"
        raise ConfigError(
            f"unknown field(s) {', '.join(unknown)} in {place}; known: {', '.join(fields)}"
        )
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, value in data.items():
        sub = hints[name]
        if dataclasses.is_dataclass(sub) and isinstance(sub, type):
            values[name] = _build(sub, value, name)
        else:
            values[name] = _check_value(f"{where}.{name}" if where else name, fields[name], value)
    return cls(**values)


def _geometry_problems(cfg: Config) -> Iterator[str]:
    zone, swarm = cfg.zone, cfg.swarm
    if cfg.screen.palm_min_px >= cfg.screen.palm_max_px:
        yield (
            f"screen.palm_min_px = {cfg.screen.palm_min_px} must be below "
            f"screen.palm_max_px = {cfg.screen.palm_max_px}"
        )
    if 2 * zone.margin_m >= min(zone.size_x_m, zone.size_y_m, zone.size_z_m):
        yield f"zone.margin_m = {zone.margin_m} leaves no room inside the zone"
        return
    ceiling_m = zone.size_z_m - zone.margin_m
    highest_m = ceiling_m - swarm.goal_margin_m
    if swarm.takeoff_height_m > highest_m:
        yield (
            f"swarm.takeoff_height_m = {swarm.takeoff_height_m} is above the highest goal, "
            f"{highest_m:g} m (the geofence ceiling zone.size_z_m - zone.margin_m = {ceiling_m:g} m "
            f"less swarm.goal_margin_m = {swarm.goal_margin_m:g} m): lower it or raise "
            "zone.size_z_m"
        )
    largest_step_m = 0.5 * min(zone.size_x_m, zone.size_z_m)
    if cfg.trajectory.snap_grid_m > largest_step_m:
        yield (
            f"trajectory.snap_grid_m = {cfg.trajectory.snap_grid_m:g} m is coarser than half the "
            f"flight zone ({largest_step_m:g} m): its lines would lie outside the zone and pull "
            "drawn shapes towards them; give a smaller step, or 0 for no grid"
        )


def _swarm_problems(cfg: Config) -> Iterator[str]:
    swarm, vehicle, session = cfg.swarm, cfg.vehicle, cfg.session
    if swarm.safety_distance_m > swarm.r0_m:
        yield (
            f"swarm.safety_distance_m = {swarm.safety_distance_m} must not exceed "
            f"swarm.r0_m = {swarm.r0_m}: repulsion must act before the safety distance"
        )
    if vehicle.floor_spacing_m < swarm.safety_distance_m:
        yield (
            f"vehicle.floor_spacing_m = {vehicle.floor_spacing_m} is below "
            f"swarm.safety_distance_m = {swarm.safety_distance_m}: drones would start too close "
            "to take off safely; raise vehicle.floor_spacing_m or enlarge the zone"
        )
    if session.min_spacing_m < swarm.safety_distance_m:
        yield (
            f"session.min_spacing_m = {session.min_spacing_m} is below "
            f"swarm.safety_distance_m = {swarm.safety_distance_m}: a hand-set formation would "
            "put drones too close"
        )
    if session.max_spacing_m < session.min_spacing_m:
        yield (
            f"session.max_spacing_m = {session.max_spacing_m} is below "
            f"session.min_spacing_m = {session.min_spacing_m}"
        )


def _rate_problems(cfg: Config) -> Iterator[str]:
    control_hz, physics_hz = cfg.swarm.control_rate_hz, cfg.vehicle.physics_rate_hz
    if physics_hz < control_hz:
        yield (
            f"vehicle.physics_rate_hz = {physics_hz} is below swarm.control_rate_hz = "
            f"{control_hz}: the simulator must take at least one physics step per control tick"
        )
        return
    steps = physics_hz / control_hz
    if abs(steps - round(steps)) > 1e-6 * steps:
        yield (
            f"swarm.control_rate_hz = {control_hz} does not divide vehicle.physics_rate_hz = "
            f"{physics_hz}: the simulator steps whole physics steps, so its control ticks would "
            f"alternate between {math.floor(steps)} and {math.ceil(steps)} steps; choose rates "
            "whose ratio is a whole number"
        )


def _gesture_problems(cfg: Config) -> Iterator[str]:
    g = cfg.gestures
    if g.leave_confidence > g.min_confidence:
        yield (
            f"gestures.leave_confidence = {g.leave_confidence} must not exceed "
            f"gestures.min_confidence = {g.min_confidence}: a gesture must be kept at least as "
            "easily as it is entered"
        )


def _ui_problems(cfg: Config) -> Iterator[str]:
    try:
        check_ui_access(cfg.ui.host, cfg.ui.token)
    except ConfigError as exc:
        yield str(exc)


URI_SCHEMES = ("radio://", "udp://", "usb://", "tcp://", "serial://")
"""The cflib link types a Crazyflie URI may name."""


def _crazyflie_problems(cfg: Config) -> Iterator[str]:
    cf, mocap = cfg.crazyflie, cfg.mocap
    for uri in cf.uris:
        if not uri.startswith(URI_SCHEMES):
            yield (
                f"crazyflie.uris: {_short(uri)} is not a Crazyflie URI; it starts with one of "
                f"{', '.join(URI_SCHEMES)} (e.g. radio://0/80/2M/E7E7E7E701)"
            )
    repeated = sorted({u for u in cf.uris if cf.uris.count(u) > 1})
    if repeated:
        yield f"crazyflie.uris names {', '.join(repeated)} more than once: one URI per drone"
    if cf.land_battery_v >= cf.min_battery_v:
        yield (
            f"crazyflie.land_battery_v = {cf.land_battery_v} must be below "
            f"crazyflie.min_battery_v = {cf.min_battery_v}: a drone would land as it takes off"
        )
    if mocap.rigid_bodies and cf.uris and len(mocap.rigid_bodies) != len(cf.uris):
        yield (
            f"mocap.rigid_bodies names {len(mocap.rigid_bodies)} bodies for "
            f"{len(cf.uris)} crazyflie.uris: give one rigid body per drone, in the same order"
        )
    if mocap.type not in ("none", "mock") and not mocap.hostname:
        yield f"mocap.type = {mocap.type!r} needs mocap.hostname, the motion-capture server"
    if mocap.type == "mock" and not mocap.mock_rigid_bodies:
        yield "mocap.type = 'mock' needs mocap.mock_rigid_bodies, e.g. 'cf1(0,0,0,1,0,0,0)'"


_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")
_BUS_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _bus_problems(cfg: Config) -> Iterator[str]:
    bus = cfg.bus
    if not _ENDPOINT.match(bus.endpoint):
        yield (
            f"bus.endpoint = {_short(bus.endpoint)} is not a Zenoh endpoint: write it as "
            "PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447 (tcp, udp, tls, quic, ws)"
        )
    for name, value in (("bus.swarm", bus.swarm), ("bus.operator", bus.operator)):
        if value and not _BUS_NAME.match(value):
            yield f"{name} = {_short(value)}: use 1-64 letters, digits, '-' or '_'"
    if bus.land_after_s <= bus.hold_after_s:
        yield (
            f"bus.land_after_s = {bus.land_after_s} must exceed bus.hold_after_s = "
            f"{bus.hold_after_s}: a node hovers first, then lands"
        )


_CHECKS: tuple[Callable[[Config], Iterator[str]], ...] = (
    _geometry_problems,
    _swarm_problems,
    _rate_problems,
    _gesture_problems,
    _ui_problems,
    _crazyflie_problems,
    _bus_problems,
)
"""The cross-field rules; each yields one line per broken rule, naming the fields."""


def _check_consistency(cfg: Config) -> Config:
    for check in _CHECKS:
        for problem in check(cfg):
            raise ConfigError(problem)
    return cfg


def from_dict(data: dict[str, Any]) -> Config:
    """Build and validate a :class:`Config` from nested tables (as parsed from TOML)."""
    return _check_consistency(_build(Config, data, ""))


def to_dict(cfg: Any) -> dict[str, Any]:
    """Nested plain tables of a config (or of one section)."""
    return dataclasses.asdict(cfg)


def load(path: str | Path | None = None) -> Config:
    """Load a TOML file over the defaults; ``None`` gives the defaults."""
    if path is None:
        return Config()
    p = Path(path)
    text = read_text(p, "config file", ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {p} is not valid TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"config file {p} is nested too deeply to be a configuration") from None
    except ValueError:
        raise ConfigError(
            f"config file {p} holds a number out of range (an integer of thousands of digits)"
        ) from None
    try:
        return from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from exc


def describe(cfg: Config | None = None) -> list[tuple[str, Any, str, str]]:
    """Rows of (field, value, unit, description) for documentation and ``swarmpaint config``."""
    cfg = cfg or Config()
    rows: list[tuple[str, Any, str, str]] = []
    for section in dataclasses.fields(cfg):
        sub = getattr(cfg, section.name)
        for f in dataclasses.fields(sub):
            rows.append(
                (
                    f"{section.name}.{f.name}",
                    getattr(sub, f.name),
                    f.metadata.get("unit", ""),
                    f.metadata.get("doc", ""),
                )
            )
    return rows
