"""``Solver.failed_prefixes``: a sequence that starts with the genes of a rollout that failed
within them is scored from memory at no cost, with the score its own rollout gives; off by
default (on in ``annealing``), and then every distinct sequence is one rollout, as before."""

from __future__ import annotations

import importlib.util
import random

import numpy as np
import pytest

from optimizers.benchmark.suite import load_suite
from optimizers.solvers.base import Problem
from optimizers.solvers.registry import get_solver
from ua_env.rollouts.batch import simulate_batch


@pytest.fixture(scope="module")
def four_segment():
    return load_suite("ua-bench-v3").select(["four-segment"]).entries[0].scenario


def problem(scenario, failed_prefixes):
    return Problem(scenario, 10_000, True, np.random.default_rng(0), random.Random(0),
                   failed_prefixes=failed_prefixes)  # fmt: skip


def children(scenario, n=120, seed=1):
    """Random sequences (most fail early on four-segment), then each with its last 8 and
    its last 12 genes redrawn."""
    rng = np.random.default_rng(seed)
    k = scenario.n_intervals
    parents = rng.integers(0, 6, (n, k))
    late, later = parents.copy(), parents.copy()
    late[:, -8:] = rng.integers(0, 6, (n, 8))
    later[:, -12:] = rng.integers(0, 6, (n, 12))
    return parents, np.vstack([late, later])


def test_a_known_failed_prefix_scores_as_its_rollout_and_costs_nothing(four_segment):
    parents, kids = children(four_segment)
    on, off = problem(four_segment, True), problem(four_segment, False)
    for p in (on, off):
        p.evaluate(parents)
    scores = on.evaluate(kids)
    assert scores.tolist() == simulate_batch(four_segment, kids).score.tolist()  # exact
    assert scores.tolist() == off.evaluate(kids).tolist()
    distinct = len({row.tobytes() for row in kids} - {row.tobytes() for row in parents})
    assert off.evaluations - len(parents) == distinct  # off: every new sequence a rollout
    assert on.evaluations - len(parents) < distinct / 2  # most of them failed early


def test_annealing_on_by_default_repeats_by_seed_within_its_budget(four_segment):
    assert not any(get_solver(n).failed_prefixes for n in ("mcts", "random"))
    assert get_solver("annealing").failed_prefixes is True  # its default (docs/solvers.md)
    runs = [get_solver("annealing").solve(four_segment, seed=3, budget=300) for _ in range(2)]
    assert runs[0].sequence.tolist() == runs[1].sequence.tolist()
    assert runs[0].history == runs[1].history
    assert all(r.evaluations <= 300 for r in runs)
    plain = get_solver("annealing", failed_prefixes=False).solve(four_segment, seed=3, budget=300)
    assert plain.history != runs[0].history  # the free failures change the search
    with pytest.raises(ValueError, match="failed_prefixes must be True or False"):
        get_solver("annealing", failed_prefixes=1)


def test_the_robust_objective_scores_every_sequence(four_segment):
    def run(failed_prefixes, **robust):
        solver = get_solver("annealing")
        solver.failed_prefixes = failed_prefixes
        return solver.solve(four_segment, seed=0, budget=60, **robust).history

    # one plant's failure says nothing of another's: with robust, on is off
    assert run(True, robust={"models": 2}) == run(False, robust={"models": 2})
    assert run(True) != run(False)  # the nominal objective it does change


#: The search solvers: ``failed_prefixes`` is a constructor setting of each (the leaderboard's
#: --solver-settings passes constructor arguments), with its default.
SEARCH_DEFAULTS = {"ga": True, "annealing": True, "mcts": False, "nevergrad": True,
                   "receding": True}  # fmt: skip


@pytest.mark.parametrize("name", sorted(SEARCH_DEFAULTS))
def test_a_constructor_setting_of_every_search_solver(name, four_segment):
    if name == "nevergrad":
        pytest.importorskip("nevergrad")
    assert get_solver(name).failed_prefixes is SEARCH_DEFAULTS[name]
    with pytest.raises(ValueError, match="failed_prefixes must be True or False"):
        get_solver(name, failed_prefixes="yes")
    flip = not SEARCH_DEFAULTS[name]
    runs = [get_solver(name, failed_prefixes=flip).solve(four_segment, seed=5, budget=200)
            for _ in range(2)]  # fmt: skip
    default = get_solver(name).solve(four_segment, seed=5, budget=200)
    assert runs[0].history == runs[1].history  # a seed repeats a run
    assert runs[0].sequence.tolist() == runs[1].sequence.tolist()
    assert all(r.evaluations <= 200 for r in [*runs, default])  # within the budget
    assert runs[0].history != default.history  # the setting reaches the search


def test_off_is_the_attribute_off(four_segment):
    """The constructor's False and the class attribute's False (the one way to set it
    before it was a constructor setting) run the same search."""
    by_attribute = get_solver("mcts")
    by_attribute.failed_prefixes = False
    by_setting = get_solver("mcts", failed_prefixes=False)
    runs = [s.solve(four_segment, seed=2, budget=150) for s in (by_attribute, by_setting)]
    assert runs[0].history == runs[1].history
    assert runs[0].sequence.tolist() == runs[1].sequence.tolist()


def test_board_rows_from_before_the_settings_are_read_as_they_ran():
    """A leaderboard row written before ``failed_prefixes`` (or ``nevergrad``'s ``polish``)
    existed ran without them: kept where the default still does that, refused where the
    default changed (``nevergrad``'s ``polish``, 0.1 since, and ``failed_prefixes``,
    ``repair`` and ``max_asked``, and the ``failed_prefixes`` of ``ga`` and ``receding``,
    on since; docs/solvers.md)."""
    from optimizers.benchmark.leaderboard.jobs import Job, resolved_settings, stale_settings

    def verdict(name):
        job = Job(name, "paper", load_suite("ua-bench-v3")["last-passage"].scenario, seed=0,
                  budget=10, settings={})  # fmt: skip
        now = resolved_settings(get_solver(name))
        added = get_solver(name).ADDED_SETTINGS  # the settings such a row lacks
        before = {k: v for k, v in now.items() if k not in added}
        return stale_settings([job], {job.key: {"resolved_settings": before}})

    assert verdict("mcts") == {}
    assert verdict("ga") == {"ga": ["failed_prefixes"]}  # on by default since 2026-12-24
    assert verdict("receding") == {"receding": ["failed_prefixes"]}  # since 2026-12-25
    if importlib.util.find_spec("nevergrad") is not None:
        assert verdict("nevergrad") == {  # the defaults of 2026-12-24 (docs/solvers.md)
            "nevergrad": ["failed_prefixes", "max_asked", "polish", "repair"]
        }
