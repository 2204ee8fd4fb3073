"""The solver ``ppo``: train on the scenario within the budget, then play the policy."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.ppo.policy import Policy, load_policy, rollout_policy
from optimizers.solvers.ppo.settings import ALGOS, DEFAULT_ENV_ID, load_hyperparams
from optimizers.solvers.ppo.training import train
from optimizers.solvers.registry import register_solver


@register_solver
class PPOSolver(Solver):
    """PPO (MaskablePPO by default) trained on the scenario, then its deterministic policy.

    ``solve(scenario, budget=B, seed=s)`` trains on ``scenario`` until the training
    episodes started would pass ``B - 1`` (each episode is one evaluation, see the module
    docstring), then plays the deterministic policy (with masks) and scores its sequence
    through ``Problem.evaluate``: that last rollout is evaluation number B at most. A budget
    of a few rollouts' worth (``n_steps * n_envs / K`` episodes each) is needed for any
    update to happen at all. With ``model_path`` nothing is trained: the saved policy is
    played (1 evaluation; the training it took is in ``extra``).

    Args:
        algo: ``"maskable"`` or ``"ppo"``.
        hyperparams: overrides of the ``UnderactuatedAvoid-v0`` table of ``ppo.toml``.
        hyperparams_file: another hyperparameter file.
        model_path: a saved model (``model.pt`` with its sidecar) to play instead of training
            one; it is loaded here once, so a missing or corrupt one fails at once.
        trust_pickle: let ``model_path`` be a Stable-Baselines3 ``.zip`` (or its statistics
            a pickled ``.pkl``), which loads through pickle and so can run code: only for a
            file you made yourself (``ua-leaderboard --trust-pickle``).
        verbose: SB3's verbosity.
    """

    name = "ppo"

    def __init__(
        self,
        *,
        algo: str = "maskable",
        hyperparams: Mapping[str, Any] | None = None,
        hyperparams_file: str | Path | None = None,
        model_path: str | Path | None = None,
        trust_pickle: bool = False,
        verbose: int = 0,
    ):
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
        self.algo = algo
        self.hyperparams = load_hyperparams(
            DEFAULT_ENV_ID, hyperparams_file, **dict(hyperparams or {})
        )
        self.model_path = None if model_path is None else Path(model_path)
        self.trust_pickle = bool(trust_pickle)
        self.verbose = verbose
        self._policy: Policy | None = None
        if self.model_path is not None:
            try:  # a missing, corrupt or pickle-based file fails here, before any job
                self._policy = load_policy(self.model_path, trust_pickle=self.trust_pickle)
            except FileNotFoundError as exc:
                raise ValueError(f"model_path: {exc}") from None

    def default_budget(self, scenario) -> int:
        """``total_timesteps / K`` episodes: the env steps of a full training run."""
        return max(self.hyperparams.total_timesteps // scenario.n_intervals, 2)

    def settings(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            **self.hyperparams.to_dict(),
            "model_path": None if self.model_path is None else str(self.model_path),
        }

    def _search(self, problem: Problem) -> dict[str, Any]:
        extra: dict[str, Any] = {"algo": self.algo}
        if self._policy is not None:
            policy = self._policy
            extra.update(
                model_path=str(self.model_path),
                trained_timesteps=policy.meta.get("num_timesteps"),
                trained_episodes=policy.meta.get("episodes"),
            )
        else:
            if problem.budget < 2:
                raise ValueError(
                    "the ppo solver needs a budget of at least 2 evaluations: "
                    "a training episode and the final rollout"
                )
            seed = int(problem.rng.integers(2**31 - 1))
            run = train(
                DEFAULT_ENV_ID,
                scenario=problem.scenario,
                settings=self.hyperparams,
                algo=self.algo,
                seed=seed,
                # an upper bound: the episode budget stops training first
                total_timesteps=problem.budget * problem.n_intervals,
                virtual_force=problem.virtual_force,
                episode_budget=problem.budget - 1,
                verbose=self.verbose,
            )
            problem.charge(run.episodes)  # each training episode was one rollout
            policy = Policy.from_model(run.model, self.algo)
            extra.update(timesteps=run.timesteps, training_episodes=run.episodes, seed=seed)
            run.model.get_env().close()
        result = rollout_policy(policy, problem.scenario, virtual_force=problem.virtual_force)
        problem.evaluate(result.sequence[None, :])
        return extra
