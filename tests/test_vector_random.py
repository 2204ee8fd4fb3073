"""The native vector envs on random layouts: a layout per sub-env, drawn at each autoreset
from the sub-env's own stream, equal to scalar envs seeded the same way step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import DummyVecEnv

import ua_env  # noqa: F401  (registers the ids)
from ua_env.envs.episodes import EpisodeBatch
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
from ua_env.envs.vector_env import UnderactuatedAvoidVectorEnv
from ua_env.physics.model_batch import StructureError
from ua_env.scenarios.layouts import LayoutSettings, seeded_layout

RANDOM_ID = "UnderactuatedAvoidRandom-v0"


def choose_actions(rng, masks):
    """A random admissible PSC per row (PSC 0, which then ends singular, where none is)."""
    return np.array([int(rng.choice(np.flatnonzero(m))) if m.any() else 0 for m in masks])


def test_make_vec_returns_the_native_env_with_both_autoreset_modes_declared():
    venv = gym.make_vec(RANDOM_ID, num_envs=3)
    assert isinstance(venv, UnderactuatedAvoidVectorEnv)
    assert venv.episodes.random_layouts
    # as Gymnasium's own vector envs declare it: an AutoresetMode member
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    sync = gym.make_vec(RANDOM_ID, num_envs=3, vectorization_mode="sync")
    assert venv.metadata["autoreset_mode"] is sync.metadata["autoreset_mode"]
    assert UnderactuatedAvoidVecEnv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert venv.observation_space == sync.observation_space
    assert venv.action_space == sync.action_space


@pytest.mark.parametrize("num_envs, seed", [(4, 3), (9, 11)])
def test_matches_sync_vector_env_of_scalar_envs(num_envs, seed):
    """Same seeds: same layouts, observations, rewards, flags and infos, step for step,
    across many autoresets (9 envs: the parallel path of the thread policy)."""
    native = gym.make_vec(RANDOM_ID, num_envs=num_envs)
    sync = gym.make_vec(RANDOM_ID, num_envs=num_envs, vectorization_mode="sync")
    rng = np.random.default_rng(seed)
    a, b = native.reset(seed=seed), sync.reset(seed=seed)
    resets = 0
    for t in range(70):
        assert data_equivalence(a[:-1], b[:-1], exact=True), t
        for key in ("energy", "total_energy", "min_clearance", "outcome", "action_mask"):
            assert np.array_equal(a[-1][key], b[-1][key]), (t, key)
        layouts = [env.unwrapped.scenario.obstacles for env in sync.envs]
        assert [s.obstacles for s in native.scenarios] == layouts, t
        actions = choose_actions(rng, a[-1]["action_mask"])
        a, b = native.step(actions), sync.step(actions)
        resets += int(np.sum(a[2] | a[3]))
    assert resets >= 2 * num_envs
    assert len({s.obstacles for s in native.scenarios}) == num_envs


def test_reset_with_a_seed_repeats_the_layouts_and_without_one_goes_on():
    venv = gym.make_vec(RANDOM_ID, num_envs=3)
    venv.reset(seed=5)
    first = [s.obstacles for s in venv.scenarios]
    venv.reset()
    assert [s.obstacles for s in venv.scenarios] != first
    venv.reset(seed=[5, 6, 7])
    assert [s.obstacles for s in venv.scenarios] == first
    with pytest.raises(ValueError, match="2 seeds for 3 sub-envs"):
        venv.reset(seed=[1, 2])


def test_sb3_adapter_matches_dummy_vec_env_of_scalar_envs():
    n_envs = 5
    venv = UnderactuatedAvoidVecEnv(n_envs, random_layouts=True)
    dummy = DummyVecEnv([lambda: gym.make(RANDOM_ID)] * n_envs)
    venv.seed(21)
    dummy.seed(21)
    assert np.array_equal(venv.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    dones_seen = 0
    for t in range(60):
        masks = np.stack(venv.env_method("action_masks"))
        assert np.array_equal(masks, np.stack(dummy.env_method("action_masks"))), t
        actions = choose_actions(rng, masks)
        obs, rewards, dones, infos = venv.step(actions)
        d_obs, d_rewards, d_dones, d_infos = dummy.step(actions)
        assert np.array_equal(obs, d_obs), t
        assert np.array_equal(rewards, d_rewards), t
        assert np.array_equal(dones, d_dones), t
        for e in np.flatnonzero(dones):
            assert np.array_equal(
                infos[e]["terminal_observation"], d_infos[e]["terminal_observation"]
            )
        layouts = [env.unwrapped.scenario.obstacles for env in dummy.envs]
        assert [s.obstacles for s in venv.get_attr("scenario")] == layouts, t
        dones_seen += int(dones.sum())
    assert dones_seen >= 2 * n_envs


def test_vector_env_step_and_reset_conventions():
    venv = gym.make_vec(RANDOM_ID, num_envs=4)
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (4, 28) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    actions = venv.action_space.sample()
    obs, rewards, terminated, truncated, infos = venv.step(actions)
    assert venv.observation_space.contains(obs)
    assert rewards.shape == terminated.shape == truncated.shape == (4,)
    assert terminated.dtype == truncated.dtype == np.bool_
    assert all(np.asarray(infos[f"_{k}"]).all() for k in ("energy", "outcome"))
    venv.close()


def test_set_scenario_per_row_and_structure_errors():
    episodes = EpisodeBatch.for_scenario("paper", 3, random_layouts=True)
    assert episodes.models.obstacle_shape.shape[1] == LayoutSettings().max_obstacles
    layout = seeded_layout(episodes.scenario, 4)
    episodes.set_scenario(1, layout)
    assert episodes.scenarios[1] is not episodes.scenarios[0]
    assert int(episodes.models.obstacle_count[1]) == len(layout.obstacles)
    with pytest.raises(StructureError, match="number of joints"):
        episodes.set_scenario(2, "four-link")
    with pytest.raises(StructureError, match="steps per switching interval"):
        episodes.set_scenario(2, "paper-k50")


def test_a_drawn_layout_row_equals_its_compiled_model_even_after_another_arm():
    """A reset writes only a layout's obstacles into a row that holds the base's arm, and
    first puts the base back into a row that set_scenario gave another arm: every field
    of every row then equals the layout's own compiled model (padded)."""
    import dataclasses

    from ua_env.physics.model import model_for
    from ua_env.physics.model_batch import stack_models

    episodes = EpisodeBatch.for_scenario("paper", 3, random_layouts=True)
    base = episodes.scenario
    heavier = dataclasses.replace(base, arm=dataclasses.replace(base.arm, masses=(2.0, 2.0, 2.0)))
    episodes.set_scenario(1, heavier)
    episodes.seed([0, 1, 2])
    for _ in range(3):
        episodes.reset()
        capacity = int(episodes.models.obstacle_shape.shape[1])
        expected = stack_models([model_for(s)[1] for s in episodes.scenarios], capacity=capacity)
        for name, field in zip(expected._fields, expected, strict=True):
            np.testing.assert_array_equal(getattr(episodes.models, name), field, err_msg=name)
    assert all(s.arm == base.arm for s in episodes.scenarios)
