"""Why ``mpc`` stops off the goal under velocity noise: one run per level, logged interval
by interval (docs/robustness.md, "Measured: mpc against the open-loop plans").

    PYTHONPATH=$PWD python benchmarks/probe_mpc_noise.py [--levels 0.05 0.1 0.2]
        [--repeat 0] [--seed 2147483648] [--set track_state=true ...] [--quiet]
        [--criterion velocity_noise] [--sweep CRITERION ... [--thin 4] [--offset 0]
        [--repeats 3]]
    PYTHONPATH=$PWD python benchmarks/probe_mpc_noise.py --entry ENTRY --seed 12345
        [--sweep CRITERION ...] [--between] [--grid CRITERION=L1,L2,...] [--plan SEQ ...]
        [--mpc-seed 0] [--set ...] [--diagnose]

Each run is the one of :func:`ua_env.robustness_sweep`'s ``velocity_noise`` criterion (or
with ``--criterion torque_response`` that one: sample-and-hold, the motors' response k the
level) at that level and repeat (the benchmark's scenario, the nominal arm, the noise stream of draw
``--repeat`` of ``--seed``): ``mpc`` with ``MPC_SETTING`` (``--set FIELD=VALUE`` replaces
a field of it) on the scalar engine's stepper. Printed per interval: the PSC applied and
whether the replanner switched away from the shifted plan; the error of the state it
planned from against the true state (angles [mrad], rates [rad/s], the largest joint);
the final error [rad] the replanner predicted for the kept (shifted) plan and for the
plan it applied, each from the state it planned from, and the final error the applied
plan gives from the true state (noise-free, the nominal arm: the run's own arm); with
identification, the identified arm's largest relative parameter error (the true arm is
the nominal one). Then the run's true final error.

``--sweep CRITERION ...``: instead, those criteria of :func:`ua_env.robustness_sweep`
for that ``mpc`` on the grid of ``python -m optimizers.cli.robust_sweep --benchmark
--thin THIN --repeats REPEATS`` with the noise streams of ``--seed``: a check of a
setting on a validation seed before it becomes ``MPC_SETTING``; ``--offset O`` takes
every THIN-th level from the O-th, levels between the sweep's, the validation for criteria
whose runs draw no noise (torque response, delay), which no seed changes. Printed: the summary
and the success rate per level.

``--entry ENTRY``: instead, the entry's scenario and grid on the sweep track ``--suite``
(``ua-robust-v2``, or ``ua-robust-v3``: ten repeats of a noisy level)
(all six criteria unless ``--sweep``), with the noise streams of ``--seed`` (a validation
seed, not the track's) and, with ``--between``, levels between the track's for the
criteria without noise (:data:`BETWEEN`), with ``--grid`` the levels given;
``mpc`` seeded ``--mpc-seed`` as the track's job
of that seed. Printed: each ``--plan``'s and the entry's best-known plan's open-loop
scores, then mpc's, and per mpc run: success, outcome, final error, the intervals at which
the plan it played differs from its first plan and those at which the guard fired
(docs/robustness.md, "Where mpc lost to the open-loop plans"); with ``--diagnose``, for
each run that missed, what the plan applied at each interval was predicted to give
(:class:`TracedPolicy`); with ``--every-rest L`` too, at a run's first replanning that the
lost rescue searched (at most L intervals left), how many of all P^L rests from there reach
the goal on the replanner's model (docs/robustness.md, "A rescue when the goal is lost").
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
import time

import numpy as np

from optimizers.cli.robust_sweep import MPC_SETTING
from optimizers.solvers.mpc.batch import MPCBatchPolicy
from optimizers.solvers.mpc.estimation import arm_parameters
from optimizers.solvers.mpc.prediction import predict_rests, prediction_memory
from optimizers.solvers.mpc.solver import MPCPolicy, MPCSettings
from ua_env import advance_states
from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import take_rows
from ua_env.physics.outcome import final_errors, reaches_goal
from ua_env.physics.plant import measured_state
from ua_env.rollouts.robustness import EVALUATION_SEED
from ua_env.rollouts.robustness_sweep import (
    CRITERIA,
    DEFAULT_REPEATS,
    criterion_disturbances,
    default_levels,
    robustness_sweep,
)
from ua_env.rollouts.sampling import draw_plants
from ua_env.rollouts.stepper import IntervalStepper
from ua_env.scenarios.robust_benchmark import benchmark_scenario
from ua_env.scenarios.uncertainty import Uncertainty

#: ``--between``: levels between the track's for the criteria whose runs draw no noise.
BETWEEN = {"model": [0.925, 1.075], "torque_response": [0.4, 0.7, 1.3], "delay": [0.01, 0.03]}


#: The most intervals ``--every-rest`` costs every rest of.
MOST_EVERY_REST = 13


class TracedPolicy(MPCPolicy):
    """:class:`MPCPolicy` that also records, per interval, what the plan it applies is
    predicted to give (``trace``: one tuple per interval): the interval, the PSC, whether it
    switched, whether the guard fired, the final error [rad] on the arm the replanner
    predicts on (``!`` a failure), and on the verify members (each from its own state) the
    smallest and largest final error and how many fail or miss the goal. With
    ``every_rest`` = L > 0, ``lost_checked``: (the interval, the rests that reach, all rests)
    at the first lost replanning with at most L intervals left (None before one)."""

    every_rest = 0

    def __call__(self, observation, interval: int) -> int:
        if interval == 0:
            self.trace, self.lost_checked = [], None
        kept = self.plan[interval:].copy()
        psc = super().__call__(observation, interval)
        state, rest = self._last[0], self.plan[interval:]
        pred = predict_rests(self.scenario, state, interval, rest[None, :],
                             models=self.identified, memory=self._memory)  # fmt: skip
        members = (math.nan, math.nan, 0, 0)
        if self.ensemble is not None and self.settings.verify:
            models, starts = self.ensemble.verify_members(self.settings.verify)
            s = len(models.n)
            on = predict_rests(self.scenario, state, interval, np.repeat(rest[None, :], s, 0),
                               models=models, memory=self._memory, starts=starts)  # fmt: skip
            done = on.outcome == 0
            errors = on.final_error[done] if done.any() else np.array([math.nan])
            missed = int(np.sum(done & (on.final_error > self.scenario.goal_tolerance)))
            members = (float(errors.min()), float(errors.max()), int(np.sum(~done)), missed)
        self.trace.append((interval, psc, not np.array_equal(kept, rest), self.guarded[-1],
                           float(pred.final_error[0]), int(pred.outcome[0]), *members))  # fmt: skip
        if (self.lost[-1] and self.lost_checked is None
                and 0 < len(rest) <= self.every_rest):  # fmt: skip
            self.lost_checked = (interval, *self._reaching_rests(state, interval, len(rest)))
        return psc

    def _reaching_rests(self, state, interval: int, length: int) -> tuple[int, int]:
        """How many of all P^length rests from ``state`` complete within the goal tolerance
        on the replanner's model, and how many rests there are."""
        every = np.array(list(itertools.product(range(self.n_controllers), repeat=length)),
                         dtype=np.int64)  # fmt: skip
        reaching = 0
        for first in range(0, len(every), 8192):
            chunk = every[first : first + 8192]
            models = None if self.identified is None else take_rows(
                self.identified, np.zeros(len(chunk), dtype=np.int64))  # one per rest
            pred = predict_rests(self.scenario, state, interval, chunk, models=models,
                                 memory=self._memory)  # fmt: skip
            reaching += int(np.sum(reaches_goal(pred.outcome, pred.final_error,
                                                self.scenario.goal_tolerance)))
        return reaching, len(every)


def print_trace(trace) -> None:
    """The lines of a :class:`TracedPolicy`'s trace."""
    print("      j psc sw guard | predicted error (mean arm) | members: min max failed missed")
    for j, psc, switched, guarded, error, outcome, low, high, failed, missed in trace:
        flags = f"{'s' if switched else ' '}  {'g' if guarded else ' '}"
        print(f"     {j:2d} {psc}  {flags}    | {error:.3f}{'!' if outcome else ' '} | "
              f"{low:.3f} {high:.3f} {failed} {missed}")  # fmt: skip


class LoggedBatchPolicy(MPCBatchPolicy):
    """:class:`MPCBatchPolicy` that keeps every criterion's controllers (``log``: one dict
    row -> controller per criterion swept, in order)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.log: list[dict] = []

    def __call__(self, observations, measured, interval: int, rows=None):
        if interval == 0 and self.controllers:
            self.log.append(self.controllers)
        return super().__call__(observations, measured, interval, rows)


def entry_sweep(args, settings: MPCSettings) -> None:
    """The ``--entry`` mode (see the module docstring)."""
    from optimizers.benchmark.suite import load_suite

    entry = load_suite(args.suite)[args.entry]
    spec = entry.sweep
    pscs = entry.scenario.n_pscs
    if pscs**args.every_rest > 3**MOST_EVERY_REST:
        print(f"probe_mpc_noise.py: error: --every-rest {args.every_rest} would cost "
              f"{pscs}^{args.every_rest} rests on {args.entry}; at most {3**MOST_EVERY_REST}",
              file=sys.stderr)
        raise SystemExit(2)
    criteria = args.sweep or list(spec.criteria)
    levels = {c: BETWEEN[c] if args.between and c in BETWEEN else spec.levels[c]
              for c in criteria}  # fmt: skip
    levels.update({c: grid for c, grid in args.grid if c in levels})
    repeats = {c: spec.repeats[c] for c in criteria}
    plans = list(args.plan)
    if entry.best_known is not None:
        plans.append("".join(map(str, entry.best_known.sequence)))
    for plan in plans:
        sweep = robustness_sweep([int(g) for g in plan], entry.scenario, criteria=criteria,
                                 levels=levels, repeats=repeats, seed=args.seed)  # fmt: skip
        print(f"open loop {plan}: {sweep.score:.3f} " + " ".join(
            f"{k}={v:.2f}" for k, v in sweep.scores.items()))  # fmt: skip
    controller = (TracedPolicy if args.diagnose else MPCPolicy)(settings, seed=args.mpc_seed)
    if args.diagnose:
        controller.every_rest = args.every_rest
    policy = LoggedBatchPolicy(entry.scenario, controller)
    began = time.perf_counter()
    sweep = robustness_sweep(policy, entry.scenario, criteria=criteria, levels=levels,
                             repeats=repeats, seed=args.seed)  # fmt: skip
    policy.log.append(policy.controllers)
    print(f"mpc: {sweep.score:.3f} " + " ".join(f"{k}={v:.2f}" for k, v in sweep.scores.items())
          + f" ({time.perf_counter() - began:.0f} s, seed {args.seed}, first plan "
          f"{''.join(map(str, policy.policy.first_plan))})")  # fmt: skip
    for (name, c), controllers in zip(sweep.criteria.items(), policy.log, strict=True):
        print(f"  {name}: successes per level {c.success.sum(axis=2).tolist()}")
        groups, count, reps = c.success.shape
        for g in range(groups):
            for lv in range(count):
                for r in range(reps):
                    ctl = controllers[(g * count + lv) * reps + r]
                    differs = np.flatnonzero(ctl.plan != ctl.first_plan).tolist()
                    guard = np.flatnonzero(ctl.guarded).tolist()
                    lost = np.flatnonzero(ctl.lost).tolist()
                    again = [] if ctl.ensemble is None else ctl.ensemble.reforecasts
                    told = ""
                    if ctl.delays is not None:  # identify_delay: the one in use at the end
                        sample_hold, steps = ctl.delays.in_use
                        told = f", controller {'held' if sample_hold else 'continuous'} {steps}"
                    print(f"    {c.groups[g]} {c.levels[lv]:g} repeat {r}: "
                          f"{'reached' if c.success[g, lv, r] else 'missed '} outcome "
                          f"{c.outcome[g, lv, r]} error {c.final_error[g, lv, r]:.3f} rad, "
                          f"differs at {differs}, guard at {guard}, lost at {lost}, "
                          f"forecast again at {again}{told}")  # fmt: skip
                    if args.diagnose and not c.success[g, lv, r]:
                        print_trace(ctl.trace)
                        if ctl.lost_checked is not None:
                            j, reaching, every = ctl.lost_checked
                            print(f"      every rest from interval {j}: {reaching} of {every} "
                                  "reach the goal on the replanner's model")


def parse_field(text: str) -> tuple[str, object]:
    """``FIELD=VALUE`` -> (field, int, float or bool value)."""
    name, _, value = text.partition("=")
    if value.lower() in ("true", "false"):
        return name, value.lower() == "true"
    return name, float(value) if "." in value or "e" in value else int(value)


def parse_grid(text: str) -> tuple[str, list[float]]:
    """``CRITERION=L1,L2,...`` -> (criterion, levels)."""
    name, _, levels = text.partition("=")
    if name not in CRITERIA or not levels:
        raise argparse.ArgumentTypeError(f"--grid wants CRITERION=L1,L2,... with a criterion "
                                         f"of {', '.join(CRITERIA)}, got {text!r}")
    return name, [float(v) for v in levels.split(",")]


def run(scenario, level: float, repeat: int, seed: int, settings: MPCSettings, quiet=False,
        criterion: str = "velocity_noise"):
    """One run of ``criterion`` (``velocity_noise`` or ``torque_response``) at ``level``;
    returns its true final error [rad] and whether it completed."""
    noise_seed = draw_plants(scenario, repeat + 1, seed, uncertainty=Uncertainty())[repeat]
    varied = criterion_disturbances(criterion, level)
    disturbances = dataclasses.replace(scenario.disturbances, **varied,
                                       seed=noise_seed.disturbances.seed)  # fmt: skip
    model = compile_model(scenario, disturbances=disturbances)
    # The run's own plant without its sensor noise, and its controller memory (the motors'
    # last torques under a torque response), for the applied plan played from the truth.
    plant = dataclasses.replace(scenario, disturbances=dataclasses.replace(
        disturbances, q_noise=0.0, qd_noise=0.0))  # fmt: skip
    plant_memory = None
    stepper = IntervalStepper(model)
    stepper.reset()
    policy = MPCPolicy(settings)
    policy.reset(scenario)
    n, nominal = scenario.n_joints, arm_parameters(scenario.arm)
    if not quiet:
        print(f"{criterion} {level:g}, repeat {repeat}")
        print("  j psc switch | planned-from error: q [mrad] qd [rad/s] | predicted final error: "
              "kept, applied | applied from the true state | parameter error")  # fmt: skip
    for j in range(scenario.n_intervals):
        true = stepper.state.copy()
        measured = measured_state(true, j * model.steps_per_interval, model.q_noise,
                                  model.qd_noise, model.noise_seed)  # fmt: skip
        kept = policy.plan[j:].copy()
        psc = policy(measured, j)
        planned_from = policy._last[0]
        applied = policy.plan[j:]
        models = policy.identified
        rows = np.array([kept, applied])
        pred = predict_rests(scenario, planned_from, j, rows,
                             models=None if models is None else take_rows(models, [0, 0]),
                             memory=policy._memory)  # fmt: skip
        truth = predict_rests(plant, true, j, applied[None, :], memory=plant_memory)
        error = planned_from - true
        parameters = ""
        if policy.ensemble is not None and policy.identified is not None:
            relative = np.abs(policy.ensemble.mean_parameters() / nominal - 1.0)
            parameters = f"{100 * relative.max():.1f} %"
        if not quiet:
            print(f"  {j:2d} {psc} {'yes' if not np.array_equal(kept, applied) else '   '} | "
                  f"{1e3 * np.abs(error[:n]).max():7.2f} {np.abs(error[n:]).max():6.3f} | "
                  f"{pred.final_error[0]:.3f}{'' if pred.outcome[0] == 0 else '!'} "
                  f"{pred.final_error[1]:.3f}{'' if pred.outcome[1] == 0 else '!'} | "
                  f"{truth.final_error[0]:.3f}{'' if truth.outcome[0] == 0 else '!'} | "
                  f"{parameters}")  # fmt: skip
        status = stepper.step(j, psc)[0]
        plant_memory = advance_states(plant, true[None, :], j, psc, memory=prediction_memory(
            plant, true, plant_memory, 1)).memory  # fmt: skip
        if status != 0:
            break
    final = float(final_errors(stepper.state[None, :], scenario.goal, n)[0])
    if not quiet:
        print(f"  final error {final:.3f} rad, outcome {status}, plan "
              f"{''.join(map(str, policy.plan))}")  # fmt: skip
    return final, status == 0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    parser.add_argument("--repeat", type=int, nargs="+", default=[0])
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED)
    parser.add_argument("--set", type=parse_field, action="append", default=[],
                        metavar="FIELD=VALUE")  # fmt: skip
    parser.add_argument("--quiet", action="store_true", help="only the final errors")
    parser.add_argument("--sweep", nargs="+", choices=CRITERIA, help="sweep these instead")
    parser.add_argument("--criterion", choices=["velocity_noise", "torque_response"],
                        default="velocity_noise", help="the criterion of the logged runs")
    parser.add_argument("--thin", type=int, default=4)
    parser.add_argument("--offset", type=int, default=0, metavar="O",
                        help="with --sweep: every THIN-th level from the O-th (O > 0: levels "
                             "between the sweep's, for the criteria without noise)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--entry", help="an entry of --suite: sweep mpc on the track's grid")
    parser.add_argument("--suite", choices=["ua-robust-v2", "ua-robust-v3"],
                        default="ua-robust-v2", help="with --entry: the sweep track")
    parser.add_argument("--between", action="store_true",
                        help="with --entry: levels between the track's (no-noise criteria)")
    parser.add_argument("--plan", action="append", default=[], metavar="SEQ",
                        help="with --entry: an open-loop plan swept beside mpc")
    parser.add_argument("--mpc-seed", type=int, default=0)
    parser.add_argument("--grid", type=parse_grid, action="append", default=[],
                        metavar="CRITERION=L1,L2,...",
                        help="with --entry: these levels of that criterion instead")  # fmt: skip
    parser.add_argument("--diagnose", action="store_true",
                        help="with --entry: per missed run, what the applied plan is "
                             "predicted to give at each interval")  # fmt: skip
    parser.add_argument("--every-rest", type=int, default=0, metavar="L",
                        help="with --diagnose: at a run's first lost replanning with at most "
                             "L intervals left, cost all P^L rests (0: never)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.every_rest and not (args.diagnose and 0 < args.every_rest <= MOST_EVERY_REST):
        parser.error(f"--every-rest needs --diagnose and must be in 1 .. {MOST_EVERY_REST} "
                     f"(3^{MOST_EVERY_REST} = {3**MOST_EVERY_REST} rests for three PSCs)")
    settings = MPCSettings(**{**MPC_SETTING, **dict(args.set)})
    if args.entry:
        print(f"mpc {settings}")
        entry_sweep(args, settings)
        return
    scenario = benchmark_scenario()
    print(f"mpc {settings}")
    if args.sweep:
        levels = {name: grid[args.offset :: args.thin] if grid.size > 10 else grid
                  for name, grid in default_levels(scenario).items()}  # fmt: skip
        repeats = {name: args.repeats if DEFAULT_REPEATS[name] > 1 else 1 for name in CRITERIA}
        policy = MPCBatchPolicy(scenario, MPCPolicy(settings))
        began = time.perf_counter()
        sweep = robustness_sweep(policy, scenario, criteria=args.sweep, levels=levels,
                                 repeats=repeats, seed=args.seed)  # fmt: skip
        print(f"{sweep.summary()}\n{time.perf_counter() - began:.0f} s, seed {args.seed}")
        for name, c in sweep.criteria.items():
            rates = ", ".join(f"{lv:g}: {r:.2f}" for lv, r in zip(c.levels, c.success_rate,
                                                                   strict=True))  # fmt: skip
            print(f"  {name} success per level: {rates}")
        return
    for level in args.levels:
        for repeat in args.repeat:
            final, completed = run(scenario, level, repeat, args.seed, settings, args.quiet,
                                   args.criterion)  # fmt: skip
            if args.quiet:
                print(f"{args.criterion} {level:g} repeat {repeat}: final error {final:.3f} rad, "
                      f"{'completed' if completed else 'failed'}")  # fmt: skip


if __name__ == "__main__":
    main()
