"""Making a demonstration set (:mod:`optimizers.solvers.ppo.demonstrations`): ``receding``'s plans
of random layouts of a training range, written as the TOML file that training reads.

``--layouts START:COUNT`` names the layouts to plan; with ``--failed-by MODEL`` only those
of them that the saved policy fails (the layouts PPO alone does not learn), and ``--also
START:COUNT`` adds layouts whatever the policy does. Held-out and validation layouts are
refused. A plan that does not complete is left out. An existing ``--out`` is replaced only
with ``--force``. The packaged set was made by::

    python -m optimizers.cli.plan_demonstrations --failed-by runs/steps24/seed1/best_model.pt \\
        --layouts 40000:3000 --also 44000:2500 --jobs 2 \\
        --out optimizers/solvers/ppo/demonstration_sets/random-layouts.toml

with the policy of seed 1 of the 2.4 M-step recipe without demonstrations (docs/rl.md,
"Seeds and model selection").
"""

from __future__ import annotations

import argparse
import sys

from optimizers.cli.args import OneLineErrorParser, output_path, positive_int, process_count
from optimizers.solvers.ppo.demonstrations import MAX_DEMONSTRATIONS, reserved_layouts
from optimizers.solvers.ppo.settings import RANDOM_ENV_ID, load_hyperparams
from ua_env.scenarios.layouts import seeded_layout
from ua_env.scenarios.scenario import load_scenario


def seed_range(text: str) -> range:
    start, sep, count = text.partition(":")
    try:
        start_i, count_i = int(start), int(count)
    except ValueError:
        raise argparse.ArgumentTypeError(f"give START:COUNT, got {text!r}") from None
    if not sep or start_i < 0 or count_i < 1 or count_i > MAX_DEMONSTRATIONS:
        raise argparse.ArgumentTypeError(
            f"give START:COUNT with START >= 0 and 1 <= COUNT <= {MAX_DEMONSTRATIONS}, got {text!r}"
        )
    return range(start_i, start_i + count_i)


def plan_layout(job: tuple[str, int, int]) -> tuple[int, list[int], str, float]:
    """``receding``'s plan of one layout: (seed, sequence, outcome, energy)."""
    from optimizers.solvers.receding import RecedingHorizon

    base, seed, budget = job
    result = RecedingHorizon().solve(seeded_layout(load_scenario(base), seed), budget=budget)
    return seed, [int(c) for c in result.sequence], result.outcome.label, float(result.energy)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(
        prog="python -m optimizers.cli.plan_demonstrations",
        description="Make a demonstration set: receding's plans of random layouts.",
    )
    parser.add_argument("--layouts", type=seed_range, required=True, metavar="START:COUNT",
                        help="layout seeds to plan")  # fmt: skip
    parser.add_argument("--failed-by", metavar="MODEL",
                        help="plan only the --layouts this saved policy fails")  # fmt: skip
    parser.add_argument("--also", type=seed_range, metavar="START:COUNT",
                        help="layout seeds to plan whatever the policy does")  # fmt: skip
    parser.add_argument("--base", default="paper")
    parser.add_argument("--budget", type=positive_int, default=2000)
    parser.add_argument("--jobs", type=process_count, default=1)
    parser.add_argument("--out", required=True, type=output_path)
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    # Fail on bad arguments before the work starts (the policy's evaluation is work too).
    from ua_env.io.outdir import check_new_file

    validation = load_hyperparams(RANDOM_ENV_ID).n_eval_episodes
    reserved = sorted({*args.layouts, *(args.also or ())} & reserved_layouts(validation))
    if reserved:
        parser.error(f"layout {reserved[0]} is a held-out or validation layout")
    try:
        check_new_file(args.out, label="--out", force=args.force)
        load_scenario(args.base)
        seeds = list(args.layouts)
        if args.failed_by:
            from optimizers.solvers.ppo.policy import evaluate_layouts, load_policy

            policy = load_policy(args.failed_by)
            rows = evaluate_layouts(policy, seeds, base=args.base)["rows"]
            seeds = [r["layout_seed"] for r in rows if r["outcome"] != "completed"]
            print(f"{args.failed_by} fails {len(seeds)} of {len(args.layouts)} layouts")
    except (ValueError, FileNotFoundError, OSError) as exc:
        parser.error(str(exc))
    planned = set(seeds)
    seeds += [s for s in (args.also or ()) if s not in planned]
    jobs = [(args.base, seed, args.budget) for seed in seeds]
    if args.jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            plans = pool.map(plan_layout, jobs)
    else:
        plans = [plan_layout(job) for job in jobs]
    completed = sorted(p for p in plans if p[2] == "completed")
    made_by = " ".join(sys.argv[1:] if argv is None else argv)
    comments = [f"receding's plans (budget {args.budget}, seed 0) of {len(completed)} layouts "
                f"of {args.base!r}; made by",
                f"python -m optimizers.cli.plan_demonstrations {made_by}"]  # fmt: skip
    rows = [{"layout_seed": seed, "sequence": sequence, "energy": energy}
            for seed, sequence, _, energy in completed]  # fmt: skip
    from optimizers.common.toml_rows import array_of_tables
    from ua_env.io.atomic import atomic_write_text

    text = array_of_tables({"base": args.base}, "layouts", rows, comments=comments)
    atomic_write_text(args.out, text)
    print(f"{args.out}: {len(completed)} layouts ({len(plans) - len(completed)} not completed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
