"""The Makefile's two commands: set-up on first use (and after pyproject.toml changes) only.

``make -n`` prints the commands a target would run without running them, on a copy of the
three files the rules read, so nothing is installed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    for name in ("Makefile", "pyproject.toml", "setup.sh"):
        shutil.copy2(ROOT / name, tmp_path / name)
    return tmp_path


def make_dry_run(tree: Path, *arguments: str) -> str:
    """The commands ``make -n ARGUMENTS`` prints, as a top-level make would (under
    ``make test`` the parent's MAKELEVEL, MAKEFLAGS and ARGS would otherwise leak in)."""
    leaks = ("MAKELEVEL", "MAKEFLAGS", "MFLAGS", "ARGS")
    env = {k: v for k, v in os.environ.items() if k not in leaks}
    done = subprocess.run(
        ["make", "--no-print-directory", "-n", *arguments],
        cwd=tree, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return done.stdout


def dry_run(tree: Path, target: str) -> str:
    return make_dry_run(tree, target)


FULL_STAMP, GA_STAMP = ".ua-env-setup", ".ua-env-setup-ga"


def finish_setup(tree: Path, age: float, stamps=(FULL_STAMP, GA_STAMP)) -> None:
    """What a finished setup.sh leaves: its stamps (a full set-up writes both, ``setup.sh
    ga`` the GA's), ``age`` seconds newer than the inputs."""
    inputs = max((tree / n).stat().st_mtime for n in ("pyproject.toml", "setup.sh"))
    for name in stamps:
        stamp = tree / ".venv" / name
        stamp.parent.mkdir(exist_ok=True)
        stamp.touch()
        os.utime(stamp, (inputs + age, inputs + age))


@pytest.mark.parametrize("target", ["run", "test"])
def test_a_fresh_clone_sets_up_first(tree, target):
    commands = dry_run(tree, target)
    # make run installs only the GA's share (core + ga extra), make test everything
    assert commands.splitlines()[0] == ("bash setup.sh ga" if target == "run" else "bash setup.sh")
    expected = (
        ".venv/bin/ua-train-ga --force" if target == "run" else ".venv/bin/python -m pytest -n 2"
    )
    assert expected in commands


def test_a_finished_setup_is_not_repeated(tree):
    finish_setup(tree, age=10)
    commands = dry_run(tree, "run")
    assert "setup.sh" not in commands
    assert commands.strip() == ".venv/bin/ua-train-ga --force"


def test_an_edited_pyproject_sets_up_again(tree):
    finish_setup(tree, age=-10)  # pyproject.toml changed after the last set-up
    assert dry_run(tree, "test").splitlines()[0] == "bash setup.sh"


def test_an_interrupted_setup_is_redone(tree):
    (tree / ".venv").mkdir()  # setup.sh made the venv but never reached its last line
    assert dry_run(tree, "run").splitlines()[0] == "bash setup.sh ga"


def test_the_ga_set_up_serves_make_run_but_not_make_test(tree):
    finish_setup(tree, age=10, stamps=(GA_STAMP,))
    assert dry_run(tree, "run").strip() == ".venv/bin/ua-train-ga --force"
    assert dry_run(tree, "test").splitlines()[0] == "bash setup.sh"


def test_setup_refuses_an_unknown_set_up(tree):
    done = subprocess.run(["bash", "setup.sh", "everything"], cwd=tree, capture_output=True,
                          text=True)  # fmt: skip
    assert done.returncode == 2
    assert "unknown set-up 'everything'" in done.stderr
    assert not (tree / ".venv").exists()  # refused before anything was made


def test_extra_arguments_reach_the_command(tree):
    finish_setup(tree, age=10)
    expected = ".venv/bin/ua-train-ga --force --seed 3"
    assert make_dry_run(tree, "run", "ARGS=--seed 3").strip() == expected
