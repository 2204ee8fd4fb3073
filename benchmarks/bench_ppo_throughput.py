"""PPO training throughput: the random-layout id against the paper scenario, same process.

    PYTHONPATH=$PWD python benchmarks/bench_ppo_throughput.py [--steps 16384] [--rounds 2]
        [--set n_envs=32 --set n_steps=32] [--distribution-checks] [--one-tensor-adam]

Trains MaskablePPO with each id's table of ``optimizers/solvers/ppo/hyperparams/ppo.toml`` (the
native vector env for both) for ``--steps`` env steps, without periodic evaluations or
checkpoints (``out=None``), after one short warm-up run per id that loads the numba
kernels and torch. The ids alternate for ``--rounds`` rounds, so a change of load hits
both. Prints env steps/s per id (median and range), the ratio paper / random (the
target: within 1.5x), the time 1.2 M steps would take at the random id's rate (target
<= 6 min on this machine, quiet), and the load average (docs/rl.md, "Training
throughput"). The random id's rate is taken without the table's cloning-only pretraining
(``demo_pretrain_steps``), a fixed cost of a run's start; each round times a run with it
too, and the 1.2 M estimate adds that cost. ``--set KEY=VALUE`` overrides a hyperparameter
of both tables (say, the rollout's shape), to see what a recipe change would buy in speed;
what it does to learning is another question, answered by
``python -m optimizers.cli.ppo_selection``.
``--distribution-checks`` also times the random id, in each round, with torch's checks of
the distributions' arguments on, as training ran before
:func:`optimizers.solvers.ppo.models.unchecked_distributions`, and prints the speed-up;
``--one-tensor-adam`` likewise with Adam stepping one tensor at a time, as training ran
before :data:`optimizers.solvers.ppo.models.OPTIMIZER_KWARGS`. Both change no run by a bit.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
from unittest import mock

from optimizers.cli.args import check_ppo_overrides, ppo_override, thread_count
from optimizers.solvers.ppo import train
from optimizers.solvers.ppo.settings import load_hyperparams

IDS = ("UnderactuatedAvoid-v0", "UnderactuatedAvoidRandom-v0")


#: The speed-ups that change no run by a bit, each undone as training ran before it:
#: option name -> (label, the patch that undoes it).
UNDONE = {
    "distribution_checks": (
        "with distribution checks",
        lambda: mock.patch(
            "optimizers.solvers.ppo.training.unchecked_distributions", contextlib.nullcontext
        ),
    ),
    "one_tensor_adam": (
        "with one-tensor Adam",
        lambda: mock.patch.dict(
            "optimizers.solvers.ppo.models.OPTIMIZER_KWARGS", {"foreach": False}
        ),
    ),
}


def timed_run(
    env_id: str, steps: int, numba_threads: int, overrides: dict, undo: str | None = None
) -> tuple[int, float]:
    """(steps trained, wall seconds) of one run of ``env_id``'s table with ``overrides``;
    ``undo``: with that speed-up of :data:`UNDONE` undone, as training ran before it."""
    settings = load_hyperparams(env_id, **overrides)
    with UNDONE[undo][1]() if undo else contextlib.nullcontext():
        run = train(env_id, settings=settings, seed=0, total_timesteps=steps,
                    numba_threads=numba_threads)  # fmt: skip
    return run.timesteps, run.train_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16_384)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--numba-threads", type=thread_count, default=1)
    parser.add_argument(
        "--set", type=ppo_override, action="append", default=[], metavar="KEY=VALUE"
    )
    parser.add_argument(
        "--distribution-checks",
        action="store_true",
        help="also time the random id with torch's distribution checks on",
    )
    parser.add_argument(
        "--one-tensor-adam",
        action="store_true",
        help="also time the random id with Adam stepping one tensor at a time",
    )
    args = parser.parse_args()
    overrides = dict(args.set)
    check_ppo_overrides(parser, IDS, overrides)
    if overrides:
        print(f"overrides for both ids: {overrides}")
    print("load average (1, 5, 15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    pretrain = load_hyperparams(IDS[1], **overrides).demo_pretrain_steps
    # the rate of the training loop itself: the pretraining is timed apart, below
    without = {**overrides, "demo_pretrain_steps": 0}
    for env_id in IDS:
        timed_run(env_id, 1024, args.numba_threads, without)  # warm-up: kernels, torch
    rates = {env_id: [] for env_id in IDS}
    undone = {name: [] for name in UNDONE if getattr(args, name)}
    pretrain_costs = []
    for _ in range(args.rounds):
        for env_id in IDS:
            steps, seconds = timed_run(env_id, args.steps, args.numba_threads, without)
            rates[env_id].append(steps / seconds)
        for name, values in undone.items():
            steps, seconds = timed_run(IDS[1], args.steps, args.numba_threads, without, name)
            values.append(steps / seconds)
        if pretrain:
            steps, seconds = timed_run(IDS[1], args.steps, args.numba_threads, overrides)
            pretrain_costs.append(max(0.0, seconds - steps / rates[IDS[1]][-1]))
    for env_id, values in rates.items():
        spread = f"{min(values):,.0f}-{max(values):,.0f}"
        print(f"{env_id:30} {statistics.median(values):8,.0f} steps/s ({spread}), "
              f"{args.steps} steps x {args.rounds}")  # fmt: skip
    paper, random = (statistics.median(rates[i]) for i in IDS)
    for name, values in undone.items():
        # each round's own ratio: the host's drift between rounds cancels
        gain = [r / c for r, c in zip(rates[IDS[1]], values, strict=True)]
        print(f"{'  ' + UNDONE[name][0]:30} {statistics.median(values):8,.0f} steps/s; "
              f"without / with: {statistics.median(gain):.3f}x ({min(gain):.3f}-"
              f"{max(gain):.3f})")  # fmt: skip
    fixed = statistics.median(pretrain_costs) if pretrain_costs else 0.0
    if pretrain:
        spread = f"{min(pretrain_costs):.1f}-{max(pretrain_costs):.1f}"
        print(f"the random id's {pretrain} cloning steps before training: {fixed:.1f} s ({spread})")
    print(f"paper / random: {paper / random:.2f}x (target <= 1.5x)")
    print(f"1.2M steps at the random id's rate: {(1.2e6 / random + fixed) / 60:.1f} min "
          f"(target <= 6)")  # fmt: skip
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
