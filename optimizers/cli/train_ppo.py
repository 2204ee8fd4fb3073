"""``ua-train-ppo`` / ``train_ppo.py``: a PPO (MaskablePPO) policy for a scenario, for
random obstacle layouts, or for random true plants (domain randomisation).

    ua-train-ppo                                         # MaskablePPO, the paper scenario
    ua-train-ppo --timesteps 50000 --seed 1 --out runs/ppo-short
    ua-train-ppo --env-id UnderactuatedAvoidRandom-v0    # random layouts, held-out score
    ua-train-ppo --env-id UnderactuatedAvoidRobust-v0    # random true plants, held-out score
    ua-train-ppo --env-id UnderactuatedAvoidRobust-v0 --entry ua-robust-v2:first-circle-physical
    ua-train-ppo --algo ppo                              # plain PPO, no action masks
    ua-train-ppo --out runs/ppo --resume                 # continue a killed run

Writes to ``--out`` (default ``runs/ppo-<scenario>-seed<S>``, ``runs/ppo-random-<scenario>-
seed<S>`` for the random id): ``model.pt`` + ``model.json`` + ``vecnormalize.json`` (the
final policy: weights, sidecar, normaliser statistics; no pickle, ``docs/rl.md``),
``best_model.pt`` + ``best_model.json`` + ``best_vecnormalize.json`` (the best periodic
evaluation's),
``eval_curve.csv``, ``eval_curve.png``, ``result.json`` (the GA's schema: the deterministic
policy's sequence and its rollout), ``trajectory.csv``, ``joint_angles.png``,
``motion.png``, ``checkpoints/`` and ``config.json``; for the random id also
``heldout.csv`` and, in ``result.json``, the success rate and mean E over the 100
held-out layouts (version 2, ``ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2``); for the
robust id ``heldout_plants.json``, the
:func:`ua_env.evaluate_robustness` report of the policy on the scenario's held-out plants
(100 unless ``--heldout N``; docs/robustness.md). Exit code 2 for bad arguments, an
``--out`` that cannot be written or is in use by another run, ``--resume`` without a
checkpoint, and corrupt or pickle-based saved files (never loaded).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import optimizers.benchmark  # noqa: F401 - registers the suites' reader of entries (--entry, sets)
from optimizers.cli.args import (
    check_ppo_run,
    non_negative_int,
    positive_int,
    shown_progress,
    thread_count,
)
from optimizers.cli.run_options import (
    add_run_options,
    check_run_options,
    claim_out,
    write_errors_exit_2,
)
from ua_env.envs.registration import ENV_IDS
from ua_env.io.outdir import remove_stale_temps
from ua_env.viz.run_figures import plot_eval_curve

__all__ = ["build_parser", "main", "parse_args", "plot_eval_curve"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ua-train-ppo",
        description="Train a PPO policy (sb3-contrib MaskablePPO by default) that picks the "
        "PSC of every switching interval, and score its deterministic sequence.",
    )
    parser.add_argument(
        "--env-id",
        default="UnderactuatedAvoid-v0",
        help=f"one of {', '.join(ENV_IDS)} (default UnderactuatedAvoid-v0)",
    )
    parser.add_argument(
        "--scenario",
        default=None,
        help="built-in name or TOML path (default: the id's, 'paper'); for the random id "
        "the base scenario whose obstacles are redrawn",
    )
    parser.add_argument(
        "--entry",
        default=None,
        metavar="SUITE:ID",
        help="instead of --scenario: the scenario of entry ID of leaderboard suite SUITE, "
        "e.g. ua-robust-v2:first-circle-physical (the robust id then adds its plant and "
        "[uncertainty] to it, as to any scenario)",
    )
    parser.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help="env steps (switching intervals) to train (default: the hyperparameter file's)",
    )
    add_run_options(
        parser,
        resume_help="continue from the latest checkpoint in --out (same arguments required; "
        "an error if there is none)",
    )
    parser.add_argument(
        "--algo",
        choices=("maskable", "ppo"),
        default="maskable",
        help="maskable: sb3-contrib MaskablePPO (default); ppo: SB3 PPO without masks",
    )
    parser.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        metavar="FILE",
        help="a TOML file of tables keyed by env id "
        "(default optimizers/solvers/ppo/hyperparams/ppo.toml)",
    )
    parser.add_argument(
        "--heldout",
        type=non_negative_int,
        default=None,
        metavar="N",
        help="random id: evaluate on the first N of the 100 held-out layouts (default all)",
    )
    parser.add_argument(
        "--threads",
        type=thread_count,
        default=1,
        help="torch threads (default 1: this small network gains nothing from more, and "
        "torch's threads would fight numba's; see optimizers.solvers.ppo.limited_threads)",
    )
    parser.add_argument(
        "--numba-threads",
        type=thread_count,
        default=None,
        help="numba threads for the compiled vector env (default: as many as --threads)",
    )
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse and check the arguments; any problem exits with code 2 and a message."""
    from optimizers.solvers.ppo import is_random_id, load_hyperparams
    from optimizers.solvers.ppo.envs import id_scenario, is_robust_id

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env_id not in ENV_IDS:
        parser.error(f"--env-id: unknown id {args.env_id!r}; choose from {', '.join(ENV_IDS)}")
    args.random, args.robust = is_random_id(args.env_id), is_robust_id(args.env_id)
    kind = "ppo-random" if args.random else "ppo-robust" if args.robust else "ppo"
    scenario = args.scenario or ENV_IDS[args.env_id]["scenario"]
    if args.entry is not None:
        if args.scenario is not None:
            parser.error("--entry and --scenario name the scenario twice: give one")
        scenario = _entry_scenario(parser, args.entry)
    check_run_options(parser, args, kind=kind, scenario=scenario)
    if args.robust:  # the id's plant and uncertainty table
        try:
            args.scenario_obj = id_scenario(args.env_id, args.scenario_obj)
        except ValueError as exc:
            parser.error(f"--scenario: {exc}")
    try:
        args.settings = load_hyperparams(args.env_id, args.hyperparams)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(f"--hyperparams: {exc}")
    check_ppo_run(parser, args.env_id, args.settings, args.scenario_obj, option="--hyperparams")
    if args.heldout is not None and not (args.random or args.robust):
        parser.error("--heldout applies to the random-layout and robust ids only")
    return args


def _entry_scenario(parser: argparse.ArgumentParser, entry: str):
    """The scenario of ``--entry SUITE:ID`` (exit 2 naming what is wrong)."""
    from optimizers.common.entries import entry_scenario

    try:
        return entry_scenario(entry)
    except ValueError as exc:
        parser.error(f"--entry: {exc}")


def claim_folder(args: argparse.Namespace) -> None:
    """Before any work: ``--out`` made, writable and locked, the stale temporary files of
    killed writes removed, and a ``--resume`` checkpoint present; else exit 2."""
    parser = build_parser()
    claim_out(parser, args, OUTPUTS)
    remove_stale_temps(args.out / "checkpoints", ["ppo_*"])  # killed checkpoint writes
    if args.resume:
        _check_resumable(parser, args.out)


#: The files of --out written atomically (the temporary files a kill can leave).
OUTPUTS = ("model.pt", "model.json", "vecnormalize.json", "best_model.pt", "best_model.json",
           "best_vecnormalize.json", "eval_curve.csv", "eval_curve.png", "config.json",
           "result.json", "trajectory.csv", "joint_angles.png", "motion.png",
           "heldout.csv", "heldout_plants.json")  # fmt: skip


def _check_resumable(parser: argparse.ArgumentParser, out: Path) -> None:
    """``--resume`` needs a checkpoint of this ua-env's format in ``out``."""
    from optimizers.solvers.ppo import latest_checkpoint

    if latest_checkpoint(out) is not None:
        return
    if list((out / "checkpoints").glob("*.zip")) or (out / "model.zip").exists():
        parser.error(
            f"--resume: {out} holds only Stable-Baselines3 zip checkpoints of an older "
            "ua-env; they are not loaded (a pickle can run code): start afresh without --resume"
        )
    parser.error(f"--resume: there is no checkpoint in {out}/checkpoints to continue from")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    claim_folder(args)
    from optimizers.solvers.ppo import PolicyFileError, limited_threads

    with limited_threads(args.threads, args.numba_threads), write_errors_exit_2(
        "ua-train-ppo", args.out
    ):
        try:
            return _run(args)
        except PolicyFileError as exc:  # a corrupt checkpoint or sidecar in --out
            build_parser().error(f"--resume: {exc}")


def _run(args: argparse.Namespace) -> int:
    from optimizers.cli.results import RunOutput
    from optimizers.solvers.ppo import load_policy, rollout_policy

    scenario = args.scenario_obj
    out: Path = args.out
    virtual_force = not args.no_virtual_force
    start = time.perf_counter()
    run = _train(args, virtual_force)
    train_time = time.perf_counter() - start
    policy, chosen = _reported_policy(args, run)
    rollout = rollout_policy(policy, scenario, virtual_force=virtual_force)
    final = load_policy(out / "model.pt")
    final_rollout = rollout_policy(final, scenario, virtual_force=virtual_force)
    extra = {}
    if args.random:
        extra = _heldout(args, policy, virtual_force)
    elif args.robust and args.heldout != 0:
        extra = _heldout_plants(args, policy)
    output = RunOutput(
        out,
        rollout,
        "MaskablePPO" if args.algo == "maskable" else "PPO",
        virtual_force=virtual_force,
        figures=not args.no_figures,
        quiet=args.quiet,
    )
    figures = output.write_rollout()
    if output.figures and run.eval_curve:
        title = f"{args.env_id} ({scenario.name}): {output.label}"
        figures.append(plot_eval_curve(run.eval_curve, out / "eval_curve.png", title=title))
    wall = time.perf_counter() - start
    output.write_result(
        {
            "solver": "ppo",
            "seed": args.seed,
            "evaluations": run.episodes + run.eval_episodes + 1,
            "wall_time_s": wall,
            "best": rollout.to_dict(),
            "history": _best_so_far(run.eval_curve),
            "scenario_name": scenario.name,
            "virtual_force": virtual_force,
            "settings": _settings(args),
            "solve_time_s": train_time,
        },
        after={"ppo": _ppo_record(args, run, chosen, final, final_rollout), **extra},
    )
    output.report(_report_lines(args, run, chosen, wall, extra), figures)
    return 0


def _train(args: argparse.Namespace, virtual_force: bool):
    """The training run the arguments ask for (a mismatched ``--resume`` exits with 2)."""
    from optimizers.solvers.ppo import RunMismatch, train

    try:
        return train(
            args.env_id,
            scenario=args.scenario_obj,
            settings=args.settings,
            algo=args.algo,
            seed=args.seed,
            total_timesteps=args.timesteps,
            out=args.out,
            resume=args.resume,
            virtual_force=virtual_force,
            progress=shown_progress(args),
            threads=None,  # main() has set them
        )
    except RunMismatch as exc:
        build_parser().error(f"--resume: {exc}")


def _reported_policy(args: argparse.Namespace, run):
    """The policy reported and its name: the best periodic evaluation's (the evaluations
    include the final policy), or the final model's if there were none (``eval_freq = 0``)."""
    from optimizers.solvers.ppo import Policy, load_policy

    best_path = args.out / "best_model.pt"
    if best_path.is_file():
        return load_policy(best_path), "best_model"
    return Policy.from_model(run.model, args.algo), "model"


def _heldout(args: argparse.Namespace, policy, virtual_force: bool) -> dict:
    """Random id: the policy on the held-out layouts; ``heldout.csv`` and its summary."""
    from optimizers.cli.results import write_csv
    from optimizers.solvers.ppo import evaluate_layouts
    from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

    count = len(HELDOUT_LAYOUT_SEEDS_V2) if args.heldout is None else args.heldout
    heldout = evaluate_layouts(
        policy, HELDOUT_LAYOUT_SEEDS_V2[:count], base=args.scenario_obj, virtual_force=virtual_force
    )
    write_csv(args.out / "heldout.csv", heldout["rows"])
    return {
        "heldout": {
            "seeds": f"ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2[:{heldout['layouts']}]",
            "layouts": heldout["layouts"],
            "success_rate": heldout["success_rate"],
            "mean_energy_completed": heldout["mean_energy_completed"],
            "mean_score": heldout["mean_score"],
            "per_layout": "heldout.csv",
        }
    }


def _heldout_plants(args: argparse.Namespace, policy) -> dict:
    """Robust id: the policy on the scenario's held-out plants (virtual force on, as the
    benchmark); ``heldout_plants.json`` and its summary."""
    import json

    from ua_env.io.atomic import atomic_write_text
    from ua_env.rollouts.robustness import evaluate_robustness

    count = 100 if args.heldout is None else args.heldout
    scenario = args.scenario_obj
    report = evaluate_robustness(scenario, policy.closed_loop(scenario), n_models=count,
                                 heldout=True)  # fmt: skip
    summary = report.to_dict()
    atomic_write_text(args.out / "heldout_plants.json", json.dumps(summary, indent=2) + "\n")
    return {"heldout_plants": {**summary, "report": "heldout_plants.json"}}


def _best_so_far(curve: list[dict]) -> list[list]:
    """The ``history`` of ``result.json``: [training episodes, best mean score so far]."""
    history = []
    best_so_far = math.inf
    for row in curve:
        best_so_far = min(best_so_far, row["mean_score"])
        history.append([row["episodes"], best_so_far])
    return history


def _settings(args: argparse.Namespace) -> dict:
    return {
        "algo": args.algo,
        "env_id": args.env_id,
        **args.settings.to_dict(),
        "total_timesteps": args.timesteps or args.settings.total_timesteps,
    }


def _ppo_record(args: argparse.Namespace, run, chosen: str, final, final_rollout) -> dict:
    """The ``ppo`` table of ``result.json``: the training run and the final model."""
    return {
        "env_id": args.env_id,
        "algo": args.algo,
        "policy": chosen,
        "timesteps": run.timesteps,
        "training_episodes": run.episodes,
        "eval_episodes": run.eval_episodes,
        "resumed_from": run.resumed_from,
        "train_time_s": run.train_time_s,
        # over every segment of a resumed run
        "train_wall_time_total_s": final.meta.get("wall_time_s"),
        "final_model": final_rollout.to_dict(),
    }


def _report_lines(args: argparse.Namespace, run, chosen: str, wall: float, extra: dict) -> list:
    lines = [
        f"policy          {chosen}.pt after {run.timesteps} env steps "
        f"({run.episodes} training episodes) in {wall:.1f} s"
    ]
    if args.random:
        h = extra["heldout"]
        lines.append(
            f"held-out        {h['layouts']} layouts: success {100 * h['success_rate']:.0f}%, "
            f"mean E (completed) {h['mean_energy_completed']:.6g}"
        )
    if "heldout_plants" in extra:
        h = extra["heldout_plants"]
        low, high = h["success_interval_95"]
        energy = h["energy_mean_reached"]
        lines.append(
            f"held-out        {h['n_models']} plants: success {h['successes']}/{h['n_models']} "
            f"(95% CI {100 * low:.0f}..{100 * high:.0f}%), mean E (goal reached) "
            f"{'n/a' if energy is None else format(energy, '.6g')}, "
            f"CVaR-90 score {h['score_cvar']:.4g}"
        )
    lines.append(f"wrote           {args.out}/result.json, model.pt, best_model.pt, eval_curve.csv")
    return lines


if __name__ == "__main__":
    sys.exit(main())
