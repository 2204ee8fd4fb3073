"""``ua-robust-v1``: the robustness track of the leaderboard (docs/robustness.md, "The
robustness track").

Six nominal scenarios of ``ua-bench-v1`` (stored there inline, so they are the same
arms, obstacles and grids): ``paper``, ``paper-k50``, ``four-link`` and the random layouts
``random-00``, ``random-01``, ``random-02``. Each appears on both plants and at two
uncertainty levels, 24 entries under the id ``<scenario>-<plant>-<level>pct``:

* ``paper`` plant, level 1 and 5: every mass, length, centre of mass and inertia off by
  up to that many per cent (uniform). The paper's model has no sensors apart from the
  arm, so no noise: each draw is the scenario with the draw's arm on the paper's model
  (:func:`optimizers.solvers.paper_draws.sample_paper_models`);
* ``physical`` plant, level 1: the same parameter error; level 5: the same at 5 %, plus
  the benchmark's measurement noise, 1 mrad on each angle and 10 mrad/s on each rate
  (Gaussian, per RK4 step), the setting of ``benchmarks/bench_robust.py``.

An entry stores its nominal scenario (its ``plant`` set, no ``[uncertainty]`` table: the
solvers plan on the nominal model) and a ``robustness`` record
(:class:`~optimizers.benchmark.suite.RobustSpec`): the level and the ``[uncertainty]`` table its
plans are judged under. The scenario keeps its ``ua-bench-v1`` name, so every entry of
one scenario is judged on the **same** held-out arms (:func:`ua_env.sample_models` keys
the held-out set by name; the draws of two levels are the same arms scaled), and the
plants and levels compare like with like.

    python -m optimizers.benchmark.suite_robust --write    # regenerate its TOML file
    python -m optimizers.benchmark.suite_robust --table    # the docs' table of the stored file
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.benchmark.suite import (
    SUITE_V1,
    RobustSpec,
    Suite,
    SuiteEntry,
    load_suite,
    write_suite,
)
from optimizers.solvers.paper_draws import sample_true_arms
from ua_env.physics.model_batch import ModelBatch
from ua_env.rollouts.robustness import evaluate_robustness
from ua_env.scenarios.plant import PLANT_KINDS, Plant

__all__ = [
    "BASES",
    "DEFAULT_HELDOUT_MODELS",
    "LEVELS",
    "PLANTS",
    "SUITE_ROBUST",
    "build_robust_suite",
    "evaluate_plan",
    "heldout_models",
    "is_robust",
    "markdown_table",
    "robust_objective_defaults",
    "write_or_table",
]

SUITE_ROBUST = "ua-robust-v1"
SUITE_ROBUST_VERSION = 1
#: The nominal scenarios, by their ids in ua-bench-v1.
BASES = ("paper", "paper-k50", "four-link", "random-00", "random-01", "random-02")
PLANTS = PLANT_KINDS
#: The relative parameter ranges (the figure's x axis).
LEVELS = (0.01, 0.05)
#: The measurement noise of the higher level, physical plant only [rad, rad/s].
HIGH_LEVEL_NOISE = {"q_noise": 1e-3, "qd_noise": 1e-2}
#: Held-out plants per plan in ``ua-leaderboard --suite ua-robust-v1`` unless told.
DEFAULT_HELDOUT_MODELS = 100


def uncertainty_table(plant: str, level: float) -> dict[str, float]:
    """The ``[uncertainty]`` table of ``plant`` at ``level`` (see the module docstring)."""
    table = {"masses": level, "lengths": level, "com": level, "inertias": level}
    if Plant(plant).is_physical and level == max(LEVELS):
        table.update(HIGH_LEVEL_NOISE)
    return table


def build_robust_suite() -> Suite:
    """The suite from the stored ``ua-bench-v1`` scenarios (what ``--write`` stores)."""
    v1 = load_suite(SUITE_V1)
    entries = []
    for base in BASES:
        nominal = v1[base]
        for plant in PLANTS:
            for level in LEVELS:
                scenario = dataclasses.replace(nominal.scenario, plant=plant)
                noise = ", measurement noise 1 mrad, 10 mrad/s" if "q_noise" in (
                    table := uncertainty_table(plant, level)) else ""  # fmt: skip
                entries.append(
                    SuiteEntry(
                        f"{base}-{plant}-{round(100 * level)}pct",
                        scenario,
                        seed=nominal.seed,
                        purpose=f"{base} on the {plant} plant, parameters +-{level:.0%}{noise}",
                        robustness=RobustSpec(level, table),
                    )
                )
    return Suite(SUITE_ROBUST, SUITE_ROBUST_VERSION, tuple(entries))


def is_robust(suite: Suite) -> bool:
    """Whether ``suite`` is a robustness suite: every entry has a ``robustness`` record."""
    return bool(suite.entries) and all(e.robustness is not None for e in suite.entries)


def heldout_models(scenario, spec: RobustSpec, n: int) -> ModelBatch:
    """The first ``n`` held-out true plants of ``scenario`` under ``spec``."""
    return sample_true_arms(scenario, n, heldout=True, uncertainty=spec.uncertainty)


def robust_objective_defaults(scenario, spec: RobustSpec) -> dict[str, Any]:
    """What a solver's robust objective (:mod:`optimizers.solvers.robust`) trains on by default in
    this entry: its plant and its uncertainty (with the run's seed: never held out)."""
    return {"plant": scenario.plant, "uncertainty": spec.uncertainty}


def evaluate_plan(scenario, spec: RobustSpec, sequence, n_models: int) -> dict[str, Any]:
    """A plan's robust figures on ``n_models`` held-out plants, as a leaderboard row's
    ``robust`` field: successes, n_models, the rate and its 95 % Wilson interval, E mean
    of the completed rollouts (None if none), mean and CVaR-90 of the penalised score."""
    models = heldout_models(scenario, spec, n_models)
    report = evaluate_robustness(scenario, np.asarray(sequence), models=models, heldout=True)
    low, high = report.success_interval
    return {
        "level": float(spec.level),
        "plant": scenario.plant,
        "n_models": report.n_models,
        "successes": report.successes,
        "success_rate": report.success_rate,
        "success_low": low,
        "success_high": high,
        "energy_mean": report.energy_mean,
        "score_mean": report.score_mean,
        "score_cvar": report.score_cvar,
    }


def markdown_table(suite: Suite) -> str:
    """The docs' table of the suite's entries."""
    lines = [
        "| id | scenario | plant | level | [uncertainty] |",
        "| --- | --- | --- | ---: | --- |",
    ]
    for e in suite.entries:
        table = ", ".join(f"{k} = {v:g}" for k, v in e.robustness.uncertainty.items())
        lines.append(
            f"| `{e.id}` | {e.scenario.name} | {e.scenario.plant} | "
            f"{e.robustness.level:.0%} | {table} |"
        )
    return "\n".join(lines) + "\n"


def write_or_table(
    argv: list[str] | None,
    name: str,
    build: Callable[[], Suite],
    table: Callable[[Suite], str],
    module: str,
) -> int:
    """The command of a track's ``module``: ``--write`` writes ``build()`` into the packaged
    file of suite ``name`` (``suites/<name>.toml``), ``--table`` prints ``table`` of the
    stored file; anything else is the usage line and exit 2."""
    target = Path(__file__).parent / "suites" / f"{name}.toml"
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--write"]:
        print(f"wrote {write_suite(build(), target)}")
        return 0
    if argv == ["--table"]:
        print(table(load_suite(target)), end="")
        return 0
    print(f"usage: python -m {module} --write | --table", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    return write_or_table(argv, SUITE_ROBUST, build_robust_suite, markdown_table,
                          "optimizers.benchmark.suite_robust")  # fmt: skip

if __name__ == "__main__":
    sys.exit(main())
