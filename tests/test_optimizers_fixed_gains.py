"""Fixed gains (a sub-box of the free ones) and the frequency-domain training penalty:
the source's own protocol, ``--penalty frequency --fix G=2``."""

import numpy as np
import pytest
from optimizer_helpers import SMALL

import road_env
from optimizers.compare import main
from optimizers.problem import SubBox, TestScorer, build_problem
from optimizers.registry import registry

SOURCE = SMALL.with_(sensors="sprung", penalty_kind="frequency", fixed=(("G", 2.0),))


def test_sub_box_maps_the_free_gains_into_the_full_ones():
    box = SubBox(road_env.GainBounds("both"), (("H_sprung", 5.0),))
    assert box.dimension == 2 and box.names == ("G", "H_unsprung")
    gains = box.to_physical(np.array([[-1.0, 1.0], [0.0, 0.0]]))
    np.testing.assert_allclose(gains[:, 1], 5.0)
    np.testing.assert_allclose(gains[0, [0, 2]], [0.01, 1e5])
    np.testing.assert_allclose(box.to_unit(gains), [[-1.0, 1.0], [0.0, 0.0]], atol=1e-12)
    assert box.contains(gains[1]) and not box.contains(np.array([1.0, 6.0, 1.0]))


@pytest.mark.parametrize("name", ["nelder-mead", "ga+nelder-mead", "ga", "random"])
def test_a_fixed_gain_stays_fixed_and_the_frequency_penalty_trains(name):
    problem = build_problem(SOURCE)
    assert problem.dimension == 1
    result = registry.create(name).optimize(problem, 40, seed=0)
    assert result.gains.shape == (2,) and result.gains[0] == 2.0
    frequency = road_env.FrequencyDomainPenalty(road_env.THESIS_CAR, "sprung")
    assert result.penalty == pytest.approx(frequency(2.0, result.gains[1:]), rel=1e-12)
    # It trains: far below the penalty of the box's centre H (31.6) with the same G.
    assert result.penalty < 1e-3 * frequency(2.0, np.array([31.6]))
    assert np.all(problem.points.shape == (40, 1))


def test_the_time_domain_scorer_scores_the_full_gains():
    result = registry.create("nelder-mead").optimize(build_problem(SOURCE), 30, seed=0)
    score = TestScorer(SOURCE).score(result.gains)
    time_domain = road_env.TimeDomainPenalty(SOURCE.test_roads(), road_env.THESIS_CAR)
    assert score.penalty == time_domain.evaluate(2.0, result.gains[1:]).penalty


@pytest.mark.parametrize(("argv", "message"), [
    (["--fix", "G"], "--fix takes NAME=VALUE"),
    (["--fix", "G=-1"], "--fix takes NAME=VALUE"),
    (["--fix", "Q=2"], "--fix: unknown gain 'Q'; the gains are G, H_sprung"),
    (["--fix", "G=1e9"], "--fix: G=1000000000.0 must be a number in the box"),
    (["--fix", "G=2", "--fix", "H_sprung=3"], "every gain (G, H_sprung) is fixed"),
    (["--fix", "G=2", "--fix", "G=3"], "fixed twice"),
    (["--penalty", "bode"], "invalid choice: 'bode'"),
    (["--penalty", "frequency", "--optimizers", "rl"], "--penalty frequency: the policy"),
    (["--fix", "G=2", "--optimizers", "schedule"], "--fix: the policy optimiser(s) schedule"),
])
def test_bad_fix_and_penalty_flags_are_refused(argv, message, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", *argv])
    assert message in capsys.readouterr().err


def test_cmaes_refuses_one_free_gain_and_compare_says_so(capsys):
    with pytest.raises(ValueError, match="cmaes needs at least 2 free gains"):
        registry.create("cmaes").optimize(build_problem(SOURCE), 10, seed=0)
    with pytest.raises(SystemExit):
        main(["--quick", "--fix", "G=2", "--optimizers", "cmaes"])
    assert "--fix: cmaes cannot search 1 free gain(s)" in capsys.readouterr().err
