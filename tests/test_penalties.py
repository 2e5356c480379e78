import control
import numpy as np
import pytest

from road_env import (
    THESIS_CAR,
    UNSTABLE_PENALTY,
    FrequencyDomainPenalty,
    HighPass,
    Randomisation,
    TimeDomainPenalty,
    draw_road_set,
    interleaved,
    quarter_car_model,
)
from road_env.lti import GRANULE

BACKENDS = [pytest.param("compiled", marks=pytest.mark.skipif(
    not interleaved.AVAILABLE, reason="road_env._recursion not built")), "numpy"]


def plain_error(penalty, g, h):
    """hp(recovered) - hp(true) the slow way (forced_response, then sosfiltfilt), and the
    peak of hp(recovered)."""
    rs = penalty.road_set
    system = penalty.observer(g, h).to_control()
    recovered = np.stack([control.forced_response(system, rs.time, m, squeeze=False).outputs[0]
                          for m in rs.measured])
    hp = penalty.highpass
    recovered_hp = hp.zero_phase(recovered, rs.fs)
    return recovered_hp - hp.zero_phase(rs.road, rs.fs), np.max(np.abs(recovered_hp))


def plain_penalty(penalty, g, h):
    """The definition, computed the slow way: forced_response, then sosfiltfilt."""
    rs = penalty.road_set
    error, _ = plain_error(penalty, g, h)
    true = penalty.highpass.zero_phase(rs.road, rs.fs)
    w = penalty.window
    return np.sum(error[:, w] ** 2, axis=-1) / np.sum(true[:, w] ** 2, axis=-1)


@pytest.fixture(scope="module")
def road_set():
    # 12.1 s at 200 Hz: 2420 samples, not a whole number of blocks.
    return draw_road_set(np.random.default_rng(7), 4, duration=12.1, fs=200.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("g", "h"), [(1.0, [10.0, 0.1]), (2.0, [1.0, 0.01]), (0.5, [0.0, 20.0]),
                                      (3.0, [0.3, 0.0])])
def test_fast_penalty_equals_the_plain_computation(road_set, g, h, backend):
    penalty = TimeDomainPenalty(road_set, THESIS_CAR, backend=backend)
    assert penalty.backend == backend
    assert penalty.road_set.n_samples == 2420 - 2420 % GRANULE == 2304
    result = penalty.evaluate(g, h)
    expected = plain_penalty(penalty, g, h)
    np.testing.assert_allclose(result.per_road, expected, rtol=1e-9)
    assert result.penalty == pytest.approx(np.mean(expected), rel=1e-9)
    assert result.relative_rms == pytest.approx(np.mean(np.sqrt(expected)), rel=1e-9)
    assert result.stable and result.stability_margin > 0
    error = penalty.error(g, h)
    np.testing.assert_allclose(np.sum(error[:, penalty.window] ** 2, axis=-1)
                               / penalty.true_power, expected, rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("sensors", "n_roads", "fs", "gains"),
                         [("sprung", 11, 100.0, (1.5, [4.0])),
                          ("unsprung", 3, 1000.0, (0.7, [0.5])),
                          ("both", 9, 250.0, (0.2, [30.0, 0.3]))])
def test_error_signal_matches_forced_response(backend, sensors, n_roads, fs, gains):
    # Road counts that leave the compiled path's last group of eight part empty.
    rs = draw_road_set(np.random.default_rng(n_roads), n_roads, duration=6.0, fs=fs,
                       sensors=sensors)
    penalty = TimeDomainPenalty(rs, THESIS_CAR, backend=backend, transient_s=1.0)
    expected, peak = plain_error(penalty, *gains)
    np.testing.assert_allclose(penalty.error(*gains), expected, rtol=0, atol=1e-9 * peak)
    # The numpy block recursion loses about two digits more on the high-pass when its
    # poles sit this near z = 1 (0.5 Hz at 1 kHz): 1e-9 relative on a small penalty.
    rtol = 1e-9 if backend == "compiled" else 1e-8
    np.testing.assert_allclose(penalty.evaluate(*gains).per_road,
                               plain_penalty(penalty, *gains), rtol=rtol)


@pytest.mark.skipif(not interleaved.AVAILABLE, reason="road_env._recursion not built")
def test_backends_agree_and_auto_takes_the_compiled_one(road_set):
    auto = TimeDomainPenalty(road_set, THESIS_CAR)
    numpy_path = TimeDomainPenalty(road_set, THESIS_CAR, backend="numpy")
    assert auto.backend == "compiled"
    for gains in [(1.0, [10.0, 0.1]), (0.05, [900.0, 0.0]), (19.0, [0.01, 5.0])]:
        np.testing.assert_allclose(auto.evaluate(*gains).per_road,
                                   numpy_path.evaluate(*gains).per_road, rtol=1e-9)


def test_unknown_or_unavailable_backend_is_refused(road_set, monkeypatch):
    with pytest.raises(ValueError, match="backend must be"):
        TimeDomainPenalty(road_set, THESIS_CAR, backend="fortran")
    monkeypatch.setattr(interleaved, "AVAILABLE", False)
    with pytest.raises(RuntimeError, match="not built"):
        TimeDomainPenalty(road_set, THESIS_CAR, backend="compiled")
    assert TimeDomainPenalty(road_set, THESIS_CAR).backend == "numpy"


def test_settings_are_used(road_set):
    a = TimeDomainPenalty(road_set, THESIS_CAR)
    b = TimeDomainPenalty(road_set, THESIS_CAR, highpass=HighPass(cutoff_hz=1.0, order=2),
                          transient_s=3.0, tail_s=1.0)
    assert b.window == slice(600, b.road_set.n_samples - 200)
    assert a(1.0, [10.0, 0.1]) != b(1.0, [10.0, 0.1])
    np.testing.assert_allclose(b.evaluate(1.0, [10.0, 0.1]).per_road,
                               plain_penalty(b, 1.0, [10.0, 0.1]), rtol=1e-9)


def test_unstable_gains_give_a_large_finite_penalty_and_a_flag(road_set):
    penalty = TimeDomainPenalty(road_set, THESIS_CAR)
    result = penalty.evaluate(1.0, [-1.0, -0.01])
    assert not result.stable and result.stability_margin < 0
    assert result.penalty == UNSTABLE_PENALTY and np.all(np.isfinite(result.per_road))
    assert penalty.batch([[1.0, -1.0, -0.01]])[0] == UNSTABLE_PENALTY


def test_batch_equals_one_at_a_time(road_set):
    penalty = TimeDomainPenalty(road_set, THESIS_CAR)
    gains = np.array([[1.0, 10.0, 0.1], [2.0, 1.0, 0.01], [0.2, 3.0, 1.0]])
    np.testing.assert_array_equal(penalty.batch(gains),
                                  [penalty(row[0], row[1:]) for row in gains])
    with pytest.raises(ValueError, match=r"shape \(n_candidates, 3\)"):
        penalty.batch(np.ones((2, 2)))


def test_window_too_long_is_refused(road_set):
    with pytest.raises(ValueError, match="leave no samples"):
        TimeDomainPenalty(road_set, THESIS_CAR, transient_s=10.0, tail_s=3.0)


def test_without_mismatch_and_noise_larger_gain_always_wins():
    spec = Randomisation(parameter_spread=0.0, noise_std=0.0)
    rs = draw_road_set(np.random.default_rng(7), 4, duration=12.1, fs=200.0,
                       sensors="unsprung", randomisation=spec)
    penalty = TimeDomainPenalty(rs, THESIS_CAR)
    values = [penalty(1.0, [h]) for h in (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)]
    assert np.all(np.diff(values) < 0), values


def test_with_mismatch_and_noise_the_best_gain_is_interior():
    rs = draw_road_set(np.random.default_rng(7), 4, duration=12.1, fs=200.0, sensors="sprung")
    penalty = TimeDomainPenalty(rs, THESIS_CAR)
    grid = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
    values = [penalty(1.0, [h]) for h in grid]
    best = int(np.argmin(values))
    assert 0 < best < len(grid) - 1, values


def test_frequency_penalty_known_answer():
    model = quarter_car_model(THESIS_CAR, "both")
    h = np.array([1.0, 0.01])
    f = np.array([1.0, 3.0, 10.0])
    p = np.array([(model.C @ np.linalg.solve(2j * np.pi * fi * np.eye(4) - model.A, model.B)
                   + model.D)[:, 0] for fi in f])
    t = (p @ h) / (2j * np.pi * f + 2.0 + p @ h)
    with_phase = FrequencyDomainPenalty(THESIS_CAR, "both")
    magnitude = FrequencyDomainPenalty(THESIS_CAR, "both", use_phase=False)
    assert with_phase(2.0, h) == pytest.approx(np.sum(np.abs(1 - t) ** 2), rel=1e-10)
    assert magnitude(2.0, h) == pytest.approx(np.sum((1 - np.abs(t)) ** 2), rel=1e-10)
    assert magnitude(2.0, h) <= with_phase(2.0, h)
    # Perfect recovery in the limit of large gains on the unsprung accelerometer.
    assert FrequencyDomainPenalty(THESIS_CAR, "unsprung")(1.0, [1e3]) < 1e-3


def test_frequency_penalty_unstable_and_bad_input():
    assert FrequencyDomainPenalty(THESIS_CAR, "sprung")(1.0, [-2.0]) == UNSTABLE_PENALTY
    with pytest.raises(ValueError, match="frequencies_hz"):
        FrequencyDomainPenalty(THESIS_CAR, frequencies_hz=(1.0, -3.0))
    mismatch = FrequencyDomainPenalty(THESIS_CAR, "unsprung", plant_car=THESIS_CAR.scaled(1.0))
    assert mismatch(1.0, [5.0]) == pytest.approx(
        FrequencyDomainPenalty(THESIS_CAR, "unsprung")(1.0, [5.0]))
