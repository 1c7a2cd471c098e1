"""Keyframed shows: parsing, planning, validation and flight by the show fleet (swarm.shows)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from swarmpaint.config import Config
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.fleet import MIN_JERK_PEAK_SPEED, TRANSITION_SPEED_SHARE, FleetPhase
from swarmpaint.swarm.safety import min_separation_m
from swarmpaint.swarm.show_fleet import ShowFleet
from swarmpaint.swarm.shows import (
    check_show,
    load_show,
    min_jerk,
    parse_show,
    plan_show,
)
from swarmpaint.vehicles.simulator import QuadrotorSimulator

BUNDLED = Path(__file__).parents[2] / "src" / "swarmpaint" / "data" / "shows"
STAR = [[0, 1], [-0.25, 0.34], [-0.95, 0.31], [-0.4, -0.13], [-0.59, -0.81], [0, -0.42],
        [0.59, -0.81], [0.4, -0.13], [0.95, 0.31], [0.25, 0.34]]  # fmt: skip


def _zone(size_m: float = 30.0) -> Config:
    return Config().replace("zone", size_x_m=size_m, size_y_m=size_m, size_z_m=8.0)


def _show(*frames: dict, **top: object) -> dict:
    return {"name": "test", "height_m": 3.0, "spacing_m": 0.6, "fill": True, **top,
            "keyframe": list(frames)}  # fmt: skip


def test_the_bundled_show_passes_for_100_drones() -> None:
    show = load_show(BUNDLED / "ring-star-heart.toml")
    check = check_show(show, 100, _zone(50.0))
    assert check.ok, check.problems()
    assert [k.keyframe.name for k in check.keyframes] == ["ring", "star", "heart"]
    plan = check.plan
    assert plan is not None
    for slots in plan.slots_m:
        assert min_separation_m(slots) >= 0.6 - 1e-9
    assert plan.slots_m.shape == (3, 100, 3)


def test_offsets_follow_the_keyframes_and_a_minimum_jerk_line_between() -> None:
    show = parse_show(
        _show(
            {"time_s": 0, "hold_s": 2, "shape": "line"},
            {"time_s": 12, "hold_s": 1, "shape": "line", "center_m": [4.0, 0.0, 0.0]},
        ),
        BUNDLED,
    )
    plan = plan_show(show, 5)
    start, _ = plan.offsets_at(1.0)
    assert_allclose(start, plan.slots_m[0])
    middle, velocity = plan.offsets_at(7.0)  # half way from 2 s to 12 s
    assert_allclose(middle, 0.5 * (plan.slots_m[0] + plan.slots_m[1]))
    assert_allclose(velocity[:, 0], 1.875 * 4.0 / 10.0)
    end, still = plan.offsets_at(100.0)
    assert_allclose(end, plan.slots_m[1])
    assert not still.any()


@given(u=st.floats(0.0, 1.0))
def test_the_minimum_jerk_profile_stays_in_0_1_and_peaks_at_1_875(u: float) -> None:
    s, rate = min_jerk(u)
    assert 0.0 <= s <= 1.0
    assert 0.0 <= rate <= MIN_JERK_PEAK_SPEED + 1e-12
    assert min_jerk(0.5)[1] == pytest.approx(MIN_JERK_PEAK_SPEED)


def test_a_transition_too_fast_is_refused_naming_the_keyframe_and_the_time_it_needs() -> None:
    show = parse_show(
        _show(
            {"name": "left", "time_s": 0, "hold_s": 0, "shape": "grid"},
            {"name": "right", "time_s": 2, "shape": "grid", "center_m": [10.0, 0.0, 0.0]},
        ),
        BUNDLED,
    )
    check = check_show(show, 9, _zone())
    assert not check.ok
    (line,) = [p for p in check.problems() if "m/s," in p]
    assert line.startswith("keyframe 2 (right): the transition needs 9.38 m/s")
    needed_s = MIN_JERK_PEAK_SPEED * 10.0 / (TRANSITION_SPEED_SHARE * 1.0)
    assert f"at least {needed_s:.1f} s" in line
    assert any("m/s^2" in p for p in check.problems())


def test_too_close_outside_the_zone_and_out_of_order_keyframes_are_named() -> None:
    show = parse_show(
        _show(
            {"name": "tight", "time_s": 0, "shape": "grid", "spacing_m": 0.2},
            {"name": "far", "time_s": 60, "shape": "grid", "center_m": [40.0, 0.0, 0.0]},
            {"name": "early", "time_s": 30, "shape": "grid"},
        ),
        BUNDLED,
    )
    problems = check_show(show, 16, _zone()).problems()
    assert any(p.startswith("keyframe 1 (tight): drones 0.200 m apart") for p in problems)
    assert any(p.startswith("keyframe 2 (far): slots reach x 39.1..40.9") for p in problems)
    assert any(p.startswith("keyframe 3 (early): time_s 30 is not after") for p in problems)


@pytest.mark.parametrize(("spacing_m", "ok"), [(0.36, False), (0.5, True)])
def test_paths_that_come_close_are_refused_with_the_spacing_that_keeps_them_apart(
    spacing_m: float, ok: bool
) -> None:
    show = parse_show(
        _show(
            {"time_s": 0, "shape": "grid"},
            {"time_s": 30, "shape": "circle", "rotation_deg": 37},
            spacing_m=spacing_m,
            fill=False,
        ),
        BUNDLED,
    )
    problems = check_show(show, 60, _zone()).problems()
    if ok:  # CAPT: slots sqrt(2) x 0.35 m apart, no two straight paths closer than 0.35 m
        assert problems == []
    else:
        (problem,) = problems
        assert (
            "come 0.259 m close on the way in, less than 0.35 m: set the slots of this " in problem
        )
        assert "keyframe and the one before at least 0.495 m apart (spacing_m)" in problem


def test_a_figure_that_cannot_hold_the_drones_fails_its_keyframe() -> None:
    show = parse_show(
        _show({"name": "small star", "time_s": 0, "contour": STAR, "size_m": 1.0}), BUNDLED
    )
    check = check_show(show, 50, _zone())
    assert check.plan is None
    assert not check.ok
    assert check.problems()[0].startswith("keyframe 1 (small star): 50 drones do not fit")


def test_a_keyframe_takes_its_figure_from_an_image(tmp_path: Path) -> None:
    """``image = "logo.png"``: the figure's outlines, filled and scaled like an SVG's."""
    import cv2

    image = np.full((200, 300), 255, np.uint8)
    cv2.rectangle(image, (20, 40), (280, 160), 0, -1)  # a 260 x 120 px bar
    cv2.imwrite(str(tmp_path / "logo.png"), image)
    show = parse_show(_show({"time_s": 0, "image": "logo.png", "size_m": 13.0}), tmp_path)
    check = check_show(show, 40, _zone())
    assert check.ok, check.problems()
    assert check.plan is not None
    (slots,) = check.plan.slots_m
    # Filled at 0.6 m spacing, the bar's 13 m x 6 m with its longer side along x.
    extent = np.ptp(slots[:, :2], axis=0)
    assert 11.0 < extent[0] <= 13.0
    assert 4.5 < extent[1] <= 6.0
    assert min_separation_m(slots) >= 0.6 - 1e-9


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"time_s": 0}, "exactly one formation source"),
        ({"time_s": 0, "shape": "line", "svg": "ring.svg"}, "got shape, svg"),
        ({"time_s": 0, "shape": "blob"}, "unknown shape 'blob'"),
        ({"time_s": "soon", "shape": "line"}, "time_s must be a finite number"),
        ({"time_s": 0, "shape": "line", "colour": "red"}, "unknown key 'colour'"),
        ({"time_s": 0, "svg": "missing.svg"}, "does not exist"),
        ({"time_s": 0, "image": "missing.png"}, "does not exist"),
        ({"time_s": 0, "contour": [[0, 0], [0, 0]]}, "degenerate"),
        ({"time_s": -1, "shape": "line"}, "must not be negative"),
        # numbers no show needs: refused before any zone, lattice or timing is computed from them
        ({"time_s": 10**400, "shape": "line"}, "time_s = an integer of 401 digits is beyond"),
        ({"time_s": 0, "shape": "line", "spacing_m": 1e200}, r"spacing_m = 1e\+200 is beyond"),
        ({"time_s": 0, "shape": "line", "center_m": [0, 0, 1e308]}, "center_m = 1e.308 is beyond"),
        ({"time_s": 0, "contour": [[0, 0], [1, 0], [1, 1]], "size_m": 1e200}, "size_m = 1e.200"),
        ({"time_s": 1e5, "hold_s": 1e5, "shape": "line"}, "hold ends at 2e.05 s, later than 3600"),
        ({"time_s": 0, "shape": "line", "name": "k\nOK: passes"}, "name must be a line"),
        ({"time_s": 0, "shape": "line", "name": {"a": 1}}, "name must be a line"),
        (
            {"time_s": 0, "svg": "ring.svg", "fill": True, "size_m": 2000.0, "spacing_m": 0.01},
            "filled 0.01 m apart needs 4.62e.10 lattice points, more than 2e.06",
        ),
    ],
)
def test_malformed_keyframes_are_refused_in_one_line(table: dict, message: str) -> None:
    with pytest.raises(InputDataError, match=message) as info:
        plan_show(parse_show(_show(table), BUNDLED), 10)
    assert "\n" not in str(info.value)


def test_a_show_file_of_a_5000_digit_integer_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "digits.toml"
    path.write_text("[[keyframe]]\nshape = 'line'\ntime_s = 1" + "0" * 5000 + "\n")
    with pytest.raises(InputDataError, match="holds an integer of thousands of digits"):
        load_show(path)


def test_a_show_fleet_flies_the_show_and_hand_poses_move_turn_and_scale_it() -> None:
    cfg = _zone(12.0)
    show = parse_show(
        _show(
            {"time_s": 0, "hold_s": 1, "shape": "circle"},
            {"time_s": 8, "hold_s": 1, "contour": STAR, "fill": False},
        ),
        BUNDLED,
    )
    plan = check_show(show, 8, cfg).plan
    assert plan is not None
    backend = QuadrotorSimulator(8, cfg.vehicle, cfg.zone)
    dt_s = 1.0 / cfg.swarm.control_rate_hz
    with ShowFleet(backend, cfg, plan) as fleet:
        fleet.take_off(2.0)
        fleet.run_until_idle(dt_s, 30.0)
        fleet.go_to_formation("line", [0.0, 0.0, 2.0], 0.6, 0.0)
        assert not fleet.is_idle
        fleet.set_formation_pose([1.0, -0.5, 2.0], 0.9, 0.4)
        closest = math.inf
        for _ in range(int(120 / dt_s)):
            state = fleet.step(dt_s)
            closest = min(closest, state.min_separation_m)
            if fleet.show_done:
                break
        assert fleet.show_done
        assert closest >= cfg.swarm.safety_distance_m
        pose = fleet.pose
        assert_allclose(pose.center_m, [1.0, -0.5, 3.0], atol=1e-6)
        assert pose.scale == pytest.approx(1.5)
        assert pose.rotation_rad == pytest.approx(0.4)
        turn = np.array([[math.cos(0.4), -math.sin(0.4), 0], [math.sin(0.4), math.cos(0.4), 0],
                         [0, 0, 1]])  # fmt: skip
        expected = pose.center_m + 1.5 * fleet.plan.slots_m[-1] @ turn.T
        assert_allclose(state.goals_m, expected, atol=1e-6)
        assert np.max(np.linalg.norm(state.positions_m - state.goals_m, axis=1)) < 0.1
        fleet.land()
        fleet.run_until_idle(dt_s, 60.0)
        assert fleet.phase is FleetPhase.LANDED


def test_a_figure_of_many_turns_holds_a_few_drones_where_it_holds_many() -> None:
    """A spiral of 14 turns held 50 drones but refused 2 to 10 ("at any sensible size, over
    1.1 m across"): the refusal was relative to what the count alone needs."""
    from swarmpaint.swarm.contours import make_contour
    from swarmpaint.swarm.shows import Formation, normalized

    turn = np.linspace(0.0, 28 * np.pi, 900)
    spiral = make_contour(np.column_stack([turn * np.cos(turn), turn * np.sin(turn)]), False)
    outline = Formation(
        "spiral", 0.6, False, 0.0, np.zeros(3), contours=tuple(normalized([spiral]))
    )
    for n in (2, 3, 5, 10, 20, 50):
        assert outline.fitting_size_m(n) < 25.0
        assert min_separation_m(outline.slots(n)) >= 0.6 - 1e-9
