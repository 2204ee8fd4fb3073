"""The Gymnasium environment: API checkers, agreement with ``simulate``, failures, errors."""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import ua_env
from ua_env import Outcome, UnderactuatedAvoidEnv, builtin_scenarios, load_scenario, simulate
from ua_env.envs.registration import ENV_IDS

REPO = Path(__file__).resolve().parents[1]
ENV_ID = "UnderactuatedAvoid-v0"
BUILTINS = builtin_scenarios()
CASES = [(env_id, name) for env_id in ENV_IDS for name in BUILTINS]
INFO_KEYS = {
    "energy",
    "total_energy",
    "min_clearance",
    "episode_min_clearance",
    "torque",
    "outcome",
    "action_mask",
    "time",
    "steps",
}
OUTCOMES = {"running", "completed", "collision", "singular", "diverged"}


def make(env_id=ENV_ID, name="paper", **kwargs):
    return gym.make(env_id, scenario=name, **kwargs)


def make_paper_env():
    """Module-level factory for SubprocVecEnv (pickled by reference into the workers)."""
    return gym.make(ENV_ID)


def play(env, actions, *, seed=0):
    """Reset and step through ``actions`` until the episode ends; return the record."""
    obs, info = env.reset(seed=seed)
    record = {"obs": [obs], "rewards": [], "infos": [info], "masks": [env.unwrapped.action_masks()]}
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        record["obs"].append(obs)
        record["rewards"].append(reward)
        record["infos"].append(info)
        record["masks"].append(env.unwrapped.action_masks())
        if terminated or truncated:
            break
    record["terminated"], record["truncated"] = terminated, truncated
    record["trajectory"] = env.unwrapped.trajectory
    return record


def random_sequences(name, count, seed):
    scenario = load_scenario(name)
    n_psc = math.comb(scenario.n_joints, len(scenario.arm.active))
    rng = np.random.default_rng(seed)
    return [rng.integers(0, n_psc, scenario.n_intervals) for _ in range(count)]


# ---------------------------------------------------------------------------------------
# API checkers
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("env_id", "name"), CASES)
def test_gymnasium_check_env(env_id, name):
    env = make(env_id, name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize(("env_id", "name"), CASES)
def test_sb3_check_env(env_id, name):
    env = make(env_id, name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning is expected, so none is tolerated
        sb3_check_env(env, warn=True)


def test_make_in_fresh_interpreter():
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('ua_env:UnderactuatedAvoid-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert env.observation_space.contains(obs)\n"
        "obs, reward, terminated, truncated, info = env.step(2)\n"
        "assert env.observation_space.contains(obs) and reward < 0\n"
        "print(env.spec.max_episode_steps, env.unwrapped.scenario.name)\n"
    )
    environ = dict(os.environ)
    environ["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [environ.get("PYTHONPATH")])])
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=str(REPO),
        env=environ,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["None", "paper"]  # no TimeLimit: K ends the episode


def test_registration_is_idempotent():
    before = dict(gym.registry)
    ua_env.register_envs()
    assert dict(gym.registry) == before
    for env_id, kwargs in ENV_IDS.items():
        spec = gym.spec(env_id)
        assert spec.kwargs == kwargs
        assert spec.max_episode_steps is None


# ---------------------------------------------------------------------------------------
# Determinism and agreement with simulate
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTINS)
def test_same_seed_same_trajectory(name):
    records = []
    for _ in range(2):
        env = make(name=name)
        obs, info = env.reset(seed=123)
        env.action_space.seed(123)
        rewards, observations = [], [obs]
        while True:
            action = env.action_space.sample(mask=info["action_mask"].astype(np.int8))
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(reward)
            observations.append(obs)
            if terminated or truncated:
                break
        records.append((np.array(observations), rewards, env.unwrapped.trajectory))
    np.testing.assert_array_equal(records[0][0], records[1][0])
    assert records[0][1] == records[1][1]
    np.testing.assert_array_equal(records[0][2], records[1][2])


def check_against_simulate(env, name, sequence, virtual_force=True):
    result = simulate(name, sequence, virtual_force=virtual_force)
    record = play(env, sequence)
    info = record["infos"][-1]
    assert record["terminated"]
    np.testing.assert_allclose(record["trajectory"], result.states, rtol=0, atol=1e-12)
    assert info["outcome"] == result.outcome.label
    assert env.unwrapped.outcome is result.outcome
    assert info["steps"] == result.steps
    assert info["total_energy"] == pytest.approx(result.energy, rel=1e-12)
    assert info["score"] == pytest.approx(result.score, rel=1e-12)
    assert sum(record["rewards"]) == pytest.approx(-result.score, rel=1e-12)
    assert sum(i["energy"] for i in record["infos"][1:]) == pytest.approx(result.energy, rel=1e-12)
    np.testing.assert_allclose(env.unwrapped.torques, result.torques, rtol=0, atol=1e-12)
    # info["torque"] is the torque at the start of each interval's last step run.
    per = load_scenario(name).steps_per_interval
    for j, info_j in enumerate(record["infos"][1:]):
        last = min((j + 1) * per, result.steps) - 1
        expected = result.torques[last] if last >= j * per else np.zeros(result.torques.shape[1])
        np.testing.assert_allclose(info_j["torque"], expected, rtol=0, atol=1e-12)
    assert info["episode_min_clearance"] == pytest.approx(result.min_clearance, rel=1e-12)
    # one env step per interval that ran: a failure ends the interval it happens in. The
    # colliding step is counted in ``steps``; a singular or diverged one is not.
    per = load_scenario(name).steps_per_interval
    failing_step = result.steps if result.outcome is Outcome.COLLISION else result.steps + 1
    assert len(record["rewards"]) == min(len(sequence), -(-failing_step // per))
    return result


def test_env_matches_simulate_on_random_sequences():
    env = make()
    outcomes = set()
    for sequence in random_sequences("paper", 120, seed=1) + [np.full(20, 2), np.zeros(20, int)]:
        outcomes.add(check_against_simulate(env, "paper", sequence).outcome)
    # the paper scenario fails for most random sequences: every kind of ending was compared
    assert outcomes == set(Outcome)


@pytest.mark.parametrize("name", BUILTINS)
def test_env_matches_simulate_every_scenario(name):
    env = make(name=name)
    for sequence in random_sequences(name, 6, seed=2):
        check_against_simulate(env, name, sequence)


def test_env_matches_simulate_without_virtual_force():
    env = make(virtual_force=False)
    for sequence in random_sequences("paper", 20, seed=3) + [np.full(20, 2)]:
        check_against_simulate(env, "paper", sequence, virtual_force=False)


def test_reward_scale_scales_the_return():
    sequences = random_sequences("paper", 10, seed=4) + [np.full(20, 2)]
    for scale in (1e-6, 3.0):
        plain, scaled = make(), make(reward_scale=scale)
        for sequence in sequences:
            a, b = play(plain, sequence), play(scaled, sequence)
            np.testing.assert_allclose(b["rewards"], scale * np.array(a["rewards"]), rtol=1e-12)
            np.testing.assert_array_equal(a["trajectory"], b["trajectory"])
            assert a["infos"][-1]["score"] == b["infos"][-1]["score"]  # the score is unscaled


def test_pickle_mid_episode_continues_identically():
    sequence = np.full(20, 2)  # completes: the continuation has many steps
    for wrapped in (True, False):
        env = make()
        env = env if wrapped else env.unwrapped
        env.reset(seed=5)
        for action in sequence[:7]:
            env.step(action)
        clone = pickle.loads(pickle.dumps(env))
        for action in sequence[7:]:
            a = env.step(action)
            b = clone.step(action)
            np.testing.assert_array_equal(a[0], b[0])
            assert a[1:4] == b[1:4]
            assert a[4].keys() == b[4].keys()
            for key in a[4]:
                np.testing.assert_array_equal(a[4][key], b[4][key])
            if a[2] or a[3]:
                break
        np.testing.assert_array_equal(env.unwrapped.trajectory, clone.unwrapped.trajectory)
        assert clone.unwrapped.outcome is Outcome.COMPLETED


@pytest.mark.slow  # ~9 s: each worker process imports torch (via SB3) and ua_env afresh
@pytest.mark.parametrize("start_method", ["forkserver"])
def test_subproc_vec_env(start_method):
    vec = SubprocVecEnv([make_paper_env, make_paper_env], start_method=start_method)
    try:
        obs = vec.reset()
        local = [make_paper_env(), make_paper_env()]
        local_obs = [env.reset(seed=0)[0] for env in local]
        np.testing.assert_array_equal(obs, np.stack(local_obs))
        masks = np.stack(vec.env_method("action_masks"))
        np.testing.assert_array_equal(masks, np.stack([e.unwrapped.action_masks() for e in local]))
        for actions in ([2, 1], [2, 2], [0, 2]):
            obs, rewards, dones, _ = vec.step(np.array(actions))
            expected = [env.step(a) for env, a in zip(local, actions, strict=True)]
            np.testing.assert_array_equal(obs, np.stack([e[0] for e in expected]))
            np.testing.assert_allclose(rewards, [e[1] for e in expected], rtol=1e-6)
            assert not dones.any()
    finally:
        vec.close()


# ---------------------------------------------------------------------------------------
# Observations, info and masks, also at failures
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTINS)
def test_observation_in_space_info_keys_and_masks(name):
    env = make(name=name)
    space = env.observation_space
    scenario = load_scenario(name)
    n_psc = env.action_space.n
    # the scenario's own count of PSCs is the env's action count and C(n, m)
    assert scenario.n_pscs == n_psc == math.comb(scenario.n_joints, len(scenario.arm.active))
    endings = set()
    for sequence in random_sequences(name, 15, seed=6):
        record = play(env, sequence)
        for obs in record["obs"]:
            assert obs.dtype == np.float32 and obs.shape == space.shape
            assert np.all(np.isfinite(obs))
            assert space.contains(obs)
        for k, (info, mask) in enumerate(zip(record["infos"], record["masks"], strict=True)):
            assert INFO_KEYS <= set(info)
            last = k == len(record["infos"]) - 1 and k > 0
            assert ("score" in info) == last
            assert info["outcome"] in OUTCOMES
            assert (info["outcome"] == "running") == (not last)
            assert info["action_mask"].dtype == np.bool_ and info["action_mask"].shape == (n_psc,)
            np.testing.assert_array_equal(mask, info["action_mask"])
            assert info["torque"].shape == (len(scenario.arm.active),)
            assert info["peak_torque"].shape == (len(scenario.arm.active),)
            assert np.all(info["peak_torque"] >= np.abs(info["torque"]))
            assert info["time"] == pytest.approx(info["steps"] * scenario.time_step)
            for key in ("energy", "total_energy", "time"):
                assert math.isfinite(info[key])
            assert np.all(np.isfinite(info["torque"]))
        endings.add(record["infos"][-1]["outcome"])
    assert endings  # at least one episode ended


def test_reset_info_and_observation_layout():
    env = make()
    obs, info = env.reset(seed=0)
    n = 3
    assert obs.shape == (9 * n + 1,)
    np.testing.assert_allclose(obs[:n], 0.0)  # sin q
    np.testing.assert_allclose(obs[n : 2 * n], 1.0)  # cos q
    np.testing.assert_allclose(obs[2 * n : 3 * n], -1.0)  # q - q_d
    np.testing.assert_allclose(obs[3 * n : 4 * n], 0.0)  # qdot
    assert obs[4 * n] == pytest.approx(10.0)  # time left
    assert info["steps"] == 0 and info["time"] == 0.0 and info["energy"] == 0.0
    assert info["outcome"] == "running"
    np.testing.assert_array_equal(info["torque"], [0.0, 0.0])
    np.testing.assert_array_equal(info["peak_torque"], [0.0, 0.0])
    np.testing.assert_array_equal(info["action_mask"], [True, True, True])


def find_masked_state(env, tries=400, seed=7):
    """Random masked-sampled episodes until some PSC is masked; return (prefix, mask)."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        _, info = env.reset(seed=0)
        prefix = []
        while True:
            mask = info["action_mask"]
            if not mask.all():
                return prefix, mask
            action = int(rng.integers(env.action_space.n))
            prefix.append(action)
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    raise AssertionError("no state with a masked PSC found")


def test_masked_action_ends_singular():
    env = make()
    prefix, mask = find_masked_state(env)
    masked = int(np.flatnonzero(~mask)[0])
    allowed = int(np.flatnonzero(mask)[0])
    # replay the prefix, then fail on purpose
    record = play(env, [*prefix, masked])
    info = record["infos"][-1]
    assert record["terminated"]
    assert info["outcome"] == "singular"
    assert info["steps"] == record["infos"][-2]["steps"]  # not a single step was taken
    assert info["energy"] == 0.0
    np.testing.assert_array_equal(env.unwrapped.action_masks(), info["action_mask"])
    fail_now = sum(record["rewards"])
    # Failing on purpose never pays: any continuation from the same state returns more.
    rng = np.random.default_rng(8)
    for _ in range(20):
        rest = [allowed] + list(rng.integers(0, env.action_space.n, 20))
        other = play(env, [*prefix, *rest][:20])
        assert sum(other["rewards"]) >= fail_now


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


def test_bad_actions():
    env = UnderactuatedAvoidEnv()
    env.reset(seed=0)
    for action in (3, -1, np.int64(7), np.array([0, 1])):
        with pytest.raises(ValueError):
            env.step(action)
    for action in (1.0, np.float64(2.0), True, np.bool_(False), "1", None, [1]):
        with pytest.raises(TypeError):
            env.step(action)
    # a rejected action changes nothing; integer-like arrays and numpy ints are accepted
    assert env.state.tolist() == [0.0] * 6
    env.step(np.array(2))
    env.step(np.int32(2))
    env.step(np.array([2], dtype=np.int64))
    assert env.unwrapped.trajectory.shape == (151, 6)


def test_step_before_reset_and_after_end():
    env = UnderactuatedAvoidEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    terminated = False
    while not terminated:
        _, _, terminated, _, info = env.step(0)  # PSC 0 diverges in the paper scenario
    assert info["outcome"] == "diverged"
    with pytest.raises(RuntimeError, match="ended"):
        env.step(0)
    env.reset()
    env.step(0)  # usable again after reset


@pytest.mark.parametrize("render_mode", ["rgb", "ansi", "Human", 3])
def test_invalid_render_mode(render_mode):
    with pytest.raises(ValueError, match="render_mode"):
        UnderactuatedAvoidEnv(render_mode=render_mode)


@pytest.mark.parametrize("scale", [0, 0.0, -1.0, math.nan, math.inf, "1"])
def test_invalid_reward_scale(scale):
    with pytest.raises(ValueError, match="reward_scale"):
        UnderactuatedAvoidEnv(reward_scale=scale)


def test_bad_scenario_argument():
    with pytest.raises(ua_env.ScenarioError):
        UnderactuatedAvoidEnv(scenario="no-such-scenario")


# ---------------------------------------------------------------------------------------
# The episode's length: the scenario's K, or a shorter max_episode_steps
# ---------------------------------------------------------------------------------------


def run_until_done(env, action=2):
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return steps, terminated, truncated, info["outcome"]


@pytest.mark.parametrize("name", ["paper", "paper-k50"])
def test_an_episode_runs_the_scenarios_k_intervals(name):
    """No TimeLimit of the id: PSC 2 completes all K intervals of either scenario (K = 20,
    50), terminated and not truncated; the spec says there is no limit."""
    k = load_scenario(name).n_intervals
    env = gym.make(ENV_ID, scenario=name)
    assert env.spec.max_episode_steps is None
    assert run_until_done(env) == (k, True, False, "completed")


@pytest.mark.parametrize(
    ("limit", "expected"), [(10, (10, False, True, "running")), (50, (50, True, True, "completed"))]
)
def test_an_explicit_max_episode_steps_wins(limit, expected):
    """The caller's limit is gym.make's TimeLimit: shorter than K it truncates the running
    episode, equal to K it fires on the completing step too (as Gymnasium's TimeLimit does)."""
    env = gym.make(ENV_ID, scenario="paper-k50", max_episode_steps=limit)
    assert env.spec.max_episode_steps == limit
    assert run_until_done(env) == expected
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cut the caller asked for is no mistake to warn of
        env.reset(seed=0)


# ---------------------------------------------------------------------------------------
# docs/outcomes.md: the ordering of outcomes
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper", "paper-k50", "four-link"])
def test_failures_rank_below_completions_and_earlier_below_later(name):
    results = [simulate(name, s) for s in random_sequences(name, 300, seed=9)]
    if name == "paper":
        results.append(simulate(name, [2] * 20))
    completed = [r for r in results if r.completed]
    failed = [r for r in results if not r.completed]
    assert completed and failed
    for r in completed:  # goal-reaching ones score their energy, misses more
        assert r.steps == load_scenario(name).n_steps
        assert (r.score == r.energy) if r.reached_goal else (r.score > r.energy)
    for r in failed:
        assert r.score > r.energy
    assert max(r.score for r in completed) < min(r.score for r in failed)
    # earlier failure => score no lower than that of any later failure
    failed.sort(key=lambda r: r.steps)
    steps = np.array([r.steps for r in failed])
    scores = np.array([r.score for r in failed])
    assert len(set(steps.tolist())) > 10
    later_max = np.maximum.accumulate(scores[::-1])[::-1]  # max score at index >= i
    for i, k in enumerate(steps):
        j = np.searchsorted(steps, k, side="right")  # first failure strictly later
        if j < len(failed):
            assert scores[i] >= later_max[j], (failed[i].steps, failed[j:][0].steps)


# ---------------------------------------------------------------------------------------
# The observation against a hand computation
# ---------------------------------------------------------------------------------------


def hand_observation(scenario, t, x):
    """The documented layout, computed here for circles (static or moving)."""
    n = scenario.n_joints
    q, qd = x[:n], x[n:]
    goal = np.asarray(scenario.goal)
    joints = np.zeros((n + 1, 2))
    theta = np.cumsum(q)
    joints[1:] = np.cumsum(
        np.asarray(scenario.arm.lengths)[:, None] * np.stack([np.cos(theta), np.sin(theta)], 1), 0
    )
    reach = scenario.limits.sensing_range
    features = []
    for i in range(n):
        best = None
        for obstacle in scenario.obstacles:
            mo = obstacle.motion
            c = np.asarray(obstacle.center, dtype=float)
            v = np.zeros(2)
            if mo.kind == "periodic":
                w = 2 * math.pi * mo.frequency
                c = c + np.asarray(mo.amplitude) * math.sin(w * t + mo.phase)
                v = np.asarray(mo.amplitude) * w * math.cos(w * t + mo.phase)
            a, b = joints[i], joints[i + 1]
            s = float(np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
            point_q = a + s * (b - a)
            dist = float(np.linalg.norm(point_q - c))
            d = dist - obstacle.radius
            offset = (c + obstacle.radius * (point_q - c) / dist) - point_q  # P - Q
            if best is None or d < best[0]:
                best = (d, offset, v)
        d, offset, v = best
        if d > reach:
            offset, d = offset * reach / np.linalg.norm(offset), reach
        features.extend([*offset, d, *v])
    return np.concatenate(
        [np.sin(q), np.cos(q), q - goal[:n], qd, [scenario.horizon - t], features]
    )


@pytest.mark.parametrize("name", ["paper", "moving-obstacle"])
def test_observation_matches_hand_computation(name):
    scenario = load_scenario(name)
    env = make(name=name)
    record = play(env, [2] * scenario.n_intervals)
    for obs, info in zip(record["obs"], record["infos"], strict=True):
        t = info["steps"] * scenario.time_step
        x = record["trajectory"][info["steps"]]
        expected = hand_observation(scenario, t, x)
        np.testing.assert_allclose(obs, expected.astype(np.float32), rtol=1e-6, atol=1e-6)


def test_observation_saturates_at_sensing_range():
    paper = load_scenario("paper")
    far = dataclasses.replace(
        paper,
        name="far",
        obstacles=(ua_env.Circle(center=(-2.0, -2.5), radius=0.1),),
    )
    env = UnderactuatedAvoidEnv(far)
    obs, _ = env.reset(seed=0)
    features = obs[13:].reshape(3, 5)
    np.testing.assert_allclose(features[:, 2], 1.0)  # d reads as the range
    np.testing.assert_allclose(np.linalg.norm(features[:, :2], axis=1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(
        features, hand_observation(far, 0.0, np.zeros(6))[13:].reshape(3, 5), atol=1e-6
    )
    # no obstacle at all: every link sees the range, no offset, no velocity
    empty = UnderactuatedAvoidEnv(dataclasses.replace(paper, name="empty", obstacles=()))
    obs, _ = empty.reset(seed=0)
    np.testing.assert_array_equal(obs[13:].reshape(3, 5), [[0, 0, 1, 0, 0]] * 3)
    assert empty.observation_space.contains(obs)
