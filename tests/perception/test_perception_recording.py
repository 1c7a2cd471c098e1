"""Landmark recordings: exact round trip, gzip, malformed files, NaN refusal, timed replay."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from swarmpaint.config import RecordingConfig
from swarmpaint.errors import InputDataError
from swarmpaint.perception.recording import (
    RecordingSource,
    read_meta,
    read_recording,
    write_recording,
)
from swarmpaint.perception.types import Frame, Handedness, HandObservation

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


def _hand(t_s: float, seed: int = 0, world: bool = True) -> HandObservation:
    rng = np.random.default_rng(seed)
    return HandObservation(
        landmarks_norm=rng.uniform(0.0, 1.0, (21, 3)),
        handedness=Handedness.RIGHT if seed % 2 else Handedness.LEFT,
        image_width_px=640,
        image_height_px=480,
        timestamp_s=t_s,
        handedness_score=0.9,
        world_landmarks_m=rng.normal(0.0, 0.05, (21, 3)) if world else None,
    )


def _frames(n: int) -> list[Frame]:
    return [
        Frame(t_s, tuple(_hand(t_s, 10 * i + k, world=k == 0) for k in range(i % 3)))
        for i, t_s in enumerate(np.arange(n) * 0.04)
    ]


def _assert_same(a: list[Frame], b: list[Frame]) -> None:
    assert len(a) == len(b)
    for fa, fb in zip(a, b, strict=True):
        assert fa.timestamp_s == fb.timestamp_s
        assert len(fa.hands) == len(fb.hands)
        for ha, hb in zip(fa.hands, fb.hands, strict=True):
            np.testing.assert_array_equal(ha.landmarks_norm, hb.landmarks_norm)
            assert ha.handedness is hb.handedness
            assert (ha.image_width_px, ha.image_height_px) == (
                hb.image_width_px,
                hb.image_height_px,
            )
            assert ha.timestamp_s == fb.timestamp_s
            if ha.world_landmarks_m is None:
                assert hb.world_landmarks_m is None
            else:
                np.testing.assert_array_equal(ha.world_landmarks_m, hb.world_landmarks_m)


@pytest.mark.parametrize("name", ["rec.jsonl", "rec.jsonl.gz"])
def test_round_trip_is_exact(tmp_path: Path, name: str) -> None:
    frames = _frames(12)
    meta = {"source": "test", "fps_hz": 25.0, "mirror": True}
    assert write_recording(tmp_path / name, frames, meta) == 12
    read_meta_, read_frames = read_recording(tmp_path / name)
    assert read_meta_ == meta
    _assert_same(frames, read_frames)
    assert read_meta(tmp_path / name) == meta


def test_gzip_is_detected_by_content_and_compresses(tmp_path: Path) -> None:
    write_recording(tmp_path / "a.jsonl.gz", _frames(30), {})
    write_recording(tmp_path / "b.jsonl", _frames(30), {})
    assert (tmp_path / "a.jsonl.gz").read_bytes()[:2] == b"\x1f\x8b"
    assert (tmp_path / "a.jsonl.gz").stat().st_size < (tmp_path / "b.jsonl").stat().st_size / 2
    (tmp_path / "a.jsonl.gz").rename(tmp_path / "renamed.jsonl")
    _assert_same(read_recording(tmp_path / "renamed.jsonl")[1], _frames(30))


@settings(max_examples=25, deadline=None)
@given(
    landmarks=arrays(np.float64, (21, 3), elements=finite),
    t_s=st.floats(0.0, 1e6, allow_nan=False),
)
def test_any_finite_landmarks_round_trip(
    tmp_path_factory: pytest.TempPathFactory, landmarks: np.ndarray, t_s: float
) -> None:
    path = tmp_path_factory.mktemp("rt") / "r.jsonl"
    hand = HandObservation(landmarks, Handedness.RIGHT, 320, 240, t_s)
    write_recording(path, [Frame(t_s, (hand,))], {})
    (frame,) = read_recording(path)[1]
    np.testing.assert_array_equal(frame.hands[0].landmarks_norm, landmarks)
    assert frame.timestamp_s == t_s


def test_writing_nan_landmarks_is_refused(tmp_path: Path) -> None:
    hand = _hand(0.0)
    bad = HandObservation(
        np.where(np.arange(63).reshape(21, 3) == 7, np.nan, hand.landmarks_norm),
        Handedness.LEFT,
        640,
        480,
        0.1,
    )
    with pytest.raises(InputDataError, match="frame 1 holds NaN"):
        write_recording(tmp_path / "r.jsonl", [Frame(0.0, (hand,)), Frame(0.1, (bad,))], {})


def test_writing_decreasing_timestamps_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match="frame 1: timestamp"):
        write_recording(tmp_path / "r.jsonl", [Frame(1.0), Frame(0.5)], {})


def _write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


HEADER = json.dumps({"format": "swarmpaint-landmarks", "version": 1, "meta": {}})
GOOD_HAND = {
    "handedness": "left",
    "score": 1.0,
    "width_px": 640,
    "height_px": 480,
    "landmarks": [[0.5, 0.5, 0.0]] * 21,
    "world_m": None,
}


def _frame_line(t_s: float = 0.0, **hand_changes: object) -> str:
    return json.dumps({"t_s": t_s, "hands": [{**GOOD_HAND, **hand_changes}]})


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        ([], "empty file"),
        ([""], "line 1 is blank, expected a swarmpaint-landmarks header"),
        (['{"format": "other"}'], "line 1: not a swarmpaint-landmarks header"),
        (
            [json.dumps({"format": "swarmpaint-landmarks", "version": 99})],
            "line 1: format version 99",
        ),
        ([HEADER, _frame_line(), "{not json"], "line 3: not valid JSON"),
        ([HEADER, "[1, 2]"], "line 2: expected a JSON object"),
        ([HEADER, '{"hands": []}'], "line 2: 't_s' must be a finite number"),
        ([HEADER, '{"t_s": NaN, "hands": []}'], "line 2: NaN is not allowed"),
        ([HEADER, '{"t_s": 1e400, "hands": []}'], "line 2: '1e400' is out of the floating"),
        ([HEADER, '{"t_s": 1' + "0" * 5000 + ', "hands": []}'], "line 2: an integer of 5001"),
        ([HEADER, '{"t_s": 0, "hands": ' + "[" * 5000 + "]" * 5000 + "}"], "line 2: JSON nested"),
        ([HEADER, _frame_line(landmarks=[[0.5, 0.5, 0.0]] * 20)], r"line 2: .*expected 21 \["),
        ([HEADER, _frame_line(landmarks=[["0.5", 0.5, 0.0]] * 21)], r"line 2: .*expected 21 \["),
        ([HEADER, _frame_line(landmarks=[[True, 0.5, 0.0]] * 21)], r"line 2: .*expected 21 \["),
        ([HEADER, _frame_line(width_px=10**9)], "line 2: hand 0: image size 1000000000x480"),
        ([HEADER, _frame_line(0.0), _frame_line(1e7)], "line 3: t_s 1e\\+07 comes 1e\\+07 s after"),
        ([HEADER, _frame_line(0.0), _frame_line(301.0)], "line 3: .*recording.max_gap_s = 300 s"),
        (
            [
                HEADER,
                _frame_line(),
                _frame_line(
                    landmarks=[[0.5, 0.5, 0.0]] * 4 + [[0.1, "NaN", 0]] + [[0.5, 0.5, 0.0]] * 16
                ),
            ],
            "line 3: hand 0 landmarks: expected 21",
        ),
        (
            [HEADER, _frame_line(landmarks=[[0.5, 0.5, 0.0]] * 3 + [[1e308, 0.5, 0]] * 18)],
            r"line 2: hand 0 landmarks: landmark 3 has a coordinate beyond ±1e\+06",
        ),
        ([HEADER, _frame_line(handedness="middle")], "line 2: hand 0: needs 'handedness'"),
        ([HEADER, _frame_line(width_px=0)], "line 2: hand 0: image size 0x480"),
        ([HEADER, _frame_line(1.0), _frame_line(0.5)], "line 3: t_s 0.5 is before"),
    ],
)
def test_malformed_recordings_name_the_line(tmp_path: Path, lines: list[str], message: str) -> None:
    path = _write_lines(tmp_path / "bad.jsonl", lines) if lines else tmp_path / "bad.jsonl"
    if not lines:
        path.write_text("")
    with pytest.raises(InputDataError, match=message) as refused:
        read_recording(path)
    assert str(refused.value).count(str(path)) == 1  # the file and line named once


def test_an_mcap_session_recording_is_sent_to_replay(tmp_path: Path) -> None:
    path = tmp_path / "session.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + bytes(64))
    with pytest.raises(InputDataError, match=r"session\.mcap is an MCAP session recording, not a"):
        read_recording(path)


def test_nan_literal_in_landmarks_is_refused(tmp_path: Path) -> None:
    line = _frame_line().replace("0.5, 0.5, 0.0]]", "0.5, NaN, 0.0]]", 1)
    path = _write_lines(tmp_path / "nan.jsonl", [HEADER, line])
    with pytest.raises(InputDataError, match="line 2: NaN is not allowed"):
        read_recording(path)


def test_long_recordings_are_refused_unless_the_limit_allows_them(tmp_path: Path) -> None:
    frames = [_frame_line(200.0 * k) for k in range(6)]
    path = _write_lines(tmp_path / "long.jsonl", [HEADER, *frames])
    limits = RecordingConfig(max_duration_s=900.0)
    with pytest.raises(InputDataError, match=r"line 7: .*1000 s after the first frame"):
        read_recording(path, limits)
    assert len(read_recording(path, RecordingConfig(max_duration_s=1000.0))[1]) == 6


def test_a_folder_and_a_byte_order_mark(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match="is a directory, not a file"):
        read_recording(tmp_path)
    path = tmp_path / "bom.jsonl"
    path.write_bytes(b"\xef\xbb\xbf" + (HEADER + "\n" + _frame_line(0.5) + "\n").encode())
    assert [f.timestamp_s for f in read_recording(path)[1]] == [0.5]


def test_missing_and_truncated_files(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match="does not exist"):
        read_recording(tmp_path / "nope.jsonl")
    write_recording(tmp_path / "r.jsonl.gz", _frames(50), {})
    data = (tmp_path / "r.jsonl.gz").read_bytes()
    (tmp_path / "cut.jsonl.gz").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputDataError, match=r"cut.jsonl.gz"):
        read_recording(tmp_path / "cut.jsonl.gz")


def test_blank_lines_are_skipped(tmp_path: Path) -> None:
    path = _write_lines(tmp_path / "r.jsonl", [HEADER, "", _frame_line(0.2), "  "])
    assert [f.timestamp_s for f in read_recording(path)[1]] == [0.2]


class FakeClock:
    """A clock that only moves when something sleeps on it."""

    def __init__(self, start_s: float = 100.0) -> None:
        self.now_s = start_s
        self.sleeps_s: list[float] = []

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, duration_s: float) -> None:
        self.sleeps_s.append(duration_s)
        self.now_s += duration_s


def test_realtime_replay_keeps_original_timing(tmp_path: Path) -> None:
    times_s = [5.0, 5.125, 5.25, 5.5, 5.5, 6.0]  # binary-exact, so waits are exact
    write_recording(tmp_path / "r.jsonl", [Frame(t) for t in times_s], {})
    clock = FakeClock()
    released_s = []
    for frame in RecordingSource(
        tmp_path / "r.jsonl", realtime=True, clock=clock, sleep=clock.sleep
    ):
        released_s.append(clock() - 100.0)
        assert frame.timestamp_s in times_s
    np.testing.assert_allclose(released_s, np.array(times_s) - 5.0, atol=1e-12)
    assert len(clock.sleeps_s) == 4  # no sleep for the first frame nor the repeated timestamp


def test_realtime_replay_does_not_wait_when_consumer_is_late(tmp_path: Path) -> None:
    write_recording(tmp_path / "r.jsonl", [Frame(t) for t in (0.0, 0.1, 0.2)], {})
    clock = FakeClock()
    for _ in RecordingSource(tmp_path / "r.jsonl", clock=clock, sleep=clock.sleep):
        clock.now_s += 0.5  # slow consumer
    assert clock.sleeps_s == []


def test_fast_replay_never_sleeps(tmp_path: Path) -> None:
    write_recording(tmp_path / "r.jsonl.gz", _frames(20), {"k": 1})
    clock = FakeClock()
    source = RecordingSource(
        tmp_path / "r.jsonl.gz", realtime=False, clock=clock, sleep=clock.sleep
    )
    _assert_same(list(source), _frames(20))
    assert clock.sleeps_s == []
    assert source.meta() == {"k": 1}


def test_gzip_written_by_other_tools_is_read(tmp_path: Path) -> None:
    text = HEADER + "\n" + _frame_line(0.3) + "\n"
    (tmp_path / "ext.jsonl.gz").write_bytes(gzip.compress(text.encode()))
    (frame,) = read_recording(tmp_path / "ext.jsonl.gz")[1]
    assert frame.hands[0].handedness is Handedness.LEFT


def test_a_failed_write_leaves_the_previous_recording(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl.gz"
    write_recording(path, _frames(3), {"take": 1})
    bad = [*_frames(2), Frame(-1.0, ())]
    with pytest.raises(InputDataError, match="before"):
        write_recording(path, bad, {"take": 2})
    meta, frames = read_recording(path)
    assert meta == {"take": 1}
    assert len(frames) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.jsonl.gz"]
