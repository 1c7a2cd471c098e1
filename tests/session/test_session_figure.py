"""Formation mode: a figure drawn with the mouse becomes the formation, once the operator has
seen it (issue 12). Real session, fleet and quadrotor simulator."""

from __future__ import annotations

import numpy as np
import pytest
from session_poses import hand

from swarmpaint.config import Config
from swarmpaint.gestures.types import Gesture
from swarmpaint.session import Mode
from swarmpaint.swarm.formations import Figure
from swarmpaint.swarm.safety import min_separation_m
from swarmpaint.trajectory.processing import screen_to_world
from swarmpaint.ui.protocol import encode_frame, read_message

CENTRE_PX = np.array([320.0, 200.0])


def _circle_px(radius_px: float, points: int = 120) -> np.ndarray:
    """A mouse stroke ``(m, 3)`` round a circle on the camera view, ends meeting."""
    a = np.linspace(0.0, 2.0 * np.pi, points)
    xy = CENTRE_PX + radius_px * np.column_stack([np.cos(a), np.sin(a)])
    return np.column_stack([xy, np.linspace(0.0, 2.0, points)])


def _in_formation_mode(r):
    r.take_off()
    r.run(0.6, Gesture.ROCK)
    assert r.session.mode == Mode.FORMATION


def _ellipse_m(r, radius_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre (x, z) and semi-axes [m] of the drawn circle in the flight plane: 640 x 480 px
    over a 2 m x 2 m zone, so a circle in pixels is an ellipse in metres."""
    centre = screen_to_world(CENTRE_PX[None], None, r.cfg.screen, r.cfg.zone)[0]
    zone, screen = r.cfg.zone, r.cfg.screen
    axes = radius_px * np.array([zone.size_x_m / screen.width_px, zone.size_z_m / screen.height_px])
    return centre[[0, 2]], axes


def test_a_drawn_circle_is_offered_with_its_slots_and_nothing_flies_before_the_answer(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    goals_before = r.fleet.state.goals_m.copy()
    r.session.mouse_path(_circle_px(150.0))
    offer = r.session.figure
    assert offer is not None
    assert offer.closed
    suggestion = read_message(encode_frame(r.session.snapshot()))["path"]["suggestion"]
    assert suggestion["kind"] == "figure"
    assert suggestion["n_drones"] == 6
    # An ellipse of 0.47 m x 0.63 m semi-axes: 3.43 m of outline, 9 drones at 0.35 m apart;
    # the label says so before anything flies.
    assert suggestion["fits"] == 9
    assert suggestion["label"] == "figure of 6 drones (9 fit)"
    slots = np.asarray(suggestion["slots_m"])
    centre, axes = _ellipse_m(r, 150.0)
    on = np.linalg.norm((slots[:, [0, 2]] - centre) / axes, axis=1)
    np.testing.assert_allclose(on, 1.0, atol=0.01)
    gaps = np.linalg.norm(np.diff(np.vstack([slots, slots[:1]]), axis=0), axis=1)
    # Evenly spread: equal arcs; their chords differ a little round the ellipse's ends.
    np.testing.assert_allclose(gaps, gaps.mean(), rtol=0.05)
    assert gaps.min() >= r.cfg.swarm.safety_distance_m + r.cfg.swarm.safety_margin_m
    r.run(1.0)
    np.testing.assert_allclose(r.fleet.state.goals_m, goals_before)


def test_the_accepted_figure_is_flown_upright_at_its_drawn_size(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(150.0))
    slots = r.session.figure.slots_m.copy()
    fired = r.session.request("accept_shape")
    assert [c.name for c in fired] == ["fly_figure"]
    assert isinstance(r.session.shape, Figure)
    assert r.session.figure is None
    r.until(lambda: r.fleet.is_idle and str(r.fleet.state.phase) == "formation", 30.0)
    pos = r.fleet.state.positions_m
    # Every slot has a drone near it, standing in the drawn circle (heights differ).
    nearest = np.linalg.norm(pos[:, None] - slots[None], axis=2).min(axis=0)
    assert nearest.max() < 0.08
    assert np.ptp(pos[:, 2]) > 0.6
    assert min_separation_m(pos) >= r.cfg.swarm.safety_distance_m


def test_the_hand_scales_and_moves_a_flown_figure_keeping_its_form(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(150.0))
    r.session.request("accept_shape")
    r.until(lambda: r.fleet.is_idle and str(r.fleet.state.phase) == "formation", 30.0)
    figure = r.session.shape
    r.run(0.6, Gesture.FIVE, pose=lambda t: hand(320, 240, 100, 0.0, 1.5))
    assert r.names()[-1] == "follow"
    r.run(4.0, Gesture.FIVE, pose=lambda t: hand(360, 200, 100, 0.0, 1.5))
    assert r.session.shape is figure  # following keeps the figure, not a named shape
    goals = r.fleet.state.goals_m
    pose = r.session.formation
    expected = figure.unit_m * pose.spacing_m + pose.center_m
    np.testing.assert_allclose(np.sort(goals, axis=0), np.sort(expected, axis=0), atol=1e-6)


def test_a_figure_too_small_for_the_swarm_says_how_many_fit_and_offers_nothing(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(40.0))
    assert r.session.figure is None
    text = r.session.notice.text
    # 0.92 m of outline would take 2, but across the little ellipse they would be 0.33 m apart.
    assert "figure not taken: it holds 1 of the 6 drones at 0.35 m apart" in text
    assert "draw it larger" in text
    assert r.session.snapshot()["path"]["suggestion"] is None


def test_a_discarded_figure_changes_nothing(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(150.0))
    goals_before = r.fleet.state.goals_m.copy()
    fired = r.session.request("keep_stroke")
    assert [c.name for c in fired] == ["discard_figure"]
    assert r.session.figure is None
    assert r.session.mode == Mode.FORMATION
    assert r.session.shape is None
    r.run(0.5)
    np.testing.assert_allclose(r.fleet.state.goals_m, goals_before)


def test_an_open_stroke_puts_drones_from_end_to_end(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    x = np.linspace(120.0, 520.0, 50)
    stroke = np.column_stack([x, 200.0 + 60.0 * np.sin(x / 60.0), np.linspace(0, 1, 50)])
    r.session.mouse_path(stroke)
    offer = r.session.figure
    assert not offer.closed
    ends = screen_to_world(stroke[[0, -1], :2], None, r.cfg.screen, r.cfg.zone)
    np.testing.assert_allclose(offer.slots_m[[0, -1]][:, [0, 2]], ends[:, [0, 2]], atol=1e-9)


def test_a_figure_leaving_formation_mode_is_dropped(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(150.0))
    r.run(0.7, Gesture.THUMBS_UP)  # back to hover
    assert r.session.mode == Mode.HOVER
    assert r.session.figure is None


@pytest.mark.parametrize("points", [1, 2])
def test_a_dot_is_not_a_figure(rig, points):
    r = rig(n_drones=3)
    _in_formation_mode(r)
    r.session.mouse_path(
        np.column_stack([np.full(points, 300.0), np.full(points, 200.0), np.arange(points)])
    )
    assert r.session.figure is None
    assert "figure not taken" in r.session.notice.text


# -- a figure drawn by the hand: formation mode's figure pen (one), flown with rock --------


PEN_HOLD_S = 0.24
"""Long enough for the figure pen's hold (0.2 s) at the 50 Hz ticks."""


def _tip_on_circle(radius_px: float, seconds: float, wait_s: float = PEN_HOLD_S):
    """A hand whose index tip waits ``wait_s`` on the start of the circle of
    :func:`_circle_px`, then goes once round it in ``seconds``."""

    def pose(t_s: float):
        a = 2.0 * np.pi * float(np.clip((t_s - wait_s) / seconds, 0.0, 1.0))
        tip = CENTRE_PX + radius_px * np.array([np.cos(a), np.sin(a)])
        return hand(320, 300, 100, tip=(float(tip[0]), float(tip[1])))

    return pose


def _draw_by_hand(r, radius_px: float = 150.0, seconds: float = 2.0) -> None:
    """Hold the figure pen while the tip goes round the circle (the hand stays on one)."""
    r.run(PEN_HOLD_S + seconds + 0.1, Gesture.ONE, pose=_tip_on_circle(radius_px, seconds))


def test_a_figure_drawn_by_hand_is_shown_as_it_grows_and_offered_when_the_pen_ends(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    goals_before = r.fleet.state.goals_m.copy()
    pose = _tip_on_circle(150.0, 2.0)
    start = r.t_s
    for _ in range(round((PEN_HOLD_S + 1.0) / r.dt_s)):
        r.tick(Gesture.ONE, pose(r.t_s - start))
    assert "draw_figure" in r.names()
    drawn = np.asarray(r.session.snapshot()["path"]["figure_px"])
    # Half the circle so far (0.98 of a turn's half, to the last frame at 1.22 s), a point a
    # frame, every point on it; nothing offered yet.
    np.testing.assert_allclose(np.linalg.norm(drawn - CENTRE_PX, axis=1), 150.0, atol=1e-6)
    np.testing.assert_allclose(np.arctan2(*(drawn[-1] - CENTRE_PX)[::-1]), 0.98 * np.pi)
    assert 50 <= len(drawn) <= 51
    assert r.session.figure is None
    for _ in range(round(1.1 / r.dt_s)):
        r.tick(Gesture.ONE, pose(r.t_s - start))
    r.run(0.1, Gesture.NONE)
    offer = r.session.figure
    assert offer is not None
    assert offer.closed
    assert offer.source == "hand"
    assert r.session.snapshot()["path"]["figure_px"] == []
    suggestion = r.session.snapshot()["path"]["suggestion"]
    # The same figure as the mouse's circle: the same count fits.
    assert (suggestion["source"], suggestion["fits"]) == ("hand", 9)
    centre, axes = _ellipse_m(r, 150.0)
    on = np.linalg.norm((offer.slots_m[:, [0, 2]] - centre) / axes, axis=1)
    np.testing.assert_allclose(on, 1.0, atol=0.01)
    assert "rock or A flies it" in r.session.events[-1]
    r.run(1.0)
    np.testing.assert_allclose(r.fleet.state.goals_m, goals_before)


def test_rock_flies_the_figure_drawn_by_hand(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    _draw_by_hand(r)
    r.run(0.1, Gesture.NONE)
    slots = r.session.figure.slots_m.copy()
    fired = r.run(0.3, Gesture.ROCK)
    assert [c.name for c in fired] == ["fly_figure"]
    assert isinstance(r.session.shape, Figure)
    r.until(lambda: r.fleet.is_idle and str(r.fleet.state.phase) == "formation", 30.0)
    nearest = np.linalg.norm(r.fleet.state.positions_m[:, None] - slots[None], axis=2).min(axis=0)
    assert nearest.max() < 0.08


def test_rock_and_the_answer_keys_do_nothing_in_formation_mode_without_a_figure(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    r.run(0.3, Gesture.NONE)
    assert r.run(1.0, Gesture.ROCK) == []
    assert r.session.request("accept_shape") == []
    assert "no shape suggested" in r.session.notice.text
    assert r.session.shape is None


def test_a_raw_flicker_skips_a_frame_but_does_not_end_the_figure(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    pose = _tip_on_circle(150.0, 2.5, wait_s=0.0)  # every frame moves the tip 7.5 px
    start = r.t_s
    for k in range(round((PEN_HOLD_S + 2.0) / r.dt_s)):
        # every tenth frame the raw classifier says two; the stabilized gesture stays one
        r.tick(Gesture.ONE, pose(r.t_s - start), Gesture.TWO if k % 10 == 5 else Gesture.ONE)
    assert r.session.figure is None
    drawn = r.session.snapshot()["path"]["figure_px"]
    # The pen fires at the 11th frame; of the 102 frames from there, the 10 flickers are skipped.
    assert len(drawn) == 102 - 10


def test_a_pen_held_still_adds_nothing_to_the_figure(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    r.run(2.0, Gesture.ONE, pose=lambda t: hand(320, 300, 100, tip=(300.0, 200.0)))
    assert r.session.snapshot()["path"]["figure_px"] == [[300.0, 200.0]]


def test_a_named_shape_discards_a_figure_drawn_by_hand(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    _draw_by_hand(r)
    r.run(0.1, Gesture.NONE)
    assert r.session.figure is not None
    r.run(0.7, Gesture.THREE)
    assert r.names()[-1] == "triangle"
    assert r.session.figure is None
    assert r.session.snapshot()["path"]["suggestion"] is None


def test_the_hand_lost_while_drawing_offers_the_figure_so_far(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    _draw_by_hand(r)
    r.run(1.0, None)  # no hand: the figure ends with the hand lost
    assert r.session.hand_lost
    assert r.session.figure is not None
    assert r.session.figure.source == "hand"


def test_an_offer_does_not_outlive_a_visit_to_hover(rig):
    r = rig(n_drones=4)
    _in_formation_mode(r)
    _draw_by_hand(r)
    r.run(0.7, Gesture.THUMBS_UP)
    assert r.session.mode == Mode.HOVER
    r.run(0.2, Gesture.NONE)
    r.run(0.6, Gesture.ROCK)
    assert r.session.mode == Mode.FORMATION
    assert r.session.figure is None


def test_with_figure_fill_a_closed_figure_is_filled_and_an_open_one_is_not(rig):
    cfg = Config().replace("session", figure_fill=True)
    r = rig(cfg, n_drones=6)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(150.0))
    offer = r.session.figure
    centre, axes = _ellipse_m(r, 150.0)
    inside = np.linalg.norm((offer.slots_m[:, [0, 2]] - centre) / axes, axis=1)
    # Inside the ellipse, with drones well within it (one at its centre), where an outline has
    # none; a hexagonal lattice at 0.35 m holds 7 in it (its outline 9); the 3D view gets the
    # drawn outline, closed.
    assert inside.max() <= 1.0
    assert inside.min() < 0.5
    assert offer.fits == 7
    assert min_separation_m(offer.slots_m) >= 0.35 - 1e-9
    preview = np.asarray(offer.as_dict()["preview_m"])
    np.testing.assert_allclose(preview[0], preview[-1])
    assert len(preview) == 120 + 1
    # An open stroke has no area: its drones stand along it.
    x = np.linspace(80.0, 560.0, 60)
    stroke = np.column_stack([x, 200.0 + 60.0 * np.sin(x / 60.0), np.linspace(0, 1, 60)])
    r.session.mouse_path(stroke)
    assert not r.session.figure.filled


def test_a_figure_larger_than_the_goal_box_is_refused_before_it_is_offered(rig):
    r = rig(n_drones=15)
    _in_formation_mode(r)
    a = np.linspace(0.0, 2.0 * np.pi, 200)
    stroke = np.column_stack([320 + 235 * np.cos(a), 240 + 235 * np.sin(a), np.linspace(0, 2, 200)])
    r.session.mouse_path(stroke)
    assert r.session.figure is None
    text = r.session.notice.text
    assert "figure not taken: it is" in text
    assert "m high, more than the 1.70 m x 1.55 m the geofence leaves for goals" in text
    assert "draw it smaller" in text


def test_a_figure_drawn_at_the_edge_is_offered_where_the_fleet_will_fly_it(rig):
    """A stroke along the top of the camera view is the zone's ceiling: the offer moves it just
    into the goal box, so the rings show where the drones really go."""
    from swarmpaint.swarm.safety import goal_bounds

    r = rig(n_drones=3)
    _in_formation_mode(r)
    x = np.linspace(100.0, 540.0, 40)
    r.session.mouse_path(np.column_stack([x, np.zeros(40), np.linspace(0, 1, 40)]))
    slots = r.session.figure.slots_m
    lo, hi = goal_bounds(r.cfg)
    np.testing.assert_allclose(slots[:, 2], hi[2])
    assert np.all(slots >= lo - 1e-9)
    assert np.all(slots <= hi + 1e-9)


def test_a_tip_that_is_not_a_number_is_skipped_by_the_figure_pen(rig):
    r = rig(n_drones=6)
    _in_formation_mode(r)
    circle = _tip_on_circle(150.0, 2.0)
    nan_tip = hand(320, 300, 100, tip=(float("nan"), float("nan")))
    start = r.t_s
    for _ in range(round((PEN_HOLD_S + 2.1) / r.dt_s)):
        t = r.t_s - start
        r.tick(Gesture.ONE, nan_tip if 0.2 <= t < 0.26 else circle(t))
    r.run(0.1, Gesture.NONE)
    assert r.session.figure is not None
    assert r.session.figure.source == "hand"


@pytest.mark.parametrize("mode", ["hover", "formation"])
def test_an_empty_mouse_path_is_refused_in_one_line(rig, mode):
    from swarmpaint.errors import InputDataError

    r = rig(n_drones=3)
    if mode == "formation":
        _in_formation_mode(r)
    else:
        r.take_off()
    with pytest.raises(InputDataError, match="at least one finite") as info:
        r.session.mouse_path(np.zeros((0, 3)))
    assert "\n" not in str(info.value)


def test_a_figure_wider_than_the_hand_spacing_range_flies_at_its_drawn_size(rig):
    """2 drones on the circle stand 1.125 m apart, above session.max_spacing_m (1 m): the offer
    and the flight keep the drawn size; the clamp shrinks only what would not fit."""
    r = rig(n_drones=2)
    _in_formation_mode(r)
    r.session.mouse_path(_circle_px(180.0))
    offer = r.session.figure
    assert offer.spacing_m > r.cfg.session.max_spacing_m
    centre, axes = _ellipse_m(r, 180.0)
    on = np.linalg.norm((offer.slots_m[:, [0, 2]] - centre) / axes, axis=1)
    np.testing.assert_allclose(on, 1.0, atol=0.01)
    r.session.request("accept_shape")
    assert r.session.formation.spacing_m == pytest.approx(offer.spacing_m)
    r.until(lambda: r.fleet.is_idle and str(r.fleet.state.phase) == "formation", 30.0)
    nearest = np.linalg.norm(r.fleet.state.positions_m[:, None] - offer.slots_m[None], axis=2)
    assert nearest.min(axis=0).max() < 0.08
