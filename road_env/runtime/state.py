"""Validation of saved runtime states (format ``road-env-runtime-state``).

A state file is trusted no more than a gain file: :func:`load_state_file` reads it with the
JSON limits of :func:`road_env._fields.load_json` (size from the gain file's history
lengths, depth, duplicate keys), and :func:`validate_state` checks every field against
:data:`STATE_FIELDS` (one entry per field: its type, range and shape) and then the fields
against each other and the gain file. Any problem is a ValueError ``"<field>: <problem>"``.

Magnitudes: the observer's state, the filter history and the last road value must lie
within +-:data:`STATE_BOUND` (m, m/s: far beyond any road, there only so that no state file
can overflow the arithmetic), accelerations within the saved ``max_accel``, times within
+-``MAX_TIME``, the speed within ``0..MAX_SPEED``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from road_env import _fields
from road_env.runtime.recoverer import (
    BAD_SAMPLE_MODES,
    CLOCK_RUN,
    DEFAULT_MAX_ACCEL,
    DEFAULT_MAX_GAP_S,
    MAX_SPEED,
    MAX_TIME,
    REPAIR_KINDS,
    STATE_FORMAT,
    STATE_VERSIONS,
    StreamingRecoverer,
)

if TYPE_CHECKING:
    from road_env.gainfile import GainFile

__all__ = ["STATE_BOUND", "STATE_FIELDS", "load_state_file", "validate_state"]

#: Bound on the magnitude of the observer state, filter history and road value (m, m/s).
STATE_BOUND = 1e9
#: Largest sample count a state may hold (floats count samples exactly up to 2**53).
MAX_SAMPLES = 2**53
_SHA256 = re.compile(r"[0-9a-f]{64}")


class _Context:
    """What the field checkers need to know: the gain file's shapes and the options."""

    def __init__(self, gain_file: GainFile) -> None:
        template = StreamingRecoverer(gain_file)
        self.shapes = template.state_shapes()
        self.template = template
        self.max_accel = DEFAULT_MAX_ACCEL


Checker = Callable[[Any, str, _Context], Any]


def _integer(minimum: int = 0, maximum: int = MAX_SAMPLES) -> Checker:
    return lambda value, where, ctx: _fields.integer(value, where, minimum=minimum,
                                                     maximum=maximum)


def _number(**bounds: float) -> Checker:
    return lambda value, where, ctx: _fields.number(value, where, **bounds)


def _array(name: str, bound: Callable[[_Context], tuple[float, float]]) -> Checker:
    """A list (or list of rows) of the shape the gain file implies, entries in ``bound``."""

    def check(value: Any, where: str, ctx: _Context) -> np.ndarray:
        shape = ctx.shapes[name]
        low, high = bound(ctx)
        if len(shape) == 2:
            if shape[0] == 0:
                if value != []:
                    raise ValueError(f"{where}: must be [] (the gain file has no policy)")
                return np.zeros(shape)
            return _fields.matrix(value, where, shape, minimum=low, maximum=high)
        return _fields.vector(value, where, shape[0], minimum=low, maximum=high)

    return check


def _optional(checker: Checker) -> Checker:
    return lambda value, where, ctx: None if value is None else checker(value, where, ctx)


def _gains(value: Any, where: str, ctx: _Context) -> np.ndarray:
    gains = _fields.vector(value, where, ctx.shapes["gains"][0], minimum=-1e6, maximum=1e6)
    if not gains[0] > 0:  # G, the tyre-force ratio a, or the kalman corner
        raise ValueError(f"{where}[0]: G must be positive, got {gains[0]!r}")
    return gains


def _repairs(value: Any, where: str, ctx: _Context) -> dict[str, int]:
    _fields.mapping(value, where, REPAIR_KINDS)
    return {kind: _fields.integer(value[kind], f"{where}.{kind}", minimum=0,
                                  maximum=MAX_SAMPLES) for kind in REPAIR_KINDS}


def _sha256(value: Any, where: str, ctx: _Context) -> str:
    text = _fields.string(value, where)
    if not _SHA256.fullmatch(text):
        raise ValueError(f"{where}: must be 64 lowercase hexadecimal digits, got {text!r}")
    return text


def _state_bound(ctx: _Context) -> tuple[float, float]:
    return -STATE_BOUND, STATE_BOUND


_AIRBORNE_COUNTS = ("airborne_samples", "span_samples", "unbridged_samples", "spans")
_AIRBORNE_FIELDS = ("bridge", "column", "open_start", "last_air", "left", "spans_held",
                    *_AIRBORNE_COUNTS)
#: Most closed spans a state holds: those whose rows are not yet written, within the
#: latency; each is at least one sample long and one apart.
_MAX_SPANS_HELD = 1 << 20


def _airborne(value: Any, where: str, ctx: _Context) -> dict | None:
    """The lift-off bridge's state: null exactly when the gain file has no lift-off
    test; else each field typed and in range (the indices against ``n_samples`` in
    :func:`_check_consistency`)."""
    if ctx.template.detects_airborne != (value is not None):
        raise ValueError(f"{where}: must be " + ("an object (the gain file runs the lift-off "
                                                 "test)" if ctx.template.detects_airborne
                                                 else "null (no lift-off test: not both "
                                                 "accelerometers in the linear-phase mode)"))
    if value is None:
        return None
    _fields.mapping(value, where, _AIRBORNE_FIELDS)
    clean: dict[str, Any] = {name: _fields.boolean(value[name], f"{where}.{name}")
                             for name in ("bridge", "column")}
    clean["open_start"] = (None if value["open_start"] is None else
                           _fields.integer(value["open_start"], f"{where}.open_start",
                                           minimum=0, maximum=MAX_SAMPLES))
    clean["last_air"] = _fields.integer(value["last_air"], f"{where}.last_air", minimum=-1,
                                        maximum=MAX_SAMPLES)
    clean["left"] = (None if value["left"] is None else
                     _fields.number(value["left"], f"{where}.left", minimum=-STATE_BOUND,
                                    maximum=STATE_BOUND))
    for name in _AIRBORNE_COUNTS:
        clean[name] = _fields.integer(value[name], f"{where}.{name}", minimum=0,
                                      maximum=MAX_SAMPLES)
    spans = value["spans_held"]
    if not isinstance(spans, list) or len(spans) > _MAX_SPANS_HELD:
        raise ValueError(f"{where}.spans_held: must be a list of at most "
                         f"{_MAX_SPANS_HELD} [start, end] pairs")
    clean["spans_held"] = []
    previous = -1
    for k, span in enumerate(spans):
        at = f"{where}.spans_held[{k}]"
        if not isinstance(span, list) or len(span) != 2:
            raise ValueError(f"{at}: must be a [start, end] pair, got {span!r}")
        start = _fields.integer(span[0], f"{at}[0]", minimum=0, maximum=MAX_SAMPLES)
        end = _fields.integer(span[1], f"{at}[1]", minimum=0, maximum=MAX_SAMPLES)
        if not previous < start <= end:
            raise ValueError(f"{at}: spans must be in order and not overlap "
                             f"(start {start}, end {end}, after {previous})")
        previous = end
        clean["spans_held"].append([start, end])
    return clean


#: One entry per field: its checker, and its value in version-1 files that lack it.
STATE_FIELDS: dict[str, tuple[Checker, Any]] = {
    "format": (lambda v, w, c: _fields.string(v, w, (STATE_FORMAT,)), None),
    "version": (lambda v, w, c: _version(v, w), None),
    "gain_file_sha256": (_sha256, None),
    "on_bad": (lambda v, w, c: _fields.string(v, w, BAD_SAMPLE_MODES), None),
    "rate_tolerance": (_number(minimum=1e-12, maximum=0.49), None),
    "max_accel": (_number(minimum=1e-12, maximum=1e9), DEFAULT_MAX_ACCEL),
    "max_gap_s": (_number(minimum=0.0, maximum=3600.0), DEFAULT_MAX_GAP_S),
    "n_samples": (_integer(), None),
    "n_rows": (_integer(), None),
    "repaired": (_integer(), None),
    "repairs": (_repairs, "from repaired"),
    "clock_run": (_integer(0, CLOCK_RUN - 1), 0),
    "switches": (_integer(), None),
    "rejected_switches": (_integer(), None),
    "closed": (lambda v, w, c: _fields.boolean(v, w), None),
    "t_last": (_optional(_number(minimum=-MAX_TIME, maximum=MAX_TIME)), None),
    "last_good": (_array("last_good", lambda c: (-c.max_accel, c.max_accel)), None),
    "last_speed": (_number(minimum=0.0, maximum=MAX_SPEED), None),
    "road_last": (_number(minimum=-STATE_BOUND, maximum=STATE_BOUND), None),
    "gains": (_gains, None),
    "pending_gains": (_optional(_gains), None),
    "observer_state": (_array("observer_state", _state_bound), None),
    "filter_history": (_array("filter_history", _state_bound), None),
    "times": (_array("times", lambda c: (-MAX_TIME, MAX_TIME)), None),
    "window_fill": (_integer(), None),
    "window_accel": (_array("window_accel", lambda c: (-c.max_accel, c.max_accel)), None),
    "window_speed": (_array("window_speed", lambda c: (0.0, MAX_SPEED)), None),
    "airborne": (_airborne, "fresh"),
}
#: The version each field first appeared in (1 where not listed).
_SINCE = {"max_accel": 2, "max_gap_s": 2, "repairs": 2, "clock_run": 2, "airborne": 3}


def _version(value: Any, where: str) -> int:
    if isinstance(value, bool) or value not in STATE_VERSIONS:
        raise ValueError(f"{where}: not a {STATE_FORMAT} version this road-env reads "
                         f"({list(STATE_VERSIONS)}), got {value!r}")
    return value


def validate_state(state: Any, gain_file: GainFile) -> dict:
    """Every field of a state checked, then their consistency; the clean values.

    Raises
    ------
    ValueError
        ``"<field>: <problem>"``.
    """
    if not isinstance(state, dict):
        raise ValueError(f"must be an object, got {type(state).__name__}")
    if state.get("format") != STATE_FORMAT or state.get("version") not in STATE_VERSIONS:
        raise ValueError(f"not a {STATE_FORMAT} file of version "
                         f"{' or '.join(map(str, STATE_VERSIONS))} (format "
                         f"{state.get('format')!r}, version {state.get('version')!r})")
    version = _version(state["version"], "version")
    required = [name for name in STATE_FIELDS if _SINCE.get(name, 1) <= version]
    _fields.mapping(state, "state", required,
                    optional=[name for name in STATE_FIELDS if name not in required])
    if _sha256(state["gain_file_sha256"], "gain_file_sha256", None) != gain_file.fingerprint():
        raise ValueError("gain_file_sha256: the state was saved with another gain file")
    ctx = _Context(gain_file)
    clean: dict[str, Any] = {}
    for name, (checker, default) in STATE_FIELDS.items():
        if name not in state:
            clean[name] = default
            continue
        if name in ("last_good", "window_accel"):
            ctx.max_accel = clean["max_accel"]
        clean[name] = checker(state[name], name, ctx)
    if clean["repairs"] == "from repaired":  # version 1: the total only
        clean["repairs"] = dict.fromkeys(REPAIR_KINDS, 0) | {"held_values": clean["repaired"]}
    if clean["airborne"] == "fresh":  # versions 1 and 2: no span was being tracked
        fresh = ctx.template.state_dict()["airborne"]
        clean["airborne"] = None if fresh is None else {**fresh, "column": False}
    _check_consistency(clean, ctx)
    return clean


def _check_consistency(state: dict, ctx: _Context) -> None:
    template = ctx.template
    n, latency = state["n_samples"], template.latency_samples
    if state["closed"]:
        raise ValueError("closed: the stream was finished (its last rows were written): "
                         "nothing to resume")
    expected_rows = max(0, n - latency)
    if state["n_rows"] != expected_rows:
        raise ValueError(f"n_rows: {state['n_rows']} rows out for {n} samples in; a stream "
                         f"with a latency of {latency} samples has written {expected_rows}")
    if (state["t_last"] is None) != (n == 0):
        raise ValueError(f"t_last: must be null exactly when n_samples is 0 (n_samples {n}, "
                         f"t_last {state['t_last']!r})")
    if latency and n:
        recent = state["times"][latency - min(n, latency):]
        if recent[-1] != state["t_last"]:
            raise ValueError(f"times: the last entry {float(recent[-1])!r} must be t_last "
                             f"{state['t_last']!r}")
        steps = np.diff(recent)
        if steps.size and not (np.all(steps >= template._dt_low)
                               and np.all(steps <= template._dt_high)):
            raise ValueError(f"times: must advance by one sample interval ({template.dt:g} s) "
                             f"from one entry to the next")
    _check_airborne(state["airborne"], n, template)
    window = template.window_samples
    if template.policy is None:
        if state["window_fill"] != 0 or state["switches"] or state["rejected_switches"]:
            raise ValueError("window_fill, switches, rejected_switches: must be 0 without a "
                             "policy")
        if state["pending_gains"] is not None:
            raise ValueError("pending_gains: must be null without a policy")
        if not np.array_equal(state["gains"], template.gain_file.parameters):
            names = {"tyre-force": "a, b and leak",
                     "kalman": "corner_hz, level, noise_std and lag_s"}.get(
                         template.gain_file.method, "G and H")
            raise ValueError(f"gains: must be the gain file's {names} (it has no policy)")
    else:
        if state["window_fill"] != n % window:
            raise ValueError(f"window_fill: must be n_samples mod {window} (window of "
                             f"{window} samples), got {state['window_fill']}")
        if state["switches"] + state["rejected_switches"] > n // window:
            raise ValueError(f"switches, rejected_switches: more than the {n // window} "
                             f"windows of {n} samples")


def _check_airborne(airborne: dict | None, n: int, template: StreamingRecoverer) -> None:
    """The bridge's indices against the stream's ``n`` samples."""
    if airborne is None:
        return
    where = "airborne"
    if airborne["column"] and not template.detects_airborne:  # pragma: no cover - by _airborne
        raise ValueError(f"{where}.column: no lift-off test")
    open_start, last_air = airborne["open_start"], airborne["last_air"]
    if last_air >= n:
        raise ValueError(f"{where}.last_air: {last_air} is not a sample of the {n} seen")
    if open_start is not None:
        gap = 2 * template._bridge.margin + 2
        if not (open_start <= last_air and n <= last_air + gap):
            raise ValueError(f"{where}.open_start: an open span must start at or before its "
                             f"last airborne sample ({open_start} > {last_air}) and end within "
                             f"{gap} samples of the stream's {n} (else it has closed)")
    elif airborne["left"] is not None:
        raise ValueError(f"{where}.left: must be null without an open span")
    spans = airborne["spans_held"]
    if spans and spans[-1][1] >= n:
        raise ValueError(f"{where}.spans_held: the last span ends at {spans[-1][1]}, beyond "
                         f"the {n} samples seen")
    if spans and open_start is not None and spans[-1][1] >= open_start:
        raise ValueError(f"{where}.spans_held: overlaps the open span at {open_start}")
    if airborne["airborne_samples"] > n or airborne["span_samples"] > n:
        raise ValueError(f"{where}: more airborne samples than the {n} seen")


def load_state_file(path: str | os.PathLike, gain_file: GainFile) -> Any:
    """The JSON of a state file, read with size and depth limits (ValueError naming it).

    The size limit follows from the gain file: about 32 bytes per number a state of it
    holds, plus 1 MB.
    """
    template = StreamingRecoverer(gain_file)
    numbers = sum(int(np.prod(shape)) for shape in template.state_shapes().values())
    return _fields.load_json(path, max_bytes=1_000_000 + 32 * numbers, max_depth=8)
