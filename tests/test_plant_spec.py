"""The plant as one concept (:mod:`ua_env.scenarios.plant`), the scenario's table derived
from its fields, and the env settings record."""

from __future__ import annotations

import dataclasses

import pytest

import ua_env
from ua_env.envs.registration import ENV_IDS
from ua_env.envs.settings import EnvSettings
from ua_env.physics.model import PLANT_PHYSICAL
from ua_env.scenarios.plant import PLANT_KINDS, Disturbances, Plant
from ua_env.scenarios.robust_benchmark import benchmark_scenario, with_plant
from ua_env.scenarios.scenario import Limits, Scenario, ScenarioError, Uncertainty


def test_the_plant_kinds_and_the_one_physical_test():
    assert PLANT_KINDS == ("paper", "physical")
    assert Plant("physical").is_physical and not Plant().is_physical
    assert ua_env.load_scenario("paper").plant_spec == Plant("paper", Uncertainty())
    with pytest.raises(ScenarioError, match="plant must be 'paper' or 'physical'"):
        Plant("ideal")
    with pytest.raises(ScenarioError, match="uncertainty needs plant = 'physical'"):
        Plant("paper", Uncertainty(q_noise=1e-3))


def test_with_plant_is_one_rule_for_the_scenario_and_the_benchmark():
    paper = ua_env.load_scenario("paper")
    assert paper.with_plant() is paper
    physical = paper.with_plant("physical", {"masses": 0.05})
    assert physical == dataclasses.replace(
        paper, plant="physical", uncertainty=Uncertainty(masses=0.05)
    )
    assert with_plant("paper", "physical", {"masses": 0.05}) == physical
    assert benchmark_scenario().plant_spec.is_physical
    with pytest.raises(ScenarioError, match="uncertainty needs plant = 'physical'"):
        physical.with_plant("paper")


def test_disturbances_keep_their_documented_path():
    from ua_env.physics.model import Disturbances as documented

    assert documented is Disturbances


def test_every_scenario_field_is_a_key_of_its_table():
    paper = ua_env.load_scenario("paper")
    full = dataclasses.replace(
        paper,
        description="all keys",
        plant="physical",
        uncertainty=Uncertainty(masses=0.01),
        limits=dataclasses.replace(paper.limits, torque=(9.0, 9.0)),
        disturbances=Disturbances(coulomb=(0.01, 0.0, 0.01)),
    )
    names = {f.name for f in dataclasses.fields(Scenario)}
    assert set(full.to_dict()) == names
    assert Scenario.from_dict(full.to_dict()) == full
    # the defaults of plant, uncertainty and disturbances are left out, as the files
    # always had them
    assert set(paper.to_dict()) == names - {"plant", "uncertainty", "disturbances"}
    assert "torque" not in paper.to_dict()["limits"] and Limits().torque == ()


def test_env_settings_are_the_registered_keywords():
    for kwargs in ENV_IDS.values():
        assert EnvSettings(**kwargs).keywords() == kwargs
    settings, model = EnvSettings("paper", plant="physical").resolve()
    assert settings.scenario.plant == "physical" and settings.plant is None
    assert model.plant == PLANT_PHYSICAL
    with pytest.raises(ValueError, match="uncertainty needs random_plants=True"):
        EnvSettings("paper", plant="physical", uncertainty={"masses": 0.1}).resolve()
