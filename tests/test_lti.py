import itertools

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from road_env import interleaved
from road_env.lti import BLOCK, DiscreteSystem, FOHSystem, foh_discretise, free_response


def random_stable_system(rng, n, p):
    a = rng.standard_normal((n, n))
    a = a - (np.max(np.linalg.eigvals(a).real) + rng.uniform(0.2, 3.0)) * np.eye(n)
    return a, rng.standard_normal(n), rng.standard_normal((p, n)), rng.standard_normal(p)


#: Both recursions: "auto" is the compiled one for single-output systems where it was built.
METHODS = [pytest.param("auto", marks=pytest.mark.skipif(
    not interleaved.AVAILABLE, reason="road_env._recursion not built")), "blocks"]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n_samples", [2, 3, BLOCK - 1, BLOCK, BLOCK + 1, 1000, 4321])
def test_foh_system_matches_forced_response(seed, n_samples, method):
    rng = np.random.default_rng(seed)
    n, p = 1 + seed, 1 + seed % 3
    a, b, c, d = random_stable_system(rng, n, p)
    dt = rng.choice([1e-3, 5e-3, 2e-2])
    t = np.arange(n_samples) * dt
    u = rng.standard_normal(n_samples)
    x0 = rng.standard_normal(n)
    reference = control.forced_response(control.ss(a, b[:, None], c, d[:, None]), t, u,
                                        X0=x0, squeeze=False).outputs
    ours = FOHSystem(a, b, c, d, dt).simulate(u, x0=x0, method=method)
    assert ours.shape == (p, n_samples)
    assert np.max(np.abs(ours - reference)) <= 1e-9 * np.max(np.abs(reference))


def test_single_sample_is_the_output_equation():
    rng = np.random.default_rng(9)
    a, b, c, d = random_stable_system(rng, 3, 2)
    x0 = rng.standard_normal(3)
    np.testing.assert_allclose(FOHSystem(a, b, c, d, 0.01).simulate([0.3], x0=x0)[:, 0],
                               c @ x0 + d * 0.3, rtol=1e-13)


def test_foh_matrices_are_those_of_forced_response():
    rng = np.random.default_rng(0)
    a, b, _, _ = random_stable_system(rng, 4, 1)
    disc = foh_discretise(a, b, 0.01)
    # One step from rest with u = [1, 0]: x1 = Bd0; with u = [0, 1]: x1 = Bd1.
    sys = control.ss(a, b[:, None], np.eye(4), np.zeros((4, 1)))
    x1_a = control.forced_response(sys, [0, 0.01], [1.0, 0.0]).states[:, 1]
    x1_b = control.forced_response(sys, [0, 0.01], [0.0, 1.0]).states[:, 1]
    np.testing.assert_allclose(disc.Bd0[:, 0], x1_a, rtol=1e-13)
    np.testing.assert_allclose(disc.Bd1[:, 0], x1_b, rtol=1e-13)
    with pytest.raises(ValueError, match="dt"):
        foh_discretise(a, b, 0.0)


def test_batch_of_signals_equals_one_at_a_time():
    rng = np.random.default_rng(5)
    a, b, c, d = random_stable_system(rng, 3, 2)
    sim = FOHSystem(a, b, c, d, 0.01)
    u = rng.standard_normal((2, 3, 250))
    batch = sim.simulate(u)
    assert batch.shape == (2, 3, 2, 250)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(batch[i, j], sim.simulate(u[i, j]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=700), max_size=8))
def test_chunked_simulation_equals_one_pass(cuts, method):
    rng = np.random.default_rng(1)
    a, b, c, d = random_stable_system(rng, 5, 1)
    system = DiscreteSystem(*[np.asarray(m) for m in foh_like(a, b, c, d)])
    u = rng.standard_normal(700)
    whole, end = system.simulate(u, method=method)
    edges = sorted({0, 700, *cuts})
    state, pieces = None, []
    for lo, hi in itertools.pairwise(edges):
        y, state = system.simulate(u[lo:hi], state, method=method)
        pieces.append(y)
    np.testing.assert_allclose(np.concatenate(pieces, axis=-1), whole, rtol=0, atol=1e-12)
    np.testing.assert_allclose(state, end, rtol=0, atol=1e-12)


def foh_like(a, b, c, d):
    disc = foh_discretise(a, b, 0.01)
    return disc.Ad, disc.Ad @ disc.Bd1[:, 0] + disc.Bd0[:, 0], c, c @ disc.Bd1[:, 0] + d


def test_discrete_system_against_explicit_loop():
    rng = np.random.default_rng(2)
    a, b, c, d = foh_like(*random_stable_system(rng, 4, 2))
    u = rng.standard_normal(97)
    x = rng.standard_normal(4)
    expected = np.empty((2, 97))
    state = x.copy()
    for k in range(97):
        expected[:, k] = c @ state + d * u[k]
        state = a @ state + b * u[k]
    y, end = DiscreteSystem(a, b, c, d).simulate(u, x)
    np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(end, state, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n_samples", [1, 2, BLOCK - 1, BLOCK, BLOCK + 1, 3 * BLOCK + 5, 5000])
def test_free_response_against_explicit_loop(n_samples):
    rng = np.random.default_rng(n_samples)
    a, b, c, d = foh_like(*random_stable_system(rng, 6, 1))
    x0 = rng.standard_normal(6)
    expected = np.empty(n_samples)
    state = x0.copy()
    for k in range(n_samples):
        expected[k] = c[0] @ state
        state = a @ state
    got = free_response(DiscreteSystem(a, b, c, d), x0, n_samples)
    assert got.shape == (n_samples,)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))


def test_from_sos_and_series_connection_match_sosfilt():
    sos = scipy.signal.butter(4, 0.7, btype="highpass", fs=200.0, output="sos")
    other = scipy.signal.butter(2, 20.0, fs=200.0, output="sos")
    u = np.random.default_rng(3).standard_normal(2000)
    hp = DiscreteSystem.from_sos(sos)
    np.testing.assert_allclose(hp.simulate(u)[0][0], scipy.signal.sosfilt(sos, u), atol=1e-12)
    chain = hp.then(DiscreteSystem.from_sos(other))
    np.testing.assert_allclose(chain.simulate(u)[0][0],
                               scipy.signal.sosfilt(np.vstack([sos, other]), u), atol=1e-12)


def test_steady_state_is_sosfilt_zi():
    sos = scipy.signal.butter(4, 0.5, btype="highpass", fs=500.0, output="sos")
    system = DiscreteSystem.from_sos(sos)
    u = np.full(300, 0.7)
    y, end = system.simulate(u, system.steady_state(0.7))
    # A high-pass at rest on a constant stays at rest (to rounding in the block products).
    # Rounding in the powers of A near z = 1 accumulates to some 1e-11 over 300 samples
    # here (sosfilt: 1e-12); far below the 1e-9 the simulations promise.
    np.testing.assert_allclose(y, 0.0, atol=1e-10)
    np.testing.assert_allclose(end, system.steady_state(0.7), rtol=1e-9, atol=1e-10)
    # Transposed-form states stay of the signal's size (no 1 / (1 - pole) blow-up).
    assert np.max(np.abs(system.steady_state(1.0))) < 10
    expected = scipy.signal.sosfilt(sos, u - 0.2, zi=scipy.signal.sosfilt_zi(sos) * 0.5)[0]
    np.testing.assert_allclose(system.simulate(u - 0.2, system.steady_state(0.5))[0][0],
                               expected, atol=1e-10)


def test_switching_systems_between_chunks_through_the_physical_state():
    rng = np.random.default_rng(4)
    a, b, c, d = random_stable_system(rng, 3, 1)
    first, second = FOHSystem(a, b, c, d, 0.01), FOHSystem(a * 1.3, b, c, d, 0.01)
    u = rng.standard_normal(400)
    y1 = first.simulate(u[:150])
    _, xi = first.discrete.simulate(u[:150], first.shifted_state(None, u[0]))
    x150 = first.physical_state(xi, u[150])
    y2 = second.simulate(u[150:], x0=x150)
    # The physical state at sample 150 is the one an uninterrupted first system has there.
    states = control.forced_response(control.ss(a, b[:, None], np.eye(3), np.zeros((3, 1))),
                                     np.arange(151) * 0.01, u[:151]).states[:, -1]
    np.testing.assert_allclose(x150, states, rtol=1e-10, atol=1e-12)
    reference = control.forced_response(control.ss(a * 1.3, b[:, None], c, d[:, None]),
                                        np.arange(250) * 0.01, u[150:], X0=states,
                                        squeeze=False).outputs
    np.testing.assert_allclose(y2, reference, rtol=1e-9, atol=1e-12)
    assert y1.shape == (1, 150)


def test_simulate_method_choice_and_refusals():
    rng = np.random.default_rng(11)
    a, b, c, d = foh_like(*random_stable_system(rng, 3, 1))
    system = DiscreteSystem(a, b, c, d)
    u = rng.standard_normal((2, 3, 100))
    x0 = rng.standard_normal((3, 3))  # broadcast over the leading axis
    blocks = system.simulate(u, x0, method="blocks")
    if interleaved.AVAILABLE:
        compiled = system.simulate(u, x0, method="compiled")
        for ours, theirs in zip(compiled, blocks, strict=True):
            assert ours.shape == theirs.shape
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
        empty, end = system.simulate(np.zeros((2, 0)), method="compiled")
        assert empty.shape == (2, 1, 0) and end.shape == (2, 3)
    with pytest.raises(ValueError, match="method must be"):
        system.simulate(u, method="fortran")
    two_outputs = DiscreteSystem(a, b, np.vstack([c, c]), np.concatenate([d, d]))
    with pytest.raises(ValueError, match="one output"):
        two_outputs.simulate(u, method="compiled")
