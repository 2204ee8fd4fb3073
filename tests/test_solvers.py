"""Every registered solver behind the one interface, the evaluation budget and its memo,
the registry (built-ins and an entry-point plug-in), and the constant baseline."""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers_solvers import paper_k6

from optimizers import Problem, Solver, SolveResult, available_solvers, get_solver
from optimizers.solvers.base import BudgetExhausted, Progress, TimeLimitReached
from optimizers.solvers.registry import ENTRY_POINT_GROUP, register_solver
from ua_env import builtin_scenarios, load_scenario, simulate, simulate_batch

PAPER = load_scenario("paper")
BUDGET = 200
#: Small settings for the built-ins whose defaults would spend more than a test should.
SMALL = {"ga": dict(population=20, generations=5), "random": dict(batch_size=64)}


def small_solver(name: str) -> Solver:
    if name.startswith("ompl-"):
        pytest.importorskip("ompl.control", reason="the OMPL planners need the `planning` extra")
    return get_solver(name, **SMALL.get(name, {}))


def test_builtin_solvers_are_registered():
    names = available_solvers()
    assert {"ga", "random", "constant"} <= set(names)
    assert names == sorted(names)


# -- every solver ---------------------------------------------------------------------


@pytest.fixture(scope="module", params=available_solvers())
def solved(request):
    """(name, result, progress reports) of a tiny seeded run on the paper scenario."""
    reports: list[Progress] = []
    result = small_solver(request.param).solve(
        "paper", budget=BUDGET, seed=11, callback=reports.append
    )
    return request.param, result, reports


def test_result_is_a_valid_solve_result(solved):
    name, result, _ = solved
    assert isinstance(result, SolveResult)
    assert result.solver == name and result.seed == 11
    seq = result.sequence
    assert seq.shape == (PAPER.n_intervals,)
    assert np.issubdtype(seq.dtype, np.integer)
    assert seq.min() >= 0 and seq.max() < 3
    assert 1 <= result.evaluations <= BUDGET
    assert result.wall_time > 0


def test_result_rollout_is_the_replay_of_its_sequence(solved):
    _, result, _ = solved
    replay = simulate(PAPER, result.sequence)
    assert result.rollout.outcome is replay.outcome
    assert result.score == replay.score == result.rollout.score
    assert result.energy == replay.energy
    assert result.outcome is replay.outcome
    np.testing.assert_array_equal(result.rollout.states, replay.states)
    # The outcome agrees with the score: rollouts that reach the goal score their energy;
    # misses and failures score above it (docs/outcomes.md).
    if replay.reached_goal:
        assert result.score == result.energy
    else:
        assert result.score > result.energy
    # The reported score is what the batch engine says for that sequence.
    assert simulate_batch(PAPER, result.sequence[None]).score[0] == result.score


def test_history_is_monotone_and_ends_at_the_result(solved):
    _, result, reports = solved
    history = result.history
    assert history, "no evaluations recorded"
    evaluations = [e for e, _ in history]
    best = [s for _, s in history]
    assert all(b > a for a, b in zip(evaluations, evaluations[1:], strict=False))
    assert all(b <= a for a, b in zip(best, best[1:], strict=False))
    assert evaluations[-1] == result.evaluations
    assert best[-1] == result.score
    # The callback saw every batch, in order, with the same numbers.
    assert [(r.evaluations, r.best_score) for r in reports] == history
    assert all(r.budget == BUDGET for r in reports)
    np.testing.assert_array_equal(reports[-1].best_sequence, result.sequence)


def test_to_dict_is_json_ready(solved):
    import json

    _, result, _ = solved
    data = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert data["best"]["sequence"] == result.sequence.tolist()
    assert data["evaluations"] == result.evaluations
    assert data["best"]["outcome"] == result.outcome.label


def test_seeded_runs_repeat_exactly(solved):
    name, result, _ = solved
    random.seed(123)  # the global generator must not matter
    again = small_solver(name).solve("paper", budget=BUDGET, seed=11)
    np.testing.assert_array_equal(again.sequence, result.sequence)
    assert again.score == result.score
    assert again.evaluations == result.evaluations
    assert again.history == result.history
    assert again.extra == result.extra


@pytest.mark.parametrize("name", available_solvers())
def test_budget_is_respected_on_a_tiny_budget(name):
    """A budget of 7 on the K = 6 case: the baselines make do with it; any other solver
    either does too or refuses with a ValueError naming the budget, never anything else."""
    if name == "ga":  # population 20: a budget of 7 cannot pay for generation 0
        with pytest.raises(ValueError, match="budget of 7 .* initial population of 20"):
            small_solver(name).solve(paper_k6(), budget=7, seed=0)
        return
    try:
        result = small_solver(name).solve(paper_k6(), budget=7, seed=0)
    except ValueError as exc:
        if name in ("random", "constant"):
            raise
        assert "budget" in str(exc)
        return
    assert 1 <= result.evaluations <= 7
    assert result.history[-1][0] == result.evaluations


@pytest.mark.parametrize("name", available_solvers())
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(budget=0), "budget"),
        (dict(budget=-5), "budget"),
        (dict(budget=2.5), "budget"),
        (dict(budget=True), "budget"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
    ],
)
def test_solve_rejects_bad_budget_and_seed(name, kwargs, message):
    with pytest.raises(ValueError, match=message):
        small_solver(name).solve("paper", **kwargs)


def test_random_search_spends_its_whole_budget():
    result = get_solver("random", batch_size=64).solve("paper", budget=BUDGET, seed=1)
    assert result.evaluations == BUDGET
    assert [e for e, _ in result.history] == [64, 128, 192, 200]


def test_random_search_is_the_best_of_its_own_draws():
    """The numpy generator seeded by ``solve`` drives the draws: replaying them finds the
    same best score."""
    result = get_solver("random", batch_size=50).solve("paper", budget=100, seed=3)
    rng = np.random.default_rng(3)
    draws = np.concatenate([rng.integers(0, 3, size=(50, 20)) for _ in range(2)])
    scores = simulate_batch("paper", draws).score
    assert result.score == scores.min()


def test_ga_with_a_budget_of_exactly_one_population_runs_generation_0_only():
    result = get_solver("ga", population=20, generations=5).solve("paper", budget=20, seed=0)
    assert result.evaluations <= 20
    assert [row["gen"] for row in result.extra["logbook"]] == [0]


def test_ga_budget_stops_between_generations():
    # 20 initial, then at most 18 new per generation (2 elites): a generation starts only
    # while 18 are left, so the run stops with fewer than 18 left, well before gen 50.
    # Without the memetic step, whose descents would spend this small budget in gen 0.
    ga = get_solver("ga", population=20, generations=50, local_search=False)
    result = ga.solve("paper", budget=100, seed=0)
    assert 100 - 18 < result.evaluations <= 100
    last = result.extra["logbook"][-1]
    assert 4 <= last["gen"] < 50 and last["evaluations"] == result.evaluations


# -- the constant baseline -----------------------------------------------------------


@pytest.mark.parametrize("scenario", builtin_scenarios())
@pytest.mark.parametrize("virtual_force", [True, False])
def test_constant_solver_is_the_best_constant_sequence(scenario, virtual_force):
    sc = load_scenario(scenario)
    problem = Problem(sc, 1, True, np.random.default_rng(0), random.Random(0))
    scores = [
        simulate(sc, [c] * sc.n_intervals, virtual_force=virtual_force).score
        for c in range(problem.n_controllers)
    ]
    best = int(np.argmin(scores))
    result = get_solver("constant").solve(sc, virtual_force=virtual_force)
    np.testing.assert_array_equal(result.sequence, [best] * sc.n_intervals)
    assert result.score == scores[best]
    assert result.evaluations == problem.n_controllers
    assert result.extra["scores"] == dict(enumerate(scores))
    assert result.rollout.virtual_force is virtual_force


# -- Problem.evaluate: memo and budget -------------------------------------------------


def make_problem(budget: int, **kwargs) -> Problem:
    return Problem(
        scenario=PAPER,
        budget=budget,
        virtual_force=True,
        rng=np.random.default_rng(0),
        py_random=random.Random(0),
        **kwargs,
    )


def test_problem_sizes():
    problem = make_problem(10)
    assert (problem.n_intervals, problem.n_controllers, problem.remaining) == (20, 3, 10)


def test_evaluate_charges_each_distinct_sequence_once():
    reports = []
    problem = make_problem(5, callback=reports.append)
    a, b, c = np.full(20, 2), np.full(20, 1), np.tile([2, 1], 10)
    scores = problem.evaluate(np.array([a, b, a, c]))
    assert problem.evaluations == 3 and problem.remaining == 2
    expected = simulate_batch(PAPER, np.array([a, b, a, c])).score
    np.testing.assert_array_equal(scores, expected)
    assert scores[0] == scores[2]
    assert problem.best_score == expected.min()
    np.testing.assert_array_equal(problem.best_sequence, [a, b, a, c][int(expected.argmin())])
    assert problem.history == [(3, expected.min())]
    assert len(reports) == 1

    # The same sequences again cost nothing, change nothing and report nothing.
    again = problem.evaluate(np.array([c, a, b]))
    np.testing.assert_array_equal(again, expected[[3, 0, 1]])
    assert problem.evaluations == 3
    assert problem.history == [(3, expected.min())] and len(reports) == 1

    # A mix of old and new pays for the new ones only.
    d = np.tile([2, 2, 1, 1], 5)
    mixed = problem.evaluate(np.array([a, d, d]))
    assert problem.evaluations == 4
    assert mixed[1] == mixed[2] == simulate(PAPER, d).score
    assert problem.history[-1][0] == 4 and len(problem.history) == 2


def test_evaluate_past_the_budget_raises_and_evaluates_nothing():
    problem = make_problem(3)
    problem.evaluate(np.full((1, 20), 2))
    fresh = np.array([np.full(20, 1), np.full(20, 0), np.tile([0, 1, 2, 2], 5)])
    with pytest.raises(BudgetExhausted, match="3 evaluations asked for, 2 left of 3"):
        problem.evaluate(fresh)
    assert problem.evaluations == 1 and len(problem.history) == 1
    # Nothing of the refused batch was remembered: two of them still cost two.
    problem.evaluate(fresh[:2])
    assert problem.evaluations == 3 and problem.remaining == 0
    # Known sequences are still answered at zero budget; a new one is refused.
    problem.evaluate(fresh[:2])
    with pytest.raises(BudgetExhausted):
        problem.evaluate(fresh[2:])


def test_charge_counts_outside_evaluations_against_the_budget():
    reports = []
    problem = make_problem(5, callback=reports.append)
    problem.charge(0)  # nothing charged, nothing recorded
    assert problem.evaluations == 0 and problem.history == []
    problem.charge(2)  # counted; no best yet, so nothing to record
    assert problem.evaluations == 2 and problem.remaining == 3
    assert problem.history == [] and problem.best_sequence is None and reports == []
    scores = problem.evaluate(np.full((1, 20), 2))
    problem.charge(np.int64(1))
    assert problem.history == [(3, scores[0]), (4, scores[0])]
    # The callback saw every record, as for evaluated batches.
    assert [(r.evaluations, r.best_score) for r in reports] == problem.history
    # Past the budget: the same error evaluate raises, and nothing is counted.
    with pytest.raises(BudgetExhausted, match="2 evaluations asked for, 1 left of 5"):
        problem.charge(2)
    assert problem.evaluations == 4 and len(problem.history) == 2
    problem.charge(1)
    assert problem.remaining == 0


@pytest.mark.parametrize("n", [-1, 1.0, True, "2", None])
def test_charge_rejects_what_is_not_a_count(n):
    problem = make_problem(5)
    with pytest.raises(ValueError, match="n must be an integer >= 0"):
        problem.charge(n)
    assert problem.evaluations == 0 and problem.history == []


def test_snapshot_is_plain_data_and_restore_puts_the_search_back():
    problem = make_problem(10)
    empty = make_problem(10).snapshot()
    assert empty["best_sequence"] is None and empty["memo"] == []
    batch = np.array([np.full(20, 2), np.full(20, 1), np.tile([2, 1], 10)])
    problem.evaluate(batch)
    problem.charge(2)
    snapshot = problem.snapshot()
    assert json.loads(json.dumps(snapshot)) == snapshot  # plain data, through JSON unchanged

    copy = make_problem(10)
    copy.restore(json.loads(json.dumps(snapshot)))
    assert copy.evaluations == 5 and copy.remaining == 5
    assert copy.history == problem.history and copy.best_score == problem.best_score
    np.testing.assert_array_equal(copy.best_sequence, problem.best_sequence)
    # The memory came back: the known sequences cost nothing and score as before.
    np.testing.assert_array_equal(copy.evaluate(batch), simulate_batch(PAPER, batch).score)
    assert copy.evaluations == 5
    assert copy.snapshot() == snapshot


def test_best_is_kept_across_batches():
    problem = make_problem(100)
    rng = np.random.default_rng(5)
    seen = []
    for _ in range(4):
        batch = rng.integers(0, 3, size=(10, 20))
        seen.append(problem.evaluate(batch))
        assert problem.best_score == min(s.min() for s in seen)
    assert simulate(PAPER, problem.best_sequence).score == problem.best_score


@pytest.mark.parametrize(
    ("sequences", "error", "message"),
    [
        (np.full((1, 19), 2), ValueError, "shape"),
        (np.full((1, 21), 2), ValueError, "shape"),
        (np.full(20, 2), ValueError, "shape"),
        (np.zeros((0, 20), dtype=int), ValueError, "empty"),
        (np.full((1, 20), 3), ValueError, "not a PSC index"),
        (np.full((1, 20), -1), ValueError, "not a PSC index"),
        (np.full((1, 20), 1.0), TypeError, "integer"),
        (np.full((1, 20), True), TypeError, "integer"),
    ],
)
def test_evaluate_rejects_bad_sequences(sequences, error, message):
    problem = make_problem(10)
    with pytest.raises(error, match=message):
        problem.evaluate(sequences)
    assert problem.evaluations == 0 and problem.history == [] and problem.best_sequence is None


# -- the registry ---------------------------------------------------------------------


def test_unknown_solver_names_the_available_ones():
    with pytest.raises(KeyError) as info:
        get_solver("no-such-solver")
    message = str(info.value)
    assert "no-such-solver" in message
    for name in available_solvers():
        assert name in message


def test_get_solver_passes_settings():
    ga = get_solver("ga", population=12, generations=3)
    assert (ga.population, ga.generations) == (12, 3)
    with pytest.raises(TypeError):
        get_solver("constant", population=3)


def test_register_solver_refuses_nameless_and_clashing_classes():
    class Nameless(Solver):
        def _search(self, problem):
            return None

    with pytest.raises(ValueError, match="non-empty"):
        register_solver(Nameless)

    class Impostor(Solver):
        name = "ga"

        def _search(self, problem):
            return None

    with pytest.raises(ValueError, match="taken"):
        register_solver(Impostor)
    assert get_solver("ga").__class__.__name__ == "GeneticAlgorithm"


def test_a_solver_that_evaluates_nothing_is_an_error():
    class Idle(Solver):
        name = "idle"  # not registered

        def _search(self, problem):
            return None

    with pytest.raises(RuntimeError, match="without evaluating"):
        Idle().solve("paper", budget=5)


TINY_MODULE = '''
import numpy as np
from optimizers.solvers.base import Solver


class TinySolver(Solver):
    """Holds PSC {gene} throughout: one evaluation."""

    name = "tiny"

    def _search(self, problem):
        problem.evaluate(np.full((1, problem.n_intervals), {gene}))
        return {{"tiny": True}}
'''


def _plugin(tmp_path, entry_name: str):
    """A 'distribution' on sys.path: a module plus a dist-info folder naming its entry
    point, which importlib.metadata discovers like an installed package's."""
    (tmp_path / "tiny_solver.py").write_text(TINY_MODULE.format(gene=2), encoding="utf-8")
    info = tmp_path / "tiny_solver-0.0.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: tiny-solver\nVersion: 0.0.0\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\n{entry_name} = tiny_solver:TinySolver\n", encoding="utf-8"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tmp_path), env.get("PYTHONPATH")]))
    return env


def _run(code: str, env) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_entry_point_solver_joins_the_registry(tmp_path):
    env = _plugin(tmp_path, "tiny")
    done = _run(
        """
        from optimizers import available_solvers, get_solver
        names = available_solvers()
        assert "tiny" in names and {"ga", "random", "constant"} <= set(names), names
        result = get_solver("tiny").solve("paper", budget=10)
        assert result.solver == "tiny" and result.evaluations == 1, result
        assert result.sequence.tolist() == [2] * 20 and result.extra == {"tiny": True}
        print("ok", result.outcome.label)
        """,
        env,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok completed"


def test_entry_point_name_must_match_the_solver_name(tmp_path):
    env = _plugin(tmp_path, "wrong-name")
    done = _run("from optimizers import available_solvers; available_solvers()", env)
    assert done.returncode != 0
    assert "ValueError" in done.stderr
    assert "'wrong-name'" in done.stderr and "'tiny'" in done.stderr


def test_constant_solver_with_a_budget_of_one():
    # A budget of 1 pays for one of the P constant sequences only.
    result = get_solver("constant").solve("paper", budget=1)
    assert result.evaluations == 1
    np.testing.assert_array_equal(result.sequence, np.zeros(20, dtype=int))
    assert math.isfinite(result.score)


# -- the time limit (one for every solver, through the Problem) ---------------------------


def _time_limited(name: str):
    kwargs = {"ga": dict(population=50, generations=400), "random": dict(batch_size=200)}
    if name.startswith("ompl-"):
        pytest.importorskip("ompl.control", reason="the OMPL planners need the `planning` extra")
    solver = get_solver(name, **kwargs.get(name, {}))
    solver.solve(paper_k6(), budget=60, seed=0)  # compiled code loaded: not timed
    return solver


@pytest.mark.parametrize("name", ["ga", "random", "receding", "ompl-rrt"])
def test_a_tiny_time_limit_stops_every_kind_of_solver_with_a_valid_best(name):
    """A limit far below what the budget takes: the solve ends early, by the Problem's
    deadline and no code of the solver's own, with its best so far, and says so."""
    result = _time_limited(name).solve(PAPER, budget=20_000, seed=0, time_limit=1e-3)
    assert result.stopped_by == "time" and result.time_limit == 1e-3
    assert result.budget == 20_000 and 1 <= result.evaluations < 20_000
    replay = simulate(PAPER, result.sequence)
    assert replay.score == result.score and replay.outcome == result.outcome
    assert result.history[-1][0] == result.evaluations
    assert min(score for _, score in result.history) == result.score
    summary = result.to_dict()
    assert (summary["budget"], summary["time_limit"], summary["stopped_by"]) == (
        20_000, 1e-3, "time",
    )  # fmt: skip


def test_stopped_by_says_budget_or_the_solvers_own_rule():
    spent = get_solver("random", batch_size=64).solve("paper", budget=BUDGET, seed=1)
    assert spent.stopped_by == "budget" and spent.time_limit is None
    roomy = get_solver("random", batch_size=64).solve("paper", budget=BUDGET, time_limit=600)
    assert roomy.stopped_by == "budget" and roomy.time_limit == 600.0
    own = get_solver("constant").solve("paper", budget=BUDGET, seed=1)  # P of 200
    assert own.evaluations == 3 and own.stopped_by is None


@pytest.mark.parametrize("bad", [0, -1.0, math.inf, math.nan, True, "5"])
def test_solve_rejects_a_bad_time_limit(bad):
    with pytest.raises(ValueError, match="time_limit"):
        get_solver("random").solve("paper", budget=10, time_limit=bad)


def test_the_deadline_refuses_new_work_but_never_the_first_nor_a_booking():
    problem = make_problem(10)
    problem.time_limit, problem.deadline = 1.0, -math.inf  # long past
    problem.evaluate(np.full((1, 20), 2))  # the first evaluation is never refused
    assert problem.evaluations == 1 and problem.stopped_by is None
    problem.evaluate(np.full((1, 20), 2))  # a known sequence costs nothing: answered
    problem.charge(2)  # books work already done: counted
    assert problem.evaluations == 3
    fresh = np.full((2, 20), 1)
    with pytest.raises(BudgetExhausted, match="time limit of 1 s"):
        problem.evaluate(fresh)
    with pytest.raises(TimeLimitReached):
        problem.evaluate(fresh)
    assert problem.evaluations == 3 and problem.stopped_by == "time"
    problem.evaluate(fresh[:1], closing=True)  # what a batch begun before it produced
    assert problem.evaluations == 4


def test_the_solvers_page_lists_every_built_in_solver_with_its_default_budget():
    """docs/solvers.md's table of built-in solvers names each one, with the budget its
    ``default_budget`` gives on the paper scenario (a new solver without a row fails)."""
    from pathlib import Path

    from optimizers.solvers.registry import _BUILTINS, solver_class

    page = (Path(__file__).parents[1] / "docs" / "solvers.md").read_text(encoding="utf-8")
    table = page.split("## The built-in solvers", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in table.splitlines()[2:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        for name in cells[0].replace("`", "").split(","):
            rows[name.strip()] = cells[3]
    assert set(rows) == set(_BUILTINS)
    paper = load_scenario("paper")
    for name in ("annealing", "mcts", "optuna-tpe", "nevergrad", "receding", "random"):
        budget = solver_class(name)().default_budget(paper)
        assert f"{budget:,}".replace(",", " ") in rows[name], name
