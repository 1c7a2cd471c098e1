"""Hold-to-confirm, take-off, land from every mode, and 'none does nothing' (scripted streams)."""

from __future__ import annotations

import pytest

from swarmpaint.config import Config
from swarmpaint.errors import ConfigError
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import GestureMap, Mode


def test_take_off_needs_the_full_hold(rig):
    r = rig()
    assert r.run(0.9, Gesture.THUMBS_UP) == []
    assert r.session.pending["command"] == "take_off"
    assert r.session.pending["progress"] == pytest.approx(0.88, abs=0.03)
    fired = r.run(0.2, Gesture.THUMBS_UP)
    assert [c.name for c in fired] == ["take_off"]
    assert fired[0].t_s == pytest.approx(1.0, abs=r.dt_s + 1e-9)
    assert str(r.fleet.state.phase) == "taking_off"


def test_flicker_never_fires(rig):
    r = rig()
    for _ in range(4):
        r.run(0.6, Gesture.THUMBS_UP)
        r.run(0.1, Gesture.NONE)
    assert r.names() == []
    assert r.session.mode == Mode.LANDED


def test_none_hand_and_no_hand_do_nothing(rig):
    r = rig()
    r.run(3.0, Gesture.NONE)
    r.run(1.0, None)
    assert r.names() == []
    r.take_off()
    before = r.names()
    r.run(3.0, Gesture.NONE)
    r.run(2.0, Gesture.FIVE)  # unmapped in hover
    assert r.names() == before
    assert r.session.mode == Mode.HOVER


def test_take_off_hold_is_used_once(rig):
    r = rig()
    r.run(1.2, Gesture.THUMBS_UP)
    r.until(lambda: r.session.mode == Mode.HOVER, gesture=Gesture.THUMBS_UP)
    r.run(3.0, Gesture.THUMBS_UP)  # still the same hold: must not land
    assert r.names() == ["take_off"]


def test_land_from_hover_needs_land_hold(rig):
    r = rig()
    r.take_off()
    assert r.run(1.4, Gesture.THUMBS_UP) == []
    assert [c.name for c in r.run(0.2, Gesture.THUMBS_UP)] == ["land"]
    r.until(lambda: r.session.mode == Mode.LANDED)
    assert not r.fleet.state.airborne.any()


@pytest.mark.parametrize(
    ("enter", "mode"), [(Gesture.ONE, Mode.DRAW), (Gesture.ROCK, Mode.FORMATION)]
)
def test_one_long_thumbs_up_lands_from_every_mode(rig, enter, mode):
    r = rig()
    r.take_off()
    r.run(0.6, enter)
    assert r.session.mode == mode
    r.run(1.6, Gesture.THUMBS_UP)
    assert r.names()[-2:] == ["back", "land"]
    back, land = r.commands[-2:]
    assert land.t_s - back.t_s == pytest.approx(1.0, abs=2 * r.dt_s)
    r.until(lambda: r.session.mode == Mode.LANDED)


def test_short_thumbs_up_only_goes_back(rig):
    r = rig()
    r.take_off()
    r.run(0.6, Gesture.ROCK)
    r.run(1.0, Gesture.THUMBS_UP)
    r.run(1.0, Gesture.NONE)
    assert r.names()[-2:] == ["formation_mode", "back"]
    assert r.session.mode == Mode.HOVER


def test_mode_commands_need_hold_s(rig):
    r = rig()
    r.take_off()
    assert r.run(0.4, Gesture.ONE) == []
    assert r.session.pending == {"command": "draw_mode", "progress": pytest.approx(0.8, abs=0.05)}
    assert [c.name for c in r.run(0.2, Gesture.ONE)] == ["draw_mode"]


def test_gesture_map_comes_from_the_config(rig):
    cfg = Config().replace("session", hover_draw="five", landed_take_off="okay")
    r = rig(cfg)
    r.run(1.5, Gesture.THUMBS_UP)
    assert r.names() == []
    r.run(1.2, Gesture.OKAY)
    r.until(lambda: r.session.mode == Mode.HOVER)
    r.run(0.6, Gesture.FIVE)
    assert r.names() == ["take_off", "draw_mode"]


def test_a_gesture_bound_twice_in_one_mode_is_a_config_error():
    cfg = Config().replace("session", draw_erase="two")
    with pytest.raises(ConfigError, match=r"draw_erase.*draw_pen_up.*draw mode"):
        GestureMap(cfg)


def test_gesture_map_rows_show_hold_times():
    rows = GestureMap(Config()).rows()
    table = {(r["mode"], r["command"]): (r["gesture"], r["hold_s"]) for r in rows}
    assert table[("landed", "take_off")] == ("thumbs_up", 1.0)
    assert table[("hover", "land")] == ("thumbs_up", 1.5)
    assert table[("draw", "land")] == ("thumbs_up", 1.5)
    assert table[("formation", "triangle")] == ("three", 0.5)
    assert table[("draw", "pen_down")] == ("one", 0.2)
