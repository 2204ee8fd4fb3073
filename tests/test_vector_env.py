"""The vector envs against N scalar envs, step for step: Gymnasium's and Stable-Baselines3's."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import ua_env
from ua_env import UnderactuatedAvoidVectorEnv, load_scenario
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

ENV_ID = "UnderactuatedAvoid-v0"
BUILTINS = ua_env.builtin_scenarios()
#: info keys of the vector env that the scalar env has too (it adds "torque")
SHARED_INFO_KEYS = (
    "energy",
    "total_energy",
    "min_clearance",
    "episode_min_clearance",
    "outcome",
    "action_mask",
    "time",
    "steps",
)


def scenario_kwargs(name, **extra):
    """Keyword arguments for gym.make / gym.make_vec: the scenario (its K ends the episodes)."""
    return {"scenario": name, **extra}


def choose_actions(rng, masks):
    """Env 0 holds PSC 2 (completes the paper scenario); the others mostly pick admissible
    PSCs, sometimes any PSC (which may end the episode "singular" at once)."""
    n_envs, n_psc = masks.shape
    actions = rng.integers(0, n_psc, n_envs)
    actions[0] = 2
    for e in range(1, n_envs):
        if rng.random() < 0.7 and masks[e].any():
            actions[e] = rng.choice(np.flatnonzero(masks[e]))
    return actions


# ---------------------------------------------------------------------------------------
# Gymnasium: construction and spaces
# ---------------------------------------------------------------------------------------


def test_make_vec_returns_the_native_vector_env():
    venv = gym.make_vec(ENV_ID, num_envs=5)
    assert isinstance(venv, UnderactuatedAvoidVectorEnv)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert venv.num_envs == 5
    assert venv.episodes.max_episode_steps is None  # the id has no limit: K ends episodes
    assert venv.spec.id == ENV_ID
    scalar = gym.make(ENV_ID)
    assert venv.single_observation_space == scalar.observation_space
    assert venv.single_action_space == scalar.action_space == spaces.Discrete(3)
    assert venv.observation_space == batch_space(scalar.observation_space, 5)
    assert venv.action_space == batch_space(scalar.action_space, 5)
    assert venv.action_space == spaces.MultiDiscrete([3] * 5)
    assert venv.observation_space.shape == (5, 28)
    assert venv.observation_space.dtype == np.float32
    assert venv.render_mode is None


@pytest.mark.parametrize("name", BUILTINS)
def test_spaces_match_the_scalar_env_for_every_scenario(name):
    venv = gym.make_vec(ENV_ID, num_envs=3, **scenario_kwargs(name))
    scalar = gym.make(ENV_ID, **scenario_kwargs(name))
    assert venv.single_observation_space == scalar.observation_space
    assert venv.single_action_space == scalar.action_space
    assert venv.observation_space == batch_space(scalar.observation_space, 3)
    assert venv.action_space == batch_space(scalar.action_space, 3)
    assert venv.episodes.max_episode_steps is None


def test_direct_construction_and_bad_arguments():
    venv = UnderactuatedAvoidVectorEnv(num_envs=2, scenario="four-link")
    assert venv.single_action_space == spaces.Discrete(6)
    assert venv.episodes.max_episode_steps is None
    for num_envs in (0, -1, 2.0, True, None):
        with pytest.raises(ValueError, match="num_envs"):
            UnderactuatedAvoidVectorEnv(num_envs=num_envs)
    for scale in (0, -1.0, math.nan, math.inf, "1"):
        with pytest.raises(ValueError, match="reward_scale"):
            UnderactuatedAvoidVectorEnv(num_envs=2, reward_scale=scale)
    for limit in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="max_episode_steps"):
            UnderactuatedAvoidVectorEnv(num_envs=2, max_episode_steps=limit)
    with pytest.raises(ValueError, match="render"):
        UnderactuatedAvoidVectorEnv(num_envs=2, render_mode="rgb_array")
    with pytest.raises(ua_env.ScenarioError):
        gym.make_vec(ENV_ID, num_envs=2, scenario="no-such-scenario")


# ---------------------------------------------------------------------------------------
# Gymnasium: step for step against N scalar envs (NEXT_STEP autoreset emulated)
# ---------------------------------------------------------------------------------------


def assert_infos_match(vec_infos, scalar_infos, where, ended=None):
    """The vector env's infos against the scalar envs'. ``ended``: the sub-envs whose episode
    ended in this step (terminated or truncated); the vector env reports their ``score``,
    the scalar env only for a terminated one (a truncated episode scores its energy)."""
    n_envs = len(scalar_infos)
    for key in SHARED_INFO_KEYS:
        assert vec_infos[f"_{key}"].all(), (where, key)
        expected = np.array([info[key] for info in scalar_infos])
        assert vec_infos[key].shape == expected.shape, (where, key)
        assert np.array_equal(vec_infos[key], expected), (where, key, vec_infos[key], expected)
    scored = np.array(["score" in info for info in scalar_infos])
    ended = scored if ended is None else ended
    assert np.all(ended[scored]), where
    if ended.any():
        np.testing.assert_array_equal(vec_infos["_score"], ended, err_msg=where)
        for e in np.flatnonzero(ended):
            expected = scalar_infos[e]["score"] if scored[e] else scalar_infos[e]["total_energy"]
            assert vec_infos["score"][e] == expected, (where, e)
    else:
        assert "score" not in vec_infos and "_score" not in vec_infos, where
    assert vec_infos["action_mask"].shape == (n_envs, len(scalar_infos[0]["action_mask"]))


def run_against_scalar_envs(n_envs, n_steps, seed, **kwargs):
    """Step a vector env and n_envs scalar envs with the same actions; return statistics."""
    venv = gym.make_vec(ENV_ID, num_envs=n_envs, **kwargs)
    envs = [gym.make(ENV_ID, **kwargs) for _ in range(n_envs)]
    rng = np.random.default_rng(seed)
    obs, infos = venv.reset(seed=seed)
    scalar = [env.reset(seed=seed + e) for e, env in enumerate(envs)]
    assert np.array_equal(obs, np.stack([o for o, _ in scalar]))
    assert obs.dtype == np.float32 and venv.observation_space.contains(obs)
    assert_infos_match(infos, [i for _, i in scalar], "reset")
    autoreset = np.zeros(n_envs, dtype=bool)
    stats = {"outcomes": set(), "terminated": 0, "truncated": 0, "autoresets": 0}
    for t in range(n_steps):
        actions = choose_actions(rng, infos["action_mask"])
        obs, rewards, terminations, truncations, infos = venv.step(actions)
        results = []
        for e, env in enumerate(envs):
            if autoreset[e]:  # NEXT_STEP: this step resets the sub-env, its action is ignored
                o, info = env.reset()
                results.append((o, 0.0, False, False, info))
            else:
                results.append(env.step(actions[e]))
        expected_obs = np.stack([r[0] for r in results])
        expected_rewards = np.array([r[1] for r in results])
        expected_term = np.array([r[2] for r in results])
        expected_trunc = np.array([r[3] for r in results])
        where = f"step {t}"
        assert obs.dtype == np.float32 and obs.shape == venv.observation_space.shape, where
        assert venv.observation_space.contains(obs), where
        assert np.array_equal(obs, expected_obs), where
        assert rewards.shape == (n_envs,) and rewards.dtype == np.float64, where
        assert np.array_equal(rewards, expected_rewards), (where, rewards, expected_rewards)
        assert terminations.dtype == np.bool_ and truncations.dtype == np.bool_, where
        assert np.array_equal(terminations, expected_term), (where, terminations, expected_term)
        assert np.array_equal(truncations, expected_trunc), (where, truncations, expected_trunc)
        assert_infos_match(infos, [r[4] for r in results], where, terminations | truncations)
        masks = venv.action_masks()
        assert masks.shape == (n_envs, venv.single_action_space.n) and masks.dtype == np.bool_
        assert np.array_equal(masks, np.stack([env.unwrapped.action_masks() for env in envs]))
        assert np.array_equal(masks, infos["action_mask"])
        stats["autoresets"] += int(autoreset.sum())
        stats["terminated"] += int(terminations.sum())
        stats["truncated"] += int(truncations.sum())
        stats["outcomes"].update(infos["outcome"][terminations | truncations].tolist())
        autoreset = terminations | truncations
    return stats


def test_matches_scalar_envs_step_for_step():
    stats = run_against_scalar_envs(6, 100, seed=0)
    assert stats["autoresets"] > 10
    assert stats["truncated"] == 0  # no limit: a completed episode is terminated only
    assert {"completed", "singular"} <= stats["outcomes"]
    assert len(stats["outcomes"]) >= 3


@pytest.mark.parametrize(
    "kwargs",
    [
        {"virtual_force": False},
        {"scenario": "paper-k50"},
        {"scenario": "paper-k50", "max_episode_steps": 50, "virtual_force": False},
        {"reward_scale": 1e-6},
        {"max_episode_steps": 7},
    ],
    ids=["no-vsdm", "paper-k50", "paper-k50-limit-50-no-vsdm", "reward-scale", "limit-7"],
)
def test_matches_scalar_envs_with_other_settings(kwargs):
    stats = run_against_scalar_envs(4, 100, seed=1, **kwargs)
    assert stats["autoresets"] > 5


@pytest.mark.parametrize("name", [n for n in BUILTINS if n not in ("paper", "paper-k50")])
def test_matches_scalar_envs_every_scenario(name):
    run_against_scalar_envs(3, 40, seed=2, **scenario_kwargs(name))


@pytest.mark.parametrize(
    "kwargs", [{}, {"max_episode_steps": 6, "virtual_force": False}], ids=["default", "limit-6"]
)
def test_matches_gymnasium_sync_vector_env(kwargs):
    """gym.make_vec's two modes agree: the native env and SyncVectorEnv of scalar envs
    (Gymnasium's own NEXT_STEP autoreset and info batching)."""
    native = gym.make_vec(ENV_ID, num_envs=4, **kwargs)
    sync = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="sync", **kwargs)
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    assert sync.metadata["autoreset_mode"] is native.metadata["autoreset_mode"]
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space
    rng = np.random.default_rng(4)
    a, b = native.reset(seed=3), sync.reset(seed=3)
    for t in range(80):
        assert data_equivalence(a[:-1], b[:-1], exact=True), t
        for key in SHARED_INFO_KEYS:
            assert np.array_equal(a[-1][key], b[-1][key]), (t, key)
            assert np.array_equal(a[-1][f"_{key}"], b[-1][f"_{key}"]), (t, key)
        actions = choose_actions(rng, a[-1]["action_mask"])
        a, b = native.step(actions), sync.step(actions)


# ---------------------------------------------------------------------------------------
# Gymnasium: determinism, order of calls, bad actions
# ---------------------------------------------------------------------------------------


def record(venv, seed, n_steps=60):
    rng = np.random.default_rng(seed)
    data = [venv.reset(seed=seed)]
    for _ in range(n_steps):
        data.append(venv.step(choose_actions(rng, data[-1][-1]["action_mask"])))
    return data


def test_reset_seed_determinism():
    first = record(gym.make_vec(ENV_ID, num_envs=4), seed=42)
    second = record(gym.make_vec(ENV_ID, num_envs=4), seed=42)
    assert data_equivalence(first, second, exact=True)
    venv = gym.make_vec(ENV_ID, num_envs=4)
    again = record(venv, seed=42)
    assert data_equivalence(first, again, exact=True)
    assert data_equivalence(record(venv, seed=42), first, exact=True)  # reset mid-run
    # the seed reaches np_random; a list of seeds is accepted
    venv.reset(seed=7)
    a = venv.np_random.random()
    venv.reset(seed=[7, 8, 9, 10])
    assert venv.np_random.random() == a
    obs, _ = venv.reset()
    assert np.array_equal(obs, first[0][0])


def test_reset_mid_episode_restarts_every_sub_env():
    venv = gym.make_vec(ENV_ID, num_envs=3)
    obs0, info0 = venv.reset(seed=0)
    for _ in range(4):
        venv.step(np.array([2, 2, 1]))
    obs, info = venv.reset()
    assert data_equivalence((obs, info), (obs0, info0), exact=True)
    assert np.array_equal(info["steps"], [0, 0, 0])


def test_step_before_reset_raises():
    venv = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.array([2, 2]))


@pytest.mark.parametrize(
    ("actions", "error", "match"),
    [
        (np.array([2, 2, 2]), ValueError, r"shape \(4,\)"),
        (np.array([[2, 2, 2, 2]]), ValueError, r"shape \(4,\)"),
        (np.array(2), ValueError, r"shape \(4,\)"),
        (np.array([2.0, 2.0, 2.0, 2.0]), TypeError, "integer"),
        (np.array([True, False, True, True]), TypeError, "integer"),
        (np.array([2, 3, 0, 1]), ValueError, r"actions\[1\] = 3 .*Discrete\(3\)"),
        (np.array([2, 1, 0, -1]), ValueError, r"actions\[3\] = -1"),
        ([2, 2, 2, 9], ValueError, r"actions\[3\] = 9"),
    ],
)
def test_bad_actions(actions, error, match):
    venv = gym.make_vec(ENV_ID, num_envs=4)
    obs0, _ = venv.reset(seed=0)
    with pytest.raises(error, match=match):
        venv.step(actions)
    # a rejected batch changes nothing: the next valid step is that of a fresh env
    fresh = gym.make_vec(ENV_ID, num_envs=4)
    fresh.reset(seed=0)
    good = np.array([2, 1, 2, 0])
    assert data_equivalence(venv.step(good), fresh.step(good), exact=True)


def test_actions_of_any_integer_type():
    venv = gym.make_vec(ENV_ID, num_envs=3)
    reference = gym.make_vec(ENV_ID, num_envs=3)
    venv.reset(seed=0)
    reference.reset(seed=0)
    for actions in ([2, 1, 0], np.array([2, 2, 1], dtype=np.int8), np.array([1, 2, 2], np.uint32)):
        expected = reference.step(np.asarray(actions, dtype=np.int64))
        assert data_equivalence(venv.step(actions), expected, exact=True)
    sample = venv.action_space.sample()
    venv.step(sample)  # the action space's own samples are accepted


def test_action_masks_shape_and_masked_actions_end_singular():
    n_envs = 8
    venv = gym.make_vec(ENV_ID, num_envs=n_envs)
    _, infos = venv.reset(seed=0)
    masks = venv.action_masks()
    assert masks.shape == (n_envs, 3) and masks.dtype == np.bool_
    assert masks.all()  # all PSCs are admissible at the paper's start
    masks[:] = False  # a copy: changing it changes nothing in the env
    assert venv.action_masks().all()
    # walk until some PSC is masked in a running episode, then pick exactly that one
    rng = np.random.default_rng(3)
    ended = np.zeros(n_envs, dtype=bool)
    for _ in range(200):
        masks = venv.action_masks()
        candidates = np.flatnonzero(~masks.all(axis=1) & ~ended)
        if candidates.size:
            break
        _, _, terminations, truncations, _ = venv.step(choose_actions(rng, masks))
        ended = terminations | truncations
    else:
        raise AssertionError("no masked PSC seen")
    e = int(candidates[0])
    actions = np.argmax(masks, axis=1)  # admissible for everybody else
    actions[e] = int(np.flatnonzero(~masks[e])[0])
    steps_before = venv.episodes.steps[e]
    _, rewards, terminations, _, infos = venv.step(actions)
    assert terminations[e] and infos["outcome"][e] == "singular"
    assert infos["steps"][e] == steps_before and infos["energy"][e] == 0.0
    assert rewards[e] < 0 and infos["_score"][e]


# ---------------------------------------------------------------------------------------
# Gymnasium: truncation by max_episode_steps
# ---------------------------------------------------------------------------------------


def test_truncation_and_next_step_reset():
    venv = gym.make_vec(ENV_ID, num_envs=3, max_episode_steps=5)
    assert venv.episodes.max_episode_steps == 5
    obs0, info0 = venv.reset(seed=0)
    actions = np.array([2, 2, 0])  # PSC 2 runs on; PSC 0 diverges before interval 5 ends
    for t in range(1, 5):
        obs, rewards, terminations, truncations, infos = venv.step(actions)
        assert not truncations.any(), t
        if terminations[2]:
            assert infos["outcome"][2] == "diverged"
            break
    else:
        raise AssertionError("PSC 0 was expected to diverge within 4 intervals")
    for _ in range(t + 1, 6):
        obs, rewards, terminations, truncations, infos = venv.step(actions)
    # step 5: the running episodes are truncated, not terminated
    np.testing.assert_array_equal(truncations[:2], [True, True])
    np.testing.assert_array_equal(terminations[:2], [False, False])
    np.testing.assert_array_equal(infos["outcome"][:2], ["running", "running"])
    np.testing.assert_array_equal(infos["steps"][:2], [250, 250])
    assert infos["_score"][:2].all()
    np.testing.assert_array_equal(infos["score"][:2], infos["total_energy"][:2])
    # step 6: they start over, the action is ignored, reward 0 and no flags
    obs, rewards, terminations, truncations, infos = venv.step(np.array([0, 1, 2]))
    np.testing.assert_array_equal(obs[:2], obs0[:2])
    np.testing.assert_array_equal(rewards[:2], [0.0, 0.0])
    assert not terminations[:2].any() and not truncations[:2].any()
    np.testing.assert_array_equal(infos["steps"][:2], [0, 0])
    np.testing.assert_array_equal(infos["total_energy"][:2], [0.0, 0.0])
    # then they run again, and are cut again 5 steps later
    for _ in range(4):
        _, _, terminations, truncations, _ = venv.step(np.array([2, 2, 2]))
        assert not truncations[:2].any()
    _, _, terminations, truncations, _ = venv.step(np.array([2, 2, 2]))
    assert truncations[:2].all() and not terminations[:2].any()


def test_a_limit_of_k_coincides_with_completion():
    """The ids have no limit: a completing episode is terminated only, in the vector env as
    in the scalar env. A caller's limit of K fires on the completing step too: terminated
    *and* truncated, exactly as ``gym.make``'s TimeLimit reports it for the scalar env."""
    for limit, truncated_at_k in ((None, False), (20, True)):
        kwargs = {} if limit is None else {"max_episode_steps": limit}
        venv = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
        scalar = gym.make(ENV_ID, **kwargs)
        venv.reset(seed=0)
        scalar.reset(seed=0)
        for _ in range(20):
            _, _, terminations, truncations, infos = venv.step(np.array([2, 2]))
            _, _, terminated, truncated, _ = scalar.step(2)
            np.testing.assert_array_equal(terminations, [terminated] * 2)
            np.testing.assert_array_equal(truncations, [truncated] * 2)
        assert terminated and truncated is truncated_at_k, limit
        np.testing.assert_array_equal(infos["outcome"], ["completed", "completed"])


# ---------------------------------------------------------------------------------------
# The episode's length in all three envs: the scenario's K, or the caller's shorter limit
# ---------------------------------------------------------------------------------------


def episode_lengths(name, **kwargs):
    """Steps of one PSC-2 episode of scenario ``name`` in gym.make's env, gym.make_vec's
    vector env and the SB3 VecEnv, each with its end flags: (steps, terminated, truncated)."""
    env = gym.make(ENV_ID, scenario=name, **kwargs)
    env.reset(seed=0)
    steps, ended = 0, False
    while not ended:
        _, _, terminated, truncated, _ = env.step(2)
        steps, ended = steps + 1, terminated or truncated
    lengths = {"env": (steps, terminated, truncated)}
    venv = gym.make_vec(ENV_ID, num_envs=2, scenario=name, **kwargs)
    venv.reset(seed=0)
    steps, ended = 0, False
    while not ended:
        _, _, terminations, truncations, _ = venv.step(np.array([2, 2]))
        steps, ended = steps + 1, bool((terminations | truncations).all())
    lengths["make_vec"] = (steps, bool(terminations.all()), bool(truncations.all()))
    sb3 = UnderactuatedAvoidVecEnv(num_envs=2, scenario=name, **kwargs)
    sb3.reset()
    steps, ended = 0, False
    while not ended:
        _, _, dones, infos = sb3.step(np.array([2, 2]))
        steps, ended = steps + 1, bool(dones.all())
    cut = all(info["TimeLimit.truncated"] for info in infos)
    lengths["sb3"] = (steps, not cut, cut)
    return lengths


def test_a_k50_episode_runs_50_intervals_in_every_env():
    assert load_scenario("paper-k50").n_intervals == 50
    expected = (50, True, False)  # completed: terminated, not truncated
    assert episode_lengths("paper-k50") == dict.fromkeys(("env", "make_vec", "sb3"), expected)


def test_an_explicit_max_episode_steps_still_truncates_earlier():
    expected = (12, False, True)
    lengths = episode_lengths("paper-k50", max_episode_steps=12)
    assert lengths == dict.fromkeys(("env", "make_vec", "sb3"), expected)


# ---------------------------------------------------------------------------------------
# Stable-Baselines3: UnderactuatedAvoidVecEnv against DummyVecEnv of scalar envs
# ---------------------------------------------------------------------------------------


def dummy_vec_env(n_envs, **make_kwargs):
    return DummyVecEnv([lambda: gym.make(ENV_ID, **make_kwargs)] * n_envs)


def run_against_dummy_vec_env(n_envs, n_steps, seed, venv_kwargs=None, make_kwargs=None):
    venv = UnderactuatedAvoidVecEnv(num_envs=n_envs, **(venv_kwargs or {}))
    dummy = dummy_vec_env(n_envs, **(make_kwargs or {}))
    assert venv.observation_space == dummy.observation_space
    assert venv.action_space == dummy.action_space
    assert venv.num_envs == dummy.num_envs == n_envs
    venv.seed(seed)
    dummy.seed(seed)
    obs, expected = venv.reset(), dummy.reset()
    assert obs.dtype == expected.dtype == np.float32
    assert np.array_equal(obs, expected)
    rng = np.random.default_rng(seed)
    stats = {"dones": 0, "truncated": 0, "outcomes": set()}
    for t in range(n_steps):
        masks = np.stack(venv.env_method("action_masks"))
        expected_masks = np.stack(dummy.env_method("action_masks"))
        assert np.array_equal(masks, expected_masks), t
        actions = choose_actions(rng, masks)
        obs, rewards, dones, infos = venv.step(actions)
        d_obs, d_rewards, d_dones, d_infos = dummy.step(actions)
        where = f"step {t}"
        assert np.array_equal(obs, d_obs), where
        assert rewards.dtype == d_rewards.dtype == np.float32, where
        assert np.array_equal(rewards, d_rewards), (where, rewards, d_rewards)
        assert dones.dtype == d_dones.dtype == np.bool_, where
        assert np.array_equal(dones, d_dones), where
        assert isinstance(infos, list) and len(infos) == n_envs
        for e, (info, d_info) in enumerate(zip(infos, d_infos, strict=True)):
            where_e = f"{where} env {e}"
            assert ("terminal_observation" in info) == ("terminal_observation" in d_info)
            assert ("terminal_observation" in info) == dones[e], where_e
            if dones[e]:
                terminal = info["terminal_observation"]
                assert terminal.dtype == np.float32, where_e
                assert np.array_equal(terminal, d_info["terminal_observation"]), where_e
                assert venv.observation_space.contains(terminal), where_e
                truncated = info["TimeLimit.truncated"]
                assert truncated is d_info["TimeLimit.truncated"], where_e
                stats["dones"] += 1
                stats["truncated"] += truncated
                stats["outcomes"].add(info["outcome"])
            if d_info.get("TimeLimit.truncated") is False and dones[e]:
                assert "score" in d_info, where_e  # a terminated scalar episode reports it
            if dones[e]:
                assert "score" in info, where_e
            for key in ("energy", "min_clearance", "outcome", "score", "episode_min_clearance"):
                if key in info and key in d_info:
                    assert info[key] == d_info[key], (where_e, key, info[key], d_info[key])
                elif key in info:  # only the score of a truncated episode is extra here
                    assert key == "score" and info["TimeLimit.truncated"], (where_e, key)
            assert np.array_equal(info["action_mask"], d_info["action_mask"]), where_e
    return stats


def test_sb3_vec_env_matches_dummy_vec_env():
    stats = run_against_dummy_vec_env(5, 100, seed=0)
    assert stats["dones"] > 10 and {"completed", "singular"} <= stats["outcomes"]
    assert stats["truncated"] == 0  # the episodes end at K = 20 anyway


@pytest.mark.parametrize(
    ("venv_kwargs", "make_kwargs"),
    [
        ({"max_episode_steps": 5}, {"max_episode_steps": 5}),
        (
            {"scenario": "paper-k50", "virtual_force": False},
            {"scenario": "paper-k50", "virtual_force": False},
        ),
        ({"scenario": "moving-obstacle", "reward_scale": 1e-6},) * 2,
    ],
    ids=["limit-5", "paper-k50-no-vsdm", "moving-obstacle-scaled"],
)
def test_sb3_vec_env_matches_dummy_vec_env_with_other_settings(venv_kwargs, make_kwargs):
    stats = run_against_dummy_vec_env(
        4, 60, seed=1, venv_kwargs=venv_kwargs, make_kwargs=make_kwargs
    )
    assert stats["dones"] > 3
    if venv_kwargs.get("max_episode_steps") == 5:
        assert stats["truncated"] > 0


def test_sb3_vec_env_methods_and_attributes():
    n_envs = 4
    venv = UnderactuatedAvoidVecEnv(num_envs=n_envs)
    dummy = dummy_vec_env(n_envs)
    venv.reset()
    dummy.reset()
    masks = venv.env_method("action_masks")
    assert len(masks) == n_envs
    for mask, scalar in zip(masks, dummy.envs, strict=True):
        assert mask.dtype == np.bool_ and mask.shape == (3,)
        assert np.array_equal(mask, scalar.unwrapped.action_masks())
    assert len(venv.env_method("action_masks", indices=[1, 3])) == 2
    assert len(venv.env_method("action_masks", indices=2)) == 1
    with pytest.raises(AttributeError, match="no_such_method"):
        venv.env_method("no_such_method")
    assert venv.get_attr("render_mode") == dummy.get_attr("render_mode") == [None] * n_envs
    assert venv.get_attr("render_mode", indices=[0, 2]) == [None, None]
    assert venv.get_attr("virtual_force") == [True] * n_envs
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    assert venv.env_is_wrapped(Monitor) == dummy.env_is_wrapped(Monitor) == [False] * n_envs
    assert is_masking_supported(venv)
    assert venv.has_attr("action_masks") and not venv.has_attr("no_such_attribute")
    action_masks = get_action_masks(venv)
    assert action_masks.shape == (n_envs, 3) and action_masks.dtype == np.bool_
    assert np.array_equal(action_masks, get_action_masks(dummy))
    assert np.array_equal(action_masks, venv.action_masks())
    assert venv.get_images() == [None] * n_envs
    venv.close()


def test_sb3_vec_env_bad_actions():
    venv = UnderactuatedAvoidVecEnv(num_envs=3)
    venv.reset()
    with pytest.raises(ValueError, match=r"actions\[1\] = 3"):
        venv.step(np.array([2, 3, 2]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        venv.step(np.array([2, 2]))
    with pytest.raises(TypeError, match="integer"):
        venv.step(np.array([2.0, 2.0, 2.0]))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    venv.step(np.array([[2], [2], [2]]))  # SB3 policies may hand (N, 1) actions


def test_vec_monitor_and_vec_normalize_wrap_it():
    n_envs = 4
    monitored = VecMonitor(UnderactuatedAvoidVecEnv(num_envs=n_envs))
    assert is_masking_supported(monitored)
    monitored.reset()
    rng = np.random.default_rng(5)
    returns = np.zeros(n_envs)
    episodes = []
    for _ in range(60):
        actions = choose_actions(rng, get_action_masks(monitored))
        _, rewards, dones, infos = monitored.step(actions)
        returns += rewards
        for e in np.flatnonzero(dones):
            episode = infos[e]["episode"]
            assert episode["r"] == pytest.approx(returns[e], rel=1e-5)
            # the undiscounted return of an episode is -score (reward_scale 1)
            assert episode["r"] == pytest.approx(-infos[e]["score"], rel=1e-5)
            episodes.append(episode["l"])
            returns[e] = 0.0
    assert len(episodes) > 5 and max(episodes) == 20

    normalized = VecNormalize(UnderactuatedAvoidVecEnv(num_envs=n_envs), gamma=0.99)
    obs = normalized.reset()
    assert obs.shape == (n_envs, 28)
    for _ in range(30):
        obs, rewards, dones, infos = normalized.step(
            choose_actions(rng, get_action_masks(normalized))
        )
        assert obs.shape == (n_envs, 28) and np.all(np.isfinite(obs))
        assert np.all(np.abs(obs) <= normalized.clip_obs)
        assert rewards.shape == (n_envs,) and np.all(np.isfinite(rewards))
    assert normalized.obs_rms.count > 30 * n_envs


class MaskChecker(BaseCallback):
    """Asserts, at every rollout step, that the actions taken were admissible."""

    def __init__(self):
        super().__init__()
        self.checked = 0

    def _on_step(self) -> bool:
        masks, actions = self.locals["action_masks"], self.locals["actions"]
        assert masks is not None and masks.shape == (self.training_env.num_envs, 3)
        assert masks[np.arange(len(actions)), actions].all()
        self.checked += 1
        return True


def test_maskable_ppo_learns_and_respects_masks():
    from optimizers.solvers.ppo import without_log_folder

    n_envs = 4
    venv = UnderactuatedAvoidVecEnv(num_envs=n_envs, reward_scale=1e-6)
    model = MaskablePPO(
        "MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu"
    )
    without_log_folder(model)  # no empty SB3-<date> folder in the temp dir
    checker = MaskChecker()
    model.learn(total_timesteps=64, callback=checker)
    assert checker.checked == 16  # 64 timesteps over 4 envs
    assert model.num_timesteps == 64
    obs = venv.reset()
    for _ in range(40):
        masks = get_action_masks(venv)
        actions, _ = model.predict(obs, action_masks=masks, deterministic=False)
        assert masks[np.arange(n_envs), actions].all()
        obs, _, _, _ = venv.step(actions)
