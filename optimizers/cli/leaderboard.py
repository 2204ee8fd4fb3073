"""The command ``ua-leaderboard`` (``python -m optimizers.cli.leaderboard``, ``leaderboard.py``):
arguments, run mode, submission mode. Its manual, the run and the files it writes, is
:mod:`optimizers.benchmark.leaderboard`'s docstring."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from optimizers.benchmark.leaderboard.backends import BackendError, run_local, run_ray
from optimizers.benchmark.leaderboard.jobs import (
    Job,
    JobKey,
    scenario_digest,
    stale_settings,
    warm_up,
)
from optimizers.benchmark.leaderboard.provenance import start_run
from optimizers.benchmark.leaderboard.report import format_ranking, write_outputs
from optimizers.benchmark.leaderboard.row_checks import forged_rows
from optimizers.benchmark.leaderboard.store import RESULTS_FILE, ResultsLog, row_key
from optimizers.benchmark.leaderboard.submission import (
    SubmissionError,
    load_submission,
    score_submission,
)
from optimizers.benchmark.suite import Suite, load_suite
from optimizers.benchmark.suite_robust_v2 import entrant_settings
from optimizers.cli.args import shown_progress
from optimizers.cli.leaderboard_args import (
    DEFAULT_BUDGET,
    DEFAULT_OUT,
    DEFAULT_SEEDS,
    DEFAULT_TIME_LIMIT,
    EXCLUDED_BY_DEFAULT,
    OMPL_TIME_LIMIT,
    SQLITE_MAGIC,
    TABLES,
    build_parser,
    parse_args,
    parse_seeds,
    time_limit_arg,
)
from optimizers.cli.run_options import write_errors_exit_2
from optimizers.common.progress import Progress, ProgressMode
from ua_env.io.outdir import (
    OutputError,
    check_writable_file,
    lock_output_dir,
    prepare_output_dir,
    remove_stale_temps,
)

__all__ = [
    "DEFAULT_BUDGET",
    "DEFAULT_TIME_LIMIT",
    "DEFAULT_OUT",
    "DEFAULT_SEEDS",
    "EXCLUDED_BY_DEFAULT",
    "build_parser",
    "main",
    "parse_args",
    "parse_seeds",
    "time_limit_arg",
    "OMPL_TIME_LIMIT",
    "SQLITE_MAGIC",
    "TABLES",
]


def claim_out(out: Path) -> None:
    """Before any work: ``out`` and its files writable, locked for this run (a second run
    on it stops here, naming the first one's pid), and rid of the temporary files of killed
    writes; else exit 2."""
    parser = build_parser()
    try:
        prepare_output_dir(out)
        for name in (RESULTS_FILE, *TABLES):
            check_writable_file(out / name, label=name)
        lock_output_dir(out)
    except OutputError as exc:
        parser.error(str(exc))
    remove_stale_temps(out, TABLES)


def _say(quiet: bool, progress: Progress | None = None) -> Callable[[str], None]:
    """Print a message on stderr (under ``progress``'s bar, if it shows one) unless quiet."""

    def say(message: str) -> None:
        if quiet:
            return
        if progress is not None:
            progress.write(message)
        else:
            print(message, file=sys.stderr, flush=True)

    return say


def _read_log(log: ResultsLog, suite: Suite) -> dict[JobKey, dict[str, Any]]:
    """The checked rows of ``log``: unreadable, malformed and forged rows (whose sequence
    does not replay to their numbers on ``suite``'s scenario) are reported once on stderr
    and left out, so that no table ever ranks them."""
    rows = log.read()
    bad = [f"line {number} ({why})" for number, why in log.skipped]
    scenarios = {e.id: (scenario_digest(e.scenario), e.scenario) for e in suite.entries}
    line_of = {id(row): number for number, row in enumerate(rows.values())}
    sweeps = {e.id: e.sweep for e in suite.entries if e.sweep is not None}
    for row, why in forged_rows(list(rows.values()), scenarios, sweeps):
        rows.pop(row_key(row), None)
        bad.append(f"row {line_of[id(row)] + 1} of {row['solver']} on {row['scenario']} ({why})")
    if bad:
        shown = "; ".join(bad[:5]) + (f"; and {len(bad) - 5} more" if len(bad) > 5 else "")
        print(f"warning: {log.path}: skipped {len(bad)} bad row(s): {shown}", file=sys.stderr)
    return rows


def _finish(
    rows: Mapping[JobKey, Mapping[str, Any]], suite: Suite, args: argparse.Namespace
) -> None:
    """Rewrite the tables from every row and print the ranking."""
    out, quiet = args.out, args.quiet
    with Progress(shown_progress(args), "report"):  # the statistics take a minute or more
        data = write_outputs(
            rows.values(), suite, out, stats_reps=args.stats_reps, ompl_db=args.export_ompl_db,
            run=getattr(args, "run_info", None),
        )
    ranked = len({a["scenario"] for a in data["aggregates"]})
    print(f"leaderboard of {suite.name} v{suite.version}: {ranked} scenario(s)")
    print(format_ranking(data["ranking"], ranked))
    if not quiet:
        print(
            f"wrote {out}/leaderboard.md, leaderboard.csv, leaderboard.json, "
            f"leaderboard.png, leaderboard.html, the report's figures, {RESULTS_FILE}"
        )
        if args.export_ompl_db is not None:
            print(f"wrote {args.export_ompl_db} (OMPL benchmark database)")


def _submit(args: argparse.Namespace) -> int:
    suite: Suite = args.suite_obj
    try:
        name, sequences = load_submission(args.submission, suite)
    except SubmissionError as exc:
        build_parser().error(f"--submission: {exc}")
    log = ResultsLog(args.out / RESULTS_FILE)
    say = _say(args.quiet)
    rows = _read_log(log, suite)
    if any(r["kind"] == "run" and r["solver"] == name for r in rows.values()):
        build_parser().error(f"--submission: {name!r} names solver rows in {log.path}")
    for row in score_submission(name, sequences, suite):
        key = row_key(row)
        old = rows.get(key)
        if old is not None:
            if old["sequence"] != row["sequence"]:
                build_parser().error(
                    f"--submission: {name!r} already has another sequence for "
                    f"{row['scenario']!r} in {log.path}; submit under another name"
                )
            continue  # the same sequence again: already on the board
        log.append(row)
        rows[key] = row
        say(f"{name} on {row['scenario']}: {row['outcome']}, score {row['score']:.6g}")
    _finish(rows, suite, args)
    return 0


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM ends a run as Ctrl-C does: workers stopped, rows kept


def main(argv: list[str] | None = None) -> int:
    run_info = start_run(sys.argv[1:] if argv is None else argv)  # the header's start
    args = parse_args(argv)
    args.run_info = run_info
    claim_out(args.out)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        with write_errors_exit_2("ua-leaderboard", args.out):
            if args.submission is not None:
                return _submit(args)
            return _run(args)
    finally:  # a caller's own SIGTERM handling comes back (main() is also a library call)
        if previous is not None:  # None: a handler not set from Python, which we cannot restore
            signal.signal(signal.SIGTERM, previous)


def board_jobs(args: argparse.Namespace, suite: Suite) -> list[Job]:
    """Every job of the board that ``args`` asks for on ``suite``: each solver on each entry
    and seed, with its settings (an entrant of a sweep track given none runs its
    :func:`~optimizers.benchmark.suite_robust_v2.entrant_settings`)."""
    return [
        Job(
            solver=name,
            scenario_id=entry.id,
            scenario=entry.scenario,
            seed=seed,
            budget=args.budget,
            settings=(args.settings[name] if entry.sweep is None
                      else entrant_settings(name, args.settings[name])),
            suite=suite.name,
            suite_version=suite.version,
            robustness=entry.robustness,
            heldout_models=args.heldout_models if entry.robustness is not None else None,
            time_limit=args.time_limit,
            sweep=entry.sweep,
        )
        for name in args.solvers
        for entry in suite.entries
        for seed in args.seeds
    ]


def _run(args: argparse.Namespace) -> int:
    suite: Suite = args.suite_obj
    full_suite = load_suite(args.suite)  # the tables cover the whole suite's rows in --out
    out: Path = args.out
    log = ResultsLog(out / RESULTS_FILE)
    rows = _read_log(log, full_suite)
    jobs = board_jobs(args, suite)
    stale = stale_settings(jobs, rows)
    if stale:
        named = "; ".join(f"{solver} ({', '.join(names)})" for solver, names in stale.items())
        build_parser().error(
            f"--out {out}: rows of {named} were made under other settings than these solvers "
            "have now (their defaults changed); write the board into a new --out"
        )
    todo = [job for job in jobs if job.key not in rows]
    progress = Progress(shown_progress(args) if todo else ProgressMode("none"), "jobs",
                        total=len(todo), unit="job")  # fmt: skip
    say = _say(args.quiet, progress)
    where = args.address or f"{args.workers} worker(s)"
    say(
        f"{len(jobs)} job(s), {len(jobs) - len(todo)} already in {log.path}, "
        f"{len(todo)} to run on {args.backend} ({where})"
    )
    failures: list[tuple[Job, BaseException]] = []
    finished = 0
    start = time.perf_counter()

    def on_row(job: Job, row: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        row["backend"] = args.backend
        key = row_key(row)
        if key in rows:  # cannot happen for a pure run_job; never write a key twice
            return
        log.append(row)
        rows[key] = row
        progress.update(finished)
        say(
            f"[{finished}/{len(todo)}] {job.label()}: {row['outcome']}, score "
            f"{row['score']:.6g}, {row['evaluations']} evaluations, {row['wall_time']:.1f} s"
        )

    def on_error(job: Job, exc: BaseException) -> None:
        nonlocal finished
        finished += 1
        failures.append((job, exc))
        progress.update(finished)
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        say(f"[{finished}/{len(todo)}] {job.label()}: FAILED: {first}")

    try:
        with progress:  # its lines go on through a warm-up that compiles for minutes
            if todo and not args.address:
                # Compile here, once, if the cache is stale; otherwise every worker would
                # compile the same code at the same time. The workers then load the cache.
                warm_up(todo[0].scenario)
            if args.backend == "ray":
                run_ray(todo, args.workers, on_row, on_error, address=args.address)
            else:
                run_local(todo, args.workers, on_row, on_error)
    except KeyboardInterrupt:
        print(
            f"interrupted: {len(rows)} row(s) kept in {log.path}; rerun to resume", file=sys.stderr
        )
        _finish(rows, full_suite, args)
        return 130
    except BackendError as exc:
        print(f"ua-leaderboard: error: {exc}", file=sys.stderr)
        return 2
    if todo:
        say(f"ran {len(todo) - len(failures)} job(s) in {time.perf_counter() - start:.1f} s")
    _finish(rows, full_suite, args)
    if failures:
        print(
            f"ua-leaderboard: {len(failures)} job(s) failed (rerun to retry them):", file=sys.stderr
        )
        for job, exc in failures:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
            print(f"  {job.label()}: {type(exc).__name__}: {first}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())


if __name__ == "__main__":
    sys.exit(main())
