"""The digital controller's memory carried between calls (docs/batch.md, docs/robustness.md
"The digital controller").

A delay and a motor response remember past steps that the state does not hold. The
engines that play a rollout in pieces carry that memory: ``advance_states`` hands it back
and forth (``IntervalResult.memory``), the vector envs keep it per episode. The truths here
are the engines that play a rollout in one piece, ``simulate_batch`` and the scalar envs:
every piecewise engine must give their results to the last bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_digital_controller import DIGITAL, PLANS, ROBUST_PLAN, physical
from test_vector_env import run_against_dummy_vec_env, run_against_scalar_envs

import ua_env
from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.envs.torque_vector_env import UnderactuatedAvoidTorqueVectorEnv
from ua_env.physics.model_batch import ModelBatch, take_rows
from ua_env.physics.plant import measured_state
from ua_env.rollouts.controller_memory import ControllerMemory
from ua_env.scenarios.plant import Disturbances

SCENARIO = physical(disturbances=DIGITAL)  # 30 ms delay, k_r = 0.6, noise, pulses
#: Drawn delays (0 .. 4 steps) and responses, so that the rows of a batch differ.
DRAWN = {"delay": [0.0, 0.04], "torque_response": [0.4, 1.6], "masses": 0.03}


def play_by_intervals(models, sequences):
    """Each row of ``sequences`` played interval by interval with ``advance_states``, the
    memory passed on, a failed row dropped: (outcome, energy, steps, final state)."""
    sequences = np.asarray(sequences)
    rows, k = sequences.shape
    x = np.tile(SCENARIO.start, (rows, 1))
    outcome, energy, steps = np.zeros(rows, np.int8), np.zeros(rows), np.zeros(rows, np.int64)
    running, memory = np.arange(rows), None
    for j in range(k):
        if running.size == 0:
            break
        on = take_rows(models, running) if isinstance(models, ModelBatch) else models
        step = ua_env.advance_states(on, x[running], j, sequences[running, j], memory=memory)
        x[running] = step.state
        energy[running] += step.energy
        steps[running] += step.steps
        outcome[running] = step.outcome
        memory = step.memory.take(step.completed)
        running = running[step.completed]
    return outcome, energy, steps, x


def assert_same_as_simulate_batch(models, sequences):
    whole = ua_env.simulate_batch(models, sequences)
    outcome, energy, steps, final = play_by_intervals(models, sequences)
    np.testing.assert_array_equal(outcome, whole.outcome)
    np.testing.assert_array_equal(steps, whole.steps)
    np.testing.assert_array_equal(energy, whole.energy)
    np.testing.assert_array_equal(final, whole.final_state)
    return whole


def test_advance_states_with_the_memory_passed_on_is_simulate_batch():
    whole = assert_same_as_simulate_batch(SCENARIO, PLANS)
    assert ua_env.Outcome.COLLISION in whole.outcome  # one row fails and is dropped
    # without the memory (each interval from the start memory) the motion is another
    x = np.tile(SCENARIO.start, (3, 1))
    first = ua_env.advance_states(SCENARIO, x, 0, PLANS[:, 0])
    forgot = ua_env.advance_states(SCENARIO, first.state, 1, PLANS[:, 1],
                                   memory=dataclasses.replace(first.memory,
                                                              torques=0 * first.memory.torques))
    kept = ua_env.advance_states(SCENARIO, first.state, 1, PLANS[:, 1], memory=first.memory)
    assert np.abs(forgot.state - kept.state).max() > 1e-6


def test_per_row_models_with_drawn_delays_and_responses():
    models = ua_env.sample_models(physical(disturbances=Disturbances(sample_hold=True,
                                  q_noise=1e-3, seed=2)), 8, seed=5, uncertainty=DRAWN)
    assert len(set(models.delay_steps.tolist())) > 1 and np.all(models.torque_response != 1)
    sequences = np.random.default_rng(1).integers(0, 3, (8, 20))
    sequences[:4] = ROBUST_PLAN
    assert_same_as_simulate_batch(models, sequences)


def test_one_state_and_its_memory_fan_out_to_several_pscs():
    first = ua_env.advance_states(SCENARIO, [SCENARIO.start], 0, [2])
    fan = ua_env.advance_states(SCENARIO, first.state, 1, [0, 1, 2], memory=first.memory)
    for psc in range(3):
        alone = ua_env.advance_states(SCENARIO, first.state, 1, [psc], memory=first.memory)
        np.testing.assert_array_equal(fan.state[psc], alone.state[0])
        np.testing.assert_array_equal(fan.memory.torques[psc], alone.memory.torques[0])
    assert fan.memory.measurements.shape == (3, 3, 6)  # D = 3 steps of 10 ms


def test_a_memory_is_refused_when_missing_or_misshapen():
    first = ua_env.advance_states(SCENARIO, [SCENARIO.start], 0, [2])
    with pytest.raises(ValueError, match="needs memory= at interval 1"):
        ua_env.advance_states(SCENARIO, first.state, 1, [2])
    with pytest.raises(TypeError, match="memory must be the ControllerMemory"):
        ua_env.advance_states(SCENARIO, first.state, 1, [2], memory=first.memory.torques)
    short = ControllerMemory(first.memory.measurements[:, :2], first.memory.torques)
    with pytest.raises(ValueError, match=r"memory must hold measurements of shape \(1, 3, 6\)"):
        ua_env.advance_states(SCENARIO, first.state, 1, [2], memory=short)
    # nothing to remember: no memory is returned, and none is needed
    plain = physical()
    step = ua_env.advance_states(plain, [plain.start], 0, [2])
    assert step.memory is None
    assert ua_env.advance_states(plain, step.state, 1, [2]).memory is None


def test_a_replaying_policy_on_delayed_plants_gives_the_open_loop_numbers():
    """evaluate_robustness's closed loop (advance_states per interval, rows dropping out)
    carries each plant's memory: replaying a plan equals playing it open loop."""
    models = ua_env.sample_models(physical(disturbances=Disturbances(sample_hold=True,
                                  q_noise=1e-3, seed=2)), 12, seed=9, uncertainty=DRAWN)
    plan = np.array(ROBUST_PLAN)

    def replay(observations, measured, interval):
        return np.full(len(observations), plan[interval], dtype=np.int64)

    scenario = physical(disturbances=Disturbances(sample_hold=True))
    open_loop = ua_env.evaluate_robustness(scenario, plan, models=models)
    closed = ua_env.evaluate_robustness(scenario, replay, models=models)
    for name in ("outcome", "energy", "score", "steps", "min_clearance", "final_error"):
        np.testing.assert_array_equal(getattr(closed, name), getattr(open_loop, name), name)
    assert len(set(open_loop.outcome.tolist())) > 1  # rows drop out at different intervals


def test_a_memory_is_taken_cut_and_widened_by_rows_and_columns():
    first = ua_env.advance_states(SCENARIO, np.tile(SCENARIO.start, (2, 1)), 0, [2, 1])
    later = ua_env.advance_states(SCENARIO, first.state, 1, [2, 1], memory=first.memory).memory
    # the latest first: column j is what the sensors measured at step 99 - j
    states = ua_env.simulate(SCENARIO, ROBUST_PLAN).states  # its first genes are 2, 2
    for j in range(3):
        k = 99 - j
        np.testing.assert_array_equal(later.measurements[0, j], measured_state(
            states[k], k, DIGITAL.q_noise, DIGITAL.qd_noise, DIGITAL.seed))  # fmt: skip
    one = later.take([1])
    np.testing.assert_array_equal(one.torques, later.torques[1:])
    np.testing.assert_array_equal(one.fitted(1, None).measurements, later.measurements[1:, :1])
    wide = one.fitted(5, None).measurements
    np.testing.assert_array_equal(wide[:, :3], one.measurements)
    np.testing.assert_array_equal(wide[0, 3:], np.repeat(one.measurements[:, 2], 2, axis=0))
    blank = ControllerMemory(np.zeros((1, 0, 6)), np.zeros((1, 2)))
    np.testing.assert_array_equal(blank.fitted(2, SCENARIO.start).measurements[0],
                                  [SCENARIO.start, SCENARIO.start])  # fmt: skip


# --- the vector envs carry it per episode ----------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": SCENARIO},
        {"scenario": SCENARIO, "max_episode_steps": 4},
        {"scenario": physical(disturbances=Disturbances(sample_hold=True, seed=3)),
         "random_plants": True, "uncertainty": DRAWN},
    ],
    ids=["digital", "digital-limit-4", "drawn-plants"],
)
def test_the_psc_vector_env_steps_as_its_scalar_envs(kwargs):
    stats = run_against_scalar_envs(3, 60, seed=4, **kwargs)
    assert stats["autoresets"] >= 3  # episodes restart mid-batch, memory reset with them


def test_the_sb3_vec_env_steps_as_dummy_vec_env():
    kwargs = {"scenario": SCENARIO, "max_episode_steps": 5}
    stats = run_against_dummy_vec_env(3, 40, seed=2, venv_kwargs=kwargs, make_kwargs=kwargs)
    assert stats["dones"] >= 3


def test_the_torque_vector_env_steps_as_its_scalar_envs():
    limits = dataclasses.replace(ua_env.load_scenario("paper").limits, torque=(1.0, 1.0))
    scenario = physical(limits=limits, disturbances=DIGITAL)
    kwargs = {"scenario": scenario, "control_steps": 10, "max_episode_steps": 13}
    vector = UnderactuatedAvoidTorqueVectorEnv(3, **kwargs)
    scalars = [UnderactuatedAvoidTorqueEnv(scenario=scenario, control_steps=10)
               for _ in range(3)]  # fmt: skip
    vector.reset(seed=0)
    for i, env in enumerate(scalars):
        env.reset(seed=i)
    rng = np.random.default_rng(3)
    ended, periods, restarts = np.zeros(3, dtype=bool), np.zeros(3, dtype=int), 0
    for t in range(40):
        actions = rng.uniform(-0.05, 0.05, (3, 2)).astype(np.float32)
        obs, reward, terminated, truncated, infos = vector.step(actions)
        for i, env in enumerate(scalars):
            if ended[i]:  # NEXT_STEP autoreset, played by hand (the scalar env has no limit)
                single = (env.reset()[0], 0.0, False, False)
                periods[i], restarts = 0, restarts + 1
            else:
                single = env.step(actions[i])[:4]
                periods[i] += 1
            np.testing.assert_array_equal(obs[i], single[0], err_msg=f"step {t}, env {i}")
            assert reward[i] == single[1] and terminated[i] == single[2], (t, i)
            np.testing.assert_array_equal(vector._states[i], env.state)
            assert truncated[i] == (not single[2] and not ended[i] and periods[i] >= 13)
        ended = terminated | truncated
    assert restarts >= 3


# --- mpc on a delayed plant -------------------------------------------------------------


def test_mpc_closed_loop_on_a_delayed_plant_never_worse_than_its_first_plan():
    """Without noise the nominal model's memory is the plant's, so the predictions are the
    motion and keeping the shifted plan is always possible (docs/robustness.md)."""
    scenario = physical(disturbances=Disturbances(sample_hold=True, delay=0.02,
                                                  torque_response=0.7))  # fmt: skip
    policy = MPCPolicy(first_budget=40, replan_budget=8, batch_size=8, seed=1)
    policy.reset(scenario)
    state, memory, applied, energy = np.asarray(scenario.start), None, [], 0.0
    for j in range(scenario.n_intervals):
        applied.append(policy(state, j))
        step = ua_env.advance_states(scenario, state[None, :], j, applied[-1], memory=memory)
        energy += float(step.energy[0])
        if not step.completed[0]:
            break
        state, memory = step.state[0], step.memory
    first = ua_env.simulate(scenario, policy.first_plan)
    closed = ua_env.simulate(scenario, policy.plan)
    assert closed.score <= first.score
    if closed.outcome == ua_env.Outcome.COMPLETED:
        assert energy == closed.energy  # the pieces are the whole rollout, to the bit
