"""HandTracker on real photos and a real video against MediaPipe's golden outputs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest
from scipy.optimize import linear_sum_assignment

from swarmpaint.errors import InputDataError, ModelError
from swarmpaint.perception.landmarker import HandTracker, other_hand, track, true_handedness
from swarmpaint.perception.sources import VideoSource
from swarmpaint.perception.types import Frame, Handedness

pytestmark = pytest.mark.fixtures

THUMBS_UP_PHOTOS = {
    "hand_thumb_up.jpg": Handedness.LEFT,
    "thumbs-up_960px.jpg": Handedness.RIGHT,
    "hand_landmarker_test_image.jpg": Handedness.RIGHT,
}
"""Each photo's most confident hand, as seen in the photo (palm side of a fist, thumb up)."""


def _image(fixtures_dir: Path, name: str) -> npt.NDArray[np.uint8]:
    image = cv2.imread(str(fixtures_dir / "photos" / name))
    assert image is not None, name
    return np.asarray(image, dtype=np.uint8)


def _fist_chirality(landmarks_px: npt.NDArray[np.float64]) -> Handedness:
    """The hand from geometry alone: curled fingers lie on the palm side of the palm plane.

    With F = wrist -> middle knuckle and T = little -> index knuckle, a right hand's palm normal
    is T x F (any right-handed frame, here image x right, y down, z away from the camera).
    """
    forward = landmarks_px[9] - landmarks_px[0]
    thumb_side = landmarks_px[5] - landmarks_px[17]
    palm_normal = np.cross(thumb_side, forward)
    curled = landmarks_px[[6, 7, 10, 11, 14, 15, 18, 19]].mean(axis=0)
    palm = landmarks_px[[0, 5, 9, 13, 17]].mean(axis=0)
    return Handedness.RIGHT if (curled - palm) @ palm_normal > 0 else Handedness.LEFT


def _best_hand(frame: Frame) -> int:
    return int(np.argmax([h.handedness_score for h in frame.hands]))


@pytest.mark.parametrize(("name", "expected"), THUMBS_UP_PHOTOS.items())
def test_thumbs_up_photo_has_a_hand_with_true_handedness(
    fixtures_dir: Path, image_tracker: HandTracker, name: str, expected: Handedness
) -> None:
    image = _image(fixtures_dir, name)
    frame = image_tracker.detect(image, 0.0)
    assert len(frame.hands) >= 1
    hand = frame.hands[_best_hand(frame)]
    assert hand.landmarks_norm.shape == (21, 3)
    assert hand.landmarks_norm.dtype == np.float64
    assert (hand.image_width_px, hand.image_height_px) == (image.shape[1], image.shape[0])
    assert hand.handedness is expected
    assert _fist_chirality(hand.landmarks_px) is expected


@pytest.mark.parametrize("name", THUMBS_UP_PHOTOS)
def test_mirror_keeps_the_persons_hand_and_flips_landmarks(
    fixtures_dir: Path, image_tracker: HandTracker, mirrored_tracker: HandTracker, name: str
) -> None:
    image = _image(fixtures_dir, name)
    plain = image_tracker.detect(image, 0.0)
    mirrored = mirrored_tracker.detect(image, 0.0)
    flipped_photo = image_tracker.detect(np.ascontiguousarray(image[:, ::-1]), 0.0)
    hand = plain.hands[_best_hand(plain)]
    seen_mirrored = mirrored.hands[_best_hand(mirrored)]
    other_persons = flipped_photo.hands[_best_hand(flipped_photo)]
    assert seen_mirrored.handedness is hand.handedness
    assert other_persons.handedness is other_hand(hand.handedness)
    assert _fist_chirality(other_persons.landmarks_px) is other_persons.handedness
    # MediaPipe is not exactly equivariant to flips: compare palm centres (normalized units).
    palm = [0, 5, 9, 13, 17]
    centre = hand.landmarks_norm[palm, :2].mean(axis=0)
    centre_mirrored = seen_mirrored.landmarks_norm[palm, :2].mean(axis=0)
    np.testing.assert_allclose([1.0 - centre_mirrored[0], centre_mirrored[1]], centre, atol=0.04)
    assert mirrored.image_bgr is not None
    np.testing.assert_array_equal(mirrored.image_bgr, image[:, ::-1])


def _match_to_expected(
    found_px: list[npt.NDArray[np.float64]], expected_px: npt.NDArray[np.float64]
) -> list[tuple[int, int]]:
    cost = np.array([[np.linalg.norm(f - e, axis=1).mean() for e in expected_px] for f in found_px])
    rows, cols = linear_sum_assignment(cost)
    return list(zip(rows.tolist(), cols.tolist(), strict=True))


@pytest.mark.parametrize("mirror", [False, True])
def test_two_hands_of_hands_jpg_within_20_px(
    fixtures_dir: Path,
    image_tracker: HandTracker,
    mirrored_tracker: HandTracker,
    mirror: bool,
) -> None:
    expected = json.loads((fixtures_dir / "photos" / "hands_expected_keypoints.json").read_text())
    expected_px = np.asarray(expected["hands_xy_px"], dtype=float)
    image = _image(fixtures_dir, "hands.jpg")
    frame = (mirrored_tracker if mirror else image_tracker).detect(image, 0.0)
    assert len(frame.hands) == 2
    found = [h.landmarks_px[:, :2] for h in frame.hands]
    if mirror:
        found = [np.column_stack([image.shape[1] - p[:, 0], p[:, 1]]) for p in found]
    pairs = _match_to_expected(found, expected_px)
    assert sorted(c for _, c in pairs) == [0, 1]
    for f, e in pairs:
        # Upstream's criterion: every coordinate of every keypoint within 20 px.
        assert np.abs(found[f] - expected_px[e]).max() < 20.0
        assert np.linalg.norm(found[f] - expected_px[e], axis=1).mean() < 10.0
    # The same left hand twice (one copy turned upside down), backs towards the camera.
    assert [h.handedness for h in frame.hands] == [Handedness.LEFT, Handedness.LEFT]


def test_video_landmarks_match_golden_frames(fixtures_dir: Path, hand_model_path: Path) -> None:
    golden = json.loads((fixtures_dir / "video" / "asl_hand.full.json").read_text())
    errors_px = []
    timestamps_s = []
    with (
        HandTracker(hand_model_path, running_mode="video", max_hands=1) as tracker,
        VideoSource(fixtures_dir / "video" / "asl_hand.25fps.mp4") as video,
    ):
        for (t_s, image), expected in zip(video, golden, strict=True):
            frame = tracker.detect(image, t_s)
            timestamps_s.append(t_s)
            if not frame.hands:
                errors_px.append(np.inf)
                continue
            found = frame.hands[0].landmarks_px[:, :2]
            errors_px.append(np.linalg.norm(found - np.asarray(expected)[:, :2], axis=1).mean())
    assert len(errors_px) == 325
    np.testing.assert_allclose(np.diff(timestamps_s), 1.0 / 25.0, atol=1e-9)
    # Tolerance: mean landmark error below 10 px (the frames are 620 x 1080 px).
    assert np.mean(np.asarray(errors_px) < 10.0) >= 0.95


def test_image_without_hand_gives_empty_frame(image_tracker: HandTracker) -> None:
    frame = image_tracker.detect(np.full((240, 320, 3), 255, np.uint8), 1.5)
    assert frame.hands == ()
    assert frame.timestamp_s == 1.5


def test_track_runs_a_source_through_the_tracker(
    fixtures_dir: Path, image_tracker: HandTracker
) -> None:
    blank = np.full((120, 160, 3), 255, np.uint8)
    images = [(0.0, blank), (0.04, _image(fixtures_dir, "hands.jpg")), (0.08, blank)]
    frames = list(track(image_tracker, images))
    assert [f.timestamp_s for f in frames] == [0.0, 0.04, 0.08]
    assert [len(f.hands) for f in frames] == [0, 2, 0]
    assert all(h.timestamp_s == 0.04 for h in frames[1].hands)


def test_bad_image_is_refused(image_tracker: HandTracker) -> None:
    with pytest.raises(InputDataError, match="BGR image"):
        image_tracker.detect(np.zeros((10, 10), np.uint8), 0.0)
    with pytest.raises(InputDataError, match="uint8"):
        image_tracker.detect(np.zeros((10, 10, 3), np.float32), 0.0)  # type: ignore[arg-type]


def test_video_mode_refuses_time_going_backwards(hand_model_path: Path) -> None:
    image = np.zeros((64, 64, 3), np.uint8)
    with HandTracker(hand_model_path, running_mode="video") as tracker:
        tracker.detect(image, 1.0)
        tracker.detect(image, 1.0)  # same millisecond: accepted, nudged forward
        with pytest.raises(InputDataError, match="timestamps must increase"):
            tracker.detect(image, 0.5)


def test_detect_before_open_and_bad_settings(hand_model_path: Path) -> None:
    with pytest.raises(ModelError, match="before open"):
        HandTracker(hand_model_path).detect(np.zeros((8, 8, 3), np.uint8), 0.0)
    with pytest.raises(InputDataError, match="max_hands"):
        HandTracker(hand_model_path, max_hands=0).open()
    with pytest.raises(InputDataError, match="running_mode"):
        HandTracker(hand_model_path, running_mode="live").open()  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("label", "convention", "mirrored", "expected"),
    [
        ("Left", "tasks", False, Handedness.LEFT),
        ("Right", "tasks", False, Handedness.RIGHT),
        ("Left", "tasks", True, Handedness.RIGHT),
        ("Left", "legacy", True, Handedness.LEFT),
        ("Left", "legacy", False, Handedness.RIGHT),
        ("right", "legacy", False, Handedness.LEFT),
    ],
)
def test_true_handedness_for_both_api_conventions(
    label: str, convention: str, mirrored: bool, expected: Handedness
) -> None:
    assert true_handedness(label, convention=convention, image_mirrored=mirrored) is expected  # type: ignore[arg-type]


def test_unknown_handedness_label() -> None:
    with pytest.raises(InputDataError, match="neither"):
        true_handedness("Both", convention="tasks", image_mirrored=False)


def test_a_bundle_mediapipe_loads_but_cannot_run_is_one_line(
    tmp_path: Path, hand_model_path: Path
) -> None:
    """The two networks under each other's names load, then fail in MediaPipe's graph: a
    traceback (and a second one on close) before; one line and status 2 now. In a process of
    its own: MediaPipe's failed graph hangs whoever closes it again, its finalizer included."""
    import subprocess
    import sys
    import zipfile

    with zipfile.ZipFile(hand_model_path) as bundle:
        names = bundle.namelist()
        data = {name: bundle.read(name) for name in names}
    swapped = tmp_path / "swapped.task"
    with zipfile.ZipFile(swapped, "w") as bundle:
        for name, other in zip(names, reversed(names), strict=True):
            bundle.writestr(name, data[other])
    image = tmp_path / "grey.png"
    cv2.imwrite(str(image), np.full((240, 320, 3), 128, np.uint8))
    argv = ["gestures", "classify", "--image", str(image), "--hand-model", str(swapped)]
    done = subprocess.run(
        [sys.executable, "-m", "swarmpaint.app.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if line.startswith("swarmpaint ")]
    assert len(errors) == 1
    assert "MediaPipe could not run the hand model" in errors[0]
    assert "swapped.task" in errors[0]
    assert "Traceback" not in done.stderr
