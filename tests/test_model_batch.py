"""Per-row models in one compiled batch (ua_env.physics.model_batch) against each model alone.

Row b of a batch of many scenarios must equal the rollout of scenario b on its own, to the
last bit: over the built-in scenarios that share a structure and over 50 random layouts
(which differ in their number of obstacles, hence in the padded slots), for whole sequences
(``simulate_batch``) and single intervals (``advance_states``), and for true plants that
differ from one nominal controller (``compile_model(nominal, plant=true)``).
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import pytest

import ua_env
from ua_env.physics.model import Disturbances, compile_model, psc_subsets
from ua_env.physics.model_batch import StructureError, row_model, set_row, stack_models
from ua_env.scenarios.layouts import seeded_layout

FIELDS = ("outcome", "energy", "score", "steps", "min_clearance", "final_state")


def random_sequences(scenario, rows, seed):
    controllers = len(psc_subsets(scenario.n_joints, len(scenario.arm.active)))
    return np.random.default_rng(seed).integers(0, controllers, (rows, scenario.n_intervals))


def assert_rows_equal(batch, singles):
    for b, single in enumerate(singles):
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(batch, field)[b], getattr(single, field)[0])


def structure_groups():
    """The built-in scenarios grouped by structure (joints, passive joints, time grid)."""
    groups = defaultdict(list)
    for name in ua_env.builtin_scenarios():
        s = ua_env.load_scenario(name)
        groups[(s.arm.passive, s.n_joints, s.time_step, s.n_steps, s.steps_per_interval)].append(s)
    return list(groups.values())


@pytest.mark.parametrize("virtual_force", [True, False])
def test_builtin_scenarios_in_one_batch_equal_each_alone(virtual_force):
    grouped = 0
    for group in structure_groups():
        rows = [random_sequences(s, 1, seed)[0] for seed, s in enumerate(group)]
        sequences = np.array(rows)
        batch = ua_env.simulate_batch(group, sequences, virtual_force=virtual_force)
        singles = [
            ua_env.simulate_batch(s, seq[None], virtual_force=virtual_force)
            for s, seq in zip(group, rows, strict=True)
        ]
        assert_rows_equal(batch, singles)
        grouped += len(group) > 1
    assert grouped >= 1  # at least one group really mixed scenarios


def test_fifty_random_layouts_in_one_batch_equal_each_alone():
    base = ua_env.load_scenario("paper")
    layouts = [seeded_layout(base, seed) for seed in range(50)]
    counts = {len(layout.obstacles) for layout in layouts}
    assert len(counts) > 1  # padded slots are exercised
    sequences = random_sequences(base, 50, 3)
    sequences[:10] = 2  # some rows that run long
    batch = ua_env.simulate_batch(layouts, sequences, trajectories=True)
    for b, layout in enumerate(layouts):
        single = ua_env.simulate_batch(layout, sequences[b : b + 1], trajectories=True)
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(batch, field)[b], getattr(single, field)[0])
        np.testing.assert_array_equal(batch.trajectories[b], single.trajectories[0])
    # One sequence broadcast over every layout.
    broadcast = ua_env.simulate_batch(layouts, sequences[:1])
    np.testing.assert_array_equal(
        broadcast.energy[3], ua_env.simulate(layouts[3], sequences[0]).energy
    )


def test_advance_states_per_row_equals_each_alone():
    base = ua_env.load_scenario("paper")
    layouts = [seeded_layout(base, seed) for seed in range(12)]
    rng = np.random.default_rng(4)
    states = np.concatenate([rng.uniform(0.0, 1.0, (12, 3)), rng.normal(0.0, 0.5, (12, 3))], 1)
    pscs = rng.integers(0, 3, 12)
    together = ua_env.advance_states(
        stack_models([compile_model(s) for s in layouts]), states, 5, pscs
    )
    for b, layout in enumerate(layouts):
        alone = ua_env.advance_states(layout, states[b : b + 1], 5, pscs[b : b + 1])
        np.testing.assert_array_equal(together.state[b], alone.state[0])
        np.testing.assert_array_equal(together.energy[b], alone.energy[0])
        np.testing.assert_array_equal(together.outcome[b], alone.outcome[0])
        np.testing.assert_array_equal(together.min_clearance[b], alone.min_clearance[0])


def true_plant(nominal, rng, spread):
    arm = nominal.arm
    scale = lambda values: tuple(v * (1 + rng.uniform(-spread, spread)) for v in values)  # noqa: E731
    lengths = scale(arm.lengths)
    com = tuple(
        min(c * (1 + rng.uniform(-spread, spread)), l)
        for c, l in zip(arm.com, lengths, strict=True)
    )
    true_arm = dataclasses.replace(
        arm, masses=scale(arm.masses), lengths=lengths, com=com, inertias=scale(arm.inertias)
    )
    return dataclasses.replace(nominal, arm=true_arm)


def test_true_plants_per_row_under_one_nominal_controller():
    nominal = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    rng = np.random.default_rng(9)
    plants = [true_plant(nominal, rng, 0.05) for _ in range(8)]
    models = [
        compile_model(nominal, plant=p, disturbances=Disturbances(q_noise=1e-3, seed=i))
        for i, p in enumerate(plants)
    ]
    sequence = np.array([[2, 2, 2, 1, 2, 0, 2, 2, 1, 0, 1, 0, 2, 0, 1, 2, 0, 1, 2, 1]])
    batch = ua_env.simulate_batch(stack_models(models), sequence)
    singles = [ua_env.simulate_batch(m, sequence) for m in models]
    assert_rows_equal(batch, singles)
    assert len(set(batch.energy.tolist())) == 8  # the plants differ
    # The controller is the nominal one: its gains and the nominal arm, in every row.
    row = row_model(stack_models(models), 3)
    np.testing.assert_array_equal(row.coupling, compile_model(nominal).coupling)
    assert not np.array_equal(row.plant_coupling, row.coupling)


def test_row_model_rebuilds_every_field():
    base = ua_env.load_scenario("paper")
    models = [compile_model(seeded_layout(base, s)) for s in range(4)]
    models.append(compile_model(ua_env.load_scenario("three-obstacles")))
    batch = stack_models(models, capacity=5)
    for b, model in enumerate(models):
        row = row_model(batch, b)
        assert row._fields == model._fields
        for name, value in zip(model._fields, model, strict=True):
            got = getattr(row, name)
            if name == "obstacle_vertices":  # padded to the batch's vertex capacity
                got = got[:, : value.shape[1]]
            np.testing.assert_array_equal(got, value, err_msg=name)


def test_structures_that_differ_are_named():
    paper = ua_env.load_scenario("paper")
    with pytest.raises(StructureError, match="number of joints"):
        ua_env.simulate_batch([paper, "four-link"], np.zeros((2, 20), dtype=np.int64))
    with pytest.raises(StructureError, match="passive joints"):
        ua_env.simulate_batch([paper, "paper-passive-first"], np.zeros((2, 20), dtype=np.int64))
    coarse = dataclasses.replace(paper, time_step=0.02)
    with pytest.raises(StructureError, match="time step"):
        stack_models([compile_model(paper), compile_model(coarse)])
    physical = dataclasses.replace(paper, plant="physical")
    with pytest.raises(StructureError, match="differ in their plant"):
        stack_models([compile_model(paper), compile_model(physical)])
    with pytest.raises(StructureError, match="row 0 and the new model differ in their plant"):
        set_row(stack_models([compile_model(paper)]), 0, compile_model(physical))
    with pytest.raises(ValueError, match="3 rows of sequences for 2 models"):
        ua_env.simulate_batch([paper, paper], np.zeros((3, 20), dtype=np.int64))
    with pytest.raises(ValueError, match="capacity 0"):
        stack_models([compile_model(paper)], capacity=0)
    with pytest.raises(ValueError, match="empty"):
        ua_env.simulate_batch([], np.zeros((1, 20), dtype=np.int64))


def test_a_true_plant_may_differ_only_in_its_arm():
    nominal = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    moved = dataclasses.replace(nominal, goal=(1.0, 1.0, 0.9, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="differs from the nominal scenario in 'goal'"):
        compile_model(nominal, plant=moved)
    heavier = true_plant(ua_env.load_scenario("paper"), np.random.default_rng(0), 0.05)
    with pytest.raises(ValueError, match="the paper plant has no separate true arm"):
        compile_model(ua_env.load_scenario("paper"), plant=heavier)
