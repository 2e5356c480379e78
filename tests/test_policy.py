"""Numpy policies equal the torch networks they were exported from."""

import numpy as np
import pytest

from road_env.features import FeatureSpec
from road_env.gains import GainBounds
from road_env.policy import DenseLayer, MLPPolicy

torch = pytest.importorskip("torch")

TORCH_ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}


def export(sequential: "torch.nn.Sequential") -> list[DenseLayer]:
    """What an exporter does: Linear layers and the activation that follows each."""
    layers, modules = [], list(sequential)
    for i, module in enumerate(modules):
        if isinstance(module, torch.nn.Linear):
            follower = modules[i + 1] if i + 1 < len(modules) else None
            activation = next((name for name, cls in TORCH_ACTIVATIONS.items()
                               if isinstance(follower, cls)), "identity")
            layers.append(DenseLayer(module.weight.detach().double().numpy().tolist(),
                                     module.bias.detach().double().numpy().tolist(),
                                     activation))
    return layers


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("output", ["clip", "tanh"])
def test_numpy_evaluation_equals_torch(dtype, output):
    torch.manual_seed(0)
    spec, bounds = FeatureSpec(), GainBounds("both")
    n_in = spec.size(2, bounds.dimension)
    net = torch.nn.Sequential(torch.nn.Linear(n_in, 16), torch.nn.Tanh(),
                              torch.nn.Linear(16, 12), torch.nn.ReLU(),
                              torch.nn.Linear(12, bounds.dimension)).to(dtype)
    with torch.no_grad():
        net[-1].weight.mul_(10.0)  # outputs past the unit box, so the clip matters
    rng = np.random.default_rng(3)
    mean, std = rng.normal(0, 0.5, n_in), rng.uniform(0.2, 2.0, n_in)
    policy = MLPPolicy(spec, bounds, tuple(export(net)), mean, std, window_s=1.0,
                       output=output, input_clip=5.0)
    policy = MLPPolicy.from_dict(policy.to_dict())  # through the file format
    features = rng.normal(0, 3.0, (64, n_in))
    with torch.no_grad():
        z = torch.clamp((torch.as_tensor(features, dtype=dtype)
                         - torch.as_tensor(mean, dtype=dtype))
                        / torch.as_tensor(std, dtype=dtype), -5.0, 5.0)
        raw = net(z)
        expected = torch.tanh(raw) if output == "tanh" else torch.clamp(raw, -1.0, 1.0)
    actual = policy.unit_action(features)
    # float64 agrees to rounding; a float32 network to float32 rounding.
    tolerance = 1e-12 if dtype == torch.float64 else 1e-6
    np.testing.assert_allclose(actual, expected.double().numpy(), rtol=0, atol=tolerance)
    assert np.all(np.abs(actual) <= 1.0)
    if output == "clip":
        assert np.any(np.abs(actual) == 1.0)  # the clip is exercised
    gains = policy.gains(features[0])
    np.testing.assert_allclose(gains, bounds.to_physical(actual[0]))
    assert bounds.contains(gains)


def test_wrong_feature_length_is_refused():
    spec, bounds = FeatureSpec(), GainBounds("sprung")
    n_in = spec.size(1, 2)
    policy = MLPPolicy(spec, bounds, (DenseLayer(np.zeros((2, n_in)), np.zeros(2)),),
                       np.zeros(n_in), np.ones(n_in), 1.0)
    assert policy.unit_action(np.ones(n_in)).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match=f"takes {n_in} features"):
        policy.unit_action(np.ones(n_in + 1))
    with pytest.raises(ValueError, match="input_std positive"):
        MLPPolicy(spec, bounds, policy.layers, np.zeros(n_in), np.zeros(n_in), 1.0)


def test_a_policy_about_base_gains_round_trips_and_old_files_mean_no_offset():
    bounds = GainBounds("sprung")
    spec = FeatureSpec()
    n = spec.size(1, bounds.dimension)
    layer = DenseLayer(np.full((2, n), 0.1), np.array([3.0, -3.0]), "identity")
    plain = MLPPolicy(spec, bounds, (layer,), np.zeros(n), np.ones(n), 1.0)
    about = MLPPolicy(spec, bounds, (layer,), np.zeros(n), np.ones(n), 1.0,
                      output_offset=[0.2, -0.4], output_scale=0.5)
    features = np.zeros(n)
    np.testing.assert_allclose(plain.unit_action(features), [1.0, -1.0])  # clipped
    np.testing.assert_allclose(about.unit_action(features), [0.7, -0.9])  # 0.2 + 0.5, ...
    again = MLPPolicy.from_dict(about.to_dict())
    np.testing.assert_array_equal(again.unit_action(features), about.unit_action(features))
    assert "output_offset" not in plain.to_dict()  # files as before for a plain policy
    with pytest.raises(ValueError, match="output_offset"):
        MLPPolicy(spec, bounds, (layer,), np.zeros(n), np.ones(n), 1.0, output_offset=[2, 0])
    data = about.to_dict() | {"output_scale": -1.0}
    with pytest.raises(ValueError, match=r"policy\.output_scale"):
        MLPPolicy.from_dict(data)


def selection_policy(k: int = 4, seed: int = 0) -> tuple[MLPPolicy, "torch.nn.Sequential"]:
    torch.manual_seed(seed)
    spec, bounds = FeatureSpec(), GainBounds("sprung")
    n_in = spec.size(1, bounds.dimension)
    net = torch.nn.Sequential(torch.nn.Linear(n_in, 8), torch.nn.Tanh(),
                              torch.nn.Linear(8, k)).double()
    choices = np.random.default_rng(seed).uniform(-1, 1, (k, bounds.dimension))
    policy = MLPPolicy(spec, bounds, tuple(export(net)), np.zeros(n_in), np.ones(n_in),
                       window_s=1.0, output="select", choices=choices)
    return policy, net


def test_a_selection_policy_takes_the_most_likely_choice_through_the_file_format():
    """output="select": the row of choices whose score is largest, as a categorical
    actor's deterministic action (the argmax of its logits)."""
    policy, net = selection_policy()
    policy = MLPPolicy.from_dict(policy.to_dict())
    features = np.random.default_rng(1).normal(0, 3.0, (64, policy.n_inputs))
    with torch.no_grad():
        index = torch.argmax(net(torch.as_tensor(features)), dim=1).numpy()
    np.testing.assert_array_equal(policy.unit_action(features), policy.choices[index])
    assert len(set(index.tolist())) > 1  # the features do change the choice
    np.testing.assert_array_equal(policy.gains(features[0]),
                                  policy.bounds.to_physical(policy.choices[index[0]]))


@pytest.mark.parametrize("change, match", [
    ({"choices": None}, "choices go with output='select'"),
    ({"output": "clip"}, "choices go with output='select'"),
    ({"choices": np.zeros((3, 2))}, "the 3 choices need one each"),
    ({"choices": np.full((4, 2), 1.5)}, r"numbers in \[-1, 1\]"),
    ({"choices": np.zeros((4, 3))}, "rows of 2 numbers"),
    ({"output_scale": 0.5}, "no output_offset or output_scale")])
def test_a_bad_selection_policy_is_refused(change, match):
    policy, _ = selection_policy()
    fields = {"features": policy.features, "bounds": policy.bounds, "layers": policy.layers,
              "input_mean": policy.input_mean, "input_std": policy.input_std,
              "window_s": 1.0, "output": "select", "choices": policy.choices} | change
    with pytest.raises(ValueError, match=match):
        MLPPolicy(**fields)
    data = policy.to_dict()
    data["choices"] = [[0.0, 2.0]] * 4
    with pytest.raises(ValueError, match="policy"):
        MLPPolicy.from_dict(data)
