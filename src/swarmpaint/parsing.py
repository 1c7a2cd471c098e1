"""Strict parsing of numbers and JSON from files, shared by every reader.

Python's ``float()`` is too lenient for data files: it accepts ``1_0`` (read as 10), ``nan``,
``inf`` and surrounding whitespace of any kind, and turns ``1e400`` into infinity. A data file
holds decimal numbers only, so :func:`parse_number` accepts exactly an optional sign, digits with
an optional decimal point and an optional exponent, and refuses values outside the float range.
:func:`loads_json` parses one JSON document with the same rules (no NaN or Infinity, no
integers longer than :data:`MAX_INT_DIGITS` digits, no nesting deeper than
:data:`MAX_JSON_DEPTH`), raising :class:`~swarmpaint.errors.InputDataError` for every problem.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from swarmpaint.errors import InputDataError

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
"""A decimal number in ASCII digits: ``\\d`` alone also matches the digits of other scripts."""
MAX_NUMBER_CHARS = 400
"""Longest number text accepted (a double has 17 significant digits; 400 leaves room for zeros)."""
MAX_INT_DIGITS = 30
"""Longest integer accepted in JSON (larger counts or sizes are never meaningful here)."""
MAX_JSON_DEPTH = 64
"""Deepest nesting of arrays and objects accepted in JSON."""


def parse_number(text: str) -> float:
    """The finite float written in ``text`` (spaces around it allowed); InputDataError if none.

    The message quotes the text and says why it is refused; callers add the file and line.
    """
    cell = text.strip(" \t")
    if len(cell) > MAX_NUMBER_CHARS:
        raise InputDataError(f"{cell[:20]!r}... ({len(cell)} characters) is too long for a number")
    if not _NUMBER.fullmatch(cell):
        raise InputDataError(f"{cell!r} is not a number")
    value = float(cell)
    if not math.isfinite(value):
        raise InputDataError(f"{cell!r} is out of the floating-point range")
    return value


def _json_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise InputDataError(f"an integer of {len(text)} digits is too large")
    return int(text)


def _json_constant(name: str) -> float:
    raise InputDataError(f"{name} is not allowed: numbers must be finite")


def loads_json(text: str | bytes) -> Any:
    """One JSON document, strictly (module docstring); InputDataError naming the problem."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputDataError(f"not UTF-8 text (byte {exc.start})") from None
    depth = _max_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InputDataError(f"JSON nested {depth} deep; at most {MAX_JSON_DEPTH} levels allowed")
    try:
        return json.loads(
            text, parse_int=_json_int, parse_float=parse_number, parse_constant=_json_constant
        )
    except json.JSONDecodeError as exc:
        raise InputDataError(f"not valid JSON ({exc.msg} at column {exc.colno})") from None
    except RecursionError:
        raise InputDataError(f"JSON nested too deeply; at most {MAX_JSON_DEPTH} levels") from None


_BRACKETS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _max_depth(text: str) -> int:
    """Deepest bracket nesting of ``text`` outside strings (an upper bound for invalid JSON)."""
    if text.count("[") + text.count("{") <= MAX_JSON_DEPTH:
        return 0
    depth = deepest = 0
    for match in _BRACKETS.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest
