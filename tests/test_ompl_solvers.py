"""OMPL's control planners as solvers (optimizers.solvers.ompl_planners): the formulation, the
budget accounting (K interval propagations = one evaluation), seeding, and Problem.charge.

The shared solver tests of test_solvers.py (a valid result, its replay, the history, a
seeded repeat, a tiny budget, bad budgets and seeds) run every registered solver, so they
run ompl-rrt, ompl-kpiece and ompl-est too; this file checks that they are registered and
what is particular to them.
"""

from __future__ import annotations

import math
import random
import subprocess
import sys

import numpy as np
import pytest
from helpers_solvers import REPO_ROOT, paper_k6

pytest.importorskip(
    "ompl.control", reason="the OMPL planners need the `planning` extra (pip install ompl)"
)

import optimizers.solvers.ompl_planners as ompl_planners  # noqa: E402
from optimizers import Problem, available_solvers, get_solver  # noqa: E402
from optimizers.solvers.base import BudgetExhausted, Progress  # noqa: E402
from optimizers.solvers.ompl_planners import (  # noqa: E402
    PLANNERS,
    IntervalPlanner,
    PlannedPath,
    StateCodec,
)
from ua_env import Outcome, advance_states, load_scenario, simulate  # noqa: E402
from ua_env.rollouts.stepper import IntervalStepper  # noqa: E402

PAPER = load_scenario("paper")
NAMES = sorted(PLANNERS)


def make_problem(scenario, budget: int, **kwargs) -> Problem:
    return Problem(
        scenario=scenario,
        budget=budget,
        virtual_force=True,
        rng=np.random.default_rng(0),
        py_random=random.Random(0),
        **kwargs,
    )


def test_the_ompl_solvers_are_registered_builtins():
    assert set(NAMES) == {"ompl-rrt", "ompl-kpiece", "ompl-est"}
    assert set(NAMES) <= set(available_solvers())
    for name in NAMES:
        assert get_solver(name).name == name


@pytest.mark.parametrize("virtual_force", [True, False])
@pytest.mark.parametrize("planner", sorted(set(PLANNERS.values())))
def test_a_planned_path_replays_with_simulate_to_the_same_energy(planner, virtual_force):
    """The planner's energy, summed over its own interval propagations through the tree,
    is what a whole rollout of the sequence from the start gives, to the last bit."""
    planning = IntervalPlanner(PAPER, planner, seed=3, virtual_force=virtual_force)
    path = planning.plan(50_000)
    assert path.exact and len(path.pscs) == PAPER.n_intervals
    assert 0 < path.propagations <= 50_000
    replay = simulate(PAPER, path.sequence(PAPER.n_intervals), virtual_force=virtual_force)
    assert replay.outcome is Outcome.COMPLETED
    assert replay.energy == path.energy


def test_a_run_cut_short_returns_the_prefix_that_got_furthest():
    path = IntervalPlanner(PAPER, "RRT", seed=3).plan(15)
    assert not path.exact
    assert path.propagations <= 15
    assert 1 <= len(path.pscs) < PAPER.n_intervals
    # The prefix's energy is that of playing it interval by interval from the start.
    state, energy = np.array([PAPER.start]), 0.0
    for interval, psc in enumerate(path.pscs):
        step = advance_states(PAPER, state, interval, [psc])
        assert step.completed.all()
        state, energy = step.state, energy + float(step.energy[0])
    assert energy == path.energy


def test_a_prefix_is_completed_by_holding_its_last_psc():
    assert PlannedPath((2, 1), 0.0, False, 2).sequence(5).tolist() == [2, 1, 1, 1, 1]
    assert PlannedPath((), 0.0, False, 0).sequence(3).tolist() == [0, 0, 0]


@pytest.mark.parametrize(
    ("stepping", "reuse"), [("stepper", False), ("advance_states", False), ("stepper", True)]
)
@pytest.mark.parametrize("name", NAMES)
def test_budget_accounting_k_propagations_are_one_evaluation(name, stepping, reuse, monkeypatch):
    """Count the interval propagations independently (every step the planner makes, on
    either path, and the repeats answered from memory): the evaluations are the distinct
    sequences scored plus the propagations in units of K, rounded up, within the budget and
    using all of it but one at most."""
    calls = []
    step = IntervalStepper.step

    def counted_step(self, interval, psc):
        calls.append(1)
        return step(self, interval, psc)

    def counted(*args, **kwargs):
        calls.append(len(np.atleast_1d(args[3])))
        return advance_states(*args, **kwargs)

    monkeypatch.setattr(IntervalStepper, "step", counted_step)
    monkeypatch.setattr(ompl_planners, "advance_states", counted)
    scenario, budget = paper_k6(), 60
    reports: list[Progress] = []
    problem = make_problem(scenario, budget, callback=reports.append)
    extra = get_solver(name, stepping=stepping, reuse=reuse)._search(problem)
    k = scenario.n_intervals
    propagations = sum(calls) + extra["reused"]
    assert all(n == 1 for n in calls)  # one state at a time
    assert (extra["reused"] > 0) == reuse  # K = 6 and 3 PSCs: repeats from the first run
    assert extra["propagations"] == propagations
    assert extra["propagation_evaluations"] == math.ceil(propagations / k)
    scored = len(problem._memo)
    assert problem.evaluations == scored + math.ceil(propagations / k) <= budget
    assert problem.evaluations >= budget - 1
    assert scored <= extra["runs"]  # one sequence scored per planning run (repeats free)
    # The history saw every charge and evaluation; the callback the same.
    assert problem.history[-1][0] == problem.evaluations
    assert [(r.evaluations, r.best_score) for r in reports] == problem.history


@pytest.mark.parametrize("name", NAMES)
def test_different_seeds_plan_differently(name):
    """Seeding reaches OMPL: test_solvers checks that a seed repeats, this that it matters."""
    runs = [get_solver(name).solve(paper_k6(), budget=30, seed=seed) for seed in (1, 2, 1)]
    assert runs[0].history == runs[2].history and runs[0].extra == runs[2].extra
    assert runs[0].history != runs[1].history or runs[0].extra != runs[1].extra


def test_a_budget_without_room_to_plan_is_refused():
    with pytest.raises(ValueError, match="budget of 1"):
        get_solver("ompl-rrt").solve("paper", budget=1)
    assert get_solver("ompl-rrt").solve(paper_k6(), budget=2).evaluations <= 2


def test_bad_settings_are_refused():
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="angle_cells"):
            get_solver("ompl-kpiece", angle_cells=bad)
    for bad in (0, -1.0, math.inf, math.nan, True, "5"):
        with pytest.raises(ValueError, match="time_limit"):
            get_solver("ompl-rrt", time_limit=bad)
    with pytest.raises(ValueError, match="stepping"):
        get_solver("ompl-est", stepping="fast")
    with pytest.raises(TypeError, match="reuse"):
        get_solver("ompl-est", reuse=1)


@pytest.mark.parametrize("name", NAMES)
def test_a_tiny_wall_time_cap_ends_with_a_valid_capped_result(name):
    """A cap far below what the budget takes stops the solve early, with a scored
    sequence that replays, the cap and ``capped`` in the result."""
    cap = 0.05
    get_solver(name).solve(paper_k6(), budget=2, seed=0)  # compiled code loaded: not timed
    result = get_solver(name, time_limit=cap).solve(PAPER, budget=5_000, seed=0)
    assert result.extra["capped"] is True and result.extra["time_limit"] == cap
    assert result.stopped_by == "time" and result.time_limit == cap  # the Problem's deadline
    assert 1 <= result.evaluations < 5_000  # a full budget takes far more than 0.05 s
    replay = simulate(PAPER, result.sequence)
    assert replay.score == result.score and replay.outcome == result.outcome
    # The cap is checked between planning runs and inside them (OMPL's termination
    # condition): the solve overruns it by one interval step and the setup, not by runs.
    assert result.wall_time < cap + 5.0


def test_an_uncapped_run_says_so():
    result = get_solver("ompl-rrt").solve(paper_k6(), budget=30, seed=0)
    assert result.extra["capped"] is False and result.extra["time_limit"] is None
    assert result.evaluations <= 30
    assert result.stopped_by == "budget" and result.time_limit is None


@pytest.mark.parametrize("name", NAMES)
def test_solves_time_limit_stops_an_ompl_planner_as_every_solver(name):
    """``solve(..., time_limit=...)``, the limit every solver meets through its Problem,
    stops the planner as its own setting does; with both, the smaller wins."""
    get_solver(name).solve(paper_k6(), budget=2, seed=0)  # compiled code loaded: not timed
    result = get_solver(name).solve(PAPER, budget=5_000, seed=0, time_limit=0.05)
    assert result.stopped_by == "time" and result.extra["capped"] is True
    assert result.time_limit == result.extra["time_limit"] == 0.05
    assert 1 <= result.evaluations < 5_000
    replay = simulate(PAPER, result.sequence)
    assert replay.score == result.score and replay.outcome == result.outcome
    both = get_solver(name, time_limit=30.0).solve(PAPER, budget=5_000, seed=0, time_limit=0.05)
    assert both.time_limit == 0.05 and both.stopped_by == "time"


# -- the lean stepping path ---------------------------------------------------------------


def _stepped(stepper: IntervalStepper, sequence) -> tuple[int, float]:
    """(status, energy) of playing ``sequence`` interval by interval from the start."""
    stepper.reset()
    energy, status = 0.0, 0
    for interval, psc in enumerate(sequence):
        status, e, _, _ = stepper.step(interval, int(psc))
        energy += e
        if status:
            break
    return status, energy


@pytest.mark.parametrize("virtual_force", [True, False])
@pytest.mark.parametrize(
    "scenario", ["paper", "ua-bench-v2:four-segment-physical", "ua-bench-v2:k50-crossing"]
)
def test_the_stepper_matches_simulate_to_the_bit(scenario, virtual_force):
    """Interval by interval through IntervalStepper, a sequence gives simulate's outcome,
    energy and final (last accepted) state to the last bit, failures included; and the
    stepper's clearance and steps are advance_states'."""
    if ":" in scenario:
        from optimizers.benchmark.suite import load_suite

        suite, entry = scenario.split(":")
        scenario = load_suite(suite)[entry].scenario
    else:
        scenario = load_scenario(scenario)
    stepper = IntervalStepper(scenario, virtual_force=virtual_force)
    p, k = stepper.n_controllers, stepper.n_intervals
    rng = np.random.default_rng(5)
    sequences = [np.full(k, c) for c in range(p)] + [rng.integers(0, p, k) for _ in range(12)]
    outcomes = set()
    for sequence in sequences:
        status, energy = _stepped(stepper, sequence)
        replay = simulate(scenario, sequence, virtual_force=virtual_force)
        assert status == int(replay.outcome.value)
        assert energy == replay.energy
        np.testing.assert_array_equal(stepper.state, replay.final_state)
        outcomes.add(replay.outcome)
    assert Outcome.COMPLETED in outcomes and len(outcomes) > 1  # both kinds were checked
    start = np.array(scenario.start, dtype=np.float64)
    stepper.state[:] = start
    status, energy, steps, clearance = stepper.step(3, 1)
    batch = advance_states(scenario, start[None], 3, 1, virtual_force=virtual_force)
    np.testing.assert_array_equal(stepper.state, batch.state[0])
    assert (status, energy, steps) == (batch.outcome[0], batch.energy[0], batch.steps[0])
    assert clearance == batch.min_clearance[0]


def test_the_stepper_refuses_a_bad_switch_once_at_set_up():
    with pytest.raises(TypeError, match="virtual_force"):
        IntervalStepper(PAPER, virtual_force=1)


@pytest.mark.parametrize("planner", sorted(set(PLANNERS.values())))
def test_an_ompl_plans_end_state_is_simulates_to_the_bit_on_both_paths(planner):
    """The planner's own propagated end state (decoded from OMPL's last state) equals
    simulate's final state to the bit, and the old paths (every propagation stepped, by
    the stepper or by advance_states) plan the very same path with the same steps."""
    paths = {}
    for stepping, reuse in [("stepper", True), ("stepper", False), ("advance_states", False)]:
        planning = IntervalPlanner(PAPER, planner, seed=7, stepping=stepping, reuse=reuse)
        path = planning.plan(50_000)
        assert path.exact
        solution = planning._setup.getSolutionPath()
        last = solution.getState(solution.getStateCount() - 1)
        end = planning.codec.decode_state([last[d] for d in range(planning.codec.dimension)])
        replay = simulate(PAPER, path.sequence(PAPER.n_intervals))
        np.testing.assert_array_equal(end, replay.final_state)
        assert path.energy == replay.energy
        # The RK4 steps counted: every stepped propagation's accepted steps, at most a
        # whole interval each, at least the solution path's whole horizon (each of its
        # intervals was stepped once in this run).
        per_interval = PAPER.n_steps // PAPER.n_intervals
        stepped = planning.propagations - planning.reused
        assert replay.steps <= planning.steps <= stepped * per_interval
        paths[stepping, reuse] = path, planning.steps, planning.reused
    reused, *stepped = paths.values()
    assert stepped[0] == stepped[1] and stepped[0][2] == 0
    assert reused[0] == stepped[0][0] and reused[1] < stepped[0][1]  # fewer steps, same path


def _v3(entry: str):
    from optimizers.benchmark.suite import load_suite

    return load_suite("ua-bench-v3")[entry].scenario


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("entry", ["middle-circle", "last-polygon", "first-circle-physical"])
def test_reused_propagations_change_nothing_but_the_work(name, entry):
    """Answering repeated propagations from memory gives the very result of stepping each
    one: the same score, sequence, evaluations, history and planning runs, per seed; only
    the RK4 steps run are fewer."""
    scenario = _v3(entry)
    for seed in (0, 1):
        runs = [
            get_solver(name, reuse=reuse).solve(scenario, budget=150, seed=seed)
            for reuse in (False, True)
        ]
        stepped, reused = (
            (r.score, r.outcome, r.sequence.tolist(), r.evaluations, r.history) for r in runs
        )
        assert stepped == reused
        plain = [{k: v for k, v in r.extra.items() if k not in ("reused", "steps")} for r in runs]
        assert plain[0] == plain[1]
        assert runs[0].extra["reused"] == 0 < runs[1].extra["reused"]
        assert runs[1].extra["steps"] < runs[0].extra["steps"]


def test_a_model_whose_controller_remembers_is_stepped_every_time():
    """With a measurement delay a result depends on the stepper's memory, not on the
    state alone: nothing is reused."""
    from test_digital_controller import physical

    from ua_env.scenarios.plant import Disturbances

    scenario = physical(disturbances=Disturbances(sample_hold=True, delay=0.02))
    planning = IntervalPlanner(scenario, "KPIECE1", seed=3)
    for _ in range(3):
        planning.plan(400)
    assert planning.propagations > 0 and planning.reused == 0
    planning = IntervalPlanner(PAPER, "KPIECE1", seed=3)  # the same runs without memory
    for _ in range(3):
        planning.plan(400)
    assert planning.reused > 0


def test_the_state_codec_scales_by_powers_of_two_and_decodes_exactly():
    codec = StateCodec.for_scenario(PAPER)
    mantissas, _ = np.frexp(codec.scale)
    np.testing.assert_array_equal(mantissas, 0.5)
    assert np.all(codec.low >= -1) and np.all(codec.high <= 1)
    assert np.all(codec.high - codec.low > 0.25)  # each range fills a good part of [-1, 1]
    states = np.random.default_rng(0).normal(scale=3.0, size=(50, 6))
    for interval, state in enumerate(states):
        values = codec.encode(state, interval % 21)
        np.testing.assert_array_equal(codec.decode_state(values), state)
        assert codec.decode_interval(values[-1]) == interval % 21
    assert codec.decode_interval(-1.0) == -1


# -- Problem.charge ---------------------------------------------------------------------


def test_charge_counts_evaluations_made_outside_evaluate():
    reports: list[Progress] = []
    problem = make_problem(PAPER, 12, callback=reports.append)
    problem.charge(0)
    problem.charge(2)  # counted; nothing to report before a sequence is scored
    assert problem.evaluations == 2 and problem.history == [] and reports == []
    problem.evaluate(np.full((1, 20), 2))
    best = problem.best_score
    problem.charge(0)
    problem.charge(4)
    assert problem.evaluations == 7 and problem.remaining == 5
    assert problem.history == [(3, best), (7, best)]
    assert [(r.evaluations, r.best_score) for r in reports] == problem.history
    with pytest.raises(BudgetExhausted):
        problem.charge(6)
    assert problem.evaluations == 7 and len(problem.history) == 2  # nothing counted
    problem.charge(5)
    assert problem.remaining == 0
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="n must be an integer >= 0"):
            problem.charge(bad)


def test_without_ompl_the_error_names_the_planning_extra():
    code = (
        "import sys; sys.modules['ompl'] = None\n"
        "from optimizers import available_solvers, get_solver\n"
        "assert 'ompl-rrt' in available_solvers()\n"
        "try:\n"
        "    get_solver('ompl-rrt')\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "`planning` extra" in done.stdout and "pip install" in done.stdout
