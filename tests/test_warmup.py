"""ua_env.warmup: every kernel family compiled up front, one line each, nothing left over.

Whether numba compiled or loaded anything is read here straight from numba's dispatcher
counters, independently of the module's own bookkeeping.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from numba.core.dispatcher import Dispatcher

import ua_env
from ua_env.warmup import (
    COLD_CACHE_NOTICE,
    FAMILIES,
    GA_FAMILIES,
    compile_kernels,
    disk_cache_is_cold,
)

ROOT = Path(__file__).resolve().parents[1]
COMPILED = re.compile(r"compiled in [0-9.]+ s")


def numba_work_done() -> int:
    """Compilations plus disk-cache loads so far, over every compiled function of ua_env."""
    total = 0
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith("ua_env"):
            continue
        for value in vars(module).values():
            if isinstance(value, Dispatcher):
                total += sum(value.stats.cache_misses.values())
                total += sum(value.stats.cache_hits.values())
    return total


def test_every_family_is_reported_once_and_a_second_call_does_no_work():
    lines: list[str] = []
    first = compile_kernels(progress=lines.append)
    assert [r.name for r in first] == [name for name, _, _ in FAMILIES]
    family_lines = [line for line in lines if line != COLD_CACHE_NOTICE]
    assert len(family_lines) == len(FAMILIES)
    for report, line in zip(first, family_lines, strict=True):
        assert report.name in line
        assert report.status in ("compiled", "loaded", "in memory")

    before = numba_work_done()
    again: list[str] = []
    second = compile_kernels(progress=again.append)
    assert numba_work_done() == before  # numba neither compiled nor loaded anything
    assert [r.status for r in second] == ["in memory"] * len(FAMILIES)
    assert all(r.compiled == 0 and r.loaded == 0 for r in second)
    assert all("already in memory" in line for line in again)

    quiet: list[str] = []
    compile_kernels(progress=quiet.append, only_compiling=True)
    assert quiet == []  # what ua-train-ga prints once its kernels are there: nothing
    assert not disk_cache_is_cold()  # and the next process will load them


def test_a_command_warms_only_the_families_it_names():
    lines: list[str] = []
    reports = compile_kernels(progress=lines.append, families=GA_FAMILIES)
    assert [r.name for r in reports] == list(GA_FAMILIES)
    assert [line for line in lines if line != COLD_CACHE_NOTICE][0].split()[0] == "simulate"
    assert len([line for line in lines if line != COLD_CACHE_NOTICE]) == len(GA_FAMILIES)
    # in FAMILIES' order whatever the order asked for, each once
    again = compile_kernels(progress=None, families=("simulate_batch", "simulate"))
    assert [r.name for r in again] == ["simulate", "simulate_batch"]


def test_an_unknown_family_is_refused_before_any_work():
    with pytest.raises(ValueError, match="unknown kernel family 'simulat'; the families are "):
        compile_kernels(progress=None, families=["simulat"])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "ua_env.warmup", "env", "step"], env=env,
                          capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 2
    assert "unknown kernel family 'env'" in done.stderr.splitlines()[-1]
    assert done.stdout == ""


def test_a_fresh_cache_folder_is_cold(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(ROOT)}
    probe = "from ua_env.warmup import disk_cache_is_cold; print(disk_cache_is_cold())"
    done = subprocess.run(
        [sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "True"


def test_after_the_warm_up_no_entry_point_compiles_anything():
    compile_kernels(progress=None)
    before = numba_work_done()
    # Other inputs than the warm-up's own: other scenarios, sizes, options.
    env = gym.make("UnderactuatedAvoid-v0", scenario="three-obstacles")
    _, info = env.reset(seed=3)
    env.step(int(np.flatnonzero(info["action_mask"])[-1]))
    envs = gym.make_vec("UnderactuatedAvoid-v0", num_envs=3, scenario="four-link")
    _, info = envs.reset(seed=1)
    envs.step(np.argmax(info["action_mask"], axis=1))
    moving = ua_env.load_scenario("moving-obstacle")
    ua_env.simulate(moving, [1] * moving.n_intervals, virtual_force=False)
    four = ua_env.load_scenario("four-link")
    batch = ua_env.simulate_batch(four, np.zeros((5, four.n_intervals), int), trajectories=True)
    ua_env.advance_states("paper", np.zeros((4, 6)), 3, 1)
    assert batch.energy.shape == (5,)
    assert numba_work_done() == before


@pytest.mark.slow
def test_the_disk_cache_makes_a_second_process_load_instead_of_compile(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "ua_env.warmup"]
    cold = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    cold_lines = cold.stdout.splitlines()
    assert cold_lines[0] == COLD_CACHE_NOTICE
    assert COMPILED.search(cold_lines[1])  # the first family compiles the shared kernels
    for name, _, _ in FAMILIES:
        assert any(line.split()[:len(name.split())] == name.split() for line in cold_lines)

    warm = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    assert COLD_CACHE_NOTICE not in warm.stdout
    assert not COMPILED.search(warm.stdout)
    assert "loaded from the disk cache" in warm.stdout
    assert warm.stdout.startswith("  " + FAMILIES[0][0])


def _fresh_kernel(module: str):
    """A new compiled function (never cached) that claims to live in ``module``."""
    from numba import njit

    def probe(x):
        return x + 1

    probe.__module__ = module
    return njit(probe)


def test_the_first_compilation_in_a_process_prints_one_notice(capsys, monkeypatch):
    from ua_env.physics import compile_notice

    monkeypatch.setattr(compile_notice._LISTENER, "told", False)
    compile_notice.install()
    _fresh_kernel("somebody_else.module")(1)  # not ua-env's: no notice
    assert capsys.readouterr().err == ""
    with compile_notice.silenced():
        _fresh_kernel("ua_env.probe")(1)
    assert capsys.readouterr().err == ""
    _fresh_kernel("ua_env.probe")(1)
    assert capsys.readouterr().err == compile_notice.NOTICE + "\n"
    _fresh_kernel("ua_env.probe")(2.0)  # once per process
    assert capsys.readouterr().err == ""
