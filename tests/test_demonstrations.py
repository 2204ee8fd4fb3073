"""Demonstrations from the planner (optimizers.solvers.ppo.demonstrations): the packaged set is a
set of working plans of training layouts, bad sets are refused, the pairs are the env's
own observations, and the behaviour-cloning term teaches a policy the planner's PSCs."""

from __future__ import annotations

import numpy as np
import pytest

from optimizers.cli.plan_demonstrations import main
from optimizers.solvers.ppo import load_hyperparams, train
from optimizers.solvers.ppo.demonstrations import (
    DemonstrationLoss,
    check_demonstrations,
    demonstration_pairs,
    read_demonstrations,
)
from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEED_BASE, VALIDATION_LAYOUT_SEEDS
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, HELDOUT_LAYOUT_SEEDS_V2, seeded_layout
from ua_env.scenarios.scenario import load_scenario

RANDOM_ID = "UnderactuatedAvoidRandom-v0"
PACKAGED = "random-layouts"


def _write(path, body: str, base: str = "paper"):
    path.write_text(f'base = "{base}"\n{body}', encoding="utf-8")
    return path


def _layout(seed: int, sequence) -> str:
    return f"\n[[layouts]]\nlayout_seed = {seed}\nsequence = {list(sequence)}\n"


def test_the_packaged_set_holds_working_plans_of_training_layouts():
    demos = read_demonstrations(PACKAGED)
    assert len(demos) > 100
    reserved = {*HELDOUT_LAYOUT_SEEDS, *HELDOUT_LAYOUT_SEEDS_V2,
                *range(VALIDATION_LAYOUT_SEED_BASE, 30_000)}  # fmt: skip
    assert not demos.seeds() & reserved
    base = load_scenario(demos.base)
    for seed, sequence in demos.layouts[::10]:
        result = simulate(seeded_layout(base, seed), np.asarray(sequence))
        assert result.outcome.label == "completed", seed
        assert result.min_clearance > 0


@pytest.mark.parametrize(
    "body, message",
    [
        ("", "'layouts' must be a non-empty array"),
        (_layout(40_000, [1] * 19), "must be 20 PSC indices"),
        (_layout(40_000, [1] * 19 + [3]), r"must be 20 PSC indices in 0\.\.2"),
        (_layout(-1, [1] * 20), "layout_seed must be an integer >= 0"),
        (_layout(40_000, [1] * 20) + _layout(40_000, [2] * 20), "layout 40000 is given twice"),
        ("\n[[layouts]]\nlayout_seed = 4\nsequence = [1]\nobservation = 3\n", "must hold"),
    ],
)
def test_a_bad_set_is_refused_naming_the_entry(tmp_path, body, message):
    path = _write(tmp_path / "demos.toml", body)
    with pytest.raises(ValueError, match=message):
        read_demonstrations(path)


def test_not_toml_and_an_unknown_base_are_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("base = [", encoding="utf-8")
    with pytest.raises(ValueError, match="bad.toml"):
        read_demonstrations(bad)
    with pytest.raises((ValueError, FileNotFoundError), match="nowhere"):
        read_demonstrations(_write(tmp_path / "d.toml", _layout(40_000, [1] * 20), "nowhere"))


def test_a_set_is_parsed_once_while_its_file_is_unchanged_and_each_read_is_its_own(tmp_path):
    path = _write(tmp_path / "demos.toml", _layout(40_000, [1] * 20) + _layout(40_001, [2] * 20))
    first = read_demonstrations(path)
    second = read_demonstrations(path)
    assert second.layouts is first.layouts  # one parse
    first.layouts = first.layouts[:1]  # what a caller may do to its own object
    assert read_demonstrations(path).seeds() == {40_000, 40_001}
    _write(path, _layout(40_002, [1] * 20))
    assert read_demonstrations(path).seeds() == {40_002}
    assert read_demonstrations(PACKAGED).layouts is read_demonstrations(PACKAGED).layouts


# both versions of each set: v1's and the v2 seeds beyond v1's range
@pytest.mark.parametrize(
    "seed",
    [
        HELDOUT_LAYOUT_SEEDS[3],
        HELDOUT_LAYOUT_SEEDS_V2[-1],
        VALIDATION_LAYOUT_SEED_BASE + 7,
        VALIDATION_LAYOUT_SEEDS[-1],
    ],
)
def test_a_set_that_would_leak_into_the_figures_is_refused(tmp_path, seed):
    path = _write(tmp_path / "leak.toml", _layout(seed, [1] * 20))
    settings = load_hyperparams(RANDOM_ID, demonstrations=str(path), demo_coef=1.0)
    with pytest.raises(ValueError, match=f"held-out or validation layout {seed}"):
        train(RANDOM_ID, settings=settings, total_timesteps=64)


def test_demonstrations_need_the_random_id_and_a_file():
    paper = load_hyperparams("UnderactuatedAvoid-v0", demonstrations=PACKAGED, demo_coef=1.0)
    with pytest.raises(ValueError, match="needs the random-layout id"):
        check_demonstrations("UnderactuatedAvoid-v0", paper, load_scenario("paper"))
    settings = load_hyperparams(RANDOM_ID, demonstrations="", demo_coef=1.0)
    with pytest.raises(ValueError, match="needs a demonstrations file"):
        check_demonstrations(RANDOM_ID, settings, load_scenario("paper"))
    with pytest.raises(ValueError, match=r"demo_coef must be a number in \[0, inf\), got -1.0"):
        load_hyperparams(RANDOM_ID, demo_coef=-1.0)


def test_the_pairs_are_the_envs_observations_along_each_plan():
    demos = read_demonstrations(PACKAGED)
    demos.layouts = demos.layouts[:3]
    observations, actions = demonstration_pairs(demos)
    assert observations.shape == (60, 28) and actions.tolist() == [
        c for _, sequence in demos.layouts for c in sequence
    ]
    env = UnderactuatedAvoidEnv("paper", random_layouts=True)
    for i, (seed, sequence) in enumerate(demos.layouts):
        obs, _ = env.reset(options={"layout_seed": seed})
        np.testing.assert_array_equal(observations[20 * i], obs)
        for step, psc in enumerate(sequence[:5]):
            np.testing.assert_array_equal(observations[20 * i + step], obs)
            obs, *_ = env.step(psc)


def _agreement(model, observations, actions) -> float:
    obs = model.get_vec_normalize_env().normalize_obs(observations)
    predicted, _ = model.predict(obs, deterministic=True)
    return float(np.mean(predicted == actions))


def test_the_cloning_term_teaches_the_planners_pscs():
    demos = read_demonstrations(PACKAGED)
    observations, actions = demonstration_pairs(demos)
    settings = load_hyperparams(
        RANDOM_ID, n_envs=4, n_steps=64, batch_size=256, n_epochs=4, eval_freq=0,
        checkpoint_freq=0, demo_pretrain_steps=0,
    )  # fmt: skip
    plain = train(RANDOM_ID, settings=settings.replace(demo_coef=0.0), total_timesteps=4096,
                  seed=3)  # fmt: skip
    taught = train(
        RANDOM_ID, settings=settings.replace(demonstrations=PACKAGED, demo_coef=1.0),
        total_timesteps=4096, seed=3,
    )  # fmt: skip
    assert _agreement(taught.model, observations, actions) > max(
        0.6, _agreement(plain.model, observations, actions) + 0.1
    )


def test_the_loss_falls_on_its_own_pairs():
    demos = read_demonstrations(PACKAGED)
    demos.layouts = demos.layouts[:20]
    observations, actions = demonstration_pairs(demos)
    # no cloning in the run itself, and a constant rate (the linear schedule has brought it
    # to 0 by the end of a run)
    settings = load_hyperparams(RANDOM_ID, n_envs=2, n_steps=32, batch_size=64, n_epochs=1,
                                learning_rate_schedule="constant", eval_freq=0,
                                checkpoint_freq=0, demo_coef=0.0)  # fmt: skip
    run = train(RANDOM_ID, settings=settings, total_timesteps=64, seed=0)
    loss = DemonstrationLoss(observations, actions, coef=1.0, steps=50, batch_size=64, seed=0)
    loss.init_callback(run.model)
    before = 1.0 - _agreement(run.model, observations, actions)
    loss.on_rollout_end()
    assert 1.0 - _agreement(run.model, observations, actions) < before / 2


def test_pretraining_starts_ppo_from_the_planners_pscs():
    observations, actions = demonstration_pairs(read_demonstrations(PACKAGED))
    settings = load_hyperparams(RANDOM_ID, n_envs=2, n_steps=32, batch_size=256, n_epochs=1,
                                eval_freq=0, checkpoint_freq=0, demo_coef=1.0,
                                demo_pretrain_steps=0)  # fmt: skip
    plain = train(RANDOM_ID, settings=settings, total_timesteps=64, seed=0)
    pretrained = train(RANDOM_ID, settings=settings.replace(demo_pretrain_steps=1500),
                       total_timesteps=64, seed=0)  # fmt: skip
    # the statistics hold the demonstrations (and the one rollout), not the resets alone
    assert pretrained.model.get_vec_normalize_env().obs_rms.count > len(actions)
    assert plain.model.get_vec_normalize_env().obs_rms.count < 200
    assert _agreement(pretrained.model, observations, actions) > max(
        0.75, _agreement(plain.model, observations, actions) + 0.15
    )


def test_pretraining_is_off_with_the_cloning_term_and_has_a_sane_size():
    settings = load_hyperparams(RANDOM_ID, n_envs=2, n_steps=32, batch_size=64, n_epochs=1,
                                eval_freq=0, checkpoint_freq=0, demo_coef=0.0,
                                demo_pretrain_steps=1500)  # fmt: skip
    run = train(RANDOM_ID, settings=settings, total_timesteps=64, seed=0)
    assert run.model.get_vec_normalize_env().obs_rms.count < 200  # no demonstrations seen
    with pytest.raises(ValueError, match="demo_pretrain_steps must be an integer"):
        load_hyperparams(RANDOM_ID, demo_pretrain_steps=10**9)


def test_the_command_makes_a_set_that_reads_back(tmp_path, capsys):
    out = tmp_path / "made.toml"
    assert main(["--layouts", "40000:2", "--budget", "300", "--out", str(out)]) == 0
    demos = read_demonstrations(out)
    assert demos.base == "paper" and demos.seeds() <= {40_000, 40_001}
    assert "python -m optimizers.cli.plan_demonstrations --layouts 40000:2" in out.read_text()


def test_the_command_plans_only_what_a_policy_fails(tmp_path, capsys):
    # a policy of 64 steps without the cloning, which fails layouts
    settings = load_hyperparams(RANDOM_ID, n_envs=2, n_steps=32, batch_size=64, n_epochs=1,
                                eval_freq=0, checkpoint_freq=0, demo_coef=0.0)  # fmt: skip
    train(RANDOM_ID, settings=settings, total_timesteps=64, seed=0, out=tmp_path / "run")
    model = tmp_path / "run" / "model.pt"
    out = tmp_path / "failed.toml"
    argv = ["--failed-by", str(model), "--layouts", "40000:6", "--budget", "200", "--out", str(out)]
    assert main(argv) == 0
    from optimizers.solvers.ppo.policy import evaluate_layouts, load_policy

    rows = evaluate_layouts(load_policy(model), range(40_000, 40_006))["rows"]
    failed = {r["layout_seed"] for r in rows if r["outcome"] != "completed"}
    assert failed and read_demonstrations(out).seeds() <= failed
    assert f"fails {len(failed)} of 6 layouts" in capsys.readouterr().out


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as stop:  # argparse's own refusals
        return stop.code


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--layouts", "40000"], "give START:COUNT"),
        (["--layouts", "10000:5"], "layout 10000 is a held-out or validation layout"),
        (["--layouts", "40000:1", "--budget", "0"], "argument --budget: expected a positive"),
        (["--layouts", "40000:1", "--out", "/proc/nowhere/x.toml"], "--out"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, message):
    if "--out" not in argv:
        argv = [*argv, "--out", str(tmp_path / "x.toml")]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.startswith("python -m optimizers.cli.plan_demonstrations: error:")
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "x.toml").exists()
