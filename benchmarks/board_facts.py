"""The per-solver facts of a finished board that its tables leave to the reader.

Reads a board's ``results.jsonl`` (the checked rows, as ``ua-leaderboard`` reads them) and
prints, for each solver:

* how many runs reached the goal, completed without reaching it, or failed;
* the mean evaluations spent of the budget, and how many rows a limit stopped;
* the median and largest wall time per job, and the mean episode cost;
* which scenario and seed each miss was, and its final error;
* per scenario, what one evaluation cost in wall time against ``random``'s on that scenario
  (the OMPL cost ratio of docs/leaderboard.md).

It runs no job and needs no suite file: every figure is a count, a mean or a ratio of row
fields. docs/leaderboard.md's per-solver table comes from it:

    python benchmarks/board_facts.py /tmp/lb-s17
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections import defaultdict
from pathlib import Path

from optimizers.benchmark.leaderboard.provenance import stopped_by_limit
from optimizers.benchmark.leaderboard.store import RESULTS_FILE, ResultsLog


def _runs(folder: Path) -> list[dict]:
    log = ResultsLog(folder / RESULTS_FILE)
    rows = [row for row in log.read().values() if row["kind"] == "run"]
    if not rows:
        raise SystemExit(f"board_facts: error: {folder / RESULTS_FILE} holds no solver row")
    if log.skipped:
        print(f"warning: skipped {len(log.skipped)} bad line(s)", file=sys.stderr)
    return rows


def solver_table(rows: list[dict]) -> list[str]:
    by_solver: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_solver[row["solver"]].append(row)
    lines = [
        "| solver | reached the goal | completed, missed the goal | failed | evaluations / "
        "budget | stopped by the time limit | wall time per job [s], median (max) | mean "
        "episode cost |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]

    def order(name: str) -> tuple[int, str]:
        return (-sum(r["reached_goal"] for r in by_solver[name]), name)

    for name in sorted(by_solver, key=order):
        runs = by_solver[name]
        reached = sum(r["reached_goal"] for r in runs)
        completed = sum(r["outcome"] == "completed" and not r["reached_goal"] for r in runs)
        failed = len(runs) - reached - completed
        spent = statistics.mean(r["evaluations"] for r in runs)
        budget = statistics.mean(r["budget"] for r in runs)
        times = [r["wall_time"] for r in runs]
        cost = statistics.mean(r["cost"] for r in runs if r.get("cost") is not None)
        lines.append(
            f"| `{name}` | {reached}/{len(runs)} | {completed} | {failed} | {spent:,.0f} / "
            f"{budget:,.0f} | {sum(map(stopped_by_limit, runs))} | {statistics.median(times):.1f} "
            f"({max(times):.1f}) | {cost:.2f} |".replace(",", " ")
        )
    return lines


def misses(rows: list[dict]) -> list[str]:
    """Every run that did not reach the goal, by solver and scenario: its seed, final error
    [rad] and outcome (when not ``completed``)."""
    found: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for row in sorted(rows, key=lambda r: (r["solver"], r["scenario"], r["seed"])):
        if not row["reached_goal"]:
            how = "" if row["outcome"] == "completed" else f" {row['outcome']}"
            found[row["solver"]][row["scenario"]].append(
                f"{row['seed']} ({row['max_angle_error']:.3f}{how})"
            )
    return [
        f"{solver}: "
        + "; ".join(f"{scenario} seeds {', '.join(items)}" for scenario, items in scenarios.items())
        for solver, scenarios in sorted(found.items())
    ]


def cost_ratios(rows: list[dict], baseline: str = "random") -> list[str]:
    """Per scenario, each solver's wall time per evaluation over ``baseline``'s."""
    per: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0])
    for row in rows:
        total = per[(row["scenario"], row["solver"])]
        total[0] += row["wall_time"]
        total[1] += max(row["evaluations"], 1)
    scenarios = sorted({s for s, _ in per})
    solvers = sorted({n for _, n in per if n not in (baseline, "constant")})
    lines = [f"| scenario | {' | '.join(f'`{n}`' for n in solvers)} |",
             "| --- |" + " ---: |" * len(solvers)]  # fmt: skip
    for scenario in scenarios:
        if (scenario, baseline) not in per:
            continue
        base_time, base_evals = per[(scenario, baseline)]
        cells = []
        for name in solvers:
            time, evals = per.get((scenario, name), (float("nan"), 1.0))
            cells.append(f"{(time / evals) / (base_time / base_evals):.1f}")
        lines.append(f"| {scenario} | {' | '.join(cells)} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("board", type=Path, help="a board's output folder (--out)")
    args = parser.parse_args(argv)
    if not (args.board / RESULTS_FILE).is_file():
        parser.error(f"{args.board}: no {RESULTS_FILE} there")
    rows = _runs(args.board)
    print("\n".join(solver_table(rows)))
    print("\nMisses, seed (final error [rad]):\n" + "\n".join(misses(rows)))
    print("\nWall time per evaluation / random's, per scenario:")
    print("\n".join(cost_ratios(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
