"""The options every training command shares (``ua-train-ga``, ``ua-train-ppo``).

Both commands take ``--seed``, ``--no-virtual-force``, ``--out``, ``--resume``, ``--force``,
``--no-figures``, ``--quiet`` and ``--progress`` with the same meaning, load ``--scenario``
the same way and name their default output folder by the same rule,
``runs/<kind>-<scenario>[-ctm]-seed<seed>`` (the scenario's name made a safe file name,
:func:`ua_env.io.names.safe_file_name`);
this module is that one definition. A folder that holds a finished run is refused unless
``--resume`` or ``--force`` is given (:func:`ua_env.io.outdir.refuse_finished_run`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterable
from pathlib import Path

from optimizers.cli.args import add_progress_option, non_negative_int, output_path
from ua_env.io.names import safe_file_name
from ua_env.io.outdir import (
    OutputError,
    lock_output_dir,
    prepare_output_dir,
    refuse_finished_run,
    remove_stale_temps,
)
from ua_env.scenarios.scenario import ScenarioError, load_scenario

__all__ = ["add_run_options", "check_run_options", "claim_out", "write_errors_exit_2"]


def add_run_options(parser: argparse.ArgumentParser, *, resume_help: str) -> None:
    """Add the shared options to ``parser`` (``resume_help`` says what a resume continues)."""
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="random seed: the same seed and arguments repeat a run exactly",
    )
    parser.add_argument(
        "--no-virtual-force",
        action="store_true",
        help="switch the virtual spring-damper off: the paper's CTM comparison",
    )
    parser.add_argument(
        "--out",
        type=output_path,
        default=None,
        help="output folder (default: runs/<kind>-<scenario>[-ctm]-seed<seed>)",
    )
    parser.add_argument("--resume", action="store_true", help=resume_help)
    parser.add_argument(
        "--force",
        action="store_true",
        help="start afresh in an --out that holds a finished run (result.json), replacing it",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress, no summary")
    add_progress_option(parser)


def check_run_options(
    parser: argparse.ArgumentParser, args: argparse.Namespace, *, kind: str, scenario: str
) -> None:
    """Load ``scenario`` into ``args.scenario_obj`` and settle ``args.out``.

    Any problem (an unknown scenario, an ``--out`` that is a file) exits through
    ``parser.error``: one line naming it, exit code 2.
    """
    try:
        args.scenario_obj = load_scenario(scenario)
    except (ScenarioError, FileNotFoundError) as exc:
        parser.error(f"--scenario: {exc}")
    args.out_named = args.out is not None  # a default folder must not be a link (outdir)
    if args.out is None:
        tag = "-ctm" if args.no_virtual_force else ""
        name = safe_file_name(args.scenario_obj.name)  # a name is a label, never a path
        args.out = Path("runs") / f"{kind}-{name}{tag}-seed{args.seed}"
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a directory")


def claim_out(parser: argparse.ArgumentParser, args: argparse.Namespace, outputs: Iterable[str]):
    """Refuse ``args.out`` if it holds a finished run (without ``--resume`` or ``--force``),
    then make it, check that it can be written, lock it for this run
    (:mod:`ua_env.io.outdir`) and remove the temporary files that killed writes of
    ``outputs`` left in it; any problem exits through ``parser.error`` (exit code 2)."""
    try:  # the refusal first: a finished run's folder is left exactly as it was
        refuse_finished_run(args.out, resume=args.resume, force=getattr(args, "force", False))
        prepare_output_dir(args.out, named=getattr(args, "out_named", True))
        lock_output_dir(args.out)
    except OutputError as exc:
        parser.error(str(exc))
    remove_stale_temps(args.out, outputs)


@contextlib.contextmanager
def write_errors_exit_2(prog: str, out: Path | None = None):
    """Turn an ``OSError`` inside the block (a full disk, a folder made read-only while the
    command ran) into one line on stderr naming the file (or the output ``out``) and exit
    code 2, instead of a traceback."""
    try:
        yield
    except OSError as exc:
        target = exc.filename or out
        where = f" {target}" if target else ""
        sys.stderr.write(f"{prog}: error: cannot write{where}: {exc.strerror or exc}\n")
        raise SystemExit(2) from None
