"""The arguments of ``ua-leaderboard`` (:mod:`optimizers.cli.leaderboard`): the option
table, its defaults and the checks that turn a command line into a run's settings, every bad
value a one-line usage error with exit status 2, before any work.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from optimizers.benchmark.leaderboard.backends import RAY_MISSING
from optimizers.benchmark.leaderboard.jobs import ENTRY, SEED, for_job
from optimizers.benchmark.leaderboard.store import RESULTS_FILE
from optimizers.benchmark.rliable_stats import DEFAULT_REPS as DEFAULT_STATS_REPS
from optimizers.benchmark.rliable_stats import MAX_REPS
from optimizers.benchmark.suite import DEFAULT_SUITE, load_suite
from optimizers.benchmark.suite_robust import DEFAULT_HELDOUT_MODELS, is_robust
from optimizers.benchmark.suite_robust_v2 import is_sweep
from optimizers.cli.args import (
    OneLineErrorParser,
    add_progress_option,
    int_at_most,
    output_path,
    positive_int,
    too_many_workers,
)
from optimizers.solvers.registry import available_solvers, get_solver
from optimizers.solvers.robust import RobustObjective
from ua_env.io.outdir import (
    OutputError,
    check_output_file,
)
from ua_env.io.text_input import parse_json
from ua_env.rollouts.sampling import HELDOUT_SIZE
from ua_env.scenarios.scenario import ScenarioError

__all__ = [
    "DEFAULT_BUDGET",
    "DEFAULT_OUT",
    "DEFAULT_SEEDS",
    "DEFAULT_TIME_LIMIT",
    "EXCLUDED_BY_DEFAULT",
    "OMPL_TIME_LIMIT",
    "SQLITE_MAGIC",
    "TABLES",
    "build_parser",
    "parse_args",
    "parse_seeds",
    "time_limit_arg",
]

#: The files of --out (the names of the temporary files a killed write can leave).
SQLITE_MAGIC = b"SQLite format 3\x00"  # the first 16 bytes of every SQLite database
TABLES = ("leaderboard.md", "leaderboard.csv", "leaderboard.json", "leaderboard.png",
          "leaderboard-robust.png")  # fmt: skip

DEFAULT_BUDGET = 5_000
#: Seeds 0-4: five runs per scenario, so that the intervals over seeds mean something; the
#: default board's wall time on 2 cores, and how to spread it over a Ray cluster, are in
#: docs/leaderboard.md.
DEFAULT_SEEDS = 5
DEFAULT_OUT = Path("leaderboard")
#: Registered solvers left out unless named: ppo trains a network, far beyond a budget of
#: rollouts on a CPU, and has its own command; mpc is a closed-loop controller whose test
#: is a plant that differs from its model (docs/robustness.md), not the nominal scenario.
#: optuna-tpe: TPE refits to every trial told at each ask, so a job of 5 000 evaluations
#: takes an estimated 10+ minutes of sampler time (docs/solvers.md); name it to run it.
EXCLUDED_BY_DEFAULT = ("ppo", "mpc", "optuna-tpe")
#: The wall-time limit [s] of every job, whatever the solver (--time-limit; the field's
#: convention, Planner Arena's: one time limit for all planners), beside the one budget.
#: Chosen so that the full default budget fits for every default solver on this 2-core
#: machine even loaded: measured 2026-12-23 at a load average of 8-12, the slowest job of
#: 5 000 evaluations took 114 s (ompl-rrt on ua-bench-v2 k50-crossing-physical; see
#: docs/leaderboard.md, "One time limit"). The limit is a guard; the budget is what the
#: board compares at. Rows record it and what stopped them.
DEFAULT_TIME_LIMIT = 300.0
#: The name before every solver had the limit (the OMPL planners' cap): kept for imports.
OMPL_TIME_LIMIT = DEFAULT_TIME_LIMIT


def time_limit_arg(text: str) -> float:
    """``--time-limit``: positive seconds, or ``none`` for no limit (inf here; None once
    parsed, see :func:`parse_args`)."""
    if text.strip().lower() == "none":
        return math.inf
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(
            f"expected a positive number of seconds or 'none', got {text!r}"
        )
    return value


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a name is repeated in {text!r}")
    return names


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` (or ``"5,"``, one seed) -> those seeds; ``"N"`` -> 0 .. N-1."""
    text = text.strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        else:
            count = int(text)
            if count < 1:
                raise argparse.ArgumentTypeError(f"a seed count must be >= 1, got {count}")
            seeds = list(range(count))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seeds like 0,1,2 or a count N, got {text!r}"
        ) from None
    if not seeds or any(s < 0 for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds must be non-negative integers, got {text!r}")
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"a seed is repeated in {text!r}")
    return seeds


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="ua-leaderboard",
        description="Run every solver on the benchmark suite at an equal evaluation budget "
        "(or score a submission) and write the leaderboard.",
        epilog="See the module docstring of optimizers.benchmark.leaderboard for the output files.",
    )
    parser.add_argument("--suite", default=DEFAULT_SUITE, help="suite name or TOML path")
    parser.add_argument(
        "--scenarios",
        type=_names,
        default=None,
        metavar="ID,ID,...",
        help="scenario ids of the suite (default: all)",
    )
    parser.add_argument(
        "--solvers",
        type=_names,
        default=None,
        metavar="NAME,NAME,...",
        help="solvers to run (default: all registered but ppo and mpc)",
    )
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=None,
        metavar="0,1,2|N",
        help=f"seed list or count N meaning 0..N-1 (default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--budget",
        type=positive_int,
        default=None,
        metavar="EVALS",
        help=f"evaluations per job (default {DEFAULT_BUDGET})",
    )
    parser.add_argument(
        "--time-limit",
        type=time_limit_arg,
        default=None,
        metavar="SECONDS|none",
        help=f"wall-time limit of every job, the same for every solver (default "
        f"{DEFAULT_TIME_LIMIT:g}; 'none': no limit)",
    )
    parser.add_argument(
        "--solver-settings",
        default=None,
        metavar="JSON",
        help='constructor arguments per solver, e.g. \'{"ga": {"population": 50}}\'',
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="let the ppo solver's model_path be a Stable-Baselines3 .zip, which loads through "
        "pickle and can run code: only for a file you made yourself",
    )
    parser.add_argument("--backend", choices=("local", "ray"), default=None)
    parser.add_argument("--address", default=None, help="Ray cluster address (ray backend)")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="parallel jobs (default: the CPU count)"
    )
    parser.add_argument(
        "--submission",
        type=Path,
        default=None,
        metavar="FILE.json",
        help="score this submission instead of running solvers",
    )
    parser.add_argument("--out", type=output_path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument(
        "--export-ompl-db",
        type=output_path,
        default=None,
        metavar="FILE.db",
        help="also write the runs as an OMPL benchmark database (SQLite)",
    )
    parser.add_argument(
        "--heldout-models",
        type=positive_int,
        default=None,
        metavar="N",
        help=f"held-out plants per plan on a robustness suite (default {DEFAULT_HELDOUT_MODELS}, "
        f"at most {HELDOUT_SIZE})",
    )
    parser.add_argument(
        "--stats-reps",
        type=int_at_most(MAX_REPS, "the bootstrap holds replications x entries numbers"),
        default=DEFAULT_STATS_REPS,
        metavar="N",
        help=f"bootstrap replications of the suite statistics (default {DEFAULT_STATS_REPS})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_progress_option(parser)
    return parser


_RUN_OPTIONS = (
    "scenarios",
    "solvers",
    "seeds",
    "budget",
    "solver_settings",
    "backend",
    "address",
    "workers",
    "heldout_models",
    "time_limit",
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse and check the arguments; any problem exits with code 2 and a message.

    Adds ``suite_obj`` (the selected :class:`~optimizers.benchmark.suite.Suite`) and, in run mode,
    ``settings`` (solver name -> constructor arguments) to the namespace.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        suite = load_suite(args.suite)
    except (ScenarioError, FileNotFoundError, KeyError) as exc:
        parser.error(f"--suite: {exc}")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a directory")
    db = args.export_ompl_db
    if db is not None and (db.is_dir() or not db.parent.is_dir()):
        parser.error(f"--export-ompl-db {str(db)!r}: not a file path in an existing folder")
    if db is not None:  # never the board's own results.jsonl, nor any file but a database
        inputs = [args.out / RESULTS_FILE, args.submission, args.suite]
        try:
            check_output_file(db, inputs=inputs, magic=SQLITE_MAGIC, kind="an SQLite database",
                              label="--export-ompl-db")  # fmt: skip
        except OutputError as exc:
            parser.error(str(exc))
    if args.submission is not None:
        given = [f"--{o.replace('_', '-')}" for o in _RUN_OPTIONS if getattr(args, o) is not None]
        if given:
            parser.error(f"--submission takes only --suite and --out, not {', '.join(given)}")
        args.suite_obj = suite
        return args

    if args.scenarios is not None:
        unknown = [s for s in args.scenarios if s not in suite.ids()]
        if unknown:
            parser.error(
                f"--scenarios: unknown scenario id(s) {unknown} in suite {suite.name!r}; "
                f"it has {', '.join(suite.ids())}"
            )
        suite = suite.select(args.scenarios)
    args.suite_obj = suite
    if is_robust(suite):
        args.heldout_models = args.heldout_models or DEFAULT_HELDOUT_MODELS
        if args.heldout_models > HELDOUT_SIZE:
            parser.error(
                f"--heldout-models: at most {HELDOUT_SIZE} (the held-out set), "
                f"got {args.heldout_models}"
            )
    elif args.heldout_models is not None:
        parser.error(f"--heldout-models needs a robustness suite; {suite.name!r} is not one")
    flat = [e.id for e in suite.entries
            if e.sweep is not None and not e.scenario.plant_spec.is_physical]  # fmt: skip
    if flat:  # the sweep runs the physical plant only: say so before any job
        parser.error(f"--suite: the sweep track's entries {flat} are not on the physical plant")
    registered = available_solvers()
    if args.solvers is None:
        args.solvers = [s for s in registered if s not in EXCLUDED_BY_DEFAULT]
    unknown = [s for s in args.solvers if s not in registered]
    if unknown:
        parser.error(f"--solvers: unknown solver(s) {unknown}; available: {', '.join(registered)}")
    args.seeds = args.seeds if args.seeds is not None else list(range(DEFAULT_SEEDS))
    args.budget = args.budget if args.budget is not None else DEFAULT_BUDGET
    if args.time_limit is None:
        args.time_limit = DEFAULT_TIME_LIMIT
    elif args.time_limit == math.inf:  # --time-limit none
        args.time_limit = None
    args.backend = args.backend or "local"
    args.workers = args.workers or os.cpu_count() or 1
    if args.address is not None and args.backend != "ray":
        parser.error("--address needs --backend ray")
    # before any work: 10^5 local workers would spawn until the memory runs out
    too_many = too_many_workers(args.workers, cluster=args.address is not None)
    if too_many:
        parser.error(f"--workers: {too_many}")
    if args.backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            parser.error(f"--backend ray: {RAY_MISSING}")

    settings: dict[str, Any] = {}
    if args.solver_settings is not None:
        try:
            settings = parse_json(args.solver_settings, "--solver-settings")
        except ValueError as exc:
            parser.error(str(exc))
        if not isinstance(settings, dict) or not all(
            isinstance(v, dict) for v in settings.values()
        ):
            parser.error(
                "--solver-settings must be a JSON object of objects, e.g. "
                '\'{"ga": {"population": 50}}\''
            )
        unknown = [s for s in settings if s not in registered]
        if unknown:
            parser.error(f"--solver-settings: unknown solver(s) {unknown}")
        if any("trust_pickle" in v for v in settings.values()):
            parser.error("--solver-settings: trust_pickle is given by the flag --trust-pickle")
    args.settings = {name: dict(settings.get(name, {})) for name in args.solvers}
    if args.trust_pickle and "ppo" in args.settings:
        args.settings["ppo"]["trust_pickle"] = True
    if is_sweep(suite) and "ppo" in args.solvers and not args.settings["ppo"].get("model_path"):
        parser.error("--solvers ppo: on a sweep track ppo plays a saved policy; give "
                     "--solver-settings '{\"ppo\": {\"model_path\": \"...\"}}'")
    for name in args.solvers:
        constructor = dict(args.settings[name])
        robust = constructor.pop("robust", None)
        # A setting with {entry} or {seed} names one thing per entry or seed: check each.
        texts = [v for v in constructor.values() if isinstance(v, str)]
        entries = suite.ids() if any(ENTRY in v for v in texts) else [None]
        seeds = args.seeds if any(SEED in v for v in texts) else [None]
        try:  # build each solver once here: bad settings fail now, not in every job
            for entry_id in entries:
                for seed in seeds:
                    get_solver(name, **for_job(constructor, entry_id, seed))
            if robust is not None:
                RobustObjective.parse(robust)
        except (TypeError, ValueError, ScenarioError) as exc:
            parser.error(f"--solver-settings: {name}: {exc}")
        except ImportError as exc:  # an optional solver's extra is missing
            parser.error(f"--solvers: {name}: {exc}")
    return args
