"""Behaviour cloning from the Minari expert datasets (optimizers.datasets.cloning): the
policies learn the experts' actions and are scored through the real envs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optimizers.datasets.cloning import (
    CloningSettings,
    dataset_pairs,
    evaluate_cloned,
    load_expert_dataset,
    main,
    train_cloning,
)
from optimizers.datasets.command import main as datasets_main
from optimizers.solvers.ppo.policy import evaluate_layouts
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

#: Training layouts whose packaged plans reach the goal on both plants (44102's torque
#: replay too), see tests/test_datasets.py.
SEEDS = (44102, 44103)


@pytest.fixture(scope="module")
def datasets_dir(tmp_path_factory):
    from optimizers.solvers.ppo.demonstrations import read_demonstrations

    sequences = dict(read_demonstrations("random-layouts").layouts)
    folder = tmp_path_factory.mktemp("bc")
    lines = ['base = "paper"']
    for seed in SEEDS:
        lines += ["[[layouts]]", f"layout_seed = {seed}", f"sequence = {list(sequences[seed])}"]
    (folder / "plans.toml").write_text("\n".join(lines) + "\n")
    out = folder / "out"
    assert datasets_main(["--plans", str(folder / "plans.toml"), "--out", str(out)]) == 0
    return out


def test_the_classifier_clones_the_expert_and_replays_its_plan(datasets_dir):
    dataset = load_expert_dataset(datasets_dir, "psc")
    observations, actions = dataset_pairs(dataset)
    assert observations.shape == (40, 28) and actions.dtype == np.int64
    settings = CloningSettings(hidden=(64, 64), epochs=600, batch_size=16, seed=0)
    policy, losses = train_cloning(observations, actions, dataset.action_space, settings)
    assert losses[-1] < 0.1 * losses[0]
    predicted = [policy.act(obs) for obs in observations]
    assert predicted == actions.tolist()
    # closed loop on its own training layouts: the expert's sequences, to the goal
    rows = evaluate_layouts(policy, SEEDS)["rows"]
    assert [r["reached_goal"] for r in rows] == [True, True]
    episodes = list(dataset.iterate_episodes())
    assert [r["sequence"] for r in rows] == [" ".join(map(str, e.actions)) for e in episodes]
    # a mask that admits one PSC only is obeyed
    assert policy.act(observations[0], np.array([False, True, False])) == 1
    with pytest.raises(ValueError, match="observes 28 numbers, the layouts gives 37"):
        policy.check_fits(37, "the layouts")


def test_a_run_is_seeded_and_scored_on_held_out_layouts(datasets_dir):
    dataset = load_expert_dataset(datasets_dir, "psc")
    observations, actions = dataset_pairs(dataset)
    settings = CloningSettings(hidden=(16,), epochs=5, seed=3)
    runs = [train_cloning(observations, actions, dataset.action_space, settings)[1]
            for _ in range(2)]  # fmt: skip
    assert runs[0] == runs[1]
    policy, _ = train_cloning(observations, actions, dataset.action_space, settings)
    result = evaluate_cloned(policy, HELDOUT_LAYOUT_SEEDS_V2[:3])
    assert result["layouts"] == len(result["rows"]) == 3
    low, high = result["success_wilson_95"]
    assert low <= result["success_rate"] <= high
    assert result["reached_goal"] == sum(r["reached_goal"] for r in result["rows"])


def test_the_regressor_learns_torques_within_the_limits(datasets_dir):
    dataset = load_expert_dataset(datasets_dir, "torque")
    observations, actions = dataset_pairs(dataset)
    assert observations.shape == (2000, 28) and actions.shape == (2000, 2)
    settings = CloningSettings(hidden=(64, 64), epochs=30, batch_size=128, seed=0)
    policy, losses = train_cloning(observations, actions, dataset.action_space, settings)
    assert losses[-1] < 0.3 * losses[0]
    limits = dataset.action_space.high
    predicted = np.array([policy.act(obs) for obs in observations[::50]])
    assert np.all(np.abs(predicted) <= limits)
    error = np.abs(predicted - actions[::50]).mean() / np.abs(actions[::50]).mean()
    assert error < 0.5
    with pytest.raises(ValueError, match="pass env"):
        evaluate_cloned(policy, HELDOUT_LAYOUT_SEEDS_V2[:1])
    result = evaluate_cloned(policy, HELDOUT_LAYOUT_SEEDS_V2[:1], env=dataset.recover_environment())
    assert result["layouts"] == 1 and result["rows"][0]["outcome"] in (
        "completed", "collision", "diverged")  # fmt: skip


def test_the_command_writes_its_summary_and_refuses_bad_input(datasets_dir, tmp_path, capsys):
    out = tmp_path / "bc.json"
    args = ["--datasets", str(datasets_dir), "--epochs", "2", "--heldout", "2", "--seeds", "0,1"]
    assert main([*args, "--out", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert [r["seed"] for r in summary["runs"]] == [0, 1] and summary["pairs"] == 40
    capsys.readouterr()
    for bad, message in [
        (["--datasets", str(tmp_path)], "no psc dataset"),
        ([*args, "--heldout", "101"], "--heldout is at most 100"),
        ([*args[:-2], "--seeds", "0,0"], "distinct seeds"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main(bad)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
