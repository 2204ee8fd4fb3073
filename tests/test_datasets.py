"""Expert datasets in Minari's format (``ua-datasets``, optimizers.datasets.expert): written
and read back through Minari itself, every episode what a replay of its plan gives."""

from __future__ import annotations

import json
import os

import minari
import numpy as np
import pytest

from optimizers.datasets.command import main
from optimizers.datasets.expert import (
    PSC_DATASET,
    TORQUE_DATASET,
    ExpertPlan,
    episode_layout_seeds,
    minari_root,
    plan_torques,
    write_datasets,
)
from ua_env.rollouts.simulate import simulate
from ua_env.rollouts.torques import simulate_torques
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2, seeded_layout
from ua_env.scenarios.scenario import load_scenario
from ua_env.scenarios.torque_task import TORQUE_LIMITS


@pytest.fixture(scope="module")
def plans():
    from optimizers.solvers.ppo.demonstrations import read_demonstrations

    sequences = dict(read_demonstrations("random-layouts").layouts)
    # 40009's plan misses the goal; the others reach it, 44071's collides on the physical
    # plant, and of 44102's and 44103's torque replays 44102's reaches the goal
    seeds = (40009, 44071, 44102, 44103)
    return [ExpertPlan(seed, sequences[seed], "receding") for seed in seeds]


@pytest.fixture(scope="module")
def written(plans, tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets") / "minari"
    summary = write_datasets(plans, root)
    return root, summary


def test_psc_dataset_round_trips(plans, written):
    root, summary = written
    with minari_root(root):
        dataset = minari.load_dataset(PSC_DATASET)
        env = dataset.recover_environment()
    base = load_scenario("paper")
    reaching = [p for p in plans if simulate(seeded_layout(base, p.layout_seed),
                                             p.sequence).reached_goal]  # fmt: skip
    assert [p.layout_seed for p in reaching] == [44071, 44102, 44103]
    assert dataset.total_episodes == summary["psc"]["episodes"] == 3
    assert summary["psc"]["plans_left_out"] == 1
    assert episode_layout_seeds(dataset) == [p.layout_seed for p in reaching]
    assert env.spec.id == "UnderactuatedAvoidRandom-v0"
    for plan, episode in zip(reaching, dataset.iterate_episodes(), strict=True):
        assert episode.actions.tolist() == list(plan.sequence)
        result = simulate(seeded_layout(base, plan.layout_seed), plan.sequence)
        assert -episode.rewards.sum() == pytest.approx(result.energy, rel=1e-12)
        assert episode.terminations[-1] and not episode.terminations[:-1].any()
        obs, _ = env.reset(options={"layout_seed": plan.layout_seed})
        np.testing.assert_array_equal(episode.observations[0], obs)
        for t, action in enumerate(episode.actions):
            obs, reward, *_ = env.step(int(action))
            assert reward == episode.rewards[t]
            np.testing.assert_array_equal(episode.observations[t + 1], obs)


def test_torque_dataset_round_trips(plans, written):
    root, summary = written
    with minari_root(root):
        dataset = minari.load_dataset(TORQUE_DATASET)
        env = dataset.recover_environment()
    assert episode_layout_seeds(dataset) == [44102, 44103]
    limits = summary["torque"]["torque_limits"]
    np.testing.assert_array_equal(dataset.action_space.high, np.float32(limits))
    assert limits[0] > TORQUE_LIMITS[0]  # these layouts need more than the paper task's motors
    assert summary["torque"]["replays_reached_goal"] == 1
    assert summary["torque"]["plans_left_out"] == 2
    base = load_scenario("paper")
    for seed, episode in zip([44102, 44103], dataset.iterate_episodes(), strict=True):
        sequence = next(p.sequence for p in plans if p.layout_seed == seed)
        torques, result = plan_torques("paper", ExpertPlan(seed, sequence, "receding"))
        assert result.reached_goal and episode.actions.shape == torques.shape == (1000, 2)
        np.testing.assert_allclose(episode.actions, torques, rtol=1e-6, atol=1e-7)
        assert np.abs(episode.actions).max(axis=0).tolist() <= list(np.float32(limits))
        # the episode is simulate_torques of its own actions, step for step
        physical = seeded_layout(base, seed).with_plant("physical")
        replay = simulate_torques(physical, episode.actions.astype(np.float64))
        assert -episode.rewards.sum() == pytest.approx(replay.score, rel=1e-9)
        env.reset(options={"layout_seed": seed})
        for t in (0, 1, 2):
            _, reward, *_ = env.step(episode.actions[t])
            assert reward == episode.rewards[t]


def demonstration_file(tmp_path, seeds):
    from optimizers.solvers.ppo.demonstrations import read_demonstrations

    sequences = dict(read_demonstrations("random-layouts").layouts)
    sequences[HELDOUT_LAYOUT_SEEDS_V2[0]] = sequences[44102]
    lines = ['base = "paper"']
    for seed in seeds:
        lines += ["[[layouts]]", f"layout_seed = {seed}",
                  f"sequence = {list(sequences[seed])}"]  # fmt: skip
    path = tmp_path / "plans.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_command_writes_under_out_only_and_refuses_to_overwrite(tmp_path, capsys,
                                                                   monkeypatch):  # fmt: skip
    monkeypatch.delenv("MINARI_DATASETS_PATH", raising=False)
    plans = demonstration_file(tmp_path, [44102, 40009])
    out = tmp_path / "out"
    assert main(["--plans", str(plans), "--kinds", "psc", "--out", str(out)]) == 0
    summary = json.loads((out / "datasets.json").read_text())
    assert summary["datasets"]["psc"]["episodes"] == 1
    assert sorted(p.name for p in out.iterdir()) == ["datasets.json", "minari"]
    assert "MINARI_DATASETS_PATH" not in os.environ  # restored
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(["--plans", str(plans), "--kinds", "psc", "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists; pass --force" in err
    assert main(["--plans", str(plans), "--kinds", "psc", "--out", str(out), "--force"]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--layouts", "10000:1"], "held-out or validation layout"),
        (["--layouts", "50000:1", "--kinds", "psc,images"], "--kinds must list"),
        (["--layouts", "50000:1", "--count", "3"], "--count goes with --plans"),
        (["--layouts", "50000"], "START:COUNT"),
        (["--plans", "no-such-set"], "no-such-set"),
        ([], "one of the arguments --layouts --plans is required"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out" / "minari").exists()


def test_a_held_out_layout_in_a_plans_file_is_refused(tmp_path, capsys):
    plans = demonstration_file(tmp_path, [44102, HELDOUT_LAYOUT_SEEDS_V2[0]])
    with pytest.raises(SystemExit) as exit_info:
        main(["--plans", str(plans), "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert f"layout {HELDOUT_LAYOUT_SEEDS_V2[0]} is a held-out" in capsys.readouterr().err
