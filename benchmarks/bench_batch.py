"""Throughput of the batch engine and the native vector env on the paper scenario.

(a) 30,000 random PSC sequences (the paper's whole GA budget, 100 x 300) through
    ``simulate_batch``: wall time, rollouts/s, and the ratio against a plain Python loop over
    ``env.step`` timed on a subset in the same run. The first-call (compile) time is measured
    separately in fresh processes: once with an empty numba cache, once with it warm.
(b) The vector env with 64 sub-envs and random actions: env steps (switching intervals)/s.
(c) Peak resident memory of a fresh process that runs (a) without trajectories.

    python benchmarks/bench_batch.py [--rollouts 30000] [--skip-compile]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import textwrap
import time

import gymnasium as gym
import numpy as np

import ua_env

FIRST_CALL = textwrap.dedent(
    """
    import time, numpy as np
    start = time.perf_counter()
    import ua_env
    ua_env.simulate_batch("paper", np.full((2, 20), 2))
    print(time.perf_counter() - start)
    """
)

PEAK_MEMORY = textwrap.dedent(
    """
    import resource, sys, numpy as np, ua_env
    seqs = np.random.default_rng(0).integers(0, 3, size=(int(sys.argv[1]), 20))
    ua_env.simulate_batch("paper", seqs)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    """
)


def run_python(code: str, *args: str, env: dict | None = None) -> float:
    out = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, env=env
    )
    return float(out.stdout.strip().splitlines()[-1])


def loop_over_env_step(sequences: np.ndarray) -> float:
    """Seconds for a plain loop over env.step playing ``sequences``."""
    env = gym.make("UnderactuatedAvoid-v0").unwrapped
    start = time.perf_counter()
    for seq in sequences:
        env.reset()
        for action in seq:
            if env.step(int(action))[2]:
                break
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=30_000)
    parser.add_argument("--subset", type=int, default=1_000, help="rollouts for the env loop")
    parser.add_argument("--skip-compile", action="store_true", help="skip the cold-cache run")
    args = parser.parse_args()

    import numba

    print(f"numba threads: {numba.get_num_threads()}")
    # The machine may be shared: say how busy it was, the numbers depend on it.
    print("load average (1, 5, 15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if not args.skip_compile:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            cold = run_python(FIRST_CALL, env=env)
            warm = run_python(FIRST_CALL, env=env)
        print(f"first call, empty numba cache (compile): {cold:.1f} s")
        print(f"first call, warm numba cache (load):     {warm:.1f} s")

    rng = np.random.default_rng(0)
    sequences = rng.integers(0, 3, size=(args.rollouts, 20))
    ua_env.simulate_batch("paper", sequences[:4])  # load the kernels
    start = time.perf_counter()
    result = ua_env.simulate_batch("paper", sequences)
    wall = time.perf_counter() - start
    subset = sequences[: args.subset]
    loop = loop_over_env_step(subset)
    start = time.perf_counter()
    ua_env.simulate_batch("paper", subset)
    batch_subset = time.perf_counter() - start
    print(f"(a) simulate_batch, {args.rollouts} random sequences: {wall:.2f} s wall, "
          f"{args.rollouts / wall:,.0f} rollouts/s (target <= 6 s for 30,000)")  # fmt: skip
    print(f"    outcomes: {result.outcome_counts()}")
    print(f"    loop over env.step on {args.subset}: {loop:.2f} s; simulate_batch on the same: "
          f"{batch_subset:.3f} s; ratio {loop / batch_subset:.1f}x")  # fmt: skip

    venv = gym.make_vec("UnderactuatedAvoid-v0", num_envs=64)
    venv.reset(seed=0)
    actions = rng.integers(0, 3, size=(400, 64))
    for a in actions[:20]:
        venv.step(a)
    start = time.perf_counter()
    for a in actions:
        venv.step(a)
    rate = actions.size / (time.perf_counter() - start)
    print(f"(b) vector env, 64 envs, random actions: {rate:,.0f} env steps/s (target >= 50,000)")
    print(f"    load average at the end: {os.getloadavg()[0]:.2f}")

    peak = run_python(PEAK_MEMORY, str(args.rollouts))
    print(f"(c) peak RSS of a fresh process running (a): {peak:.0f} MiB (target <= 1024 MiB)")
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"    (this benchmark process, with gymnasium and the env loop: {own:.0f} MiB)")


if __name__ == "__main__":
    main()
