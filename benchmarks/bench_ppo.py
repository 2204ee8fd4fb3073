"""PPO against the planners: the paper scenario, and the 100 held-out random layouts.

(a) Paper scenario: the E of MaskablePPO's reported policy (``best_model.pt`` of a
    ``ua-train-ppo`` run) against the GA's best E (the paper's settings, seeds 0..4, run
    here), and the run's training wall time. Target: <= 1.05 x within 300,000 steps,
    <= 20 minutes.
(b) Random layouts: the reported policy of a ``ua-train-ppo --env-id
    UnderactuatedAvoidRandom-v0`` run on the 100 held-out layouts: success rate and mean E
    against the ``receding`` solver run on each layout, both through the leaderboard on the
    suite ``ua-heldout-v2`` (every layout with a goal-reaching plan), the E means taken
    over the layouts that both completed; and that ratio apart on the layouts whose
    obstacles do not bend receding's path (its most frequent E) and on the others.
    Targets, as the mean over three training seeds (docs/rl.md): >= 98 % completed,
    <= 1.12 x receding's E.

    python benchmarks/bench_ppo.py --paper-run runs/ppo-paper-seed0 \\
        --random-run runs/ppo-random-paper-seed0 [--receding-budget 2000] [--out DIR]

The runs come from ``ua-train-ppo`` and ``ua-train-ppo --env-id UnderactuatedAvoidRandom-v0``
(their defaults); either option may be left out. The leaderboard rows are kept in
``--out`` (default ``runs/bench-ppo-heldout-v2``), so a rerun does not solve the layouts again.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
from pathlib import Path

from optimizers import get_solver
from optimizers.benchmark.suite import HELDOUT_SUITE
from optimizers.cli.leaderboard import main as leaderboard
from optimizers.solvers.ga import PAPER_SETTINGS


def load(run: Path) -> dict:
    return json.loads((run / "result.json").read_text(encoding="utf-8"))


def bench_paper(run: Path) -> None:
    result = load(run)
    paper_ga = get_solver("ga", **PAPER_SETTINGS)
    ga = [paper_ga.solve("paper", seed=seed).energy for seed in range(5)]
    best = min(ga)
    ppo = result["best"]
    minutes = result["ppo"]["train_wall_time_total_s"] / 60
    print("(a) paper scenario")
    print(f"    GA (pop 100, 300 gens) best E over seeds 0-4: {best:.6g}")
    print(f"    MaskablePPO {result['ppo']['policy']} after {result['ppo']['timesteps']} steps:"
          f" {ppo['outcome']}, E = {ppo['energy']:.6g}, ratio {ppo['energy'] / best:.4f}"
          f" (target <= 1.05)")  # fmt: skip
    print(f"    training wall time {minutes:.1f} min (target <= 20), "
          f"whole command {result['wall_time_s'] / 60:.1f} min")  # fmt: skip


def bench_heldout(run: Path, budget: int, out: Path) -> None:
    model = run / "best_model.pt"
    settings = {"ppo": {"model_path": str(model.resolve())}}
    code = leaderboard(
        ["--suite", HELDOUT_SUITE, "--solvers", "receding,ppo", "--seeds", "0,",
         "--budget", str(budget), "--solver-settings", json.dumps(settings),
         "--out", str(out), "--quiet"]
    )  # fmt: skip
    if code != 0:
        raise SystemExit(f"the leaderboard exited with {code}")
    rows: dict[str, dict[str, dict]] = {"ppo": {}, "receding": {}}
    for line in (out / "results.jsonl").read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        mine = {
            "ppo": row["settings"].get("model_path") == settings["ppo"]["model_path"],
            "receding": row["budget"] == budget and not row["settings"],
        }
        if mine.get(row["solver"]):
            rows[row["solver"]].setdefault(row["scenario"], row)
    ppo, receding = rows["ppo"], rows["receding"]
    layouts = sorted(ppo)
    done = [s for s in layouts if ppo[s]["outcome"] == "completed"]
    both = [s for s in done if receding[s]["outcome"] == "completed"]
    e_ppo = statistics.fmean(ppo[s]["energy"] for s in both)
    e_receding = statistics.fmean(receding[s]["energy"] for s in both)
    solved = sum(receding[s]["outcome"] == "completed" for s in layouts)
    print(f"(b) {len(layouts)} held-out layouts, policy {model}")
    print(f"    MaskablePPO completed {len(done)}/{len(layouts)} "
          f"({100 * len(done) / len(layouts):.0f} %); "
          f"receding (budget {budget}) completed {solved}/{len(layouts)}")  # fmt: skip
    print(
        f"    mean E over the {len(both)} both completed: MaskablePPO {e_ppo:.6g}, "
        f"receding {e_receding:.6g}, ratio {e_ppo / e_receding:.4f}"
    )
    # Where the obstacles do not bind, receding plays the same path on every layout, so its
    # most frequent E is that path's: what the policy loses there is its common path, not
    # avoidance.
    counts = collections.Counter(round(receding[s]["energy"]) for s in both)
    free_e = counts.most_common(1)[0][0]
    free = [s for s in both if round(receding[s]["energy"]) == free_e]
    binding = [s for s in both if s not in free]
    for name, group in (("obstacles not binding", free), ("obstacles binding", binding)):
        if group:
            ratios = [ppo[s]["energy"] / receding[s]["energy"] for s in group]
            mean_ratio = statistics.fmean(ppo[s]["energy"] for s in group) / statistics.fmean(
                receding[s]["energy"] for s in group
            )
            print(f"    {name} ({len(group)} layouts; receding's E "
                  f"{'=' if group is free else '!='} {free_e:.6g}): ratio of means "
                  f"{mean_ratio:.4f}, median ratio {statistics.median(ratios):.4f}")  # fmt: skip
    failures: dict[str, int] = {}
    for s in layouts:
        if ppo[s]["outcome"] != "completed":
            failures[ppo[s]["outcome"]] = failures.get(ppo[s]["outcome"], 0) + 1
    print(f"    MaskablePPO failures by outcome: {failures or 'none'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paper-run", type=Path, help="a ua-train-ppo output folder")
    parser.add_argument("--random-run", type=Path, help="a random-id ua-train-ppo folder")
    parser.add_argument("--receding-budget", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=Path("runs/bench-ppo-heldout-v2"))
    args = parser.parse_args()
    if not (args.paper_run or args.random_run):
        parser.error("give --paper-run and/or --random-run")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    if args.paper_run:
        bench_paper(args.paper_run)
    if args.random_run:
        bench_heldout(args.random_run, args.receding_budget, args.out)


if __name__ == "__main__":
    main()
