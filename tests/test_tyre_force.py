"""The tyre-force recovery: known answers, an independent scipy implementation, bad input."""

import numpy as np
import pytest
import scipy.signal

from road_env import (
    THESIS_CAR,
    HighPass,
    QuarterCar,
    Randomisation,
    draw_road_set,
    quarter_car_model,
)
from road_env.tyre_force import DEFAULT_LEAK, TyreForceRecovery

EXACT = Randomisation(noise_std=0.0, parameter_spread=0.0)


def _relative_error(recovered, road, fs):
    hp = HighPass()
    true = hp.zero_phase(road, fs)
    error = hp.zero_phase(recovered, fs) - true
    window = slice(round(2 * fs), -round(0.5 * fs))
    return np.sqrt(np.sum(error[:, window] ** 2, -1) / np.sum(true[:, window] ** 2, -1))


def test_from_car_takes_the_force_balance_ratios():
    recovery = TyreForceRecovery.from_car(THESIS_CAR)
    assert recovery.ratios == (500.0 / 150000.0, 50.0 / 150000.0)
    assert recovery.leak == DEFAULT_LEAK
    np.testing.assert_array_equal(recovery.parameters, [500 / 150000, 50 / 150000, 0.003])
    again = TyreForceRecovery.from_parameters(recovery.parameters)
    assert again.ratios == recovery.ratios and again.leak == recovery.leak


def test_exact_on_noise_free_linear_data_to_second_order_in_the_sample_interval():
    # The only error left is the first-order-hold integration of the sampled unsprung
    # acceleration: it falls as dt^2 (measured 1.09e-3 at 500 Hz, 2.7e-4 at 1 kHz).
    errors = {}
    for fs in (500.0, 1000.0):
        roads = draw_road_set(np.random.default_rng(3), 2, duration=8.0, fs=fs,
                              randomisation=EXACT)
        recovered = TyreForceRecovery.from_car(THESIS_CAR, leak=0.0).recover(
            roads.measured, fs)
        errors[fs] = _relative_error(recovered, roads.road, fs)
    assert np.all(errors[500.0] < 1.5e-3)
    assert np.all(3.6 < errors[500.0] / errors[1000.0])
    assert np.all(errors[500.0] / errors[1000.0] < 4.4)


def test_wrong_ratios_or_a_leak_cost_accuracy():
    fs = 500.0
    roads = draw_road_set(np.random.default_rng(3), 2, duration=8.0, fs=fs,
                          randomisation=EXACT)
    exact = _relative_error(TyreForceRecovery.from_car(THESIS_CAR, 0.0).recover(
        roads.measured, fs), roads.road, fs)
    wrong_mass = QuarterCar(550.0, 50.0, 18000.0, 1500.0, 150000.0)
    for recovery in (TyreForceRecovery.from_car(wrong_mass, 0.0),
                     TyreForceRecovery.from_car(THESIS_CAR, 0.3)):
        error = _relative_error(recovery.recover(roads.measured, fs), roads.road, fs)
        assert np.all(error > 10 * exact)


@pytest.mark.parametrize("leak", [0.0, 0.05, 2.0])
def test_matches_an_independent_scipy_lsim(leak):
    fs = 200.0
    rng = np.random.default_rng(1)
    accels = rng.standard_normal((3, 2, 400))
    accels[..., 0] = 0.0  # lsim starts from rest: so does the recovery
    recovery = TyreForceRecovery((0.004, 0.0003), leak)
    recovered = recovery.recover(accels, fs)
    t = np.arange(400) / fs
    integrator = scipy.signal.lti([1.0], [1.0, 2.0 * leak, leak * leak])
    for i in range(3):
        _, wheel, _ = scipy.signal.lsim(integrator, accels[i, 1], t)
        expected = wheel + 0.004 * accels[i, 0] + 0.0003 * accels[i, 1]
        scale = np.max(np.abs(expected))
        np.testing.assert_allclose(recovered[i], expected, rtol=0, atol=1e-10 * scale)


def test_frequency_response_is_one_on_its_own_car_and_matches_python_control():
    control = pytest.importorskip("control")
    freqs = np.array([0.3, 1.0, 9.0, 40.0])
    exact = TyreForceRecovery.from_car(THESIS_CAR, leak=0.0)
    np.testing.assert_allclose(exact.frequency_response(freqs, THESIS_CAR), 1.0, atol=1e-12)
    plant_car = QuarterCar(520.0, 46.0, 19000.0, 1300.0, 160000.0)
    recovery = TyreForceRecovery((0.0031, 0.00036), leak=0.4)
    recovery_tf = control.tf([[[0.0031], [0.00036, 0.8 * 0.00036, 0.16 * 0.00036 + 1.0]]],
                             [[[1.0], [1.0, 0.8, 0.16]]])
    chain = control.series(control.ss2tf(quarter_car_model(plant_car, "both").to_control()),
                           recovery_tf)
    expected = np.array([complex(chain(2j * np.pi * f)) for f in freqs])
    np.testing.assert_allclose(recovery.frequency_response(freqs, plant_car), expected,
                               rtol=1e-9)


def test_bad_input_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="b = mu/kt must be positive"):
        TyreForceRecovery((0.003, -1.0))
    with pytest.raises(ValueError, match="a = ms/kt must be positive"):
        TyreForceRecovery((np.nan, 0.001))
    with pytest.raises(ValueError, match="two numbers"):
        TyreForceRecovery((0.003,))
    with pytest.raises(ValueError, match="leak must be >= 0"):
        TyreForceRecovery((0.003, 0.0003), leak=-0.1)
    with pytest.raises(ValueError, match=r"\[a, b, leak\]"):
        TyreForceRecovery.from_parameters([1.0, 2.0])
    recovery = TyreForceRecovery.from_car(THESIS_CAR)
    with pytest.raises(ValueError, match="needs both accelerometers"):
        recovery.recover(np.zeros((1, 100)), 500.0)
    with pytest.raises(ValueError, match="finite"):
        recovery.recover(np.full((2, 100), np.nan), 500.0)
    with pytest.raises(ValueError, match="sample rate"):
        recovery.recover(np.zeros((2, 100)), 0.0)
    with pytest.raises(ValueError, match="sensor set 'both'"):
        recovery.frequency_response([1.0], quarter_car_model(THESIS_CAR, "sprung"))


def test_noise_psd_predicts_the_recovered_roads_error_from_white_noise():
    fs, sigma = 500.0, (0.05, 0.02)
    recovery = TyreForceRecovery.from_car(QuarterCar(ms=650.0, mu=70.0, ks=12600.0,
                                                     cs=2250.0, kt=112500.0))
    noise = np.random.default_rng(3).standard_normal((2, 120 * 500)) * np.array(sigma)[:, None]
    road = HighPass().zero_phase(recovery.recover(noise, fs), fs)[5000:-5000]
    f, measured = scipy.signal.welch(road, fs, nperseg=4000)  # 0.125 Hz: the steep low end
    predicted = recovery.noise_psd(f[1:], fs, sigma)
    for low, high in ((1.5, 3.0), (3.0, 20.0), (20.0, 200.0)):
        band = (f[1:] >= low) & (f[1:] < high)
        assert np.sum(measured[1:][band]) == pytest.approx(np.sum(predicted[band]), rel=0.1)
    # below ~2 Hz the double-integrated unsprung noise dominates, above it a^2 sigma_s^2
    sprung_only = recovery.noise_psd([2.0, 10.0], fs, (0.05, 0.0))
    np.testing.assert_allclose(sprung_only, 2 * (recovery.a * 0.05) ** 2 / fs, rtol=1e-12)
    both = recovery.noise_psd([1.0, 10.0], fs, sigma)
    assert both[0] > 2 * sprung_only[0] and both[1] < 1.05 * sprung_only[1]
    with pytest.raises(ValueError, match="noise_std"):
        recovery.noise_psd([1.0], fs, -0.1)
    with pytest.raises(ValueError, match="fs/2"):
        recovery.noise_psd([300.0], fs, 0.05)
