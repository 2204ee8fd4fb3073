"""The robustness benchmark's setting, written once (docs/robustness.md).

The paper scenario on the physical plant, every mass, length, centre of mass and inertia
off by up to +-5 % (uniform), measurement noise 1 mrad on the angles and 10 mrad/s on the
rates. ``benchmarks/bench_robust.py`` evaluates plans and policies in it and
``UnderactuatedAvoidRobust-v0`` trains in it; both take it from here.

The scenario keeps the name ``"paper"``, so that its held-out draws
(:func:`ua_env.sample_models` with ``heldout=True``, keyed by the scenario's name) are the
paper scenario's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "BENCHMARK_PLANT",
    "BENCHMARK_SCENARIO",
    "BENCHMARK_UNCERTAINTY",
    "benchmark_scenario",
    "with_plant",
]

#: The base scenario of the benchmark (a built-in name).
BENCHMARK_SCENARIO = "paper"
#: The plant the benchmark runs.
BENCHMARK_PLANT = "physical"
#: The benchmark's ``[uncertainty]`` table.
BENCHMARK_UNCERTAINTY = Uncertainty(
    masses=0.05, lengths=0.05, com=0.05, inertias=0.05, q_noise=1e-3, qd_noise=1e-2
)


def with_plant(
    scenario: Scenario | str | Path, plant: str | None = None, uncertainty: Any = None
) -> Scenario:
    """:meth:`Scenario.with_plant <ua_env.scenarios.definition.Scenario.with_plant>` of
    ``scenario`` loaded if a name or a path. Deprecated: call the method."""
    return load_scenario(scenario).with_plant(plant, uncertainty)


def benchmark_scenario() -> Scenario:
    """The paper scenario on the physical plant with the benchmark's uncertainty."""
    return with_plant(BENCHMARK_SCENARIO, BENCHMARK_PLANT, BENCHMARK_UNCERTAINTY)
