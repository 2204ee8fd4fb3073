"""``--progress``: a bar on a terminal, a plain line every few seconds off one, or nothing
(:mod:`optimizers.common.progress`), in the library and in the commands' real processes."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import time

import pytest
from helpers_solvers import REPO_ROOT, run_train_ga

from optimizers.cli.args import shown_progress
from optimizers.cli.train_ga import parse_args
from optimizers.common.progress import DEFAULT_INTERVAL, Progress, ProgressMode

#: One generation line of ua-train-ga: "GA: 40/200 gen (20%), 0.4 s, ..."
GA_LINE = re.compile(r"^GA: (\d+)/200 gen \(\d+%\), ")


# -- the modes --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "mode"),
    [
        ("auto", ProgressMode("auto", DEFAULT_INTERVAL)),
        ("bar", ProgressMode("bar")),
        ("lines", ProgressMode("lines", 10.0)),
        ("lines:0.5", ProgressMode("lines", 0.5)),
        ("lines:30", ProgressMode("lines", 30.0)),
        ("none", ProgressMode("none")),
    ],
)
def test_a_mode_parses(text, mode):
    assert ProgressMode.parse(text) == mode
    assert ProgressMode.parse(mode) is mode


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("loud", "expected one of auto, bar, lines, lines:SECONDS, none"),
        ("bar:2", "only lines takes :SECONDS"),
        ("lines:", "positive number of seconds"),
        ("lines:0", "positive number of seconds"),
        ("lines:-1", "positive number of seconds"),
        ("lines:nan", "positive number of seconds"),
        ("lines:soon", "positive number of seconds"),
    ],
)
def test_a_bad_mode_is_an_error_naming_it_and_exits_2(text, message, capsys):
    with pytest.raises(ValueError, match=message):
        ProgressMode.parse(text)
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--progress", text])
    assert exit_info.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after argparse's usage
    assert last.startswith("ua-train-ga: error: argument --progress: ") and message in last


def test_the_commands_default_is_auto_and_quiet_means_none():
    assert shown_progress(parse_args([])) == ProgressMode("auto")
    assert shown_progress(parse_args(["--progress", "lines:2"])) == ProgressMode("lines", 2.0)
    assert shown_progress(parse_args(["--quiet", "--progress", "bar"])) == ProgressMode("none")


def test_auto_is_a_bar_on_a_terminal_and_lines_anywhere_else():
    pytest.importorskip("tqdm")
    master, slave = os.openpty()  # a real terminal, as a user's shell gives stderr
    with os.fdopen(slave, "w") as terminal:
        progress = Progress("auto", "task", total=3, stream=terminal)
        assert progress.shown_as == "bar"
        progress.update(3)
        progress.close()
    os.close(master)
    read, write = os.pipe()  # a pipe, as a log file or CI gives stderr
    with os.fdopen(write, "w") as pipe:
        progress = Progress("auto", "task", total=3, stream=pipe)
        assert progress.shown_as == "lines"
        progress.close()
    os.close(read)


# -- the lines --------------------------------------------------------------------------


def test_lines_come_on_time_even_without_updates_and_end_with_a_last_one():
    stream = io.StringIO()
    with Progress("lines:0.05", "report", stream=stream):
        time.sleep(0.4)  # a step that reports nothing, as the leaderboard's report
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3, lines
    assert all(re.fullmatch(r"report: \d+\.\d s", line) for line in lines[:-1]), lines
    assert re.fullmatch(r"report: done in \d+\.\d s", lines[-1]), lines


def test_a_line_gives_the_count_the_share_the_time_left_and_the_notes():
    stream = io.StringIO()
    progress = Progress("lines:60", "GA", total=300, unit="gen", stream=stream)
    progress.update(120, best="6.7e+06")
    line = progress.line()
    progress.close()
    assert re.fullmatch(r"GA: 120/300 gen \(40%\), \d+\.\d s, about \d+\.?\d* s left, "
                        r"best=6\.7e\+06", line), line  # fmt: skip
    assert stream.getvalue() == ""  # shorter than its interval: no line, no last line


def test_none_prints_nothing_and_a_failed_task_no_last_line():
    stream = io.StringIO()
    with Progress("none", "GA", total=5, stream=stream) as progress:
        progress.update(5)
        progress.write("a message is still printed")
    assert stream.getvalue() == "a message is still printed\n"
    stream = io.StringIO()
    with pytest.raises(RuntimeError), Progress("lines:0.05", "GA", stream=stream):
        time.sleep(0.15)
        raise RuntimeError("the task failed")
    assert stream.getvalue() and "done" not in stream.getvalue()


# -- the commands, in real processes with stderr a pipe ---------------------------------


def ga_lines(stderr: str) -> list[int]:
    """The generation counts of ua-train-ga's progress lines in ``stderr``."""
    return [int(m.group(1)) for m in map(GA_LINE.match, stderr.splitlines()) if m]


def test_ua_train_ga_prints_a_line_every_interval_off_a_terminal(tmp_path):
    done = run_train_ga("--pop", "20", "--gens", "200", "--no-figures", "--progress",
                        "lines:0.2", "--out", str(tmp_path / "run"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    counts = ga_lines(done.stderr)
    assert len(counts) >= 3, done.stderr  # 200 generations take well over 0.6 s
    assert counts == sorted(counts) and counts[-1] == 200, done.stderr
    assert "GA: 200/200 gen (100%), done in" in done.stderr
    assert "GA:" not in done.stdout  # stdout keeps the summary only
    assert "energy E" in done.stdout


@pytest.mark.parametrize("option", [["--progress", "none"], ["--quiet"]])
def test_ua_train_ga_prints_no_progress_with_none_or_quiet(option, tmp_path):
    done = run_train_ga("--pop", "20", "--gens", "200", "--no-figures", *option,
                        "--out", str(tmp_path / "run"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert not ga_lines(done.stderr) and "GA:" not in done.stderr, done.stderr


def test_ua_leaderboard_report_step_prints_lines(tmp_path):
    submission = tmp_path / "submission.json"
    submission.write_text(json.dumps({"name": "mine", "sequences": {"paper": [2] * 20}}))
    done = subprocess.run(
        [sys.executable, "-m", "optimizers.cli.leaderboard", "--suite", "ua-bench-v1",
         "--submission", str(submission),
         "--out", str(tmp_path / "lb"), "--stats-reps", "100", "--progress", "lines:0.2"],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = [line for line in done.stderr.splitlines() if line.startswith("report: ")]
    assert len(report) >= 2 and report[-1].startswith("report: done in "), done.stderr


def test_ua_replay_prints_lines_while_it_draws(tmp_path):
    pytest.importorskip("pygame")
    pytest.importorskip("imageio")
    run = tmp_path / "run"
    assert run_train_ga("--pop", "10", "--gens", "2", "--quiet", "--no-figures",
                        "--out", str(run)).returncode == 0  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "optimizers.cli.replay", str(run / "result.json"), "--size",
         "100", "--progress", "lines:0.1"],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    n = re.match(r"wrote \S+ \((\d+) frames", done.stdout).group(1)  # a short GA's may collide
    frames = [line for line in done.stderr.splitlines() if line.startswith("frames: ")]
    assert frames and frames[-1].startswith(f"frames: {n}/{n} frame (100%), done in"), frames


def test_ppo_steps_print_lines(capsys):
    pytest.importorskip("sb3_contrib")
    from sb3_contrib import MaskablePPO

    from optimizers.solvers.ppo import limited_threads, without_log_folder
    from optimizers.solvers.ppo.callbacks import StepProgress
    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

    with limited_threads(1):
        venv = UnderactuatedAvoidVecEnv(num_envs=2, reward_scale=1e-9)
        model = MaskablePPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)
        without_log_folder(model)  # no empty SB3-<date> folder in the temp dir
        steps = StepProgress("lines:0.02")
        model.learn(total_timesteps=64, callback=steps)
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("PPO: ")]
    assert lines and lines[-1].startswith("PPO: 64/64 step (100%), done in"), lines
