"""MPC's identification of the true arm: :class:`optimizers.solvers.mpc.estimation.ArmEnsemble`.

The identified arm is checked against the truths the filter does not compute itself: the
compiled model of a sampled arm (``compile_model``), the true arm's own parameters and its
motion (``advance_states`` on the true plant).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers.solvers.mpc.estimation import ArmEnsemble, arm_parameters, models_of
from ua_env import Uncertainty, advance_states, load_scenario
from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import row_model
from ua_env.rollouts.sampling import draw_plants

PAPER = load_scenario("paper")
#: +-5 % model error on the physical plant, no sensor noise: the measurements are exact.
UNCERTAIN = dataclasses.replace(
    PAPER, plant="physical",
    uncertainty=Uncertainty(masses=0.05, lengths=0.05, com=0.05, inertias=0.05),
)  # fmt: skip
PLAN = [int(c) for c in "22221202211112112112"]
PLANT_FIELDS = ("plant_lengths", "plant_inertias", "plant_coupling")


def true_arm(seed: int):
    """A training draw of ``seed`` (another seed than the ensemble's): (parameters, model)."""
    draw = draw_plants(UNCERTAIN, 1, seed)[0]
    return arm_parameters(draw.plant.arm), compile_model(UNCERTAIN, plant=draw.plant)


def test_a_parameter_row_is_the_compiled_model_of_that_arm():
    """models_of builds the very plant fields compile_model builds for a sampled arm; the
    rest of the row is the controller's nominal model."""
    ensemble = ArmEnsemble(UNCERTAIN, 4, seed=0)
    parameters, expected = true_arm(9)
    row = row_model(models_of(ensemble.template, parameters[None, :]), 0)
    for name in expected._fields:
        np.testing.assert_array_equal(getattr(row, name), np.asarray(getattr(expected, name)),
                                      err_msg=name)  # fmt: skip


def test_the_mean_of_identical_members_is_that_member():
    ensemble = ArmEnsemble(UNCERTAIN, 6, seed=0)
    parameters, expected = true_arm(9)
    ensemble.parameters = np.repeat(parameters[None, :], 6, axis=0)
    mean = ensemble.mean_model()
    for name in PLANT_FIELDS:
        np.testing.assert_allclose(getattr(mean, name)[0], getattr(expected, name), rtol=1e-15)


def test_the_members_are_training_draws_of_the_seed():
    ensemble = ArmEnsemble(UNCERTAIN, 5, seed=3)
    draws = draw_plants(UNCERTAIN, 5, 3)
    np.testing.assert_array_equal(ensemble.parameters,
                                  [arm_parameters(d.plant.arm) for d in draws])  # fmt: skip


def play(ensemble, model, intervals: int):
    """Run ``PLAN`` on the true ``model`` (exact measurements), updating ``ensemble`` after
    every interval; the state at the end."""
    state = np.asarray(UNCERTAIN.start, dtype=np.float64)
    for j in range(intervals):
        step = advance_states(model, state[None, :], j, PLAN[j])
        assert step.completed[0]
        ensemble.update(state, j, PLAN[j], step.state[0])
        state = step.state[0]
    return state


def dynamic(model, row=None):
    """A + diag(I) of the true arm of a Model (or of a ModelBatch's ``row``)."""
    pick = (lambda a: np.asarray(a)) if row is None else (lambda a: np.asarray(a)[row])
    return pick(model.plant_coupling) + np.diag(pick(model.plant_inertias))


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_the_identified_arm_approaches_the_true_one(seed):
    """After six exactly measured intervals the identified arm's dynamic parameters are
    five times closer to the true arm's than the nominal arm's are, and it predicts the
    next interval's motion five times better. The dynamic parameters: the coupling matrix
    A with the link inertias on its diagonal (docs/physics.md: M and h depend on A_jj and
    I_j only through A_jj + I_j, so no motion tells them apart)."""
    _, model = true_arm(seed)
    ensemble = ArmEnsemble(UNCERTAIN, 64, seed=0)
    state = play(ensemble, model, 6)
    identified = ensemble.mean_model()
    nominal = compile_model(UNCERTAIN)
    error = np.abs(dynamic(identified, 0) - dynamic(model)).max()
    prior = np.abs(dynamic(nominal) - dynamic(model)).max()
    assert error < prior / 5, (error, prior)
    truth = advance_states(model, state[None, :], 6, PLAN[6]).state[0]
    guess = advance_states(identified, state[None, :], 6, PLAN[6]).state[0]
    prior = advance_states(nominal, state[None, :], 6, PLAN[6]).state[0]
    assert np.abs(guess - truth).max() < np.abs(prior - truth).max() / 5


def test_members_stay_in_the_prior_box_and_runs_repeat():
    _, model = true_arm(23)
    runs = []
    for _ in range(2):
        ensemble = ArmEnsemble(UNCERTAIN, 16, seed=1)
        play(ensemble, model, 4)
        runs.append(ensemble.parameters)
    np.testing.assert_array_equal(runs[0], runs[1])  # no random numbers in the update
    p, n = runs[0], PAPER.n_joints
    assert np.all(p >= ensemble.low) and np.all(p <= ensemble.high)
    assert np.all(p[:, 2 * n : 3 * n] <= p[:, n : 2 * n])  # a centre of mass on its link
    ensemble.reset()
    np.testing.assert_array_equal(ensemble.parameters, ensemble.initial)


def test_an_ensemble_needs_two_members():
    with pytest.raises(ValueError, match="at least 2"):
        ArmEnsemble(UNCERTAIN, 1, seed=0)
