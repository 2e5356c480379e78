"""A quarter car that is not linear: asymmetric damper, progressive spring, bump stop and a
tyre that can leave the road.

All forces are increments about the static equilibrium (gravity cancels), except at the
tyre, where the total contact force ``(ms + mu) g + kt (zr - zu)`` cannot be negative: a
tyre pushes on the road, it cannot pull the wheel down. With suspension deflection
``d = zu - zs`` (compression positive) and its rate ``v = zu' - zs'``:

    F_spring = ks d (1 + (d / progression_travel)^2) + k_bump max(0, d - bump_stop_gap)
    F_damper = cs (compression_factor if v > 0 else rebound_factor) v
    F_tyre   = max(kt (zr - zu), -(ms + mu) g)
    ms zs'' =  F_spring + F_damper
    mu zu'' = -F_spring - F_damper + F_tyre

The road is linear between its samples (the first-order hold of the linear model). The
equations are integrated by fixed-step classical Runge-Kutta (``integrator="rk4"``, the
default: steps of at most ``max_step`` seconds, each inside one sample interval, so every
stage sees the exact road; compiled in ``road_env/_quarter_car.c``, the same arithmetic in
Python where it was not built), or by :func:`scipy.integrate.solve_ivp` at stated
tolerances (``integrator="rk45"``, the reference, some 1700 times slower). The
accelerations are the right-hand side evaluated at the sampled states, so they are as
accurate as the states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.integrate

from road_env.plants.base import GRAVITY, check_road, check_sensors
from road_env.plants.linear import LinearQuarterCar
from road_env.statespace import _SENSOR_ROWS
from road_env.vehicle import THESIS_CAR, QuarterCar

try:  # the compiled RK4 (optional: built where the install found a C compiler)
    from road_env import _quarter_car
except ImportError:  # pragma: no cover - depends on the install
    _quarter_car = None

__all__ = ["COMPILED", "INTEGRATORS", "NonlinearQuarterCar", "QuarterCarResponse", "rk4_states",
           "scalar_force_law"]

#: Whether the compiled RK4 is here (else :func:`rk4_states` runs in Python, ~150x slower).
COMPILED = _quarter_car is not None
#: Values of :attr:`NonlinearQuarterCar.integrator`.
INTEGRATORS = ("rk4", "rk45")


def scalar_force_law(constants: tuple[float, ...]):
    """The right-hand side in Python floats, ``(zs, zu, zs', zu', zr) -> (zs', zu', zs'',
    zu'')``, of the force-law ``constants`` (:meth:`NonlinearQuarterCar._constants`): the
    Python RK4 and the one-drive RK45 both run it (numpy's per-call overhead on four
    numbers would cost more than the arithmetic); ``road_env/_quarter_car.c`` is its C."""
    ks, cubic, bump, gap, c_comp, c_reb, kt, floor, inv_ms, inv_mu = constants

    def derivatives(zs: float, zu: float, vs: float, vu: float, zr: float
                    ) -> tuple[float, float, float, float]:
        d, v = zu - zs, vu - vs
        force = d * (ks + cubic * d * d) + (c_comp if v > 0 else c_reb) * v
        if bump != 0.0 and d > gap:
            force += bump * (d - gap)
        tyre = kt * (zr - zu)
        if tyre < floor:
            tyre = floor
        return vs, vu, force * inv_ms, (tyre - force) * inv_mu

    return derivatives


def rk4_states(road: np.ndarray, fs: float, substeps: int, constants: tuple[float, ...],
               compiled: bool | None = None) -> np.ndarray:
    """Fixed-step RK4 from rest: states ``(n_roads, 4, n_samples)`` of roads
    ``(n_roads, n_samples)``, ``substeps`` steps per sample interval, force-law
    ``constants`` as :meth:`NonlinearQuarterCar._constants` gives them.

    The compiled kernel where it was built (``compiled=None``: if available), else the same
    arithmetic, operation for operation, in Python floats (:func:`scalar_force_law`;
    ``tests/test_plants.py`` checks that the two agree number for number).
    """
    road = np.ascontiguousarray(road, dtype=float)
    states = np.zeros((road.shape[0], 4, road.shape[1]))
    if compiled is None:
        compiled = COMPILED
    if compiled:
        if _quarter_car is None:
            raise RuntimeError("road_env._quarter_car was not built (no C compiler at install)")
        _quarter_car.rk4(road, float(fs), int(substeps),
                         np.ascontiguousarray(constants, dtype=float), states)
        return states
    rhs = scalar_force_law(constants)
    h = 1.0 / (fs * substeps)
    fraction = 1.0 / substeps
    for r, values in enumerate(road.tolist()):
        y = [0.0, 0.0, 0.0, 0.0]
        out = [[0.0] * len(values) for _ in range(4)]
        for k in range(len(values) - 1):
            start, rise = values[k], values[k + 1] - values[k]
            for j in range(substeps):
                a = j * fraction
                z0, z_half = start + a * rise, start + (a + 0.5 * fraction) * rise
                z1 = start + (a + fraction) * rise
                k1 = rhs(*y, z0)
                k2 = rhs(*(y[i] + 0.5 * h * k1[i] for i in range(4)), z_half)
                k3 = rhs(*(y[i] + 0.5 * h * k2[i] for i in range(4)), z_half)
                k4 = rhs(*(y[i] + h * k3[i] for i in range(4)), z1)
                y = [y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                     for i in range(4)]
            for i in range(4):
                out[i][k + 1] = y[i]
        states[r] = out
    return states


@dataclass(frozen=True)
class QuarterCarResponse:
    """States and forces of a simulated drive, sampled at the road's samples.

    Attributes
    ----------
    states : numpy.ndarray
        ``(..., 4, n_samples)``: ``zs, zu, zs', zu'`` about static equilibrium (m, m/s).
    accelerations : numpy.ndarray
        ``(..., 2, n_samples)``: ``zs'', zu''`` in m/s^2.
    tyre_force : numpy.ndarray
        Total tyre contact force including the static load, N (per unit sprung mass for a
        per-unit car), ``(..., n_samples)``; zero where the tyre is off the road.
    solver_evaluations : int
        Right-hand-side evaluations of the ODE solver (a cost figure).
    """

    states: np.ndarray
    accelerations: np.ndarray
    tyre_force: np.ndarray
    solver_evaluations: int

    @property
    def airborne(self) -> np.ndarray:
        """Boolean ``(..., n_samples)``: the tyre is off the road."""
        return self.tyre_force <= 0.0


@dataclass(frozen=True)
class NonlinearQuarterCar:
    """Quarter car with an asymmetric damper, progressive spring, bump stop and lift-off.

    Parameters
    ----------
    car : QuarterCar
        Masses, the spring rate about static equilibrium ``ks``, the mean damping ``cs`` and
        the tyre rate ``kt``.
    sensors : {"sprung", "unsprung", "both"}
        Accelerometers.
    rebound_factor, compression_factor : float
        Damping in rebound (``v < 0``, the wheel moving away from the body) and in
        compression, as multiples of ``cs``. Defaults 1.5 and 0.5: rebound three times as
        stiff as compression, the usual passenger-car split, with the same mean.
    progression_travel : float
        Deflection (m) at which the progressive spring's secant rate is twice ``ks``;
        ``inf`` for a linear spring. Default 0.10 m.
    bump_stop_gap : float
        Compression (m) at which the bump stop engages; ``inf`` for none. Default 0.06 m.
    bump_stop_rate : float
        Bump-stop rate as a multiple of ``ks`` once engaged. Default 10.
    tyre_lift_off : bool
        Whether the tyre force is clipped at zero total contact force (default True).
        False makes an ideal tyre that can pull, for comparison only.
    integrator : {"rk4", "rk45"}
        ``"rk4"`` (default): fixed-step classical Runge-Kutta, ``ceil(1 / (fs max_step))``
        steps per sample interval. ``"rk45"``: :func:`scipy.integrate.solve_ivp` at
        ``rtol``, ``atol`` (the reference; ``benchmarks/bench_plants.py`` gives both costs).
    max_step : float
        Longest RK4 step, s (default 0.5 ms: the accelerations agree with the exact linear
        solution, where the car is linear, to about 1e-8 of their peak, and with RK45 at
        tolerances 1000x tighter than its defaults through tyre lift-off and the bump stop
        to about 1e-4, closer than RK45 at its defaults comes; ``tests/test_plants.py``).
    rtol, atol : float
        Relative and absolute tolerances of RK45 (at most one road sample per step);
        ``atol`` in m on the displacements, ``10 atol`` in m/s on the velocities.
        Defaults 1e-6 and 1e-8: the accelerations then agree with the exact linear
        solution to about 1e-4 of their peak, well inside a MEMS accelerometer's noise.

    Notes
    -----
    With ``rebound_factor = compression_factor = 1``, infinite ``progression_travel`` and
    ``bump_stop_gap`` and a tyre that stays on the road, this is the linear quarter car;
    ``tests/test_plants.py`` checks the integration against the exact linear solution.
    """

    car: QuarterCar = THESIS_CAR
    sensors: str = "both"
    rebound_factor: float = 1.5
    compression_factor: float = 0.5
    progression_travel: float = 0.10
    bump_stop_gap: float = 0.06
    bump_stop_rate: float = 10.0
    tyre_lift_off: bool = True
    integrator: str = "rk4"
    max_step: float = 5e-4
    rtol: float = 1e-6
    atol: float = 1e-8
    gravity: float = field(default=GRAVITY, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.car, QuarterCar):
            raise ValueError(f"NonlinearQuarterCar.car must be a QuarterCar, got {self.car!r}")
        check_sensors(self.sensors)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"NonlinearQuarterCar.integrator must be one of "
                             f"{list(INTEGRATORS)}, got {self.integrator!r}")
        for name in ("rebound_factor", "compression_factor", "progression_travel",
                     "bump_stop_gap", "rtol", "atol", "gravity", "max_step"):
            value = float(getattr(self, name))
            if not value > 0 or math.isnan(value):
                raise ValueError(f"NonlinearQuarterCar.{name} must be positive, got {value!r}")
            object.__setattr__(self, name, value)
        rate = float(self.bump_stop_rate)
        if not (math.isfinite(rate) and rate >= 0):
            raise ValueError(f"NonlinearQuarterCar.bump_stop_rate must be >= 0, got {rate!r}")
        object.__setattr__(self, "bump_stop_rate", rate)
        for name in ("rebound_factor", "compression_factor", "rtol", "atol", "gravity",
                     "max_step"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"NonlinearQuarterCar.{name} must be finite")

    # -- the Plant interface -------------------------------------------------------------
    def measure(self, road: np.ndarray, fs: float, speed: float | None = None) -> np.ndarray:
        """Accelerations ``(..., n_sensors, n_samples)`` from rest; ``speed`` is unused.

        Exact (the linear model's first-order hold) when every nonlinearity is switched
        off; otherwise integrated as :meth:`simulate` does.
        """
        if self.is_linear:
            return LinearQuarterCar(self.car, self.sensors).measure(road, fs)
        rows = list(_SENSOR_ROWS[self.sensors])
        return self.simulate(road, fs).accelerations[..., rows, :]

    def perturbed(self, rng: np.random.Generator, spread: float) -> NonlinearQuarterCar:
        """The same nonlinearities on a car drawn by :meth:`QuarterCar.perturbed`."""
        return replace(self, car=self.car.perturbed(rng, spread))

    @property
    def is_linear(self) -> bool:
        """Whether every nonlinearity is switched off (then :meth:`measure` is exact)."""
        return (self.rebound_factor == 1.0 and self.compression_factor == 1.0
                and math.isinf(self.progression_travel)
                and (math.isinf(self.bump_stop_gap) or self.bump_stop_rate == 0.0)
                and not self.tyre_lift_off)

    @property
    def static_tyre_load(self) -> float:
        """``(ms + mu) g``: the tyre force at rest, in the car's force unit."""
        return (self.car.ms + self.car.mu) * self.gravity

    # -- simulation ----------------------------------------------------------------------
    def _forces(self, state: np.ndarray, zr: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Suspension force on the body and total tyre force, for states ``(4, ...)``."""
        car = self.car
        d = state[1] - state[0]
        v = state[3] - state[2]
        spring = car.ks * d * (1.0 + (d / self.progression_travel) ** 2)
        if self.bump_stop_rate > 0 and math.isfinite(self.bump_stop_gap):
            spring = spring + self.bump_stop_rate * car.ks * np.maximum(d - self.bump_stop_gap,
                                                                        0.0)
        damper = car.cs * np.where(v > 0, self.compression_factor, self.rebound_factor) * v
        tyre = car.kt * (zr - state[1])
        if self.tyre_lift_off:
            tyre = np.maximum(tyre, -self.static_tyre_load)
        return spring + damper, tyre

    def _constants(self) -> tuple[float, ...]:
        """Force-law constants for the right-hand sides (zero switches a term off)."""
        car = self.car
        cubic = car.ks / self.progression_travel ** 2  # 0 for an infinite travel
        bump = (self.bump_stop_rate * car.ks if math.isfinite(self.bump_stop_gap) else 0.0)
        gap = self.bump_stop_gap if bump else 0.0
        floor = -self.static_tyre_load if self.tyre_lift_off else -math.inf
        return (car.ks, cubic, bump, gap, car.cs * self.compression_factor,
                car.cs * self.rebound_factor, car.kt, floor, 1.0 / car.ms, 1.0 / car.mu)

    def _rhs_scalar(self, road: np.ndarray, rise: np.ndarray, fs: float):
        """Right-hand side for one drive in Python floats: numpy's per-call overhead on
        four-element arrays would cost more than the arithmetic."""
        derivatives = scalar_force_law(self._constants())
        road, rise = road.tolist(), rise.tolist()
        last = len(rise) - 1

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            position = t * fs
            k = min(int(position), last)
            return np.array(derivatives(*y.tolist(), road[k] + (position - k) * rise[k]))

        return rhs

    def _rhs_batch(self, road: np.ndarray, rise: np.ndarray, fs: float):
        """Right-hand side for a batch of drives, state ``[zs..., zu..., zs'..., zu'...]``."""
        ks, cubic, bump, gap, c_comp, c_reb, kt, floor, inv_ms, inv_mu = self._constants()
        n = road.shape[0]
        last = rise.shape[1] - 1

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            position = t * fs
            k = min(int(position), last)
            zr = road[:, k] + (position - k) * rise[:, k]
            d = y[n:2 * n] - y[:n]
            v = y[3 * n:] - y[2 * n:3 * n]
            force = d * (ks + cubic * d * d) + c_comp * np.maximum(v, 0.0) \
                + c_reb * np.minimum(v, 0.0)
            if bump:
                force += bump * np.maximum(d - gap, 0.0)
            tyre = np.maximum(kt * (zr - y[n:2 * n]), floor)
            out = np.empty_like(y)
            out[:2 * n] = y[2 * n:]
            out[2 * n:3 * n] = force * inv_ms
            out[3 * n:] = (tyre - force) * inv_mu
            return out

        return rhs

    def simulate(self, road: np.ndarray, fs: float) -> QuarterCarResponse:
        """Integrate the drive(s) from rest at static equilibrium.

        Parameters
        ----------
        road : numpy.ndarray
            Road elevation under the tyre, m, ``(..., n_samples)`` at ``fs``, linear
            between samples. All drives go through one solver call.
        fs : float
            Sample rate in Hz.

        Raises
        ------
        RuntimeError
            If the solver fails (its message is passed on).
        """
        road, fs = check_road(road, fs)
        lead, n_samples = road.shape[:-1], road.shape[-1]
        flat = road.reshape(-1, n_samples)
        n_roads = flat.shape[0]
        if self.integrator == "rk4":
            substeps = self.substeps(fs)
            states = np.moveaxis(rk4_states(flat, fs, substeps, self._constants()), 1, 0)
            evaluations = 4 * substeps * (n_samples - 1) * n_roads
        else:
            states, evaluations = self._rk45_states(flat, fs)
        suspension, tyre = self._forces(states, flat)
        accel = np.stack([suspension / self.car.ms, (tyre - suspension) / self.car.mu])
        return QuarterCarResponse(
            states=np.moveaxis(states, 0, 1).reshape(*lead, 4, n_samples),
            accelerations=np.moveaxis(accel, 0, 1).reshape(*lead, 2, n_samples),
            tyre_force=(tyre + self.static_tyre_load).reshape(*lead, n_samples),
            solver_evaluations=int(evaluations))

    def substeps(self, fs: float) -> int:
        """RK4 steps per sample interval at ``fs``: the fewest of at most ``max_step``."""
        return max(1, math.ceil(1.0 / (fs * self.max_step) - 1e-9))

    def _rk45_states(self, flat: np.ndarray, fs: float) -> tuple[np.ndarray, int]:
        """States ``(4, n_roads, n_samples)`` by solve_ivp, and its evaluations."""
        n_roads, n_samples = flat.shape
        # The road at time t, linear between samples; constant after the last one.
        padded = np.concatenate([flat, flat[:, -1:]], axis=1)
        rise = np.diff(padded, axis=1)
        rhs = self._rhs_scalar(padded[0], rise[0], fs) if n_roads == 1 else \
            self._rhs_batch(padded, rise, fs)

        times = np.arange(n_samples) / fs
        scale = np.repeat([1.0, 1.0, 10.0, 10.0], n_roads)  # velocities are larger
        # At most one sample per step: the road has a kink at every sample, and a step
        # from a flat stretch must not jump over a short event.
        solution = scipy.integrate.solve_ivp(
            rhs, (0.0, times[-1]), np.zeros(4 * n_roads), method="RK45", t_eval=times,
            rtol=self.rtol, atol=self.atol * scale, max_step=1.0 / fs)
        if not solution.success:
            raise RuntimeError(f"solve_ivp failed: {solution.message}")
        return solution.y.reshape(4, n_roads, n_samples), int(solution.nfev)
