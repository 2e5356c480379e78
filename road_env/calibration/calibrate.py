"""Calibrate a gain file's car from drives: reference or blind, for either structure.

:func:`calibrate` takes a start gain file and drives and returns a :class:`Calibration`:
the gain file whose car is the calibrated one (same sample rate, high-pass, filter and, for
the observer, gains), its provenance saying how, from which data and with what
uncertainty, and the numbers for a summary.

The accelerations show the car only through ratios (a car with every parameter scaled by
one factor moves the same), so the calibrated car keeps the start file's sprung mass and
sets the other parameters from the ratios:

* tyre-force: ``kt = ms / a``, ``mu = b kt``; ``ks``, ``cs`` from the blind suspension fit
  when both accelerometers are there (they do not enter the recovery);
* observer: ``ks/ms``, ``cs/ms`` (suspension fit) and ``kt/ms = 1/a``, ``mu/ms = b/a``
  (tyre ratios) blind; with surveyed profiles, all four (and the damper's asymmetry, the
  cubic spring and a bump stop where the data shows them) by output-error identification
  (:mod:`road_env.calibration.identify`), from the sprung sensor alone or both, then the
  gains re-tuned for the identified car (:mod:`road_env.calibration.retune`). From the
  sprung sensor alone, where the identified damper asymmetry is significant, the switched
  fixed-lag smoother that carries it (:mod:`road_env.switched`) is tuned as well, both
  recoveries are run by the streaming runtime on the surveyed drives' own measurements,
  and the file is the one with the smaller error there (a ``kalman`` file when the
  smoother wins; the provenance gives both errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from road_env.calibration.blind import (
    SpectralFit,
    SuspensionFit,
    fit_suspension_ratios,
    fit_tyre_ratios,
)
from road_env.calibration.drives import CalibrationError, Drive
from road_env.calibration.identify import identify_car
from road_env.calibration.liftoff import airborne_mask, airborne_share, spread_mask
from road_env.calibration.noise_floor import BAND_HZ, noise_floor
from road_env.calibration.reference import (
    RATIO_NAMES,
    car_from_ratios,
    reference_tyre_ratios,
)
from road_env.calibration.reliability import (
    blind_problems,
    reference_problems,
    tyre_reference_problems,
)
from road_env.calibration.retune import (
    SCORE_BAND_HZ,
    retune_gains,
    retune_switched_kalman,
    validation_error,
)
from road_env.calibration.spectra import accelerometer_noise_std
from road_env.calibration.speeds import (
    SCATTER_SEGMENTS,
    fit_tyre_ratios_across_speeds,
    segment_excess,
    speed_diverse,
)
from road_env.gainfile import GainFile, Provenance
from road_env.tyre_force import DEFAULT_LEAK, TyreForceRecovery
from road_env.vehicle import QuarterCar

__all__ = ["ASYMMETRY_MIN", "Calibration", "UnreliableCalibration", "calibrate"]

#: Identified rebound/compression ratios within this factor of 1 (or within two sigma of it)
#: count as a symmetric damper: no switched smoother is tried.
ASYMMETRY_MIN = 1.1


class UnreliableCalibration(CalibrationError):
    """The fit was made, but the data cannot support it (the message says why and what
    would help); ``calibrate(..., force=True)`` returns it marked UNRELIABLE."""


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate` found.

    Attributes
    ----------
    gain_file : GainFile
        The calibrated gain file.
    method : {"tyre-force", "observer", "kalman"}
        Its recovery structure (``"kalman"``: the switched smoother won the validation of
        an observer calibration).
    kind : {"blind", "reference"}
        How the car was identified.
    parameters : dict
        Name to ``(value, one-sigma)``, the identified ratios.
    spectrum : SpectralFit or None
        The blind spectral fit (the spectrum check and the spectra to plot).
    suspension : SuspensionFit or None
        The blind suspension fit.
    notes : str
        The provenance text.
    extra : dict
        Further summary lines (name to text).
    problems : tuple of str
        Why the data cannot support the calibration (written only with ``force``;
        the provenance then says UNRELIABLE).
    """

    gain_file: GainFile
    method: str
    kind: str
    parameters: dict[str, tuple[float, float]]
    spectrum: SpectralFit | None = None
    suspension: SuspensionFit | None = None
    notes: str = ""
    extra: dict = field(default_factory=dict)
    problems: tuple[str, ...] = ()

    def summary(self) -> list[str]:
        """Lines for people: each parameter with its uncertainty, the checks."""
        lines = [f"calibrated {self.method} car ({self.kind}):"]
        for name, (value, std) in self.parameters.items():
            rel = f" ({100 * std / value:.2g} %)" if value and math.isfinite(std) else ""
            lines.append(f"  {name:7s} = {value:.6g} +- {std:.2g}{rel}")
        if self.spectrum is not None:
            waviness = ", ".join(f"{w:.2f}" for w in self.spectrum.waviness)
            lines.append(f"  spectrum check: recovered road vs power law, RMS "
                         f"{self.spectrum.residual_db_start:.2f} dB with the start car, "
                         f"{self.spectrum.residual_db:.2f} dB calibrated; waviness {waviness}")
        for problem in self.problems:
            lines.append(f"  UNRELIABLE: {problem}")
        for key, value in self.extra.items():
            if key == "UNRELIABLE":
                continue
            lines.append(f"  {key}: {value}")
        car = self.gain_file.car
        lines.append(f"  car: ms {car.ms:.6g} kg, mu {car.mu:.6g} kg, ks {car.ks:.6g} N/m, "
                     f"cs {car.cs:.6g} N s/m, kt {car.kt:.6g} N/m (ms kept from the start file)")
        return lines


def _describe(drives: tuple[Drive, ...]) -> str:
    parts = []
    for drive in drives:
        speed = "no speed" if drive.speed is None else f"{drive.speed:.4g} m/s"
        parts.append(f"{drive.name} ({drive.duration:.4g} s at {drive.fs:g} Hz, {speed})")
    return "; ".join(parts)


def _parameter_text(parameters: dict[str, tuple[float, float]]) -> str:
    return ", ".join(f"{name} = {value:.6g} +- {std:.2g}"
                     for name, (value, std) in parameters.items())


def _noise_floor_text(recovery: TyreForceRecovery, drives: tuple[Drive, ...],
                      highpass, noise_std: float | None) -> str:
    """The error the accelerometer noise alone leaves on each drive (at the noise level
    estimated from the sprung channel near Nyquist unless given)."""
    parts = []
    for drive in drives:
        sigma = (accelerometer_noise_std(drive.channel("sprung_accel"), drive.fs)
                 if noise_std is None else float(noise_std))
        floor = noise_floor(recovery, drive.accelerations, drive.fs, sigma, highpass)
        parts.append(f"{floor:.3g} ({sigma:.3g} m/s^2)")
    return (f"relative RMS error {BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz from the accelerometer "
            f"noise alone, per drive: {', '.join(parts)}")


def _lift_off_share(drives: tuple[Drive, ...], mu_per_ms: float) -> float:
    """The share of samples airborne, found from both accelerometers."""
    return airborne_share(np.concatenate([
        airborne_mask(d.accelerations, mu_per_ms,
                      noise_std=accelerometer_noise_std(d.channel("sprung_accel"), d.fs))
        for d in drives]))


def _lift_off_text(share: float, kind: str) -> str:
    how = ("left out of the fit" if kind == "reference" else
           "inside the blind spectral fits (which assume the tyre on the road)")
    return (f"{100 * share:.2f} % of the samples airborne (found from both accelerometers, "
            f"with the calibrated and the start car's mu/ms, the larger), {how}")


def _blind_tyre(drives: tuple[Drive, ...], start_ratios: tuple[float, float],
                car0: QuarterCar, noise_std: float | None, extra: dict):
    """Blind ``(a, b, a_std, b_std)``: the power-law fit; where the recovered road is not
    one power law and the drives' speeds differ, the speed criterion instead
    (:mod:`road_env.calibration.speeds`). Returns the spectral fit, the ratios and whether
    the speed criterion gave them."""
    spectrum = fit_tyre_ratios(drives, start_ratios, noise_std=noise_std)
    ratios = (spectrum.a, spectrum.b, spectrum.a_std, spectrum.b_std)
    if spectrum.event_share:
        shares = ", ".join(f"{100 * s:.1f} %" for s in spectrum.event_share)
        extra["road events"] = (
            f"transients (joints, potholes) in {shares} of the samples per drive, gated "
            f"out of the spectral fit (before: ms/kt "
            f"{spectrum.ungated.a:.4g}, mu/kt {spectrum.ungated.b:.4g} s^2)")
    speeds = [d.speed for d in drives if d.speed is not None]
    shape = blind_problems(spectrum, speeds, None)
    if shape and speed_diverse(drives):
        # The spectra must agree where the tyre-force identity holds: the wheel's spans in
        # the air are gated out (on the road set's 1 in test course: ms/kt 54-66 % off ->
        # within 3 %). Road events are not: a real road's bumps are found as events too,
        # and the speeds agree on them (gating them moved the surveyed road's ms/kt 1-3 %
        # -> 5-9 % off).
        gates = [spread_mask(airborne_mask(d.accelerations, car0.mu / car0.ms,
                                           noise_std=accelerometer_noise_std(
                                               d.channel("sprung_accel"), d.fs)), d.fs)
                 for d in drives]
        fit = fit_tyre_ratios_across_speeds(drives, start_ratios, noise_std=noise_std,
                                            gates=gates)
        # The curvature's sigma trusts the bins; segments of the drives fitted alone
        # scatter by more where the fit follows what is not the car (as for the power law).
        excess = segment_excess(drives, fit, start_ratios, noise_std=noise_std, gates=gates)
        if excess is not None:
            fit = replace(fit, a_std=fit.a_std * max(1.0, excess[0]),
                          b_std=fit.b_std * max(1.0, excess[1]))
            extra["speed criterion sigma"] = (
                f"widened by the scatter of {SCATTER_SEGMENTS} segments' fits: x"
                f"{max(1.0, excess[0]):.2f} (ms/kt), x{max(1.0, excess[1]):.2f} (mu/kt)")
        extra["speed criterion"] = (
            f"the recovered road is not one power law ({spectrum.residual_db:.2f} dB, misfit "
            f"{spectrum.misfit:.2f}): ms/kt and mu/kt from the agreement of its spatial "
            f"spectra across speeds {', '.join(f'{v:.3g}' for v in fit.speeds)} m/s "
            f"(residual {fit.residual_db:.2f} dB; no road prior's shape)")
        return spectrum, (fit.a, fit.b, fit.a_std, fit.b_std), True
    return spectrum, ratios, False


def _physical_b(b: float, fs: float) -> float:
    """``mu/kt`` of the car from the recovery's ``b``: the first-order-hold double
    integration runs ahead of the exact one by ``dt^2/12 zu''``, which the recovery's ``b``
    absorbs (:mod:`road_env.calibration.blind`)."""
    return b + 1.0 / (12.0 * fs * fs)


def _asymmetric(identification) -> bool:
    """Whether the identified damper asymmetry is significant (:data:`ASYMMETRY_MIN`)."""
    values = identification.parameters()
    if "rebound/compression" not in values:
        return False
    ratio, std = values["rebound/compression"]
    return (max(ratio, 1.0 / ratio) >= ASYMMETRY_MIN and abs(ratio - 1.0) > 2.0 * std)


def _best_of_switched(observer_file: GainFile, identification, car: QuarterCar,
                      drives: tuple[Drive, ...], noise: float, budget: int, seed: int,
                      extra: dict) -> tuple[GainFile, str]:
    """Tune the switched smoother carrying the identified asymmetry; of it and the observer
    file, the one with the smaller runtime error on the surveyed drives (and its method)."""
    fs = observer_file.sample_rate_hz
    ratio = identification.rebound_compression
    # The lag inside the linear-phase high-pass's wait: no latency added.
    lag_s = min(1.0, (observer_file.filter.latency_samples - 1) / fs)
    tuned = retune_switched_kalman(car, identification.plant(car.ms, "sprung"), "sprung",
                                   ratio, fs, highpass=observer_file.highpass, drives=drives,
                                   noise_std=noise, lag_s=lag_s, budget=budget, seed=seed)
    extra["switched smoother"] = tuned.description
    try:
        kalman_file = GainFile.create_kalman(
            car, "sprung", fs, tuned.parameters, highpass=observer_file.highpass,
            mode=observer_file.filter.mode,
            latency_samples=observer_file.filter.latency_samples, rebound_compression=ratio)
    except ValueError as error:
        extra["validation"] = f"the switched smoother cannot run ({error}): observer kept"
        return observer_file, "observer"
    observer_error = validation_error(observer_file, drives)
    kalman_error = validation_error(kalman_file, drives)
    wins = kalman_error < observer_error
    extra["validation"] = (
        f"relative RMS error {SCORE_BAND_HZ[0]:g}-{SCORE_BAND_HZ[1]:g} Hz of the streaming "
        f"runtime on the surveyed drives' measurements: observer {observer_error:.4g}, "
        f"switched smoother {kalman_error:.4g}: the "
        f"{'switched smoother (method kalman)' if wins else 'observer'} is written")
    return (kalman_file, "kalman") if wins else (observer_file, "observer")


def calibrate(start: GainFile, drives: list[Drive] | tuple[Drive, ...], *,
              method: str | None = None, reference: bool | None = None,
              optimiser: str = "cmaes", budget: int = 300, seed: int = 1,
              noise_std: float | None = None, retune_budget: int = 150,
              switched_budget: int = 40, force: bool = False) -> Calibration:
    """Calibrate ``start``'s car from ``drives``.

    Parameters
    ----------
    start : GainFile
        The start: sample rate, high-pass, filter, (observer) gains and the car the search
        starts from.
    drives : sequence of Drive
        At ``start``'s sample rate.
    method : {"tyre-force", "observer"}, optional
        Structure of the result; ``start``'s by default.
    reference : bool, optional
        Use the drives' surveyed profiles; by default when every drive has one.
    optimiser, budget
        Unused since the observer's reference calibration became output-error
        identification (:func:`road_env.calibration.identify.identify_car`); kept for
        callers.
    seed : int
        Seed of the re-tuning's simulated drives.
    noise_std : float, optional
        Accelerometer noise, m/s^2; estimated from the data by default.
    retune_budget : int
        Penalty evaluations of the observer's gain re-tuning after a reference
        calibration (:func:`road_env.calibration.retune.retune_gains`); 0 keeps the start
        file's gains.
    switched_budget : int
        Penalty evaluations of the switched smoother's tuning (sprung-only reference
        calibrations of a linear-phase START with a significant damper asymmetry,
        :data:`ASYMMETRY_MIN`); 0 never tries it.
    force : bool
        Return the calibration even where the data cannot support it
        (:mod:`road_env.calibration.reliability`), marked UNRELIABLE in its provenance;
        by default that raises :class:`UnreliableCalibration`.

    Raises
    ------
    CalibrationError
        Data that cannot support the calibration (the message names the problem);
        :class:`UnreliableCalibration` when the fit was made but the data do not support
        it (the message says why and what would help).
    """
    drives = tuple(drives)
    identification = tyre_reference = None
    method = start.method if method is None else method
    if method not in ("tyre-force", "observer"):
        raise ValueError(f"method must be 'tyre-force' or 'observer', got {method!r}")
    if not drives:
        raise CalibrationError("no drives to calibrate from")
    for drive in drives:
        if not math.isclose(drive.fs, start.sample_rate_hz, rel_tol=1e-6):
            raise CalibrationError(f"{drive.name}: sampled at {drive.fs:g} Hz, the start gain "
                                   f"file runs at {start.sample_rate_hz:g} Hz")
    if reference is None:
        reference = all(drive.road is not None for drive in drives)
    kind = "reference" if reference else "blind"
    fs = start.sample_rate_hz
    car0 = start.car
    start_ratios = (car0.ms / car0.kt, car0.mu / car0.kt)
    spectrum = suspension = None
    by_speed = False
    extra: dict = {}
    have_both = all(drive.sensors == "both" for drive in drives)

    if method == "tyre-force":
        if reference:
            fit = reference_tyre_ratios(drives, start.highpass, noise_std=noise_std)
            tyre_reference = fit
            a, b, a_std, b_std = fit.a, fit.b, fit.a_std, fit.b_std
            extra["reference residual"] = f"{fit.residual_rms:.3g} m RMS after the band-pass"
            extra["tyre lift-off dropped"] = f"{100 * fit.lift_off_share:.2f} % of samples"
        else:
            spectrum, (a, b, a_std, b_std), by_speed = _blind_tyre(
                drives, start_ratios, car0, noise_std, extra)
        parameters = {"ms/kt": (a, a_std), "mu/kt": (b, b_std)}
        ks, cs = car0.ks, car0.cs
        try:  # the suspension does not enter the recovery: the car records it if it can
            suspension = fit_suspension_ratios(drives)
        except CalibrationError as error:
            extra["suspension"] = f"kept from the start file ({error})"
        else:
            ks, cs = suspension.ks_per_ms * car0.ms, suspension.cs_per_ms * car0.ms
            parameters["ks/ms"] = (suspension.ks_per_ms, suspension.ks_per_ms_std)
            parameters["cs/ms"] = (suspension.cs_per_ms, suspension.cs_per_ms_std)
        kt = car0.ms / a
        car = QuarterCar(ms=car0.ms, mu=_physical_b(b, fs) * kt, ks=ks, cs=cs, kt=kt)
        leak = start.tyre_force.leak if start.method == "tyre-force" else DEFAULT_LEAK
        recovery = TyreForceRecovery((a, b), leak)
        gain_file = GainFile.create_tyre_force(
            car, fs, recovery, highpass=start.highpass,
            mode=start.filter.mode, latency_samples=start.filter.latency_samples)
        extra["noise floor"] = _noise_floor_text(recovery, drives, start.highpass, noise_std)
    else:
        if start.method != "observer":
            raise CalibrationError("an observer needs gains (G, H): the start file is a "
                                   f"{start.method} file; start from an observer gain file")
        if reference:
            identification = identify_car(drives, car0)
            ratios, stds = identification.ratios, identification.ratio_stds
            extra["identification"] = identification.describe()
            if identification.measured_airborne_share is not None:
                extra["tyre lift-off"] = (
                    f"{100 * identification.measured_airborne_share:.2f} % of the samples "
                    f"airborne (found from both accelerometers), left out of the fit; the "
                    f"fitted car's tyre leaves the road in "
                    f"{100 * identification.airborne_share:.2f} %")
            else:
                extra["tyre lift-off"] = (
                    f"the fitted car's tyre leaves the road in "
                    f"{100 * identification.airborne_share:.2f} % of the samples (one "
                    f"accelerometer: not measured)")
        else:
            if not have_both:
                raise CalibrationError(
                    f"{drives[0].name}: one sensor where two are needed: a blind calibration "
                    f"of the observer's car measures the tyre force and the suspension from "
                    f"both accelerometers (the output file may still use "
                    f"{start.sensors!r})")
            spectrum, (a, b, a_std, b_std), by_speed = _blind_tyre(
                drives, start_ratios, car0, noise_std, extra)
            suspension = fit_suspension_ratios(drives)
            rel_a, rel_b = a_std / a, b_std / b
            a, b = a, _physical_b(b, fs)
            ratios = np.array([suspension.ks_per_ms, suspension.cs_per_ms, 1.0 / a, b / a])
            stds = np.array([suspension.ks_per_ms_std, suspension.cs_per_ms_std,
                             ratios[2] * rel_a, ratios[3] * math.hypot(rel_a, rel_b)])
        car = car_from_ratios(ratios, car0.ms)
        parameters = {name: (float(v), float(s))
                      for name, v, s in zip(RATIO_NAMES, ratios, stds, strict=True)}
        G, H, policy = start.G, start.H, start.policy
        if reference:
            parameters = identification.parameters()
            if retune_budget > 0:
                # The first channel's estimate (the sprung one where it was fitted): the
                # unsprung channel's is an upper bound, the wheel carries road near Nyquist.
                noise = (float(noise_std) if noise_std is not None
                         else float(identification.noise_std[0]))
                tuned = retune_gains(car, identification.plant(car0.ms, start.sensors),
                                     start.sensors, start.G, start.H, fs,
                                     highpass=start.highpass, drives=drives, noise_std=noise,
                                     budget=retune_budget, seed=seed)
                G, H = tuned.G, tuned.H
                extra["gains"] = tuned.description
                if policy is not None:
                    policy = None
                    extra["gains"] += ("; the start file's adaptive policy (gain sets tuned "
                                       "for the start car) is dropped: a static gain file")
        try:
            gain_file = GainFile.create(
                car, start.sensors, G, H, fs, highpass=start.highpass,
                mode=start.filter.mode, latency_samples=start.filter.latency_samples,
                policy=policy)
        except ValueError as error:
            raise CalibrationError(f"the start gains are unstable on the calibrated car "
                                   f"({error}); tune gains for it") from None

        # A causal START promises no latency: the smoother's lag would add one, so only a
        # linear-phase START (whose wait holds the lag) tries it.
        if (reference and start.sensors == "sprung" and switched_budget > 0
                and retune_budget > 0 and start.filter.mode == "linear-phase"
                and _asymmetric(identification)):
            gain_file, method = _best_of_switched(
                gain_file, identification, car, drives, noise, switched_budget, seed, extra)

    # Refuse what the data cannot support, before anything is written.
    problems: list[str] = []
    # Found with the calibrated car's mu/ms and with the start car's, the larger: a blind
    # fit the lift-off has biased also biases its own detection.
    lift_off = (max(_lift_off_share(drives, car.mu / car.ms) for car in (gain_file.car, car0))
                if have_both else None)
    if spectrum is not None:
        problems += blind_problems(spectrum, [d.speed for d in drives if d.speed is not None],
                                   gain_file.car.undamped_natural_frequencies(),
                                   check_shape=not by_speed, airborne_share=lift_off,
                                   relative_stds=(a_std / a, b_std / b))
    if identification is not None:
        problems += reference_problems(identification)
    if tyre_reference is not None:
        problems += tyre_reference_problems(tyre_reference)
    if problems and not force:
        raise UnreliableCalibration(
            f"the data cannot support a {kind} calibration: {'; '.join(problems)}. "
            f"(--force writes the file anyway, marked unreliable in its provenance)")

    how = {"blind": ("blind (speed diversity: the recovered road's spatial spectra made to "
                     "agree across speeds; suspension from the two accelerometers)" if by_speed
                     else "blind (ISO 8608 power-law prior on the recovered road's spectrum; "
                     "suspension from the two accelerometers)"),
           "reference": ("reference (surveyed profiles; output-error identification)"
                         if method in ("observer", "kalman") else
                         "reference (surveyed profiles; least squares on the tyre force)")}[kind]
    notes = (f"calibrated {method} car, {how}, from {_describe(drives)}; start car "
             f"{car0.as_dict()} (start file sha256 {start.fingerprint()[:12]}); "
             f"{_parameter_text(parameters)}")
    if "tyre lift-off" not in extra and lift_off is not None:
        extra["tyre lift-off"] = _lift_off_text(lift_off, kind)
    for key in ("road events", "speed criterion", "noise floor", "identification", "tyre lift-off",
                "tyre lift-off dropped", "gains", "switched smoother", "validation"):
        if key in extra:
            notes += f"; {key}: {extra[key]}"
    if spectrum is not None:
        notes += (f"; spectrum check {spectrum.residual_db_start:.2f} dB -> "
                  f"{spectrum.residual_db:.2f} dB RMS from a power law")
    if problems:
        notes = f"UNRELIABLE (written with --force): {'; '.join(problems)}. " + notes
        extra["UNRELIABLE"] = "; ".join(problems)
    provenance = Provenance(optimiser=f"road_env.calibration {kind} {method}"
                            + (" UNRELIABLE" if problems else "")
                            + (" (output error; gains: nelder-mead)"
                               if reference and method == "observer" and "gains" in extra
                               else "")
                            + (" (output error; switched smoother: nelder-mead)"
                               if method == "kalman" else ""),
                            notes=notes, seed=seed)
    gain_file = replace(gain_file, provenance=provenance)
    return Calibration(gain_file=gain_file, method=method, kind=kind, parameters=parameters,
                       spectrum=spectrum, suspension=suspension, notes=notes, extra=extra,
                       problems=tuple(problems))

