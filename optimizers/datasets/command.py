"""``ua-datasets``: write local Minari datasets of experts' plans on training layouts of
``UnderactuatedAvoidRandom-v0``, for the PSC env and for the torque env
(:mod:`optimizers.datasets.expert`; docs/rl.md, "Expert datasets (Minari)").

::

    ua-datasets --layouts 50000:200 --jobs 2 --out runs/datasets   # plan with receding
    ua-datasets --plans random-layouts --count 500 --out runs/datasets  # a demonstration set

The datasets go to ``OUT/minari/<dataset id>`` (``MINARI_DATASETS_PATH`` = ``OUT/minari``
while the command runs; nothing is written outside ``OUT``, nothing is uploaded), a summary
to ``OUT/datasets.json``. Read them with ``MINARI_DATASETS_PATH=OUT/minari`` and
``minari.load_dataset("ua-env/random-layouts-psc-v0")``. Bad arguments, held-out or
validation layouts, and an existing dataset without ``--force`` exit 2 with one line.
"""

from __future__ import annotations

import json
import sys
import time

from optimizers.cli.args import OneLineErrorParser, output_path, positive_int
from optimizers.cli.plan_demonstrations import plan_layout, seed_range

#: Where under ``--out`` the Minari datasets live.
MINARI_FOLDER = "minari"


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(
        prog="ua-datasets",
        description="Write local Minari datasets of experts' plans on training layouts.",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--layouts", type=seed_range, metavar="START:COUNT",
                        help="plan these layout seeds with receding")  # fmt: skip
    source.add_argument("--plans", metavar="NAME_OR_PATH",
                        help="the plans of a demonstration set (e.g. random-layouts)")  # fmt: skip
    parser.add_argument("--count", type=positive_int,
                        help="with --plans: its first COUNT layouts only")  # fmt: skip
    parser.add_argument("--budget", type=positive_int, default=2000,
                        help="receding's rollouts per layout (default 2000)")  # fmt: skip
    parser.add_argument("--jobs", type=positive_int, default=1, help="layouts planned at once")
    parser.add_argument("--kinds", default="psc,torque",
                        help="datasets to write: psc, torque or psc,torque (default)")  # fmt: skip
    parser.add_argument("--out", required=True, type=output_path, help="output folder")
    parser.add_argument("--force", action="store_true", help="replace existing datasets")
    args = parser.parse_args(argv)

    from optimizers.datasets.expert import DATASETS, ExpertPlan, dataset_exists, write_datasets
    from optimizers.solvers.ppo.demonstrations import read_demonstrations, reserved_layouts
    from optimizers.solvers.ppo.settings import RANDOM_ENV_ID, load_hyperparams
    from ua_env.io.outdir import prepare_output_dir

    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if not kinds or set(kinds) - set(DATASETS) or len(set(kinds)) < len(kinds):
        parser.error(f"--kinds must list some of {sorted(DATASETS)} once each, got {args.kinds!r}")
    if args.count is not None and args.plans is None:
        parser.error("--count goes with --plans")
    root = args.out / MINARI_FOLDER
    existing = [DATASETS[k] for k in kinds if dataset_exists(root, DATASETS[k])]
    if existing and not args.force:
        parser.error(f"{root / existing[0]} exists; pass --force to replace it")
    try:
        prepare_output_dir(args.out)
        if args.plans is not None:
            demos = read_demonstrations(args.plans)
            layouts = demos.layouts[: args.count]
            plans = [ExpertPlan(seed, seq, demos.source) for seed, seq in layouts]
            base = demos.base
        else:
            plans, base = None, "paper"
    except (ValueError, FileNotFoundError, OSError) as exc:
        parser.error(str(exc))
    seeds = list(args.layouts) if plans is None else [p.layout_seed for p in plans]
    validation = load_hyperparams(RANDOM_ENV_ID).n_eval_episodes
    reserved = sorted(set(seeds) & reserved_layouts(validation))
    if reserved:
        parser.error(f"layout {reserved[0]} is a held-out or validation layout")

    started = time.perf_counter()
    if plans is None:
        jobs = [(base, seed, args.budget) for seed in seeds]
        if args.jobs > 1:
            import multiprocessing

            with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
                planned = pool.map(plan_layout, jobs)
        else:
            planned = [plan_layout(job) for job in jobs]
        source = f"receding (budget {args.budget}, seed 0)"
        plans = [ExpertPlan(seed, tuple(seq), source) for seed, seq, _, _ in planned]
    planned_s = time.perf_counter() - started
    try:
        summary = write_datasets(plans, root, base=base, kinds=kinds, force=args.force)
    except (ValueError, FileExistsError) as exc:
        parser.error(str(exc))
    summary = {
        "command": "ua-datasets " + " ".join(sys.argv[1:] if argv is None else argv),
        "base": base,
        "plans": len(plans),
        "layout_seeds": seeds,
        "planning_s": round(planned_s, 2),
        "total_s": round(time.perf_counter() - started, 2),
        "datasets": summary,
    }
    from ua_env.io.atomic import atomic_write_text

    atomic_write_text(args.out / "datasets.json", json.dumps(summary, indent=2) + "\n")
    for entry in summary["datasets"].values():
        print(f"{entry['dataset_id']:34s} {entry['episodes']:5d} episodes {entry['steps']:8d} "
              f"steps  ({entry['plans_left_out']} of {len(plans)} plans left out)  "
              f"{entry['path']}")  # fmt: skip
    print(f"MINARI_DATASETS_PATH={root}  (summary: {args.out / 'datasets.json'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
