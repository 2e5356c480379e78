"""Penalties of the tyre-force recovery: the fast quadratic form against the direct path."""

import numpy as np
import pytest

from road_env import THESIS_CAR, QuarterCar, Randomisation, TimeDomainPenalty, draw_road_set
from road_env.interleaved import AVAILABLE
from road_env.tyre_force import TyreForceRecovery
from road_env.tyre_force_penalties import TyreForceFrequencyPenalty, TyreForcePenalty

BACKENDS = ["numpy", pytest.param("compiled", marks=pytest.mark.skipif(
    not AVAILABLE, reason="road_env._recursion was not built"))]


@pytest.fixture(scope="module")
def roads():
    # 5.2 s: 2600 samples, so the last 40 are dropped as the observer's penalty does.
    return draw_road_set(np.random.default_rng(5), 3, duration=5.2, fs=500.0)


def _direct(penalty, parameters):
    error = penalty.error(parameters)[:, penalty.window]
    return np.sum(error ** 2, axis=1) / penalty.true_power


@pytest.mark.parametrize("backend", BACKENDS)
def test_quadratic_form_equals_the_direct_recovery_and_high_pass(roads, backend):
    penalty = TyreForcePenalty(roads, THESIS_CAR, backend=backend)
    candidates = np.array([[0.0033, 0.00031, 0.01], [0.004, 0.0004, 0.5],
                           [0.0025, 0.0002, 0.01], [0.0035, 0.00036, 0.002]])
    for row in candidates:
        np.testing.assert_allclose(penalty.evaluate(row).per_road, _direct(penalty, row),
                                   rtol=1e-8)
    batch = penalty.batch(candidates)
    np.testing.assert_allclose(batch, [penalty(row) for row in candidates], rtol=1e-12)


def test_a_batch_of_more_leak_rates_than_the_cache_holds(roads):
    penalty = TyreForcePenalty(roads, THESIS_CAR)
    leaks = np.geomspace(0.001, 1.0, 40)
    candidates = np.column_stack([np.full(40, 0.0033), np.full(40, 0.00033), leaks])
    first = penalty.batch(candidates[:20])
    both = penalty.batch(candidates)  # some cached, some evicted, more than 16 new
    np.testing.assert_allclose(both[:20], first, rtol=1e-12)
    np.testing.assert_allclose(both[25], penalty(candidates[25]), rtol=1e-12)


def test_scores_the_same_samples_as_the_observer_penalty(roads):
    penalty = TyreForcePenalty(roads, THESIS_CAR, transient_s=1.0, tail_s=0.3)
    observer = TimeDomainPenalty(roads, THESIS_CAR, transient_s=1.0, tail_s=0.3)
    assert penalty.road_set.n_samples == observer.road_set.n_samples == 2560
    assert penalty.window == observer.window
    np.testing.assert_allclose(penalty.true_power, observer.true_power, rtol=1e-12)


def test_true_ratios_without_noise_score_near_zero_and_wrong_ones_do_not():
    exact = draw_road_set(np.random.default_rng(2), 2, duration=6.0, fs=500.0,
                          randomisation=Randomisation(noise_std=0.0, parameter_spread=0.0))
    penalty = TyreForcePenalty(exact, THESIS_CAR)
    true = TyreForceRecovery.from_car(THESIS_CAR, leak=0.001).parameters
    assert penalty(true) < 5e-6  # relative RMS error about 1e-3: the FOH integration
    assert penalty(true * [1.1, 1.0, 1.0]) > 100 * penalty(true)
    assert penalty(true * [1.0, 1.3, 1.0]) > 100 * penalty(true)


def test_bad_input(roads):
    sprung = draw_road_set(np.random.default_rng(0), 1, duration=5.0, sensors="sprung")
    with pytest.raises(ValueError, match="needs both accelerometers"):
        TyreForcePenalty(sprung, THESIS_CAR)
    penalty = TyreForcePenalty(roads, THESIS_CAR)
    with pytest.raises(ValueError, match=r"shape \(n_candidates, 3\)"):
        penalty.batch(np.ones((2, 2)))
    with pytest.raises(ValueError, match="must be positive"):
        penalty.batch(np.array([[0.003, -0.0003, 0.01]]))
    with pytest.raises(ValueError, match="leave no samples"):
        TyreForcePenalty(roads, THESIS_CAR, transient_s=6.0)
    with pytest.raises(ValueError, match="backend"):
        TyreForcePenalty(roads, THESIS_CAR, backend="fortran")


def test_frequency_penalty_is_zero_on_its_own_car_and_counts_mismatch():
    freqs = (1.0, 3.0, 10.0)
    own = TyreForceFrequencyPenalty(THESIS_CAR, freqs)
    nominal = TyreForceRecovery.from_car(THESIS_CAR, leak=1e-9).parameters
    assert own(nominal) < 1e-15
    heavier = QuarterCar(560.0, 58.0, 18000.0, 1500.0, 150000.0)
    mismatch = TyreForceFrequencyPenalty(THESIS_CAR, freqs, plant_car=heavier)
    t = mismatch.response(nominal)
    assert mismatch(nominal) == pytest.approx(float(np.sum(np.abs(1 - t) ** 2)), rel=1e-12)
    assert mismatch(nominal) > 1e-3
    # The heavier car's own ratios recover it exactly again.
    assert mismatch(TyreForceRecovery.from_car(heavier, leak=1e-9).parameters) < 1e-15
    magnitude = TyreForceFrequencyPenalty(THESIS_CAR, freqs, use_phase=False,
                                          plant_car=heavier)
    assert magnitude(nominal) == pytest.approx(float(np.sum((1 - np.abs(t)) ** 2)))
    with pytest.raises(ValueError, match="frequencies_hz"):
        TyreForceFrequencyPenalty(THESIS_CAR, (0.0,))
