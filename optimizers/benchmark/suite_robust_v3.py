"""``ua-robust-v3``: the sweep track with RealAIGym's repeat count (docs/robustness.md,
"The robustness track: ``ua-robust-v3``").

The entries, scenarios, levels and evaluation seed of ``ua-robust-v2``
(:mod:`optimizers.benchmark.suite_robust_v2`), with **ten repeats of every noisy level**
(``velocity_noise``, ``torque_noise``, ``perturbation``) where v2 has three: the number
of repetitions RealAIGym's benchmarker runs for measurement and torque noise
(``double_pendulum.analysis.benchmark``, ``repetitions=10``). The deterministic criteria
keep one run per case. Three repeats left a noisy level to one run of three, on one set
of noise streams shared by every entrant (docs/robustness.md, "A rescue when the goal is
lost"); a level now passes on 6 of 10. Repeat r takes the noise seed of draw r of the
evaluation seed's draws, so repeats 0-2 are v2's streams and 3-9 are new.

120 runs per plan and entry (24 model cases, 90 noisy runs, 3 responses, 3 delays)
against v2's 57. The rows and checks are v2's: a sweep track is any suite whose entries
all carry a ``sweep`` record, and the grid travels in each entry.

    python -m optimizers.benchmark.suite_robust_v3 --write    # regenerate its TOML file
    python -m optimizers.benchmark.suite_robust_v3 --table    # the docs' table of the file
"""

from __future__ import annotations

import dataclasses
import sys

from optimizers.benchmark import suite_robust_v2 as v2
from optimizers.benchmark.suite import Suite, SweepSpec
from optimizers.benchmark.suite_robust import write_or_table

__all__ = ["GRID", "NOISY_REPEATS", "SUITE_SWEEP", "build_sweep_suite", "sweep_spec"]

SUITE_SWEEP = "ua-robust-v3"
SUITE_SWEEP_VERSION = 1
#: Repeats of a noisy level: RealAIGym's ``repetitions`` for measurement and torque noise.
NOISY_REPEATS = 10
#: The track's grid: v2's levels; a criterion v2 repeats (a noisy one) runs
#: :data:`NOISY_REPEATS` times, a deterministic one once.
GRID: dict[str, tuple[tuple[float, ...], int]] = {
    name: (levels, NOISY_REPEATS if repeats > 1 else 1)
    for name, (levels, repeats) in v2.GRID.items()
}


def sweep_spec() -> SweepSpec:
    """The grid of :data:`GRID` with v2's seed (the evaluation seed), as an entry stores it."""
    return dataclasses.replace(v2.sweep_spec(), repeats={c: GRID[c][1] for c in GRID})


def build_sweep_suite() -> Suite:
    """The suite (what ``--write`` stores): v2's entries with :func:`sweep_spec`'s grid."""
    spec = sweep_spec()
    entries = tuple(dataclasses.replace(e, sweep=spec) for e in v2.build_sweep_suite().entries)
    return Suite(SUITE_SWEEP, SUITE_SWEEP_VERSION, entries)


def main(argv: list[str] | None = None) -> int:
    return write_or_table(argv, SUITE_SWEEP, build_sweep_suite, v2.markdown_table,
                          "optimizers.benchmark.suite_robust_v3")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
