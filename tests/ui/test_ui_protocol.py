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
from swarmpaint.ui.protocol import ACTION_TYPES, encode_snapshot, jsonable, parse_action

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
