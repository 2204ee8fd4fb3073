"""``python -m optimizers.cli.sac``: SAC on the torque env, the paper task or random layouts
(the trainer is :mod:`optimizers.solvers.sac`; docs/rl.md, "Continuous actions: SAC").

    python -m optimizers.cli.sac --timesteps 20000 --seed 0 --out runs/sac-torque-seed0
    python -m optimizers.cli.sac --layouts --validation 20 --timesteps 20000 --seed 0 \\
        --out runs/sac-layouts-seed0

Writes ``OUT/result.json`` (the settings, the timings, the kept policy's figures),
``OUT/eval_curve.csv`` (every evaluation) and ``OUT/best_policy.pt`` (the kept policy's
tensors, ``torch.save`` of its ``state_dict``). With ``--layouts`` the run trains on random
layouts, evaluates on the first ``--validation`` validation layouts
(:data:`~optimizers.solvers.ppo.settings.VALIDATION_LAYOUT_SEEDS`), and scores the kept
policy once on the first ``--heldout`` held-out layouts
(:data:`~ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2`): the reached-goal rate with its
Wilson interval, the completion rate and E against the stored plans
(:func:`~optimizers.benchmark.layout_scores.summarize_layout_rows`), every layout's row
too. A finished ``--out`` is refused (exit 2, one line) unless ``--force``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import time

from optimizers.cli.args import OneLineErrorParser, output_path, positive_int
from optimizers.solvers.sac import SACSettings, play_layouts, train_sac

__all__ = ["main"]


def _parser() -> OneLineErrorParser:
    parser = OneLineErrorParser(
        prog="python -m optimizers.cli.sac",
        description="SAC (Stable-Baselines3) on the torque env: the paper task, or random "
        "layouts with --layouts.",
    )
    parser.add_argument("--timesteps", type=positive_int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-freq", type=positive_int, default=SACSettings.eval_freq)
    parser.add_argument("--learning-starts", type=int, default=SACSettings.learning_starts)
    parser.add_argument(
        "--layouts", action="store_true",
        help="train on random layouts (TorqueLayoutEnv), select on validation layouts",
    )  # fmt: skip
    parser.add_argument("--validation", type=positive_int, default=20,
                        help="with --layouts: evaluate on the first N validation layouts")
    parser.add_argument("--heldout", type=positive_int, default=100,
                        help="with --layouts: score on the first N held-out layouts")
    parser.add_argument("--out", required=True, type=output_path)
    parser.add_argument("--force", action="store_true", help="replace a finished run in --out")
    return parser


def _layout_figures(run: dict, settings: SACSettings, heldout) -> dict:
    """The kept policy's validation figures (its evaluation's row) and its figures on the
    held-out layouts, scored once here (a NaN ratio, no layout reached, is ``null``)."""
    from optimizers.benchmark.layout_scores import summarize_layout_rows

    started = time.perf_counter()
    rows = play_layouts(run["model"], heldout, settings)
    held = summarize_layout_rows(rows, "heldout")
    if not math.isfinite(held["energy_over_receding"]):
        held["energy_over_receding"] = None
    kept = next(r for r in run["curve"] if r["timesteps"] == run["best_timesteps"])
    return {"validation_best": kept, "heldout": {**held, "rows": rows},
            "heldout_score_s": round(time.perf_counter() - started, 2)}


def main(argv: list[str] | None = None) -> int:
    from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEEDS
    from ua_env.io.outdir import prepare_output_dir
    from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

    parser = _parser()
    args = parser.parse_args(argv)
    if args.seed < 0 or args.learning_starts < 0:
        parser.error("--seed and --learning-starts must be >= 0")
    for name, limit in (("validation", len(VALIDATION_LAYOUT_SEEDS)),
                        ("heldout", len(HELDOUT_LAYOUT_SEEDS_V2))):  # fmt: skip
        if getattr(args, name) > limit:
            parser.error(f"--{name} is at most {limit}, got {getattr(args, name)}")
    if (args.out / "result.json").exists() and not args.force:
        parser.error(f"{args.out} holds a finished run (result.json); pass --force to replace it")
    try:
        prepare_output_dir(args.out)
    except OSError as exc:
        parser.error(str(exc))
    settings = SACSettings(eval_freq=args.eval_freq, learning_starts=args.learning_starts)
    validation = VALIDATION_LAYOUT_SEEDS[: args.validation] if args.layouts else None
    run = train_sac(args.timesteps, seed=args.seed, validation=validation, settings=settings)
    import torch

    from ua_env.io.atomic import atomic_write_text

    torch.save(run["model"].policy.state_dict(), args.out / "best_policy.pt")
    with open(args.out / "eval_curve.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(run["curve"][0]))
        writer.writeheader()
        writer.writerows(run["curve"])
    given = sys.argv[1:] if argv is None else argv
    summary = {
        "command": " ".join(["python -m optimizers.cli.sac", *given]),
        "algo": "SAC (stable-baselines3)", "seed": args.seed, "timesteps": args.timesteps,
        "task": "random layouts" if args.layouts else "paper torque task",
        "settings": dataclasses.asdict(settings), "best_timesteps": run["best_timesteps"],
        "train_s": round(run["train_s"], 2), "wall_s": round(run["wall_s"], 2),
    }  # fmt: skip
    head = (f"SAC seed {args.seed}, {args.timesteps} steps in {run['train_s']:.0f} s: best "
            f"policy (at {run['best_timesteps']} steps)")  # fmt: skip
    if args.layouts:
        summary["validation_layouts"] = list(validation)
        summary.update(_layout_figures(run, settings, HELDOUT_LAYOUT_SEEDS_V2[: args.heldout]))
        held = summary["heldout"]
        low, high = held["success_wilson_95"]
        line = (f"{head} reached the goal on {held['reached_goal']} / {held['layouts']} "
                f"held-out layouts [{100 * low:.1f}, {100 * high:.1f}] %, completed "
                f"{100 * held['completion_rate']:.0f} %, E / stored plan's "
                f"{held['energy_over_receding'] or float('nan'):.3f}")  # fmt: skip
    else:
        result = run["result"]
        summary["best"] = {"outcome": result.outcome.label, "energy": result.energy,
                           "score": result.score, "final_error": result.max_angle_error,
                           "reached_goal": result.reached_goal,
                           "min_clearance": result.min_clearance}  # fmt: skip
        line = (f"{head} {result.outcome.label}, E {result.energy:.4g}, final error "
                f"{result.max_angle_error:.3f} rad, goal "
                f"{'reached' if result.reached_goal else 'missed'}")  # fmt: skip
    atomic_write_text(args.out / "result.json", json.dumps(summary, indent=2) + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
