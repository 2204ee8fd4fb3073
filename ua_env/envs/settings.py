"""What an env plays, as one record: :class:`EnvSettings`, shared by the scalar env, both
vector envs and the registered ids."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from ua_env.envs.plant_draws import check_plant_arguments
from ua_env.physics.model import Model, model_for
from ua_env.physics.outcome import check_reward_scale
from ua_env.scenarios.layouts import LayoutSettings, check_layout_arguments
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = ["EnvSettings"]


@dataclass(frozen=True)
class EnvSettings:
    """The keywords of :class:`~ua_env.envs.env.UnderactuatedAvoidEnv` that every env of
    ua-env takes, with their defaults (their meaning is documented there).

    The constructors keep these keywords in their signatures (``gym.make(id, keyword=...)``)
    and build one record of them; :meth:`resolve` checks it once for all of them.
    """

    scenario: Scenario | str | Path = "paper"
    virtual_force: bool = True
    reward_scale: float = 1.0
    random_layouts: bool = False
    layout_settings: LayoutSettings | None = None
    random_plants: bool = False
    plant: str | None = None
    uncertainty: Any = None

    def resolve(self) -> tuple[EnvSettings, Model]:
        """These settings checked (one-line errors naming the argument), with the scenario
        loaded and ``plant`` and ``uncertainty`` applied to it (both then None), and the
        scenario's compiled model."""
        check_layout_arguments(self.random_layouts, self.layout_settings)
        if self.uncertainty is not None and not self.random_plants:
            raise ValueError("uncertainty needs random_plants=True (the env runs one plant)")
        scenario = self.scenario
        if self.plant is not None or self.uncertainty is not None:
            scenario = load_scenario(scenario).with_plant(self.plant, self.uncertainty)
        scenario, model = model_for(scenario)
        random_plants = check_plant_arguments(scenario, self.random_plants, self.random_layouts)
        resolved = replace(
            self,
            scenario=scenario,
            virtual_force=bool(self.virtual_force),
            reward_scale=check_reward_scale(self.reward_scale),
            random_layouts=bool(self.random_layouts),
            layout_settings=self.layout_settings or LayoutSettings(),
            random_plants=random_plants,
            plant=None,
            uncertainty=None,
        )
        return resolved, model

    def keywords(self) -> dict[str, Any]:
        """The scenario and every other setting that differs from its default, by keyword
        (what ``gym.register`` stores for an id)."""
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name == "scenario" or getattr(self, f.name) != f.default
        }
