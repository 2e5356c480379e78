
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from road_env import interleaved
from road_env.interleaved import (
    LANES,
    MAX_STATES,
    deinterleave,
    deinterleave_states,
    interleave,
    interleave_states,
)
from road_env.lti import DiscreteSystem

compiled = pytest.mark.skipif(not interleaved.AVAILABLE, reason="road_env._recursion not built")


def random_system(rng, n, radius=0.98):
    a = rng.standard_normal((n, n))
    a *= radius / np.max(np.abs(np.linalg.eigvals(a)))
    return DiscreteSystem(a, rng.standard_normal(n), rng.standard_normal((1, n)),
                          rng.standard_normal(1))


def explicit_loop(system, q, x0, reverse=False):
    """The recursion one row and one sample at a time: the definition."""
    y = np.empty_like(q)
    end = np.empty_like(x0)
    for row in range(q.shape[0]):
        x = x0[row].copy()
        order = range(q.shape[1] - 1, -1, -1) if reverse else range(q.shape[1])
        for k in order:
            y[row, k] = system.C[0] @ x + system.D[0] * q[row, k]
            x = system.A @ x + system.B * q[row, k]
        end[row] = x
    return y, end



@pytest.mark.parametrize("n_rows", [1, 7, 8, 9, 17])
def test_interleave_round_trip_and_padding(n_rows):
    rng = np.random.default_rng(n_rows)
    signals = rng.standard_normal((n_rows, 13))
    lanes = interleave(signals)
    assert lanes.shape == (-(-n_rows // LANES), 13, LANES) and lanes.flags.c_contiguous
    last = n_rows - 1
    np.testing.assert_array_equal(lanes[last // LANES, :, last % LANES], signals[last])
    np.testing.assert_array_equal(lanes[-1, :, last % LANES + 1:], 0.0)  # padding rows
    np.testing.assert_array_equal(deinterleave(lanes, n_rows), signals)
    several = interleave(np.stack([signals, 2 * signals]))
    assert several.shape == (lanes.shape[0], 13, 2, LANES)
    np.testing.assert_array_equal(several[:, :, 1], 2 * lanes)
    states = rng.standard_normal((n_rows, 3))
    np.testing.assert_array_equal(deinterleave_states(interleave_states(states), n_rows),
                                  states)


def test_interleave_refuses_bad_shapes():
    with pytest.raises(ValueError, match="signals must be"):
        interleave(np.zeros(5))
    with pytest.raises(ValueError, match="do not hold"):
        deinterleave(np.zeros((1, 4, LANES)), 9)
    with pytest.raises(ValueError, match="do not hold"):
        deinterleave_states(np.zeros((1, 3, LANES)), 9)


@compiled
@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("n", range(1, MAX_STATES + 1))
def test_run_equals_the_explicit_loop(n, reverse):
    rng = np.random.default_rng(n + 100 * reverse)
    system = random_system(rng, n)
    n_rows, n_samples = 11, 300
    q = rng.standard_normal((n_rows, n_samples))
    x0 = rng.standard_normal((n_rows, n))
    expected, expected_end = explicit_loop(system, q, x0, reverse)
    lanes = interleave(q)
    y = np.empty_like(lanes)
    state = interleave_states(x0)
    interleaved.run(system, lanes, state, y, reverse=reverse)
    peak = np.max(np.abs(expected))
    np.testing.assert_allclose(deinterleave(y, n_rows), expected, rtol=0, atol=1e-12 * peak)
    np.testing.assert_allclose(deinterleave_states(state, n_rows), expected_end, rtol=0,
                               atol=1e-12 * np.max(np.abs(expected_end)))


@compiled
def test_run_equals_the_block_recursion_on_a_long_signal():
    rng = np.random.default_rng(5)
    system = random_system(rng, 5, radius=0.999)
    q = rng.standard_normal((8, 30_000))
    expected, end = system.simulate(q)
    lanes = interleave(q)
    state = np.zeros((1, 5, LANES))
    interleaved.run(system, lanes, state, lanes)  # in place: y is u
    np.testing.assert_allclose(deinterleave(lanes, 8), expected[:, 0], rtol=0,
                               atol=1e-11 * np.max(np.abs(expected)))
    np.testing.assert_allclose(deinterleave_states(state, 8), end, rtol=0,
                               atol=1e-11 * np.max(np.abs(end)))


@compiled
def test_weights_mix_the_inputs():
    rng = np.random.default_rng(6)
    system = random_system(rng, 4)
    u = rng.standard_normal((3, 10, 50))
    weights = np.array([2.0, -0.5, 0.25])
    expected, _ = explicit_loop(system, np.tensordot(weights, u, axes=1), np.zeros((10, 4)))
    y = np.empty((2, 50, LANES))
    interleaved.run(system, interleave(u), np.zeros((2, 4, LANES)), y, weights=weights)
    np.testing.assert_allclose(deinterleave(y, 10), expected, rtol=1e-12, atol=1e-12)


@compiled
@pytest.mark.parametrize("reverse", [False, True])
def test_subtractions_and_the_sum_of_squares(reverse):
    rng = np.random.default_rng(7)
    system = random_system(rng, 3)
    n_rows, n_samples = 10, 200
    q = rng.standard_normal((n_rows, n_samples))
    offset = rng.standard_normal((n_rows, n_samples))
    profile = rng.standard_normal(n_samples)
    scale = rng.standard_normal(n_rows)
    plain, _ = explicit_loop(system, q, np.zeros((n_rows, 3)), reverse)
    expected = plain - offset - np.outer(scale, profile)
    y = np.empty((2, n_samples, LANES))
    squares = np.full((2, LANES), np.nan)
    padded_scale = np.zeros(2 * LANES)
    padded_scale[:n_rows] = scale
    interleaved.run(system, interleave(q), np.zeros((2, 3, LANES)), y, reverse=reverse,
                    subtract=interleave(offset), profile=profile,
                    scale=padded_scale.reshape(2, LANES), squares=squares, window=(30, 170))
    np.testing.assert_allclose(deinterleave(y, n_rows), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(squares.reshape(-1)[:n_rows],
                               np.sum(expected[:, 30:170] ** 2, axis=1), rtol=1e-12)
    np.testing.assert_array_equal(squares.reshape(-1)[n_rows:], 0.0)  # padding rows


@compiled
@settings(max_examples=25, deadline=None)
@given(cut=st.integers(0, 400), reverse=st.booleans())
def test_chunks_continue_exactly(cut, reverse):
    rng = np.random.default_rng(8)
    system = random_system(rng, 5)
    lanes = interleave(rng.standard_normal((8, 400)))
    whole = np.empty_like(lanes)
    state = np.zeros((1, 5, LANES))
    interleaved.run(system, lanes, state, whole, reverse=reverse)
    parts = (lanes[:, cut:], lanes[:, :cut]) if reverse else (lanes[:, :cut], lanes[:, cut:])
    chunked_state = np.zeros((1, 5, LANES))
    outputs = []
    for part in parts:
        out = np.empty_like(part)
        interleaved.run(system, np.ascontiguousarray(part), chunked_state, out, reverse=reverse)
        outputs.append(out)
    chunked = np.concatenate(outputs[::-1] if reverse else outputs, axis=1)
    np.testing.assert_array_equal(chunked, whole)
    np.testing.assert_array_equal(chunked_state, state)


@compiled
def test_bad_input_is_refused_with_the_argument_named():
    rng = np.random.default_rng(9)
    system = random_system(rng, 3)
    u = np.zeros((1, 20, LANES))
    y = np.empty_like(u)
    state = np.zeros((1, 3, LANES))
    cases = [
        (dict(state=np.zeros((1, 2, LANES))), "state must be"),
        (dict(y=np.empty((1, 19, LANES))), "y holds"),
        (dict(u=u.astype(np.float32)), "u must hold float64"),
        (dict(y=np.empty((1, 40, LANES))[:, ::2]), "y must be a C-contiguous writable"),
        (dict(squares=np.empty((1, LANES)), window=(5, 21)), "window"),
        (dict(profile=np.zeros(20)), "profile and scale go together"),
        (dict(subtract=np.zeros((1, 20, 4))), "subtract holds"),
    ]
    for changes, message in cases:
        args = dict(u=u, state=state, y=y) | changes
        extra = {k: v for k, v in args.items() if k not in ("u", "state", "y")}
        with pytest.raises(ValueError, match=message):
            interleaved.run(system, args["u"], args["state"], args["y"], **extra)
    readonly = y.copy()
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match="y must be a C-contiguous writable"):
        interleaved.run(system, u, state, readonly)
    two = interleave(np.zeros((2, 8, 20)))
    with pytest.raises(ValueError, match="y may be u only with one input"):
        interleaved.run(system, two, state, two.reshape(-1)[:20 * LANES].reshape(1, 20, LANES),
                        weights=np.ones(2))
    with pytest.raises(ValueError, match="1 to 12 are compiled"):
        interleaved.run(random_system(rng, 13), u, np.zeros((1, 13, LANES)), y)
    with pytest.raises(ValueError, match="one output"):
        interleaved.run(DiscreteSystem(np.eye(2) * 0.5, [1, 0], np.eye(2), [0, 0]), u,
                        np.zeros((1, 2, LANES)), y)


def test_unbuilt_extension_gives_a_clear_error(monkeypatch):
    monkeypatch.setattr(interleaved, "_recursion", None)
    with pytest.raises(RuntimeError, match="not built"):
        interleaved.run(random_system(np.random.default_rng(0), 2), np.zeros((1, 4, LANES)),
                        np.zeros((1, 2, LANES)), np.zeros((1, 4, LANES)))
