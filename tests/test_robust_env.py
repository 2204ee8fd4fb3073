"""``UnderactuatedAvoidRobust-v0``: a true plant per reset from the training namespace, the
nominal controller, noisy observations (docs/robustness.md, "Domain-randomised PPO")."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from stable_baselines3.common.vec_env import DummyVecEnv

import ua_env
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.envs.plant_draws import TRAINING_PLANT_SEED_MIN
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
from ua_env.envs.vector_env import UnderactuatedAvoidVectorEnv
from ua_env.physics.model import compile_model, make_workspace
from ua_env.physics.observation import observe_into
from ua_env.physics.plant import standard_normal
from ua_env.rollouts.sampling import TRAINING, draw_plants, draw_seed_sequence
from ua_env.scenarios.robust_benchmark import BENCHMARK_UNCERTAINTY, benchmark_scenario

ROBUST_ID = "UnderactuatedAvoidRobust-v0"


def choose_actions(rng, masks):
    """A random admissible PSC per row (PSC 0, which then ends singular, where none is)."""
    return np.array([int(rng.choice(np.flatnonzero(m))) if m.any() else 0 for m in masks])


def test_the_id_is_the_benchmark_setting_and_passes_check_env():
    env = gym.make(ROBUST_ID)
    base = env.unwrapped.base_scenario
    assert base == benchmark_scenario()
    assert base.name == "paper" and base.plant == "physical"
    assert base.uncertainty == BENCHMARK_UNCERTAINTY
    assert BENCHMARK_UNCERTAINTY.masses == 0.05 and BENCHMARK_UNCERTAINTY.q_noise == 1e-3
    check_env(env.unwrapped, skip_render_check=True)


def test_reset_seed_repeats_the_plants_and_the_observations():
    a, b = gym.make(ROBUST_ID), gym.make(ROBUST_ID)
    seeds_a, seeds_b = [], []
    for env, seeds in ((a, seeds_a), (b, seeds_b)):
        env.reset(seed=7)
        for _ in range(3):
            obs, info = env.reset()
            seeds.append(info["plant_seed"])
    assert seeds_a == seeds_b and len(set(seeds_a)) == 3
    obs_a, _ = a.reset(seed=11)
    obs_b, _ = b.reset(seed=11)
    for action in [2, 2, 1, 2, 0]:
        assert np.array_equal(obs_a, obs_b)
        obs_a, ra, *_ = a.step(action)
        obs_b, rb, *_ = b.step(action)
        assert ra == rb
    _, info = a.reset(seed=12)
    assert info["plant_seed"] != b.reset(seed=11)[1]["plant_seed"]


def test_each_reset_draws_a_new_true_plant_while_the_controller_stays_nominal():
    env = UnderactuatedAvoidEnv(benchmark_scenario(), random_plants=True)
    nominal = compile_model(env.base_scenario)
    arms = []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        model, plant = env.model, env.plant
        # the controller's parameters are the nominal ones ...
        assert np.array_equal(model.coupling, nominal.coupling)
        assert np.array_equal(model.lengths, nominal.lengths)
        # ... the true arm is not, and it is draw 0 of the plant seed
        assert not np.allclose(model.plant_coupling, nominal.coupling)
        assert plant.plant.arm != env.base_scenario.arm
        ratios = np.asarray(plant.plant.arm.masses) / np.asarray(env.base_scenario.arm.masses)
        assert np.all(np.abs(ratios - 1) <= 0.05)
        reference = ua_env.sample_models(env.base_scenario, 1, seed=info["plant_seed"])
        assert np.array_equal(reference.plant_coupling[0], model.plant_coupling)
        assert reference.noise_seed[0] == model.noise_seed
        arms.append(plant.plant.arm)
    assert len(set(arms)) == 4


def test_resets_draw_training_plants_only_never_the_heldout_or_validation_ones():
    scenario = benchmark_scenario()
    heldout = {d.plant.arm for d in draw_plants(scenario, 1000, heldout=True)}
    env = UnderactuatedAvoidEnv(scenario, random_plants=True)
    env.reset(seed=0)
    for _ in range(200):
        _, info = env.reset()
        seed = info["plant_seed"]
        # above every validation seed, and a training-namespace draw
        assert TRAINING_PLANT_SEED_MIN <= seed < 2**63
        assert draw_seed_sequence(scenario, 0, seed).spawn_key[0] == TRAINING
        assert env.plant.plant.arm not in heldout
    from optimizers.solvers.ppo.settings import VALIDATION_PLANT_SEED_BASE

    assert VALIDATION_PLANT_SEED_BASE + 1000 < TRAINING_PLANT_SEED_MIN
    # a named seed plays that draw, and the held-out namespace has no seed at all
    _, info = env.reset(options={"plant_seed": 20_000})
    assert info["plant_seed"] == 20_000
    assert env.plant == draw_plants(scenario, 1, 20_000)[0]
    assert env.plant.plant.arm not in heldout


def test_observations_carry_the_measurement_noise_the_controller_sees():
    env = UnderactuatedAvoidEnv(benchmark_scenario(), random_plants=True)
    obs, _ = env.reset(seed=3)
    model = env.model
    n = model.n
    seed = int(model.noise_seed)
    # at rest the true rates are zero: the observed ones are the step-0 noise draw
    expected_qd = [1e-2 * standard_normal(seed, 0, n + i) for i in range(n)]
    assert np.allclose(obs[3 * n : 4 * n], expected_qd, rtol=1e-6, atol=0)
    assert np.all(np.abs(obs[3 * n : 4 * n]) > 0)
    # and the noise-free observation of the true state differs from it
    clean = np.zeros(obs.shape)
    observe_into(model, make_workspace(model), 0.0, env.state, clean)
    assert not np.allclose(obs, clean.astype(np.float32))
    # later steps measure afresh: two steps on, the noise is another draw
    obs2, _, _, _, info = env.step(2)
    true = env.state
    step = info["steps"]
    expected = true[n:] + [1e-2 * standard_normal(seed, step, n + i) for i in range(n)]
    assert np.allclose(obs2[3 * n : 4 * n], expected, rtol=1e-5, atol=1e-6)


def test_an_episode_equals_evaluate_robustness_closed_loop_on_the_same_plant():
    """The env and the robustness evaluator play a policy of the observation the same way
    (same plant, same noisy observation, same outcome and energy)."""
    scenario = benchmark_scenario()
    n = scenario.n_joints

    def choose(observation):  # a function of the noisy observation (rates and errors)
        return int(np.argmax(np.abs(observation[2 * n : 2 * n + 3]) + observation[3 * n]))

    env = UnderactuatedAvoidEnv(scenario, random_plants=True)
    obs, info = env.reset(seed=5)
    done = False
    while not done:
        obs, _, terminated, truncated, step_info = env.step(choose(obs))
        done = terminated or truncated
    models = ua_env.sample_models(scenario, 1, seed=info["plant_seed"])
    report = ua_env.evaluate_robustness(
        scenario,
        lambda observations, measured, interval: np.array(
            [choose(o) for o in observations], dtype=np.int64
        ),
        models=models,
    )
    total = step_info["total_energy"]
    assert int(report.outcome[0]) == int(env.outcome)
    assert report.energy[0] == pytest.approx(total, rel=1e-12)


@pytest.mark.parametrize("num_envs, seed", [(3, 4), (9, 2)])
def test_native_vector_env_rows_equal_scalar_envs_seeded_the_same(num_envs, seed):
    native = gym.make_vec(ROBUST_ID, num_envs=num_envs)
    sync = gym.make_vec(ROBUST_ID, num_envs=num_envs, vectorization_mode="sync")
    assert isinstance(native, UnderactuatedAvoidVectorEnv) and native.episodes.random_plants
    rng = np.random.default_rng(seed)
    a, b = native.reset(seed=seed), sync.reset(seed=seed)
    resets = 0
    for t in range(50):
        assert data_equivalence(a[:-1], b[:-1], exact=True), t
        for key in ("energy", "total_energy", "outcome", "action_mask"):
            assert np.array_equal(a[-1][key], b[-1][key]), (t, key)
        plant_seeds = [env.unwrapped.plant_seed for env in sync.envs]
        assert native.episodes.plant_seeds == plant_seeds, t
        actions = choose_actions(rng, a[-1]["action_mask"])
        a, b = native.step(actions), sync.step(actions)
        resets += int(np.sum(a[2] | a[3]))
    assert resets >= num_envs


def test_sb3_adapter_rows_equal_dummy_vec_env_of_scalar_envs():
    n_envs = 3
    venv = UnderactuatedAvoidVecEnv(n_envs, benchmark_scenario(), random_plants=True)
    dummy = DummyVecEnv([lambda: gym.make(ROBUST_ID)] * n_envs)
    venv.seed(8)
    dummy.seed(8)
    assert np.array_equal(venv.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    for t in range(45):
        masks = np.stack(venv.env_method("action_masks"))
        assert np.array_equal(masks, np.stack(dummy.env_method("action_masks"))), t
        actions = choose_actions(rng, masks)
        obs, rewards, dones, _ = venv.step(actions)
        d_obs, d_rewards, d_dones, _ = dummy.step(actions)
        assert np.array_equal(obs, d_obs) and np.array_equal(rewards, d_rewards), t
        assert np.array_equal(dones, d_dones), t


def test_bad_options_get_clear_errors():
    physical = benchmark_scenario()
    with pytest.raises(TypeError, match="random_plants must be True or False"):
        UnderactuatedAvoidEnv(physical, random_plants="yes")
    with pytest.raises(ValueError, match="needs the physical plant"):
        UnderactuatedAvoidEnv("paper", random_plants=True)
    with pytest.raises(ValueError, match="empty \\[uncertainty\\] table"):
        UnderactuatedAvoidEnv("paper", random_plants=True, plant="physical")
    with pytest.raises(ValueError, match="cannot be combined"):
        UnderactuatedAvoidEnv(physical, random_plants=True, random_layouts=True)
    with pytest.raises(ValueError, match="uncertainty needs random_plants=True"):
        UnderactuatedAvoidEnv("paper", plant="physical", uncertainty={"masses": 0.1})
    with pytest.raises(ua_env.ScenarioError, match="uncertainty.masses must be >= 0"):
        UnderactuatedAvoidEnv("paper", random_plants=True, plant="physical",
                              uncertainty={"masses": -0.1})  # fmt: skip
    with pytest.raises(ValueError, match="uncertainty needs random_plants=True"):
        UnderactuatedAvoidVecEnv(2, "paper", plant="physical", uncertainty={"masses": 0.1})
    with pytest.raises(ValueError, match="needs the physical plant"):
        gym.make_vec("UnderactuatedAvoid-v0", num_envs=2, random_plants=True)
    env = gym.make(ROBUST_ID)
    for bad in (-1, 2**63, 1.5, "3"):
        with pytest.raises((ValueError, TypeError), match="plant_seed"):
            env.reset(options={"plant_seed": bad})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"plant": 3})
    with pytest.raises(ValueError, match="'plant_seed' needs random_plants=True"):
        gym.make("UnderactuatedAvoid-v0").reset(options={"plant_seed": 3})
    # a custom table through the id's arguments
    custom = gym.make(ROBUST_ID, uncertainty={"masses": 0.2})
    assert custom.unwrapped.base_scenario.uncertainty == ua_env.Uncertainty(masses=0.2)
    assert custom.unwrapped.base_scenario == dataclasses.replace(
        physical, uncertainty=ua_env.Uncertainty(masses=0.2)
    )


# ---------------------------------------------------------------------------------------
# PPO on the robust id: validation plants, the held-out report, the closed-loop adapter
# ---------------------------------------------------------------------------------------
TINY = {"n_envs": 4, "n_steps": 64, "batch_size": 128, "n_epochs": 2, "eval_freq": 1024,
        "checkpoint_freq": 1024, "n_eval_episodes": 3}  # fmt: skip


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    """``ua-train-ppo --env-id UnderactuatedAvoidRobust-v0``, 2048 steps, 3 held-out plants."""
    import json

    from optimizers.cli.train_ppo import main

    folder = tmp_path_factory.mktemp("robust")
    lines = [f'["{ROBUST_ID}"]'] + [f"{k} = {json.dumps(v)}" for k, v in TINY.items()]
    hyper = folder / "hp.toml"
    hyper.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out = folder / "run"
    argv = ["--env-id", ROBUST_ID, "--timesteps", "2048", "--seed", "2", "--out", str(out),
            "--hyperparams", str(hyper), "--heldout", "3", "--quiet", "--no-figures"]  # fmt: skip
    return main(argv), out


def test_ua_train_ppo_trains_on_the_robust_id_and_reports_heldout_plants(robust_run):
    import json

    code, out = robust_run
    assert code == 0
    config = json.loads((out / "config.json").read_text())
    assert config["scenario"]["plant"] == "physical"
    assert config["scenario"]["uncertainty"] == BENCHMARK_UNCERTAINTY.to_dict()
    assert (out / "best_model.pt").is_file()
    heldout = json.loads((out / "heldout_plants.json").read_text())
    assert heldout["heldout"] is True and heldout["n_models"] == 3
    result = json.loads((out / "result.json").read_text())
    assert result["heldout_plants"]["successes"] == heldout["successes"]


def test_the_evaluation_env_plays_the_validation_plants_in_turn():
    from optimizers.solvers.ppo import load_hyperparams, make_eval_env
    from optimizers.solvers.ppo.envs import id_scenario
    from optimizers.solvers.ppo.settings import VALIDATION_PLANT_SEED_BASE

    settings = load_hyperparams(ROBUST_ID, n_eval_episodes=2)
    venv = make_eval_env(ROBUST_ID, id_scenario(ROBUST_ID), settings)
    seeds = []
    for _ in range(3):
        venv.reset()
        seeds.append(venv.get_attr("plant_seed")[0])
    base = VALIDATION_PLANT_SEED_BASE
    assert seeds == [base, base + 1, base]


def test_closed_loop_policy_equals_the_policy_played_in_the_env(robust_run):
    """A trained policy scored by evaluate_robustness (closed loop, masks from the measured
    state) makes the same choices as in the env on the same plant."""
    from optimizers.solvers.ppo import load_policy

    _, out = robust_run
    policy = load_policy(out / "best_model.pt")
    scenario = benchmark_scenario()
    for plant_seed in (20_000, 20_007):
        env = UnderactuatedAvoidEnv(scenario, random_plants=True)
        obs, info = env.reset(options={"plant_seed": plant_seed})
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, env.action_masks()))
            done = terminated or truncated
        report = ua_env.evaluate_robustness(
            scenario, policy.closed_loop(scenario),
            models=ua_env.sample_models(scenario, 1, seed=plant_seed),
        )  # fmt: skip
        assert int(report.outcome[0]) == int(env.outcome)
        assert report.energy[0] == pytest.approx(info["total_energy"], rel=1e-12)
