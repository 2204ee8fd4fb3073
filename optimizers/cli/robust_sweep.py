"""``python -m optimizers.cli.robust_sweep``: RealAIGym's six robustness criteria for plans and
``mpc`` on a scenario's physical plant (:func:`ua_env.robustness_sweep`; docs/robustness.md,
"The robustness sweep")::

    python -m optimizers.cli.robust_sweep --scenario paper \\
        --plan "robust receding=21222120202112200201" --plan 22212022101020120121 \\
        --mpc --out runs/sweep-paper

``--scenario`` (a built-in name or a TOML path; with ``--suite ua-bench-v3`` an id of that
suite, and ``--best-known`` adds the suite's best-known plan) runs on the physical plant (``plant =
"physical"`` is set if the file says ``paper``); its ``[uncertainty]`` is not drawn (each
run varies one thing from nominal), but ``mpc``'s identification filter takes its prior
from it: ``--benchmark`` uses the robustness benchmark's scenario (``paper``, +-5 % on every
parameter, 1 mrad and 10 mrad/s of sensor noise; :mod:`ua_env.scenarios.robust_benchmark`).
``--plan [LABEL=]SEQ`` (K PSC digits, repeatable) are open-loop plans; ``--mpc`` adds the
closed-loop ``mpc`` with the setting chosen in docs/robustness.md ("Closed loop: mpc":
identification with 64 members that also tracks the state, margin 5 mm, verify 8 at 2 mm
with the switch backed on them, hysteresis 0.02).
``--criteria`` picks criteria, ``--repeats N`` sets the repeats of every noisy criterion,
``--thin N`` keeps every N-th level of the criteria with more than 10 (a cheaper sweep:
``mpc`` replans at every interval of every run), ``--seed`` the noise streams' seed
(default the evaluation seed, 2**31).

Written to ``--out``: ``result.json`` (every plan's sweep: levels, success rates, scores,
and the command and the machine load), ``sweep.csv`` (one row per plan, criterion,
parameter and level) and the figures ``sweep-<criterion>.png`` and ``sweep-summary.png``
(unless ``--no-figures``). A folder holding a finished sweep (``result.json``) is refused
without ``--force``. Bad input: one line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import shlex
import sys
import time

from optimizers.cli.args import DefaultsHelpFormatter, OneLineErrorParser, output_path, positive_int
from optimizers.cli.run_options import claim_out, write_errors_exit_2
from optimizers.solvers.mpc.settings import ROBUST_SETTING
from ua_env.io.atomic import atomic_write_text
from ua_env.physics.model import compile_model
from ua_env.rollouts.robustness import EVALUATION_SEED
from ua_env.rollouts.robustness_sweep import (
    CRITERIA,
    DEFAULT_REPEATS,
    default_levels,
    robustness_sweep,
)
from ua_env.rollouts.simulate import validate_sequence
from ua_env.scenarios.scenario import ScenarioError, load_scenario

__all__ = ["MPC_SETTING", "build_parser", "main", "parse_plan"]

#: The mpc setting that ``--mpc`` runs: :data:`optimizers.solvers.mpc.settings.ROBUST_SETTING`.
MPC_SETTING = ROBUST_SETTING
_OUTPUTS = ("result.json", "sweep.csv")


def parse_plan(text: str) -> tuple[str, list[int]]:
    """``LABEL=SEQ`` or ``SEQ`` (PSC digits) -> (label, sequence); the label defaults to SEQ."""
    label, _, digits = text.rpartition("=")
    digits = digits.strip()
    if not digits.isdigit():
        raise argparse.ArgumentTypeError(f"expected [LABEL=]PSC digits, got {text!r}")
    return (label.strip() or digits), [int(c) for c in digits]


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="robust_sweep",
        description="RealAIGym's six robustness criteria on a scenario's physical plant.",
        formatter_class=DefaultsHelpFormatter,
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--scenario", help="a built-in scenario or a TOML file")
    where.add_argument("--benchmark", action="store_true",
                       help="the robustness benchmark's scenario (paper, +-5 %%, sensor noise)")
    parser.add_argument("--suite", help="read --scenario from this suite (ua-bench-v3, a "
                        "suite TOML): the scenario of that id")
    parser.add_argument("--best-known", action="store_true",
                        help="with --suite: also sweep the suite's best-known plan")
    parser.add_argument("--plan", type=parse_plan, action="append", default=[],
                        metavar="[LABEL=]SEQ", help="an open-loop plan (repeatable)")  # fmt: skip
    parser.add_argument("--mpc", action="store_true", help="also sweep mpc (closed loop)")
    parser.add_argument("--criteria", nargs="+", choices=CRITERIA, default=list(CRITERIA))
    parser.add_argument("--repeats", type=positive_int, default=None,
                        help="repeats of every noisy criterion (default: "
                             + ", ".join(f"{k} {v}" for k, v in DEFAULT_REPEATS.items()) + ")")
    parser.add_argument("--thin", type=positive_int, default=1,
                        help="keep every THIN-th default level of each criterion with more "
                             "than 10 levels (a coarser, cheaper sweep: for mpc)")
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED,
                        help="the noise streams' seed (evaluation seeds: [2**31, 2**32))")
    parser.add_argument("--out", type=output_path, required=True, help="output folder")
    parser.add_argument("--force", action="store_true", help="replace a finished sweep in --out")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no summary on stdout")
    return parser


def _scenario(parser, args):
    if args.benchmark:
        from ua_env.scenarios.robust_benchmark import benchmark_scenario

        return benchmark_scenario()
    if args.suite is not None:
        from optimizers.benchmark.suite import load_suite

        try:
            entry = load_suite(args.suite)[args.scenario]
        except (KeyError, ValueError, FileNotFoundError, OSError) as exc:
            parser.error(f"--suite {args.suite!r}: {str(exc).strip(chr(34) + chr(39))}")
        if args.best_known:
            if entry.best_known is None:
                parser.error(f"--best-known: suite {args.suite!r} has no best-known plan "
                             f"of {args.scenario!r}")  # fmt: skip
            args.plan.insert(0, ("best known", [int(g) for g in entry.best_known.sequence]))
        scenario = entry.scenario
    else:
        if args.best_known:
            parser.error("--best-known needs --suite")
        try:
            scenario = load_scenario(args.scenario)
        except (ScenarioError, FileNotFoundError, OSError) as exc:
            parser.error(f"--scenario: {exc}")
    return scenario if scenario.plant_spec.is_physical else scenario.with_plant("physical")


def _mpc_policy(scenario):
    from optimizers.solvers.mpc.batch import MPCBatchPolicy
    from optimizers.solvers.mpc.solver import MPCPolicy, MPCSettings

    return MPCBatchPolicy(scenario, MPCPolicy(MPCSettings(**MPC_SETTING)))


def _csv(results) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, ["plan", "criterion", "group", "level", "repeats",
                                     "successes", "passed"], lineterminator="\n")  # fmt: skip
    writer.writeheader()
    for label, result in results.items():
        for row in result.rows():
            writer.writerow({"plan": label, **row})
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.suite is not None and args.benchmark:
        parser.error("--suite needs --scenario ID, not --benchmark")
    scenario = _scenario(parser, args)
    if not args.plan and not args.mpc:
        parser.error("nothing to sweep: give --plan [LABEL=]SEQ, --best-known or --mpc")
    labels = [label for label, _ in args.plan] + (["mpc"] if args.mpc else [])
    if len(set(labels)) < len(labels):
        parser.error(f"two plans share a label: {labels}")
    if not 0 <= args.seed < 2**63:
        parser.error(f"--seed must lie in [0, 2**63), got {args.seed}")
    pscs = compile_model(scenario).psc_controlled.shape[0]
    for label, sequence in args.plan:
        try:
            validate_sequence(sequence, scenario.n_intervals, pscs, name=f"--plan {label!r}")
        except (TypeError, ValueError) as exc:
            parser.error(str(exc))
    repeats = None if args.repeats is None else {
        name: (args.repeats if DEFAULT_REPEATS[name] > 1 else 1) for name in CRITERIA}
    if (args.out / "result.json").exists() and not args.force:  # no --resume here
        parser.error(f"--out {str(args.out)!r} holds a finished sweep (result.json): pass "
                     "--force to replace it, or choose another folder")  # fmt: skip
    levels = {name: grid[:: args.thin] if grid.size > 10 else grid
              for name, grid in default_levels(scenario).items()}  # fmt: skip
    args.resume, args.out_named = False, True
    claim_out(parser, args, _OUTPUTS)
    plans = {label: sequence for label, sequence in args.plan}
    if args.mpc:
        plans["mpc"] = _mpc_policy(scenario)
    results, seconds = {}, {}
    for label, plan in plans.items():
        began = time.perf_counter()
        results[label] = robustness_sweep(plan, scenario, criteria=args.criteria, levels=levels,
                                          repeats=repeats, seed=args.seed)  # fmt: skip
        seconds[label] = time.perf_counter() - began
        if not args.quiet:
            print(f"{label}: {results[label].summary()}", flush=True)
    record = {
        "command": "python -m optimizers.cli.robust_sweep " + shlex.join(
            sys.argv[1:] if argv is None else argv),
        "load_average": list(os.getloadavg()),
        "scenario": scenario.name,
        "plans": {label: ("closed loop: mpc " + json.dumps(MPC_SETTING)) if label == "mpc"
                  else "".join(map(str, plan)) for label, plan in plans.items()},
        "seconds": seconds,
        "sweeps": {label: r.to_dict() for label, r in results.items()},
    }  # fmt: skip
    with write_errors_exit_2(parser.prog, args.out):
        atomic_write_text(args.out / "sweep.csv", _csv(results))
        if not args.no_figures:
            from optimizers.benchmark.palette import board_palette
            from ua_env.viz.sweep_figures import write_sweep_figures

            palette = board_palette(results)  # mpc in its board colour
            record["figures"] = [p.name for p in write_sweep_figures(results, args.out, palette)]
        atomic_write_text(args.out / "result.json", json.dumps(record, indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

