"""Helpers shared by the optimiser tests (module-level, so they pickle)."""

import numpy as np

from optimizers.problem import ProblemSettings

#: A small training problem: the tests stay fast.
SMALL = ProblemSettings(n_roads=3, duration=8.0, fs=200.0, n_test_roads=3)

#: Optimum of :func:`log_sphere`, physical gains inside the default bounds (and the old ones).
TARGET = np.array([0.7, 3.0, 40.0])


def log_sphere(gains: np.ndarray) -> np.ndarray:
    """Squared distance in log gains to :data:`TARGET`: a known answer, zero at the optimum."""
    return np.sum(np.log(np.asarray(gains) / TARGET) ** 2, axis=1)
