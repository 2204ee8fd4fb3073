"""Argument checks of the command-line tools (``ua-train-ga``, ``ua-replay``, ...).

The generic types (positive integers, worker and thread counts, paths, the one-line error
parser) live in :mod:`optimizers.common.arguments`, which every room may import, and are
re-exported here; this module adds the commands' own checks (progress, GA sizes, PPO
overrides). Each raises ``argparse.ArgumentTypeError`` or calls ``parser.error``: a
one-line usage error with exit code 2.
"""

from __future__ import annotations

import argparse

from optimizers.common.arguments import (
    MAX_CLUSTER_WORKERS,
    DefaultsHelpFormatter,
    OneLineErrorParser,
    int_at_most,
    max_processes,
    non_negative_int,
    number_in,
    output_path,
    positive_float,
    positive_int,
    process_count,
    thread_count,
    too_many_workers,
)
from optimizers.common.progress import ProgressMode

__all__ = [
    "DefaultsHelpFormatter",
    "OneLineErrorParser",
    "add_progress_option",
    "check_ga_size",
    "check_ppo_overrides",
    "check_ppo_run",
    "MAX_CLUSTER_WORKERS",
    "int_at_most",
    "max_processes",
    "non_negative_int",
    "number_in",
    "output_path",
    "positive_float",
    "positive_int",
    "ppo_override",
    "process_count",
    "too_many_workers",
    "progress_mode",
    "shown_progress",
    "thread_count",
]


def progress_mode(text: str) -> ProgressMode:
    """``--progress``: ``auto``, ``bar``, ``lines``, ``lines:SECONDS`` or ``none``
    (:class:`optimizers.common.progress.ProgressMode`)."""
    try:
        return ProgressMode.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_progress_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--progress`` to ``parser``: the one definition every long command shares."""
    parser.add_argument(
        "--progress",
        type=progress_mode,
        default="auto",  # argparse passes a string default through ``type`` too
        metavar="{auto,bar,lines[:SECONDS],none}",
        help="how progress shows on stderr (default: %(default)s): auto, a bar on a terminal "
        "and else a plain line every 10 s; bar; lines, or lines:SECONDS for another "
        "interval; none (--quiet, where a command has it, implies none)",
    )


def shown_progress(args: argparse.Namespace) -> ProgressMode:
    """The progress mode of a parsed command line: ``--progress``, or none with ``--quiet``."""
    return ProgressMode("none") if getattr(args, "quiet", False) else args.progress


def check_ga_size(parser: argparse.ArgumentParser, population: int, generations: int) -> None:
    """``--pop`` and ``--gens`` of a GA command against the GA's limits, before any work:
    room for the elites beside the children, and at most ``MAX_POPULATION`` /
    ``MAX_GENERATIONS`` (``optimizers.solvers.ga``). A problem exits through ``parser.error``."""
    from optimizers.solvers.ga import DEFAULT_ELITES, MAX_GENERATIONS, MAX_POPULATION

    if population <= DEFAULT_ELITES:
        parser.error(
            f"--pop must be at least {DEFAULT_ELITES + 1} (the GA carries {DEFAULT_ELITES} "
            f"elites over and needs room for children), got {population}"
        )
    if population > MAX_POPULATION:
        parser.error(f"--pop must be at most {MAX_POPULATION:,}, got {population:,}")
    if generations > MAX_GENERATIONS:
        parser.error(f"--gens must be at most {MAX_GENERATIONS:,}, got {generations:,}")


def ppo_override(text: str) -> tuple[str, object]:
    """``--set KEY=VALUE``: a PPO hyperparameter override as ``(key, value)``
    (:meth:`optimizers.solvers.ppo.settings.PPOSettings.parse_override`)."""
    from optimizers.solvers.ppo.settings import PPOSettings

    try:
        return PPOSettings.parse_override(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def check_ppo_overrides(parser: argparse.ArgumentParser, env_ids, overrides: dict) -> None:
    """The ``--set`` values against each env id's table, checked as the table's own values
    are, and the run they make (:func:`check_ppo_run`), before any training. A problem exits
    through ``parser.error``."""
    from optimizers.solvers.ppo.envs import id_scenario
    from optimizers.solvers.ppo.settings import load_hyperparams

    try:
        for env_id in env_ids:
            settings = load_hyperparams(env_id, **overrides)
            check_ppo_run(parser, env_id, settings, id_scenario(env_id), option="--set")
    except ValueError as exc:
        parser.error(f"--set: {exc}")


def check_ppo_run(parser: argparse.ArgumentParser, env_id: str, settings, scenario, *,
                  option: str) -> None:  # fmt: skip
    """What ``settings`` ask of a run on ``env_id`` and ``scenario``, checked as
    :func:`optimizers.solvers.ppo.train` checks it (layout replay, the demonstrations file
    and its every entry), before any training. A problem exits through ``parser.error``
    naming ``option``."""
    from optimizers.solvers.ppo.demonstrations import check_demonstrations
    from optimizers.solvers.ppo.envs import check_layout_replay

    try:
        check_layout_replay(env_id, settings)
        check_demonstrations(env_id, settings, scenario)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(f"{option}: {exc}")
