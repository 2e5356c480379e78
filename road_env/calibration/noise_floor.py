"""The error the accelerometer noise alone leaves in a tyre-force recovered road.

White noise of ``sigma`` per sample reaches the road with the density of
:meth:`road_env.TyreForceRecovery.noise_psd` (mostly ``a^2 2 sigma^2 / fs`` above 2 Hz),
inside the band as much as outside it: where the road's own density is far above it, as on
the judging drives, no filter removes it without removing road (``benchmarks/
sprung_filter.py``). This predicts that floor for a drive, as the judging scores it:
relative RMS error of the high-passed road in a band (zero-phase band-pass, order 4).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from road_env.filters import HighPass
from road_env.tyre_force import TyreForceRecovery

__all__ = ["BAND_HZ", "band_noise_variance", "noise_floor"]

#: The band of the judging's error, Hz.
BAND_HZ = (1.0, 20.0)


def noise_floor(recovery: TyreForceRecovery, accels: np.ndarray, fs: float,
                noise_std: float, highpass: HighPass | None = None,
                band_hz: tuple[float, float] = BAND_HZ) -> float:
    """Predicted relative RMS error in ``band_hz`` from the accelerometer noise alone.

    Parameters
    ----------
    recovery : TyreForceRecovery
        The recovery (its ratios and leak).
    accels : array_like
        ``(2, n_samples)``: one drive's sprung and unsprung accelerations, m/s^2.
    fs : float
        Sample rate, Hz.
    noise_std : float
        Noise per sample on each channel, m/s^2 (the calibration's estimate).
    highpass : HighPass, optional
        The high-pass of every recovered road (default :class:`road_env.HighPass`).
    band_hz : (float, float)
        The scored band, below Nyquist.

    Returns
    -------
    float
        ``sqrt(noise power / road power)`` in the band, the road's power being the
        recovered road's less the noise's (``inf`` if the noise explains all of it).
    """
    highpass = HighPass() if highpass is None else highpass
    sos = scipy.signal.butter(4, band_hz, "bandpass", fs=fs, output="sos")
    road = scipy.signal.sosfiltfilt(sos, highpass.zero_phase(recovery.recover(accels, fs), fs))
    noise = band_noise_variance(recovery, fs, noise_std, highpass, band_hz)
    signal = float(np.mean(road ** 2)) - noise
    return math.sqrt(noise / signal) if signal > 0 else math.inf


def band_noise_variance(recovery: TyreForceRecovery, fs: float, noise_std: float,
                        highpass: HighPass | None = None,
                        band_hz: tuple[float, float] = BAND_HZ) -> float:
    """Variance (m^2) the accelerometer noise leaves in the recovered road after the
    zero-phase ``highpass`` and the scoring's zero-phase band-pass (order 4) of
    ``band_hz``: :meth:`TyreForceRecovery.noise_psd` through both filters' gains."""
    highpass = HighPass() if highpass is None else highpass
    sos = scipy.signal.butter(4, band_hz, "bandpass", fs=fs, output="sos")
    freqs = np.linspace(fs / 2 / 20000, fs / 2, 20000)
    _, band = scipy.signal.sosfreqz(sos, freqs, fs=fs)
    _, high = scipy.signal.sosfreqz(highpass.sos(fs), freqs, fs=fs)
    gain = np.abs(band) ** 4 * np.abs(high) ** 4  # both applied forward and backward
    return float(np.trapezoid(recovery.noise_psd(freqs, fs, noise_std) * gain, freqs))
