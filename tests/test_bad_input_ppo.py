"""Bad input, the last classes: worker caps of the commands, PPO's saved files
(normaliser, sidecar and checkpoint fields, demonstrations), the policy's observation
size, the seed selection's output folder and summary, and SB3's log folders. Each case is
one line naming the problem (exit 2 for the commands), and nothing finished is lost."""

from __future__ import annotations

import os

import pytest
from helpers_bad_files import LB_TINY, exits_2, one_line_error

from optimizers.cli.args import MAX_CLUSTER_WORKERS, max_processes

# -- caps on --workers and --jobs, before any work ------------------------------------------


@pytest.mark.parametrize("count", [max_processes() + 1, 100_000, 10**30])
def test_ua_leaderboard_caps_its_local_workers(tmp_path, capsys, count):
    from optimizers.cli.leaderboard import main

    out = tmp_path / "lb"
    exits_2(main, [*LB_TINY[:-3], "--workers", str(count), "--quiet", "--out", str(out)])
    one_line_error(capsys, 2, "--workers", f"at most {max_processes()}", "per CPU")
    assert not out.exists()  # refused before the folder was made


def test_ua_leaderboard_caps_a_ray_clusters_workers(tmp_path, capsys):
    pytest.importorskip("ray")
    from optimizers.cli.leaderboard import main

    argv = [*LB_TINY[:-3], "--backend", "ray", "--address", "127.0.0.1:1", "--workers",
            str(MAX_CLUSTER_WORKERS + 1), "--quiet", "--out", str(tmp_path / "lb")]  # fmt: skip
    exits_2(main, argv)
    one_line_error(capsys, 2, "--workers", f"at most {MAX_CLUSTER_WORKERS}", "Ray cluster")


@pytest.mark.parametrize("module", ["ppo_selection", "plan_demonstrations"])
@pytest.mark.parametrize("count", [max_processes() + 1, 10**6])
def test_jobs_of_the_ppo_commands_are_capped(tmp_path, capsys, module, count):
    import importlib

    main = importlib.import_module(f"optimizers.cli.{module}").main
    extra = ["--layouts", "40000:2"] if module == "plan_demonstrations" else []
    exits_2(main, [*extra, "--jobs", str(count), "--out", str(tmp_path / "o")])
    one_line_error(capsys, 2, "--jobs", f"at most {max_processes()}")
    assert not (tmp_path / "o").exists()


def test_the_caps_keep_every_count_up_to_them():
    from optimizers.cli.args import process_count, too_many_workers

    assert process_count(str(max_processes())) == max_processes() == 4 * (os.cpu_count() or 1)
    assert too_many_workers(MAX_CLUSTER_WORKERS, cluster=True) is None
    assert too_many_workers(MAX_CLUSTER_WORKERS + 1, cluster=True) is not None


# -- SB3 writes nothing outside the output folder ------------------------------------------


@pytest.fixture
def temp_dir(tmp_path, monkeypatch):
    """An empty temp dir of the test's own, where SB3 makes its default log folders."""
    import tempfile

    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    return folder


def sb3_folders(folder):
    """SB3's log folders in ``folder`` (torch keeps a cache of its own in a temp dir)."""
    return [p for p in folder.iterdir() if p.name.startswith("SB3-")]


TINY_PPO = {"n_envs": 2, "n_steps": 16, "batch_size": 32, "n_epochs": 1}


def _bare_model():
    from sb3_contrib import MaskablePPO

    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

    venv = UnderactuatedAvoidVecEnv(num_envs=2, reward_scale=1e-9)
    return MaskablePPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)


def test_a_bare_sb3_learn_leaves_a_folder_in_the_temp_dir(temp_dir):
    """The control: SB3's own default (so the tests below can fail)."""
    pytest.importorskip("sb3_contrib")
    _bare_model().learn(total_timesteps=32)
    assert len(sb3_folders(temp_dir)) == 1


def test_learn_through_our_code_leaves_nothing_in_the_temp_dir(temp_dir, tmp_path):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import load_hyperparams, train, without_log_folder

    without_log_folder(_bare_model()).learn(total_timesteps=32)
    settings = load_hyperparams("UnderactuatedAvoid-v0", **TINY_PPO, eval_freq=0,
                                checkpoint_freq=0)  # fmt: skip
    train(settings=settings, total_timesteps=32)  # no out: keeps nothing
    train(settings=settings, total_timesteps=32, out=tmp_path / "run")
    assert sb3_folders(temp_dir) == []
    assert (tmp_path / "run" / "model.pt").is_file()


# -- the seed selection: its --out, its lock, --rescore, and no NaN in summary.json ----------

TINY_SELECTION = ["--seeds", "0", "--timesteps", "48", "--heldout", "1", "--numba-threads", "1",
                  *[a for o in ("n_envs=3", "n_steps=16", "batch_size=16", "n_epochs=1",
                                "n_eval_episodes=2", "eval_freq=48", "checkpoint_freq=0",
                                "net_arch=[8, 8]") for a in ("--set", o)]]  # fmt: skip


def _tree(folder) -> dict:
    """Every file under ``folder`` and its bytes (the lock file aside)."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != ".lock"}  # fmt: skip


@pytest.fixture(scope="module")
def one_seed_selection(tmp_path_factory):
    """A finished selection of one seed (a tiny run) and what it printed."""
    pytest.importorskip("sb3_contrib")
    import contextlib
    import io

    from optimizers.cli.ppo_selection import main

    out = tmp_path_factory.mktemp("selection") / "sel"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main([*TINY_SELECTION, "--out", str(out)]) == 0
    return out, printed.getvalue()


def test_one_seed_writes_undefined_intervals_as_null_with_a_note(one_seed_selection):
    from ua_env.io.text_input import parse_json

    out, printed = one_seed_selection
    summary = parse_json((out / "summary.json").read_text(), "summary.json")  # strict: no NaN
    defined = 0
    for key, figure in summary["over_seeds"].items():
        # a figure no seed defines (E over the stored plans when no layout reached the
        # goal) counts no seed and has no mean; every other one has this run's seed
        assert (figure["seeds"], figure["mean"] is None) in ((1, False), (0, True)), key
        assert figure["seeds"] == 0 or isinstance(figure["mean"], float), key
        assert figure["low95"] is None and figure["high95"] is None, key
        assert "at least two seeds" in figure["note"]
        defined += figure["seeds"]
    assert defined >= 4  # the rates, the mean score and the training time at least
    assert "[95% n/a, n/a]" in printed


FINISHED_CASES = [([], ["holds a finished run", "summary.json", "--force"]),
                  (["--resume", "--timesteps", "96"], ["--resume", "no checkpoint", "--rescore"])]


@pytest.mark.parametrize(("extra", "words"), FINISHED_CASES, ids=["fresh", "resume"])
def test_a_finished_selection_is_not_replaced(one_seed_selection, capsys, extra, words):
    """A fresh selection, or a --resume of runs that left no checkpoint (train() would start
    them over), into a finished selection: refused, every file as it was."""
    from optimizers.cli.ppo_selection import main

    out, _ = one_seed_selection
    before = _tree(out)
    exits_2(main, [*TINY_SELECTION, "--out", str(out), *extra])
    one_line_error(capsys, 2, *words)
    assert _tree(out) == before


def test_a_second_selection_on_a_locked_out_stops_at_once(tmp_path, capsys):
    import fcntl

    from optimizers.cli.ppo_selection import main

    out = tmp_path / "shared"
    out.mkdir()
    with open(out / ".lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        handle.write("4242\n")
        handle.flush()
        exits_2(main, [*TINY_SELECTION, "--out", str(out)])
    one_line_error(capsys, 2, "in use by another run", "4242")
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing trained or written


def _broken_run(out, case: str) -> None:
    """``out/seed0``: a copy of a finished run (``out/../source``), broken as ``case`` says."""
    import shutil

    run = out / "seed0"
    shutil.copytree(out.parent / "source", run)
    if case == "weights not torch":
        (run / "best_model.pt").write_bytes(b"not a tensor file")
    elif case == "no eval curve":
        (run / "eval_curve.csv").unlink()
    elif case == "empty eval curve":
        (run / "eval_curve.csv").write_text("timesteps,wall_time_s\n")
    elif case == "eval curve of text":
        (run / "eval_curve.csv").write_text("timesteps,wall_time_s\nabc,1\n")


RESCORE_CASES = [
    ("missing folder", None, "not a folder of finished runs"),
    ("empty folder", "", "best_model.pt is missing"),
    ("weights not torch", "weights not torch", "not a torch tensor file"),
    ("no eval curve", "no eval curve", "eval_curve.csv is missing"),
    ("empty eval curve", "empty eval curve", "no evaluation row"),
    ("eval curve of text", "eval curve of text", "has no timesteps"),
]


@pytest.mark.parametrize(("name", "case", "words"), RESCORE_CASES,
                         ids=[c[0] for c in RESCORE_CASES])  # fmt: skip
def test_rescore_of_an_empty_or_broken_folder_is_one_line(one_seed_selection, tmp_path,
                                                          capsys, name, case, words):  # fmt: skip
    import shutil

    from optimizers.cli.ppo_selection import main

    shutil.copytree(one_seed_selection[0] / "seed0", tmp_path / "source")
    out = tmp_path / "out"
    if case is not None:
        out.mkdir()
        if case:
            _broken_run(out, case)
    exits_2(main, [*TINY_SELECTION, "--rescore", "--out", str(out)])
    one_line_error(capsys, 2, "--rescore", words)
    assert not (out / "summary.json").exists()


def test_selection_out_a_file_is_one_line(tmp_path, capsys):
    from optimizers.cli.ppo_selection import main

    target = tmp_path / "afile"
    target.write_text("keep me")
    exits_2(main, [*TINY_SELECTION, "--out", str(target)])
    one_line_error(capsys, 2, "--out", "not a directory")
    exits_2(main, [*TINY_SELECTION, "--rescore", "--out", str(target)])
    one_line_error(capsys, 2, "--rescore")
    assert target.read_text() == "keep me"


# -- the normaliser, the sidecar's and the checkpoint's fields -------------------------------


def _saved_policy(folder, *, stats: dict | None = None, obs_dim: int = 17, **meta):
    """A saved model of ua-env's format in ``folder`` (``obs_dim`` inputs, 3 actions), its
    sidecar with ``meta`` changed and, with ``stats``, normaliser statistics (changed by
    ``stats``)."""
    import json

    import torch

    from optimizers.solvers.ppo.weights import build_policy

    network = {"obs_dim": obs_dim, "n_actions": 3, "net_arch": [8, 8], "activation": "tanh"}
    model = folder / "model.pt"
    torch.save({"policy": build_policy("maskable", network, model).state_dict()}, model)
    sidecar = {"algo": "maskable", "vecnormalize": None, "num_timesteps": 8, "n_updates": 1,
               "network": network}  # fmt: skip
    if stats is not None:
        sidecar["vecnormalize"] = "vecnormalize.json"
        stats = {"obs_rms__mean": [0.0] * obs_dim, "obs_rms__var": [1.0] * obs_dim, **stats}
        (folder / "vecnormalize.json").write_text(json.dumps(_stats(**stats)))
    sidecar.update(meta)
    model.with_suffix(".json").write_text(json.dumps(sidecar))
    return model


def _stats(**changes) -> dict:
    stats = {"format": "ua-env VecNormalize statistics", "version": 1, "norm_obs": True,
             "norm_reward": False, "clip_obs": 10.0, "clip_reward": 10.0, "gamma": 1.0,
             "epsilon": 1e-8, "obs_rms": {"mean": [0.0] * 17, "var": [1.0] * 17, "count": 4},
             "ret_rms": {"mean": [0.0], "var": [1.0], "count": 4}}  # fmt: skip
    for key, value in changes.items():
        table, _, name = key.partition("__")
        if name:
            stats[table][name] = value
        else:
            stats[key] = value
    return stats


ZERO_VAR = [0.0] + [1.0] * 16


@pytest.mark.parametrize(
    ("stats", "words"),
    [({"epsilon": 0.0, "obs_rms__var": ZERO_VAR}, "obs_rms.var[0] and epsilon are 0"),
     ({"epsilon": 0.0, "obs_rms__var": [1.0] * 16 + [0.0]}, "obs_rms.var[16]"),
     ({"epsilon": 0.0, "norm_reward": True, "ret_rms__var": [0.0]}, "ret_rms.var[0]"),
     ({"epsilon": -1e-8}, "epsilon must be finite and at least 0")],
    ids=["first", "last", "reward", "negative-epsilon"],
)
def test_a_normaliser_that_divides_by_zero_is_refused_on_load(tmp_path, stats, words):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    with pytest.raises(PolicyFileError, match=words.replace("[", r"\[")) as info:
        load_policy(_saved_policy(tmp_path, stats=stats))
    assert "\n" not in str(info.value) and "vecnormalize.json" in str(info.value)


def test_a_normaliser_with_one_of_var_and_epsilon_zero_acts_finite(tmp_path):
    """Kept: a zero variance with epsilon > 0, epsilon 0 with every variance > 0, and a zero
    variance whose normalisation is off; none gives a NaN observation."""
    pytest.importorskip("sb3_contrib")
    import numpy as np

    from optimizers.solvers.ppo import load_policy

    for i, stats in enumerate([{"obs_rms__var": ZERO_VAR}, {"epsilon": 0.0},
                               {"epsilon": 0.0, "obs_rms__var": ZERO_VAR, "norm_obs": False}]):
        folder = tmp_path / str(i)
        folder.mkdir()
        policy = load_policy(_saved_policy(folder, stats=stats))
        normalised = policy.obs_normalizer.normalize_obs(np.zeros(17, dtype=np.float32))
        assert np.isfinite(normalised).all()
        assert policy.act(np.zeros(17, dtype=np.float32), np.ones(3, dtype=bool)) in (0, 1, 2)


SIDECAR_FIELDS = [
    ({"algo": 5}, "algo must be one of"),
    ({"num_timesteps": "abc"}, "num_timesteps must be a non-negative integer, got 'abc'"),
    ({"episodes": 1.5}, "episodes must be a non-negative integer, got 1.5"),
    ({"wall_time_s": "1 s"}, "wall_time_s must be a number"),
    ({"wall_time_s": -3.0}, "wall_time_s must be a finite number >= 0"),
    ({"mean_reward": [1]}, "mean_reward must be a number"),
    ({"vecnormalize": ["x"]}, "'vecnormalize' must be a file name"),
    ({"vecnormalize": "../stats.json"}, "'vecnormalize' must be a file name"),
    ({"network": {"obs_dim": "17", "n_actions": 3, "net_arch": [8], "activation": "tanh"}},
     "obs_dim must be an integer"),
    ({"network": {"obs_dim": 17, "n_actions": 3, "net_arch": 8, "activation": "tanh"}},
     "net_arch must be a list"),
    ({"network": {"obs_dim": 17, "n_actions": 3, "net_arch": [8] * 17, "activation": "tanh"}},
     "net_arch must be a list of 1 to 16 layer sizes"),
    ({"network": {"obs_dim": 17, "n_actions": 3, "net_arch": [65_536], "activation": "tanh"}},
     "layer size must be an integer in [1, 4096]"),
    ({"network": {"obs_dim": 10**6, "n_actions": 3, "net_arch": [4096], "activation": "relu"}},
     "obs_dim x its layer = 1,000,000 x 4,096 weights"),
]


@pytest.mark.parametrize(("meta", "words"), SIDECAR_FIELDS,
                         ids=[next(iter(m)) + str(i) for i, (m, _) in enumerate(SIDECAR_FIELDS)])
def test_a_sidecar_field_of_the_wrong_type_is_one_line_naming_it(tmp_path, meta, words):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    with pytest.raises(PolicyFileError) as info:
        load_policy(_saved_policy(tmp_path, **meta))
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("text", "words"), [
    ('{"algo": "maskable", "mean_reward": NaN}', "NaN is not a JSON number"),
    ('{"algo": "maskable", "wall_time_s": Infinity}', "Infinity is not a JSON number"),
    ('{"algo": "maskable", "algo": "ppo"}', "gives the key 'algo' twice"),
])  # fmt: skip
def test_a_sidecar_is_strict_json(tmp_path, text, words):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    model = _saved_policy(tmp_path)
    model.with_suffix(".json").write_text(text)
    with pytest.raises(PolicyFileError, match=words):
        load_policy(model)


CHECKPOINT_FIELDS = [
    ({"episodes": "abc"}, "episodes must be a non-negative integer, got 'abc'"),
    ({"eval_episodes": -1}, "eval_episodes must be a non-negative integer"),
    ({"wall_time_s": [0]}, "wall_time_s must be a number"),
    ({"eval_curve": "rows"}, "eval_curve must be a list of rows"),
    ({"eval_curve": [{"timesteps": 8}]}, "eval_curve[0] must be an object of timesteps"),
    ({"evaluations": {"timesteps": [8, 16], "results": [[1.0, 2.0], [3.0]],
                      "ep_lengths": [[20, 20], [20, 20]]}}, "as many episodes"),
    ({"evaluations": {"timesteps": [8], "results": [["x"]], "ep_lengths": [[20]]}},
     "evaluations.results[0][0] must be a number"),
    ({"evaluations": {"timesteps": [8], "results": [[1.0]], "ep_lengths": []}},
     "evaluations.ep_lengths has 0 evaluations, timesteps 1"),
    ({"evaluations": [1]}, "evaluations must be an object"),
]


@pytest.mark.parametrize(("fields", "words"), CHECKPOINT_FIELDS,
                         ids=[f"{next(iter(f))}{i}" for i, (f, _) in enumerate(CHECKPOINT_FIELDS)])
def test_train_ppo_resume_of_a_checkpoint_with_a_bad_field_exits_2(tmp_path, capsys, fields,
                                                                   words):  # fmt: skip
    """Refused before the checkpoint's tensors are read; the checkpoint is left as it was."""
    pytest.importorskip("sb3_contrib")
    import json

    from optimizers.cli.train_ppo import main

    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    weights = out / "checkpoints" / "ppo_8_steps.pt"
    weights.write_bytes(b"never read")
    state = {"algo": "maskable", "vecnormalize": None, "num_timesteps": 8, "n_updates": 1,
             "episodes": 0, **fields}  # fmt: skip
    weights.with_suffix(".json").write_text(json.dumps(state))
    before = _tree(out / "checkpoints")
    exits_2(main, ["--out", str(out), "--resume", "--quiet", "--timesteps", "64"])
    one_line_error(capsys, 2, "--resume", "checkpoint sidecar", words)
    assert _tree(out / "checkpoints") == before


# -- a demonstration set with energy = nan -------------------------------------------------

DEMO = """base = "paper"

[[layouts]]
layout_seed = 40009
sequence = [2, 0, 2, 2, 2, 0, 2, 0, 2, 1, 0, 1, 0, 1, 0, 0, 1, 0, 1, 2]
energy = 8853158.45

[[layouts]]
layout_seed = 40064
sequence = [2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1]
energy = {energy}
"""


@pytest.mark.parametrize("energy", ["nan", "inf", "-inf", "-1.0", '"cheap"', "true"])
def test_a_demonstration_whose_energy_is_no_number_is_refused_with_its_line(tmp_path, energy):
    from optimizers.solvers.ppo.demonstrations import read_demonstrations

    path = tmp_path / "demos.toml"
    path.write_text(DEMO.replace("{energy}", energy))
    with pytest.raises(ValueError) as info:
        read_demonstrations(path)
    message = str(info.value)
    assert message.startswith(f"{path}, line 11: layouts[1].energy must be a finite number")
    assert "\n" not in message


def test_the_commands_refuse_such_a_set_before_training(tmp_path, capsys):
    from optimizers.cli.ppo_selection import main

    path = tmp_path / "demos.toml"
    path.write_text(DEMO.replace("{energy}", "nan"))
    out = tmp_path / "sel"
    exits_2(main, ["--set", f"demonstrations={str(path)!r}", "--set", "demo_coef=0.5",
                   "--out", str(out)])  # fmt: skip
    one_line_error(capsys, 2, "--set", "line 11", "energy")
    assert not out.exists()
    hyperparams = tmp_path / "ppo.toml"
    hyperparams.write_text(f'["UnderactuatedAvoidRandom-v0"]\ndemonstrations = {str(path)!r}\n'
                           "demo_coef = 0.5\n")  # fmt: skip
    from optimizers.cli.train_ppo import main as train_ppo_main

    exits_2(train_ppo_main, ["--env-id", "UnderactuatedAvoidRandom-v0", "--hyperparams",
                             str(hyperparams), "--out", str(out), "--quiet"])  # fmt: skip
    one_line_error(capsys, 2, "--hyperparams", "line 11", "energy")
    assert not out.exists()


# -- a policy of another observation size --------------------------------------------------


@pytest.mark.parametrize("normalised", [False, True], ids=["bare", "normalised"])
@pytest.mark.parametrize("play", ["rollout_policy", "evaluate_layouts", "closed_loop", "act"])
def test_a_policy_of_another_observation_size_says_which_sizes_differ(tmp_path, normalised,
                                                                       play):  # fmt: skip
    """A policy trained on the 3-joint arm (28 numbers) played on the four-link arm (37)."""
    pytest.importorskip("sb3_contrib")
    import numpy as np

    from optimizers.solvers.ppo import evaluate_layouts, load_policy, rollout_policy
    from ua_env import evaluate_robustness

    policy = load_policy(_saved_policy(tmp_path, obs_dim=28, stats={} if normalised else None,
                                       scenario_name="paper"))  # fmt: skip
    calls = {
        "rollout_policy": lambda: rollout_policy(policy, "four-link"),
        "evaluate_layouts": lambda: evaluate_layouts(policy, [10_000], base="four-link"),
        "closed_loop": lambda: evaluate_robustness("four-link", policy.closed_loop("four-link"),
                                                   n_models=2),
        "act": lambda: policy.act(np.zeros(37, dtype=np.float32), np.ones(3, dtype=bool)),
    }
    with pytest.raises(ValueError) as info:
        calls[play]()
    message = str(info.value)
    assert message.startswith("the policy observes 28 numbers (trained on 'paper'), "), message
    assert "gives 37" in message and "broadcast" not in message and "\n" not in message


def test_plan_demonstrations_failed_by_such_a_policy_exits_2(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    from optimizers.cli.plan_demonstrations import main

    model = _saved_policy(tmp_path, obs_dim=37, stats={})
    exits_2(main, ["--layouts", "40000:2", "--failed-by", str(model), "--base", "paper",
                   "--out", str(tmp_path / "demos.toml")])  # fmt: skip
    one_line_error(capsys, 2, "the policy observes 37 numbers", "gives 28")
    assert not (tmp_path / "demos.toml").exists()
