"""PPO with real Stable-Baselines3: ``ua-train-ppo`` end to end, saved models, masks,
SIGKILL and resume, and the ``ppo`` solver. Tiny budgets throughout."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from optimizers import available_solvers, get_solver
from optimizers.cli.train_ppo import main, parse_args
from optimizers.solvers.ppo import (
    Policy,
    PPOSettings,
    evaluate_layouts,
    latest_checkpoint,
    load_hyperparams,
    load_policy,
    read_eval_curve,
    rollout_policy,
    train,
)
from ua_env import UnderactuatedAvoidEnv, load_scenario, simulate
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, HELDOUT_LAYOUT_SEEDS_V2

REPO_ROOT = Path(__file__).resolve().parents[1]
PAPER = load_scenario("paper")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# Small rollouts, frequent evaluations and checkpoints: a few thousand steps exercise it all.
TINY = {
    "n_envs": 4,
    "n_steps": 64,
    "batch_size": 128,
    "n_epochs": 2,
    "eval_freq": 1024,
    "checkpoint_freq": 1024,
}
GA_KEYS = {
    "solver",
    "seed",
    "evaluations",
    "wall_time_s",
    "best",
    "history",
    "scenario_name",
    "virtual_force",
    "settings",
    "solve_time_s",
    "command",
    "versions",
    "scenario",
}


def write_hyperparams(path: Path, **changes) -> Path:
    lines = []
    for env_id, extra in (
        ("UnderactuatedAvoid-v0", {}),
        ("UnderactuatedAvoidRandom-v0", {"n_eval_episodes": 3}),
    ):
        lines.append(f'["{env_id}"]')
        for key, value in {**TINY, **extra, **changes}.items():
            lines.append(f"{key} = {json.dumps(value)}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def ppo_command(*args: str) -> list[str]:
    return [sys.executable, "train_ppo.py", *args]


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``ua-train-ppo`` on the paper scenario, 2048 steps, every output."""
    folder = tmp_path_factory.mktemp("cli")
    hyper = write_hyperparams(folder / "hp.toml")
    out = folder / "run"
    code = main(
        [
            "--timesteps",
            "2048",
            "--seed",
            "3",
            "--out",
            str(out),
            "--hyperparams",
            str(hyper),
            "--quiet",
        ]
    )
    return code, out


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A model trained in this process (on random layouts, so masks vary), and its folder."""
    out = tmp_path_factory.mktemp("api") / "run"
    settings = load_hyperparams("UnderactuatedAvoidRandom-v0", **TINY, n_eval_episodes=2)
    run = train(
        "UnderactuatedAvoidRandom-v0", settings=settings, total_timesteps=2048, out=out, seed=1
    )
    return run, out


# ---------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------
def test_cli_writes_every_output(cli_run):
    code, out = cli_run
    assert code == 0
    names = {p.name for p in out.iterdir()}
    expected = {
        "model.pt",
        "vecnormalize.json",
        "model.json",
        "best_model.pt",
        "best_vecnormalize.json",
        "best_model.json",
        "eval_curve.csv",
        "eval_curve.png",
        "result.json",
        "trajectory.csv",
        "joint_angles.png",
        "motion.png",
        "config.json",
        "checkpoints",
    }
    assert expected <= names
    assert not [n for n in names if n.endswith((".zip", ".pkl"))]  # nothing pickled
    for png in ("eval_curve.png", "joint_angles.png", "motion.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC
    assert latest_checkpoint(out) is not None


def test_cli_result_json(cli_run):
    _, out = cli_run
    text = (out / "result.json").read_text(encoding="utf-8")
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert GA_KEYS <= set(data)
    assert data["solver"] == "ppo" and data["seed"] == 3
    best = data["best"]
    assert len(best["sequence"]) == PAPER.n_intervals
    replay = simulate(PAPER, best["sequence"])
    assert best["outcome"] == replay.outcome.label
    assert best["energy"] == pytest.approx(replay.energy, rel=1e-12)
    assert best["score"] == pytest.approx(replay.score, rel=1e-12)
    assert len(best["final_state"]) == 6
    ppo = data["ppo"]
    assert ppo["algo"] == "maskable" and ppo["policy"] == "best_model"
    assert ppo["timesteps"] >= 2048
    # evaluations: every training episode, every evaluation episode, the final rollout
    assert data["evaluations"] == ppo["training_episodes"] + ppo["eval_episodes"] + 1
    assert ppo["eval_episodes"] == len(read_eval_curve(out / "eval_curve.csv"))
    assert data["scenario"] == PAPER.to_dict()
    assert data["settings"]["n_steps"] == 64 and data["settings"]["reward_scale"] == 1e-7
    assert {"stable-baselines3", "sb3-contrib", "torch"} <= set(data["versions"])
    # the reported sequence is the best model's deterministic rollout
    again = rollout_policy(load_policy(out / "best_model.pt"), PAPER)
    assert again.sequence.tolist() == best["sequence"]


def test_cli_eval_curve(cli_run):
    _, out = cli_run
    rows = read_eval_curve(out / "eval_curve.csv")
    steps = [r["timesteps"] for r in rows]
    assert steps == sorted(set(steps)) and steps[-1] == 2048
    for row in rows:
        assert row["mean_score"] == pytest.approx(-row["mean_reward"] / 1e-7, rel=1e-9)
    best = json.loads((out / "best_model.json").read_text())
    assert -best["mean_reward"] / 1e-7 == pytest.approx(min(r["mean_score"] for r in rows))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env-id", "CartPole-v1"], "--env-id"),
        (["--scenario", "no-such-scenario"], "--scenario"),
        (["--hyperparams", "/no/such/file.toml"], "--hyperparams"),
        (["--timesteps", "0"], "--timesteps"),
        (["--seed", "-1"], "--seed"),
        (["--algo", "dqn"], "--algo"),
        (["--heldout", "5"], "--heldout"),
    ],
)
def test_bad_arguments_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        parse_args(argv)
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_unknown_hyperparameter_key_exits_2(tmp_path, capsys):
    hyper = write_hyperparams(tmp_path / "hp.toml", n_stepz=3)
    with pytest.raises(SystemExit) as info:
        parse_args(["--hyperparams", str(hyper)])
    assert info.value.code == 2
    assert "n_stepz" in capsys.readouterr().err


def test_resume_with_other_arguments_exits_2(cli_run, capsys):
    _, out = cli_run
    hyper = write_hyperparams(out.parent / "hp.toml")
    with pytest.raises(SystemExit) as info:
        main(
            [
                "--timesteps",
                "2048",
                "--seed",
                "4",
                "--out",
                str(out),
                "--hyperparams",
                str(hyper),
                "--quiet",
                "--resume",
            ]
        )
    assert info.value.code == 2
    assert "seed" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# Hyperparameters
# ---------------------------------------------------------------------------------------
def test_packaged_hyperparameters():
    # what docs/rl.md promises: 300k steps on the paper scenario, 2.4M on random layouts
    # with 100 validation layouts picking the best model
    steps = {"UnderactuatedAvoid-v0": 300_000, "UnderactuatedAvoidRandom-v0": 2_400_000}
    for env_id, total in steps.items():
        settings = load_hyperparams(env_id)
        assert settings.total_timesteps == total
        assert settings.gamma == 1.0 and settings.reward_transform == "log"
        assert settings.normalize and not settings.normalize_reward
    random = load_hyperparams("UnderactuatedAvoidRandom-v0")
    assert random.n_eval_episodes == 100
    assert random.demonstrations == "random-layouts" and random.demo_coef == 1.0
    assert random.demo_pretrain_steps == 10_000
    with pytest.raises(ValueError, match="unknown key"):
        PPOSettings.from_mapping({"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="n_envs"):
        PPOSettings(n_envs=0)
    with pytest.raises(ValueError, match="no table"):
        load_hyperparams("UnderactuatedAvoid-v9")


def test_hyperparameter_path_is_never_taken_for_the_packaged_name(tmp_path, monkeypatch):
    """``--hyperparams ppo`` names the file ./ppo, not the packaged ppo.toml."""
    monkeypatch.chdir(tmp_path)
    write_hyperparams(tmp_path / "ppo", n_envs=3)
    assert load_hyperparams("UnderactuatedAvoid-v0", "ppo").n_envs == 3
    with pytest.raises(FileNotFoundError, match="'missing.toml' does not exist"):
        load_hyperparams("UnderactuatedAvoid-v0", "missing.toml")


# ---------------------------------------------------------------------------------------
# Saved models and masks
# ---------------------------------------------------------------------------------------
def observations_and_masks(count: int = 200):
    """Observations and masks from random admissible play on held-out layouts."""
    env = UnderactuatedAvoidEnv("paper", random_layouts=True)
    rng = np.random.default_rng(0)
    obs_list, masks = [], []
    for seed in HELDOUT_LAYOUT_SEEDS:
        obs, _ = env.reset(options={"layout_seed": seed})
        done = False
        while not done:
            mask = env.action_masks()
            obs_list.append(obs)
            masks.append(mask)
            action = int(rng.choice(np.flatnonzero(mask))) if mask.any() else 0
            obs, _, done, _, _ = env.step(action)
        if len(obs_list) >= count:
            break
    return np.array(obs_list), np.array(masks)


def test_saved_model_reloads_with_its_vecnormalize(trained):
    run, out = trained
    live = Policy.from_model(run.model, "maskable")
    loaded = load_policy(out / "model.pt")
    assert loaded.algo == "maskable" and loaded.meta["num_timesteps"] == run.timesteps
    assert loaded.obs_normalizer is not None
    vec_normalize = run.model.get_vec_normalize_env()
    np.testing.assert_array_equal(loaded.obs_normalizer.mean, vec_normalize.obs_rms.mean)
    observations, masks = observations_and_masks()
    # the saved statistics normalise as SB3's own VecNormalize does, to the last bit
    np.testing.assert_array_equal(
        loaded.obs_normalizer.normalize_obs(observations),
        vec_normalize.normalize_obs(observations),
    )
    for obs, mask in zip(observations, masks, strict=True):
        assert loaded.act(obs, mask) == live.act(obs, mask)
    # without its statistics the model would see other inputs (so they are really used)
    raw = Policy(loaded.model, "maskable")
    normed = loaded.obs_normalizer.normalize_obs(observations)
    assert not np.allclose(normed, observations)
    assert raw.act(normed[0], masks[0]) == loaded.act(observations[0], masks[0])


def test_an_sb3_zip_loads_only_when_trusted(trained, tmp_path):
    from optimizers.solvers.ppo import PolicyFileError

    run, _ = trained
    path = tmp_path / "sb3.zip"
    run.model.save(path)  # SB3's own pickle-based format
    with pytest.raises(PolicyFileError, match="trust_pickle"):
        load_policy(path)
    trusted = load_policy(path, trust_pickle=True)
    live = Policy(run.model, "maskable")  # no statistics on either side
    observations, masks = observations_and_masks()
    for obs, mask in zip(observations[:20], masks[:20], strict=True):
        assert trusted.act(obs, mask) == live.act(obs, mask)


def test_policy_never_picks_a_masked_psc(trained):
    run, _ = trained
    model = run.model
    observations, masks = observations_and_masks(400)
    assert (~masks).sum() > 0, "no inadmissible PSC met: the check would be empty"
    normed = run.model.get_vec_normalize_env().normalize_obs(observations)
    for deterministic in (True, False):
        actions, _ = model.predict(normed, deterministic=deterministic, action_masks=masks)
        assert masks[np.arange(len(actions)), actions].all()
    # and the masked actions have zero probability
    with torch.no_grad():
        tensor = model.policy.obs_to_tensor(normed)[0]
        probs = model.policy.get_distribution(tensor, action_masks=masks).distribution.probs
    assert np.all(probs.numpy()[~masks] == 0)
    # over whole deterministic rollouts on layouts, with the env's own masks
    policy = Policy.from_model(model, "maskable")
    env = UnderactuatedAvoidEnv("paper", random_layouts=True)
    for seed in HELDOUT_LAYOUT_SEEDS[:10]:
        obs, _ = env.reset(options={"layout_seed": seed})
        done = False
        while not done:
            mask = env.action_masks()
            action = policy.act(obs, mask)
            assert mask[action]
            obs, _, done, _, info = env.step(action)
        assert info["outcome"] != "singular"


# ---------------------------------------------------------------------------------------
# Kill -9 and resume
# ---------------------------------------------------------------------------------------
def test_killed_training_resumes_from_its_checkpoint(tmp_path):
    hyper = write_hyperparams(tmp_path / "hp.toml", eval_freq=2048)
    out = tmp_path / "run"
    target = 8192
    args = [
        "--timesteps",
        str(target),
        "--out",
        str(out),
        "--hyperparams",
        str(hyper),
        "--quiet",
        "--no-figures",
    ]
    proc = subprocess.Popen(
        ppo_command(*args), cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 120
    try:
        while latest_checkpoint(out) is None:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "result.json").exists()
    checkpoint = latest_checkpoint(out)
    saved = json.loads(checkpoint.with_suffix(".json").read_text())
    step = saved["num_timesteps"]
    assert 0 < step < target
    before = read_eval_curve(out / "eval_curve.csv") if (out / "eval_curve.csv").exists() else []

    def resume() -> subprocess.CompletedProcess:
        return subprocess.run(
            ppo_command(*args, "--resume"),
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )

    done = resume()
    assert done.returncode == 0, done.stderr
    data = json.loads((out / "result.json").read_text())
    assert data["ppo"]["resumed_from"] == step  # continued from the checkpoint, not from 0
    assert data["ppo"]["timesteps"] >= target
    assert load_policy(out / "model.pt").meta["num_timesteps"] == data["ppo"]["timesteps"]
    # the episodes counted before the kill were carried over
    assert data["ppo"]["training_episodes"] > saved["episodes"] > 0
    rows = read_eval_curve(out / "eval_curve.csv")
    steps = [r["timesteps"] for r in rows]
    assert steps == sorted(set(steps)) and steps[-1] == data["ppo"]["timesteps"]
    kept = [r for r in before if r["timesteps"] <= step]
    assert [r["timesteps"] for r in rows[: len(kept)]] == [r["timesteps"] for r in kept]
    # a resume of the finished run trains nothing more
    again = resume()
    assert again.returncode == 0, again.stderr
    assert json.loads((out / "result.json").read_text())["ppo"]["timesteps"] == steps[-1]


# ---------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------
def test_ppo_solver_tiny_budget(tmp_path, monkeypatch):
    assert "ppo" in available_solvers()
    # SB3 left an empty tempdir/SB3-<date> folder behind every learn() without a log folder
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    solver = get_solver(
        "ppo", hyperparams={"n_envs": 2, "n_steps": 32, "batch_size": 64, "n_epochs": 2}
    )
    result = solver.solve("paper", budget=80, seed=0)
    assert result.solver == "ppo"
    assert result.evaluations <= 80
    assert result.evaluations == result.extra["training_episodes"] + 1
    assert result.extra["timesteps"] > 64  # at least one update
    assert len(result.sequence) == 20
    replay = simulate(PAPER, result.sequence)
    assert result.score == replay.score and result.rollout.outcome == replay.outcome
    assert result.history[-1] == (result.evaluations, result.score)
    assert not list(tmp_path.glob("SB3-*"))


def test_ppo_solver_plays_a_saved_model(trained):
    _, out = trained
    result = get_solver("ppo", model_path=out / "best_model.pt").solve("paper", budget=5)
    assert result.evaluations == 1
    assert result.extra["model_path"].endswith("best_model.pt")
    expected = rollout_policy(load_policy(out / "best_model.pt"), PAPER)
    assert result.sequence.tolist() == expected.sequence.tolist()


def test_ppo_solver_rejects_a_budget_of_one():
    with pytest.raises(ValueError, match="at least 2"):
        get_solver("ppo").solve("paper", budget=1)


def test_leaderboard_plays_a_saved_policy_on_the_heldout_suite(trained, tmp_path):
    """The held-out suite in the leaderboard scores a policy as ``evaluate_layouts`` does."""
    from optimizers.cli.leaderboard import main as leaderboard

    _, out = trained
    model = out / "best_model.pt"
    seeds = HELDOUT_LAYOUT_SEEDS_V2[:3]
    code = leaderboard(
        [
            "--suite", "ua-heldout-v2",
            "--scenarios", ",".join(f"layout-{s}" for s in seeds),
            "--solvers", "ppo",
            "--seeds", "0,",
            "--budget", "2",
            "--solver-settings", json.dumps({"ppo": {"model_path": str(model)}}),
            "--workers", "1",
            "--out", str(tmp_path),
            "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    expected = evaluate_layouts(load_policy(model), seeds)["rows"]
    assert sorted(r["scenario"] for r in rows) == [f"layout-{s}" for s in seeds]
    for row in rows:
        mine = next(e for e in expected if f"layout-{e['layout_seed']}" == row["scenario"])
        assert row["outcome"] == mine["outcome"]
        assert row["score"] == pytest.approx(mine["score"], rel=1e-12)
        assert " ".join(str(c) for c in row["sequence"]) == mine["sequence"]


def test_training_builds_its_distributions_unchecked_and_restores_the_checks():
    """unchecked_distributions turns torch's argument checks off inside (and back on after,
    after an error too); a masked distribution is the same number for number either way,
    and a training run leaves the checks as it found them."""
    from sb3_contrib.common.maskable.distributions import MaskableCategorical
    from torch.distributions import Distribution

    from optimizers.solvers.ppo.models import unchecked_distributions

    logits = torch.randn(64, 3, generator=torch.Generator().manual_seed(0))
    masks = torch.rand(64, 3, generator=torch.Generator().manual_seed(1)) > 0.3
    masks[:, 0] = True

    def figures():
        d = MaskableCategorical(logits=logits)
        d.apply_masking(masks)
        actions = d.sample()
        return actions, d.log_prob(actions), d.entropy()

    before = Distribution._validate_args
    torch.manual_seed(2)
    checked = figures()
    with pytest.raises(RuntimeError, match="inside"), unchecked_distributions():
        assert Distribution._validate_args is False
        torch.manual_seed(2)
        unchecked = figures()
        raise RuntimeError("inside")
    assert Distribution._validate_args == before
    for a, b in zip(checked, unchecked, strict=True):
        assert torch.equal(a, b)
    train(settings=PPOSettings(**TINY), total_timesteps=256, seed=0)
    assert Distribution._validate_args == before


def test_training_steps_adam_over_all_tensors_at_once_to_the_same_bits():
    """build_model's optimizer is Stable-Baselines3's Adam, with its settings (eps!), in the
    multi-tensor (foreach) form; on the policy's own tensors that takes the same steps, to
    the bit, as the one-tensor-at-a-time form that the recorded runs of docs/rl.md trained
    with."""
    run = train(settings=PPOSettings(**TINY), total_timesteps=256, seed=0)
    optimizer = run.model.policy.optimizer
    plain = type(run.model)("MlpPolicy", run.model.get_env(), device="cpu").policy.optimizer
    assert type(optimizer) is type(plain) is torch.optim.Adam
    ours, sb3s = dict(optimizer.defaults), dict(plain.defaults)
    assert (ours.pop("foreach"), sb3s.pop("foreach")) == (True, None)
    ours.pop("lr"), sb3s.pop("lr")  # the table's learning rate against SB3's default
    assert ours == sb3s
    trained = [p.detach().clone() for p in run.model.policy.parameters()]
    generator = torch.Generator().manual_seed(0)
    gradients = [[torch.randn(p.shape, generator=generator) for p in trained] for _ in range(20)]
    stepped = {}
    for foreach in (True, False):
        tensors = [p.clone().requires_grad_() for p in trained]
        adam = torch.optim.Adam(tensors, **{**optimizer.defaults, "foreach": foreach})
        for grads in gradients:
            for p, g in zip(tensors, grads, strict=True):
                p.grad = g.clone()
            adam.step()
        stepped[foreach] = tensors
    for start, a, b in zip(trained, stepped[True], stepped[False], strict=True):
        assert not torch.equal(a, start)
        assert torch.equal(a, b)
