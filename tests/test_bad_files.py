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
from helpers_bad_files import LB_TINY, error_lines, evil_pickle, exits_2, one_line_error
from helpers_solvers import REPO_ROOT, read_result

from optimizers.cli.leaderboard import main as leaderboard_main
from optimizers.cli.replay import main as replay_main
from optimizers.cli.reproduce import main as reproduce_main
from optimizers.cli.train_ga import main as train_ga_main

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
    ("dead not a list", lambda t, doc: _edit(["dead"], {"a": 1})(doc), ["'dead'"]),
    ("dead empty prefix", lambda t, doc: _edit(["dead"], [[[], 1.0]])(doc), ["'dead'", "genes"]),
    ("dead gene", lambda t, doc: _edit(["dead"], [[[99], 1.0]])(doc), ["gene of 'dead'"]),
    (
        "failed_prefixes not a bool",
        lambda t, doc: _edit(["settings", "failed_prefixes"], "yes")(doc),
        ["failed_prefixes", "true or false"],
    ),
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
    one_line_error(capsys, 2, "checkpoint", "is a directory")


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
        assert train_ga_main([*GA_TINY, "--out", str(out), "--force"]) == 0  # a finished run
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
        "train_ga": ["optimizers.cli.train_ga", *GA_TINY, "--out", str(tmp_path / "ga")],
        "leaderboard": ["optimizers.cli.leaderboard", *LB_TINY, "--out", str(tmp_path / "lb")],
        "replay": ["optimizers.cli.replay", str(ga_run / "result.json"), "--out",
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
    lines = error_lines(done.stderr)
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
    ("NaN score", lambda row: {**row, "solver": "forger", "score": math.nan},
     "NaN is not a JSON number"),
    ("Infinity clearance", lambda row: {**row, "solver": "forger", "min_clearance": math.inf},
     "Infinity is not a JSON number"),
    ("-Infinity energy", lambda row: {**row, "solver": "forger", "energy": -math.inf},
     "-Infinity is not a JSON number"),
    ("forged score", _forged, "scores"),
    ("forged outcome", lambda row: {**_forged(row), "outcome": _other_outcome(row)}, "ends"),
    ("deep nesting", lambda row: b"[" * 100_000 + b"]" * 100_000, "not JSON: nests"),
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


# ---------------------------------------------------------------------------------------
# Output folders (docs/training.md, "What an output folder is protected from"): no write
# outside the output folder, no finished run destroyed, no hang. Every case runs the real
# command and stops before any work (no kernel is compiled): exit 2, one line, and the
# files around it as they were.
# ---------------------------------------------------------------------------------------
def _tree(root: Path) -> dict[str, bytes | str]:
    """Every path below ``root`` with its content (a link: its target; a folder: "/")."""
    tree: dict[str, bytes | str] = {}
    for path in sorted(root.rglob("*")):
        key = str(path.relative_to(root))
        if path.is_symlink():
            tree[key] = f"-> {os.readlink(path)}"
        elif path.is_file():
            tree[key] = path.read_bytes()
        elif path.is_dir():
            tree[key] = "/"
        else:
            tree[key] = "special"
    return tree


def _named_scenario(tmp_path: Path, name: str) -> Path:
    import dataclasses

    from ua_env.scenarios.scenario import load_scenario, save_scenario

    path = tmp_path / "named.toml"
    save_scenario(dataclasses.replace(load_scenario("paper"), name=name), path)
    return path


HOSTILE = ["../../escape", "/tmp/ua-escape-abs", "a/b", "..", "x\nrm -rf ~"]


@pytest.mark.parametrize("name", HOSTILE, ids=range(len(HOSTILE)))
def test_a_scenario_name_never_puts_the_default_folder_outside_runs(name, tmp_path, monkeypatch):
    from optimizers.cli.train_ga import parse_args

    try:
        scenario = _named_scenario(tmp_path, name)
    except ValueError:
        pytest.skip("the scenario itself refuses this name")
    monkeypatch.chdir(tmp_path)
    args = parse_args(["--scenario", str(scenario), "--seed", "3"])
    assert args.out.parent == Path("runs") and args.out.name.startswith("ga-")
    assert args.out.name.endswith("-seed3") and (tmp_path / args.out).resolve().parent == (
        tmp_path / "runs").resolve()  # fmt: skip


def test_train_ga_uses_the_safe_default_folder_and_writes_nothing_else(tmp_path, monkeypatch,
                                                                       capsys):  # fmt: skip
    """A finished run in the sanitised default folder: the command stops there (exit 2),
    which shows where it would have written; nothing outside runs/ appears."""
    from optimizers.cli.train_ga import parse_args

    work = tmp_path / "work"
    work.mkdir()
    scenario = _named_scenario(tmp_path, "../../escape")
    monkeypatch.chdir(work)
    argv = [*GA_TINY, "--scenario", str(scenario)]
    folder = work / parse_args(argv).out
    folder.mkdir(parents=True)
    (folder / "result.json").write_text('{"finished": true}')
    before = _tree(tmp_path)
    exits_2(train_ga_main, argv)
    one_line_error(capsys, 2, "finished run", "--force")
    assert _tree(tmp_path) == before


def test_a_lock_that_is_a_link_stops_train_ga_and_its_target_is_kept(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "run"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    exits_2(train_ga_main, [*GA_TINY, "--out", str(out)])
    one_line_error(capsys, 2, ".lock", "symbolic link")
    assert victim.read_text() == "precious\n" and sorted(os.listdir(out)) == [".lock"]


def test_a_results_file_that_is_a_link_stops_the_leaderboard(tmp_path, capsys):
    victim = tmp_path / "victim.jsonl"
    victim.write_text("precious\n")
    out = tmp_path / "lb"
    out.mkdir()
    (out / "results.jsonl").symlink_to(victim)
    exits_2(leaderboard_main, [*LB_TINY, "--out", str(out)])
    one_line_error(capsys, 2, "results.jsonl", "symbolic link")
    assert victim.read_text() == "precious\n"


def test_a_default_folder_that_is_a_link_stops_train_ga(tmp_path, monkeypatch, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "ga-paper-seed0").symlink_to(elsewhere, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    exits_2(train_ga_main, list(GA_TINY))
    one_line_error(capsys, 2, "default output folder", "symbolic link", "--out")
    assert list(elsewhere.iterdir()) == []


def test_a_suite_id_with_a_path_keeps_the_motion_png_in_its_folder(monkeypatch, tmp_path):
    """The web report's motion diagrams are drawn in a temporary folder: an id of ../ or
    an absolute path must not reach out of it."""
    import types

    import ua_env.rollouts.simulate as simulate_module
    import ua_env.viz.plotting as plotting
    from optimizers.benchmark.leaderboard.web_report import motion_pictures

    written: list[Path] = []

    def fake_plot(result, path, **kwargs):
        written.append(Path(path))
        Path(path).write_bytes(b"PNG")
        return Path(path)

    outcome = types.SimpleNamespace(label="completed")
    played = types.SimpleNamespace(outcome=outcome, score=1.0)
    monkeypatch.setattr(simulate_module, "simulate", lambda scenario, sequence: played)
    monkeypatch.setattr(plotting, "plot_motion_diagram", fake_plot)
    ids = ["../../escape", str(tmp_path / "abs"), "a/b"]
    rows = [{"scenario": i, "solver": "x", "seed": 0, "score": 1.0, "outcome": "completed",
             "sequence": [2]} for i in ids]  # fmt: skip
    pictures = motion_pictures(rows, {i: object() for i in ids})
    assert sorted(pictures) == sorted(ids)
    assert len({p.parent for p in written}) == 1 and all(len(p.name) < 120 for p in written)
    assert not (tmp_path / "abs.png").exists() and not list(tmp_path.iterdir())


def test_train_ga_into_a_finished_run_exits_2_and_keeps_it(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "result.json").write_text('{"seed": 0}')
    (out / "checkpoint.json").write_text('{"generation": 300}')
    before = _tree(out)
    exits_2(train_ga_main, [*GA_TINY, "--seed", "1", "--out", str(out)])
    one_line_error(capsys, 2, "holds a finished run", "result.json", "--resume", "--force")
    assert _tree(out) == before  # not even a .lock


def test_train_ppo_into_a_finished_run_exits_2_and_keeps_it(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    from optimizers.cli.train_ppo import main as train_ppo_main

    out = tmp_path / "run"
    out.mkdir()
    (out / "result.json").write_text('{"seed": 0}')
    exits_2(train_ppo_main, ["--seed", "1", "--out", str(out), "--quiet", "--no-figures"])
    one_line_error(capsys, 2, "holds a finished run", "--force")
    assert (out / "result.json").read_text() == '{"seed": 0}'


def test_the_training_commands_offer_force(capsys):
    with pytest.raises(SystemExit):
        train_ga_main(["--help"])
    assert "--force" in capsys.readouterr().out


@pytest.mark.parametrize("target", ["results.jsonl", "leaderboard.md", "hard-link"])
def test_export_ompl_db_never_overwrites_the_boards_own_files(tmp_path, capsys, target):
    out = tmp_path / "lb"
    out.mkdir()
    (out / "results.jsonl").write_text('{"solver": "x"}\n')
    (out / "leaderboard.md").write_text("# the board\n")
    (tmp_path / "hard-link").hardlink_to(out / "results.jsonl")
    db = out / target if target != "hard-link" else tmp_path / target
    before = _tree(tmp_path)
    exits_2(leaderboard_main, [*LB_TINY, "--out", str(out), "--export-ompl-db", str(db)])
    one_line_error(capsys, 2, "--export-ompl-db", target)
    assert _tree(tmp_path) == before


def _minimal_result(path: Path, **best) -> Path:
    from ua_env.scenarios.scenario import load_scenario

    paper = load_scenario("paper")
    best = {"sequence": [2] * paper.n_intervals, **best}
    text = json.dumps({"scenario": paper.to_dict(), "virtual_force": True, "best": best})
    path.write_text(text)
    return path


def test_replay_out_at_a_checkpoint_exits_2_and_keeps_it(tmp_path, capsys):
    pytest.importorskip("imageio")
    source = _minimal_result(tmp_path / "result.json")
    checkpoint = tmp_path / "checkpoint.json"
    checkpoint.write_text('{"generation": 3}')
    exits_2(replay_main, [str(source), "--out", str(checkpoint)])
    one_line_error(capsys, 2, "--out", "checkpoint.json", "not a GIF")
    assert checkpoint.read_text() == '{"generation": 3}'


def test_replay_out_a_link_exits_2(tmp_path, capsys):
    pytest.importorskip("imageio")
    source = _minimal_result(tmp_path / "result.json")
    (tmp_path / "replay.gif").symlink_to(tmp_path / "elsewhere.gif")
    exits_2(replay_main, [str(source)])
    one_line_error(capsys, 2, "replay.gif", "symbolic link")
    assert not (tmp_path / "elsewhere.gif").exists()


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_replay_refuses_non_finite_json_naming_the_file(tmp_path, capsys, constant):
    source = _minimal_result(tmp_path / "result.json")
    source.write_text(source.read_text().replace('"sequence"', f'"energy": {constant}, "sequence"'))
    exits_2(replay_main, [str(source)])
    one_line_error(capsys, 2, "result.json", f"{constant} is not a JSON number")


def _exits_2_within(function, argv, seconds: float = 30.0) -> None:
    """``function(argv)`` exits with 2 within ``seconds``: a FIFO must not block it."""
    import threading

    codes: list[object] = []

    def run():
        try:
            function(argv)
            codes.append("returned")
        except SystemExit as exc:
            codes.append(exc.code)
        except BaseException as exc:  # noqa: BLE001 - reported below
            codes.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert codes, f"{argv} blocked for {seconds} s"
    assert codes == [2], codes


def _special(tmp_path: Path, kind: str, name: str) -> Path:
    if kind == "dev-zero":
        return Path("/dev/zero")
    path = tmp_path / name
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(("kind", "words"), [("fifo", "FIFO"), ("dev-zero", "character device")])
def test_a_special_file_as_the_scenario_exits_2_at_once(tmp_path, capsys, kind, words):
    path = _special(tmp_path, kind, "scenario.toml")
    argv = [*GA_TINY, "--scenario", str(path), "--out", str(tmp_path / "o")]
    _exits_2_within(train_ga_main, argv)
    one_line_error(capsys, 2, "--scenario", words)


@pytest.mark.parametrize(("kind", "words"), [("fifo", "FIFO"), ("dev-zero", "character device")])
def test_a_special_file_as_the_replay_input_exits_2_at_once(tmp_path, capsys, kind, words):
    path = _special(tmp_path, kind, "result.json")
    _exits_2_within(replay_main, [str(path), "--out", str(tmp_path / "r.gif")])
    one_line_error(capsys, 2, words)


def test_a_fifo_checkpoint_exits_2_at_once(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    os.mkfifo(out / "checkpoint.json")
    _exits_2_within(train_ga_main, [*GA_TINY, "--out", str(out), "--resume"])
    one_line_error(capsys, 2, "checkpoint", "FIFO")


def test_a_fifo_results_file_exits_2_at_once(tmp_path, capsys):
    out = tmp_path / "lb"
    out.mkdir()
    os.mkfifo(out / "results.jsonl")
    _exits_2_within(leaderboard_main, [*LB_TINY, "--out", str(out)])
    one_line_error(capsys, 2, "results.jsonl", "FIFO")
