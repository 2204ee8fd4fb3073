"""The benchmark suite: a fixed, versioned list of scenarios that the leaderboard runs.

The suite is a TOML file holding every scenario *inline*, so it never changes behind a
leaderboard's back when a built-in scenario is edited; a new suite gets a new version.
``optimizers/benchmark/suites/ua-bench-v1.toml`` holds the paper scenario, its K = 50 and
passive-joint variants, the 4-link arm, the three-obstacle and moving-obstacle scenarios,
and 10 random layouts (:func:`ua_env.scenarios.layouts.random_layout` of the paper scenario, drawn
once from seeds ``[2026, i]`` and stored). A layout that no probe sequence completes is
skipped at drawing time (its seed is left out; ``layout_seed`` records the seeds kept).

``optimizers/benchmark/suites/ua-heldout-v2.toml`` holds the 100 layouts held out for evaluating a
policy trained on ``UnderactuatedAvoidRandom-v0``: layout ``s`` of the paper scenario
(:func:`ua_env.scenarios.layouts.seeded_layout`) for every ``s`` in
:data:`ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2`, under the id ``layout-<s>``, exactly
the layouts that ``reset(options={"layout_seed": s})`` plays, each one with a goal-reaching
plan (:mod:`optimizers.benchmark.layout_feasibility`). ``ua-heldout-v1`` holds version 1 of
the set, 10 000 .. 10 099 as drawn, for old results. ``ua-leaderboard --suite ua-heldout-v2``
runs the solvers there (the ``ppo`` solver with ``model_path`` plays a trained policy on
each, see :class:`optimizers.solvers.ppo.PPOSolver`).

``optimizers/benchmark/suites/ua-bench-v2.toml`` is the suite that discriminates
(:mod:`optimizers.benchmark.suite_v2`): hand-placed obstacles that matter, and per scenario the
best-known E with what found it, a proven lower bound where branch and bound gives one
cheaply, the obstacle-free optimum and the random-search gap (:class:`BestKnown`,
:class:`LowerBound`, :class:`ObstacleFree`, :class:`RandomSearchCheck`). These records are
optional in a suite file, so ``ua-bench-v1`` loads as it always did.

    python -m optimizers.benchmark.suite --write    # regenerate v1 and the held-out suites
    python -m optimizers.benchmark.suite_v2         # rerun v2's searches and checks (slow)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from optimizers.common.packaged_toml import read_packaged_toml
from ua_env.io.atomic import atomic_write_text
from ua_env.io.names import check_label
from ua_env.rollouts.batch import simulate_batch
from ua_env.scenarios.layouts import (
    HELDOUT_LAYOUT_SEEDS_V1,
    HELDOUT_LAYOUT_SEEDS_V2,
    random_layout,
    seeded_layout,
)
from ua_env.scenarios.scenario import Scenario, ScenarioError, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "DEFAULT_SUITE",
    "HELDOUT_SUITE",
    "HELDOUT_SUITE_V1",
    "SUITE_V1",
    "BestKnown",
    "LowerBound",
    "ObstacleFree",
    "RandomSearchCheck",
    "ReferencePool",
    "RobustSpec",
    "Suite",
    "SweepSpec",
    "SuiteEntry",
    "build_heldout_suite",
    "build_suite",
    "load_suite",
    "write_suite",
]

SUITE_V1 = "ua-bench-v1"
#: The suite ``ua-leaderboard`` and :func:`load_suite` take by default: ``ua-bench-v3``, whose
#: every scenario is reachable and whose references come from a pool of solvers
#: (docs/suites.md); it is written by :mod:`optimizers.benchmark.suite_v3`.
DEFAULT_SUITE = "ua-bench-v3"
#: The held-out layouts of the randomized env as a suite: version 2, every layout with a
#: goal-reaching plan; version 1 (all of 10 000 .. 10 099) stays for old results.
HELDOUT_SUITE = "ua-heldout-v2"
HELDOUT_SUITE_V1 = "ua-heldout-v1"
#: Each held-out suite's (version, layout seeds).
_HELDOUT_SETS = {
    HELDOUT_SUITE_V1: (1, HELDOUT_LAYOUT_SEEDS_V1),
    HELDOUT_SUITE: (2, HELDOUT_LAYOUT_SEEDS_V2),
}
SUITE_VERSION = 1
SUITE_SEED = 2026
BUILTINS = ("paper", "paper-k50", "paper-passive-first", "paper-passive-middle", "four-link",
            "three-obstacles", "moving-obstacle")  # fmt: skip
RANDOM_LAYOUTS = 10


# --- Reference values stored with a scenario (ua-bench-v2 onwards; all optional) ---------


@dataclass(frozen=True)
class BestKnown:
    """The lowest E known on a scenario, the sequence that reaches it, and what found it.

    ``solver`` ran with ``budget`` evaluations for each of ``seeds`` on ``date``
    (``YYYY-MM-DD``); ``energy`` is :func:`ua_env.simulate`'s E of ``sequence``.
    """

    energy: float
    sequence: tuple[int, ...]
    solver: str
    budget: int
    seeds: tuple[int, ...]
    date: str
    #: ua-bench-v3 onwards (absent from older files): the seed of the run that found it,
    #: and the final angle error max_i |q_i - q_d,i| [rad] of ``sequence``.
    seed: int | None = None
    final_error: float | None = None


@dataclass(frozen=True)
class LowerBound:
    """A proven lower bound on E of every sequence, from exact branch and bound.

    :func:`optimizers.benchmark.branch_and_bound.sequences_within` under ``threshold`` either found
    no sequence (then ``energy`` = ``threshold``) or every sequence within it (then ``energy``
    is the least of them, and ``optimal`` says the best-known E is that optimum).
    """

    energy: float
    threshold: float
    optimal: bool
    date: str
    #: ua-bench-v3 onwards: ``"goal-reaching"`` when ``energy`` bounds E of every sequence
    #: that reaches the goal (at least the bound over completed ones), ``"completed"`` when
    #: it bounds every completed sequence; None in older files (over completed sequences).
    scope: str | None = None


@dataclass(frozen=True)
class ObstacleFree:
    """The best sequence found on the scenario with its obstacles removed (``energy`` is its
    E there), and what it does when played on the scenario itself: its ``outcome`` label
    and ``min_clearance`` [m]. The obstacles matter when it collides or comes within d_r."""

    energy: float
    sequence: tuple[int, ...]
    solver: str
    budget: int
    seeds: tuple[int, ...]
    outcome: str
    min_clearance: float
    #: ua-bench-v3 onwards: its final angle error [rad] when played on the scenario.
    final_error: float | None = None


@dataclass(frozen=True)
class RandomSearchCheck:
    """The ``random`` solver at the suite's ``budget``: its final score for each of ``seeds``."""

    budget: int
    seeds: tuple[int, ...]
    scores: tuple[float, ...]

    def gap(self, best_known_energy: float) -> float:
        """How far above the best-known E the best seed of random search ended (0.05: 5 %)."""
        return min(self.scores) / best_known_energy - 1.0


@dataclass(frozen=True)
class ReferencePool:
    """Every run of the reference pool (``ua-bench-v3``): run i is ``solvers[i]`` at
    ``budgets[i]`` evaluations with seed ``seeds[i]``, ending with penalised score
    ``scores[i]`` (its E when it reached the goal), final angle error ``final_errors[i]``
    [rad], after ``seconds[i]`` of wall time, on ``dates[i]`` (a file without ``dates``:
    every run on ``date``, the day the pool was built). The best-known E is the least
    score of a goal-reaching run among them (or a better sequence met by branch and bound).
    """

    solvers: tuple[str, ...]
    budgets: tuple[int, ...]
    seeds: tuple[int, ...]
    scores: tuple[float, ...]
    final_errors: tuple[float, ...]
    seconds: tuple[float, ...]
    date: str
    dates: tuple[str, ...] | None = None

    def run_dates(self) -> tuple[str, ...]:
        """The date of each run."""
        return self.dates if self.dates is not None else (self.date,) * len(self.solvers)


@dataclass(frozen=True)
class RobustSpec:
    """An entry of a robustness suite (``ua-robust-v1``, :mod:`optimizers.benchmark.suite_robust`):
    plans are judged on true plants drawn with ``uncertainty`` (an ``[uncertainty]`` table,
    :class:`ua_env.Uncertainty`) around the entry's nominal scenario; ``level`` is the
    relative parameter range of that table, the x axis of the track's figure."""

    level: float
    uncertainty: dict

    def __post_init__(self) -> None:
        level = self.level
        if isinstance(level, bool) or not isinstance(level, int | float) or not 0 <= level < 1:
            raise ScenarioError(f"level must be a number in [0, 1), got {level!r}")
        if not isinstance(self.uncertainty, dict):
            raise ScenarioError(f"uncertainty must be a table, got {self.uncertainty!r}")
        Uncertainty.from_dict(self.uncertainty)  # a bad table is an error naming the field


@dataclass(frozen=True)
class SweepSpec:
    """An entry of the sweep track (``ua-robust-v2``, :mod:`optimizers.benchmark.suite_robust_v2`):
    its plans and closed-loop entrants are scored by :func:`ua_env.robustness_sweep` with this
    grid. ``criteria``: names of :data:`~ua_env.rollouts.robustness_sweep.CRITERIA`; ``levels``
    and ``repeats``: criterion -> its levels, its runs per level (every criterion given);
    ``seed``: the noise streams' seed, an evaluation seed, never a solver's training seed."""

    criteria: tuple
    levels: dict
    repeats: dict
    seed: int

    def __post_init__(self) -> None:
        from ua_env.rollouts.robustness import EVALUATION_SEEDS
        from ua_env.rollouts.robustness_sweep import CRITERIA, check_levels

        criteria = self.criteria
        if not isinstance(criteria, tuple) or not criteria or len(set(criteria)) < len(criteria):
            raise ScenarioError(f"criteria must be a list of distinct names, got {criteria!r}")
        unknown = [c for c in criteria if c not in CRITERIA]
        if unknown:
            raise ScenarioError(f"criteria: unknown {unknown}, choose from {', '.join(CRITERIA)}")
        for what in ("levels", "repeats"):
            table = getattr(self, what)
            if not isinstance(table, dict) or sorted(table) != sorted(criteria):
                raise ScenarioError(f"{what} must be a table with exactly the criteria "
                                    f"{list(criteria)}, got {table!r}")  # fmt: skip
        for name in criteria:
            try:
                check_levels(name, self.levels[name])
            except (TypeError, ValueError) as exc:
                raise ScenarioError(str(exc)) from None
            count = self.repeats[name]
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise ScenarioError(f"repeats[{name!r}] must be a positive integer, got {count!r}")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or seed not in EVALUATION_SEEDS:
            raise ScenarioError(f"seed must be an evaluation seed in [2**31, 2**32), got {seed!r}")


#: The optional record tables of a suite entry: TOML key -> record class.
RECORDS = {
    "best_known": BestKnown,
    "lower_bound": LowerBound,
    "obstacle_free": ObstacleFree,
    "random_search": RandomSearchCheck,
    "robustness": RobustSpec,
    "reference_pool": ReferencePool,
    "sweep": SweepSpec,
}


def _record_to_dict(record) -> dict[str, Any]:
    """The TOML table of ``record``: tuples as lists, optional fields left unset (None)
    left out, so a file written before a field existed reads back the same."""
    return {
        key: list(value) if isinstance(value, tuple) else value
        for key, value in dataclasses.asdict(record).items()
        if value is not None
    }


def _record_from_dict(cls, data: Any, source: str):
    """``cls`` from its TOML table: exactly its fields (those with a default may be left
    out), lists as tuples."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source} must be a table")
    fields = dataclasses.fields(cls)
    names = [f.name for f in fields]
    required = [f.name for f in fields if f.default is dataclasses.MISSING]
    unknown, missing = sorted(set(data) - set(names)), [n for n in required if n not in data]
    if unknown or missing:
        raise ScenarioError(f"{source}: unknown key(s) {unknown}, missing key(s) {missing}")
    energy = data.get("energy")
    if "energy" in data and (
        isinstance(energy, bool) or not isinstance(energy, int | float)
        or not math.isfinite(energy) or not energy > 0
    ):  # fmt: skip
        raise ScenarioError(f"{source}.energy must be a positive number, got {energy!r}")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


# --- The suite -------------------------------------------------------------------------


@dataclass(frozen=True)
class SuiteEntry:
    """One scenario of the suite, under its id (``paper``, ``random-03``...).

    ``purpose`` says what the scenario tests; the records (None where the file has none,
    as in ``ua-bench-v1``) are described at :class:`BestKnown` and beside it.
    """

    id: str
    scenario: Scenario
    seed: int | None = None  # the layout seed, for the random layouts
    purpose: str = ""
    best_known: BestKnown | None = None
    lower_bound: LowerBound | None = None
    obstacle_free: ObstacleFree | None = None
    random_search: RandomSearchCheck | None = None
    robustness: RobustSpec | None = None
    reference_pool: ReferencePool | None = None
    sweep: SweepSpec | None = None

    @property
    def best_known_energy(self) -> float | None:
        """The best-known E (what scores are normalised by), or None if the file has none."""
        return None if self.best_known is None else self.best_known.energy


@dataclass(frozen=True)
class Suite:
    """A named, versioned tuple of :class:`SuiteEntry`."""

    name: str
    version: int
    entries: tuple[SuiteEntry, ...]

    def ids(self) -> list[str]:
        return [e.id for e in self.entries]

    def __getitem__(self, scenario_id: str) -> SuiteEntry:
        for entry in self.entries:
            if entry.id == scenario_id:
                return entry
        raise KeyError(f"suite {self.name!r} has no scenario {scenario_id!r}; it has {self.ids()}")

    def select(self, ids: list[str]) -> Suite:
        """The sub-suite of ``ids`` (in the suite's order); unknown ids are an error."""
        for i in ids:
            self[i]
        return Suite(self.name, self.version, tuple(e for e in self.entries if e.id in ids))


def build_suite() -> Suite:
    """Draw the suite afresh (what ``--write`` stores)."""
    entries = [SuiteEntry(name, load_scenario(name)) for name in BUILTINS]
    paper = load_scenario("paper")
    seed = 0
    while len(entries) < len(BUILTINS) + RANDOM_LAYOUTS:
        name = f"random-{len(entries) - len(BUILTINS):02d}"
        layout = random_layout(paper, np.random.default_rng([SUITE_SEED, seed]), name=name)
        if _solvable(layout):
            entries.append(SuiteEntry(name, layout, seed=seed))
        seed += 1
    return Suite(SUITE_V1, SUITE_VERSION, tuple(entries))


def build_heldout_suite(name: str = HELDOUT_SUITE) -> Suite:
    """The held-out layouts of the randomized env, as the suite ``name`` (``ua-heldout-v2``
    or ``ua-heldout-v1``; what ``--write`` stores)."""
    paper = load_scenario("paper")
    version, seeds = _HELDOUT_SETS[name]
    entries = []
    for seed in seeds:
        layout = seeded_layout(paper, seed)
        entries.append(SuiteEntry(f"layout-{seed}", layout, seed=seed))
    return Suite(name, version, tuple(entries))


def _solvable(scenario: Scenario, probes: int = 2000) -> bool:
    """Whether some probe sequence completes: a layout nobody can finish benchmarks nothing.

    The probes are the constant sequences and ``probes`` random ones (fixed seed).
    """
    k, p = scenario.n_intervals, scenario.n_pscs
    constant = np.repeat(np.arange(p)[:, None], k, axis=1)
    random = np.random.default_rng(SUITE_SEED).integers(0, p, size=(probes, k))
    return bool(simulate_batch(scenario, np.concatenate([constant, random])).completed.any())


def _entry_to_dict(entry: SuiteEntry) -> dict[str, Any]:
    data: dict[str, Any] = {"id": entry.id}
    if entry.seed is not None:
        data["layout_seed"] = entry.seed
    if entry.purpose:
        data["purpose"] = entry.purpose
    data["scenario"] = entry.scenario.to_dict()
    for key in RECORDS:
        record = getattr(entry, key)
        if record is not None:
            data[key] = _record_to_dict(record)
    return data


def write_suite(suite: Suite, path: str | Path) -> Path:
    data = {
        "name": suite.name,
        "version": suite.version,
        "scenarios": [_entry_to_dict(e) for e in suite.entries],
    }
    return atomic_write_text(path, tomli_w.dumps(data))


def _check_suite_header(data: dict, source: str) -> None:
    """The file's ``name``, ``version`` and ``scenarios`` keys, of the types they must have
    (a wrong one was a bare KeyError or a TypeError deep in the loading)."""
    missing = sorted({"name", "version"} - set(data))
    if missing:
        raise ScenarioError(f"{source}: missing key(s) {missing}")
    check_label(f"{source}: name", data["name"], error=ScenarioError)
    version = data["version"]
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ScenarioError(f"{source}: version must be a positive integer, got {version!r}")
    if not isinstance(data.get("scenarios", []), list):
        raise ScenarioError(f"{source}: scenarios must be an array of tables ([[scenarios]])")


def _check_entry_fields(item: object, where: str) -> None:
    """One ``[[scenarios]]`` entry's keys and the types of its own fields."""
    if not isinstance(item, dict):
        raise ScenarioError(f"{where} must be a table, got {type(item).__name__}")
    extra = sorted(set(item) - {"id", "layout_seed", "purpose", "scenario", *RECORDS})
    if extra:
        raise ScenarioError(f"unknown key(s) {extra} in {where}")
    missing = sorted({"id", "scenario"} - set(item))
    if missing:
        raise ScenarioError(f"{where}: missing key(s) {missing}")
    check_label(f"{where}: id", item["id"], error=ScenarioError)
    if not item["id"]:
        raise ScenarioError(f"{where}: id must not be empty")
    check_label(f"{where}: purpose", item.get("purpose", ""), error=ScenarioError)
    seed = item.get("layout_seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise ScenarioError(f"{where}: layout_seed must be an integer, got {seed!r}")


def load_suite(name_or_path: str | Path = DEFAULT_SUITE) -> Suite:
    """Load a packaged suite by name or a suite TOML file by path."""
    data, source = read_packaged_toml(
        "benchmark/suites", name_or_path, what="suite", error=ScenarioError
    )
    unknown = sorted(set(data) - {"name", "version", "scenarios"})
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown} in {source}")
    _check_suite_header(data, source)
    entries = []
    for i, item in enumerate(data.get("scenarios", [])):
        where = f"{source} scenarios[{i}]"
        _check_entry_fields(item, where)
        scenario = Scenario.from_dict(item["scenario"], source=where)
        records = {
            key: _record_from_dict(cls, item[key], f"{where}.{key}")
            for key, cls in RECORDS.items()
            if key in item
        }
        entries.append(
            SuiteEntry(
                item["id"], scenario, item.get("layout_seed"), item.get("purpose", ""), **records
            )
        )
    ids = [e.id for e in entries]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{source} repeats a scenario id")
    return Suite(data["name"], data["version"], tuple(entries))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Regenerate the packaged benchmark suites.")
    parser.add_argument(
        "--write",
        action="store_true",
        help="write the suite files ua-bench-v1, ua-heldout-v1 and ua-heldout-v2 (ua-bench-v2 "
        "is written by "
        "python -m optimizers.benchmark.suite_v2, which reruns its searches and checks)",
    )
    args = parser.parse_args(argv)
    for suite in (build_suite(), *(build_heldout_suite(name) for name in _HELDOUT_SETS)):
        if args.write:
            target = Path(__file__).parent / "suites" / f"{suite.name}.toml"
            target.parent.mkdir(exist_ok=True)
            print(f"wrote {write_suite(suite, target)}")
        print(f"{suite.name} (version {suite.version}):")
        for entry in suite.entries:
            print(f"  {entry.id:22s} {len(entry.scenario.obstacles)} obstacle(s), "
                  f"K = {entry.scenario.n_intervals}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
