"""Can a filter lower the tyre-force recovery's noise floor? (issue 10's worst drive)

The recovery ``zr = zu + a zs'' + b zu''`` passes the sprung accelerometer's white noise
into the road scaled by ``a = ms/kt``. Measured on the drives of
``benchmarks/eval_calibration.py`` (two unseen nonlinear cars with tyre lift-off,
0.05 m/s^2 noise per sample; C 20, B 12, D 25 m/s, 30 s at 500 Hz), and on the same drives
without noise (what a filter costs where noise is low; D 25 is the rough road):

* ``none``: today's recovery;
* ``LP f``: the sprung term alone low-passed, ``a LP(zs'')`` (zero-phase Butterworth,
  order 4);
* ``Wiener bound``: the recovered road times ``S / (S + N)``, with ``S`` the true road's
  Welch spectrum and ``N`` the exact noise spectrum (:meth:`TyreForceRecovery.noise_psd` at
  the true noise level): an oracle, the most a stationary linear filter after the recovery
  can buy (a blind one, with ``S`` and ``N`` estimated from the data, can only approach it);
* ``fusion 10 Hz``: above 10 Hz the body acceleration predicted from the suspension
  instead of measured: ``zs''`` regressed on the doubly and singly integrated relative
  acceleration ``zs'' - zu''`` and generic nonlinear terms (``d, d^2, d^3, v, v [v > 0],
  v |v|``; least squares on the drive itself), complemented by the measured ``zs''``
  below 10 Hz;
* ``noise floor``: the error the noise alone predicts, from ``noise_psd`` through the
  scoring's band-pass, over the true road's power in that band.

The ratios are the car's own (the eval's "true ratios" row), so the numbers isolate the
filter; batch recovery, zero-phase high-pass, scored as the eval: relative RMS error in
1-20 Hz, 3 s skipped at each end.

Run:  PYTHONPATH=$PWD python benchmarks/sprung_filter.py   (about 5 s)
"""

from __future__ import annotations

import os
import sys

import numpy as np
import scipy.signal

import road_env
from road_env.calibration.noise_floor import BAND_HZ, band_noise_variance
from road_env.filters import HighPass
from road_env.plants import NonlinearQuarterCar
from road_env.tyre_force import TyreForceRecovery

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import eval_calibration as ev  # the judging drives and scores

CUTOFFS = (40.0, 20.0, 10.0, 5.0)
COLUMNS = ("none", *(f"LP {c:g} Hz" for c in CUTOFFS), "Wiener bound", "fusion 10 Hz",
           "noise floor")


def drives(car, noise):
    plant = NonlinearQuarterCar(car=car)
    out = []
    for road_class, speed, seed in ev.DRIVES:
        spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                      parameter_spread=0.0, noise_std=noise)
        rs = road_env.draw_road_set(np.random.default_rng(seed), 1, duration=ev.DURATION,
                                    fs=ev.FS, sensors="both", randomisation=spec, plant=plant)
        out.append((f"{road_class} {speed:g}", rs))
    return out


def lowpass(x, cutoff, fs):
    sos = scipy.signal.butter(4, cutoff, "lowpass", fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


def integrate(x, times, fs):
    """``times``-fold integral in the frequency domain, zero below 0.3 Hz."""
    f = np.fft.rfftfreq(x.size, 1 / fs)
    s = 2j * np.pi * f
    gain = np.zeros_like(s)
    gain[f > 0.3] = 1.0 / s[f > 0.3] ** times
    return np.fft.irfft(np.fft.rfft(x) * gain, x.size)


def fused_sprung(measured, fs, crossover=10.0):
    zs, zu = measured
    d, v = integrate(zs - zu, 2, fs), integrate(zs - zu, 1, fs)
    features = np.stack([d, d ** 2, d ** 3, v, v * (v > 0), v * np.abs(v)], 1)
    coef, *_ = np.linalg.lstsq(features, integrate(zs, 0, fs), rcond=None)
    model = features @ coef
    return model + lowpass(zs - model, crossover, fs)


def road(recovery, sprung, unsprung, fs):
    return HighPass().zero_phase(recovery.recover(np.stack([sprung, unsprung]), fs), fs)


def wiener_bound(recovered, truth, recovery, fs, noise):
    f = np.fft.rfftfreq(recovered.size, 1 / fs)
    fw, s = scipy.signal.welch(truth, fs, nperseg=2000)
    signal = np.interp(f, fw, s)
    n = recovery.noise_psd(np.maximum(f, f[1]), fs, noise)
    gain = signal / np.maximum(signal + n, 1e-300)
    return np.fft.irfft(np.fft.rfft(recovered) * gain, recovered.size)


def noise_floor(recovery, rs, fs, noise):
    """Predicted relative error of the noise alone, through high-pass and band-pass."""
    truth = HighPass().zero_phase(rs.road[0], fs)
    sos = scipy.signal.butter(4, BAND_HZ, "bandpass", fs=fs, output="sos")
    window = slice(round(ev.SKIP_S * fs), truth.size - round(ev.SKIP_S * fs))
    band = scipy.signal.sosfiltfilt(sos, truth)[window]
    variance = band_noise_variance(recovery, fs, noise, HighPass(), BAND_HZ)
    return float(np.sqrt(variance / np.mean(band ** 2)))


def main() -> None:
    fs = ev.FS
    print("| car | noise m/s^2 | drive | " + " | ".join(COLUMNS) + " |")
    print("| --- | --- | --- |" + " --- |" * len(COLUMNS))
    for car_name, car in ev.CARS.items():
        recovery = TyreForceRecovery((car.ms / car.kt, car.mu / car.kt - 1 / (12 * fs * fs)))
        for noise in (ev.NOISE, 0.0):
            rows = []
            for name, rs in drives(car, noise):
                sprung, unsprung = rs.measured[0]
                speed = float(rs.speeds[0])
                plain = road(recovery, sprung, unsprung, fs)
                truth = HighPass().zero_phase(rs.road[0], fs)
                candidates = [plain,
                              *(road(recovery, lowpass(sprung, c, fs), unsprung, fs)
                                for c in CUTOFFS),
                              wiener_bound(plain, truth, recovery, fs, noise),
                              road(recovery, fused_sprung(rs.measured[0], fs), unsprung, fs)]
                errs = [ev.scores(x, rs.road[0], speed)[0] for x in candidates]
                errs.append(noise_floor(recovery, rs, fs, noise))
                rows.append(errs)
                print(f"| {car_name} | {noise:g} | {name} | "
                      + " | ".join(f"{e:.4f}" for e in errs) + " |", flush=True)
            r = np.array(rows)
            print(f"| {car_name} | {noise:g} | mean / worst | "
                  + " | ".join(f"{m:.4f} / {w:.4f}" for m, w in zip(r.mean(0), r.max(0),
                                                                   strict=True))
                  + " |", flush=True)


if __name__ == "__main__":
    main()
