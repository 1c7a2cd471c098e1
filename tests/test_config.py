"""The typed configuration: paper defaults, TOML loading, and errors that name field and range."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmpaint import config
from swarmpaint.errors import ConfigError


def test_defaults_are_the_papers() -> None:
    cfg = config.Config()
    assert (cfg.swarm.k_a, cfg.swarm.k_r, cfg.swarm.r0_m) == (1.0, 30.0, 0.45)
    assert cfg.trajectory.alpha == 0.7
    assert cfg.vehicle.max_tilt_deg == 20.0
    assert (cfg.vehicle.mass_kg, cfg.vehicle.thrust_to_weight) == (0.027, 2.25)


def test_load_partial_file_overrides_only_what_it_names(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[zone]\nsize_x_m = 3.5\n[swarm]\nn_drones = 12\n", encoding="utf-8")
    cfg = config.load(path)
    assert cfg.zone.size_x_m == 3.5
    assert cfg.swarm.n_drones == 12
    assert isinstance(cfg.swarm.n_drones, int)
    assert cfg.zone.size_y_m == config.ZoneConfig().size_y_m


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[swarm]\nk_r = -1.0\n", "swarm.k_r = -1.0: allowed range is [0.0, 10000.0]"),
        ("[zone]\nsize_x_m = 0.1\n", "zone.size_x_m = 0.1 m: allowed range is [0.5, 1000.0] m"),
        ("[swarm]\nn_drones = 2.5\n", "swarm.n_drones = 2.5: expected a whole number"),
        ("[swarm]\nn_drones = true\n", "swarm.n_drones = True: expected a number"),
        ("[swarm]\nwarp = 1\n", "unknown field(s) warp in [swarm]"),
        ("[warp]\nx = 1\n", "unknown field(s) warp in the file's top level"),
        ("[trajectory]\nmethod = 'magic'\n", "trajectory.method = 'magic': allowed values are"),
        ("[screen]\npalm_min_px = 300.0\n", "must be below screen.palm_max_px"),
        ("[swarm]\nsafety_distance_m = 0.5\n", "must not exceed swarm.r0_m"),
        ("zone = 3\n", "[zone] must be a table"),
        ("[zone\n", "is not valid TOML"),
    ],
)
def test_bad_values_name_field_value_and_range(tmp_path: Path, toml: str, needle: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(toml, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        config.load(path)
    assert needle in str(info.value)
    assert str(path) in str(info.value)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"config file .*absent\.toml does not exist"):
        config.load(tmp_path / "absent.toml")


def test_a_folder_given_as_config_is_named_a_directory(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="is a directory, not a file"):
        config.load(tmp_path)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "is a binary file"),
        (b"[zone]\nsize_x_m = 3.0 # \xe9t\xe9\n", "is not UTF-8 text"),
        (b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply"),
        (b"[zone]\nsize_x_m = 1" + b"0" * 5000 + b"\n", "holds a number out of range"),
        (b"[zone]\nsize_x_m = 1" + b"0" * 400 + b"\n", "zone.size_x_m = a huge integer m"),
        (b"[swarm]\nn_drones = 1" + b"0" * 400 + b"\n", "swarm.n_drones = a huge integer"),
        (b"[zone]\nsize_x_m = 1e400\n", "zone.size_x_m = inf: expected a finite number"),
    ],
)
def test_unreadable_configs_are_one_config_error(
    tmp_path: Path, content: bytes, needle: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=r"bad\.toml") as info:
        config.load(path)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_a_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[zone]\nsize_x_m = 3.0\n")
    assert config.load(path).zone.size_x_m == 3.0


@pytest.mark.parametrize(
    ("changes", "fields"),
    [
        ({"session": {"min_spacing_m": 0.2}}, ("session.min_spacing_m", "swarm.safety_distance_m")),
        (
            {"session": {"min_spacing_m": 0.8, "max_spacing_m": 0.6}},
            ("session.max_spacing_m", "session.min_spacing_m"),
        ),
        (
            {"gestures": {"leave_confidence": 0.9}},
            ("gestures.leave_confidence", "gestures.min_confidence"),
        ),
        (
            {"vehicle": {"physics_rate_hz": 40.0}},
            ("vehicle.physics_rate_hz", "swarm.control_rate_hz"),
        ),
        (
            {"swarm": {"control_rate_hz": 60.0}},
            ("swarm.control_rate_hz", "vehicle.physics_rate_hz"),
        ),
        (
            {"vehicle": {"floor_spacing_m": 0.2}},
            ("vehicle.floor_spacing_m", "swarm.safety_distance_m"),
        ),
        ({"swarm": {"safety_distance_m": 0.5}}, ("swarm.safety_distance_m", "swarm.r0_m")),
        ({"swarm": {"takeoff_height_m": 1.9}}, ("swarm.takeoff_height_m", "zone.size_z_m")),
        ({"ui": {"host": "0.0.0.0"}}, ("ui.host", "ui.token")),
        ({"ui": {"host": "127.evil.example"}}, ("ui.host", "ui.token")),
    ],
)
def test_cross_field_rules_are_checked_on_load(
    tmp_path: Path, changes: dict[str, dict[str, object]], fields: tuple[str, ...]
) -> None:
    path = tmp_path / "c.toml"
    lines = []
    for section, values in changes.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        config.load(path)
    message = str(info.value)
    assert all(name in message for name in fields), message
    assert "\n" not in message


def test_the_highest_allowed_takeoff_height_flies_inside_the_geofence() -> None:
    from swarmpaint.swarm.fleet import Fleet
    from swarmpaint.swarm.safety import geofence_bounds
    from swarmpaint.vehicles.simulator import QuadrotorSimulator

    zone = config.ZoneConfig()
    top_m = zone.size_z_m - zone.margin_m - config.SwarmConfig().goal_margin_m
    cfg = config.Config().replace("swarm", takeoff_height_m=top_m, n_drones=4)
    with pytest.raises(ConfigError, match="takeoff_height_m"):
        cfg.replace("swarm", takeoff_height_m=top_m + 0.01)
    ceiling_m = float(geofence_bounds(cfg.zone)[1][2])
    highest_m = 0.0
    with Fleet(QuadrotorSimulator(4, cfg.vehicle, cfg.zone, seed=1), cfg) as fleet:
        fleet.take_off(top_m)
        for _ in range(1000):
            highest_m = max(highest_m, float(fleet.step(0.02).positions_m[:, 2].max()))
    assert top_m - 0.05 < highest_m < ceiling_m


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("nan", "'nan' is not a number"),
        ("5", "gestures.min_confidence = 5.0: allowed range is [0.0, 1.0]"),
        ("-0.1", "allowed range is [0.0, 1.0]"),
        ("1e400", "out of the floating-point range"),
        ("0_5", "'0_5' is not a number"),
    ],
)
def test_cli_flags_are_checked_like_the_config_field(text: str, needle: str) -> None:
    import argparse

    parse = config.cli_type("gestures.min_confidence")
    with pytest.raises(argparse.ArgumentTypeError) as info:
        parse(text)
    assert needle in str(info.value)
    assert parse("0.25") == 0.25
    assert config.cli_type("swarm.n_drones")("7") == 7
    with pytest.raises(argparse.ArgumentTypeError, match="whole number"):
        config.cli_type("swarm.n_drones")("2.5")


@given(st.floats(min_value=0.5, max_value=1000.0), st.integers(min_value=1, max_value=100000))
def test_in_range_values_round_trip(size_x_m: float, n_drones: int) -> None:
    cfg = config.Config().replace("zone", size_x_m=size_x_m).replace("swarm", n_drones=n_drones)
    assert config.from_dict(config.to_dict(cfg)) == cfg


@given(st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not 0.0 <= v <= 1.0))
def test_out_of_range_alpha_always_rejected(alpha: float) -> None:
    with pytest.raises(ConfigError, match=r"trajectory\.alpha"):
        config.Config().replace("trajectory", alpha=alpha)


def test_a_snapping_grid_coarser_than_half_the_zone_is_refused() -> None:
    assert config.Config().replace("trajectory", snap_grid_m=1.0).trajectory.snap_grid_m == 1.0
    with pytest.raises(
        ConfigError, match=r"snap_grid_m = 1\.5 m is coarser than half the flight zone \(1 m\)"
    ):
        config.Config().replace("trajectory", snap_grid_m=1.5)


def test_describe_lists_every_field_with_unit() -> None:
    rows = {name: unit for name, _, unit, _ in config.describe()}
    assert rows["swarm.r0_m"] == "m"
    assert rows["swarm.control_rate_hz"] == "Hz"
    assert len(rows) == sum(len(vars(getattr(config.Config(), s))) for s in vars(config.Config()))


def test_choice_lists_name_exactly_the_enums_they_stand_for() -> None:
    from swarmpaint.gestures.types import Gesture
    from swarmpaint.swarm.formations import Shape

    choices = {f.name: f.metadata["choices"] for f in dataclasses.fields(config.SessionConfig)}
    commands = {g.value for g in Gesture} - {Gesture.NONE.value}
    gesture_fields = [n for n, c in choices.items() if c is not None and n != "path_shape"]
    assert len(gesture_fields) == 20
    assert {n: set(choices[n]) for n in gesture_fields} == dict.fromkeys(gesture_fields, commands)
    assert set(choices["path_shape"]) == {s.value for s in Shape}
