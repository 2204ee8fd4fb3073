"""``stale_settings``: a resumed board refuses rows made under other defaults, and reads
a row written before a setting existed as its solver's ``ADDED_SETTINGS`` says: a new
option that keeps the old behaviour by default keeps the old rows, one that changes it
does not (docs/training.md, "ua-leaderboard: every solver on the benchmark suite")."""

from __future__ import annotations

import pytest

import ua_env
from optimizers.benchmark.leaderboard.jobs import Job, resolved_settings, stale_settings
from optimizers.solvers.registry import get_solver

pytest.importorskip("ompl")
SCENARIO = ua_env.load_scenario("paper")


def _job(**settings) -> Job:
    return Job("ompl-rrt", "paper", SCENARIO, seed=0, budget=10, settings=settings)


def _row_before_reuse(job: Job) -> dict:
    """The row ``job`` wrote before ``reuse`` existed: its settings then, without it."""
    settings = resolved_settings(get_solver(job.solver, **job.solver_settings))
    return {"resolved_settings": {k: v for k, v in settings.items() if k != "reuse"}}


def test_a_setting_added_with_the_old_behaviour_as_default_keeps_old_rows():
    job = _job()
    assert get_solver("ompl-rrt").ADDED_SETTINGS == {"reuse": True}
    assert stale_settings([job], {job.key: _row_before_reuse(job)}) == {}


def test_a_row_made_before_a_setting_is_not_reused_for_another_value_of_it():
    job = _job(reuse=False)  # asked for explicitly: the row's key holds it ...
    row = _row_before_reuse(job)  # ... and a row of that key without it (forged) ran reusing
    assert stale_settings([job], {job.key: row}) == {"ompl-rrt": ["reuse"]}


def test_a_changed_default_still_refuses_old_rows():
    job = _job()
    row = {"resolved_settings": {**_row_before_reuse(job)["resolved_settings"],
                                 "angle_cells": 8}}  # fmt: skip
    assert stale_settings([job], {job.key: row}) == {"ompl-rrt": ["angle_cells"]}


def test_fields_added_to_a_settings_record_keep_old_rows():
    """``mpc`` keeps its settings in one record; a row written before ``identify_delay``,
    ``rescue_budget``, ``lost_rescue``, ``verify_delay`` and ``goal_band`` existed lacks them
    there and ran as their defaults do, while a changed field of the record still refuses
    it."""
    job = Job("mpc", "paper", SCENARIO, seed=0, budget=10, settings={})
    record = resolved_settings(get_solver("mpc"))["settings"]
    added = get_solver("mpc").ADDED_SETTINGS["settings"]
    before = {k: v for k, v in record.items() if k not in added}
    assert len(before) == len(record) - 5
    assert stale_settings([job], {job.key: {"resolved_settings": {"settings": before}}}) == {}
    changed = {"settings": {**before, "replan_budget": 12}}
    assert stale_settings([job], {job.key: {"resolved_settings": changed}}) == {"mpc": ["settings"]}
