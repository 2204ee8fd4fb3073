"""``UnderactuatedAvoidRobust-v0`` on the other entries of the ``ua-robust-v2`` track, and
``ua-train-ppo --entry`` that trains on them (docs/robustness.md, "Domain-randomised PPO")."""

from __future__ import annotations

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import ua_env  # noqa: F401  (registers the ids)
from optimizers.benchmark.suite import load_suite
from optimizers.cli.train_ppo import parse_args
from optimizers.solvers.ppo.settings import VALIDATION_PLANT_SEED_BASE
from ua_env.envs.plant_draws import TRAINING_PLANT_SEED_MIN
from ua_env.rollouts.sampling import draw_plants
from ua_env.scenarios.robust_benchmark import BENCHMARK_UNCERTAINTY, benchmark_scenario

ROBUST_ID = "UnderactuatedAvoidRobust-v0"
ENTRIES = ("first-circle-physical", "middle-circle-physical")


@pytest.mark.parametrize("entry_id", ENTRIES)
def test_the_robust_id_plays_a_track_entry_with_the_benchmark_randomisation(entry_id):
    entry = load_suite("ua-robust-v2")[entry_id].scenario
    env = gym.make(ROBUST_ID, scenario=entry)
    check_env(env.unwrapped, skip_render_check=True)
    base = env.unwrapped.base_scenario
    # the entry's task (name, arm, obstacles, goal), the id's plant and uncertainty table
    assert base.name == entry_id and base.plant == "physical"
    assert base.obstacles == entry.obstacles and base.arm == entry.arm
    assert base.uncertainty == BENCHMARK_UNCERTAINTY != entry.uncertainty
    assert base.obstacles != benchmark_scenario().obstacles
    # resets draw training plants only: above the validation seeds, never a held-out draw
    heldout = {d.plant.arm for d in draw_plants(base, 300, heldout=True)}
    env.reset(seed=0)
    for _ in range(50):
        _, info = env.reset()
        assert TRAINING_PLANT_SEED_MIN <= info["plant_seed"] < 2**63
        assert env.unwrapped.plant.plant.arm not in heldout
    _, info = env.reset(options={"plant_seed": VALIDATION_PLANT_SEED_BASE})
    validation = draw_plants(base, 1, VALIDATION_PLANT_SEED_BASE)[0]
    assert env.unwrapped.plant == validation and validation.plant.arm not in heldout
    # the held-out plants are the entry's own, not the paper scenario's
    paper = {d.plant.arm for d in draw_plants(benchmark_scenario(), 300, heldout=True)}
    assert not heldout & paper


def test_ua_train_ppo_entry_trains_on_that_entry_scenario(tmp_path):
    args = parse_args(["--env-id", ROBUST_ID, "--entry", "ua-robust-v2:middle-circle-physical",
                       "--out", str(tmp_path / "run")])  # fmt: skip
    entry = load_suite("ua-robust-v2")["middle-circle-physical"].scenario
    assert args.scenario_obj == entry.with_plant("physical", BENCHMARK_UNCERTAINTY)
    assert parse_args(["--env-id", ROBUST_ID, "--entry", "ua-robust-v2:first-circle-physical"]
                      ).out.name == "ppo-robust-first-circle-physical-seed0"  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--entry", "ua-robust-v2"], "expected SUITE:ID"),
        (["--entry", "ua-robust-v2:nope"], "has no scenario 'nope'"),
        (["--entry", "no-such-suite:paper"], "no suite named 'no-such-suite'"),
        (["--entry", "ua-robust-v2:paper-physical", "--scenario", "paper"], "twice"),
    ],
)
def test_ua_train_ppo_refuses_a_bad_entry_in_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--env-id", ROBUST_ID, *argv])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("ua-train-ppo: error: --entry") and message in error


# ---------------------------------------------------------------------------------------
# Demonstrations of plants: a plan replayed on training plants (middle-circle-physical)
# ---------------------------------------------------------------------------------------
MIDDLE = "ua-robust-v2:middle-circle-physical"


def _robust_scenario(entry=MIDDLE):
    import optimizers.benchmark  # noqa: F401 - registers the suites' reader of entries
    from optimizers.common.entries import entry_scenario
    from optimizers.solvers.ppo.envs import id_scenario

    return id_scenario(ROBUST_ID, entry_scenario(entry))


def test_a_plant_set_holds_the_training_plants_on_which_the_plan_reaches_the_goal():
    import numpy as np

    from optimizers.datasets.plant_demonstrations import plant_demonstrations
    from ua_env.envs.plant_draws import draw_plant_seed

    table = plant_demonstrations(MIDDLE, 8, seed=0)
    assert table["base"] == MIDDLE
    scenario = _robust_scenario()
    best = load_suite("ua-robust-v2")["middle-circle-physical"].best_known
    plan = [int(c) for c in best.sequence]
    rng = np.random.default_rng(0)
    reached = []
    for _ in range(8):  # the evaluator, not the env, says where the plan reaches the goal
        plant_seed = draw_plant_seed(rng)
        models = ua_env.sample_models(scenario, 1, seed=plant_seed)
        if ua_env.evaluate_robustness(scenario, plan, models=models).successes:
            reached.append(plant_seed)
    assert 0 < len(reached) < 8
    assert [row["plant_seed"] for row in table["plants"]] == reached
    assert all(row["sequence"] == plan and row["energy"] > 0 for row in table["plants"])
    assert min(reached) >= TRAINING_PLANT_SEED_MIN


def test_the_packaged_plant_set_replays_on_its_plants_and_teaches_the_robust_id_only(tmp_path):
    import numpy as np

    from optimizers.solvers.ppo import load_hyperparams
    from optimizers.solvers.ppo.demonstrations import (
        check_demonstrations,
        demonstration_pairs,
        read_demonstrations,
    )
    from ua_env.envs.env import UnderactuatedAvoidEnv

    demos = read_demonstrations("middle-circle-plants")
    assert demos.option == "plant_seed" and demos.base == MIDDLE and len(demos) > 100
    scenario = _robust_scenario()
    settings = load_hyperparams(ROBUST_ID, demonstrations="middle-circle-plants", demo_coef=1.0)
    check_demonstrations(ROBUST_ID, settings, scenario)  # accepted
    with pytest.raises(ValueError, match="demonstrates base 'middle-circle-physical'"):
        check_demonstrations(ROBUST_ID, settings, benchmark_scenario())
    random_id = "UnderactuatedAvoidRandom-v0"
    with pytest.raises(ValueError, match="does not demonstrate layouts"):
        check_demonstrations(random_id, load_hyperparams(random_id, demonstrations=
                             "middle-circle-plants", demo_coef=1.0), scenario)  # fmt: skip
    plan = demos.layouts[0][1]
    leak = tmp_path / "leak.toml"
    leak.write_text(f'base = "{MIDDLE}"\n[[plants]]\nplant_seed = {VALIDATION_PLANT_SEED_BASE}\n'
                    f"sequence = {list(plan)}\n", encoding="utf-8")  # fmt: skip
    with pytest.raises(ValueError, match="below the training plants'"):
        check_demonstrations(ROBUST_ID, load_hyperparams(ROBUST_ID, demonstrations=str(leak),
                             demo_coef=1.0), scenario)  # fmt: skip
    # the pairs are the robust env's (noisy) observations along the plan on each plant
    demos.layouts = demos.layouts[:2]
    observations, actions = demonstration_pairs(demos, scenario=scenario)
    assert observations.shape == (40, 28) and actions.tolist() == list(plan) * 2
    env = UnderactuatedAvoidEnv(scenario, random_plants=True)
    for i, (plant_seed, sequence) in enumerate(demos.layouts):
        obs, _ = env.reset(options={"plant_seed": plant_seed})
        for k, psc in enumerate(sequence):
            assert np.array_equal(observations[20 * i + k], obs)
            obs, *_ = env.step(psc)
