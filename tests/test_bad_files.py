"""Files a user can hand us: crafted pickles never run, corrupt files and unwritable
outputs give one line and exit 2, runs that share a folder are kept apart.

The crafted pickles hold an object whose ``__reduce__`` opens (creates) a marker file: a
loader that unpickles them would create it. Each test checks the marker never appears;
test_bad_ppo_files first proves the crafted files work (trusting SB3's loader runs them).
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers_bad_files import LB_TINY, evil_pickle, exits_2, one_line_error
from helpers_solvers import REPO_ROOT, read_result

from optimizers.leaderboard import main as leaderboard_main
from optimizers.replay import main as replay_main
from optimizers.reproduce import main as reproduce_main
from optimizers.train_ga import main as train_ga_main

GA_TINY = ("--pop", "6", "--gens", "2", "--checkpoint-every", "1", "--quiet", "--no-figures")


# ---------------------------------------------------------------------------------------
# GA checkpoints
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ga_run(tmp_path_factory):
    """A finished tiny ua-train-ga run and its JSON checkpoint."""
    out = tmp_path_factory.mktemp("ga") / "run"
    assert train_ga_main([*GA_TINY, "--out", str(out)]) == 0
    return out


def _copy_run(ga_run: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    out.mkdir()
    for name in ("checkpoint.json", "result.json"):
        (out / name).write_bytes((ga_run / name).read_bytes())
    return out


def _edit(field_path, value):
    def change(doc):
        target = doc
        for key in field_path[:-1]:
            target = target[key]
        target[field_path[-1]] = value
        return json.dumps(doc)

    return change


def _drop(key):
    def change(doc):
        del doc[key]
        return json.dumps(doc)

    return change


# (name, how the checkpoint's text is made from the valid one, words of the error)
CORRUPT_CHECKPOINTS = [
    ("truncated", lambda text, doc: text[: len(text) // 2], ["not JSON"]),
    ("empty", lambda text, doc: "", ["empty"]),
    ("random bytes", lambda text, doc: bytes(range(1, 256)) * 3, ["not JSON"]),
    ("wrong shape", lambda text, doc: "[1, 2, 3]", ["JSON object"]),
    ("missing key", lambda text, doc: _drop("population")(doc), ["'population'", "missing"]),
    ("negative generation", lambda t, doc: _edit(["generation"], -1)(doc), ["'generation'"]),
    ("huge generation", lambda t, doc: _edit(["generation"], 10**9)(doc), ["'generation'"]),
    ("NaN fitness", lambda t, doc: _edit(["population", 0, 1], math.nan)(doc), ["NaN"]),
    ("gene out of range", lambda t, doc: _edit(["population", 0, 0, 0], 99)(doc), ["gene"]),
    ("negative gene", lambda t, doc: _edit(["best_sequence", 0], -1)(doc), ["gene"]),
    ("bool generation", lambda t, doc: _edit(["generation"], True)(doc), ["'generation'"]),
    ("bad rng state", lambda t, doc: _edit(["rng_state"], [3, [1, 2], None])(doc), ["rng"]),
    ("old version", lambda t, doc: _edit(["version"], 2)(doc), ["version"]),
]


@pytest.mark.parametrize(("name", "make", "words"), CORRUPT_CHECKPOINTS,
                         ids=[c[0] for c in CORRUPT_CHECKPOINTS])  # fmt: skip
def test_corrupt_ga_checkpoint_exits_2(ga_run, tmp_path, capsys, name, make, words):
    out = _copy_run(ga_run, tmp_path)
    text = (ga_run / "checkpoint.json").read_text(encoding="utf-8")
    content = make(text, json.loads(text))
    path = out / "checkpoint.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    before = (out / "result.json").read_bytes()
    exits_2(train_ga_main, [*GA_TINY, "--out", str(out), "--resume"])
    one_line_error(capsys, 2, "checkpoint", *words)
    assert (out / "result.json").read_bytes() == before  # nothing was run or written


def test_ga_checkpoint_that_is_a_directory_exits_2(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "checkpoint.json").mkdir(parents=True)
    exits_2(train_ga_main, [*GA_TINY, "--out", str(out), "--resume"])
    one_line_error(capsys, 2, "checkpoint", "cannot read")


@pytest.mark.parametrize("name", ["checkpoint.json", "checkpoint.pkl"])
def test_a_pickle_checkpoint_is_never_loaded(tmp_path, capsys, name):
    out = tmp_path / "run"
    out.mkdir()
    marker = tmp_path / "marker"
    (out / name).write_bytes(evil_pickle(marker))
    exits_2(train_ga_main, [*GA_TINY, "--out", str(out), "--resume"])
    one_line_error(capsys, 2, "pickle", "not loaded")
    assert not marker.exists()


def test_resume_without_a_checkpoint_exits_2(tmp_path, capsys):
    exits_2(train_ga_main, [*GA_TINY, "--out", str(tmp_path / "new"), "--resume"])
    one_line_error(capsys, 2, "--resume", "no checkpoint")


def test_a_finished_run_extends_with_more_generations(ga_run, tmp_path):
    """--resume --gens 3 continues a finished 2-generation run from generation 2 and ends
    as a 3-generation run does."""
    out = _copy_run(ga_run, tmp_path)
    args = ["--pop", "6", "--checkpoint-every", "1", "--quiet", "--no-figures"]
    assert train_ga_main([*args, "--gens", "3", "--out", str(out), "--resume"]) == 0
    straight = tmp_path / "straight"
    assert train_ga_main([*args, "--gens", "3", "--out", str(straight)]) == 0
    ours, theirs = read_result(out), read_result(straight)
    assert ours["best"] == theirs["best"] and ours["evaluations"] == theirs["evaluations"]
    assert (out / "logbook.csv").read_text() == (straight / "logbook.csv").read_text()
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    assert checkpoint["generation"] == 3


def test_outputs_get_the_umask_mode_and_stale_temps_go(ga_run, tmp_path):
    out = _copy_run(ga_run, tmp_path)
    stale = [out / ".checkpoint.json.k1ll3d.tmp", out / ".result.json.x.tmp"]
    foreign = out / ".notes.txt.y.tmp"
    for path in [*stale, foreign]:
        path.write_bytes(b"half")
    old = os.umask(0o022)
    try:
        assert train_ga_main([*GA_TINY, "--out", str(out)]) == 0
    finally:
        os.umask(old)
    for name in ("result.json", "checkpoint.json", "logbook.csv"):
        assert (out / name).stat().st_mode & 0o777 == 0o644, name
    assert not any(p.exists() for p in stale)
    assert foreign.exists()  # not ours: left alone


# ---------------------------------------------------------------------------------------
# Output checked before the work starts; one run per folder
# ---------------------------------------------------------------------------------------
def test_train_ga_out_below_a_file_exits_2(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    exits_2(train_ga_main, [*GA_TINY, "--out", str(tmp_path / "afile" / "sub")])
    one_line_error(capsys, 2, "--out", "cannot be written")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_train_ga_read_only_out_exits_2(tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        exits_2(train_ga_main, [*GA_TINY, "--out", str(out)])
    finally:
        out.chmod(0o755)
    one_line_error(capsys, 2, "--out", "cannot be written")


def _hold_lock(folder: Path, pid: int = 424242):
    folder.mkdir(parents=True, exist_ok=True)
    handle = open(folder / ".lock", "w")  # noqa: SIM115 -- held for the test's duration
    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    handle.write(f"{pid}\n")
    handle.flush()
    return handle


def test_a_second_ga_run_on_one_folder_exits_2(tmp_path, capsys):
    out = tmp_path / "shared"
    handle = _hold_lock(out)
    try:
        exits_2(train_ga_main, [*GA_TINY, "--out", str(out)])
    finally:
        handle.close()
    one_line_error(capsys, 2, "in use by another run", "424242")
    assert not (out / "result.json").exists()


def test_a_second_leaderboard_on_one_folder_exits_2(tmp_path, capsys):
    out = tmp_path / "lb"
    handle = _hold_lock(out, 777)
    try:
        exits_2(leaderboard_main, [*LB_TINY, "--out", str(out)])
    finally:
        handle.close()
    one_line_error(capsys, 2, "in use by another run", "777")


def test_leaderboard_results_file_a_directory_exits_2(tmp_path, capsys):
    out = tmp_path / "lb"
    (out / "results.jsonl").mkdir(parents=True)
    exits_2(leaderboard_main, [*LB_TINY, "--out", str(out)])
    one_line_error(capsys, 2, "results.jsonl", "directory")


def test_leaderboard_out_below_a_file_exits_2(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    exits_2(leaderboard_main, [*LB_TINY, "--out", str(tmp_path / "afile" / "sub")])
    one_line_error(capsys, 2, "--out", "cannot be written")


def test_reproduce_out_a_directory_exits_2_before_any_run(tmp_path, capsys):
    exits_2(reproduce_main, ["--seeds", "1", "--pop", "4", "--gens", "1", "--out", str(tmp_path)])
    line = one_line_error(capsys, 2, "--out", "directory")
    assert "seed" not in line  # no GA ran first


def _file_size_limit(limit: int):
    def limit_writes() -> None:  # in the child: writes past `limit` bytes fail (EFBIG)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return limit_writes


@pytest.mark.parametrize("command", ["train_ga", "leaderboard", "replay"])
def test_a_full_disk_at_write_time_is_one_line_exit_2(ga_run, tmp_path, command):
    """Every write fails once a file passes a few hundred bytes, as on a full disk."""
    argv = {
        "train_ga": ["optimizers.train_ga", *GA_TINY, "--out", str(tmp_path / "ga")],
        "leaderboard": ["optimizers.leaderboard", *LB_TINY, "--out", str(tmp_path / "lb")],
        "replay": ["optimizers.replay", str(ga_run / "result.json"), "--out",
                   str(tmp_path / "r.gif")],
    }[command]  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", *argv],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        preexec_fn=_file_size_limit(300),
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "File too large" in lines[0], done.stderr


@pytest.fixture(scope="module")
def result_json(ga_run) -> Path:
    return ga_run / "result.json"


def test_replay_refuses_to_overwrite_its_input(result_json, tmp_path, capsys):
    pytest.importorskip("imageio")
    source = tmp_path / "r.json"
    source.write_bytes(result_json.read_bytes())
    exits_2(replay_main, [str(source), "--out", str(source)])
    one_line_error(capsys, 2, "input file")
    assert source.read_bytes() == result_json.read_bytes()


def test_replay_out_a_directory_exits_2(result_json, tmp_path, capsys):
    pytest.importorskip("imageio")
    exits_2(replay_main, [str(result_json), "--out", str(tmp_path)])
    one_line_error(capsys, 2, "--out", "directory")


# ---------------------------------------------------------------------------------------
# results.jsonl rows: checked on read, bad ones reported once and never ranked
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board") / "lb"
    assert leaderboard_main([*LB_TINY, "--out", str(out)]) == 0
    return out


def _row(board: Path) -> dict:
    return json.loads((board / "results.jsonl").read_text(encoding="utf-8").splitlines()[0])


def _other_outcome(row) -> str:
    return "singular" if row["outcome"] != "singular" else "completed"


def _forged(row):
    return {**row, "solver": "forger", "score": row["score"] / 2}


BAD_ROWS = [
    ("non-UTF-8 byte", lambda row: b'{"solver": "\xff"}', "not UTF-8"),
    ("list-valued key", lambda row: {**row, "solver": ["forger"]}, "'solver'"),
    ("score not a number", lambda row: {**row, "solver": "forger", "score": "abc"}, "'score'"),
    (
        "no outcome",
        lambda row: {k: v for k, v in row.items() if k != "outcome"} | {"solver": "forger"},
        "'outcome'",
    ),  # fmt: skip
    ("NaN score", lambda row: {**row, "solver": "forger", "score": math.nan}, "'score'"),
    ("forged score", _forged, "scores"),
    ("forged outcome", lambda row: {**_forged(row), "outcome": _other_outcome(row)}, "ends"),
    ("deep nesting", lambda row: b"[" * 100_000 + b"]" * 100_000, "not JSON"),
]


@pytest.mark.parametrize(("name", "make", "words"), BAD_ROWS, ids=[r[0] for r in BAD_ROWS])
def test_bad_results_rows_are_reported_once_and_never_ranked(board, tmp_path, capsys, name,
                                                             make, words):  # fmt: skip
    out = tmp_path / "lb"
    out.mkdir()
    good = (board / "results.jsonl").read_bytes()
    bad = make(_row(board))
    line = bad if isinstance(bad, bytes) else json.dumps(bad).encode()
    (out / "results.jsonl").write_bytes(good + line + b"\n")
    assert leaderboard_main([*LB_TINY, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    warnings = [x for x in err.splitlines() if "bad row" in x]
    assert len(warnings) == 1 and words in warnings[0], err
    assert "skipped 1 bad row(s)" in warnings[0]  # the good row passed its checks
    assert "Traceback" not in err
    board_json = json.loads((out / "leaderboard.json").read_text(encoding="utf-8"))
    assert "forger" not in json.dumps(board_json["ranking"])
    assert "nan" not in (out / "leaderboard.md").read_text(encoding="utf-8")


# ---------------------------------------------------------------------------------------
# Ray: a dead address fails in seconds
# ---------------------------------------------------------------------------------------
def test_ray_dead_address_fails_fast(tmp_path, capsys):
    pytest.importorskip("ray")
    import time

    start = time.monotonic()
    code = leaderboard_main([*LB_TINY, "--backend", "ray", "--address", "127.0.0.1:1", "--out",
                             str(tmp_path / "lb")])  # fmt: skip
    assert code == 2
    assert time.monotonic() - start < 60
    err = capsys.readouterr().err
    assert "no Ray cluster answers at 127.0.0.1:1" in err and "Traceback" not in err
