"""Validation of plain JSON data, with messages that name the field (private helpers).

Every checker takes ``where``, the dotted path of the value (``"policy.layers[0].bias"``),
and raises :class:`ValueError` starting with it. :func:`load_json` reads a JSON file with
limits on size and nesting, refusing duplicate keys, NaN/Infinity and integers of absurd
length (they reach the field checkers as :class:`HugeInteger`, so that the message names
the field).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

#: Integers with more digits than this are not read as numbers (10**18 is plenty).
MAX_INTEGER_DIGITS = 18
#: Default deepest nesting of objects and lists in the JSON files road-env reads.
MAX_JSON_DEPTH = 16


class HugeInteger(str):
    """An integer literal too long to be a sensible number (kept as its text)."""

    def __repr__(self) -> str:
        return f"an integer of {len(self.lstrip('-'))} digits"


def _parse_int(text: str) -> int | HugeInteger:
    return HugeInteger(text) if len(text.lstrip("-")) > MAX_INTEGER_DIGITS else int(text)


def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} (JSON has no NaN or Infinity)")


def _refuse_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    data = dict(pairs)
    if len(data) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise ValueError(f"duplicate key {key!r} (which one is meant?)")
            seen.add(key)
    return data


_BRACKETS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _depth(text: str) -> int:
    """Deepest nesting of objects and lists (brackets inside strings do not count)."""
    depth = deepest = 0
    for match in _BRACKETS.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest


def load_json(path: str | os.PathLike, *, max_bytes: int, max_depth: int = MAX_JSON_DEPTH
              ) -> Any:
    """Parse the JSON file ``path`` safely; any problem is a ValueError naming it.

    Limits: at most ``max_bytes`` bytes and ``max_depth`` levels of nesting (checked
    before parsing, so no recursion limit is ever reached); UTF-8 (a byte-order mark is
    allowed); duplicate keys, NaN and Infinity refused. ``OSError`` (missing file) is
    left to the caller.
    """
    path = Path(path)
    with open(path, "rb") as stream:
        raw = stream.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise ValueError(f"{path}: larger than the limit of {max_bytes:,} bytes")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not UTF-8 text ({error})") from None
    depth = _depth(text)
    if depth > max_depth:
        raise ValueError(f"{path}: nested {depth} levels deep, more than the limit of "
                         f"{max_depth}")
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_int=_parse_int,
                          object_pairs_hook=_refuse_duplicates)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    except (ValueError, RecursionError) as error:
        raise ValueError(f"{path}: {error}") from None


def mapping(value: Any, where: str, required: Collection[str],
            optional: Collection[str] = ()) -> dict:
    """A JSON object with exactly the ``required`` keys plus any of ``optional``."""
    if not isinstance(value, dict):
        raise ValueError(f"{where}: must be an object, got {type(value).__name__}")
    missing = [key for key in required if key not in value]
    if missing:
        raise ValueError(f"{where}: missing field(s) {', '.join(map(repr, missing))}")
    extra = [key for key in value if key not in required and key not in optional]
    if extra:
        raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, extra))}")
    return value


def number(value: Any, where: str, *, positive: bool = False, minimum: float | None = None,
           maximum: float | None = None) -> float:
    """A finite JSON number (not a boolean), optionally within ``[minimum, maximum]``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where}: must be finite, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{where}: must be positive, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{where}: must be at least {minimum:g}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{where}: must be at most {maximum:g}, got {value!r}")
    return float(value)


def optional_number(value: Any, where: str, **kwargs: Any) -> float | None:
    return None if value is None else number(value, where, **kwargs)


def integer(value: Any, where: str, *, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """A JSON integer (not a boolean, not ``1.0``), optionally within the bounds."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where}: must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{where}: must be at least {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{where}: must be at most {maximum}, got {value!r}")
    return value


def boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{where}: must be true or false, got {value!r}")
    return value


def string(value: Any, where: str, choices: Collection[str] | None = None) -> str:
    if not isinstance(value, str) or isinstance(value, HugeInteger):
        raise ValueError(f"{where}: must be a string, got {value!r}")
    if choices is not None and value not in choices:
        raise ValueError(f"{where}: must be one of {sorted(choices)}, got {value!r}")
    return value


def vector(value: Any, where: str, length: int | None = None, *,
           minimum: float | None = None, maximum: float | None = None) -> np.ndarray:
    """A list of finite numbers, optionally each within ``[minimum, maximum]``.

    Long lists of plain numbers are checked in one numpy pass; anything else (booleans,
    strings, nested lists) falls back to the per-entry check that names the entry.
    """
    if not isinstance(value, list):
        raise ValueError(f"{where}: must be a list of numbers, got {type(value).__name__}")
    if length is not None and len(value) != length:
        raise ValueError(f"{where}: must have {length} entries, got {len(value)}")
    try:
        array = np.array(value)
    except (ValueError, OverflowError):
        array = None
    if (array is not None and array.dtype.kind in "if" and array.shape == (len(value),)
            and not any(v is True or v is False for v in value)):  # numpy reads bools as 1, 0
        array = array.astype(float)
        low = -np.inf if minimum is None else minimum
        high = np.inf if maximum is None else maximum
        good = np.isfinite(array) & (array >= low) & (array <= high)
        if good.all():
            return array
        first = int(np.argmin(good))
        number(value[first], f"{where}[{first}]", minimum=minimum, maximum=maximum)
    return np.array([number(v, f"{where}[{i}]", minimum=minimum, maximum=maximum)
                     for i, v in enumerate(value)], dtype=float)


def matrix(value: Any, where: str, shape: tuple[int | None, int | None],
           **bounds: float | None) -> np.ndarray:
    """A list of rows, each a list of finite numbers; ``None`` in ``shape`` is free."""
    if not isinstance(value, list) or not value:
        raise ValueError(f"{where}: must be a non-empty list of rows")
    rows, columns = shape
    if rows is not None and len(value) != rows:
        raise ValueError(f"{where}: must have {rows} rows, got {len(value)}")
    width = columns if columns is not None else (
        len(value[0]) if isinstance(value[0], list) else None)
    out = [vector(row, f"{where}[{i}]", width, **bounds) for i, row in enumerate(value)]
    return np.stack(out)
