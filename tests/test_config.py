"""The typed configuration: paper defaults, TOML loading, and errors that name field and range."""

from __future__ import annotations

import dataclasses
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
    with pytest.raises(ConfigError, match="cannot read config file"):
        config.load(tmp_path / "absent.toml")


@given(st.floats(min_value=0.5, max_value=1000.0), st.integers(min_value=1, max_value=100000))
def test_in_range_values_round_trip(size_x_m: float, n_drones: int) -> None:
    cfg = config.Config().replace("zone", size_x_m=size_x_m).replace("swarm", n_drones=n_drones)
    assert config.from_dict(config.to_dict(cfg)) == cfg


@given(st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not 0.0 <= v <= 1.0))
def test_out_of_range_alpha_always_rejected(alpha: float) -> None:
    with pytest.raises(ConfigError, match=r"trajectory\.alpha"):
        config.Config().replace("trajectory", alpha=alpha)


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
    assert len(gesture_fields) == 16
    assert {n: set(choices[n]) for n in gesture_fields} == dict.fromkeys(gesture_fields, commands)
    assert set(choices["path_shape"]) == {s.value for s in Shape}
