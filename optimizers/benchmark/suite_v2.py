"""``ua-bench-v2``: a benchmark suite whose every scenario earns its place.

``ua-bench-v1`` separates random search from the best solver by less than 3 % on most of
its scenarios: many of its random circles lie off the path the arm takes anyway, and on
some the virtual force even helps. Every scenario of v2 is hand-placed and must pass three
checks before it is written (:func:`certify`):

1. **its obstacles matter**: the obstacle-free optimum (the best sequence found on the same
   scenario with its obstacles removed) collides with, or enters the dangerous zone (d_r)
   of, an obstacle when played on the scenario;
2. **its best-known E is stored** with the solver, budget, seeds and date that found it,
   and a proven lower bound where exact branch and bound
   (:func:`optimizers.benchmark.branch_and_bound.sequences_within`) gives one within seconds;
3. **random search does not solve it**: ``random`` at the suite budget (5 000 evaluations,
   the leaderboard's default) ends at least 5 % above the best-known E for every seed 0-4.

The scenarios cover what users plan for: one passive joint in each position (first,
middle, last), two passive joints on a 4-link arm, narrow passages between two obstacles,
polygons and segments, a moving obstacle that crosses the path, and K = 20 and K = 50.
Most are on the paper's model (the plant of :doc:`physics`); six variants, one per
category above but the passive joint last, are on the physical plant (``<id>-physical``).
A new candidate waits in :data:`PENDING` until ``python -m optimizers.benchmark.suite_v2 --new
--pending`` certifies it.

    python -m optimizers.benchmark.suite_v2    # rerun the searches and checks

Regenerating keeps a stored best-known E (and lower bound) that is better than what the
new searches find, for a scenario whose contents did not change: best-known values only
improve.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from optimizers.benchmark.branch_and_bound import (
    TooCostly,
    sequences_within,
    stop_beyond,
)
from optimizers.benchmark.suite import (
    BestKnown,
    LowerBound,
    ObstacleFree,
    RandomSearchCheck,
    Suite,
    SuiteEntry,
    load_suite,
    write_suite,
)
from optimizers.benchmark.suite_parts import (
    arm_variant,
    square,
    thousands,
    variant,
    with_physical_twins,
)
from optimizers.solvers.registry import get_solver
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Circle, Motion, Polygon, Scenario, Segment

__all__ = [
    "CheckFailed",
    "SUITE_V2",
    "build_suite_v2",
    "certify",
    "failed_checks",
    "lower_bound",
    "markdown_table",
    "obstacle_free",
    "scenarios_v2",
    "v2_scenarios",
]

SUITE_V2 = "ua-bench-v2"
SUITE_V2_VERSION = 2
#: The leaderboard's default budget: what the random-search check runs at.
SUITE_BUDGET = 5_000
RANDOM_SEEDS = (0, 1, 2, 3, 4)
#: Random search must end at least this far above the best-known E (0.05: 5 %).
MIN_RANDOM_GAP = 0.05
#: The search for the best-known E (and, with the obstacles removed, the obstacle-free one).
BEST_SOLVER, BEST_BUDGET, BEST_SEEDS = "receding", 20_000, (0, 1)
FREE_SOLVER, FREE_BUDGET, FREE_SEEDS = "receding", 20_000, (0,)
#: Branch and bound gives up on a threshold after this many seconds or surviving prefixes.
BOUND_SECONDS, BOUND_SURVIVORS = 20.0, 500_000
#: The thresholds tried, as fractions of the best-known E, cheapest (lowest) first.
BOUND_FRACTIONS = (0.95, 0.99, 1.0 + 1e-9)


class CheckFailed(RuntimeError):
    """A scenario does not earn its place in the suite (which check, and by how much)."""


# --- The scenarios -------------------------------------------------------------------








#: Scenarios written but not yet certified (their searches had not finished when they
#: were added); ``python -m optimizers.benchmark.suite_v2 --new --pending`` certifies them, and each
#: that passes moves from here into the suite.
PENDING: frozenset[str] = frozenset()


def v2_scenarios(*, pending: bool = False) -> list[tuple[str, str, Scenario]]:
    """The scenarios of ``ua-bench-v2`` as ``(id, purpose, scenario)``, in the suite's order
    (with ``pending``, the not yet certified ones of :data:`PENDING` too).

    Every obstacle is placed by hand on or beside the path of the obstacle-free optimum
    of its arm (positions in m), clear of the start and goal configurations by more than
    d_r. The physical-plant variants, ``<id>-physical``, have the same arm and obstacles
    with ``plant = "physical"``.
    """
    last = arm_variant("paper")
    first = arm_variant("paper", passive=(0,))
    middle = arm_variant("paper", passive=(1,))
    four = arm_variant("four-link")
    k50 = arm_variant("paper-k50")
    passage = (Circle((0.5, 0.55), 0.05), Circle((0.30, 0.80), 0.05))
    table = [
        ("first-circle", "passive joint first (at the base)", first,
         [Circle((0.62, 0.30), 0.05)]),
        ("first-polygon", "passive joint first; a polygon", first,
         [Polygon(((0.55, 0.28), (0.68, 0.28), (0.68, 0.38), (0.55, 0.38)))]),
        ("middle-circle", "passive joint in the middle", middle,
         [Circle((0.30, 0.62), 0.06)]),
        ("middle-segment", "passive joint in the middle; a segment (capsule)", middle,
         [Segment((0.20, 0.70), (0.35, 0.62), 0.02)]),
        ("last-passage", "passive joint last; a narrow passage between two circles, and a "
         "third circle beside the goal", last,
         [Circle((0.62, 0.42), 0.05), Circle((0.42, 0.70), 0.05), Circle((-0.35, 0.70), 0.05)]),
        ("last-crossing", "passive joint last; a circle moving across the path", last,
         [Circle((0.0, 0.70), 0.06, motion=Motion(kind="linear", velocity=(0.15, 0.0)))]),
        ("four-passage", "two passive joints on a 4-link arm; a passage between two circles",
         four, [Circle((0.60, -0.17), 0.05), Circle((0.60, 0.17), 0.05)]),
        ("four-segment", "two passive joints on a 4-link arm; a segment (capsule)", four,
         [Segment((0.35, -0.16), (0.55, -0.20), 0.02)]),
        ("k50-circle", "K = 50; the paper's obstacle", k50, [Circle((0.5, 0.55), 0.06)]),
        ("k50-passage", "K = 50; a narrow passage between two circles", k50, passage),
        ("k50-polygon", "K = 50; a narrow passage between a circle and a polygon", k50,
         [passage[0], square((0.30, 0.80), 0.045)]),
        ("k50-crossing", "K = 50; a circle moving across the path beside the paper's obstacle",
         k50, [passage[0], Circle((0.0, 0.70), 0.06,
                                  motion=Motion(kind="linear", velocity=(0.15, 0.0)))]),
    ]  # fmt: skip
    # The physical plant (docs/robustness.md): no virtual force on a passive joint, motors
    # deliver the actuated torques. One variant per category the suite covers: the passive
    # joint first and in the middle, two passive joints, a polygon, a narrow passage, a
    # moving obstacle, K = 50. (last-passage-physical and last-crossing-physical were tried
    # and left out: random search ends only 1.2 % above their best known, docs/suites.md.)
    physical = {"first-circle", "first-polygon", "middle-circle", "four-segment",
                "k50-passage", "k50-crossing"}  # fmt: skip
    table = with_physical_twins(table, physical)
    return [
        (sid, purpose, variant(sid, base, f"ua-bench-v2: {purpose}.", obstacles))
        for sid, purpose, base, obstacles in table
        if pending or sid not in PENDING
    ]


def scenarios_v2(*, pending: bool = False) -> Suite:
    """The suite's scenarios without their records: what the file's scenarios must equal
    (with ``pending``, and the candidates of :data:`PENDING`)."""
    entries = [SuiteEntry(i, s, purpose=p) for i, p, s in v2_scenarios(pending=pending)]
    return Suite(SUITE_V2, SUITE_V2_VERSION, tuple(entries))


# --- The checks ----------------------------------------------------------------------


def obstacle_free(scenario: Scenario) -> Scenario:
    """``scenario`` with its obstacles removed (the same arm, gains, grid and cost)."""
    return dataclasses.replace(scenario, name=f"{scenario.name}-free", obstacles=())


def _best_of(solver: str, scenario: Scenario, budget: int, seeds) -> tuple[float, np.ndarray]:
    """The lowest-scoring result of ``solver`` over ``seeds``: (E, sequence)."""
    results = [get_solver(solver).solve(scenario, budget=budget, seed=s) for s in seeds]
    best = min(results, key=lambda r: r.score)
    if not best.rollout.completed:
        raise CheckFailed(f"{scenario.name}: {solver} completed no sequence")
    return best.energy, best.sequence



def lower_bound(
    scenario: Scenario, best: BestKnown, date: str
) -> tuple[LowerBound | None, BestKnown]:
    """The best bound that branch and bound proves within its limits, and the best-known
    record (replaced if the search met a better sequence)."""
    bound, limits = None, stop_beyond(BOUND_SECONDS, BOUND_SURVIVORS)
    for fraction in BOUND_FRACTIONS:
        threshold = fraction * best.energy
        try:
            result = sequences_within(scenario, threshold, progress=limits)
        except TooCostly:
            break
        if result.none_within:
            bound = LowerBound(threshold, threshold, False, date)
            continue
        sequence = result.sequences[0]
        energy = simulate(scenario, sequence).energy
        if energy < best.energy:
            best = BestKnown(
                energy, tuple(int(g) for g in sequence), "branch_and_bound", 0, (), date
            )
        least = min(float(result.energies[0]), energy)
        bound = LowerBound(least, threshold, True, date)
        break
    return bound, best


def certify(
    entry: SuiteEntry,
    *,
    date: str,
    free: ObstacleFree | None = None,
    previous: SuiteEntry | None = None,
) -> SuiteEntry:
    """``entry`` with its records: the searches and checks of the module docstring.

    ``free``: the obstacle-free optimum if already searched for this arm (the searches on
    scenarios with the same arm, grid and cost share it; its outcome fields are recomputed
    here). ``previous``: the stored entry, whose better best-known E and bound are kept.
    """
    scenario = entry.scenario
    if free is None:
        energy, sequence = _best_of(FREE_SOLVER, obstacle_free(scenario), FREE_BUDGET, FREE_SEEDS)
        free = ObstacleFree(energy, tuple(int(g) for g in sequence), FREE_SOLVER, FREE_BUDGET,
                            FREE_SEEDS, "", math.nan)  # fmt: skip
    played = simulate(scenario, free.sequence)
    free = dataclasses.replace(
        free, outcome=played.outcome.label, min_clearance=float(played.min_clearance)
    )
    energy, sequence = _best_of(BEST_SOLVER, scenario, BEST_BUDGET, BEST_SEEDS)
    best = BestKnown(energy, tuple(int(g) for g in sequence), BEST_SOLVER, BEST_BUDGET,
                     BEST_SEEDS, date)  # fmt: skip
    same = previous is not None and previous.scenario == scenario
    if same and previous.best_known is not None and previous.best_known.energy < best.energy:
        best = previous.best_known
    bound, best = lower_bound(scenario, best, date)
    if same and previous.lower_bound is not None:
        if bound is None or previous.lower_bound.energy > bound.energy:
            bound = previous.lower_bound
    scores = tuple(
        float(get_solver("random").solve(scenario, budget=SUITE_BUDGET, seed=s).score)
        for s in RANDOM_SEEDS
    )
    checked = dataclasses.replace(
        entry,
        best_known=best,
        lower_bound=bound,
        obstacle_free=free,
        random_search=RandomSearchCheck(SUITE_BUDGET, RANDOM_SEEDS, scores),
    )
    return checked


def failed_checks(entry: SuiteEntry) -> list[str]:
    """What keeps ``entry`` out of the suite, from its stored records (empty: it passes)."""
    problems = []
    d_r = entry.scenario.vsdm.danger_distance
    free = entry.obstacle_free
    if free is None or entry.best_known is None or entry.random_search is None:
        return ["records missing"]
    if free.outcome != "collision" and not free.min_clearance < d_r:
        problems.append(
            f"obstacles do not matter: the obstacle-free optimum ends {free.outcome!r} with "
            f"clearance {free.min_clearance:.4f} m >= d_r = {d_r} m"
        )
    gap = entry.random_search.gap(entry.best_known.energy)
    if gap < MIN_RANDOM_GAP:
        problems.append(f"random search ends only {100 * gap:.1f} % above the best known")
    return problems


def build_suite_v2(
    *,
    previous: Suite | None = None,
    only_new: bool = False,
    pending: bool = False,
    log: Callable[[str], None] = print,
) -> Suite:
    """Certify every scenario of :func:`v2_scenarios` (minutes: the searches of the module
    docstring); a scenario that fails a check is an error naming the check.

    ``only_new``: keep the stored records of every scenario of ``previous`` whose contents
    did not change (its checks still run, on the stored records), and search only for the
    others: what adding a scenario costs. The obstacle-free optimum of a kept scenario's arm
    is reused for a new scenario on the same arm. ``pending``: certify the candidates of
    :data:`PENDING` too."""
    date = datetime.date.today().isoformat()
    frees: dict[Scenario, ObstacleFree] = {}
    entries = []
    for entry in scenarios_v2(pending=pending).entries:
        started = time.perf_counter()
        # The same arm, grid and cost: the same obstacle-free problem, whatever the name.
        key = dataclasses.replace(obstacle_free(entry.scenario), name="free", description="")
        old = None
        if previous is not None and entry.id in previous.ids():
            old = previous[entry.id]
        if only_new and old is not None and old.scenario == entry.scenario:
            checked = dataclasses.replace(old, purpose=entry.purpose)
        else:
            checked = certify(entry, date=date, free=frees.get(key), previous=old)
        frees[key] = checked.obstacle_free
        problems = failed_checks(checked)
        log(_summary(checked) + f"  ({time.perf_counter() - started:.0f} s)")
        if problems:
            raise CheckFailed(f"{entry.id}: " + "; ".join(problems))
        entries.append(checked)
    return Suite(SUITE_V2, SUITE_V2_VERSION, tuple(entries))


def _summary(entry: SuiteEntry) -> str:
    best, free = entry.best_known, entry.obstacle_free
    bound = "-" if entry.lower_bound is None else f"{entry.lower_bound.energy:.6g}"
    gap = entry.random_search.gap(best.energy)
    return (
        f"{entry.id:24s} best E {best.energy:.6g} (bound {bound}), obstacle-free optimum "
        f"{free.outcome} at clearance {free.min_clearance:+.3f} m, random +{100 * gap:.1f} %"
    )


def markdown_table(suite: Suite) -> str:
    """The docs' table of the suite (docs/suites.md), from its stored records."""
    lines = [
        "| id | what it tests | K | best-known E | lower bound | obstacle-free optimum: "
        "E, on the scenario | E / obstacle-free E | random search |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in suite.entries:
        best, free, bound = e.best_known, e.obstacle_free, e.lower_bound
        source = f"{best.solver}, {thousands(best.budget)}, seeds {', '.join(map(str, best.seeds))}"
        if bound is None:
            proven = "-"
        else:
            proven = thousands(bound.energy) + (" (the optimum)" if bound.optimal else "")
        met = free.outcome if free.outcome != "completed" else f"{free.min_clearance:.3f} m"
        lines.append(
            f"| `{e.id}` | {e.purpose} | {e.scenario.n_intervals} | {thousands(best.energy)} "
            f"({source}) | {proven} | {thousands(free.energy)}, {met} | "
            f"{best.energy / free.energy:.3f} | +{100 * e.random_search.gap(best.energy):.1f} % |"
        )
    return "\n".join(lines) + "\n"




def main(argv: list[str] | None = None) -> int:
    """``python -m optimizers.benchmark.suite_v2 --table`` prints the docs' table of the stored
    file; without ``--table`` it reruns the searches and writes the file; with ``--new`` it
    searches only for the scenarios that the file does not hold as they are (``only_new``), and with
    ``--new --pending`` for the candidates of :data:`PENDING` as well."""
    target = Path(__file__).parent / "suites" / f"{SUITE_V2}.toml"
    if argv is None:
        argv = sys.argv[1:]
    if argv == ["--table"]:
        print(markdown_table(load_suite(target)), end="")
        return 0
    if argv not in ([], ["--new"], ["--new", "--pending"]):
        print("usage: python -m optimizers.benchmark.suite_v2 [--table | --new [--pending]]",
              file=sys.stderr)  # fmt: skip
        return 2
    previous = load_suite(target) if target.is_file() else None
    try:
        suite = build_suite_v2(
            previous=previous, only_new="--new" in argv, pending="--pending" in argv
        )
    except CheckFailed as exc:
        print(f"not written: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {write_suite(suite, target)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
