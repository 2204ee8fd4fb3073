"""The options every training command shares (``ua-train-ga``, ``ua-train-ppo``).

Both commands take ``--seed``, ``--no-virtual-force``, ``--out``, ``--resume``,
``--no-figures`` and ``--quiet`` with the same meaning, load ``--scenario`` the same way and
name their default output folder by the same rule, ``runs/<kind>-<scenario>[-ctm]-seed<seed>``;
this module is that one definition.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from optimizers.cli_args import non_negative_int
from ua_env.scenarios.scenario import ScenarioError, load_scenario

__all__ = ["add_run_options", "check_run_options"]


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
        type=Path,
        default=None,
        help="output folder (default: runs/<kind>-<scenario>[-ctm]-seed<seed>)",
    )
    parser.add_argument("--resume", action="store_true", help=resume_help)
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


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
    if args.out is None:
        tag = "-ctm" if args.no_virtual_force else ""
        args.out = Path("runs") / f"{kind}-{args.scenario_obj.name}{tag}-seed{args.seed}"
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a directory")
