"""Adaptive-gain policies as plain numbers, evaluated with numpy alone.

A policy maps the features of the last window of measurements
(:func:`road_env.features.window_features`) to observer gains:

1. normalise: ``z = (features - input_mean) / input_std``, then clip to
   ``[-input_clip, input_clip]`` if ``input_clip`` is set (as stable-baselines3's
   ``VecNormalize`` does, whose ``input_std`` is ``sqrt(var + epsilon)``);
2. dense layers in order: ``z = activation(weights @ z + bias)``, ``weights`` of shape
   ``(out, in)`` (the layout of ``torch.nn.Linear.weight``), activation one of
   ``"tanh"``, ``"relu"``, ``"identity"``;
3. to the unit box: ``output="clip"`` clips to ``[-1, 1]`` (a Gaussian actor's mean, as
   stable-baselines3's PPO ``predict(deterministic=True)`` clips it), ``output="tanh"``
   squashes with ``tanh`` (SAC's squashed Gaussian), ``output="select"`` takes the row
   of ``choices`` (tuned gain sets in the unit box) whose output is largest (a
   categorical actor's most likely action);
4. optionally about base gains: ``u = clip(output_offset + output_scale * u, -1, 1)``
   (a policy that corrects fixed base gains, ``output_offset`` their unit form; files
   without these fields mean offset 0 and scale 1);
5. to physical gains ``[G, H...]`` with :meth:`road_env.GainBounds.to_physical`.

The runtime evaluates it every ``window_s`` seconds. No torch is needed; an exporter
writes the actor's layers into :class:`DenseLayer` objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from road_env import _fields
from road_env.features import FeatureSpec
from road_env.gains import GainBounds
from road_env.statespace import SENSOR_SETS, sensor_names

__all__ = ["ACTIVATIONS", "OUTPUT_MODES", "DenseLayer", "MLPPolicy", "SchedulePolicy",
           "policy_from_dict"]

ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda z: np.maximum(z, 0.0),
    "identity": lambda z: z,
}
#: How the last layer's output reaches the unit box.
OUTPUT_MODES = ("clip", "tanh", "select")
#: How a gain schedule goes between its cells.
INTERPOLATIONS = ("linear", "nearest")


@dataclass(frozen=True, eq=False)
class DenseLayer:
    """``activation(weights @ z + bias)``.

    Parameters
    ----------
    weights : array_like
        ``(n_out, n_in)``.
    bias : array_like
        ``(n_out,)``.
    activation : {"tanh", "relu", "identity"}
    """

    weights: np.ndarray
    bias: np.ndarray
    activation: str = "tanh"

    def __post_init__(self) -> None:
        weights = np.array(self.weights, dtype=float)
        bias = np.array(self.bias, dtype=float).reshape(-1)
        if weights.ndim != 2 or weights.shape[0] != bias.size or weights.size == 0:
            raise ValueError(f"DenseLayer: weights {weights.shape} and bias {bias.shape} "
                             "must be (n_out, n_in) and (n_out,)")
        if not (np.all(np.isfinite(weights)) and np.all(np.isfinite(bias))):
            raise ValueError("DenseLayer: weights and bias must be finite")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"DenseLayer: activation must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.activation!r}")
        weights.setflags(write=False)
        bias.setflags(write=False)
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "bias", bias)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        return ACTIVATIONS[self.activation](z @ self.weights.T + self.bias)

    def to_dict(self) -> dict:
        return {"weights": self.weights.tolist(), "bias": self.bias.tolist(),
                "activation": self.activation}


@dataclass(frozen=True, eq=False)
class MLPPolicy:
    """A small multilayer perceptron from window features to gains.

    Parameters
    ----------
    features : FeatureSpec
        The features it reads (their vector has
        ``features.size(n_sensors, bounds.dimension)`` entries).
    bounds : GainBounds
        Unit box to physical gains; its sensor set is the policy's.
    layers : sequence of DenseLayer
        In order; the first takes the feature vector, the last gives ``bounds.dimension``
        outputs.
    input_mean, input_std : array_like
        Normalisation of the features; ``input_std`` positive.
    window_s : float
        Seconds of measurements per decision (the feature window).
    output : {"clip", "tanh", "select"}
        How the last layer's output reaches ``[-1, 1]^d``.
    choices : array_like or None
        With ``output="select"`` (only): the gain sets chosen among, ``(k, d)`` in the
        unit box, ``k >= 2``; the last layer gives ``k`` outputs, one score each.
    input_clip : float or None
        Clip of the normalised features, or None for none.
    output_offset : array_like or None
        Base gains in the unit box the output corrects, ``(bounds.dimension,)``; None: 0.
    output_scale : float
        Reach of the correction in the unit box (1: the whole box).
    """

    features: FeatureSpec
    bounds: GainBounds
    layers: tuple[DenseLayer, ...]
    input_mean: np.ndarray
    input_std: np.ndarray
    window_s: float
    output: str = "clip"
    input_clip: float | None = None
    output_offset: np.ndarray | None = None
    output_scale: float = 1.0
    choices: np.ndarray | None = None
    _sizes: tuple[int, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        layers = tuple(self.layers)
        if not layers or not all(isinstance(layer, DenseLayer) for layer in layers):
            raise ValueError("MLPPolicy.layers must be a non-empty sequence of DenseLayer")
        n_in = self.features.size(len(sensor_names(self.bounds.sensors)), self.bounds.dimension)
        expected = n_in
        for i, layer in enumerate(layers):
            if layer.weights.shape[1] != expected:
                raise ValueError(f"MLPPolicy.layers[{i}] takes {layer.weights.shape[1]} inputs, "
                                 f"expected {expected}")
            expected = layer.weights.shape[0]
        if (self.output == "select") != (self.choices is not None):
            raise ValueError("MLPPolicy.choices go with output='select', and only with it")
        if self.choices is not None:
            choices = np.array(self.choices, dtype=float)
            if not (choices.ndim == 2 and choices.shape[0] >= 2
                    and choices.shape[1] == self.bounds.dimension
                    and np.all(np.isfinite(choices)) and np.all(np.abs(choices) <= 1)):
                raise ValueError(f"MLPPolicy.choices must be k >= 2 rows of "
                                 f"{self.bounds.dimension} numbers in [-1, 1], got shape "
                                 f"{choices.shape}")
            if expected != choices.shape[0]:
                raise ValueError(f"MLPPolicy: the last layer gives {expected} outputs, the "
                                 f"{choices.shape[0]} choices need one each")
            if self.output_offset is not None or self.output_scale != 1.0:
                raise ValueError("MLPPolicy: choices take no output_offset or output_scale")
            choices.setflags(write=False)
            object.__setattr__(self, "choices", choices)
        elif expected != self.bounds.dimension:
            raise ValueError(f"MLPPolicy: the last layer gives {expected} outputs, the gains "
                             f"{self.bounds.names} need {self.bounds.dimension}")
        mean = np.array(self.input_mean, dtype=float).reshape(-1)
        std = np.array(self.input_std, dtype=float).reshape(-1)
        if mean.shape != (n_in,) or std.shape != (n_in,):
            raise ValueError(f"MLPPolicy.input_mean and input_std must have {n_in} entries, "
                             f"got {mean.size} and {std.size}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
            raise ValueError("MLPPolicy.input_mean must be finite and input_std positive")
        if not (np.isfinite(self.window_s) and self.window_s > 0):
            raise ValueError(f"MLPPolicy.window_s must be positive, got {self.window_s!r}")
        if self.output not in OUTPUT_MODES:
            raise ValueError(f"MLPPolicy.output must be one of {list(OUTPUT_MODES)}, "
                             f"got {self.output!r}")
        if self.input_clip is not None and not (np.isfinite(self.input_clip)
                                                and self.input_clip > 0):
            raise ValueError(f"MLPPolicy.input_clip must be positive or None, "
                             f"got {self.input_clip!r}")
        if self.output_offset is not None:
            offset = np.array(self.output_offset, dtype=float).reshape(-1)
            if offset.shape != (self.bounds.dimension,) or not np.all(np.abs(offset) <= 1):
                raise ValueError(f"MLPPolicy.output_offset must be {self.bounds.dimension} "
                                 f"numbers in [-1, 1], got {self.output_offset!r}")
            offset.setflags(write=False)
            object.__setattr__(self, "output_offset", offset)
        if not (np.isfinite(self.output_scale) and self.output_scale > 0):
            raise ValueError(f"MLPPolicy.output_scale must be positive, "
                             f"got {self.output_scale!r}")
        object.__setattr__(self, "output_scale", float(self.output_scale))
        mean.setflags(write=False)
        std.setflags(write=False)
        object.__setattr__(self, "layers", layers)
        object.__setattr__(self, "input_mean", mean)
        object.__setattr__(self, "input_std", std)
        object.__setattr__(self, "window_s", float(self.window_s))
        object.__setattr__(self, "_sizes", (n_in, expected))

    @property
    def n_inputs(self) -> int:
        """Length of the feature vector."""
        return self._sizes[0]

    def unit_action(self, features: np.ndarray) -> np.ndarray:
        """The action in ``[-1, 1]^d`` for a feature vector (or a batch ``(..., n_inputs)``)."""
        z = np.asarray(features, dtype=float)
        if z.shape[-1:] != (self.n_inputs,):
            raise ValueError(f"the policy takes {self.n_inputs} features, got shape {z.shape}")
        z = (z - self.input_mean) / self.input_std
        if self.input_clip is not None:
            z = np.clip(z, -self.input_clip, self.input_clip)
        for layer in self.layers:
            z = layer(z)
        if self.choices is not None:
            return self.choices[np.argmax(z, axis=-1)].copy()
        unit = np.tanh(z) if self.output == "tanh" else np.clip(z, -1.0, 1.0)
        if self.output_offset is None and self.output_scale == 1.0:
            return unit
        offset = 0.0 if self.output_offset is None else self.output_offset
        return np.clip(offset + self.output_scale * unit, -1.0, 1.0)

    def gains(self, features: np.ndarray) -> np.ndarray:
        """Physical gains ``[G, H...]`` for a feature vector."""
        return self.bounds.to_physical(self.unit_action(features))

    # -- plain data ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain JSON data (the ``policy`` field of a gain file)."""
        extra = {} if self.output_offset is None and self.output_scale == 1.0 else {
            "output_offset": (None if self.output_offset is None
                              else self.output_offset.tolist()),
            "output_scale": self.output_scale}
        if self.choices is not None:
            extra["choices"] = self.choices.tolist()
        return extra | {
            "kind": "mlp",
            "features": self.features.to_dict(),
            "window_s": self.window_s,
            "input_mean": self.input_mean.tolist(),
            "input_std": self.input_std.tolist(),
            "input_clip": self.input_clip,
            "layers": [layer.to_dict() for layer in self.layers],
            "output": self.output,
            "bounds": {"sensors": self.bounds.sensors, "g_range": list(self.bounds.g_range),
                       "h_range": list(self.bounds.h_range)},
        }

    @classmethod
    def from_dict(cls, data: dict, where: str = "policy") -> MLPPolicy:
        """Inverse of :meth:`to_dict`; every problem is a ValueError naming the field."""
        _fields.mapping(data, where, ("kind", "features", "window_s", "input_mean",
                                      "input_std", "input_clip", "layers", "output", "bounds"),
                        ("output_offset", "output_scale", "choices"))
        _fields.string(data["kind"], f"{where}.kind", ("mlp",))
        features = _feature_spec(data["features"], f"{where}.features")
        bounds_data = _fields.mapping(data["bounds"], f"{where}.bounds",
                                      ("sensors", "g_range", "h_range"))
        sensors = _fields.string(bounds_data["sensors"], f"{where}.bounds.sensors", SENSOR_SETS)
        ranges = {name: tuple(_fields.vector(bounds_data[name], f"{where}.bounds.{name}", 2))
                  for name in ("g_range", "h_range")}
        try:
            bounds = GainBounds(sensors, **ranges)
        except ValueError as error:
            raise ValueError(f"{where}.bounds: {error}") from None
        if not isinstance(data["layers"], list) or not data["layers"]:
            raise ValueError(f"{where}.layers: must be a non-empty list of layers")
        layers = []
        for i, layer in enumerate(data["layers"]):
            at = f"{where}.layers[{i}]"
            _fields.mapping(layer, at, ("weights", "bias", "activation"))
            weights = _fields.matrix(layer["weights"], f"{at}.weights", (None, None))
            bias = _fields.vector(layer["bias"], f"{at}.bias", weights.shape[0])
            activation = _fields.string(layer["activation"], f"{at}.activation", ACTIVATIONS)
            layers.append(DenseLayer(weights, bias, activation))
        clip = data["input_clip"]
        offset = data.get("output_offset")
        if offset is not None:
            offset = _fields.vector(offset, f"{where}.output_offset", bounds.dimension)
        scale = _fields.number(data.get("output_scale", 1.0), f"{where}.output_scale",
                               positive=True)
        choices = data.get("choices")
        if choices is not None:
            choices = _fields.matrix(choices, f"{where}.choices", (None, bounds.dimension))
        try:
            return cls(features=features, bounds=bounds, layers=tuple(layers),
                       input_mean=_fields.vector(data["input_mean"], f"{where}.input_mean"),
                       input_std=_fields.vector(data["input_std"], f"{where}.input_std"),
                       window_s=_fields.number(data["window_s"], f"{where}.window_s",
                                               positive=True),
                       output=_fields.string(data["output"], f"{where}.output", OUTPUT_MODES),
                       input_clip=_fields.optional_number(clip, f"{where}.input_clip",
                                                          positive=True),
                       output_offset=offset, output_scale=scale, choices=choices)
        except ValueError as error:
            message = str(error)
            raise ValueError(message if message.startswith(where) else f"{where}: {message}"
                             ) from None


def _feature_spec(data: dict, where: str) -> FeatureSpec:
    _fields.mapping(data, where, ("version", "bands_hz", "speed_scale", "floor"))
    _fields.integer(data["version"], f"{where}.version")
    bands = data["bands_hz"]
    if not isinstance(bands, list) or not bands:
        raise ValueError(f"{where}.bands_hz: must be a non-empty list of [low, high] pairs")
    for i, band in enumerate(bands):
        _fields.vector(band, f"{where}.bands_hz[{i}]", 2)
    _fields.number(data["speed_scale"], f"{where}.speed_scale", positive=True)
    _fields.number(data["floor"], f"{where}.floor", positive=True)
    try:
        return FeatureSpec.from_dict(data)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


@dataclass(frozen=True, eq=False)
class SchedulePolicy:
    """Gain scheduling: static gains per (road class, speed) cell, interpolated.

    Every window the policy estimates the road class from the measured accelerations, as
    the runtime can: ``c = class_weights @ [band features..., log10(speed)] + class_bias``
    (a least-squares fit on training windows of known class, 0 for the first class of
    ``class_grid``'s labels, 1 for the next...), reads the speed, and interpolates the
    gains of the cells bilinearly in the unit box (log gains), clamped at the grid's edges.

    Parameters
    ----------
    features : FeatureSpec
        The features it reads (the band RMS and the speed; the gains in use are ignored).
    bounds : GainBounds
        Unit box to physical gains.
    window_s : float
        Seconds per decision.
    class_weights : array_like
        ``(n_sensors * n_bands + 1,)``: weights of the band features and of log10(speed).
    class_bias : float
    class_grid : array_like
        Class index of each row of ``table`` (increasing), e.g. ``[0, 1, 2, 3]`` for A-D.
    speed_grid : array_like
        Speed (m/s) of each column of ``table`` (increasing).
    table : array_like
        ``(len(class_grid), len(speed_grid), bounds.dimension)`` gains in the unit box.
    interpolation : {"linear", "nearest"}
        Bilinear between cells, or the nearest cell's gains (good gains lie on a curved
        G-H ridge, and a straight line between two ridge points can leave it).
    """

    features: FeatureSpec
    bounds: GainBounds
    window_s: float
    class_weights: np.ndarray
    class_bias: float
    class_grid: np.ndarray
    speed_grid: np.ndarray
    table: np.ndarray
    interpolation: str = "linear"

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"SchedulePolicy.interpolation must be one of "
                             f"{list(INTERPOLATIONS)}, got {self.interpolation!r}")
        n_sensors = len(sensor_names(self.bounds.sensors))
        n_bands = len(self.features.bands_hz)
        weights = np.array(self.class_weights, dtype=float).reshape(-1)
        if weights.shape != (n_sensors * n_bands + 1,) or not np.all(np.isfinite(weights)):
            raise ValueError(f"SchedulePolicy.class_weights must be {n_sensors * n_bands + 1} "
                             f"finite numbers (bands, then log10 speed), got {weights.shape}")
        grids = {}
        for name in ("class_grid", "speed_grid"):
            grid = np.array(getattr(self, name), dtype=float).reshape(-1)
            if grid.size < 1 or not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0):
                raise ValueError(f"SchedulePolicy.{name} must be increasing finite numbers, "
                                 f"got {getattr(self, name)!r}")
            grids[name] = grid
        table = np.array(self.table, dtype=float)
        shape = (grids["class_grid"].size, grids["speed_grid"].size, self.bounds.dimension)
        if table.shape != shape or not np.all(np.abs(table) <= 1):
            raise ValueError(f"SchedulePolicy.table must be {shape} numbers in [-1, 1], "
                             f"got shape {table.shape}")
        if not (np.isfinite(self.class_bias) and np.isfinite(self.window_s)
                and self.window_s > 0):
            raise ValueError("SchedulePolicy.class_bias must be finite and window_s positive")
        for name, value in (("class_weights", weights), ("table", table), *grids.items()):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "class_bias", float(self.class_bias))
        object.__setattr__(self, "window_s", float(self.window_s))

    @property
    def n_inputs(self) -> int:
        return self.features.size(len(sensor_names(self.bounds.sensors)), self.bounds.dimension)

    def road_class(self, features: np.ndarray) -> float:
        """The estimated class index of a window (continuous)."""
        z = np.asarray(features, dtype=float)
        n = self.class_weights.size - 1
        speed = max(float(z[n]) * self.features.speed_scale, 0.1)
        return float(self.class_weights[:n] @ z[:n] + self.class_weights[n] * np.log10(speed)
                     + self.class_bias)

    def unit_action(self, features: np.ndarray) -> np.ndarray:
        """The gains in ``[-1, 1]^d`` for one feature vector."""
        z = np.asarray(features, dtype=float)
        if z.shape != (self.n_inputs,):
            raise ValueError(f"the policy takes {self.n_inputs} features, got shape {z.shape}")
        speed = float(z[self.class_weights.size - 1]) * self.features.speed_scale
        i, s = _bracket(self.class_grid, self.road_class(z))
        j, t = _bracket(self.speed_grid, speed)
        table = self.table
        if self.interpolation == "nearest":
            s, t = round(s), round(t)
        i1, j1 = min(i + 1, table.shape[0] - 1), min(j + 1, table.shape[1] - 1)
        return ((1 - s) * ((1 - t) * table[i, j] + t * table[i, j1])
                + s * ((1 - t) * table[i1, j] + t * table[i1, j1]))

    def gains(self, features: np.ndarray) -> np.ndarray:
        """Physical gains ``[G, H...]`` for a feature vector."""
        return self.bounds.to_physical(self.unit_action(features))

    def to_dict(self) -> dict:
        """Plain JSON data (the ``policy`` field of a gain file)."""
        return {"kind": "schedule", "features": self.features.to_dict(),
                "window_s": self.window_s, "class_weights": self.class_weights.tolist(),
                "class_bias": self.class_bias, "class_grid": self.class_grid.tolist(),
                "speed_grid": self.speed_grid.tolist(), "table": self.table.tolist(),
                "interpolation": self.interpolation,
                "bounds": {"sensors": self.bounds.sensors,
                           "g_range": list(self.bounds.g_range),
                           "h_range": list(self.bounds.h_range)}}

    @classmethod
    def from_dict(cls, data: dict, where: str = "policy") -> SchedulePolicy:
        """Inverse of :meth:`to_dict`; every problem is a ValueError naming the field."""
        _fields.mapping(data, where, ("kind", "features", "window_s", "class_weights",
                                      "class_bias", "class_grid", "speed_grid", "table",
                                      "bounds"), ("interpolation",))
        _fields.string(data["kind"], f"{where}.kind", ("schedule",))
        features = _feature_spec(data["features"], f"{where}.features")
        bounds = _bounds(data["bounds"], f"{where}.bounds")
        table = data["table"]
        try:
            table = np.array(table, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{where}.table: must be a nested list of numbers") from None
        try:
            return cls(features=features, bounds=bounds,
                       window_s=_fields.number(data["window_s"], f"{where}.window_s",
                                               positive=True),
                       class_weights=_fields.vector(data["class_weights"],
                                                    f"{where}.class_weights"),
                       class_bias=_fields.number(data["class_bias"], f"{where}.class_bias"),
                       class_grid=_fields.vector(data["class_grid"], f"{where}.class_grid"),
                       speed_grid=_fields.vector(data["speed_grid"], f"{where}.speed_grid"),
                       table=table,
                       interpolation=_fields.string(data.get("interpolation", "linear"),
                                                    f"{where}.interpolation", INTERPOLATIONS))
        except ValueError as error:
            message = str(error)
            raise ValueError(message if message.startswith(where) else f"{where}: {message}"
                             ) from None


def _bracket(grid: np.ndarray, x: float) -> tuple[int, float]:
    """Index of the grid cell holding ``x`` (clamped) and the fraction across it."""
    if grid.size == 1 or x <= grid[0]:
        return 0, 0.0
    if x >= grid[-1]:
        return grid.size - 1, 0.0
    i = int(np.searchsorted(grid, x, side="right")) - 1
    return i, float((x - grid[i]) / (grid[i + 1] - grid[i]))


def _bounds(data: dict, where: str) -> GainBounds:
    bounds_data = _fields.mapping(data, where, ("sensors", "g_range", "h_range"))
    sensors = _fields.string(bounds_data["sensors"], f"{where}.sensors", SENSOR_SETS)
    ranges = {name: tuple(_fields.vector(bounds_data[name], f"{where}.{name}", 2))
              for name in ("g_range", "h_range")}
    try:
        return GainBounds(sensors, **ranges)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def policy_from_dict(data: dict, where: str = "policy") -> MLPPolicy | SchedulePolicy:
    """A policy of either kind (``"mlp"`` or ``"schedule"``) from its plain data."""
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind == "schedule":
        return SchedulePolicy.from_dict(data, where)
    return MLPPolicy.from_dict(data, where)
