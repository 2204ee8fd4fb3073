"""The SB3 callbacks of a training run: episode counting (and the budget stop), checkpoints at
rollout starts, the evaluation curve, the best model's sidecar, the progress of env steps."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from optimizers.common.progress import Progress, ProgressMode
from optimizers.solvers.ppo.files import save_policy, write_eval_curve
from optimizers.solvers.ppo.settings import CHECKPOINT_PREFIX


class EpisodeCounter(BaseCallback):
    """Counts finished training episodes.

    With ``limit``, training stops before the episodes run could pass it: the next step
    would run an episode in every env, so it stops as soon as ``finished + n_envs`` exceeds
    the limit. The episodes cut short then (``in_flight``: the envs whose episode has run a
    step) count as whole ones; the ones an env has just reset to have run nothing.
    """

    def __init__(self, start: int = 0, limit: int | None = None):
        super().__init__()
        self.episodes = start
        self.limit = limit
        self.stopped_by_budget = False
        self.in_flight = 0

    def _on_step(self) -> bool:
        ended = int(np.count_nonzero(self.locals["dones"]))
        self.episodes += ended
        n_envs = self.training_env.num_envs
        if self.limit is not None and self.episodes + n_envs > self.limit:
            self.stopped_by_budget = True
            self.in_flight = n_envs - ended
            return False
        return True


class RolloutCheckpoint(CheckpointCallback):
    """SB3's CheckpointCallback, saving at the start of a rollout instead of mid-way.

    PPO is on-policy: it keeps no replay buffer, and the data of a rollout in progress is
    thrown away after its update. So the whole state needed to resume is the model
    (weights, Adam state, ``num_timesteps``), the VecNormalize statistics and the run's
    bookkeeping (episodes run, the evaluation history), all taken at the start of a
    rollout, right after an update, so that they agree. Saved every ``save_freq`` env steps
    as ``ppo_<N>_steps.pt``, ``ppo_vecnormalize_<N>_steps.json`` and ``ppo_<N>_steps.json``,
    each written atomically and the JSON last: a checkpoint counts once its JSON exists, so
    a kill mid-save leaves the previous one in charge.
    """

    def __init__(self, save_freq: int, save_path: str | Path, state: Callable[[], dict]):
        super().__init__(
            save_freq, str(save_path), name_prefix=CHECKPOINT_PREFIX, save_vecnormalize=True
        )
        self._state = state
        self._last = 0

    def _init_callback(self) -> None:
        super()._init_callback()
        self._last = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps - self._last >= self.save_freq:
            self._last = self.num_timesteps
            self.save()

    def save(self) -> Path:
        """Write a checkpoint of the model as it is now."""
        self.num_timesteps = self.model.num_timesteps
        path = Path(self._checkpoint_path(extension="pt"))
        name = Path(self._checkpoint_path("vecnormalize_", extension="json")).name
        save_policy(self.model, path, self._state(), name)
        return path


class EvalRecorder(BaseCallback):
    """``callback_after_eval``: one row of ``eval_curve.csv`` per evaluation (the file is
    rewritten each time, so a killed run keeps its curve)."""

    def __init__(
        self,
        path: Path | None,
        rows: list[dict],
        reward_scale: float,
        clock: Callable[[], dict],
        eval_episodes: int = 0,
    ):
        super().__init__()
        self.path = path
        self.rows = rows
        self.reward_scale = reward_scale
        self.clock = clock
        self.eval_episodes = eval_episodes

    def _on_step(self) -> bool:
        parent = self.parent
        rewards = np.asarray(parent.evaluations_results[-1], dtype=float)
        lengths = np.asarray(parent.evaluations_length[-1], dtype=float)
        successes = parent._is_success_buffer
        self.eval_episodes += len(rewards)
        self.rows.append(
            {
                "timesteps": int(self.num_timesteps),
                **self.clock(),
                "mean_reward": float(rewards.mean()),
                "std_reward": float(rewards.std()),
                "mean_score": float(-rewards.mean() / self.reward_scale),
                "best_score": float(-parent.best_mean_reward / self.reward_scale),
                "success_rate": float(np.mean(successes)) if successes else float("nan"),
                "mean_length": float(lengths.mean()),
            }
        )
        if self.path is not None:
            write_eval_curve(self.path, self.rows)
        return True


class SaveBest(BaseCallback):
    """``callback_on_new_best``: ``best_model.pt`` with its statistics and sidecar (the
    EvalCallback itself saves nothing: its save would be SB3's pickle-based zip)."""

    def __init__(self, out: Path, meta: Callable[[], dict]):
        super().__init__()
        self.out = out
        self.meta = meta

    def _on_step(self) -> bool:
        meta = {**self.meta(), "mean_reward": float(self.parent.best_mean_reward)}
        save_policy(self.model, self.out / "best_model.pt", meta, "best_vecnormalize.json")
        return True


class StepProgress(BaseCallback):
    """The progress of env steps on stderr (stdout keeps the summary lines), in a
    :class:`~optimizers.common.progress.ProgressMode` (default ``auto``: a bar on a
    terminal, else a plain line every 10 s).

    PPO collects whole rollouts of ``n_steps`` x ``n_envs`` steps, so a run stops at the
    first multiple of that at or past its target: the total shown is that number, which
    the run reaches, not the target it would run past ("20,480/20,000").
    """

    def __init__(self, mode: ProgressMode | str = "auto"):
        super().__init__()
        self.mode = ProgressMode.parse(mode)
        self.progress: Progress | None = None

    def _on_training_start(self) -> None:
        start = int(self.model.num_timesteps)
        total = int(self.locals["total_timesteps"])
        chunk = int(getattr(self.model, "n_steps", 1)) * int(getattr(self.model, "n_envs", 1))
        rollouts = -(-(total - start) // chunk) if chunk > 0 else 0
        reached = start + rollouts * chunk if chunk > 0 else total
        self.progress = Progress(self.mode, "PPO", total=reached, unit="step", initial=start)

    def _on_step(self) -> bool:
        self.progress.update(self.model.num_timesteps)
        return True

    def _on_training_end(self) -> None:
        self.progress.update(self.model.num_timesteps)
        self.progress.close()
