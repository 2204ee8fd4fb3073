"""PPO's saved files a user can hand us: weights only, pickles refused (the marker file of
a crafted pickle never appears), corrupt files one error naming them, exit 2 from the
commands. The crafted files: :mod:`helpers_bad_files`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers_bad_files import LB_TINY, evil_pickle, evil_sb3_zip, exits_2, one_line_error

from optimizers.cli.leaderboard import main as leaderboard_main

pytest.importorskip("sb3_contrib")


# ---------------------------------------------------------------------------------------
# PPO: weights only, pickles refused
# ---------------------------------------------------------------------------------------
def test_the_crafted_sb3_zip_does_run_code_when_trusted(tmp_path):
    """The control: SB3's own loader runs the crafted zip (so the refusals below matter)."""
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import load_policy

    marker = tmp_path / "marker"
    model = evil_sb3_zip(tmp_path / "evil.zip", marker)
    try:
        load_policy(model, trust_pickle=True)
    except Exception:  # whatever SB3 makes of the rest of the file, the code has run
        pass
    assert marker.exists()


def test_load_policy_refuses_an_sb3_zip(tmp_path):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    marker = tmp_path / "marker"
    model = evil_sb3_zip(tmp_path / "evil.zip", marker)
    with pytest.raises(PolicyFileError, match="pickle"):
        load_policy(model)
    assert not marker.exists()


def _sidecar(path: Path, **changes) -> None:
    meta = {"algo": "maskable", "vecnormalize": None, "num_timesteps": 8, "n_updates": 1,
            "network": {"obs_dim": 17, "n_actions": 3, "net_arch": [8, 8],
                        "activation": "tanh"}}  # fmt: skip
    path.with_suffix(".json").write_text(json.dumps({**meta, **changes}))


@pytest.mark.parametrize("where", ["weights", "vecnormalize"])
def test_load_policy_never_unpickles(tmp_path, where):
    pytest.importorskip("sb3_contrib")
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    marker = tmp_path / "marker"
    model = tmp_path / "model.pt"
    if where == "weights":
        model.write_bytes(evil_pickle(marker))
        _sidecar(model)
    else:
        import torch

        torch.save({"policy": {}}, model)
        (tmp_path / "vecnormalize.pkl").write_bytes(evil_pickle(marker))
        _sidecar(model, vecnormalize="vecnormalize.pkl")
    with pytest.raises(PolicyFileError):
        load_policy(model)
    assert not marker.exists()


def test_leaderboard_ppo_model_path_never_unpickles(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    marker = tmp_path / "marker"
    model = evil_sb3_zip(tmp_path / "evil.zip", marker)
    settings = json.dumps({"ppo": {"model_path": str(model)}})
    argv = [*LB_TINY, "--solvers", "ppo", "--solver-settings", settings, "--out",
            str(tmp_path / "lb")]  # fmt: skip
    exits_2(leaderboard_main, argv)
    one_line_error(capsys, 2, "pickle", "--trust-pickle")
    assert not marker.exists()


CORRUPT_POLICIES = [
    ("sidecar not JSON", lambda d: d.joinpath("model.json").write_text("{"), "not valid JSON"),
    ("sidecar no network", lambda d: _sidecar(d / "model.pt", network=None), "network"),
    (
        "bad layer size",
        lambda d: _sidecar(
            d / "model.pt",
            network={"obs_dim": 17, "n_actions": 3, "net_arch": [-4], "activation": "tanh"},
        ),
        "layer",
    ),
    ("weights of another shape", None, "do not fit"),
    ("statistics of another shape", None, "obs_rms"),
]


@pytest.mark.parametrize(("name", "make", "words"), CORRUPT_POLICIES,
                         ids=[c[0] for c in CORRUPT_POLICIES])  # fmt: skip
def test_corrupt_saved_policy_is_one_error(tmp_path, name, make, words):
    pytest.importorskip("sb3_contrib")
    import torch

    from optimizers.solvers.ppo import PolicyFileError, load_policy

    model = tmp_path / "model.pt"
    torch.save({"policy": {"nonsense": torch.zeros(2)}}, model)
    _sidecar(model)
    if name == "statistics of another shape":
        from optimizers.solvers.ppo.weights import build_policy

        policy = build_policy("maskable", json.loads(model.with_suffix(".json").read_text())[
            "network"], model)  # fmt: skip
        torch.save({"policy": policy.state_dict()}, model)
        stats = {"format": "ua-env VecNormalize statistics", "version": 1, "norm_obs": True,
                 "norm_reward": False, "clip_obs": 10.0, "clip_reward": 10.0, "gamma": 1.0,
                 "epsilon": 1e-8, "obs_rms": {"mean": [0.0] * 5, "var": [1.0] * 5, "count": 1},
                 "ret_rms": {"mean": [0.0], "var": [1.0], "count": 1}}  # fmt: skip
        (tmp_path / "vn.json").write_text(json.dumps(stats))
        _sidecar(model, vecnormalize="vn.json")
    elif make is not None:
        make(tmp_path)
    with pytest.raises(PolicyFileError, match=words) as info:
        load_policy(model)
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------------------------
# ua-train-ppo --resume: crafted and corrupt checkpoints
# ---------------------------------------------------------------------------------------
def _ppo_checkpoint(out: Path, marker: Path, case: str) -> None:
    folder = out / "checkpoints"
    folder.mkdir(parents=True)
    weights = folder / "ppo_8_steps.pt"
    weights.write_bytes(evil_pickle(marker))
    meta = {"algo": "maskable", "vecnormalize": None, "num_timesteps": 8, "n_updates": 1,
            "episodes": 0}  # fmt: skip
    if case == "vecnormalize pickle":
        (folder / "ppo_vecnormalize_8_steps.pkl").write_bytes(evil_pickle(marker))
        meta["vecnormalize"] = "ppo_vecnormalize_8_steps.pkl"
    if case == "sidecar missing num_timesteps":
        del meta["num_timesteps"]
    weights.with_suffix(".json").write_text(json.dumps(meta))
    if case == "config not JSON":
        (out / "config.json").write_text("{not json")


PPO_CASES = [
    ("weights pickle", "weights"),
    ("vecnormalize pickle", "not JSON"),
    ("sidecar missing num_timesteps", "num_timesteps"),
    ("config not JSON", "not valid JSON"),
]


@pytest.mark.parametrize(("case", "words"), PPO_CASES, ids=[c[0] for c in PPO_CASES])
def test_train_ppo_resume_never_unpickles(tmp_path, capsys, case, words):
    pytest.importorskip("sb3_contrib")
    from optimizers.cli.train_ppo import main as train_ppo_main

    out = tmp_path / "run"
    marker = tmp_path / "marker"
    _ppo_checkpoint(out, marker, case)
    exits_2(train_ppo_main, ["--out", str(out), "--resume", "--quiet", "--timesteps", "64"])
    one_line_error(capsys, 2, "--resume", words)
    assert not marker.exists()


def test_train_ppo_resume_of_an_old_zip_run_exits_2(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    from optimizers.cli.train_ppo import main as train_ppo_main

    out = tmp_path / "run"
    marker = tmp_path / "marker"
    (out / "checkpoints").mkdir(parents=True)
    evil_sb3_zip(out / "checkpoints" / "ppo_8_steps.zip", marker)
    (out / "checkpoints" / "ppo_8_steps.json").write_text("{}")
    exits_2(train_ppo_main, ["--out", str(out), "--resume", "--quiet"])
    one_line_error(capsys, 2, "--resume", "not loaded")
    assert not marker.exists()


def test_train_ppo_checks_and_locks_its_out_first(tmp_path, capsys):
    import fcntl

    from optimizers.cli.train_ppo import main as train_ppo_main

    (tmp_path / "afile").write_text("x")
    exits_2(train_ppo_main, ["--out", str(tmp_path / "afile" / "sub"), "--quiet"])
    one_line_error(capsys, 2, "--out", "cannot be written")
    out = tmp_path / "shared"
    out.mkdir()
    with open(out / ".lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        handle.write("31337\n")
        handle.flush()
        exits_2(train_ppo_main, ["--out", str(out), "--quiet"])
    one_line_error(capsys, 2, "in use by another run", "31337")
    assert not (out / "config.json").exists()  # nothing trained or written


def test_train_ppo_removes_killed_checkpoint_writes(tmp_path):
    from optimizers.cli.train_ppo import claim_folder, parse_args

    stale = tmp_path / "run" / "checkpoints" / ".ppo_64_steps.pt.x1y2.tmp"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"half a checkpoint")
    args = parse_args(["--out", str(tmp_path / "run"), "--quiet"])
    assert stale.exists()  # parsing the arguments touches no file
    claim_folder(args)
    assert not stale.exists()
