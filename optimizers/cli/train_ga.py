"""``ua-train-ga`` / ``train_ga.py``: the paper's experiment in one command.

    ua-train-ga                                  # the paper scenario, the paper's GA
    ua-train-ga --no-virtual-force               # the paper's CTM comparison
    ua-train-ga --scenario paper-k50 --seed 3 --out runs/k50
    ua-train-ga --out runs/paper --resume        # continue a killed run

Writes to ``--out`` (default ``runs/ga-<scenario>[-ctm]-seed<seed>``): ``result.json``,
``logbook.csv``, ``trajectory.csv``, ``joint_angles.png``, ``motion.png``,
``convergence.png`` and ``checkpoint.json``. Exit code 2 for bad arguments, an ``--out``
that cannot be written or is in use by another run, ``--resume`` without a checkpoint, and
a checkpoint that is corrupt, of another run, or an old pickle one (never loaded).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from optimizers.cli.args import (
    DefaultsHelpFormatter,
    check_ga_size,
    positive_int,
    shown_progress,
)
from optimizers.cli.results import RunOutput, write_csv
from optimizers.cli.run_options import (
    add_run_options,
    check_run_options,
    claim_out,
    write_errors_exit_2,
)
from optimizers.common.progress import Progress
from optimizers.solvers.ga import (
    DEFAULT_ELITES,
    MAX_GENERATIONS,
    MAX_POPULATION,
    PAPER_SETTINGS,
    CheckpointError,
    CheckpointMismatch,
    GeneticAlgorithm,
)
from optimizers.solvers.ga_checkpoint import checkpoint_settings

CHECKPOINT = "checkpoint.json"
#: What ua-train-ga writes into --out (the names of the temporary files a kill can leave).
OUTPUTS = (CHECKPOINT, "result.json", "logbook.csv", "trajectory.csv", "joint_angles.png",
           "motion.png", "convergence.png")  # fmt: skip

__all__ = ["main", "parse_args"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ua-train-ga",
        description="Find the best PSC switching sequence with the paper's genetic algorithm.",
        formatter_class=DefaultsHelpFormatter,
    )
    parser.add_argument("--scenario", default="paper", help="built-in name or TOML path")
    parser.add_argument(
        "--pop",
        type=positive_int,
        default=100,
        help=f"population (paper: 100; more than the {DEFAULT_ELITES} elites, at most "
        f"{MAX_POPULATION:,})",
    )
    parser.add_argument(
        "--gens",
        type=positive_int,
        default=300,
        help=f"generations (paper: 300; at most {MAX_GENERATIONS:,})",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=10,
        metavar="GENS",
        help=f"write OUT/{CHECKPOINT} every GENS generations (what --resume continues from)",
    )
    add_run_options(
        parser,
        resume_help=f"continue from --out's {CHECKPOINT} (an error if there is none); a "
        "larger --gens extends a finished run",
    )
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse and check the arguments; any problem exits with code 2 and a message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_ga_size(parser, args.pop, args.gens)
    check_run_options(parser, args, kind="ga", scenario=args.scenario)
    return args


def claim_folder(args: argparse.Namespace) -> None:
    """Before any work: ``--out`` made, writable and locked, the stale temporary files of
    killed writes removed, and a ``--resume`` checkpoint present; else exit 2."""
    parser = build_parser()
    claim_out(parser, args, OUTPUTS)
    checkpoint = args.out / CHECKPOINT
    if args.resume and not checkpoint.exists():
        old = args.out / "checkpoint.pkl"
        if old.exists():
            parser.error(
                f"--resume: {old} is a pickle checkpoint of an older ua-env; it is not loaded "
                "(a pickle can run code): start the run afresh without --resume"
            )
        parser.error(f"--resume: there is no checkpoint {checkpoint} to continue from")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    claim_folder(args)
    with write_errors_exit_2("ua-train-ga", args.out):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    # --- kernel warm-up (ua_env/warmup.py) -------------------------------------------------
    # Compile the GA's kernel families before the clock starts, saying so when it has to:
    # the first run after an install or an edit compiles, later ones load the cache. Only
    # the GA's: the env's and the tree searches' families would add minutes it never uses.
    from ua_env.warmup import GA_FAMILIES, compile_kernels

    compile_kernels(progress=None if args.quiet else print, only_compiling=True,
                    families=GA_FAMILIES)  # fmt: skip
    # ----------------------------------------------------------------------------------------
    scenario = args.scenario_obj
    out: Path = args.out
    checkpoint = out / CHECKPOINT
    if checkpoint.exists() and not args.resume:
        checkpoint.unlink()  # a fresh run must not pick up an old one's state

    progress = Progress(shown_progress(args), "GA", total=args.gens, unit="gen")

    def on_generation(row: dict) -> None:
        progress.update(row["gen"], best=f"{row['best']:.4g}", evals=row["evaluations"])

    settings = PAPER_SETTINGS | {"population": args.pop, "generations": args.gens}
    start = time.perf_counter()
    try:
        if args.resume:
            # No option sets failed_prefixes: a run goes on as it began, so a checkpoint of
            # before its default changed (2026-12-24) resumes without it, bit for bit.
            failed = checkpoint_settings(checkpoint)["failed_prefixes"]
            settings |= {"failed_prefixes": failed}
        solver = GeneticAlgorithm(**settings, checkpoint_path=checkpoint,
                                  checkpoint_every=args.checkpoint_every, resume=args.resume,
                                  on_generation=on_generation)  # fmt: skip
        with progress:
            result = solver.solve(scenario, seed=args.seed, virtual_force=not args.no_virtual_force)
    except (CheckpointMismatch, CheckpointError) as exc:  # another run's, or corrupt
        build_parser().error(f"--resume: {exc}")
    output = RunOutput(
        out,
        result.rollout,
        "GA",
        virtual_force=not args.no_virtual_force,
        figures=not args.no_figures,
        quiet=args.quiet,
    )
    logbook = result.extra["logbook"]
    write_csv(out / "logbook.csv", logbook)
    figures = output.write_rollout(history=logbook)
    wall = time.perf_counter() - start
    output.write_result(
        {
            **result.to_dict(),
            "scenario_name": scenario.name,
            "virtual_force": not args.no_virtual_force,
            "settings": solver.settings(),
            "wall_time_s": wall,
            "solve_time_s": result.wall_time,
        }
    )
    output.report(
        [
            f"evaluations     {result.evaluations} distinct rollouts in {wall:.1f} s",
            f"wrote           {out}/result.json, logbook.csv, trajectory.csv",
        ],
        figures,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
