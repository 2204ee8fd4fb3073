"""RealAIGym's six robustness criteria on the physical plant: :func:`robustness_sweep`
(docs/robustness.md, "The robustness sweep").

RealAIGym's robustness leaderboard (the double pendulum's acrobot and pendubot) scores a
controller on six criteria, each swept over a grid of levels with everything else
nominal. Here they act on the physical plant of a scenario:

* ``model``: one of the true arm's 4 n parameters alone (each link's mass, length, centre
  of mass, inertia), times 0.75 .. 1.25; 1 repeat;
* ``velocity_noise``: ``qd_noise`` [rad/s], the noise on the measured rates; 5 repeats;
* ``torque_noise``: ``torque_noise`` [N m], each motor's torque error; 5 repeats;
* ``torque_response``: ``torque_response`` k, 0.1 .. 2.0, with sample-and-hold; 1 repeat;
* ``delay``: ``delay``, 0 .. 40 ms in whole time steps, with sample-and-hold; 1 repeat;
* ``perturbation``: ``pulse_amplitude`` [N m] of one Gaussian torque pulse per joint
  (``pulse_width`` 50 ms) at a drawn time; 5 repeats.

A run *succeeds* when it reaches the goal with no failure (``reached_goal``: completed
within the scenario's ``goal_tolerance``). A level is *passed* when more than half of its
repeats succeed; a criterion's score is the fraction of its levels passed (for ``model``
of its (parameter, factor) cases, as RealAIGym counts every parameter's every value); the
overall score is the mean of the criteria's scores.

Seeds. The noise criteria and the pulses draw from a noise stream per run
(:attr:`~ua_env.physics.model.Disturbances.seed`): repeat r of every level and every
criterion takes the noise seed of draw r of ``sample_models(scenario, repeats, seed)``
(common random numbers: two levels differ in the level only). The default seed is
:data:`~ua_env.rollouts.robustness.EVALUATION_SEED`, of the range reserved for
evaluation, never a solver's training seed.

An open-loop plan (K PSC indices) plays all rows of a criterion in one
:func:`ua_env.simulate_batch` call on per-row models. A closed-loop policy (the protocol
of :func:`ua_env.evaluate_robustness`) is played run by run on the compiled step of the
scalar engines (:class:`~ua_env.rollouts.stepper.IntervalStepper`, whose workspace keeps
the digital controller's memory from one interval to the next), all rows of a criterion
advancing one interval per policy call.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ua_env.io.checks import check_int
from ua_env.io.cost import check_job_cost
from ua_env.physics.model import compile_model, make_workspace
from ua_env.physics.model_batch import stack_models
from ua_env.physics.observation import observation_bounds
from ua_env.physics.outcome import Outcome, final_errors, reaches_goal
from ua_env.physics.plant import measured_state
from ua_env.rollouts.batch import simulate_batch
from ua_env.rollouts.robustness import EVALUATION_SEED, ask_policy, policy_observations
from ua_env.rollouts.sampling import draw_plants
from ua_env.rollouts.simulate import validate_sequence
from ua_env.rollouts.stepper import IntervalStepper
from ua_env.scenarios.parts import Arm
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "CRITERIA",
    "DEFAULT_REPEATS",
    "MODEL_PARAMETERS",
    "UNITS",
    "CriterionResult",
    "SweepResult",
    "criterion_disturbances",
    "criterion_groups",
    "default_levels",
    "robustness_sweep",
]

#: The six criteria, in the order of RealAIGym's leaderboard.
CRITERIA = (
    "model",
    "velocity_noise",
    "torque_noise",
    "torque_response",
    "delay",
    "perturbation",
)
#: What a level of each criterion is.
UNITS = {
    "model": "factor on one parameter",
    "velocity_noise": "rad/s",
    "torque_noise": "N m",
    "torque_response": "k",
    "delay": "s",
    "perturbation": "N m",
}
#: Repeats per level: one where a run is deterministic, a handful where it draws noise.
DEFAULT_REPEATS = {
    "model": 1,
    "velocity_noise": 5,
    "torque_noise": 5,
    "torque_response": 1,
    "delay": 1,
    "perturbation": 5,
}
#: The arm's quantities the ``model`` criterion varies, one link at a time.
MODEL_PARAMETERS = ("masses", "lengths", "com", "inertias")
#: The widest delay swept [s] and the perturbation pulses' width [s].
MAX_DELAY = 0.04
PULSE_WIDTH = 0.05


def criterion_groups(name: str, n_joints: int) -> tuple[str, ...]:
    """What varies besides the level in criterion ``name`` of an ``n_joints`` arm: each of the
    ``model`` criterion's parameters alone (``"masses[0]"``, ...), nothing (``""``) for the
    others. A criterion runs groups x levels x repeats."""
    if name != "model":
        return ("",)
    return tuple(f"{q}[{j}]" for q in MODEL_PARAMETERS for j in range(n_joints))


def default_levels(scenario: Scenario | str | Path) -> dict[str, np.ndarray]:
    """The levels each criterion sweeps by default on ``scenario`` (its time step sets
    the delays: every whole number of steps from 0 to 40 ms)."""
    scenario = load_scenario(scenario)
    h = scenario.time_step
    return {
        "model": np.linspace(0.75, 1.25, 21),
        "velocity_noise": np.linspace(0.0, 1.0, 21),
        "torque_noise": np.linspace(0.0, 0.1, 21),
        "torque_response": np.round(np.arange(1, 21) * 0.1, 12),
        "delay": np.arange(int(math.floor(MAX_DELAY / h + 1e-9)) + 1) * h,
        "perturbation": np.linspace(0.0, 0.05, 21),
    }


@dataclass(frozen=True)
class CriterionResult:
    """One criterion's runs.

    Attributes:
        name: the criterion (one of :data:`CRITERIA`).
        levels: (L,) its levels (:data:`UNITS` says what they are).
        groups: what else varies: the ``model`` criterion's parameters (``"masses[0]"``,
            ...), ``("",)`` for the others.
        success: (G, L, R) bool: run r at level l of group g reached the goal with no
            failure.
        outcome: (G, L, R) the runs' :class:`~ua_env.physics.outcome.Outcome` values.
        final_error: (G, L, R) max_i |q_i - q_goal,i| at the last state [rad].
    """

    name: str
    levels: np.ndarray
    groups: tuple[str, ...]
    success: np.ndarray
    outcome: np.ndarray
    final_error: np.ndarray

    @property
    def repeats(self) -> int:
        return int(self.success.shape[2])

    @property
    def passed(self) -> np.ndarray:
        """(G, L) bool: more than half of the repeats succeeded."""
        return self.success.mean(axis=2) > 0.5

    @property
    def success_rate(self) -> np.ndarray:
        """(L,) the fraction of runs (every group, every repeat) that succeeded per level."""
        return self.success.mean(axis=(0, 2))

    @property
    def score(self) -> float:
        """The fraction of (group, level) cases passed."""
        return float(self.passed.mean())

    def to_dict(self) -> dict[str, Any]:
        return {
            "criterion": self.name,
            "unit": UNITS[self.name],
            "levels": [float(v) for v in self.levels],
            "groups": list(self.groups),
            "repeats": self.repeats,
            "success_rate": [float(v) for v in self.success_rate],
            "passed": self.passed.tolist(),
            "score": self.score,
        }


@dataclass(frozen=True)
class SweepResult:
    """What :func:`robustness_sweep` returns: one :class:`CriterionResult` per criterion run.

    Attributes:
        scenario: the nominal scenario's name.
        mode: ``"open-loop"`` or ``"closed-loop"``.
        seed: the noise streams' seed.
        criteria: criterion name -> its result, in :data:`CRITERIA` order.
        goal_tolerance: the scenario's [rad].
    """

    scenario: str
    mode: str
    seed: int
    criteria: dict[str, CriterionResult]
    goal_tolerance: float

    @property
    def scores(self) -> dict[str, float]:
        return {name: c.score for name, c in self.criteria.items()}

    @property
    def score(self) -> float:
        """The mean of the criteria's scores."""
        return float(np.mean(list(self.scores.values())))

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "mode": self.mode,
            "seed": self.seed,
            "goal_tolerance": self.goal_tolerance,
            "score": self.score,
            "scores": self.scores,
            "criteria": {name: c.to_dict() for name, c in self.criteria.items()},
        }

    def rows(self) -> list[dict[str, Any]]:
        """One row per (criterion, group, level): for a CSV table."""
        out = []
        for name, c in self.criteria.items():
            for g, group in enumerate(c.groups):
                for i, level in enumerate(c.levels):
                    out.append({
                        "criterion": name, "group": group, "level": float(level),
                        "repeats": c.repeats, "successes": int(c.success[g, i].sum()),
                        "passed": bool(c.passed[g, i]),
                    })  # fmt: skip
        return out

    def summary(self) -> str:
        lines = [f"robustness sweep of {self.scenario} ({self.mode}, seed {self.seed}): "
                 f"score {self.score:.3f}"]  # fmt: skip
        for name, c in self.criteria.items():
            cases = c.passed.size
            lines.append(f"  {name:<16} {c.score:.3f} ({int(c.passed.sum())}/{cases} passed, "
                         f"{c.repeats} repeat{'s' if c.repeats > 1 else ''})")  # fmt: skip
        return "\n".join(lines)


def _varied_arm(arm: Arm, quantity: str, link: int, factor: float) -> Arm:
    """``arm`` with link ``link``'s ``quantity`` times ``factor`` (a centre of mass kept on
    its link, as :func:`ua_env.sample_models` keeps it)."""
    values = list(getattr(arm, quantity))
    values[link] *= factor
    varied = dataclasses.replace(arm, **{quantity: tuple(values)})
    com = tuple(min(max(c, 0.0), length) for c, length in zip(varied.com, varied.lengths,
                                                               strict=True))  # fmt: skip
    return dataclasses.replace(varied, com=com)


def criterion_disturbances(name: str, level: float) -> dict:
    """The :class:`~ua_env.physics.disturbances.Disturbances` fields that criterion ``name``
    (any but ``model``, which varies the arm) sets at ``level``, beside the run's noise
    seed."""
    if name == "velocity_noise":
        return {"qd_noise": level}
    if name == "torque_noise":
        return {"torque_noise": level}
    if name == "torque_response":
        return {"sample_hold": True, "torque_response": level}
    if name == "delay":
        return {"sample_hold": True, "delay": level}
    if name == "perturbation":
        return {"pulse_count": 1, "pulse_amplitude": level, "pulse_width": PULSE_WIDTH}
    raise ValueError(f"no disturbances for criterion {name!r}")


def _cases(scenario: Scenario, name: str, levels, groups, noise_seeds):
    """The (true plant or None, Disturbances) of every run of criterion ``name``, in
    (group, level, repeat) order."""
    base = scenario.disturbances
    cases = []
    for group in groups:
        for level in levels:
            for seed in noise_seeds:
                plant, fields = None, {"seed": seed}
                if name == "model":
                    quantity, link = group.rstrip("]").split("[")
                    plant = dataclasses.replace(
                        scenario, arm=_varied_arm(scenario.arm, quantity, int(link), level))
                else:
                    fields.update(criterion_disturbances(name, level))
                cases.append((plant, dataclasses.replace(base, **fields)))
    return cases


def _play_plan(scenario: Scenario, models, sequence: np.ndarray):
    """Play ``sequence`` on every model: one :func:`simulate_batch` call per pulse count
    (a batch's rows share the shape of their pulse arrays; pulses of zero amplitude are
    none, so the perturbation criterion's level 0 has its own call)."""
    outcome = np.zeros(len(models), dtype=np.int64)
    final = np.zeros((len(models), 2 * scenario.n_joints))
    counts = np.array([m.pulse_time.shape[0] for m in models])
    for count in np.unique(counts):
        rows = np.flatnonzero(counts == count)
        result = simulate_batch(stack_models([models[b] for b in rows]), sequence[None, :])
        outcome[rows], final[rows] = result.outcome, result.final_state
    return outcome, final


def _play_policy(scenario: Scenario, models, policy):
    """Play ``policy`` on every model, one interval of all running rows per call: on the
    scalar engines' compiled step, whose workspace carries the controller's memory."""
    nominal = compile_model(scenario)
    ws = make_workspace(nominal)
    bounds = observation_bounds(scenario, nominal)
    steppers = [IntervalStepper(m) for m in models]
    status = np.zeros(len(models), dtype=np.int64)
    running = np.arange(len(models))
    for interval in range(nominal.n_intervals):
        if running.size == 0:
            break
        step = interval * nominal.steps_per_interval
        measured = np.array([
            measured_state(steppers[b].state, step, models[b].q_noise, models[b].qd_noise,
                           models[b].noise_seed)
            for b in running
        ]).reshape(running.size, 2 * nominal.n)  # fmt: skip
        observations = policy_observations(nominal, ws, step, measured, bounds)
        pscs = ask_policy(policy, observations, measured, interval, running)
        for b, psc in zip(running, pscs, strict=True):
            status[b] = steppers[b].step(interval, int(psc))[0]
        running = running[status[running] == Outcome.COMPLETED]
    return status, np.array([s.state for s in steppers])


def check_levels(name: str, values) -> np.ndarray:
    """The levels ``values`` of criterion ``name`` as a float array, or a one-line
    ``ValueError``: non-empty and finite, > 0 for ``model`` and ``torque_response``, >= 0
    for the others (what :func:`robustness_sweep` accepts; a suite's sweep grid is checked
    with it too)."""
    levels = np.asarray(values, dtype=np.float64).reshape(-1)
    if levels.size == 0 or not np.all(np.isfinite(levels)):
        raise ValueError(f"levels[{name!r}] must be a non-empty list of finite numbers")
    low = {"model": 0.0, "torque_response": 0.0}.get(name)
    if low is not None and np.any(levels <= low):
        raise ValueError(f"levels[{name!r}] must all be > 0, got {levels.min():g}")
    if low is None and np.any(levels < 0):
        raise ValueError(f"levels[{name!r}] must all be >= 0, got {levels.min():g}")
    return levels


def _options(scenario: Scenario, criteria, levels, repeats):
    if criteria is None:
        criteria = CRITERIA
    if isinstance(criteria, str) or not isinstance(criteria, Sequence) or not criteria:
        raise TypeError(f"criteria must be a non-empty list of names from {CRITERIA}")
    unknown = [c for c in criteria if c not in CRITERIA]
    if unknown:
        raise ValueError(f"unknown criteria {unknown}: choose from {', '.join(CRITERIA)}")
    chosen = [c for c in CRITERIA if c in criteria]  # the leaderboard's order
    levels = {} if levels is None else levels
    repeats = {} if repeats is None else repeats
    for what, value in (("levels", levels), ("repeats", repeats)):
        if not isinstance(value, Mapping | int) or isinstance(value, bool):
            raise TypeError(f"{what} must be a mapping from criterion to {what}")
        extra = [c for c in (value if isinstance(value, Mapping) else ()) if c not in CRITERIA]
        if extra:
            raise ValueError(f"{what} names unknown criteria {extra}")
    if isinstance(levels, int):
        raise TypeError("levels must be a mapping from criterion to levels")
    grid = default_levels(scenario)
    out = {}
    for name in chosen:
        lv = check_levels(name, levels.get(name, grid[name]))
        count = repeats if isinstance(repeats, int) else repeats.get(name, DEFAULT_REPEATS[name])
        out[name] = (lv, check_int(f"repeats[{name!r}]", count, minimum=1))
    return out


def robustness_sweep(
    plan_or_policy,
    scenario: Scenario | str | Path,
    *,
    criteria: Sequence[str] | None = None,
    levels: Mapping[str, Sequence[float]] | None = None,
    repeats: int | Mapping[str, int] | None = None,
    seed: int | None = None,
) -> SweepResult:
    """Sweep ``plan_or_policy`` over RealAIGym's robustness criteria on ``scenario``.

    Args:
        plan_or_policy: K PSC indices (open loop) or a closed-loop policy
            (:func:`ua_env.evaluate_robustness`'s protocol).
        scenario: the nominal scenario (name, path or Scenario) on the physical plant;
            its own ``[disturbances]`` act in every run beside the criterion's (its
            ``[uncertainty]`` is not drawn: every run varies one thing from nominal).
        criteria: the criteria to run (default all six, :data:`CRITERIA`).
        levels: criterion -> its levels, replacing :func:`default_levels`'s.
        repeats: runs per level, one number for every criterion or criterion -> number
            (default :data:`DEFAULT_REPEATS`).
        seed: the noise streams' seed (default
            :data:`~ua_env.rollouts.robustness.EVALUATION_SEED`).

    Returns a :class:`SweepResult`. Bad arguments raise a one-line ``ValueError`` or
    ``TypeError`` naming them.
    """
    scenario = load_scenario(scenario)
    if not scenario.plant_spec.is_physical:
        raise ValueError(
            f"the robustness sweep runs the physical plant, but scenario {scenario.name!r} "
            "runs plant = 'paper' (Scenario.with_plant('physical'))"
        )
    seed = EVALUATION_SEED if seed is None else check_int("seed", seed, minimum=0,
                                                           maximum=2**63 - 1)  # fmt: skip
    options = _options(scenario, criteria, levels, repeats)
    if callable(plan_or_policy):
        mode, play = "closed-loop", lambda models: _play_policy(scenario, models, plan_or_policy)
    else:
        pscs = compile_model(scenario).psc_controlled.shape[0]
        sequence = validate_sequence(plan_or_policy, scenario.n_intervals, pscs, name="plan")
        mode, play = "open-loop", lambda models: _play_plan(scenario, models, sequence)
    n = scenario.n_joints
    groups = {name: criterion_groups(name, n) for name in CRITERIA}
    most = max(r for _, r in options.values())
    check_job_cost("robustness_sweep", scenario=scenario, unit="runs", rows=max(
        len(groups[c]) * lv.size * r for c, (lv, r) in options.items()))  # fmt: skip
    draws = draw_plants(scenario, most, seed, uncertainty=Uncertainty())
    noise_seeds = [d.disturbances.seed for d in draws]
    results = {}
    for name, (lv, count) in options.items():
        cases = _cases(scenario, name, lv, groups[name], noise_seeds[:count])
        models = [compile_model(scenario, plant=p, disturbances=d) for p, d in cases]
        outcome, final = play(models)
        error = final_errors(final, scenario.goal, n)
        shape = (len(groups[name]), lv.size, count)
        results[name] = CriterionResult(
            name=name,
            levels=lv,
            groups=groups[name],
            success=reaches_goal(outcome, error, scenario.goal_tolerance).reshape(shape),
            outcome=np.asarray(outcome, dtype=np.int8).reshape(shape),
            final_error=error.reshape(shape),
        )
    return SweepResult(scenario.name, mode, seed, results, scenario.goal_tolerance)
