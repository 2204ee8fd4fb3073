"""``ua-bench-v3``: every scenario feasible and discriminating, replayed from the file.

No search runs here: the best-known plans and the obstacle-free optima are replayed with
the engine, and the suite's rules are checked against the replays and the stored records
(``python -m optimizers.benchmark.suite_v3`` found them).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from optimizers.benchmark.suite import SUITE_V1, load_suite
from optimizers.benchmark.suite_v2 import MIN_RANDOM_GAP, SUITE_V2
from optimizers.benchmark.suite_v3 import (
    RANDOM_SEEDS,
    SUITE_BUDGET,
    SUITE_V3,
    failed_checks,
    markdown_table,
    obstacle_free,
    scenarios_v3,
)
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Circle, Polygon, Segment
from ua_env.scenarios.scene import Scene

SUITE = load_suite(SUITE_V3)
IDS = SUITE.ids()


def test_the_file_loads_and_holds_what_the_builder_constructs():
    built = scenarios_v3(IDS)
    assert SUITE.name == SUITE_V3 and SUITE.version == built.version
    assert [(e.id, e.purpose, e.scenario) for e in SUITE.entries] == [
        (e.id, e.purpose, e.scenario) for e in built.entries
    ]
    assert 6 <= len(IDS) <= 14


def test_v1_and_v2_still_load():
    v1, v2 = load_suite(SUITE_V1), load_suite(SUITE_V2)
    assert len(v1.entries) == 17 and len(v2.entries) == 18
    assert all(e.best_known is None for e in v1.entries)
    assert all(e.best_known.seed is None and e.reference_pool is None for e in v2.entries)


def test_every_scenario_passes_its_checks_from_the_stored_records():
    for entry in SUITE.entries:
        assert failed_checks(entry) == [], entry.id


def test_it_covers_most_of_what_v2_covers():
    scenarios = [e.scenario for e in SUITE.entries]
    assert {(1,), (2,)} <= {s.arm.passive for s in scenarios if s.n_joints == 3}
    assert any(len(s.arm.passive) == 2 for s in scenarios)
    assert {Circle, Segment} <= {type(o) for s in scenarios for o in s.obstacles}
    assert any(s.has_moving_obstacles for s in scenarios)
    assert {(20, 0.5), (50, 0.2)} <= {(s.n_intervals, s.switch_interval) for s in scenarios}
    assert {"paper", "physical"} <= {s.plant for s in scenarios}


def test_it_covers_the_passive_joint_first_and_a_polygon():
    scenarios = [e.scenario for e in SUITE.entries]
    assert (0,) in {s.arm.passive for s in scenarios if s.n_joints == 3}
    assert Polygon in {type(o) for s in scenarios for o in s.obstacles}


def test_start_and_goal_are_clear_of_every_obstacle_by_more_than_d_r():
    for entry in SUITE.entries:
        s, n = entry.scenario, entry.scenario.n_joints
        scene = Scene(s)
        assert scene.min_clearance(s.start[:n], 0.0) > s.vsdm.danger_distance
        assert scene.min_clearance(s.goal[:n], s.horizon) > s.vsdm.danger_distance


@pytest.mark.parametrize("scenario_id", IDS)
def test_the_best_known_plan_reaches_the_goal_collision_free(scenario_id):
    """Feasible: the stored plan replays to its stored E and ends within the tolerance."""
    entry = SUITE[scenario_id]
    best = entry.best_known
    played = simulate(entry.scenario, best.sequence)
    assert played.completed and played.reached_goal
    assert played.min_clearance > 0
    assert played.energy == pytest.approx(best.energy, rel=1e-9)
    assert played.max_angle_error == pytest.approx(best.final_error, abs=1e-12)
    assert played.max_angle_error <= entry.scenario.goal_tolerance == 0.05


@pytest.mark.parametrize("scenario_id", IDS)
def test_the_obstacle_free_optimum_fails_there(scenario_id):
    """Discriminating: the obstacle-free optimum, played on the scenario, collides, enters
    d_r or misses the goal, as stored."""
    entry = SUITE[scenario_id]
    free = entry.obstacle_free
    alone = simulate(obstacle_free(entry.scenario), free.sequence)
    assert alone.completed and alone.energy == pytest.approx(free.energy, rel=1e-9)
    played = simulate(entry.scenario, free.sequence)
    assert played.outcome.label == free.outcome
    assert played.min_clearance == pytest.approx(free.min_clearance, abs=1e-12)
    assert played.max_angle_error == pytest.approx(free.final_error, abs=1e-12)
    d_r = entry.scenario.vsdm.danger_distance
    assert not played.completed or played.min_clearance < d_r or not played.reached_goal


@pytest.mark.parametrize("scenario_id", IDS)
def test_random_search_ends_well_above_the_best_known_and_bounds_hold(scenario_id):
    entry = SUITE[scenario_id]
    rnd, best = entry.random_search, entry.best_known
    assert rnd.budget == SUITE_BUDGET and rnd.seeds == RANDOM_SEEDS
    assert all(s >= (1 + MIN_RANDOM_GAP) * best.energy for s in rnd.scores)
    bound = entry.lower_bound
    if bound is not None:
        assert bound.energy <= best.energy * (1 + 1e-9)
        assert bound.scope in ("completed", "goal-reaching")
        if bound.optimal:
            assert bound.energy == pytest.approx(best.energy, rel=1e-9)


@pytest.mark.parametrize("scenario_id", IDS)
def test_the_best_known_is_the_best_goal_reaching_run_of_the_pool(scenario_id):
    entry = SUITE[scenario_id]
    pool, best = entry.reference_pool, entry.best_known
    assert {"receding", "ga"} <= set(pool.solvers)
    runs = list(zip(pool.solvers, pool.budgets, pool.seeds, pool.scores, pool.final_errors,
                    strict=True))  # fmt: skip
    reaching = [r for r in runs if r[4] <= entry.scenario.goal_tolerance]
    assert reaching
    least = min(r[3] for r in reaching)
    if best.solver == "branch_and_bound":
        assert best.energy < least
    else:
        assert (best.solver, best.budget, best.seed) in [r[:3] for r in reaching]
        assert best.energy == pytest.approx(least, rel=1e-9)
        assert best.seed in best.seeds
    assert all(math.isfinite(s) and s > 0 for s in pool.scores)


def test_the_docs_table_is_the_stored_file():
    docs = Path(__file__).resolve().parents[1] / "docs" / "suites.md"
    assert markdown_table(SUITE) in docs.read_text(encoding="utf-8")
