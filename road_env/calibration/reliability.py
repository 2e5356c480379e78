"""Whether the data support the calibration they gave: the reasons to refuse it.

A blind calibration rests on its road prior (the recovered road's spectrum is one power law
per drive). Where the fitted spectrum departs from a power law by more than the
periodogram's own scatter explains, the prior is wrong for this road and the ratios it gives
are biased (a measured road that bends from one slope to another moved ``ms/kt`` by 25-45 %
while stating +-10 %). Two statistics of :class:`~road_env.calibration.blind.SpectralFit`
tell it:

* ``misfit``: the weighted residuals' mean square over what a power-law road with random
  Fourier amplitudes leaves (about 1); above :data:`MAX_MISFIT` the data contradict the
  prior;
* ``systematic_db``: the residual smoothed over a third of a decade, against twice what the
  periodogram's scatter leaves after that smoothing, at the scatter the residual shows about
  it (:func:`systematic_limit`; near none for a road synthesised with exact amplitudes,
  where at least :data:`MAX_SYSTEMATIC_DB` is allowed).

Too little excitation near the modes: the ratios show through the wheel hop (``mu/kt``)
and the body mode (``ms/kt``); where the accelerometer noise covers most of the spectrum
around either, nothing fixes them.

A reference (output-error) calibration is refused when one of the four ratios is not
identified (its one-sigma above 25 %); a reference tyre fit
(:func:`~road_env.calibration.reference.reference_tyre_ratios`) likewise, and where more
than :data:`MAX_REFERENCE_DROPPED` of the samples were left out as lift-off.
"""

from __future__ import annotations

import math

import numpy as np

from road_env.calibration.blind import SpectralFit
from road_env.calibration.identify import CarIdentification
from road_env.calibration.reference import ReferenceFit

__all__ = ["MAX_BLIND_AIRBORNE", "MAX_BLIND_SIGMA", "MAX_MISFIT", "MAX_PRIOR_SHIFT",
           "MAX_SYSTEMATIC_DB", "MIN_PRIOR_SHIFT", "blind_problems", "reference_problems",
           "systematic_limit", "tyre_reference_problems", "unidentified"]

#: Largest misfit (residual power over the periodogram's scatter) a blind fit may leave.
MAX_MISFIT = 1.25
#: Largest smoothed residual, dB, where there is no scatter to hide a bend.
MAX_SYSTEMATIC_DB = 0.3
#: Largest shift of a ratio, in sigmas, between the straight prior's fit and the one whose
#: baseline may bend (road set: ISO and other power-law roads 1.4 at most, road events 1.9;
#: bent roads 2.4-10).
MAX_PRIOR_SHIFT = 2.5
#: ... and by at least this share of the ratio: a shift too small to matter to the
#: recovery (3 % of ms/kt costs about 0.03 of relative error) is not a reason to refuse.
MIN_PRIOR_SHIFT = 0.05
#: Largest share of samples with the wheel in the air a blind calibration accepts: its
#: spectra assume the tyre on the road (the tyre-force identity), and on the road set's
#: test courses (1-43 % airborne) the blind ratios missed by 20-66 % at +-3-12 %.
MAX_BLIND_AIRBORNE = 0.01
#: Largest stated one-sigma (relative) of a blind ratio: beyond it the drives do not
#: identify the ratio (as for a reference calibration's parameters).
MAX_BLIND_SIGMA = 0.25
#: Share of the spectrum's bins around a mode (within a factor MODE_SPAN) that must be above
#: the noise.
MIN_MODE_SHARE = 0.5
MODE_SPAN = 1.3
#: Largest share of samples a reference tyre fit may leave out as lift-off (with their
#: margins). Measured (``docs/guide/calibration.md``, tyre lift-off): on the KRC courses up
#: to 82 % left out (4 in at 8 m/s) still gave the ratios within 0.3 %, and a light car on
#: ISO F-H roads within 1 % up to 97 %; but once, 94 % left out (class H, 30 m/s), the
#: fit and its mask settled 15 % off at 12 sigma: the contact left is then the landings'
#: impacts alone.
MAX_REFERENCE_DROPPED = 0.9


def unidentified(ratios: tuple[tuple[str, float, float], ...],
                 limit: float = MAX_BLIND_SIGMA) -> list[tuple[str, float]]:
    """The ratios not identified: ``(name, one-sigma over value)`` of each
    ``(name, value, one-sigma)`` whose value is not positive or whose sigma is above
    ``limit`` of it (NaN included)."""
    return [(name, std / value if value else math.inf) for name, value, std in ratios
            if not (value > 0 and std <= limit * value)]


def systematic_limit(fit: SpectralFit) -> float:
    """The smoothed residual (dB) the periodogram's scatter explains: twice its expected
    level at the scatter the residual shows, and at least :data:`MAX_SYSTEMATIC_DB`."""
    return max(MAX_SYSTEMATIC_DB, 2.0 * fit.random_db * math.sqrt(min(fit.scatter_ratio, 1.0)))


def _shape_problems(fit: SpectralFit, helps: str, when: str) -> list[str]:
    """The power-law prior's failures: misfit, then bend (``when`` says which fit)."""
    if fit.misfit > MAX_MISFIT:
        return [
            f"the recovered road's spectrum{when} departs from a power law by more than its "
            f"scatter explains (misfit {fit.misfit:.2f} x the periodogram's scatter, above "
            f"{MAX_MISFIT:g}; {fit.residual_db:.2f} dB RMS): the road is not one power law "
            f"(or the car not the model), so the blind ratios are biased; what would help: "
            f"{helps}"]
    if fit.systematic_db > systematic_limit(fit):
        return [
            f"the recovered road's spectrum{when} bends away from a power law by "
            f"{fit.systematic_db:.2f} dB (smoothed over a third of a decade; its scatter "
            f"explains {systematic_limit(fit):.2f} dB): the road is not one power law, so the "
            f"blind ratios are biased; what would help: {helps}"]
    shifts = fit.prior_shift
    moved = (0.0, 0.0) if fit.bent is None else (fit.bent.a / fit.a - 1, fit.bent.b / fit.b - 1)
    if any(abs(z) > MAX_PRIOR_SHIFT and abs(m) > MIN_PRIOR_SHIFT
           for z, m in zip(shifts, moved, strict=True)):
        a_bent, b_bent = fit.bent.a, fit.bent.b
        return [
            f"the blind ratios{when} rest on the road being one power law: a baseline free to "
            f"bend moves ms/kt by {100 * (a_bent / fit.a - 1):+.0f} % ({abs(shifts[0]):.1f} "
            f"sigma) and mu/kt by {100 * (b_bent / fit.b - 1):+.0f} % ({abs(shifts[1]):.1f} "
            f"sigma), above {MAX_PRIOR_SHIFT:g} sigma and {100 * MIN_PRIOR_SHIFT:g} %: the "
            f"road's spectrum bends, so the ratios are biased; what would help: {helps}"]
    return []


def _what_helps(speeds: list[float]) -> str:
    one_speed = len(speeds) < 2 or max(speeds) < 1.3 * min(speeds)
    helps = "a surveyed section of one of these drives (--profile), which identifies the " \
            "car whatever the road"
    if one_speed:
        helps = ("drives at other speeds (the car's modes stay fixed in Hz, the road's "
                 "features in cycles/m: with one speed the two cannot be told apart), or " +
                 helps)
    return helps


def blind_problems(fit: SpectralFit, speeds: list[float],
                   modes_hz: tuple[float, float] | None = None, *,
                   check_shape: bool = True,
                   airborne_share: float | None = None,
                   relative_stds: tuple[float, float] | None = None) -> list[str]:
    """Why a blind spectral fit cannot be trusted; empty when it can.

    Parameters
    ----------
    fit : SpectralFit
        The blind tyre-ratio fit.
    speeds : list of float
        The drives' speeds, m/s.
    modes_hz : (float, float), optional
        Body-mode and wheel-hop frequencies of the fitted car, Hz, for the excitation check.
    check_shape : bool
        Check the power-law prior (False where the speed criterion, which has none, gave
        the ratios).
    airborne_share : float, optional
        Share of the samples with the wheel in the air, found from both accelerometers
        (:func:`road_env.calibration.liftoff.airborne_mask`).
    relative_stds : (float, float), optional
        The stated one-sigma of ``ms/kt`` and ``mu/kt`` over their values, as calibrate
        states them (where the speed criterion gave them, not ``fit``'s).
    """
    problems = []
    helps = _what_helps(speeds)
    if relative_stds is not None:
        weak = [f"{name} (+-{100 * std:.0f} %)" for name, std in unidentified(
            (("ms/kt", 1.0, relative_stds[0]), ("mu/kt", 1.0, relative_stds[1])))]
        if weak:
            problems.append(
                f"the drives do not identify {' and '.join(weak)}: one-sigma above "
                f"{100 * MAX_BLIND_SIGMA:g} %; what would help: {helps}")
    if airborne_share is not None and airborne_share > MAX_BLIND_AIRBORNE:
        problems.append(
            f"the wheel leaves the road in {100 * airborne_share:.2f} % of the samples "
            f"(found from both accelerometers; at most {100 * MAX_BLIND_AIRBORNE:g} % for a "
            f"blind calibration, whose spectra assume the tyre on the road); what would help: "
            f"drives at a lower speed or on a smoother road, or a surveyed section "
            f"(--profile), whose fit leaves the airborne spans out")
    if check_shape:
        problems += _shape_problems(fit, helps, "")
        if not problems and fit.ungated is not None:
            # Gated ratios are trusted only where the ungated fit passes the prior too:
            # gating removes transients, not a bend, and a real road's bumps are found as
            # events as well (on the surveyed road the gated fit alone passed 17-24 % off).
            share = 100 * max(fit.event_share)
            problems += _shape_problems(
                fit.ungated, helps, f" before its road events (joints, potholes: up to "
                f"{share:.0f} % of a drive) were gated out")
    if modes_hz is not None:
        for name, f_mode in zip(("body mode", "wheel hop"), modes_hz, strict=True):
            shares = []
            for freqs, usable in fit.usable:
                near = (freqs >= f_mode / MODE_SPAN) & (freqs <= f_mode * MODE_SPAN)
                if near.any():
                    shares.append(float(np.mean(usable[near])))
            if shares and max(shares) < MIN_MODE_SHARE:
                problems.append(
                    f"too little excitation near the {name} ({f_mode:.3g} Hz): the "
                    f"accelerometer noise covers the spectrum there; what would help: a "
                    f"rougher road or another speed, or a surveyed section (--profile)")
    return problems


def reference_problems(identification: CarIdentification) -> list[str]:
    """Why an output-error identification cannot be trusted; empty when it can."""
    problems = []
    weak = [name for name, ok in zip(identification.names[:4], identification.identified[:4],
                                     strict=True) if not ok]
    if weak:
        problems.append(
            f"the surveyed section does not identify {', '.join(weak)} (one-sigma above "
            f"25 %); what would help: a longer or rougher section, a drive at another speed, "
            f"or both accelerometers")
    if not math.isfinite(identification.misfit) or identification.relative_residual > 0.5:
        problems.append(
            f"the identified car does not explain the data (residual "
            f"{100 * identification.relative_residual:.3g} % of the signal in the band); "
            f"what would help: check that the profile is on the drive's time base and is the "
            f"road under this wheel")
    return problems


def tyre_reference_problems(fit: ReferenceFit) -> list[str]:
    """Why a reference tyre fit cannot be trusted; empty when it can."""
    problems = []
    weak = [name for name, _ in unidentified((("ms/kt", fit.a, fit.a_std),
                                              ("mu/kt", fit.b, fit.b_std)))]
    if weak:
        problems.append(
            f"the surveyed section does not identify {', '.join(weak)} (one-sigma above "
            f"{100 * MAX_BLIND_SIGMA:g} %); what would help: a longer or rougher section")
    if fit.lift_off_share > MAX_REFERENCE_DROPPED:
        problems.append(
            f"the wheel is off the road in {100 * fit.lift_off_share:.3g} % of the samples "
            f"(with their margins; at most {100 * MAX_REFERENCE_DROPPED:g} % is accepted): "
            f"what touches the road is too little to fit the tyre on; what would help: a "
            f"lower speed or a smoother surveyed section")
    return problems
