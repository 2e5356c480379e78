"""Gain files: tuned observer gains as one versioned, validated JSON document.

Optimisers write them, the streaming runtime (:mod:`road_env.runtime`) reads them. Format
``"road-env-gains"``, version 1 (all numbers in SI units)::

    {
      "format": "road-env-gains",
      "version": 1,
      "car": {"ms": 500.0, "mu": 50.0, "ks": 18000.0, "cs": 1500.0, "kt": 150000.0},
      "sensors": "both",                   # "sprung" | "unsprung" | "both"
      "G": 1.0,                            # 1/s, > 0
      "H": [3.0, 30.0],                    # one per accelerometer, sensor order
      "sample_rate_hz": 500.0,             # the rate it was made for (at_rate: others)
      "highpass": {"cutoff_hz": 0.5, "order": 4},
      "filter": {"mode": "linear-phase",   # or "causal"
                 "latency_samples": 2838}, # 0 for "causal"
      "provenance": {
        "optimiser": "cma",                # free text
        "heldout_penalty": 0.012,          # number or null
        "heldout_relative_rms": 0.11,      # number or null
        "heldout_roads": 16,               # integer or null
        "seed": 0,                         # integer or null
        "package_version": "0.1.0",
        "created_utc": "2026-12-12T13:50:38Z",
        "notes": ""
      },
      "policy": null                       # or an adaptive policy (road_env.policy)
    }

``"method"`` names the recovery structure: ``"observer"`` (the thesis observer, the
layout above; a file without the field is an observer file, as every file of earlier
road-env versions, and observer files are still written without it, so their text and
fingerprint are unchanged) or ``"tyre-force"`` (:mod:`road_env.tyre_force`), whose file has no
``G``, ``H`` or ``policy`` but the structure's parameters::

      "method": "tyre-force",
      "sensors": "both",                   # the only set it works with
      "tyre_force": {"a": 0.00333,         # ms / kt, s^2
                     "b": 0.000333,        # mu / kt, s^2
                     "leak": 0.01},        # 1/s, > 0: the double integration's leak

The runtime uses ``a`` and ``b`` as they are; ``car`` records the car they describe
(nominal or calibrated), which need not reproduce them exactly.

``"method": "kalman"`` is the fixed-lag Kalman smoother (:mod:`road_env.fixed_lag`), any
sensor set, no ``G``, ``H`` or ``policy``; ``car`` is its model::

      "method": "kalman",
      "kalman": {"corner_hz": 3.0,         # Hz, > 0: the road state's shaping corner
                 "level": 0.0007,          # m^2/s, > 0: its white-noise intensity
                 "noise_std": 0.037,       # m/s^2, > 0: accelerometer noise per sample
                 "lag_s": 2.0,             # s, >= 0: round(lag_s * sample_rate_hz) samples
                 "rebound_compression": 3.0},  # optional (absent: 1, the linear smoother)

``kalman.rebound_compression`` (0.05 to 20) is the damper's rebound/compression ratio, the
mean of the two rates being ``car.cs``: the smoother's predictor switches between the two
damper regimes (:mod:`road_env.switched`). It is written only when it is not 1, so a linear
kalman file's text is unchanged.

For a kalman file ``filter.latency_samples`` is the whole output latency, the lag
included: the linear-phase high-pass uses the taps of ``latency_samples - lag`` (at least
1), so the lag overlaps its wait; in ``"causal"`` mode the latency is the lag.

``filter.mode``: ``"linear-phase"`` applies the zero-phase Butterworth's central
``2 * latency_samples + 1`` taps (:mod:`road_env.linear_phase`): output lags input by
``latency_samples``, shape not distorted; ``"causal"`` runs the Butterworth once, forward,
with no latency (and its phase shift). With a ``policy`` (:class:`road_env.MLPPolicy`
data), the runtime re-chooses the gains every ``policy.window_s`` seconds; ``G`` and ``H``
are the gains it starts with.

Writing is atomic (temporary file in the same directory, fsync, :func:`os.replace`); a new
file gets the mode ``open()`` would give it (``0o666`` less the umask), a replaced one keeps
its mode. Reading parses JSON only (nothing in the file is executed), at most
:data:`MAX_GAIN_FILE_BYTES` bytes nested at most 16 deep, refusing duplicate keys, NaN,
Infinity and integers of more than 18 digits, and validates everything: unknown format or
version, missing or extra fields, wrong types, non-finite numbers, numbers outside the
ranges of :data:`RANGES` (sample rate 1 Hz to 1 MHz, cutoff from ``1e-5`` of the sample
rate to below Nyquist, ...), a sensor set that does not match ``H`` (or the policy), and an
observer that is unstable (continuous poles, and the exact discrete poles at the file's
sample rate). Every failure is a :class:`ValueError` naming the file and the field.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import stat
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from road_env import _fields
from road_env.filters import HighPass
from road_env.fixed_lag import PARAMETER_NAMES as _KALMAN_FIELDS
from road_env.fixed_lag import FixedLagSmoother
from road_env.linear_phase import MAX_LATENCY_SAMPLES, default_latency
from road_env.lti import foh_discretise
from road_env.observer import RecoveryObserver
from road_env.policy import MLPPolicy, SchedulePolicy, policy_from_dict
from road_env.statespace import SENSOR_SETS, quarter_car_model, sensor_names
from road_env.tyre_force import DEFAULT_LEAK, TyreForceRecovery
from road_env.vehicle import QuarterCar

__all__ = [
    "FILTER_MODES",
    "GAIN_FILE_FORMAT",
    "GAIN_FILE_VERSION",
    "MAX_GAIN_FILE_BYTES",
    "METHODS",
    "RANGES",
    "FilterSettings",
    "GainFile",
    "Provenance",
    "atomic_write_text",
    "read_gain_file",
    "write_gain_file",
]

GAIN_FILE_FORMAT = "road-env-gains"
GAIN_FILE_VERSION = 1
FILTER_MODES = ("linear-phase", "causal")
#: Recovery structures a gain file can hold; a file without ``method`` is an observer file.
METHODS = ("observer", "tyre-force", "kalman")
_CAR_FIELDS = ("ms", "mu", "ks", "cs", "kt")
_COMMON_FIELDS = ("format", "version", "car", "sensors", "sample_rate_hz", "highpass",
                  "filter", "provenance")
_TOP_FIELDS = {"observer": (*_COMMON_FIELDS, "G", "H", "policy"),
               "tyre-force": (*_COMMON_FIELDS, "method", "tyre_force"),
               "kalman": (*_COMMON_FIELDS, "method", "kalman")}
_TYRE_FORCE_FIELDS = ("a", "b", "leak")
_PROVENANCE_FIELDS = ("optimiser", "heldout_penalty", "heldout_relative_rms", "heldout_roads",
                      "seed", "package_version", "created_utc", "notes")
#: Largest gain file read (bytes): room for policies of hundreds of thousands of weights.
MAX_GAIN_FILE_BYTES = 16_000_000
#: Longest policy window (samples): the runtime holds one window in memory.
MAX_WINDOW_SAMPLES = 1 << 22
#: Ranges (inclusive, SI units) of the gain file's numbers, one entry per field; far wider
#: than any real car or tuning, narrow enough that nothing downstream overflows.
RANGES: dict[str, tuple[float, float]] = {
    "car.ms": (1e-3, 1e6),            # kg
    "car.mu": (1e-3, 1e6),            # kg
    "car.ks": (1e-3, 1e10),           # N/m
    "car.cs": (1e-3, 1e9),            # N s/m
    "car.kt": (1e-3, 1e10),           # N/m
    "G": (1e-9, 1e6),                 # 1/s
    "H": (-1e6, 1e6),                 # per accelerometer
    "sample_rate_hz": (1.0, 1e6),     # Hz
    "highpass.cutoff_hz": (1e-5, 0.5),  # as a fraction of sample_rate_hz, below Nyquist
    "highpass.order": (1, 12),
    "tyre_force.a": (1e-9, 10.0),     # ms / kt, s^2 (the thesis car 3.3e-3)
    "tyre_force.b": (1e-9, 10.0),     # mu / kt, s^2 (the thesis car 3.3e-4)
    "tyre_force.leak": (1e-9, 1e3),   # 1/s, > 0: a stream needs a leaky integrator
    "kalman.corner_hz": (1e-6, 1e5),  # Hz
    "kalman.level": (1e-15, 1e6),     # m^2/s
    "kalman.noise_std": (1e-9, 1e4),  # m/s^2
    "kalman.lag_s": (0.0, 3600.0),    # s (and within the latency, in samples)
    "kalman.rebound_compression": (0.05, 20.0),  # damper rebound / compression rate
}


def _utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _package_version() -> str:
    from road_env import __version__
    return __version__


@dataclass(frozen=True)
class Provenance:
    """Where the gains came from.

    Parameters
    ----------
    optimiser : str
        Which optimiser (and settings, in free text) produced them.
    heldout_penalty, heldout_relative_rms : float or None
        Penalty and relative RMS error reached on held-out roads.
    heldout_roads : int or None
        How many held-out roads.
    seed : int or None
        Seed of the run.
    package_version : str
        road-env version; the running package's by default.
    created_utc : str
        ISO 8601 UTC time (``YYYY-MM-DDTHH:MM:SSZ``); now by default.
    notes : str
        Free text.
    """

    optimiser: str = "manual"
    heldout_penalty: float | None = None
    heldout_relative_rms: float | None = None
    heldout_roads: int | None = None
    seed: int | None = None
    package_version: str = field(default_factory=_package_version)
    created_utc: str = field(default_factory=_utc_now)
    notes: str = ""


@dataclass(frozen=True)
class FilterSettings:
    """How the runtime high-passes: ``mode`` and the latency in samples it implies."""

    mode: str = "linear-phase"
    latency_samples: int = 0


@dataclass(frozen=True, eq=False)
class GainFile:
    """Contents of a gain file (see the module docstring for the JSON form).

    Build one with :meth:`create` (observer), :meth:`create_tyre_force` or
    :meth:`create_kalman`, which fill in the filter latency and the provenance defaults;
    construction validates like reading a file does. For ``method="tyre-force"``, ``G``,
    ``H`` and ``policy`` are None and ``tyre_force`` holds the structure; for
    ``method="kalman"`` likewise ``kalman`` (a :class:`road_env.FixedLagSmoother`).
    """

    car: QuarterCar
    sensors: str
    G: float | None
    H: tuple[float, ...] | None
    sample_rate_hz: float
    highpass: HighPass
    filter: FilterSettings
    provenance: Provenance
    policy: MLPPolicy | SchedulePolicy | None = None
    method: str = "observer"
    tyre_force: TyreForceRecovery | None = None
    kalman: FixedLagSmoother | None = None

    def __post_init__(self) -> None:
        if self.H is not None:
            object.__setattr__(self, "H", tuple(float(h) for h in np.ravel(self.H)))
        # One validation path: the plain data goes through the reader's checks.
        _validate(self.to_dict())

    @classmethod
    def create(cls, car: QuarterCar, sensors: str, G: float, H: Any, sample_rate_hz: float,
               *, highpass: HighPass | None = None, mode: str = "linear-phase",
               latency_samples: int | None = None, provenance: Provenance | None = None,
               policy: MLPPolicy | None = None) -> GainFile:
        """A gain file with defaults filled in.

        ``latency_samples`` defaults to :func:`road_env.linear_phase.default_latency` in
        ``"linear-phase"`` mode and is 0 in ``"causal"`` mode.
        """
        highpass = HighPass() if highpass is None else highpass
        if latency_samples is None:
            latency_samples = (default_latency(highpass, sample_rate_hz)
                               if mode == "linear-phase" else 0)
        return cls(car=car, sensors=sensors, G=float(G), H=tuple(np.ravel(H).tolist()),
                   sample_rate_hz=float(sample_rate_hz), highpass=highpass,
                   filter=FilterSettings(mode, latency_samples),
                   provenance=Provenance() if provenance is None else provenance,
                   policy=policy)

    @classmethod
    def create_tyre_force(cls, car: QuarterCar, sample_rate_hz: float,
                          recovery: TyreForceRecovery | None = None, *,
                          highpass: HighPass | None = None, mode: str = "linear-phase",
                          latency_samples: int | None = None,
                          provenance: Provenance | None = None) -> GainFile:
        """A tyre-force gain file; ``recovery`` defaults to ``car``'s ratios and
        :data:`road_env.tyre_force.DEFAULT_LEAK`. Other defaults as :meth:`create`."""
        highpass = HighPass() if highpass is None else highpass
        if latency_samples is None:
            latency_samples = (default_latency(highpass, sample_rate_hz)
                               if mode == "linear-phase" else 0)
        recovery = TyreForceRecovery.from_car(car, DEFAULT_LEAK) if recovery is None else recovery
        return cls(car=car, sensors="both", G=None, H=None,
                   sample_rate_hz=float(sample_rate_hz), highpass=highpass,
                   filter=FilterSettings(mode, latency_samples),
                   provenance=Provenance() if provenance is None else provenance,
                   policy=None, method="tyre-force", tyre_force=recovery)

    @classmethod
    def create_kalman(cls, car: QuarterCar, sensors: str, sample_rate_hz: float,
                      parameters: Any, *, highpass: HighPass | None = None,
                      mode: str = "linear-phase", latency_samples: int | None = None,
                      provenance: Provenance | None = None,
                      rebound_compression: float = 1.0) -> GainFile:
        """A fixed-lag smoother's gain file of ``parameters`` ``[corner_hz, level,
        noise_std, lag_s]`` (``rebound_compression``: the damper's asymmetry the smoother
        carries, 1 for none).

        ``latency_samples`` defaults to :func:`road_env.linear_phase.default_latency` (or
        the lag plus one, if longer) in ``"linear-phase"`` mode and to the lag in
        ``"causal"`` mode.
        """
        highpass = HighPass() if highpass is None else highpass
        smoother = FixedLagSmoother.from_parameters(car, sensors, sample_rate_hz, parameters,
                                                    rebound_compression)
        if latency_samples is None:
            latency_samples = (max(default_latency(highpass, sample_rate_hz),
                                   smoother.lag_samples + 1)
                               if mode == "linear-phase" else smoother.lag_samples)
        return cls(car=car, sensors=sensors, G=None, H=None,
                   sample_rate_hz=float(sample_rate_hz), highpass=highpass,
                   filter=FilterSettings(mode, latency_samples),
                   provenance=Provenance() if provenance is None else provenance,
                   policy=None, method="kalman", kalman=smoother)

    def with_gains(self, G: float, H: Any) -> GainFile:
        """The same file with other starting gains (observer files)."""
        if self.method != "observer":
            raise ValueError(f"a {self.method} gain file has no observer gains")
        return replace(self, G=float(G), H=tuple(np.ravel(H).tolist()))

    def at_rate(self, sample_rate_hz: float) -> GainFile:
        """The same recovery for input sampled at ``sample_rate_hz``.

        Everything a gain file holds is continuous-time (the car, ``G``, ``H``, the
        tyre-force ratios, the high-pass cutoff in Hz, a policy's window in seconds), so the
        runtime discretises it afresh for the new rate: the observer's first-order hold and
        the Butterworth are designed at ``sample_rate_hz``. The linear-phase latency keeps
        its length in seconds (``latency_samples`` scaled by the ratio of the rates, at
        least 1). The provenance notes record the rate the file was made for. Tuned gains
        can still depend on the rate where the observer has a mode near the Nyquist
        frequency: :func:`road_env.ingest.rate.rate_dependence` says when and
        :func:`road_env.ingest.rate.rate_cost` estimates the cost.

        Raises
        ------
        ValueError
            If the file is invalid at that rate (the high-pass cutoff at or above its
            Nyquist frequency, a policy window under two samples, ...).
        """
        fs = float(sample_rate_hz)
        if fs == self.sample_rate_hz:
            return self
        latency = 0
        if self.filter.mode == "linear-phase":
            latency = min(MAX_LATENCY_SAMPLES,
                          max(1, round(self.filter.latency_samples * fs / self.sample_rate_hz)))
        note = f"run at {fs:g} Hz, made for {self.sample_rate_hz:g} Hz"
        notes = f"{self.provenance.notes}; {note}" if self.provenance.notes else note
        try:
            return replace(self, sample_rate_hz=fs,
                           filter=FilterSettings(self.filter.mode, latency),
                           provenance=replace(self.provenance, notes=notes))
        except ValueError as error:
            raise ValueError(f"at {fs:g} Hz: {error}") from None

    def with_parameters(self, parameters: Any) -> GainFile:
        """The same file with other parameters: ``[G, H...]`` for an observer file,
        ``[a, b, leak]`` for a tyre-force file."""
        values = np.asarray(parameters, dtype=float).reshape(-1)
        if self.method == "kalman":
            return replace(self, kalman=FixedLagSmoother.from_parameters(
                self.car, self.sensors, self.sample_rate_hz, values,
                self.kalman.rebound_compression))
        if self.method == "tyre-force":
            return replace(self, tyre_force=TyreForceRecovery.from_parameters(values))
        return self.with_gains(values[0], values[1:])

    @property
    def parameters(self) -> np.ndarray:
        """The structure's parameter vector: ``[G, H...]``, ``[a, b, leak]`` or ``[corner_hz,
        level, noise_std, lag_s]``."""
        if self.method == "kalman":
            return self.kalman.parameters
        if self.method == "tyre-force":
            return self.tyre_force.parameters
        return np.array([self.G, *self.H])

    @property
    def model(self):
        """The observer's vehicle model."""
        return quarter_car_model(self.car, self.sensors)

    def observer(self) -> RecoveryObserver:
        """The observer of the file's (starting) gains (observer files)."""
        if self.method != "observer":
            raise ValueError(f"a {self.method} gain file has no observer")
        return RecoveryObserver(self.model, self.G, self.H)

    @property
    def sensor_columns(self) -> tuple[str, ...]:
        """The accelerometer columns the runtime needs, in order."""
        return sensor_names(self.sensors)

    def to_dict(self) -> dict:
        """Plain JSON data (observer files exactly as earlier versions wrote them)."""
        if self.method == "tyre-force":
            structure = {"method": self.method,
                         "tyre_force": dict(zip(_TYRE_FORCE_FIELDS,
                                                self.tyre_force.parameters.tolist(),
                                                strict=True))}
        elif self.method == "kalman":
            section = dict(zip(_KALMAN_FIELDS, self.kalman.parameters.tolist(), strict=True))
            if self.kalman.is_switched:
                section["rebound_compression"] = float(self.kalman.rebound_compression)
            structure = {"method": self.method, "kalman": section}
        else:
            structure = {"G": self.G, "H": list(self.H)}
        data = {
            "format": GAIN_FILE_FORMAT,
            "version": GAIN_FILE_VERSION,
            "car": self.car.as_dict(),
            "sensors": self.sensors,
            **structure,
            "sample_rate_hz": self.sample_rate_hz,
            "highpass": {"cutoff_hz": float(self.highpass.cutoff_hz),
                         "order": self.highpass.order},
            "filter": {"mode": self.filter.mode,
                       "latency_samples": self.filter.latency_samples},
            "provenance": {name: getattr(self.provenance, name) for name in _PROVENANCE_FIELDS},
        }
        if self.method == "observer":
            data["policy"] = None if self.policy is None else self.policy.to_dict()
        return data

    def to_json(self) -> str:
        """The file's text (floats written exactly: ``json`` uses ``repr``)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON: identifies the file in saved runtime states."""
        canonical = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    @classmethod
    def from_dict(cls, data: Any) -> GainFile:
        """Validate plain data and build the gain file (ValueError naming the field)."""
        return _validate(data)


def _method(data: Any) -> str:
    """The file's recovery structure (``"observer"`` when the field is absent)."""
    if not isinstance(data, dict) or "method" not in data:
        return "observer"
    return _fields.string(data["method"], "method", METHODS)


def _validate(data: Any) -> GainFile:
    method = _method(data)
    _fields.mapping(data, "gain file", _TOP_FIELDS[method],
                    optional=("method",) if method == "observer" else ())
    if data["format"] != GAIN_FILE_FORMAT:
        raise ValueError(f"format: unknown format {data['format']!r}, "
                         f"expected {GAIN_FILE_FORMAT!r}")
    if isinstance(data["version"], bool) or data["version"] != GAIN_FILE_VERSION:
        raise ValueError(f"version: unsupported version {data['version']!r}; this road-env "
                         f"reads version {GAIN_FILE_VERSION}")
    car_data = _fields.mapping(data["car"], "car", _CAR_FIELDS)
    car = QuarterCar(**{name: _ranged(car_data[name], f"car.{name}") for name in _CAR_FIELDS})
    sensors = _fields.string(data["sensors"], "sensors", SENSOR_SETS)
    if method == "tyre-force" and sensors != "both":
        raise ValueError(f"sensors: the tyre-force recovery needs both accelerometers "
                         f"('both'), got {sensors!r}")
    if method == "observer":
        g = _ranged(data["G"], "G")
        n_sensors = len(sensor_names(sensors))
        if not isinstance(data["H"], list) or len(data["H"]) != n_sensors:
            raise ValueError(f"H: sensor set {sensors!r} needs {n_sensors} gain(s) "
                             f"({', '.join(sensor_names(sensors))}), got {_short(data['H'])}")
        low, high = RANGES["H"]
        h = _fields.vector(data["H"], "H", n_sensors, minimum=low, maximum=high)
    fs = _ranged(data["sample_rate_hz"], "sample_rate_hz")
    hp_data = _fields.mapping(data["highpass"], "highpass", ("cutoff_hz", "order"))
    cutoff = _fields.number(hp_data["cutoff_hz"], "highpass.cutoff_hz", positive=True)
    low, high = RANGES["highpass.order"]
    order = _fields.integer(hp_data["order"], "highpass.order", minimum=low, maximum=high)
    if cutoff >= fs / 2:
        raise ValueError(f"highpass.cutoff_hz: {cutoff} Hz must be below the Nyquist "
                         f"frequency {fs / 2} Hz of sample_rate_hz")
    low = RANGES["highpass.cutoff_hz"][0]
    if cutoff < low * fs:
        raise ValueError(f"highpass.cutoff_hz: {cutoff!r} Hz is below {low:g} of "
                         f"sample_rate_hz {fs:g} Hz ({low * fs:g} Hz): no filter of that "
                         "length is sensible")
    highpass = HighPass(cutoff, order)
    filter_data = _fields.mapping(data["filter"], "filter", ("mode", "latency_samples"))
    mode = _fields.string(filter_data["mode"], "filter.mode", FILTER_MODES)
    latency = _fields.integer(filter_data["latency_samples"], "filter.latency_samples",
                              minimum=0)
    if mode == "causal" and latency != 0 and method != "kalman":  # kalman: its lag (below)
        raise ValueError(f"filter.latency_samples: the causal mode has no latency, got {latency}")
    if mode == "linear-phase" and not 1 <= latency <= MAX_LATENCY_SAMPLES:
        raise ValueError(f"filter.latency_samples: linear-phase needs 1..{MAX_LATENCY_SAMPLES}, "
                         f"got {latency}")
    prov = _fields.mapping(data["provenance"], "provenance", _PROVENANCE_FIELDS)
    if isinstance(prov["heldout_roads"], bool):
        raise ValueError("provenance.heldout_roads: must be an integer or null, got True")
    provenance = Provenance(
        optimiser=_fields.string(prov["optimiser"], "provenance.optimiser"),
        heldout_penalty=_fields.optional_number(prov["heldout_penalty"],
                                                "provenance.heldout_penalty", minimum=0),
        heldout_relative_rms=_fields.optional_number(prov["heldout_relative_rms"],
                                                     "provenance.heldout_relative_rms",
                                                     minimum=0),
        heldout_roads=None if prov["heldout_roads"] is None else _fields.integer(
            prov["heldout_roads"], "provenance.heldout_roads", minimum=1),
        seed=None if prov["seed"] is None else _fields.integer(prov["seed"], "provenance.seed"),
        package_version=_fields.string(prov["package_version"], "provenance.package_version"),
        created_utc=_check_time(prov["created_utc"]),
        notes=_fields.string(prov["notes"], "provenance.notes"))
    gain_file = object.__new__(GainFile)  # validated here: skip __post_init__
    for name, value in (("car", car), ("sensors", sensors), ("sample_rate_hz", fs),
                        ("highpass", highpass), ("filter", FilterSettings(mode, latency)),
                        ("provenance", provenance), ("method", method)):
        object.__setattr__(gain_file, name, value)
    if method == "tyre-force":
        values = _fields.mapping(data["tyre_force"], "tyre_force", _TYRE_FORCE_FIELDS)
        # A leak of zero would be the exact double integrator, which a stream cannot run:
        # it drifts. Positive lower bounds in RANGES refuse it.
        a, b, leak = (_ranged(values[name], f"tyre_force.{name}")
                      for name in _TYRE_FORCE_FIELDS)
        for name, value in (("G", None), ("H", None), ("policy", None),
                            ("tyre_force", TyreForceRecovery((a, b), leak)), ("kalman", None)):
            object.__setattr__(gain_file, name, value)
        return gain_file
    if method == "kalman":
        smoother = _kalman(data["kalman"], car, sensors, fs)
        lag = smoother.lag_samples
        if mode == "causal" and latency != lag:
            raise ValueError(f"filter.latency_samples: a causal kalman file's latency is its lag "
                             f"({lag} samples), got {latency}")
        if mode == "linear-phase" and latency - lag < 1:
            raise ValueError(f"filter.latency_samples: {latency} leaves the linear-phase "
                             f"high-pass no taps after the lag of {lag} samples (kalman.lag_s): "
                             f"must be at least {lag + 1}")
        for name, value in (("G", None), ("H", None), ("policy", None), ("tyre_force", None),
                            ("kalman", smoother)):
            object.__setattr__(gain_file, name, value)
        return gain_file
    policy = None if data["policy"] is None else policy_from_dict(data["policy"], "policy")
    if policy is not None:
        if policy.bounds.sensors != sensors:
            raise ValueError(f"policy.bounds.sensors: {policy.bounds.sensors!r} does not match "
                             f"the file's sensor set {sensors!r}")
        if round(policy.window_s * fs) < 2:
            raise ValueError(f"policy.window_s: {policy.window_s} s is under 2 samples at "
                             f"{fs} Hz")
        if round(policy.window_s * fs) > MAX_WINDOW_SAMPLES:
            raise ValueError(f"policy.window_s: {policy.window_s!r} s is over "
                             f"{MAX_WINDOW_SAMPLES} samples at {fs} Hz")
        for name, key in (("g_range", "G"), ("h_range", "H")):
            low, high = RANGES[key]
            span = getattr(policy.bounds, name)
            if not (low <= span[0] and span[1] <= high):
                raise ValueError(f"policy.bounds.{name}: {list(span)} must lie within "
                                 f"[{low:g}, {high:g}] (the range of {key})")
    model = quarter_car_model(car, sensors)
    observer = RecoveryObserver(model, g, h)
    check_stable(observer, fs, "G, H")
    for name, value in (("G", g), ("H", tuple(h.tolist())), ("policy", policy),
                        ("tyre_force", None), ("kalman", None)):
        object.__setattr__(gain_file, name, value)
    return gain_file


def _kalman(data: Any, car: QuarterCar, sensors: str, fs: float) -> FixedLagSmoother:
    """The ``kalman`` section: every parameter in range, and a model with steady-state gains."""
    values = _fields.mapping(data, "kalman", _KALMAN_FIELDS, optional=("rebound_compression",))
    parameters = [_ranged(values[name], f"kalman.{name}") for name in _KALMAN_FIELDS]
    ratio = (_ranged(values["rebound_compression"], "kalman.rebound_compression")
             if "rebound_compression" in values else 1.0)
    if not parameters[0] < fs / 2:
        raise ValueError(f"kalman.corner_hz: {parameters[0]!r} Hz must be below the Nyquist "
                         f"frequency {fs / 2:g} Hz of sample_rate_hz")
    for name, value in zip(_KALMAN_FIELDS[:3], parameters[:3], strict=True):
        if not value > 0:
            raise ValueError(f"kalman.{name}: must be positive, got {value!r}")
    lag = round(parameters[3] * fs)
    if lag > MAX_LATENCY_SAMPLES:
        raise ValueError(f"kalman.lag_s: {parameters[3]!r} s is {lag} samples at {fs:g} Hz, "
                         f"over the {MAX_LATENCY_SAMPLES} a stream can hold")
    try:
        return FixedLagSmoother(car, sensors, fs, *parameters, rebound_compression=ratio)
    except ValueError as error:
        raise ValueError(f"kalman: {error}") from None


def check_stable(observer: RecoveryObserver, fs: float, what: str,
                 ad: np.ndarray | None = None) -> None:
    """Raise if the observer is unstable, in continuous time or discretised at ``fs``.

    ``ad``, the discrete state matrix at ``fs`` if already known, saves a matrix exponential.
    """
    try:
        stable = observer.is_stable
        if stable and ad is None:
            a = observer.matrices[0]
            ad = foh_discretise(a, np.zeros((a.shape[0], 1)), 1.0 / fs).Ad
        radius = float(np.max(np.abs(np.linalg.eigvals(ad)))) if stable else np.inf
    except (np.linalg.LinAlgError, ValueError, FloatingPointError, OverflowError) as error:
        raise ValueError(f"{what}: the observer with G={observer.G}, "
                         f"H={observer.H.tolist()} cannot be evaluated ({error})") from None
    if not stable:
        raise ValueError(f"{what}: the observer with G={observer.G}, H={observer.H.tolist()} "
                         f"is unstable (margin {observer.stability_margin:.3g} 1/s)")
    if not radius < 1.0:
        raise ValueError(f"{what}: the observer discretised at {fs} Hz is unstable "
                         f"(largest pole radius {radius:.6g})")


def _ranged(value: Any, where: str) -> float:
    """A number within its :data:`RANGES` entry."""
    low, high = RANGES[where]
    return _fields.number(value, where, minimum=low, maximum=high)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def new_file_mode(path: str | os.PathLike | None = None) -> int:
    """The mode for a file written atomically to ``path``: an existing file's own mode,
    else what ``open()`` would give a new one (``0o666`` less the umask)."""
    if path is not None:
        try:
            return stat.S_IMODE(os.stat(path).st_mode)
        except OSError:
            pass
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _check_time(value: Any) -> str:
    text = _fields.string(value, "provenance.created_utc")
    try:
        datetime.datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ")
    except ValueError:
        raise ValueError(f"provenance.created_utc: must be UTC as YYYY-MM-DDTHH:MM:SSZ, "
                         f"got {text!r}") from None
    return text


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` so that ``path`` holds either the old or the whole new content.

    A temporary file in the same directory (same file system), flushed and fsynced, then
    :func:`os.replace` (atomic), then the directory fsynced so the rename survives a crash.
    The file's mode is :func:`new_file_mode` (the umask is honoured).
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    mode = new_file_mode(path)
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(handle, mode)  # mkstemp makes 0600: give the mode open() would
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    try:
        directory_fd = os.open(directory, os.O_RDONLY)
    except OSError:  # some platforms cannot open directories
        return
    try:
        os.fsync(directory_fd)
    except OSError:
        pass
    finally:
        os.close(directory_fd)


def write_gain_file(path: str | os.PathLike, gain_file: GainFile) -> None:
    """Write ``gain_file`` to ``path`` atomically (JSON, see the module docstring)."""
    if not isinstance(gain_file, GainFile):
        raise TypeError(f"expected a GainFile, got {type(gain_file).__name__}")
    atomic_write_text(path, gain_file.to_json())


def read_gain_file(path: str | os.PathLike) -> GainFile:
    """Read and validate a gain file.

    Raises
    ------
    ValueError
        ``"<path>: <field>: <problem>"`` for anything wrong with the file.
    OSError
        If it cannot be read (missing, a directory, no permission).
    """
    path = Path(path)
    data = _fields.load_json(path, max_bytes=MAX_GAIN_FILE_BYTES)
    try:
        gain_file = _validate(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    return gain_file
