"""The learned policies beside each other (docs/rl.md, "Beside each other"): PPO, behaviour
cloning and SAC on the 100 held-out random layouts, and PPO and SAC on the paper task, read
from the runs' own files (nothing is trained or scored here).

Each row gives the reached-goal rate two ways: the pooled count over the seeds' held-out
runs with its 95 % Wilson interval, and the mean of the seeds' rates with its 95 %
Student-t interval (PPO's selection reports the latter; one seed has none). E is over the
stored plans' (the held-out feasibility file, ``receding`` at 5 000 rollouts for 99 of the
layouts) on the layouts the policy reaches, the mean of the seeds' ratios; on the paper
task E is over the certified optimum's, 6.68033e6.

    PYTHONPATH=$PWD python benchmarks/beside_each_other.py [--runs runs]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from optimizers.cli.ppo_selection import interval95
from ua_env.rollouts.robustness import wilson_interval

PAPER_OPTIMUM = 6.68033e6


def _pct(low: float, high: float) -> str:
    return "" if math.isnan(low) else f"[{100 * low:.1f}, {100 * high:.1f}]"


def _row(name: str, seeds: list[dict], command: str) -> str:
    """``seeds``: one dict per seed with reached, layouts, completed (rate), ratio, seconds."""
    reached = sum(s["reached"] for s in seeds)
    runs = sum(s["layouts"] for s in seeds)
    rates = [s["reached"] / s["layouts"] for s in seeds]
    mean, low, high = interval95(rates, (0.0, 1.0))
    ratios = [s["ratio"] for s in seeds if s["ratio"] is not None and math.isfinite(s["ratio"])]
    ratio = f"{sum(ratios) / len(ratios):.3f}" if ratios else "n/a (none reached)"
    completed = sum(s["completed"] for s in seeds) / len(seeds)
    seconds = ", ".join(f"{s['seconds']:.0f}" for s in seeds)
    return (f"| {name} | {len(seeds)} | {reached} / {runs} {_pct(*wilson_interval(reached, runs))} "
            f"| {100 * mean:.1f} % {_pct(low, high)} | {100 * completed:.1f} % | {ratio} "
            f"| {seconds} | `{command}` |")  # fmt: skip


def _ppo(folder: Path) -> list[dict]:
    summary = json.loads((folder / "summary.json").read_text())
    return [{"reached": r["heldout_reached_goal"], "layouts": summary["heldout_layouts"],
             "completed": r["heldout_completion_rate"], "ratio": r["heldout_energy_over_stored"],
             "seconds": r["train_time_s"]} for r in summary["per_seed"]]  # fmt: skip


def _cloning(path: Path) -> list[dict]:
    data = json.loads(path.read_text())
    return [{"reached": r["reached_goal"], "layouts": r["layouts"],
             "completed": r["completion_rate"], "ratio": r["energy_over_receding"],
             "seconds": r["train_s"] + r["eval_s"]} for r in data["runs"]]  # fmt: skip


def _sac_layouts(paths: list[Path]) -> list[dict]:
    seeds = []
    for path in paths:
        data = json.loads(path.read_text())
        held = data["heldout"]
        seeds.append({"reached": held["reached_goal"], "layouts": held["layouts"],
                      "completed": held["completion_rate"],
                      "ratio": held["energy_over_receding"],
                      "seconds": data["wall_s"] + data["heldout_score_s"]})  # fmt: skip
    return seeds


def _paper(name: str, results: list[tuple[dict, float]]) -> str:
    """``results``: (the kept policy's rollout summary, wall seconds) per seed."""
    reached = sum(bool(r["reached_goal"]) for r, _ in results)
    low, high = wilson_interval(reached, len(results))
    ratios = "; ".join(f"{r['energy'] / PAPER_OPTIMUM:.4f}" if r["reached_goal"]
                       else f"{r['outcome']}, goal missed" for r, _ in results)  # fmt: skip
    seconds = ", ".join(f"{s:.0f}" for _, s in results)
    return f"| {name} | {len(results)} | {reached} / {len(results)} {_pct(low, high)} | {ratios} | {seconds} |"  # noqa: E501


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs"))
    runs = parser.parse_args().runs
    print("| policy | seeds | reached the goal, pooled (95 % Wilson) | mean of the seeds' rates "
          "(95 % t) | completed | E / stored plan's (layouts reached) | wall s per seed | "
          "run |")
    print("| --- | ---: | --- | --- | ---: | ---: | --- | --- |")
    rows = [
        ("PPO (MaskablePPO, the table's recipe)", lambda: _ppo(runs / "ppo-random-goal"),
         "ppo-random-goal/summary.json"),
        ("BC, PSC, packaged plans", lambda: _cloning(runs / "bc-psc-packaged.json"),
         "bc-psc-packaged.json"),
        ("BC, PSC, fresh receding plans", lambda: _cloning(runs / "bc-psc-receding.json"),
         "bc-psc-receding.json"),
        ("BC, torque regressor", lambda: _cloning(runs / "bc-torque-packaged.json"),
         "bc-torque-packaged.json"),
        ("SAC, torques", lambda: _sac_layouts(sorted(runs.glob("sac-layouts-seed*/result.json"))),
         "sac-layouts-seed*/result.json"),
    ]  # fmt: skip
    for name, read, source in rows:
        try:
            seeds = read()
        except (FileNotFoundError, KeyError) as exc:
            print(f"| {name} | missing: {exc} |")
            continue
        if seeds:
            print(_row(name, seeds, source))
    print()
    print("| paper task | seeds | reached the goal (95 % Wilson) | E / optimum per seed | "
          "wall s per seed |")
    print("| --- | ---: | --- | --- | --- |")
    # label, the runs' folders, and the key of their wall time (the two trainers name it apart)
    paper_runs = (
        ("PPO (`ua-train-ppo` defaults)", "ppo-paper-goal-seed*", "wall_time_s"),
        ("SAC (torques, 20 000 steps)", "sac-torque-seed*", "wall_s"),
    )
    for label, folders, wall in paper_runs:
        seeds = []
        for path in sorted(runs.glob(f"{folders}/result.json")):
            data = json.loads(path.read_text())
            seeds.append((data["best"], data[wall]))
        if seeds:
            print(_paper(label, seeds))

if __name__ == "__main__":
    main()
