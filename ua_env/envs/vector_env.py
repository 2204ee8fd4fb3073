"""The native Gymnasium vector env: E episodes in one compiled, parallel step.

``gym.make_vec("UnderactuatedAvoid-v0", num_envs=64)`` returns an
:class:`UnderactuatedAvoidVectorEnv` (it is the ``vector_entry_point`` of every registered
id). Each sub-env behaves exactly like :class:`ua_env.envs.env.UnderactuatedAvoidEnv` with the
same arguments, random layouts and random plants included (``UnderactuatedAvoidRandom-v0``,
``UnderactuatedAvoidRobust-v0``: sub-env i draws its layouts or its true plants from its
own stream, seeded ``seed + i`` by ``reset(seed=seed)`` as Gymnasium's ``SyncVectorEnv``
seeds its scalar envs); the test suite checks them step for step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ua_env.envs.episodes import attach_episodes
from ua_env.envs.safety import continuous_cost, step_cost
from ua_env.envs.settings import EnvSettings
from ua_env.io.cost import MAX_SUB_ENVS, check_job_cost
from ua_env.scenarios.layouts import LayoutSettings
from ua_env.scenarios.scenario import Scenario

__all__ = ["UnderactuatedAvoidVectorEnv"]


class UnderactuatedAvoidVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~ua_env.envs.env.UnderactuatedAvoidEnv`, stepped together.

    Autoreset follows Gymnasium's ``NEXT_STEP`` mode: the step after an episode ends resets
    that sub-env (its action is ignored) and returns the first observation of the new
    episode with reward 0 and both flags False.

    ``infos`` holds arrays over the sub-envs, each with its ``_key`` mask: ``energy``,
    ``total_energy``, ``min_clearance``, ``episode_min_clearance``, ``outcome`` (labels),
    ``action_mask`` (E, P), ``time``, ``steps``, ``cost`` and ``cost_continuous`` (this
    step's safety costs, :mod:`ua_env.envs.safety`; 0 on a reset), and ``score``,
    ``final_error``, ``is_success`` and ``episode_cost`` for the sub-envs whose episode
    ended in this step. :meth:`action_masks` returns the (E, P) mask for MaskablePPO-style
    callers.

    Args:
        num_envs: number of sub-envs.
        scenario, virtual_force, reward_scale, random_layouts, layout_settings: as for the
            scalar env (``scenario`` the base of the random layouts or plants).
        random_plants, plant, uncertainty: as for the scalar env.
        max_episode_steps: truncation after this many intervals; None (the default, and
            what ``gym.make_vec`` passes unless given one): no limit, every episode ends by
            itself after the scenario's K intervals.
        render_mode: only None is supported; render a scalar env instead.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        scenario: Scenario | str | Path = "paper",
        *,
        virtual_force: bool = True,
        reward_scale: float = 1.0,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        random_layouts: bool = False,
        layout_settings: LayoutSettings | None = None,
        random_plants: bool = False,
        plant: str | None = None,
        uncertainty=None,
    ):
        if render_mode is not None:
            raise ValueError(
                "the vector env does not render; make a scalar env with render_mode instead"
            )
        check_job_cost(  # before anything is built for them
            "make_vec", rows=num_envs, name="num_envs", unit="sub-envs", max_rows=MAX_SUB_ENVS
        )
        self.single_observation_space, self.single_action_space = attach_episodes(
            self,
            num_envs,
            EnvSettings(
                scenario,
                virtual_force=virtual_force,
                reward_scale=reward_scale,
                random_layouts=random_layouts,
                layout_settings=layout_settings,
                random_plants=random_plants,
                plant=plant,
                uncertainty=uncertainty,
            ),
            max_episode_steps,
        )
        self.num_envs = num_envs
        self.render_mode = None
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._episode_cost = np.zeros(num_envs)
        self._reset_called = False

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every sub-env.

        ``seed`` (an int s, or one seed per sub-env) seeds ``np_random`` and, with random
        layouts or plants, sub-env i's stream with s + i (or the i-th seed), as
        ``SyncVectorEnv`` seeds scalar envs; None keeps the streams going. The episodes
        themselves are deterministic.
        """
        seeds = self._sub_env_seeds(seed)
        super().reset(seed=seeds[0])
        if seed is not None:
            self.episodes.seed(seeds)
        self.episodes.reset()
        self._autoreset[:] = False
        self._episode_cost[:] = 0.0
        self._reset_called = True
        ended = np.zeros(self.num_envs, dtype=bool)
        zero = np.zeros(self.num_envs)
        no_step = np.full(self.num_envs, np.inf)
        infos = self._infos(zero, self.episodes.min_clearance, ended, no_step)
        return self.episodes.observations(), infos

    def _sub_env_seeds(self, seed) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds for {self.num_envs} sub-envs: give one each")
        return seeds

    @property
    def scenarios(self) -> list[Scenario]:
        """Each sub-env's current scenario (its current layout, with random layouts)."""
        return list(self.episodes.scenarios)

    def step(self, actions):
        """Advance every sub-env by one switching interval (NEXT_STEP autoreset)."""
        if not self._reset_called:
            raise RuntimeError("call reset() before step()")
        actions = self.episodes.check_actions(actions)
        restart = self._autoreset.copy()
        if restart.any():
            self.episodes.reset(restart)
            self._episode_cost[restart] = 0.0
        result = self.episodes.step(actions, ~restart)
        terminated, truncated = result["terminated"], result["truncated"]
        self._autoreset = terminated | truncated
        clearance = np.where(restart, self.episodes.min_clearance, result["min_clearance"])
        # result["min_clearance"] is inf on the rows that reset: their cost is 0
        infos = self._infos(result["energy"], clearance, self._autoreset, result["min_clearance"])
        return (
            self.episodes.observations(),
            result["reward"] * self.reward_scale,
            terminated,
            truncated,
            infos,
        )

    def action_masks(self) -> np.ndarray:
        """(E, P) bool, the PSCs admissible at each sub-env's current state."""
        return self.episodes.action_masks()

    def _infos(self, energy, clearance, ended, step_clearance) -> dict:
        """The infos of a step whose rows' least clearance was ``step_clearance`` (inf: no
        step ran); the step's costs are added to the episodes' totals here."""
        ep = self.episodes
        all_envs = np.ones(self.num_envs, dtype=bool)
        cost = step_cost(step_clearance, ep.models.danger_distance)
        self._episode_cost += cost
        infos = {
            "energy": energy,
            "total_energy": ep.energy.copy(),
            "min_clearance": np.asarray(clearance, dtype=np.float64).copy(),
            "episode_min_clearance": ep.min_clearance.copy(),
            "outcome": ep.outcome_labels(),
            "action_mask": ep.action_masks(),
            "time": ep.steps * ep.model.time_step,
            "steps": ep.steps.copy(),
            "cost": cost,
            "cost_continuous": continuous_cost(step_clearance, ep.models.danger_distance),
        }
        infos.update({f"_{key}": all_envs for key in list(infos)})
        if ended.any():
            infos["score"] = np.where(ended, ep.scores(), 0.0)
            infos["final_error"] = np.where(ended, ep.final_errors(), 0.0)
            infos["is_success"] = ended & ep.reached_goal()
            infos["episode_cost"] = np.where(ended, self._episode_cost, 0.0)
            for key in ("score", "final_error", "is_success", "episode_cost"):
                infos[f"_{key}"] = ended.copy()
        return infos
