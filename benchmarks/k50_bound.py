"""How low can E go on a scenario? Exact branch and bound under a threshold.

Runs :func:`optimizers.benchmark.branch_and_bound.sequences_within` and prints, level by level, how
many prefixes stay at or under the threshold and the least energy among them (a lower
bound on E of every sequence). It ends with either every sequence at or under the
threshold (the best first) or a proof that there is none.

    python benchmarks/k50_bound.py                         # paper-k50, 3 % below the GA
    python benchmarks/k50_bound.py --threshold 4.7e6
    python benchmarks/k50_bound.py --scenario paper --threshold 6680335

The default threshold is the target on ``paper-k50`` of 3 % below the GA's best E
(0.97 x 4,767,480.95 = 4,624,456.5; docs/solvers.md, "receding"). Measured on this 2-core
machine: 267,908,916 interval rollouts in 34 minutes, peak RSS 5.0 GiB; nothing is left
after 34 intervals, a proof that no sequence reaches the target. The prefixes within the
threshold peak at 26.3 million after 31 intervals (6.2 s), when every prefix is near the
goal and each interval costs little; the late corrections of the drifting joint then push
all of them over.
"""

from __future__ import annotations

import argparse
import time

from optimizers.benchmark.branch_and_bound import BoundLevel, sequences_within

#: 0.97 x the GA's best E on paper-k50 over seeds 0-5 (benchmarks/paper_k50_best.json).
K50_TARGET = 0.97 * 4_767_480.95


def print_level(level: BoundLevel) -> None:
    least = f"{level.min_energy:14,.1f}" if level.survivors else f"{'-':>14s}"
    print(
        f"  prefix {level.length:2d} intervals: {level.children:11,d} children, "
        f"{level.survivors:11,d} within, least E {least}, {level.seconds:7.0f} s",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-k50")
    parser.add_argument("--threshold", type=float, default=K50_TARGET)
    parser.add_argument("--show", type=int, default=10, help="sequences to print if any")
    args = parser.parse_args()
    print(f"{args.scenario}: every sequence with E <= {args.threshold:,.1f}")
    started = time.perf_counter()
    result = sequences_within(args.scenario, args.threshold, progress=print_level)
    seconds = time.perf_counter() - started
    print(f"{result.expansions:,d} interval rollouts in {seconds:.0f} s")
    if result.none_within:
        last = result.levels[-1]
        print(
            f"PROOF: no sequence completes with E <= {args.threshold:,.1f}: every prefix of "
            f"{last.length} intervals fails or spends more"
        )
        return
    print(f"{len(result.energies):,d} sequences with E <= {args.threshold:,.1f}; the best:")
    for energy, sequence in zip(result.energies[: args.show], result.sequences, strict=False):
        print(f"  E = {energy:,.2f}  {''.join(map(str, sequence))}")


if __name__ == "__main__":
    main()
