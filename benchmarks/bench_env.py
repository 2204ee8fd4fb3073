"""Median ``env.step`` time of UnderactuatedAvoid-v0 next to Gymnasium's Acrobot-v1.

One step of ours integrates a whole switching interval (50 RK4 steps with the PSC law and
the virtual force at every stage, plus a clearance check per step); one Acrobot step is one
RK4 step of a 2-link pendulum in pure Python. Both are timed in the same process, so the
ratio survives a noisy machine.

    python benchmarks/bench_env.py [--steps 4000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import ua_env  # noqa: F401  (registers the ids)


def median_step_seconds(env: gym.Env, steps: int, actions) -> float:
    """Median wall time of ``env.step`` over ``steps`` calls, resetting when an episode ends."""
    env.reset(seed=0)
    times = []
    for i in range(steps):
        action = actions(i)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        times.append(time.perf_counter() - start)
        if terminated or truncated:
            env.reset()
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()

    ours = gym.make("UnderactuatedAvoid-v0").unwrapped
    # Warm up: loads (or compiles) the numba kernels.
    median_step_seconds(ours, 40, lambda i: 2)
    # PSC 2 for the whole horizon completes on the paper scenario, so every step does the
    # full 50 RK4 steps (random actions would end most episodes early and look faster).
    t_ours = median_step_seconds(ours, args.steps, lambda i: 2)
    acrobot = gym.make("Acrobot-v1").unwrapped
    t_acrobot = median_step_seconds(acrobot, args.steps, lambda i: i % 3)
    print(f"UnderactuatedAvoid-v0 env.step median: {t_ours * 1e3:.4f} ms "
          f"(one 0.5 s switching interval = 50 RK4 steps; target <= 1 ms)")  # fmt: skip
    print(f"Acrobot-v1 env.step median:            {t_acrobot * 1e3:.4f} ms (one RK4 step)")
    print(f"ratio ours / Acrobot:                  {t_ours / t_acrobot:.2f}")
    print(f"per RK4 step, ours / Acrobot:          {t_ours / 50 / t_acrobot:.3f}")


if __name__ == "__main__":
    main()
