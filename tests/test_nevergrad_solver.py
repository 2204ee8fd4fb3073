"""The ``nevergrad`` solver (docs/solvers.md, "nevergrad"): nevergrad's discrete (1+1)
strategies on the K genes, asked and told in batches.

What every solver promises is checked for it by tests/test_solvers.py (registered, seeded,
budget, the replay of the best); here what is its own: the decoding of nevergrad's
coordinates, a seed repeating a run for each offered optimiser, the budget and the time
limit, the stop after a run of repeats, one-line errors for bad settings, and goal
reaching on the paper scenario at a small budget.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers_solvers import paper_k6

from optimizers import available_solvers, get_solver
from optimizers.benchmark.suite import load_suite
from optimizers.benchmark.suite_v2 import SUITE_V2
from ua_env import simulate

pytest.importorskip("nevergrad", reason="the nevergrad solver needs the `blackbox` extra")

from optimizers.solvers.nevergrad_opt import OPTIMIZERS, decode  # noqa: E402

PASSAGE = load_suite(SUITE_V2)["last-passage"]


def test_registered_with_the_extra_named_in_its_errors():
    assert "nevergrad" in available_solvers()
    assert get_solver("nevergrad").optimizer == "PortfolioDiscreteOnePlusOne"


def test_decode_takes_the_bins_of_equal_normal_probability():
    from scipy.stats import norm

    p = 3
    edges = norm.ppf([1 / 3, 2 / 3])  # the two bin edges of three equal bins
    data = np.array([[-9.0, edges[0] - 1e-9, edges[0] + 1e-9, 0.0, edges[1] + 1e-9, 9.0]])
    assert decode(data, p).tolist() == [[0, 0, 1, 1, 2, 2]]
    assert decode(data, p).dtype == np.int64
    # A standard normal coordinate gives each PSC a third of the time.
    draws = decode(np.random.default_rng(0).standard_normal((1, 30_000)), p)
    assert np.allclose(np.bincount(draws[0], minlength=p) / draws.size, 1 / 3, atol=0.01)


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_a_seed_repeats_the_run(optimizer):
    def run(seed):
        return get_solver("nevergrad", optimizer=optimizer).solve(
            PASSAGE.scenario, budget=120, seed=seed
        )

    first, again, other = run(3), run(3), run(4)
    np.testing.assert_array_equal(first.sequence, again.sequence)
    assert first.history == again.history and first.extra == again.extra
    assert first.extra["optimizer"] == optimizer
    assert other.history != first.history  # the seed matters


@pytest.mark.parametrize("budget", [1, 7, 101])
def test_the_budget_is_respected_and_the_best_is_the_replay(budget):
    seen = []
    result = get_solver("nevergrad").solve(
        PASSAGE.scenario, budget=budget, seed=0, callback=lambda p: seen.append(p.evaluations)
    )
    assert result.evaluations == budget == max(seen)  # spent to the last evaluation
    assert result.stopped_by == "budget"
    replay = simulate(PASSAGE.scenario, result.sequence)
    assert result.score == replay.score == result.history[-1][1]


def test_the_time_limit_stops_it_after_the_first_batch():
    result = get_solver("nevergrad", batch_size=8).solve(
        PASSAGE.scenario, budget=1_000, seed=0, time_limit=1e-9
    )
    assert result.stopped_by == "time" and result.evaluations == 8


def test_it_stops_after_a_run_of_repeats_on_a_small_space():
    """paper-k6 has 3**6 = 729 sequences: a budget above that cannot be spent, and the
    search ends on its repeats instead of asking for ever."""
    result = get_solver("nevergrad", max_repeats=200).solve(paper_k6(), budget=5_000, seed=0)
    assert result.extra["stopped_by_repeats"] and result.stopped_by is None
    assert result.evaluations <= 729


def test_restarts_start_fresh_optimisers_and_keep_the_best_of_all():
    def run(**settings):
        return get_solver("nevergrad", **settings).solve(PASSAGE.scenario, budget=400, seed=2)

    never = run(restart_after=None)
    restarted, again = run(restart_after=40), run(restart_after=40)
    assert never.extra["restarts"] == 0 and get_solver("nevergrad").restart_after == 2_000
    assert restarted.extra["restarts"] >= 1  # 40 evaluations without a better score happen
    np.testing.assert_array_equal(restarted.sequence, again.sequence)  # still seeded
    assert restarted.history == again.history
    # The same first optimiser until the first restart, then other candidates.
    assert restarted.history != never.history
    assert restarted.history[0] == never.history[0]
    assert restarted.evaluations == 400 and restarted.stopped_by == "budget"
    # The result is the best over every restart, not the last optimiser's.
    assert restarted.score == min(score for _, score in restarted.history)
    assert restarted.score == simulate(PASSAGE.scenario, restarted.sequence).score


@pytest.mark.parametrize(
    "settings",
    [{"optimizer": "NGOpt"}, {"batch_size": 0}, {"max_repeats": 0}, {"batch_size": 1.5},
     {"restart_after": 0}, {"polish": 1.0}, {"polish": True}, {"failed_prefixes": 1},
     {"repair": 1}, {"max_asked": 0.5}, {"max_asked": True}, {"max_asked": float("inf")}],
)  # fmt: skip
def test_bad_settings_are_one_line_errors(settings):
    with pytest.raises(ValueError) as info:
        get_solver("nevergrad", **settings)
    message = str(info.value)
    assert "\n" not in message and next(iter(settings)) in message


def test_it_reaches_the_goal_on_the_paper_scenario_at_a_small_budget():
    """Measured 2026-12-23: budget 200 reaches the goal on seeds 0-2 (E 7.8e6-1.0e7; the
    best constant PSC completes at 9.7e6)."""
    for seed in (0, 1):
        result = get_solver("nevergrad").solve("paper", budget=200, seed=seed)
        assert result.rollout.reached_goal, (seed, result.rollout.max_angle_error)
        assert result.score == result.energy  # a goal-reaching run scores its energy


def test_polish_keeps_its_share_for_a_descent_from_the_best():
    """``polish`` (default 0.1): the optimisers stop at 1 - polish of the budget, and
    receding's iterated local search from their best spends the rest; off (0), the search
    before it. (Without failed prefixes, so that every candidate asked is a rollout and the
    cut at 150 evaluations falls between the same batches.)"""
    assert get_solver("nevergrad").polish == 0.1
    scenario = load_suite("ua-bench-v3")["last-polygon"].scenario
    before = dict(failed_prefixes=False, repair=False, max_asked=None)
    plain = get_solver("nevergrad", polish=0, **before).solve(scenario, budget=300, seed=4)
    runs = [get_solver("nevergrad", polish=0.5, **before).solve(scenario, budget=300, seed=4)
            for _ in range(2)]  # fmt: skip
    assert runs[0].history == runs[1].history  # a seed repeats a run
    assert all(r.evaluations <= 300 for r in [plain, *runs])
    # the optimisers' part is the run without polish, cut at 150 evaluations
    head = [h for h in plain.history if h[0] <= 150]
    assert runs[0].history[: len(head)] == head
    assert "polish_improvements" in runs[0].extra and "polish_improvements" not in plain.extra
    assert runs[0].evaluations > 150 and runs[0].score <= min(s for _, s in head)


def _four_segment_problem(failed_prefixes=True):
    """A real :class:`Problem` on ``four-segment`` after 64 random sequences (with
    ``failed_prefixes``: their failures in its memory)."""
    import random

    from optimizers.solvers.base import Problem

    scenario = load_suite("ua-bench-v3")["four-segment"].scenario
    problem = Problem(scenario=scenario, budget=1_000, virtual_force=True,
                      rng=np.random.default_rng(0), py_random=random.Random(0),
                      failed_prefixes=failed_prefixes)  # fmt: skip
    draws = np.random.default_rng(0).integers(0, problem.n_controllers, (64, 20))
    problem.evaluate(draws)
    return problem, draws


def test_repair_redraws_the_gene_of_a_known_failure_among_the_others():
    from optimizers.solvers.nevergrad_opt import repair_failing_genes

    problem, draws = _four_segment_problem()
    dead = [row for row in draws if problem.failed_prefix(row)]
    assert dead  # random sequences fail on four-segment
    n = problem.n_controllers
    for row in dead:
        end = problem.failed_prefix(row)
        repaired = row.copy()
        coordinates = np.array([_middle(g, n) for g in row])
        assert repair_failing_genes(problem, repaired, coordinates)
        # the genes before the failing one are kept, that one changed, no known failure left
        assert repaired[: end - 1].tolist() == row[: end - 1].tolist()
        assert repaired[end - 1] != row[end - 1]
        assert problem.failed_prefix(repaired) == 0
        assert decode(coordinates[None], n)[0].tolist() == repaired.tolist()
        before = problem.evaluations
        problem.evaluate(repaired[None])  # a real candidate: it costs an evaluation
        assert problem.evaluations == before + 1
    # with no failure known a row is left as it is
    fresh, _ = _four_segment_problem(failed_prefixes=False)
    kept, coordinates = dead[0].copy(), np.zeros(20)
    assert not repair_failing_genes(fresh, kept, coordinates)
    assert kept.tolist() == dead[0].tolist() and not coordinates.any()


def _middle(psc, n):
    from optimizers.solvers.nevergrad_opt import _bin_middle

    return _bin_middle(int(psc), n)


def test_repair_tells_nevergrad_only_real_candidates():
    """With ``failed_prefixes``, nevergrad without ``repair`` asks and tells several
    candidates an evaluation, most of them known failures answered from memory; with it
    about one, and a seed still repeats the run. Without ``failed_prefixes`` no failure is
    known, and ``repair`` changes nothing."""
    defaults = get_solver("nevergrad")
    assert (defaults.failed_prefixes, defaults.repair, defaults.max_asked) == (True, True, 4)
    scenario = load_suite("ua-bench-v3")["four-segment"].scenario

    def run(**settings):
        return get_solver("nevergrad", **settings).solve(scenario, budget=400, seed=100)

    free, fixed, again = (run(failed_prefixes=True, repair=False, max_asked=None),
                          run(failed_prefixes=True, repair=True),
                          run(failed_prefixes=True, repair=True))  # fmt: skip
    assert free.extra["asked"] > 1.5 * free.evaluations
    assert fixed.extra["asked"] < 1.3 * fixed.evaluations and fixed.extra["repaired"] > 0
    assert fixed.history == again.history and fixed.extra == again.extra
    np.testing.assert_array_equal(fixed.sequence, again.sequence)
    assert fixed.score == simulate(scenario, fixed.sequence).score
    plain, idle = run(failed_prefixes=False, repair=False), run(failed_prefixes=False)
    assert idle.history == plain.history and idle.extra["repaired"] == 0
    np.testing.assert_array_equal(idle.sequence, plain.sequence)


def test_max_asked_bounds_the_candidates_and_leaves_the_rest_to_the_polish():
    """With ``failed_prefixes`` nevergrad asks several candidates an evaluation (above);
    ``max_asked`` 1 stops its optimisers once one candidate per evaluation of the budget
    was asked (the last batch may pass it by less than a batch), and the polish then
    spends what is left. Without it nothing changes, and the extra says nothing of it."""
    scenario = load_suite("ua-bench-v3")["four-segment"].scenario

    def run(**settings):
        return get_solver("nevergrad", failed_prefixes=True, repair=False, **settings).solve(
            scenario, budget=400, seed=100
        )

    capped, free = run(max_asked=1), run(max_asked=None)
    assert capped.extra["stopped_by_asks"] and "stopped_by_asks" not in free.extra
    assert 400 <= capped.extra["asked"] < 400 + 16 < free.extra["asked"]
    assert capped.extra["polish_improvements"] >= 0 and capped.evaluations <= 400
    again = run(max_asked=1)
    assert again.history == capped.history and again.extra == capped.extra
    assert capped.score == simulate(scenario, capped.sequence).score
    assert run(max_asked=1000).history == free.history  # a limit never reached: the same run
