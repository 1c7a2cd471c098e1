"""Snapshot encoding and action validation of the operator screen protocol."""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from swarmpaint.errors import InputDataError
from swarmpaint.ui.protocol import (
    ACTION_TYPES,
    decode_frame,
    encode_frame,
    encode_snapshot,
    jsonable,
    parse_action,
    read_message,
)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=5), elements=floats))
def test_arrays_encode_to_strict_json_with_nulls_for_non_finite(arr: np.ndarray) -> None:
    decoded = json.loads(encode_snapshot({"a": arr}), parse_constant=_no_constants)
    flat = np.asarray(decoded["a"], dtype=object).reshape(-1) if arr.size else np.array([])
    expected = arr.reshape(-1)
    assert len(flat) == expected.size
    for got, want in zip(flat, expected, strict=True):
        if math.isfinite(want):
            assert got == want
        else:
            assert got is None


def _containers(children: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return st.lists(children, max_size=4) | st.dictionaries(
        st.text(max_size=4), children, max_size=4
    )


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _no_constants(name: str) -> None:
    raise AssertionError(f"non-strict JSON constant {name} in the encoded snapshot")


@given(st.recursive(st.none() | st.booleans() | floats | st.text(max_size=5), _containers))
def test_nested_values_encode_to_strict_json(value: Any) -> None:
    decoded = json.loads(encode_snapshot({"v": value}), parse_constant=_no_constants)
    assert decoded == {"v": _finite_or_none(value)}


finite32 = st.floats(-1e4, 1e4, width=32)


@given(
    hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.just(3)), elements=finite32),
    st.integers(0, 40),
    st.text(max_size=20),
)
def test_a_snapshot_frame_carries_the_drone_arrays_as_float32_and_the_rest_as_json(
    positions: np.ndarray, n_targets: int, mode: str
) -> None:
    airborne = np.arange(len(positions)) % 2 == 0
    targets = positions[:n_targets] + 1.0 if n_targets <= len(positions) else None
    snapshot = {
        "mode": mode,
        "drones": {"positions_m": positions, "airborne": airborne, "ids": [1, 2]},
        "targets_m": targets,
        "status": {"min_separation_m": float("inf")},
    }
    frame = encode_frame(snapshot)
    got = read_message(frame)
    assert got["mode"] == mode
    assert got["drones"]["ids"] == [1, 2]
    assert got["status"] == {"min_separation_m": None}
    np.testing.assert_array_equal(np.reshape(got["drones"]["positions_m"], (-1, 3)), positions)
    assert got["drones"]["airborne"] == airborne.tolist()
    if targets is None:
        assert got["targets_m"] is None
    else:
        np.testing.assert_allclose(np.reshape(got["targets_m"], (-1, 3)), targets, rtol=1e-6)
    # Binary, not digits: 12 bytes a position and a target, 1 a flag, beside a short header.
    assert len(frame) <= 400 + len(mode.encode()) * 6 + 25 * len(positions)
    assert "positions_m" in snapshot["drones"]  # the caller's snapshot is left as it was


def test_a_frame_places_each_array_at_a_multiple_of_four_bytes() -> None:
    frame = encode_frame({"drones": {"positions_m": np.ones((3, 3)), "airborne": [True] * 3}})
    length = int.from_bytes(frame[:4], "little")
    header = json.loads(frame[4 : 4 + length])
    start = (4 + length + 3) // 4 * 4
    for entry in header["binary"]:
        assert (start + entry["offset"]) % 4 == 0
    assert [e["key"] for e in header["binary"]] == ["drones.positions_m", "drones.airborne"]
    assert header["binary"][1]["offset"] == 36  # after 9 float32


@pytest.mark.parametrize(
    ("snapshot", "needle"),
    [
        ({"drones": {"positions_m": [[0.0, 1.0]]}}, "drones.positions_m"),
        ({"targets_m": [["a", 1, 2]]}, "targets_m"),
    ],
)
def test_drone_arrays_of_the_wrong_shape_name_what_was_wrong(
    snapshot: dict[str, Any], needle: str
) -> None:
    with pytest.raises(InputDataError, match=needle):
        encode_frame(snapshot)


@pytest.mark.parametrize("data", [b"", b"\x05\x00\x00\x00{}", b'\xff\xff\x00\x00{"binary": []}'])
def test_bytes_that_are_not_a_frame_are_refused_in_one_line(data: bytes) -> None:
    with pytest.raises(InputDataError, match="not a SwarmPaint snapshot frame"):
        decode_frame(data)


def test_numpy_scalars_and_tuples_become_plain_values() -> None:
    value = {"n": np.int64(3), "b": np.bool_(True), "t": (np.float32(0.5), 2), "s": "x"}
    assert jsonable(value) == {"n": 3, "b": True, "t": [0.5, 2], "s": "x"}
    assert isinstance(jsonable(np.int64(3)), int)


def test_unencodable_snapshot_names_the_problem() -> None:
    with pytest.raises(InputDataError, match="cannot be sent"):
        encode_snapshot({"x": object()})


@pytest.mark.parametrize("kind", [k for k in ACTION_TYPES if k not in ("mouse_path", "calibrate")])
def test_simple_actions_keep_only_their_type(kind: str) -> None:
    assert parse_action(json.dumps({"type": kind, "junk": [1, 2]})) == {"type": kind}


def test_mouse_path_is_normalized_to_float_triples() -> None:
    action = parse_action(json.dumps({"type": "mouse_path", "points_px": [[1, 2, 0], [3, 4, 0]]}))
    assert action == {"type": "mouse_path", "points_px": [[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]}


@pytest.mark.parametrize(
    ("message", "needle"),
    [
        ("[1, 2]", "unknown action"),
        ('{"type": "warp"}', "unknown action 'warp'"),
        ("{", "not valid JSON"),
        ('{"type": "mouse_path"}', "list of 2 to"),
        ('{"type": "mouse_path", "points_px": [[1, 2, 3]]}', "list of 2 to"),
        ('{"type": "mouse_path", "points_px": [[1, 2], [3, 4]]}', "shape (n, 3)"),
        ('{"type": "mouse_path", "points_px": [[1, "a", 0], [3, 4, 1]]}', "non-numeric"),
        ('{"type": "mouse_path", "points_px": [[1, NaN, 0], [3, 4, 1]]}', "NaN or infinite"),
        ('{"type": "mouse_path", "points_px": [[1, 2, 1], [3, 4, 0]]}', "must not decrease"),
    ],
)
def test_malformed_actions_are_rejected_with_a_reason(message: str, needle: str) -> None:
    with pytest.raises(InputDataError, match=re.escape(needle)):
        parse_action(message)
