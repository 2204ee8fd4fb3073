"""Where the goal-reaching plans of a scenario lie, and whether the miss score leads to them.

Reads the goal-reaching plans (every row of a leaderboard's ``results.jsonl`` that reached
the goal, and the suite's best-known plan) and the misses (the rows of ``--solvers`` that
did not) of one ``ua-bench-v3`` scenario, then prints, as Markdown:

1. ``joints``: each plan's final angle error and speed per joint, and which joint is worst;
2. ``paths``: the spread (standard deviation over plans) of each joint angle at every
   second interval, over the reaching plans and over the misses: is there a common waypoint?
3. ``genes``: every single-gene change of every reaching plan, by interval: the share that
   still reaches the goal, fails, and the median final error of those that complete;
4. ``mutants``: 40 random mutants a plan with d genes redrawn, around reaching plans and
   around misses: the share that completes and that reaches;
5. ``prefix``: keep the first p genes of a plan, redraw the rest (one tail a held PSC, two
   tails random genes) and run the GA's memetic descent
   (:func:`optimizers.solvers.ga_memetic.descend`) over the rest only, at most
   ``--descent-budget`` evaluations: how often it ends at a goal-reaching plan, from
   reaching plans and from misses;
6. ``distance``: the same descent over the whole plan from every miss, with misses ranked
   by another distance to the goal (:func:`rescored_misses`);
7. ``--solver-runs NAMES``: each named solver at its defaults (budget 5 000) on validation
   seeds ``--first-seed`` .. with misses ranked by each ``--distances`` (``max`` is the
   score of :mod:`ua_env.physics.outcome`, unchanged).

    python benchmarks/goal_landscape.py --rows /tmp/lb-s17c/results.jsonl   # parts 1-6
    python benchmarks/goal_landscape.py --rows ... --parts none --solver-runs ga,annealing \\
        --first-seed 100 --seeds 5 --distances max,l2

One numba thread; every draw from a fixed seed, so the tables repeat.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import sys

import numba
import numpy as np

import optimizers.solvers.base as solver_base
from optimizers.benchmark.suite import load_suite
from optimizers.solvers.base import BudgetExhausted, Problem
from optimizers.solvers.ga_memetic import descend
from optimizers.solvers.registry import get_solver
from ua_env.rollouts.batch import simulate_batch
from ua_env.scenarios.bounds import step_cost_bound

#: The distances a miss can be ranked by (``max``: the scenario's own score).
DISTANCES = ("max", "l2", "l2v")
PARTS = ("joints", "paths", "genes", "mutants", "prefix", "distance")


def miss_distance(kind: str, scenario, final_state: np.ndarray) -> np.ndarray:
    """Distance to the goal of each final state: ``max`` the largest joint angle error (the
    score's own), ``l2`` the Euclidean norm of the angle errors, ``l2v`` that with 0.1 times
    the squared joint speeds added under the root."""
    n = scenario.n_joints
    error = np.abs(final_state[:, :n] - np.asarray(scenario.goal, dtype=float)[:n])
    if kind == "max":
        return error.max(axis=1)
    squares = (error**2).sum(axis=1)
    if kind == "l2v":
        squares = squares + 0.1 * (final_state[:, n:] ** 2).sum(axis=1)
    return np.sqrt(squares)


@contextlib.contextmanager
def rescored_misses(kind: str, tally: dict | None = None):
    """Within the block, :class:`~optimizers.solvers.base.Problem` ranks the misses of a
    batch by :func:`miss_distance` ``kind``: a miss scores N C + C d / (1 + d), still in the
    miss band [N C, (N + 1) C), so reaching plans and failures keep their ranks. With
    ``tally`` (a dict), the rollouts scored are counted in it by ``failed``, ``missed`` and
    ``reached``."""
    real = solver_base.simulate_batch

    def batch(scenario, sequences, **kwargs):
        result = real(scenario, sequences, **kwargs)
        miss = result.completed & ~result.reached_goal
        if tally is not None:
            for key, rows in (("failed", ~result.completed), ("missed", miss),
                              ("reached", result.reached_goal)):  # fmt: skip
                tally[key] = tally.get(key, 0) + int(rows.sum())
        if kind != "max" and miss.any():
            d = miss_distance(kind, scenario, result.final_state[miss])
            c = step_cost_bound(scenario)
            result.score[miss] = scenario.n_steps * c + c * d / (1 + d)
        return result

    solver_base.simulate_batch = batch
    try:
        yield
    finally:
        solver_base.simulate_batch = real


class FixedPrefix:
    """The part of a :class:`Problem` that :func:`descend` uses, over the genes after a
    fixed prefix: a descent then changes only the tail."""

    def __init__(self, problem: Problem, prefix: np.ndarray):
        self.problem, self.prefix = problem, prefix
        self.n_controllers = problem.n_controllers

    @property
    def remaining(self) -> int:
        return self.problem.remaining

    def evaluate(self, tails) -> np.ndarray:
        tails = np.asarray(tails)
        whole = np.hstack([np.broadcast_to(self.prefix, (len(tails), len(self.prefix))), tails])
        return self.problem.evaluate(whole)


def descent(scenario, start: np.ndarray, keep: int, budget: int, seed: int) -> float:
    """The final error of the plan a descent from ``start`` ends on, changing genes
    ``keep`` .. K-1 only, at most ``budget`` evaluations."""
    problem = Problem(scenario, budget, True, np.random.default_rng(seed), random.Random(seed))
    space = FixedPrefix(problem, start[:keep]) if keep else problem
    tail = start[keep:]
    try:
        (score,) = space.evaluate(tail[None])
        descend(space, tail.tolist(), float(score), problem.py_random)
    except BudgetExhausted:
        pass
    return float(simulate_batch(scenario, problem.best_sequence[None]).final_error[0])


def load_plans(rows: str, scenario_id: str, solvers: list[str]):
    """(the scenario, its goal-reaching plans and the misses of ``solvers``, each a list of
    (label, plan))."""
    entry = load_suite("ua-bench-v3").select([scenario_id]).entries[0]
    runs = [json.loads(line) for line in open(rows)]
    runs = [r for r in runs if r.get("scenario") == scenario_id and r.get("sequence")]
    reach = [("best known", np.array(entry.best_known.sequence))]
    seen = {reach[0][1].tobytes()}
    for r in runs:  # each distinct plan once (the best known is often a row's)
        plan = np.array(r["sequence"])
        if r["reached_goal"] and plan.tobytes() not in seen:
            seen.add(plan.tobytes())
            reach.append((f"{r['solver']} {r['seed']}", plan))
    misses = [(f"{r['solver']} {r['seed']}", np.array(r["sequence"])) for r in runs
              if not r["reached_goal"] and r["solver"] in solvers]  # fmt: skip
    return entry.scenario, reach, misses


def mutant(plan: np.ndarray, genes: int, p: int, rng: np.random.Generator) -> np.ndarray:
    """``plan`` with ``genes`` distinct genes each set to another of the ``p`` PSCs."""
    out = plan.copy()
    for i in rng.choice(len(plan), genes, replace=False):
        out[i] = (out[i] + rng.integers(1, p)) % p
    return out


def part_joints(scenario, reach, misses) -> None:
    n = scenario.n_joints
    plans = [(f"{label} (reaches)", p) for label, p in reach] + misses
    final = simulate_batch(scenario, np.array([p for _, p in plans])).final_state
    goal = np.asarray(scenario.goal, dtype=float)[:n]
    print("| plan | q_i(T) - q_d,i [rad] | dq_i(T) [rad/s] | worst joint |\n|---|---|---|---|")
    for (label, _), x in zip(plans, final, strict=True):
        err, speed = x[:n] - goal, x[n:]
        cells = ", ".join(f"{v:+.3f}" for v in err), ", ".join(f"{v:+.2f}" for v in speed)
        print(f"| {label} | {cells[0]} | {cells[1]} | {int(np.abs(err).argmax())} |")


def part_paths(scenario, reach, misses) -> None:
    n, every = scenario.n_joints, scenario.steps_per_interval
    spread = {}
    for label, plans in (("reaching", reach), ("misses", [m for _, m in misses])):
        paths = simulate_batch(scenario, np.array(plans), trajectories=True).trajectories
        spread[label] = paths[:, :, :n].std(axis=0)
    print("| interval | sd of q_i, reaching plans [rad] | sd of q_i, misses [rad] |")
    print("|---|---|---|")
    for k in range(2, scenario.n_intervals + 1, 2):
        cells = [", ".join(f"{v:.2f}" for v in spread[x][k * every]) for x in spread]
        print(f"| {k} | {cells[0]} | {cells[1]} |")


def part_genes(scenario, reach, p: int) -> None:
    rows, where = [], []
    for plan in reach:
        for i in range(len(plan)):
            for gene in range(p):
                if gene != plan[i]:
                    rows.append(plan.copy())
                    rows[-1][i] = gene
                    where.append(i)
    r = simulate_batch(scenario, np.array(rows))
    where = np.array(where)
    print("| interval | still reaching | failed | median final error, completed [rad] |")
    print("|---|---|---|---|")
    for i in range(len(reach[0])):
        at, done = where == i, (where == i) & r.completed
        median = f"{np.median(r.final_error[done]):.3f}" if done.any() else "-"
        print(f"| {i} | {r.reached_goal[at].mean():.2f} | {1 - r.completed[at].mean():.2f} "
              f"| {median} |")  # fmt: skip


def part_mutants(scenario, reach, misses, p: int) -> None:
    rng = np.random.default_rng(3)
    print("| around | genes redrawn | completed | reached |\n|---|---|---|---|")
    for label, plans in (("reaching plans", reach), ("misses", [m for _, m in misses])):
        for genes in (1, 2, 3, 4):
            rows = [mutant(plan, genes, p, rng) for plan in plans for _ in range(40)]
            r = simulate_batch(scenario, np.array(rows))
            print(f"| {label} | {genes} | {r.completed.mean():.2f} | {r.reached_goal.mean():.3f} |")


def part_prefix(scenario, reach, misses, p: int, budget: int) -> None:
    rng, tol = np.random.default_rng(7), scenario.goal_tolerance
    print("| from | genes kept | descents reaching | median final error [rad] |")
    print("|---|---|---|---|")
    for label, plans in (("reaching plans", reach), ("misses", [m for _, m in misses])):
        for keep in (16, 12, 8, 4, 0):
            errors = []
            for index, plan in enumerate(plans):
                for trial in range(3):
                    start = plan.copy()
                    # one tail a held PSC, two of random genes
                    size = 1 if trial == 0 else len(plan) - keep
                    start[keep:] = rng.integers(0, p, size)
                    errors.append(descent(scenario, start, keep, budget, 10 * index + trial))
            hits = sum(e <= tol for e in errors)
            print(
                f"| {label} | {keep} | {hits}/{len(errors)} | {np.median(errors):.3f} |", flush=True
            )


def part_distance(scenario, misses, budget: int) -> None:
    print("| misses ranked by | descents from the misses reaching | final errors [rad] |")
    print("|---|---|---|")
    for kind in DISTANCES:
        with rescored_misses(kind):
            errors = [descent(scenario, plan, 0, budget, i) for i, (_, plan) in enumerate(misses)]
        hits = sum(e <= scenario.goal_tolerance for e in errors)
        print(f"| {kind} | {hits}/{len(errors)} | {', '.join(f'{e:.3f}' for e in errors)} |")


def solver_runs(names, scenario, distances, seeds) -> None:
    """Each solver at its defaults on every seed, misses ranked by each distance: the runs
    that reach the goal, their final errors and mean E, and the share of all the rollouts
    they scored that failed, missed and reached."""
    print("| solver | misses ranked by | reached | final errors [rad] | mean E reached "
          "| rollouts failed / missed / reached |\n|---|---|---|---|---|---|")  # fmt: skip
    for name in names:
        for kind in distances:
            tally = {}
            with rescored_misses(kind, tally):
                runs = [get_solver(name).solve(scenario, seed=s, budget=5_000) for s in seeds]
            reached = [r.energy for r in runs if r.rollout.reached_goal]
            errors = ", ".join(f"{r.rollout.max_angle_error:.3f}" for r in runs)
            mean = f"{np.mean(reached):.4g}" if reached else "-"
            total = sum(tally.values())
            shares = " / ".join(
                f"{tally.get(k, 0) / total:.2f}" for k in ("failed", "missed", "reached")
            )
            print(f"| {name} | {kind} | {len(reached)}/{len(runs)} | {errors} | {mean} "
                  f"| {shares} |", flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rows", required=True, help="a leaderboard's results.jsonl")
    parser.add_argument("--scenario", default="four-segment", help="a ua-bench-v3 id")
    parser.add_argument("--solvers", default="ga,annealing,mcts,nevergrad,receding",
                        help="whose misses to study")  # fmt: skip
    parser.add_argument("--parts", default=",".join(PARTS), help=f"of {PARTS}, or none")
    parser.add_argument("--descent-budget", type=int, default=600)
    parser.add_argument("--solver-runs", default="", help="solvers to run at their defaults")
    parser.add_argument("--distances", default="max,l2", help=f"of {DISTANCES}")
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args(argv)
    parts = [] if args.parts == "none" else args.parts.split(",")
    distances = args.distances.split(",")
    if bad := [x for x in parts if x not in PARTS] + [d for d in distances if d not in DISTANCES]:
        parser.error(f"unknown part or distance: {', '.join(bad)}")
    if args.first_seed < 5:
        parser.error("--first-seed must be >= 5: the board's seeds 0-4 are not for choosing")
    try:
        scenario, reach, misses = load_plans(args.rows, args.scenario, args.solvers.split(","))
    except (OSError, KeyError, ValueError) as exc:
        parser.error(f"--rows / --scenario: {exc}")
    numba.set_num_threads(1)
    p = scenario.n_pscs  # the PSCs
    print(f"{args.scenario}: {len(reach)} goal-reaching plans, {len(misses)} misses\n")
    plans = [plan for _, plan in reach]
    if "joints" in parts:
        part_joints(scenario, reach, misses)
    if "paths" in parts:
        part_paths(scenario, plans, misses)
    if "genes" in parts:
        part_genes(scenario, plans, p)
    if "mutants" in parts:
        part_mutants(scenario, plans, misses, p)
    if "prefix" in parts:
        part_prefix(scenario, plans, misses, p, args.descent_budget)
    if "distance" in parts:
        part_distance(scenario, misses, args.descent_budget)
    if args.solver_runs:
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        solver_runs(args.solver_runs.split(","), scenario, distances, seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
