"""optimizers.trajopt: the torque optimal-control reference (CasADi and IPOPT).

Its model of the arm is checked against MuJoCo (``tests/helpers_mujoco.py``), and its
answer is judged by replaying it in the project's engine (``simulate_torques``), never by
IPOPT's own numbers.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from helpers_mujoco import run_mujoco

import ua_env
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv

ca = pytest.importorskip("casadi")

from optimizers.trajopt import (  # noqa: E402  (after the skip: it needs casadi)
    REFERENCE_PLAN,
    interval_function,
    main,
    plan_limited_scenario,
    solve_torques,
)


def physical(name):
    return dataclasses.replace(ua_env.load_scenario(name), plant="physical")


def test_the_short_path_is_the_module_without_a_warning():
    import optimizers.solvers.trajopt

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        import optimizers.trajopt
    assert optimizers.trajopt is optimizers.solvers.trajopt


@pytest.mark.parametrize("name", ["paper", "four-link"])
def test_the_casadi_arm_moves_as_mujoco_integrates_it(name):
    pytest.importorskip("mujoco")
    scenario = physical(name)
    n, m = scenario.n_joints, len(scenario.arm.active)
    rng = np.random.default_rng(7)
    x0 = np.concatenate([rng.uniform(-1.0, 1.0, n), rng.normal(0.0, 0.5, n)])
    levels = rng.normal(0.0, 0.05, (20, m))
    step = interval_function(ca, scenario, 5)
    goal = np.asarray(scenario.goal)
    x, cost = x0, 0.0
    for u in levels:
        end, interval_cost = step(x, u, np.tile(goal, (5, 1)).T)
        x, cost = np.asarray(end).ravel(), cost + float(interval_cost)
    reference = run_mujoco(scenario, x0, np.repeat(levels, 5, axis=0))
    assert np.abs(reference[-1] - x0).max() > 0.3  # it moved
    np.testing.assert_allclose(x, reference[-1], rtol=0, atol=1e-10)
    expected = np.sum((reference[1:] - goal) ** 2 * np.asarray(scenario.weights))
    assert cost == pytest.approx(expected, rel=1e-10)


def test_the_reference_limits_are_the_largest_torques_of_the_plan():
    scenario, plan = plan_limited_scenario("paper", REFERENCE_PLAN)
    assert scenario.plant == "physical" and plan.completed
    np.testing.assert_allclose(scenario.limits.torque, np.abs(plan.torques).max(axis=0))
    assert scenario.limits.torque == pytest.approx((1.288, 0.421), abs=1e-3)


@pytest.mark.parametrize(
    ("scenario", "keywords", "message"),
    [
        ("paper", {}, "needs a scenario with plant = 'physical'"),
        ("three-obstacles", {}, "circle obstacles only: obstacle 1 is a Polygon"),
        ("moving-obstacle", {}, "static obstacles only: obstacle 0 moves"),
        ("physical-paper", {"intervals": 300}, "positive divisor of the scenario's 1000 steps"),
        ("physical-paper", {"points_per_link": 1}, "points_per_link must be an integer >= 2"),
        ("physical-paper", {"margin": -0.01}, r"margin must be a number in \[0, inf\)"),
    ],
)
def test_problems_it_cannot_pose_are_one_line_errors(scenario, keywords, message):
    scenario = physical("paper") if scenario == "physical-paper" else scenario
    if scenario in ("three-obstacles", "moving-obstacle"):
        scenario = physical(scenario)
    with pytest.raises(ValueError, match=message) as caught:
        solve_torques(scenario, [2] * 20, **keywords)
    assert "\n" not in str(caught.value)


def test_a_failing_warm_start_is_refused():
    with pytest.raises(ValueError, match="the warm start fails"):
        solve_torques(physical("paper"), "22212022101020120121")  # collides on this plant


def test_the_command_says_what_it_cannot_solve_in_one_line(capsys):
    assert main(["--scenario", "three-obstacles", "--plan", "0" * 20]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "circle obstacles only" in err


@pytest.mark.slow
def test_the_reference_problem_beats_the_psc_plan_in_our_engine():
    # The problem of docs/trajopt.md, at fewer iterations: IPOPT is within 0.1 % of its
    # final E after about 100 (about a minute on a 2-core machine).
    scenario, plan = plan_limited_scenario("paper", REFERENCE_PLAN)
    result = solve_torques(scenario, REFERENCE_PLAN, max_iter=120)
    replay = ua_env.simulate_torques(scenario, result.torques)
    assert replay.reached_goal and replay.min_clearance > 0.005
    assert replay.energy <= 0.45 * plan.energy
    assert replay.energy == pytest.approx(result.replay.energy, rel=1e-12)
    # IPOPT's model is the engine's discretisation: its E is the replay's.
    assert result.objective == pytest.approx(replay.energy, rel=1e-6)
    # The torque env, one interval's torques per action, plays the same episode.
    env = UnderactuatedAvoidTorqueEnv(scenario, control_steps=5)
    env.reset(seed=0)
    total = 0.0
    for action in result.interval_torques:
        _, reward, terminated, _, info = env.step(action)
        total += reward
    assert terminated and info["is_success"]
    assert total == pytest.approx(-replay.energy, rel=1e-12)
