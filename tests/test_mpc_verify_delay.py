"""MPC's switch check on late members (``MPCSettings.verify_delay``): a replanned rest must
also clear the filter's members when a sample-and-hold controller sees their state some
steps late (docs/robustness.md, "A switch checked on late members").

The truth is the compiled plant's own: the members built on a template compiled with that
delay (:func:`ua_env.physics.model.compile_model` with ``Disturbances(sample_hold=True,
delay=...)``), rolled by the prediction, against the check that marks the member rows late.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers.solvers.mpc.estimation import ArmEnsemble, models_of
from optimizers.solvers.mpc.prediction import predict_rests
from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import Uncertainty, load_scenario
from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import stack_models
from ua_env.scenarios.plant import Disturbances

PHYSICAL = dataclasses.replace(load_scenario("paper"), plant="physical")
#: The benchmark's prior (+-5 % on every parameter, 1 mrad and 10 mrad/s of sensor noise).
TOLD = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty(
    masses=0.05, lengths=0.05, com=0.05, inertias=0.05, q_noise=1e-3, qd_noise=1e-2))  # fmt: skip
#: Robust plans of the benchmark's scenario (docs/robustness.md), which clear every member
#: under the continuous controller and stop completing on them at a delay of a few steps.
PLANS = ["21222120202112200201", "22221202211112112112", "21222120221211211210"]
MEMBERS = 8


def late_members_clear(ensemble: ArmEnsemble, rest, delay_steps: int) -> bool:
    """Whether ``rest`` from the start completes on every member compiled with a controller
    that sees the state ``delay_steps`` late."""
    late = compile_model(TOLD, disturbances=Disturbances(
        sample_hold=True, delay=delay_steps * TOLD.time_step))  # fmt: skip
    models = models_of(stack_models([late]), ensemble.parameters[:MEMBERS])
    rests = np.repeat(np.asarray(rest)[None, :], MEMBERS, axis=0)
    pred = predict_rests(TOLD, TOLD.start, 0, rests, models=models)
    return bool(np.all(pred.outcome == 0))


@pytest.mark.parametrize("kept", PLANS)
@pytest.mark.parametrize("rest", PLANS)
def test_the_late_check_is_the_check_on_members_compiled_with_the_delay(rest, kept):
    """At every delay a switch from ``kept`` to ``rest`` passes when ``rest`` completes on the
    members compiled with that delay or ``kept`` does not; and the delay decides: the first
    plan completes on them at 4 steps late, the two others do not, so a switch from the
    first to another is refused at 4 steps and passed at 1."""
    ensemble = ArmEnsemble(TOLD, MEMBERS, seed=0)
    rest, kept = (np.array([int(g) for g in p]) for p in (rest, kept))
    start = np.asarray(TOLD.start, dtype=np.float64)
    assert ensemble.clears_on_members(start, 0, rest, MEMBERS, 0.002)[0]
    verdicts = {}
    for d in (1, 2, 4):
        verdicts[d] = ensemble.clears_on_members(start, 0, rest, MEMBERS, 0.002,
                                                 late=(d, None, kept))[0]  # fmt: skip
        clears = [late_members_clear(ensemble, plan, d) for plan in (rest, kept)]
        assert verdicts[d] == (clears[0] or not clears[1])
    if kept.tolist() == [int(g) for g in PLANS[0]] and rest.tolist() != kept.tolist():
        assert verdicts[1] and not verdicts[4]


def test_the_late_members_are_rolled_only_for_a_rest_that_passes_the_rest():
    """The late rows (the rest's and the kept rest's) cost twice the members' rows, and
    nothing for a rest the members refuse."""
    ensemble = ArmEnsemble(TOLD, MEMBERS, seed=0)
    start = np.asarray(TOLD.start, dtype=np.float64)
    rest = np.array([int(g) for g in PLANS[0]])
    late = (2, None, rest)
    on_time = ensemble.clears_on_members(start, 0, rest, 4, 0.002)
    checked = ensemble.clears_on_members(start, 0, rest, 4, 0.002, late=late)
    assert on_time[0] and checked[0] and checked[1] == 3 * on_time[1]
    refused = np.full_like(rest, 0)  # PSC 0 throughout leaves the passive joint to fall
    verdict = ensemble.clears_on_members(start, 0, refused, 4, 0.002)
    assert not verdict[0]
    assert ensemble.clears_on_members(start, 0, refused, 4, 0.002, late=late) == verdict


def test_a_delay_off_the_time_grid_or_without_members_is_refused():
    with pytest.raises(ValueError, match="verify_delay .* whole number of time steps"):
        MPCPolicy(identify=4, verify=2, verify_delay=0.015, first_budget=4).reset(TOLD)
    with pytest.raises(ValueError, match="verify_delay .* needs verify >= 1"):
        MPCPolicy(verify_delay=0.01)
    with pytest.raises(ValueError, match=r"verify_delay must be a number in \[0, inf\), got -0.01"):
        MPCPolicy(identify=4, verify=2, verify_delay=-0.01)
