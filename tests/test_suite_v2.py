"""``ua-bench-v2``: every scenario earns its place, replayed from what the file stores.

The file stores, per scenario, the best-known sequence, the obstacle-free optimum and the
random-search scores (``python -m optimizers.benchmark.suite_v2`` finds them).
These tests replay them with the engine and check the suite's rules against the replays, not
against the stored verdicts alone.
"""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import pytest

from optimizers.benchmark.branch_and_bound import sequences_within
from optimizers.benchmark.suite import SUITE_V1, load_suite
from optimizers.benchmark.suite_v2 import (
    MIN_RANDOM_GAP,
    PENDING,
    SUITE_BUDGET,
    SUITE_V2,
    failed_checks,
    markdown_table,
    obstacle_free,
    scenarios_v2,
)
from optimizers.cli.leaderboard import parse_args
from optimizers.solvers.registry import get_solver
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Circle, Polygon, ScenarioError, Segment
from ua_env.scenarios.scene import Scene

SUITE = load_suite(SUITE_V2)
IDS = SUITE.ids()


def test_the_file_holds_what_the_builder_constructs():
    """The stored scenarios are the hand-placed ones, so an edit that moves one shows."""
    built = scenarios_v2()
    assert SUITE.name == built.name and SUITE.version == built.version
    assert [(e.id, e.purpose, e.scenario) for e in SUITE.entries] == [
        (e.id, e.purpose, e.scenario) for e in built.entries
    ]
    assert 10 <= len(IDS) <= 20  # the default leaderboard must stay within 15 min


def test_every_scenario_has_its_records_and_v1_loads_without_them():
    for entry in SUITE.entries:
        assert entry.best_known is not None and entry.best_known_energy == entry.best_known.energy
        assert entry.best_known.solver and entry.best_known.date
        assert entry.obstacle_free is not None and entry.random_search is not None
        assert failed_checks(entry) == []
    v1 = load_suite(SUITE_V1)
    assert all(e.best_known is None and e.best_known_energy is None for e in v1.entries)


def test_it_covers_what_users_plan_for():
    scenarios = [e.scenario for e in SUITE.entries]
    three_link = {s.arm.passive for s in scenarios if s.n_joints == 3}
    assert {(0,), (1,), (2,)} <= three_link  # one passive joint first, middle, last
    assert any(s.n_joints in (4, 5) and len(s.arm.passive) == 2 for s in scenarios)
    shapes = {type(o) for s in scenarios for o in s.obstacles}
    assert {Circle, Polygon, Segment} <= shapes
    assert {20, 50} <= {s.n_intervals for s in scenarios}
    k50 = [s for s in scenarios if s.n_intervals == 50]
    assert any(isinstance(o, Polygon | Segment) for s in k50 for o in s.obstacles)
    assert any(s.has_moving_obstacles for s in k50)
    # A moving obstacle that crosses the path: alone in its scenario, so the obstacles-
    # matter check below says that the obstacle-free optimum meets it.
    moving = [s for s in scenarios if s.has_moving_obstacles]
    assert moving and any(len(s.obstacles) == 1 for s in moving)

    # A narrow passage: two circles whose surfaces are less than 2.5 d_r apart, so a link
    # between them is within 1.25 d_r of both.
    def narrow(s):
        circles = [o for o in s.obstacles if isinstance(o, Circle)]
        return any(
            math.dist(a.center, b.center) - a.radius - b.radius < 2.5 * s.vsdm.danger_distance
            for i, a in enumerate(circles)
            for b in circles[i + 1 :]
        )

    assert sum(narrow(s) for s in scenarios) >= 2


@pytest.mark.xfail(
    bool(PENDING), strict=True, reason="the candidates of suite_v2.PENDING are not certified yet"
)
def test_it_covers_the_physical_plant():
    # Physical-plant variants: each the same obstacles and arm as a paper-model scenario.
    physical = [e for e in SUITE.entries if e.scenario.plant == "physical"]
    assert physical
    for entry in physical:
        twin = SUITE[entry.id.removesuffix("-physical")].scenario
        assert dataclasses.replace(entry.scenario, plant="paper", name=twin.name,
                                   description=twin.description) == twin  # fmt: skip
    # One physical variant per category of what users plan for (the passive joint last
    # has none: on its candidates random search comes within 5 %, docs/suites.md).
    scenarios = [e.scenario for e in physical]
    assert {(0,), (1,)} <= {s.arm.passive for s in scenarios if s.n_joints == 3}
    assert any(len(s.arm.passive) == 2 for s in scenarios)
    assert {Circle, Polygon, Segment} <= {type(o) for s in scenarios for o in s.obstacles}
    assert any(s.has_moving_obstacles for s in scenarios)
    assert {20, 50} <= {s.n_intervals for s in scenarios}


def test_the_pending_candidates_are_valid_scenarios_outside_the_file():
    """Each candidate builds (the geometry checks of Scenario pass: the box of k50-box is
    the one a polygon contact in line with a link end used to reject) and is not stored."""
    candidates = scenarios_v2(pending=True)
    assert set(PENDING) <= set(candidates.ids()) and not set(PENDING) & set(IDS)
    for sid in PENDING:
        s, n = candidates[sid].scenario, candidates[sid].scenario.n_joints
        scene = Scene(s)
        assert scene.min_clearance(s.start[:n], 0.0) > s.vsdm.danger_distance
        assert scene.min_clearance(s.goal[:n], s.horizon) > s.vsdm.danger_distance


def test_start_and_goal_are_clear_of_every_obstacle_by_more_than_d_r():
    """The obstacles are in the way, not on the start or the goal."""
    for entry in SUITE.entries:
        s, n = entry.scenario, entry.scenario.n_joints
        scene = Scene(s)
        d_r = s.vsdm.danger_distance
        assert scene.min_clearance(s.start[:n], 0.0) > d_r
        assert scene.min_clearance(s.goal[:n], s.horizon) > d_r


@pytest.mark.parametrize("scenario_id", IDS)
def test_best_known_sequence_replays_to_its_energy(scenario_id):
    entry = SUITE[scenario_id]
    best = entry.best_known
    result = simulate(entry.scenario, best.sequence)
    assert result.completed
    assert result.energy == pytest.approx(best.energy, rel=1e-9)
    bound = entry.lower_bound
    if bound is not None:
        assert bound.energy <= best.energy * (1 + 1e-9)
        if bound.optimal:
            assert bound.energy == pytest.approx(best.energy, rel=1e-9)


@pytest.mark.parametrize("scenario_id", IDS)
def test_obstacles_matter(scenario_id):
    """The obstacle-free optimum, played on the scenario, collides or enters the
    dangerous zone d_r of an obstacle."""
    entry = SUITE[scenario_id]
    free = entry.obstacle_free
    alone = simulate(obstacle_free(entry.scenario), free.sequence)
    assert alone.completed and alone.energy == pytest.approx(free.energy, rel=1e-9)
    played = simulate(entry.scenario, free.sequence)
    assert played.outcome.label == free.outcome
    assert played.min_clearance == pytest.approx(free.min_clearance, abs=1e-12)
    d_r = entry.scenario.vsdm.danger_distance
    assert played.outcome.label == "collision" or played.min_clearance < d_r


def _random_gap_holds(scenario_id, seeds):
    """v2's records predate goal reaching (docs/suites.md): its random searches scored a
    completed miss at its energy, as the scenario does with goal_tolerance = inf."""
    entry = SUITE[scenario_id]
    stored = dict(zip(entry.random_search.seeds, entry.random_search.scores, strict=True))
    assert entry.random_search.budget == SUITE_BUDGET
    as_recorded = dataclasses.replace(entry.scenario, goal_tolerance=math.inf)
    for seed in seeds:
        score = get_solver("random").solve(as_recorded, budget=SUITE_BUDGET, seed=seed).score
        assert score == pytest.approx(stored[seed], rel=1e-12)
        assert score >= (1 + MIN_RANDOM_GAP) * entry.best_known_energy


def test_random_search_ends_well_above_the_best_known_on_one_scenario():
    """The fast variant: one scenario, one seed (the slow test runs them all)."""
    _random_gap_holds("last-passage", [0])


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", IDS)
def test_random_search_ends_well_above_the_best_known(scenario_id):
    _random_gap_holds(scenario_id, range(5))


@pytest.mark.slow
@pytest.mark.parametrize(
    "scenario_id", [i for i in IDS if SUITE[i].lower_bound and SUITE[i].lower_bound.optimal]
)
def test_a_certified_optimum_is_the_least_e_branch_and_bound_finds(scenario_id):
    entry = SUITE[scenario_id]
    result = sequences_within(entry.scenario, entry.lower_bound.threshold)
    assert not result.none_within
    assert result.energies[0] == pytest.approx(entry.best_known_energy, rel=1e-9)


def test_failed_checks_names_a_scenario_that_does_not_earn_its_place():
    entry = SUITE["last-passage"]
    d_r = entry.scenario.vsdm.danger_distance
    harmless = dataclasses.replace(
        entry,
        obstacle_free=dataclasses.replace(
            entry.obstacle_free, outcome="completed", min_clearance=d_r
        ),
    )
    assert any("do not matter" in p for p in failed_checks(harmless))
    close = 1.04 * entry.best_known_energy
    easy = dataclasses.replace(
        entry, random_search=dataclasses.replace(entry.random_search, scores=(close,) * 5)
    )
    assert any("random search" in p for p in failed_checks(easy))


def test_a_record_with_an_unknown_key_is_refused(tmp_path):
    packaged = resources.files("optimizers") / "benchmark" / "suites" / f"{SUITE_V2}.toml"
    text = packaged.read_text("utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[scenarios.best_known]\n", "[scenarios.best_known]\nfoo = 1\n", 1))
    with pytest.raises(ScenarioError, match="foo"):
        load_suite(bad)


def test_the_leaderboard_selects_it_by_name():
    args = parse_args(["--suite", SUITE_V2, "--scenarios", "k50-circle", "--solvers", "random"])
    assert args.suite_obj.name == SUITE_V2 and args.suite_obj.ids() == ["k50-circle"]
    assert args.suite_obj["k50-circle"].best_known_energy == SUITE["k50-circle"].best_known_energy


def test_the_docs_table_is_the_stored_file():
    """docs/suites.md shows what ``python -m optimizers.benchmark.suite_v2 --table`` prints."""
    docs = Path(__file__).resolve().parents[1] / "docs" / "suites.md"
    assert markdown_table(SUITE) in docs.read_text(encoding="utf-8")
