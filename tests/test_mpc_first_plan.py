"""MPC's first plan searched on the identification filter's prior members (``first_members``),
docs/robustness.md "Where mpc lost to the open-loop plans".

The reference is the robust objective the replanner already has: ``plants = M`` scores a
candidate by the mean cost over M training plants drawn from the same seed, the plants the
filter's first M members are.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env import Uncertainty, load_scenario

PHYSICAL = dataclasses.replace(load_scenario("paper"), plant="physical")
SMALL = dict(first_budget=60, replan_budget=10, batch_size=8)
#: +-8 % on every parameter: members far enough from the nominal arm to change the plan.
UNCERTAIN = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty(
    masses=0.08, lengths=0.08, com=0.08, inertias=0.08))  # fmt: skip


def first_plan(scenario, **settings) -> np.ndarray:
    policy = MPCPolicy(**SMALL, **settings, seed=0)
    policy.reset(scenario)
    return policy.first_plan


def test_the_first_plan_on_the_members_is_the_robust_objectives_on_the_same_draws():
    """First plan on the filter's 4 prior members = first plan of the replanner on 4
    training plants of the same seed (the mean cost over the same arms); and it is not the
    nominal first plan, so the members did change it."""
    on_members = first_plan(UNCERTAIN, identify=4, first_members=4)
    np.testing.assert_array_equal(on_members, first_plan(UNCERTAIN, plants=4))
    assert not np.array_equal(on_members, first_plan(UNCERTAIN, identify=4))


def test_without_model_uncertainty_the_first_plan_is_the_nominal_one():
    """A scenario that states no model uncertainty (the ua-bench-v3 entries of
    ua-robust-v2): every member is the nominal arm, and the first plan is the nominal one."""
    no_prior = dataclasses.replace(PHYSICAL, uncertainty=Uncertainty())
    np.testing.assert_array_equal(first_plan(no_prior, identify=4, first_members=4),
                                  first_plan(no_prior, identify=4))  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(first_members=2), "identify >= first_members"),
        (dict(identify=4, first_members=5), "identify >= first_members"),
        (dict(identify=4, first_members=-1), "first_members"),
    ],
)
def test_bad_first_members_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MPCPolicy(**kwargs)
