"""Motion capture through the real ``motioncapture`` package and its ``mock`` system."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from swarmpaint.config import Config, MocapConfig
from swarmpaint.errors import ConfigError, DeviceError
from swarmpaint.vehicles.mocap import MocapStream, body_names

MOCK = MocapConfig(type="mock", mock_rigid_bodies="cf1(0.5,-0.25,0,1,0,0,0);cf3(1,2,3,0,0,0,1)")


class Poses:
    """Collects what the stream sends, and signals after ``wanted`` poses."""

    def __init__(self, wanted: int) -> None:
        self.got: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.enough = threading.Event()
        self.wanted = wanted

    def __call__(self, i: int, position_m: np.ndarray, quaternion: np.ndarray) -> None:
        self.got.append((i, position_m, quaternion))
        if len(self.got) >= self.wanted:
            self.enough.set()


def test_each_drone_gets_its_rigid_bodys_pose_and_unknown_bodies_are_ignored() -> None:
    poses = Poses(wanted=20)
    now = [100.0]
    stream = MocapStream(MOCK, ["cf1", "cf2", "cf3"], poses, monotonic=lambda: now[0])
    stream.start()
    try:
        assert poses.enough.wait(timeout=30)
    finally:
        stream.stop()
    by_drone = {i: (p, q) for i, p, q in poses.got}
    assert set(by_drone) == {0, 2}
    np.testing.assert_allclose(by_drone[0][0], [0.5, -0.25, 0.0])
    np.testing.assert_allclose(by_drone[0][1], [0.0, 0.0, 0.0, 1.0])  # x, y, z, w
    np.testing.assert_allclose(by_drone[2][0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(by_drone[2][1], [0.0, 0.0, 1.0, 0.0], atol=1e-7)
    ages = stream.ages_s()
    assert ages[0] == 0.0
    assert ages[2] == 0.0
    assert ages[1] == np.inf  # cf2 is never seen
    now[0] += 1.5  # the stream has stopped: the poses grow old
    np.testing.assert_allclose(stream.ages_s()[[0, 2]], [1.5, 1.5])


def test_a_body_reported_with_a_zero_quaternion_counts_as_unseen() -> None:
    """Some systems report a body their cameras lose as zeros, the quaternion included: that is
    no pose to fly on, so the body ages as a lost one does. A quaternion of another length is
    sent as the unit one it stands for, if it is nearly one."""
    cfg = MocapConfig(type="mock", mock_rigid_bodies="cf1(0,0,0,0,0,0,0);cf2(1,1,1,1.05,0,0,0)")
    poses = Poses(wanted=10)
    stream = MocapStream(cfg, ["cf1", "cf2"], poses, monotonic=lambda: 7.0)
    stream.start()
    try:
        assert poses.enough.wait(timeout=30)
    finally:
        stream.stop()
    assert {i for i, _, _ in poses.got} == {1}
    np.testing.assert_allclose(poses.got[0][2], [0.0, 0.0, 0.0, 1.0])
    assert stream.ages_s()[0] == np.inf


def test_body_names_default_to_cf1_and_a_mismatched_list_is_refused() -> None:
    assert body_names(MocapConfig(), 3) == ["cf1", "cf2", "cf3"]
    assert body_names(MocapConfig(rigid_bodies=("a", "b")), 2) == ["a", "b"]
    with pytest.raises(ConfigError, match="one rigid body per drone"):
        Config().replace("crazyflie", uris=["udp://127.0.0.1:1"]).replace(
            "mocap", rigid_bodies=["a", "b"]
        )
    with pytest.raises(ConfigError, match=r"needs mocap\.hostname"):
        Config().replace("mocap", type="vicon")


def test_a_system_that_refuses_is_a_device_error_naming_it() -> None:
    stream = MocapStream(MocapConfig(type="qualisys", hostname="127.0.0.1"), ["cf1"], Poses(1))
    with pytest.raises(
        DeviceError, match=r"cannot connect to the qualisys motion-capture system at 127\.0\.0\.1"
    ):
        stream.start()
