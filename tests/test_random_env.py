"""UnderactuatedAvoidRandom-v0: a new obstacle layout at every reset, held-out layout seeds."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ua_env  # noqa: F401  (registers the ids)
from ua_env import UnderactuatedAvoidEnv, load_scenario, simulate
from ua_env.physics.dynamics import ArmDynamics
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, LayoutSettings, layout_rng, seeded_layout

RANDOM_ID = "UnderactuatedAvoidRandom-v0"
PAPER = load_scenario("paper")


def obstacles(env) -> tuple:
    return env.unwrapped.scenario.obstacles


def layouts_after_resets(seed: int, count: int) -> list[tuple]:
    env = gym.make(RANDOM_ID)
    env.reset(seed=seed)
    found = [obstacles(env)]
    for _ in range(count - 1):
        env.reset()
        found.append(obstacles(env))
    return found


def play_masked(env, rng, obs):
    """Random admissible PSCs to the end; the observations seen."""
    seen = [obs]
    while True:
        mask = env.unwrapped.action_masks()
        action = int(rng.choice(np.flatnonzero(mask))) if mask.any() else 0
        obs, _, terminated, truncated, _ = env.step(action)
        seen.append(obs)
        if terminated or truncated:
            return seen


def config_clearance(scenario, state) -> float:
    """Smallest link-circle distance of a configuration, computed here from scratch [m]."""
    joints = ArmDynamics(scenario.arm).joint_positions(np.asarray(state[: scenario.n_joints]))
    best = np.inf
    for circle in scenario.obstacles:
        c = np.asarray(circle.center)
        for a, b in zip(joints[:-1], joints[1:], strict=True):
            s = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            best = min(best, np.linalg.norm(a + s * (b - a) - c) - circle.radius)
    return float(best)


# ---------------------------------------------------------------------------------------
# Registration and the API checkers
# ---------------------------------------------------------------------------------------
def test_registered_as_scenario_plus_settings():
    spec = gym.spec(RANDOM_ID)
    assert spec.entry_point == "ua_env.envs.env:UnderactuatedAvoidEnv"
    assert spec.kwargs == {"scenario": "paper", "random_layouts": True}
    assert spec.max_episode_steps is None  # every episode ends after the scenario's K
    # the native vector env runs a layout per sub-env: both ids have it
    assert spec.vector_entry_point == gym.spec("UnderactuatedAvoid-v0").vector_entry_point
    assert spec.vector_entry_point == "ua_env.envs.vector_env:UnderactuatedAvoidVectorEnv"


def test_gymnasium_check_env():
    env = gym.make(RANDOM_ID)
    gym_check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env():
    sb3_check_env(gym.make(RANDOM_ID).unwrapped, warn=True)


def test_make_vec_sync_mode_draws_new_layouts_at_autoreset():
    # gym.make_vec's default is the native vector env (tests/test_vector_random.py); the
    # sync mode, Gymnasium's SyncVectorEnv of scalar envs, works as well
    venv = gym.make_vec(RANDOM_ID, num_envs=2, vectorization_mode="sync")
    assert isinstance(venv, gym.vector.SyncVectorEnv)
    obs, info = venv.reset(seed=3)
    assert obs.shape == (2, 28)
    first = [e.unwrapped.scenario.obstacles for e in venv.envs]
    assert first[0] != first[1]  # sub-envs are seeded seed, seed + 1
    for _ in range(25):  # past one episode: autoreset draws new layouts
        obs, reward, terminated, truncated, info = venv.step(np.array([2, 2]))
        assert venv.single_observation_space.contains(obs[0])
    assert [e.unwrapped.scenario.obstacles for e in venv.envs] != first
    venv.close()


# ---------------------------------------------------------------------------------------
# Layouts: fresh at every reset, reproducible from the seed, held-out seeds
# ---------------------------------------------------------------------------------------
def test_resets_draw_different_layouts_and_a_seed_repeats_them():
    first = layouts_after_resets(seed=11, count=6)
    assert len(set(first)) == 6  # every reset a new layout
    assert all(1 <= len(layout) <= 3 for layout in first)
    assert layouts_after_resets(seed=11, count=6) == first
    assert layouts_after_resets(seed=12, count=6) != first


def test_layout_seed_option_is_reproducible_and_leaves_np_random_alone():
    env = gym.make(RANDOM_ID)
    _, info = env.reset(seed=5, options={"layout_seed": 42})
    assert info["layout_seed"] == 42
    assert env.unwrapped.layout_seed == 42
    assert env.unwrapped.scenario == seeded_layout(PAPER, 42)
    assert env.unwrapped.scenario.name == "paper-layout42"
    layout_42 = obstacles(env)
    env.reset()
    after = obstacles(env)
    assert env.unwrapped.layout_seed is None
    # Same layout from another env in another state, and the np_random stream was not
    # used by the seeded reset: the next unseeded draw is the seed's first draw.
    other = gym.make(RANDOM_ID)
    other.reset(seed=999)
    _, info = other.reset(options={"layout_seed": 42})
    assert obstacles(other) == layout_42
    assert layouts_after_resets(seed=5, count=1)[0] == after
    # Without the option the info carries no layout_seed.
    _, info = env.reset()
    assert "layout_seed" not in info


def test_layout_seed_episode_matches_simulate():
    env = gym.make(RANDOM_ID)
    env.reset(options={"layout_seed": 7})
    sequence = [2, 2, 0, 1] * 5
    total = 0.0
    for action in sequence:
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    result = simulate(seeded_layout(PAPER, 7), sequence)
    assert info["outcome"] == result.outcome.label
    assert total == pytest.approx(-result.score, rel=1e-12)


def test_a_reset_model_equals_its_layouts_compiled_model_and_fills_no_cache():
    """A reset writes only the drawn layout's obstacles into the base's model: every field
    (values, dtypes, shapes) equals the layout's own compiled model, for drawn and seeded
    layouts of one to three obstacles, and model_for's cache, which serves the scenarios
    users name, does not fill with one-off layouts."""
    from ua_env.physics.model import _cached_model, compile_model

    env = gym.make(RANDOM_ID).unwrapped
    env.reset(seed=3)
    cached = _cached_model.cache_info().currsize
    counts = set()
    for options in [None] * 12 + [{"layout_seed": s} for s in (0, 7, 10_000)]:
        env.reset(options=options)
        expected = compile_model(env.scenario)
        counts.add(len(env.scenario.obstacles))
        for name, field in zip(expected._fields, expected, strict=True):
            got = getattr(env.model, name)
            if isinstance(field, np.ndarray):
                assert got.dtype == field.dtype, name
                np.testing.assert_array_equal(got, field, err_msg=name, strict=True)
            else:
                assert got == field and type(got) is type(field), name
    assert counts == {1, 2, 3}
    assert _cached_model.cache_info().currsize == cached


def test_heldout_seeds_are_fixed():
    assert HELDOUT_LAYOUT_SEEDS == tuple(range(10_000, 10_100))
    # The first held-out layout, frozen: a change to the drawing code shows up here.
    layout = seeded_layout(PAPER, HELDOUT_LAYOUT_SEEDS[0])
    assert [(c.center, c.radius) for c in layout.obstacles] == [((-0.3296, 0.0935), 0.052)]
    # layout_rng keys its streams apart from plain integer seeds
    assert layout_rng(10_000).random() != np.random.default_rng(10_000).random()


def test_training_resets_do_not_draw_heldout_layouts():
    heldout = {seeded_layout(PAPER, s).obstacles for s in HELDOUT_LAYOUT_SEEDS}
    env = gym.make(RANDOM_ID)
    env.reset(seed=0)
    for _ in range(200):
        assert obstacles(env) not in heldout
        env.reset()


def test_obstacles_stay_out_of_the_dangerous_zone_at_start_and_goal():
    env = gym.make(RANDOM_ID)
    d_r = PAPER.vsdm.danger_distance
    for i in range(50):
        _, info = env.reset(seed=i)
        scenario = env.unwrapped.scenario
        assert config_clearance(scenario, scenario.start) > d_r
        assert config_clearance(scenario, scenario.goal) > d_r
        assert info["episode_min_clearance"] > d_r
        assert all(np.hypot(*c.center) > c.radius + d_r for c in scenario.obstacles)


def test_observation_space_fixed_and_observations_inside_it():
    env = gym.make(RANDOM_ID)
    fixed = gym.make("UnderactuatedAvoid-v0").observation_space
    space = env.observation_space
    assert space == fixed
    low, high = space.low.copy(), space.high.copy()
    rng = np.random.default_rng(0)
    for i in range(50):
        obs, _ = env.reset(seed=100 + i)
        for o in play_masked(env, rng, obs):
            assert space.contains(o), (i, o)
        assert env.observation_space is space
        assert np.array_equal(space.low, low) and np.array_equal(space.high, high)


def test_the_env_pickles_mid_episode():
    env = gym.make(RANDOM_ID).unwrapped
    env.reset(seed=4)
    env.step(2)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.scenario == env.scenario
    for action in (2, 0, 2):
        a = env.step(action)
        b = clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    env.reset()
    clone.reset()
    assert clone.scenario == env.scenario  # np_random travelled along


def test_layout_settings_and_bad_options():
    settings = LayoutSettings(min_obstacles=2, max_obstacles=2)
    env = UnderactuatedAvoidEnv("paper", random_layouts=True, layout_settings=settings)
    for seed in range(5):
        env.reset(seed=seed)
        assert len(env.scenario.obstacles) == 2
    assert env.base_scenario == PAPER
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"layout": 3})
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="layout_seed"):
            env.reset(options={"layout_seed": bad})
    fixed = UnderactuatedAvoidEnv("paper")
    with pytest.raises(ValueError, match="random_layouts=True"):
        fixed.reset(options={"layout_seed": 3})
    fixed.reset(options={})
    assert fixed.scenario == PAPER
    with pytest.raises(ValueError, match="needs random_layouts=True"):
        UnderactuatedAvoidEnv("paper", layout_settings=settings)
    with pytest.raises(TypeError, match="random_layouts"):
        UnderactuatedAvoidEnv("paper", random_layouts="yes")


def test_fixed_env_unchanged_by_the_option():
    env = gym.make("UnderactuatedAvoid-v0")
    env.reset(seed=0)
    assert env.unwrapped.scenario == PAPER
    env.reset(seed=1)
    assert env.unwrapped.scenario == PAPER
