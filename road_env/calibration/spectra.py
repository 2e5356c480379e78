"""Shared spectral tools of the calibrations: end-matched FFTs in a band, log bins.

A record is made end-matched by removing the straight line through its first and last
samples. That is linear, so equations that hold sample by sample up to unknown integration
constants ``c0 + c1 t`` (a double integral's start) still hold exactly afterwards; and the
periodogram of an end-matched record leaks far less than a windowed one: a road's power
law survives bin by bin instead of being smeared by a taper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

__all__ = ["BandSpectra", "LogBins", "accelerometer_noise_std", "end_matched"]


def end_matched(x: np.ndarray) -> np.ndarray:
    """``x`` minus the straight line through its first and last samples (last axis)."""
    x = np.asarray(x, dtype=float)
    ramp = np.linspace(0.0, 1.0, x.shape[-1])
    return x - x[..., :1] - (x[..., -1:] - x[..., :1]) * ramp


@dataclass(frozen=True)
class BandSpectra:
    """FFTs of end-matched signals at the frequencies of a band.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Hz, ``(n_freq,)``.
    spectra : numpy.ndarray
        Complex, ``(n_signals, n_freq)``, unnormalised (``numpy.fft.rfft``).
    n_samples : int
        Record length (white noise of variance ``s^2`` has ``E|X|^2 = n_samples s^2``).
    """

    frequencies: np.ndarray
    spectra: np.ndarray
    n_samples: int

    @classmethod
    def of(cls, signals: np.ndarray, fs: float, band: tuple[float, float]) -> BandSpectra:
        signals = np.atleast_2d(np.asarray(signals, dtype=float))
        n = signals.shape[-1]
        spectra = np.fft.rfft(end_matched(signals), axis=-1)
        freqs = np.fft.rfftfreq(n, 1.0 / fs)
        inside = (freqs >= band[0]) & (freqs <= band[1])
        return cls(freqs[inside], spectra[:, inside], n)


@dataclass(frozen=True)
class LogBins:
    """Averages over log-spaced frequency bins (empty bins dropped).

    Attributes
    ----------
    index : numpy.ndarray
        Bin of each frequency.
    counts : numpy.ndarray
        Frequencies per kept bin.
    keep : numpy.ndarray
        Which of the ``n_bins`` bins hold a frequency.
    centres : numpy.ndarray
        Mean log-frequency of each kept bin, ``log(Hz)``.
    """

    index: np.ndarray
    counts: np.ndarray
    keep: np.ndarray
    centres: np.ndarray
    n_bins: int

    @classmethod
    def over(cls, frequencies: np.ndarray, band: tuple[float, float], per_decade: float
             ) -> LogBins:
        n_bins = max(4, math.ceil(per_decade * math.log10(band[1] / band[0])))
        edges = np.geomspace(band[0], band[1] * (1 + 1e-12), n_bins + 1)
        index = np.clip(np.searchsorted(edges, frequencies, side="right") - 1, 0, n_bins - 1)
        counts = np.bincount(index, minlength=n_bins)
        keep = counts > 0
        centres = np.bincount(index, weights=np.log(frequencies), minlength=n_bins)[keep] \
            / counts[keep]
        return cls(index, counts[keep], keep, centres, n_bins)

    def mean(self, values: np.ndarray) -> np.ndarray:
        """Bin means of ``values`` (one per frequency)."""
        sums = np.bincount(self.index, weights=values, minlength=self.n_bins)
        return sums[self.keep] / self.counts


def accelerometer_noise_std(signal: np.ndarray, fs: float) -> float:
    """White-noise level of an accelerometer channel, m/s^2 per sample.

    The median Welch PSD over 70-95 % of the Nyquist frequency, where a sprung-mass
    accelerometer's road response has fallen (as ``f^-4``) far below any real sensor's
    noise floor; an upper bound where it has not.
    """
    nperseg = min(signal.shape[-1], 1024)
    freqs, psd = scipy.signal.welch(signal, fs, nperseg=nperseg)
    top = (freqs > 0.35 * fs) & (freqs < 0.475 * fs)
    return float(math.sqrt(np.median(psd[top]) * fs / 2.0))
