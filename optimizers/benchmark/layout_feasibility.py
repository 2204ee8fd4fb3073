"""Which random layouts have a goal-reaching plan: the check behind the held-out and
validation sets of ``UnderactuatedAvoidRandom-v0``.

A layout of :func:`ua_env.scenarios.layouts.seeded_layout` keeps the start and the goal of
the paper scenario clear of its circles, but nothing in the draw asks whether the arm can
*arrive*: a circle may lie where every plan that completes ends short of the goal. A
layout no plan can finish within ``goal_tolerance`` scores every policy and planner as a
failure of success (docs/outcomes.md, "Reaching the goal") and so measures nothing.

:func:`check_layout` searches one layout with :data:`SEARCHES` in turn, stopping at the
first whose plan reaches the goal (``result.rollout.reached_goal``): ``receding``, then
``ga`` and ``annealing``, each with a budget of 5 000 rollouts and seed 0. A layout none of
them reaches is marked infeasible: no proof that no plan exists, the searches' verdict.
:func:`check_set` checks the seeds of a set from its first one upward until ``size`` of
them are feasible, so a set keeps its size; the set is then those ``size`` feasible seeds
in order (:func:`Feasibility.feasible_seeds`).

The result is packaged, one TOML file per set (``suites/<set>-feasibility.toml``, one
layout a line), with every checked seed's record and the plan found, so that a test can
replay each plan::

    python -m optimizers.benchmark.layout_feasibility --set heldout       # 10 000 upward
    python -m optimizers.benchmark.layout_feasibility --set validation    # 20 000 upward

A rerun keeps the records already in the file (``--force`` checks them again), so a
stopped run resumes where it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optimizers.common.packaged_toml import read_toml
from optimizers.common.toml_rows import inline_table, toml_value
from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEED_BASE
from ua_env.io.atomic import atomic_write_text
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, seeded_layout
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = [
    "FIRST_SEED",
    "SEARCHES",
    "SET_SIZE",
    "Feasibility",
    "LayoutRecord",
    "check_layout",
    "check_set",
    "feasibility_path",
    "load_feasibility",
    "main",
]

#: (solver, budget, seed) in the order they are tried; the first plan that reaches the
#: goal ends a layout's search.
SEARCHES: tuple[tuple[str, int, int], ...] = (
    ("receding", 5_000, 0),
    ("ga", 5_000, 0),
    ("annealing", 5_000, 0),
)
#: The first seed of each set; the set holds the first SET_SIZE feasible seeds from there.
FIRST_SEED = {"heldout": HELDOUT_LAYOUT_SEEDS[0], "validation": VALIDATION_LAYOUT_SEED_BASE}
SET_SIZE = 100
#: Every layout of both sets is drawn from this scenario.
BASE_SCENARIO = "paper"


@dataclass(frozen=True)
class LayoutRecord:
    """One layout's check.

    Attributes:
        seed: the layout seed (:func:`ua_env.scenarios.layouts.seeded_layout`).
        reached: whether some search's plan ends within the goal tolerance.
        solver: the search whose plan is stored: the one that reached the goal, else the
            one whose plan scored best (on a completed miss, the one ending closest).
        energy: E of that plan; final_error: its max_i |q_i - q_d,i| at the end [rad];
        completed: whether it ran the whole horizon without a failure.
        sequence: the plan, replayable with :func:`ua_env.simulate`.
        tried: the searches run, in order; seconds: their wall time together.
    """

    seed: int
    reached: bool
    solver: str
    energy: float
    final_error: float
    completed: bool
    sequence: tuple[int, ...]
    tried: tuple[str, ...]
    seconds: float


@dataclass(frozen=True)
class Feasibility:
    """A set's check as stored: its records in seed order and how it was made."""

    set_name: str
    size: int
    records: tuple[LayoutRecord, ...]
    made: dict[str, Any]

    def feasible_seeds(self) -> tuple[int, ...]:
        """The set: the first :attr:`size` seeds whose layout has a goal-reaching plan."""
        return tuple(r.seed for r in self.records if r.reached)[: self.size]

    def __getitem__(self, seed: int) -> LayoutRecord:
        for record in self.records:
            if record.seed == seed:
                return record
        raise KeyError(f"seed {seed} was not checked in the {self.set_name} set")


def check_layout(scenario: Scenario, seed: int, searches=SEARCHES) -> LayoutRecord:
    """Search ``scenario`` (layout ``seed``) with ``searches`` until a plan reaches the goal."""
    from optimizers.solvers.registry import get_solver

    started = time.perf_counter()
    best, tried = None, []
    for solver, budget, solver_seed in searches:
        result = get_solver(solver).solve(scenario, budget=budget, seed=solver_seed)
        tried.append(solver)
        if best is None or result.score < best.score:
            best = result
        if result.rollout.reached_goal:
            break
    rollout = best.rollout
    return LayoutRecord(
        seed=int(seed),
        reached=bool(rollout.reached_goal),
        solver=best.solver,
        energy=float(rollout.energy),
        final_error=float(rollout.max_angle_error),
        completed=bool(rollout.completed),
        sequence=tuple(int(g) for g in best.sequence),
        tried=tuple(tried),
        seconds=round(time.perf_counter() - started, 2),
    )


def feasibility_path(set_name: str) -> Path:
    """The packaged file of ``set_name``'s check."""
    return Path(__file__).parent / "suites" / f"{set_name}-feasibility.toml"


def load_feasibility(set_name_or_path: str | Path) -> Feasibility:
    """Read a set's check: ``"heldout"`` or ``"validation"`` (packaged), or a file path."""
    name = str(set_name_or_path)
    path = feasibility_path(name) if name in FIRST_SEED else Path(name)
    data, _ = read_toml(path, what="feasibility check")
    fields = {f.name for f in dataclasses.fields(LayoutRecord)}
    records = []
    for item in data["layouts"]:
        record = {key: item[key] for key in fields}
        record["sequence"] = tuple(record["sequence"])
        record["tried"] = tuple(record["tried"])
        records.append(LayoutRecord(**record))
    return Feasibility(data["set"], int(data["size"]), tuple(records), dict(data["made"]))


def _write(path: Path, set_name: str, size: int, records: list[LayoutRecord], made: dict) -> None:
    # One layout a line, as an inline table (tomli_w would spread each plan over 20
    # lines): a diff of the file shows which layouts changed.
    lines = [inline_table(dataclasses.asdict(r)) for r in sorted(records, key=lambda r: r.seed)]
    body = ",\n    ".join(lines)
    text = (f"set = {toml_value(set_name)}\nsize = {size}\nmade = {inline_table(made)}\n"
            f"layouts = [\n    {body},\n]\n")  # fmt: skip
    atomic_write_text(path, text)


def check_set(
    set_name: str,
    *,
    size: int = SET_SIZE,
    out: Path | None = None,
    force: bool = False,
    log=print,
) -> Feasibility:
    """Check the seeds of ``set_name`` from :data:`FIRST_SEED` upward until ``size`` are
    feasible, writing ``out`` (the packaged file by default) after every layout."""
    import numba

    numba.set_num_threads(1)  # the machine is shared; one search at a time, one thread
    out = feasibility_path(set_name) if out is None else out
    kept: dict[int, LayoutRecord] = {}
    if out.exists() and not force:
        kept = {r.seed: r for r in load_feasibility(out).records}
    base = load_scenario(BASE_SCENARIO)
    records: list[LayoutRecord] = []
    started = time.perf_counter()
    made = {
        "date": datetime.date.today().isoformat(),
        "command": "python -m optimizers.benchmark.layout_feasibility " + " ".join(sys.argv[1:]),
        "searches": [list(s) for s in SEARCHES],
        "load_at_start": [round(x, 2) for x in os.getloadavg()],
    }
    seed = FIRST_SEED[set_name]
    while sum(r.reached for r in records) < size:
        record = kept.get(seed) or check_layout(seeded_layout(base, seed), seed)
        records.append(record)
        verdict = "reached" if record.reached else "MISSED "
        log(f"{seed}  {verdict}  {record.solver:10s} E = {record.energy:.6g}  "
            f"error {record.final_error:.4f}  {record.seconds:.1f} s")  # fmt: skip
        made["seconds_this_run"] = round(time.perf_counter() - started, 1)
        made["load_at_end"] = [round(x, 2) for x in os.getloadavg()]
        _write(out, set_name, size, records, made)
        seed += 1
    return load_feasibility(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Search each layout of a set for a goal-reaching plan; store the result."
    )
    parser.add_argument("--set", dest="set_name", choices=sorted(FIRST_SEED), required=True)
    parser.add_argument("--size", type=int, default=SET_SIZE, help="feasible seeds wanted")
    parser.add_argument("--out", type=Path, default=None, help="default: the packaged file")
    parser.add_argument("--force", action="store_true", help="check kept records again")
    args = parser.parse_args(argv)
    result = check_set(args.set_name, size=args.size, out=args.out, force=args.force)
    seeds = result.feasible_seeds()
    missed = [r.seed for r in result.records if not r.reached]
    by = {}
    for r in result.records:
        if r.reached:
            by[r.solver] = by.get(r.solver, 0) + 1
    print(f"{args.set_name}: {len(result.records)} layouts checked, {len(seeds)} feasible "
          f"({', '.join(f'{n} by {s}' for s, n in by.items())}); no goal-reaching plan: "
          f"{missed or 'none'}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
