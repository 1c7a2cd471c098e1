"""``swarmpaint config``: the printed TOML file loads back to the same configuration."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarmpaint import config
from swarmpaint.app.cli import main
from swarmpaint.app.commands.config import to_toml


@pytest.mark.parametrize(
    "cfg",
    [
        config.Config(),
        config.Config()
        .replace("swarm", n_drones=7, r0_m=0.5)
        .replace("ui", token="Tok.en-0123456789_~"),
    ],
)
def test_toml_output_loads_back_to_the_same_config(tmp_path: Path, cfg: config.Config) -> None:
    path = tmp_path / "all.toml"
    path.write_text(to_toml(cfg), encoding="utf-8")
    assert config.load(path) == cfg


def test_markdown_has_a_row_per_field(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--markdown"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| `")]
    assert len(rows) == len(config.describe())
    assert "| `swarm.k_r` | `30.0` |  | repulsion constant |" in rows


def test_bad_file_exits_2_with_the_field_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[swarm]\nr0_m = -3\n", encoding="utf-8")
    assert main(["config", "--config", str(path)]) == 2
    assert "swarm.r0_m = -3 m: allowed range is" in capsys.readouterr().err


def test_a_gesture_bound_twice_in_a_mode_is_named_with_its_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "map.toml"
    path.write_text('[session]\nhover_land = "one"\n', encoding="utf-8")
    assert main(["config", "--config", str(path)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"swarmpaint config: error: {path}: session.hover_draw = 'one' is also "
        "session.hover_land: each gesture may do one thing in hover mode; choose another gesture"
    )


def test_a_configured_gesture_model_is_read_when_the_file_is_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`swarmpaint config` called a file valid whose model `run` then could not read."""
    path = tmp_path / "model.toml"
    path.write_text(f'[gestures]\nmodel = "{tmp_path / "gone.npz"}"\n', encoding="utf-8")
    assert main(["config", "--config", str(path)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"swarmpaint config: error: {path}: gestures.model: gesture model {tmp_path / 'gone.npz'} "
        "does not exist"
    )
