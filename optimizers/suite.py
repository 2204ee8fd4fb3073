"""The benchmark suite: a fixed, versioned list of scenarios that the leaderboard runs.

The suite is a TOML file holding every scenario *inline*, so it never changes behind a
leaderboard's back when a built-in scenario is edited; a new suite gets a new version.
``optimizers/suites/ua-bench-v1.toml`` holds the paper scenario, its K = 50 and
passive-joint variants, the 4-link arm, the three-obstacle and moving-obstacle scenarios,
and 10 random layouts (:func:`ua_env.scenarios.layouts.random_layout` of the paper scenario, drawn
once from seeds ``[2026, i]`` and stored). A layout that no probe sequence completes is
skipped at drawing time (its seed is left out; ``layout_seed`` records the seeds kept).

``optimizers/suites/ua-heldout-v1.toml`` holds the 100 layouts held out for evaluating a
policy trained on ``UnderactuatedAvoidRandom-v0``: layout ``s`` of the paper scenario
(:func:`ua_env.scenarios.layouts.seeded_layout`) for every ``s`` in
:data:`ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS`, under the id ``layout-<s>``, exactly the
layouts that ``reset(options={"layout_seed": s})`` plays. None is skipped: the list of
seeds is fixed for good. ``ua-leaderboard --suite ua-heldout-v1`` runs the solvers there
(the ``ppo`` solver with ``model_path`` plays a trained policy on each, see
:class:`optimizers.ppo.PPOSolver`).

    python -m optimizers.suite --write      # regenerate the files (only for a new version)
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from optimizers.packaged_toml import read_packaged_toml
from ua_env.io.atomic import atomic_write_text
from ua_env.rollouts.batch import simulate_batch
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, random_layout, seeded_layout
from ua_env.scenarios.scenario import Scenario, ScenarioError, load_scenario

__all__ = [
    "DEFAULT_SUITE",
    "HELDOUT_SUITE",
    "Suite",
    "SuiteEntry",
    "build_heldout_suite",
    "build_suite",
    "load_suite",
    "write_suite",
]

DEFAULT_SUITE = "ua-bench-v1"
HELDOUT_SUITE = "ua-heldout-v1"
SUITE_VERSION = 1
SUITE_SEED = 2026
BUILTINS = ("paper", "paper-k50", "paper-passive-first", "paper-passive-middle", "four-link",
            "three-obstacles", "moving-obstacle")  # fmt: skip
RANDOM_LAYOUTS = 10


@dataclass(frozen=True)
class SuiteEntry:
    """One scenario of the suite, under its id (``paper``, ``random-03``...)."""

    id: str
    scenario: Scenario
    seed: int | None = None  # the layout seed, for the random layouts
    #: the lowest E known on this scenario (the numerator of the leaderboard's normalised
    #: score, :mod:`optimizers.rliable_stats`); None: the best E of the board's own rows
    best_known_energy: float | None = None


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
    return Suite(DEFAULT_SUITE, SUITE_VERSION, tuple(entries))


def build_heldout_suite() -> Suite:
    """The held-out layouts of the randomized env, as a suite (what ``--write`` stores)."""
    paper = load_scenario("paper")
    entries = []
    for seed in HELDOUT_LAYOUT_SEEDS:
        layout = seeded_layout(paper, seed)
        entries.append(SuiteEntry(f"layout-{seed}", layout, seed=seed))
    return Suite(HELDOUT_SUITE, SUITE_VERSION, tuple(entries))


def _solvable(scenario: Scenario, probes: int = 2000) -> bool:
    """Whether some probe sequence completes: a layout nobody can finish benchmarks nothing.

    The probes are the constant sequences and ``probes`` random ones (fixed seed).
    """
    k, p = scenario.n_intervals, math.comb(scenario.n_joints, len(scenario.arm.active))
    constant = np.repeat(np.arange(p)[:, None], k, axis=1)
    random = np.random.default_rng(SUITE_SEED).integers(0, p, size=(probes, k))
    return bool(simulate_batch(scenario, np.concatenate([constant, random])).completed.any())


def write_suite(suite: Suite, path: str | Path) -> Path:
    data = {
        "name": suite.name,
        "version": suite.version,
        "scenarios": [
            {"id": e.id, **({"layout_seed": e.seed} if e.seed is not None else {}),
             **({"best_known_energy": e.best_known_energy}
                if e.best_known_energy is not None else {}),
             "scenario": e.scenario.to_dict()}
            for e in suite.entries
        ],
    }  # fmt: skip
    return atomic_write_text(path, tomli_w.dumps(data))


def load_suite(name_or_path: str | Path = DEFAULT_SUITE) -> Suite:
    """Load a packaged suite by name or a suite TOML file by path."""
    data, source = read_packaged_toml("suites", name_or_path, what="suite", error=ScenarioError)
    unknown = sorted(set(data) - {"name", "version", "scenarios"})
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown} in {source}")
    entries = []
    for i, item in enumerate(data.get("scenarios", [])):
        extra = sorted(set(item) - {"id", "layout_seed", "best_known_energy", "scenario"})
        if extra:
            raise ScenarioError(f"unknown key(s) {extra} in {source} scenarios[{i}]")
        scenario = Scenario.from_dict(item["scenario"], source=f"{source} scenarios[{i}]")
        best = item.get("best_known_energy")
        if best is not None and (
            isinstance(best, bool) or not isinstance(best, int | float) or not best > 0
        ):
            raise ScenarioError(
                f"{source} scenarios[{i}].best_known_energy must be a positive number, "
                f"got {best!r}"
            )
        entries.append(SuiteEntry(item["id"], scenario, item.get("layout_seed"),
                                  None if best is None else float(best)))  # fmt: skip
    ids = [e.id for e in entries]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{source} repeats a scenario id")
    return Suite(data["name"], int(data["version"]), tuple(entries))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Regenerate the packaged benchmark suites.")
    parser.add_argument("--write", action="store_true", help="write the suite files")
    args = parser.parse_args(argv)
    for suite in (build_suite(), build_heldout_suite()):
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
