"""Fuzzing every file parser: random bytes and random structured text raise only domain errors.

Each parser gets arbitrary bytes and text shaped like its format (plausible headers and rows
with hostile cells: huge and odd numbers, NaN, underscores, deep nesting, byte-order marks), and
must either succeed or raise a :class:`~swarmpaint.errors.SwarmPaintError`: never a traceback.
"""

from __future__ import annotations

import contextlib
import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmpaint import config
from swarmpaint.config import ScreenConfig
from swarmpaint.errors import SwarmPaintError
from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.csvio import header, read_csv
from swarmpaint.perception.recording import read_recording
from swarmpaint.trajectory.csvio import read_drawn_csv

FUZZ = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers().map(str),
    st.sampled_from(
        [
            *["1_0", "1e400", "-1e400", "nan", "inf", "0x10", " 1 ", "1e", ".", "", "+"],
            *["1" * 5000, "٣", "1,5", "True", "null", "[]", "{}", '"1"', "\x00", "\ufeff1"],
        ]
    ),
)
"""Cells that look like numbers, or almost."""


def _parses_or_domain_error(parse: Callable[[Path], Any], path: Path, data: bytes) -> None:
    path.write_bytes(data)
    with contextlib.suppress(SwarmPaintError):
        parse(path)


def _maybe_bom(draw: st.DrawFn, text: str) -> bytes:
    prefix = draw(st.sampled_from([b"", b"\xef\xbb\xbf", b"\xff\xfe"]))
    return prefix + text.encode("utf-8", "surrogatepass")


PARSERS: dict[str, Callable[[Path], Any]] = {
    "config": config.load,
    "drawn_csv": lambda p: read_drawn_csv(p, ScreenConfig()),
    "gesture_csv": read_csv,
    "recording": read_recording,
    "model": GestureClassifier.load,
}


@FUZZ
@given(name=st.sampled_from(sorted(PARSERS)), data=st.binary(max_size=2000))
def test_random_bytes(tmp_path: Path, name: str, data: bytes) -> None:
    _parses_or_domain_error(PARSERS[name], tmp_path / "fuzz.bin", data)


SECTION_FIELDS = {name: list(values) for name, values in config.to_dict(config.Config()).items()}
"""Every section of the configuration with its field names."""


@st.composite
def toml_text(draw: st.DrawFn) -> bytes:
    lines = []
    for _ in range(draw(st.integers(0, 4))):
        section = draw(st.sampled_from([*SECTION_FIELDS, "warp"]))
        lines.append(f"[{section}]")
        names = SECTION_FIELDS.get(section, ["x"])
        for _ in range(draw(st.integers(0, 4))):
            key = draw(st.sampled_from([*names, "x"]))
            value = draw(
                st.one_of(
                    NUMBER_TEXT,
                    st.sampled_from(['"0.0.0.0"', "true", "[1, 2]", "{a = 1}", '"päss"']),
                    st.integers(1, 3000).map(lambda n: "[" * n + "]" * n),
                    st.text(max_size=20).map(json.dumps),
                )
            )
            lines.append(f"{key} = {value}")
    return _maybe_bom(draw, "\n".join(lines) + "\n")


@FUZZ
@given(data=toml_text())
def test_structured_config_files(tmp_path: Path, data: bytes) -> None:
    _parses_or_domain_error(config.load, tmp_path / "fuzz.toml", data)


@st.composite
def drawn_csv_text(draw: st.DrawFn) -> bytes:
    columns = draw(
        st.lists(st.sampled_from(["t_s", "x_px", "y_px", "palm_px", "note", ""]), max_size=5)
    )
    if draw(st.booleans()):
        columns = ["t_s", "x_px", "y_px", *columns]
    rows = [",".join(columns)]
    for _ in range(draw(st.integers(0, 8))):
        width = draw(st.integers(0, len(columns) + 1))
        rows.append(",".join(draw(NUMBER_TEXT) for _ in range(width)))
    return _maybe_bom(draw, draw(st.sampled_from(["\n", "\r\n", "\r"])).join(rows))


@FUZZ
@given(data=drawn_csv_text())
def test_structured_drawn_paths(tmp_path: Path, data: bytes) -> None:
    _parses_or_domain_error(lambda p: read_drawn_csv(p, ScreenConfig()), tmp_path / "f.csv", data)


@st.composite
def gesture_csv_text(draw: st.DrawFn) -> bytes:
    rows = [",".join(header(draw(st.booleans())))]
    for _ in range(draw(st.integers(0, 4))):
        label = draw(st.sampled_from(["one", "FIVE", "none", "wave", "", "thumbs_up"]))
        cells = [draw(NUMBER_TEXT) for _ in range(draw(st.sampled_from([41, 42, 62, 63, 64])))]
        rows.append(",".join([label, *cells]))
    return _maybe_bom(draw, "\n".join(rows) + "\n")


@FUZZ
@given(data=gesture_csv_text())
def test_structured_gesture_csvs(tmp_path: Path, data: bytes) -> None:
    _parses_or_domain_error(read_csv, tmp_path / "hands.csv", data)


JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner),
    max_leaves=30,
)


@st.composite
def frame_line(draw: st.DrawFn) -> str:
    hand: dict[str, Any] = {
        "handedness": draw(st.sampled_from(["left", "right", "middle", 1, None])),
        "score": draw(st.one_of(st.floats(), st.text(max_size=3), st.none())),
        "width_px": draw(st.one_of(st.integers(), st.floats(), st.just("640"))),
        "height_px": draw(st.integers(-10, 10**12)),
        "landmarks": draw(
            st.one_of(
                st.lists(
                    st.lists(st.floats(-2, 2), min_size=3, max_size=3), min_size=21, max_size=21
                ),
                JSON,
            )
        ),
        "world_m": draw(st.one_of(st.none(), JSON)),
    }
    frame = {"t_s": draw(st.one_of(st.floats(-1e12, 1e12), JSON)), "hands": [hand]}
    if draw(st.booleans()):
        frame = draw(JSON)
    text = json.dumps(frame)
    raw = draw(
        st.sampled_from(
            [
                *[text, text[: len(text) // 2], text.replace("0.", "1e400", 1)],
                *["[" * 3000 + "]" * 3000, text.replace("1", "1" * 5000, 1)],
                text.replace("0.5", "NaN", 1),
            ]
        )
    )
    return raw


@st.composite
def recording_text(draw: st.DrawFn) -> bytes:
    header_line = json.dumps(
        {"format": "swarmpaint-landmarks", "version": draw(st.sampled_from([1, 2])), "meta": {}}
    )
    if draw(st.booleans()):
        header_line = json.dumps(draw(JSON))
    lines = [header_line, *draw(st.lists(frame_line(), max_size=4))]
    return _maybe_bom(draw, "\n".join(lines) + "\n")


@FUZZ
@given(data=recording_text(), gzipped=st.booleans())
def test_structured_recordings(tmp_path: Path, data: bytes, gzipped: bool) -> None:
    if gzipped:
        import gzip

        data = gzip.compress(data)[: len(data) + 20]
    _parses_or_domain_error(read_recording, tmp_path / "rec.jsonl", data)


@st.composite
def model_file(draw: st.DrawFn) -> bytes:
    meta: Any = {
        "format": draw(st.sampled_from(["swarmpaint-gesture-mlp", "other"])),
        "format_version": draw(st.sampled_from([1, 2, 3, "2"])),
        "feature_version": draw(st.integers(0, 5)),
        "classes": draw(st.one_of(st.just(["one", "two"]), JSON)),
        "n_layers": draw(st.one_of(st.integers(-1, 9), st.lists(st.integers(0, 3)), JSON)),
        "min_confidence": draw(st.one_of(st.floats(), st.text(max_size=3))),
    }
    if draw(st.booleans()):
        meta = draw(JSON)
    arrays: dict[str, Any] = {
        "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
    }
    for key in draw(st.lists(st.sampled_from(["k0_mean", "k0_scale", "k0_w0", "k0_b0", "x"]))):
        shape = tuple(draw(st.lists(st.integers(0, 4), max_size=3)))
        dtype = draw(st.sampled_from([np.float64, np.float16, np.int32, np.uint8]))
        arrays[key] = np.zeros(shape, dtype=dtype)
    out = io.BytesIO()
    np.savez(out, **arrays)
    data = out.getvalue()
    cut = draw(st.sampled_from([None, len(data) // 2, len(data) - 10]))
    if cut is not None:
        data = data[:cut]
    if draw(st.booleans()):
        broken = io.BytesIO()
        with zipfile.ZipFile(broken, "w") as zf:
            zf.writestr("meta.npy", draw(st.binary(max_size=200)))
        data = broken.getvalue()
    return data


@FUZZ
@given(data=model_file())
def test_structured_model_files(tmp_path: Path, data: bytes) -> None:
    _parses_or_domain_error(GestureClassifier.load, tmp_path / "model.npz", data)
