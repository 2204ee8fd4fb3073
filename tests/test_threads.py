"""The thread policy of ua_env.physics.threads: the adaptive choice between serial and
parallel, the modes, and that no mode changes a result."""

import os
import subprocess
import sys

import gymnasium as gym
import numba
import numpy as np
import pytest

import ua_env
from ua_env.physics import threads
from ua_env.physics.threads import FIRST_TRIAL, LAST_TRIAL, ThreadChoice, set_thread_mode


def play(choice: ThreadChoice, calls: int, seconds_per_row) -> list[int]:
    """Feed ``choice`` ``calls`` calls of 64 rows timed by ``seconds_per_row(threads)``;
    returns the thread counts it picked."""
    picked = []
    for _ in range(calls):
        use = choice.threads_for_next_call()
        picked.append(use)
        choice.record(use, 64, 64 * seconds_per_row(use))
    return picked


def test_first_call_is_parallel_and_not_measured_then_serial_is_tried_once():
    choice = ThreadChoice(2)
    picked = play(choice, 3, lambda t: 1e-5)
    assert picked == [2, 2, 1]  # warm-up (may include a compile), measured, serial trial


def test_picks_the_faster_mode_and_tries_the_other_less_and_less_often():
    choice = ThreadChoice(2)
    picked = play(choice, 600, lambda t: 1e-5 if t == 1 else 3e-5)  # serial 3x faster
    settled = picked[3:]
    assert settled.count(1) > 0.95 * len(settled)
    trials = [i for i, t in enumerate(settled) if t == 2]
    gaps = np.diff(trials)
    assert gaps[0] == FIRST_TRIAL + 1 and all(np.diff(gaps) >= 0)
    assert gaps[-1] == LAST_TRIAL + 1


def test_one_call_held_up_does_not_switch_the_mode():
    """The operating system may hold up any one call (an interrupt, a page fault): the
    median of the recent calls ignores it, so the faster mode stays."""
    choice = ThreadChoice(2)
    play(choice, 40, lambda t: 1e-5 if t == 2 else 2e-5)  # quiet: parallel wins
    while choice.threads_for_next_call() != 2:
        pass
    choice.record(2, 64, 64 * 1e-3)  # one parallel call 100x slower than the others
    assert choice.seconds_per_row(2) == pytest.approx(1e-5)
    picked = play(choice, 8, lambda t: 1e-5 if t == 2 else 2e-5)
    assert picked.count(2) >= 7


def test_follows_the_load_when_it_changes():
    choice = ThreadChoice(2)
    play(choice, 300, lambda t: 1e-5 if t == 2 else 2e-5)  # quiet: parallel wins
    assert choice.threads_for_next_call() in (1, 2)
    # a busy core arrives: parallel becomes 4x slower than serial
    picked = play(choice, 2000, lambda t: 2e-5 if t == 1 else 8e-5)
    assert picked[-100:].count(1) >= 99


def test_modes_are_checked_and_restored():
    previous = set_thread_mode("serial")
    try:
        assert threads.thread_mode() == "serial"
        with pytest.raises(ValueError, match="thread mode must be one of"):
            set_thread_mode("fast")
    finally:
        set_thread_mode(previous)
    assert threads.thread_mode() == previous


def test_a_bad_UA_ENV_THREADS_is_a_one_line_error():
    env = dict(os.environ, UA_ENV_THREADS="many")
    out = subprocess.run([sys.executable, "-c", "import ua_env.physics.threads"],
                         capture_output=True, text=True, env=env)  # fmt: skip
    assert out.returncode != 0
    assert "UA_ENV_THREADS must be one of adaptive, parallel, serial, got 'many'" in out.stderr


def test_parallel_rows_serial_mode_runs_on_one_thread_and_restores_the_count():
    launched = numba.get_num_threads()
    previous = set_thread_mode("serial")
    try:
        with threads.parallel_rows(64, "test") as chunks:
            assert numba.get_num_threads() == 1
            assert chunks == min(64, threads.CHUNKS_PER_THREAD)
    finally:
        set_thread_mode(previous)
    assert numba.get_num_threads() == launched


def test_every_mode_gives_the_same_vector_env_trajectories_and_batch_results():
    actions = np.random.default_rng(3).integers(0, 3, size=(60, 16))
    sequences = np.random.default_rng(4).integers(0, 3, size=(40, 20))
    results = {}
    for mode in threads.THREAD_MODES:
        previous = set_thread_mode(mode)
        try:
            venv = gym.make_vec("UnderactuatedAvoid-v0", num_envs=16)
            obs, _ = venv.reset(seed=1)
            trace = [obs]
            for a in actions:
                obs, reward, *_ = venv.step(a)
                trace += [obs, reward]
            venv.close()
            batch = ua_env.simulate_batch("paper", sequences)
            results[mode] = (np.concatenate([np.ravel(x) for x in trace]), batch.score)
        finally:
            set_thread_mode(previous)
    base = results["adaptive"]
    for mode, (trace, score) in results.items():
        np.testing.assert_array_equal(trace, base[0], err_msg=mode)
        np.testing.assert_array_equal(score, base[1], err_msg=mode)

