"""The [uncertainty] table and the sampled plants: validation naming the field, the TOML
round trip, reproducible draws and the held-out set that no training seed reaches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ua_env
from ua_env.physics.model import compile_model
from ua_env.rollouts import sampling
from ua_env.rollouts.sampling import draw_plants, draw_seed_sequence, sample_models
from ua_env.scenarios.scenario import ScenarioError, Uncertainty, builtin_scenarios

FIVE_PERCENT = {"masses": 0.05, "lengths": 0.05, "com": 0.05, "inertias": 0.05}


@pytest.fixture(scope="module")
def physical():
    return dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")


def _table(physical, **table):
    data = physical.to_dict()
    data["uncertainty"] = table
    return ua_env.Scenario.from_dict(data)


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ({"masses": -0.1}, "uncertainty.masses must be >= 0"),
        ({"lengths": 1.0}, "uncertainty.lengths = 1.0 is a relative range and must be below 1"),
        ({"com": 2.5}, "uncertainty.com = 2.5"),
        ({"inertias": float("nan")}, "uncertainty.inertias must be finite"),
        ({"q_noise": float("inf")}, "uncertainty.q_noise must be finite"),
        ({"qd_noise": -1e-3}, "uncertainty.qd_noise must be >= 0"),
        ({"torque_noise": "0.1"}, "uncertainty.torque_noise must be a number"),
        ({"masses": True}, "uncertainty.masses must be a number"),
        ({"friction": [0.2, 0.1]}, "uncertainty.friction = [0.2, 0.1] has low > high"),
        ({"friction": [0.1]}, "uncertainty.friction must be a range [low, high]"),
        ({"friction": 0.1}, "uncertainty.friction must be a range"),
        ({"friction": [-0.1, 0.1]}, "uncertainty.friction[0] must be >= 0"),
        ({"mass": 0.05}, "unknown key(s) ['mass'] in [uncertainty]"),
        ({"obstacle_position": -0.01}, "uncertainty.obstacle_position must be >= 0"),
        ({"delay": 0.01}, "uncertainty.delay must be a range [low, high]"),
        ({"torque_response": [0.5, 2.5]}, "uncertainty.torque_response = [0.5, 2.5] must lie"),
    ],
)
def test_bad_uncertainty_tables_name_the_field(physical, table, words):
    with pytest.raises(ScenarioError) as info:
        _table(physical, **table)
    message = str(info.value)
    assert words in message
    assert "\n" not in message


def test_an_uncertainty_table_must_be_a_table(physical):
    data = physical.to_dict()
    data["uncertainty"] = [0.05]
    with pytest.raises(ScenarioError, match=r"\[uncertainty\] must be a table"):
        ua_env.Scenario.from_dict(data)


def test_uncertainty_needs_the_physical_plant():
    paper = ua_env.load_scenario("paper")
    with pytest.raises(ScenarioError, match="uncertainty needs plant = 'physical'"):
        dataclasses.replace(paper, uncertainty=Uncertainty(masses=0.01))


def test_the_table_round_trips_through_toml(physical, tmp_path):
    u = Uncertainty(friction=(0.0, 2e-3), q_noise=1e-3, qd_noise=1e-2, torque_noise=1e-3,
                    **FIVE_PERCENT)  # fmt: skip
    scenario = dataclasses.replace(physical, uncertainty=u)
    path = ua_env.save_scenario(scenario, tmp_path / "robust.toml")
    assert "[uncertainty]" in path.read_text()
    assert ua_env.load_scenario(path) == scenario
    assert ua_env.load_scenario(path).uncertainty == u


@pytest.mark.parametrize("name", builtin_scenarios())
def test_built_in_scenarios_are_nominal(name):
    scenario = ua_env.load_scenario(name)
    assert scenario.uncertainty.is_zero
    assert "uncertainty" not in scenario.to_dict()  # files and result digests unchanged


def test_same_seed_same_draws_other_seed_other_draws(physical):
    a = sample_models(physical, 12, 7, uncertainty=FIVE_PERCENT)
    b = sample_models(physical, 12, 7, uncertainty=FIVE_PERCENT)
    c = sample_models(physical, 12, 8, uncertainty=FIVE_PERCENT)
    for field_a, field_b in zip(a, b, strict=True):
        np.testing.assert_array_equal(field_a, field_b)
    assert not np.array_equal(a.plant_coupling, c.plant_coupling)
    assert len(set(a.noise_seed.tolist())) == 12  # each draw its own noise stream
    # Draw i does not depend on how many are drawn.
    first = sample_models(physical, 3, 7, uncertainty=FIVE_PERCENT)
    np.testing.assert_array_equal(first.plant_coupling, a.plant_coupling[:3])
    np.testing.assert_array_equal(first.noise_seed, a.noise_seed[:3])


def test_draws_follow_the_documented_distribution(physical):
    draws = draw_plants(physical, 400, 0, uncertainty={"masses": 0.05, "friction": [1e-3, 3e-3]})
    masses = np.array([d.plant.arm.masses for d in draws]) / np.array(physical.arm.masses)
    assert masses.min() >= 0.95 and masses.max() <= 1.05
    assert masses.min() < 0.955 and masses.max() > 1.045  # spread over the whole range
    assert abs(masses.mean() - 1.0) < 0.005
    lengths = np.array([d.plant.arm.lengths for d in draws])
    np.testing.assert_array_equal(lengths, np.tile(physical.arm.lengths, (400, 1)))
    friction = np.array([d.disturbances.friction for d in draws])
    assert friction.shape == (400, 3)
    assert friction.min() >= 1e-3 and friction.max() <= 3e-3
    # Independent draws per link: the links' factors are uncorrelated.
    assert abs(np.corrcoef(masses[:, 0], masses[:, 1])[0, 1]) < 0.15


def test_levels_share_their_random_numbers(physical):
    one = draw_plants(physical, 5, 3, uncertainty={"masses": 0.01})
    five = draw_plants(physical, 5, 3, uncertainty={"masses": 0.05})
    nominal = np.array(physical.arm.masses)
    for a, b in zip(one, five, strict=True):
        offset_one = np.array(a.plant.arm.masses) / nominal - 1
        offset_five = np.array(b.plant.arm.masses) / nominal - 1
        np.testing.assert_allclose(offset_five, 5 * offset_one, rtol=1e-9)


def test_heldout_draws_are_fixed_and_refuse_a_seed(physical):
    a = sample_models(physical, 10, heldout=True, uncertainty=FIVE_PERCENT)
    b = sample_models(physical, 10, heldout=True, uncertainty=FIVE_PERCENT)
    np.testing.assert_array_equal(a.plant_coupling, b.plant_coupling)
    with pytest.raises(ValueError, match="held-out draws have no seed"):
        sample_models(physical, 10, 0, heldout=True)
    with pytest.raises(ValueError, match=r"n must be an integer in \[1, 1000\]"):
        sample_models(physical, sampling.HELDOUT_SIZE + 1, heldout=True)
    with pytest.raises(ValueError, match="seed is required"):
        sample_models(physical, 10)
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, "):
        sample_models(physical, 10, 2**63)


def test_no_training_seed_reaches_the_heldout_draws(physical):
    """Training draws come from SeedSequence(seed, spawn_key=(0, i)) with seed < 2**63; the
    held-out ones from a 128-bit entropy and spawn key (1, version, crc32(name), i)."""
    heldout = {
        tuple(draw_seed_sequence(physical, i, None).generate_state(4).tolist())
        for i in range(sampling.HELDOUT_SIZE)
    }
    assert len(heldout) == sampling.HELDOUT_SIZE
    seeds = [*range(300), sampling.HELDOUT_ENTROPY % 2**63, 2**63 - 1, 2**32, 2**32 + 1]
    for seed in seeds:
        for i in (0, 1, 2, 99, 999):
            state = tuple(draw_seed_sequence(physical, i, seed).generate_state(4).tolist())
            assert state not in heldout
    # And the plants themselves: none of the training draws of 300 seeds is a held-out one.
    held = sample_models(physical, 100, heldout=True, uncertainty=FIVE_PERCENT)
    held_seeds = set(held.noise_seed.tolist())
    for seed in range(300):
        train = sample_models(physical, 4, seed, uncertainty=FIVE_PERCENT)
        assert not held_seeds & set(train.noise_seed.tolist())


def test_zero_uncertainty_draws_the_nominal_plant(physical):
    models = sample_models(physical, 4, 0)
    nominal = compile_model(physical)
    for b in range(4):
        np.testing.assert_array_equal(models.plant_coupling[b], nominal.plant_coupling)
        np.testing.assert_array_equal(models.plant_inertias[b], nominal.plant_inertias)
        assert models.q_noise[b] == 0.0 and models.friction[b].sum() == 0.0


def test_paper_plant_refuses_model_error():
    with pytest.raises(ValueError, match="runs the paper plant"):
        sample_models("paper", 4, 0, uncertainty={"masses": 0.05})


def test_a_true_obstacle_offset_is_the_moved_obstacle_for_the_collision_check(physical):
    """With the VSDM off the controller ignores obstacles, so an offset d of the true
    obstacle must give the rollout of the scenario whose obstacle is moved by d; with the
    VSDM on the controller still avoids the obstacle it knows, not the moved one."""
    from ua_env.physics.model import Disturbances

    (circle,) = physical.obstacles
    d = (0.004, -0.003)
    moved = dataclasses.replace(
        physical,
        obstacles=(dataclasses.replace(circle, center=(circle.center[0] + d[0],
                                                       circle.center[1] + d[1])),),
    )  # fmt: skip
    offset = compile_model(physical, disturbances=Disturbances(obstacle_offsets=(d,)))
    sequences = np.random.default_rng(1).integers(0, 3, size=(40, 20))
    sequences[0] = [int(c) for c in "22212022101020120121"]
    truth = ua_env.simulate_batch(compile_model(moved), sequences, virtual_force=False)
    shifted = ua_env.simulate_batch(offset, sequences, virtual_force=False)
    np.testing.assert_array_equal(shifted.outcome, truth.outcome)
    np.testing.assert_array_equal(shifted.steps, truth.steps)
    np.testing.assert_allclose(shifted.min_clearance, truth.min_clearance, rtol=0, atol=1e-12)
    known = ua_env.simulate_batch(compile_model(physical), sequences)
    with_vsdm = ua_env.simulate_batch(offset, sequences)
    assert not np.array_equal(with_vsdm.min_clearance, known.min_clearance)
    # Zero offsets change nothing, to the bit.
    zero = compile_model(physical, disturbances=Disturbances(obstacle_offsets=((0.0, 0.0),)))
    np.testing.assert_array_equal(ua_env.simulate_batch(zero, sequences).score, known.score)
    with pytest.raises(ValueError, match="obstacle_offsets has 2 entries for 1 obstacles"):
        compile_model(physical, disturbances=Disturbances(obstacle_offsets=(d, d)))


def test_obstacle_offsets_are_drawn_gaussian_per_obstacle_and_axis(physical):
    draws = draw_plants(physical, 2000, 0, uncertainty={"obstacle_position": 0.01})
    offsets = np.array([dr.disturbances.obstacle_offsets[0] for dr in draws])
    assert offsets.shape == (2000, 2)
    np.testing.assert_allclose(offsets.std(axis=0), 0.01, rtol=0.06)
    assert abs(np.corrcoef(offsets.T)[0, 1]) < 0.08
    # Adding the offsets left the other draws of the stream as they were.
    plain = draw_plants(physical, 5, 0, uncertainty=FIVE_PERCENT)
    both = draw_plants(physical, 5, 0, uncertainty={**FIVE_PERCENT, "obstacle_position": 0.01})
    for a, b in zip(plain, both, strict=True):
        assert a.plant == b.plant and a.disturbances.seed == b.disturbances.seed
