"""PPO on ua-env with Stable-Baselines3: training, saved policies, and the solver ``ppo``.

>>> from optimizers.ppo import train, load_policy, rollout_policy            # doctest: +SKIP
>>> run = train("UnderactuatedAvoid-v0", out="runs/ppo-paper")               # doctest: +SKIP
>>> policy = load_policy("runs/ppo-paper/best_model.zip")                   # doctest: +SKIP
>>> rollout_policy(policy, "paper").summary()                               # doctest: +SKIP

The algorithm is sb3-contrib's ``MaskablePPO`` (``algo="maskable"``, the default): the env's
``action_masks()`` keeps it off the PSCs that are inadmissible at the current state. Plain
SB3 ``PPO`` (``algo="ppo"``) sees no masks and must learn to avoid them (choosing one ends
the episode "singular").

**Environments.** A fixed-scenario id (``UnderactuatedAvoid-v0``, with any ``scenario``)
trains on :class:`ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv`, all envs in one compiled
call. ``UnderactuatedAvoidRandom-v0`` changes the scenario at every reset, which that engine
cannot do, so it trains on SB3's ``DummyVecEnv`` (or ``SubprocVecEnv``, hyperparameter
``vec_env``) of scalar envs; MaskablePPO reaches their ``action_masks()`` through
``env_method``, no ``ActionMasker`` wrapper needed. Both are wrapped in ``VecMonitor`` (episode
statistics in the logs) and ``VecNormalize``.

**Hyperparameters** live in ``optimizers/hyperparams/ppo.toml``, one table per env id, as
the RL Zoo keeps them; :class:`PPOSettings` documents every key, and an unknown key is an
error that names it.

**Rewards: a fixed scale, a log transform, no reward normalisation.** The env's return is
``-reward_scale * score`` (:mod:`ua_env.physics.outcome`). Scores span three orders of magnitude:
about 6.7e6-1e7 for a completed rollout of the paper scenario and 2e9-4e9 for a failure.
``reward_scale = 1e-7`` makes those about -0.7 to -1 and -200 to -400, what the episode
statistics and the evaluations report (``mean_score = -mean_reward / reward_scale``). The
agent itself learns, by default (``reward_transform = "log"``), from
:class:`ScoreRewardTransform`: interval rewards that sum to ``-log(1 + score / 1e6)``, a
strictly decreasing function of the score, so the ranking of every rollout and the best
deterministic policy are unchanged, but a failure costs about 4 times a good completion
instead of 300-600 times. Measured on the paper scenario at 300 000 steps (seeds 0, 1 and
2): the linear rewards left the deterministic policy at E = 7.21e6, 9.06e6 and 8.25e6
(1.08-1.36 times the GA's 6.68e6), stuck on cautious paths, because a stochastic policy
exploring next to the obstacle pays for every collision it risks; with the log transform
(and ``ent_coef = 0.01``, ``learning_rate = 1e-3`` decaying linearly) it reached within
1.2 % of the GA on all three (see ``hyperparams/ppo.toml``). VecNormalize's reward
normalisation stays off (``normalize_reward = false``): it divides by a running standard
deviation of the discounted return that the early, failure-dominated episodes inflate for
the rest of training, so the scale the critic learns against would drift. The observations
are normalised (``normalize = true``): angle errors (rad), speeds (rad/s), the time left
(s) and distances (m) have very different ranges. The statistics are saved next to each
model (``vecnormalize.pkl`` beside ``model.zip``, ``best_vecnormalize.pkl`` beside
``best_model.zip``), and :func:`load_policy` applies them. ``gamma = 1``: the horizon is
finite (K intervals) and the time left is in the observation, so the undiscounted return,
the quantity to optimise, is what the critic learns.

**Evaluation accounting** (what ``evaluations`` means for PPO, so that it compares with the
other solvers' budgets): every training episode is one rollout of one sequence and counts as
one evaluation, a failed (shorter) one too; so do the episodes of the periodic evaluations
that pick the best model, and the final deterministic rollout. In the solver the budget
bounds that number: training stops before the episodes started would exceed
``budget - 1`` (the envs' episodes in flight count as whole ones), and the last evaluation
is the deterministic policy's sequence, scored by ``Problem.evaluate``. Repeated sequences
are not free here, unlike in :class:`optimizers.base.Problem`: the agent pays for each
episode it runs.

**Files** a training run with ``out`` writes: ``model.zip`` + ``vecnormalize.pkl`` (the final
policy), ``best_model.zip`` + ``best_vecnormalize.pkl`` (the best evaluation's),
``*.json`` sidecars describing each model, ``eval_curve.csv``, ``config.json`` (what a resume
must match) and ``checkpoints/`` (see :class:`RolloutCheckpoint`); ``tb/`` too if TensorBoard
is installed.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import json
import math
import os
import pickle
import re
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

import ua_env  # noqa: F401  (registers the env ids)
from optimizers.base import Problem, Solver
from optimizers.packaged_toml import read_packaged_toml, read_toml
from optimizers.registry import register_solver
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.envs.registration import ENV_IDS
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = [
    "ALGOS",
    "DEFAULT_ENV_ID",
    "Policy",
    "PPOSettings",
    "PPOSolver",
    "RANDOM_ENV_ID",
    "RolloutCheckpoint",
    "RunMismatch",
    "ScoreRewardTransform",
    "TrainResult",
    "VALIDATION_LAYOUT_SEED_BASE",
    "evaluate_layouts",
    "is_random_id",
    "latest_checkpoint",
    "limited_threads",
    "load_hyperparams",
    "load_policy",
    "make_eval_env",
    "make_training_env",
    "read_eval_curve",
    "rollout_policy",
    "save_policy",
    "train",
]

DEFAULT_ENV_ID = "UnderactuatedAvoid-v0"
RANDOM_ENV_ID = "UnderactuatedAvoidRandom-v0"
#: ``maskable``: sb3-contrib MaskablePPO (masks in training and evaluation); ``ppo``: SB3 PPO.
ALGOS = ("maskable", "ppo")
#: The periodic evaluation of a random-layout run plays layouts ``BASE .. BASE + n - 1``:
#: a validation set, apart from the held-out seeds (10 000 .. 10 099) that stay unseen.
VALIDATION_LAYOUT_SEED_BASE = 20_000
CHECKPOINT_PREFIX = "ppo"
_ACTIVATIONS = ("tanh", "relu")


class RunMismatch(ValueError):
    """``resume`` found a run in ``out`` made with other arguments than the ones given."""


# ---------------------------------------------------------------------------------------
# Hyperparameters
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PPOSettings:
    """Hyperparameters of one training run (a table of ``hyperparams/ppo.toml``).

    Attributes:
        n_envs: parallel envs; a rollout is ``n_steps * n_envs`` env steps (intervals).
        n_steps, batch_size, n_epochs, learning_rate, gamma, gae_lambda, ent_coef,
            clip_range, vf_coef, max_grad_norm: as SB3's PPO.
        learning_rate_schedule: ``"constant"`` or ``"linear"`` (to 0 at the end).
        net_arch: hidden layers of the policy and of the (separate) value network.
        activation: ``"tanh"`` or ``"relu"``.
        reward_scale: the env's ``reward_scale`` (see the module docstring).
        reward_transform: ``"linear"``: learn from the env's rewards; ``"log"``: from
            ``-log(1 + S / log_offset)`` of the running score S, paid out interval by
            interval (:class:`ScoreRewardTransform`).
        log_offset: the score scale of the log transform (score units).
        normalize: VecNormalize the observations.
        normalize_reward: VecNormalize the rewards too (off by default, see above).
        total_timesteps: env steps of training, when no ``--timesteps`` is given.
        eval_freq: env steps between evaluations of the deterministic policy (0: none).
        n_eval_episodes: episodes per evaluation: 1 for a fixed scenario (deterministic),
            the number of validation layouts for the random id.
        checkpoint_freq: env steps between checkpoints (0: none).
        vec_env: ``"dummy"`` or ``"subproc"``, the VecEnv of scalar envs (random id only).
    """

    n_envs: int = 8
    n_steps: int = 128
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    learning_rate_schedule: str = "constant"
    gamma: float = 1.0
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    clip_range: float = 0.2
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    reward_scale: float = 1e-7
    reward_transform: str = "linear"
    log_offset: float = 1e6
    normalize: bool = True
    normalize_reward: bool = False
    total_timesteps: int = 300_000
    eval_freq: int = 5_000
    n_eval_episodes: int = 1
    checkpoint_freq: int = 50_000
    vec_env: str = "dummy"

    def __post_init__(self):
        object.__setattr__(self, "net_arch", tuple(self.net_arch))
        positive = (
            "n_envs",
            "n_steps",
            "batch_size",
            "n_epochs",
            "total_timesteps",
            "n_eval_episodes",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name in ("eval_freq", "checkpoint_freq"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        floats = (
            "log_offset",
            "learning_rate",
            "gamma",
            "gae_lambda",
            "ent_coef",
            "clip_range",
            "vf_coef",
            "max_grad_norm",
            "reward_scale",
        )
        for name in floats:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("learning_rate", "clip_range", "reward_scale", "gamma", "log_offset"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.gamma > 1 or self.gae_lambda > 1:
            raise ValueError("gamma and gae_lambda must lie in (0, 1]")
        if not self.net_arch or any(
            isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in self.net_arch
        ):
            raise ValueError(
                f"net_arch must be a list of positive layer widths, got {self.net_arch}"
            )
        for name, allowed in (
            ("learning_rate_schedule", ("constant", "linear")),
            ("activation", _ACTIVATIONS),
            ("vec_env", ("dummy", "subproc")),
            ("reward_transform", ("linear", "log")),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("normalize", "normalize_reward"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "hyperparameters"):
        """Settings from a table; an unknown key is an error naming it."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} in {source}; known: {sorted(known)}")
        try:
            return cls(**data)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    def replace(self, **changes) -> PPOSettings:
        return self.from_mapping({**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["net_arch"] = list(self.net_arch)
        return data


def load_hyperparams(
    env_id: str = DEFAULT_ENV_ID, path: str | Path | None = None, **overrides
) -> PPOSettings:
    """The ``[env_id]`` table of ``path`` (default: the packaged ``ppo.toml``), plus overrides."""
    if path is None:
        tables, source = read_packaged_toml("hyperparams", "ppo", what="hyperparameter file")
    elif Path(path).is_file():  # a path only: never taken for the name of a packaged file
        tables, source = read_toml(path)
    else:
        raise FileNotFoundError(f"hyperparameter file {str(path)!r} does not exist")
    if env_id not in tables:
        raise ValueError(f"{source} has no table [{env_id!r}]; it has {sorted(tables)}")
    return PPOSettings.from_mapping({**tables[env_id], **overrides}, source=f"{source} [{env_id}]")


# ---------------------------------------------------------------------------------------
# Environments
# ---------------------------------------------------------------------------------------
def _registered(env_id: str) -> dict:
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; ua-env registers {sorted(ENV_IDS)}")
    return ENV_IDS[env_id][0]


def is_random_id(env_id: str) -> bool:
    """Whether ``env_id`` draws a new layout at every reset."""
    return bool(_registered(env_id).get("random_layouts", False))


class _EvalEpisodes(gym.Wrapper):
    """For evaluation envs: ``info["is_success"]`` at the end (the episode completed), and
    with ``layout_seeds`` each reset plays the next of them, round and round."""

    def __init__(self, env, layout_seeds: Sequence[int] | None = None):
        super().__init__(env)
        self.layout_seeds = None if layout_seeds is None else tuple(layout_seeds)
        self._next = 0

    def reset(self, *, seed=None, options=None):
        if self.layout_seeds:
            options = {**(options or {}), "layout_seed": self.layout_seeds[self._next]}
            self._next = (self._next + 1) % len(self.layout_seeds)
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info["is_success"] = info.get("outcome") == "completed"
        return obs, reward, terminated, truncated, info


def _make_scalar_env(
    env_id, scenario, virtual_force, reward_scale, layout_seeds=None, evaluation=False
):
    """One scalar env (module level, so that SubprocVecEnv can pickle the factory)."""
    env = gym.make(
        env_id,
        scenario=scenario,
        virtual_force=virtual_force,
        reward_scale=reward_scale,
        max_episode_steps=scenario.n_intervals,
        disable_env_checker=True,
    )
    return _EvalEpisodes(env, layout_seeds) if evaluation else env


def make_training_env(
    env_id: str,
    scenario: Scenario,
    settings: PPOSettings,
    *,
    virtual_force: bool = True,
    n_envs: int | None = None,
):
    """The VecMonitor-wrapped training VecEnv of ``env_id`` (no VecNormalize yet)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    n_envs = n_envs or settings.n_envs
    if is_random_id(env_id):
        factory = functools.partial(
            _make_scalar_env, env_id, scenario, virtual_force, settings.reward_scale
        )
        if settings.vec_env == "subproc" and n_envs > 1:
            return VecMonitor(SubprocVecEnv([factory] * n_envs))
        return VecMonitor(DummyVecEnv([factory] * n_envs))
    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

    venv = UnderactuatedAvoidVecEnv(
        n_envs,
        scenario,
        virtual_force=virtual_force,
        reward_scale=settings.reward_scale,
        max_episode_steps=scenario.n_intervals,
    )
    return VecMonitor(venv)


def make_eval_env(
    env_id: str, scenario: Scenario, settings: PPOSettings, *, virtual_force: bool = True
):
    """One scalar env for the periodic evaluation, wrapped as the training env is (so that
    SB3 can copy the VecNormalize statistics over): the fixed scenario, or for the random id
    the validation layouts ``VALIDATION_LAYOUT_SEED_BASE + i`` in turn."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    seeds = None
    if is_random_id(env_id):
        base = VALIDATION_LAYOUT_SEED_BASE
        seeds = list(range(base, base + settings.n_eval_episodes))
    factory = functools.partial(
        _make_scalar_env, env_id, scenario, virtual_force, settings.reward_scale, seeds, True
    )
    venv = _transformed(VecMonitor(DummyVecEnv([factory])), settings, evaluation=True)
    if settings.normalize or settings.normalize_reward:
        venv = VecNormalize(
            venv,
            training=False,
            norm_obs=settings.normalize,
            norm_reward=False,
            gamma=settings.gamma,
        )
    return venv


class ScoreRewardTransform(VecEnvWrapper):
    """What the agent learns from: the env's rewards, or the log of the running score.

    With ``transform="log"`` the reward of an interval is
    ``log(1 + S_before / offset) - log(1 + S_after / offset)``, S the episode's penalised
    score so far (its energy, plus the failure penalty on the step that fails; recovered
    from the env's reward as ``-reward / reward_scale``). The rewards of an episode sum to
    ``-log(1 + score / offset)``: a strictly decreasing function of the score, so the
    ranking of all rollouts, and the best deterministic policy, are those of the score.
    What changes is the spread: a failure (score 2e9-4e9 on the paper scenario) costs about
    -7.6 to -8.3 against about -2.0 for a good completed rollout (7e6, offset 1e6), instead
    of 300 to 600 times as much. A stochastic policy that explores next to an obstacle pays
    for the collisions it risks; with the linear score that price dwarfs every gain between
    completed rollouts and the policy settles on a cautious, costlier path.

    ``transform="linear"`` passes everything through: the evaluation envs carry one too,
    since SB3 copies the VecNormalize statistics only between identical wrapper stacks.
    The episode statistics (``VecMonitor``, beneath) stay in the env's reward units.
    """

    def __init__(self, venv, transform: str, reward_scale: float, offset: float):
        super().__init__(venv)
        self.transform = transform
        self.reward_scale = float(reward_scale)
        self.offset = float(offset)
        self._score = np.zeros(self.num_envs)

    def reset(self):
        self._score[:] = 0.0
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.transform == "linear":
            return obs, rewards, dones, infos
        before = self._score.copy()
        self._score -= np.asarray(rewards, dtype=np.float64) / self.reward_scale
        shaped = np.log1p(before / self.offset) - np.log1p(self._score / self.offset)
        self._score[np.asarray(dones, dtype=bool)] = 0.0
        return obs, shaped.astype(np.float32), dones, infos


def _transformed(venv, settings: PPOSettings, *, evaluation: bool = False):
    transform = "linear" if evaluation else settings.reward_transform
    return ScoreRewardTransform(venv, transform, settings.reward_scale, settings.log_offset)


def _normalized(venv, settings: PPOSettings):
    from stable_baselines3.common.vec_env import VecNormalize

    if not settings.normalize and not settings.normalize_reward:
        return venv
    return VecNormalize(
        venv,
        norm_obs=settings.normalize,
        norm_reward=settings.normalize_reward,
        gamma=settings.gamma,
    )


# ---------------------------------------------------------------------------------------
# Models and callbacks
# ---------------------------------------------------------------------------------------
def _algo_class(algo: str):
    if algo == "maskable":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")


def _build_model(algo: str, venv, settings: PPOSettings, seed: int, tensorboard_log, verbose):
    import torch
    from stable_baselines3.common.utils import LinearSchedule

    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[settings.activation]
    learning_rate = settings.learning_rate
    if settings.learning_rate_schedule == "linear":
        learning_rate = LinearSchedule(settings.learning_rate, 0.0, 1.0)
    return _algo_class(algo)(
        "MlpPolicy",
        venv,
        learning_rate=learning_rate,
        n_steps=settings.n_steps,
        batch_size=settings.batch_size,
        n_epochs=settings.n_epochs,
        gamma=settings.gamma,
        gae_lambda=settings.gae_lambda,
        clip_range=settings.clip_range,
        ent_coef=settings.ent_coef,
        vf_coef=settings.vf_coef,
        max_grad_norm=settings.max_grad_norm,
        policy_kwargs={"net_arch": list(settings.net_arch), "activation_fn": activation},
        tensorboard_log=tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=verbose,
    )


def _stdout_logger(verbose: int):
    """SB3's logger printing to stdout (with ``verbose``) or nowhere, with no folder."""
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else [])


@contextlib.contextmanager
def limited_threads(threads: int | None):
    """Run torch and numba on at most ``threads`` threads inside the block (None: as they are).

    A 64x64 MLP and one interval of a few envs are too small to gain from threads, and on
    shared cores the threads' spin-waiting costs a lot: measured here on 2 busy cores,
    10 240 steps of MaskablePPO ran at 1 400 steps/s with 1 thread each, 690 with numba on
    2 and 255 with both on 2.
    """
    if threads is None:
        yield
        return
    import numba
    import torch

    before = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(threads)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        torch.set_num_threads(before[0])
        numba.set_num_threads(before[1])


def _atomic(path: Path, write: Callable[[str], None]) -> None:
    """``write(tmp)`` then rename to ``path``, so that a kill never leaves half a file."""
    suffix = path.suffix
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{suffix}")
    write(str(tmp))
    os.replace(tmp, path)


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    from optimizers.results import write_json

    write_json(path, data)


def save_policy(model, path: Path, meta: Mapping[str, Any], vecnormalize_name: str) -> None:
    """``model`` to ``path`` (zip), its VecNormalize as ``vecnormalize_name`` beside it,
    and ``<stem>.json`` describing both (written last: its presence marks a whole save)."""
    path = Path(path)
    _atomic(path, model.save)
    vec_normalize = model.get_vec_normalize_env()
    meta = dict(meta)
    meta["vecnormalize"] = None
    if vec_normalize is not None:
        _atomic(path.with_name(vecnormalize_name), vec_normalize.save)
        meta["vecnormalize"] = vecnormalize_name
    meta["num_timesteps"] = int(model.num_timesteps)
    _write_json(path.with_suffix(".json"), meta)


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
    as ``ppo_<N>_steps.zip``, ``ppo_vecnormalize_<N>_steps.pkl`` and ``ppo_<N>_steps.json``,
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
        path = Path(self._checkpoint_path(extension="zip"))
        name = Path(self._checkpoint_path("vecnormalize_", extension="pkl")).name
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
            _write_rows(self.path, self.rows)
        return True


class SaveBest(BaseCallback):
    """``callback_on_new_best``: the VecNormalize and the sidecar of ``best_model.zip``."""

    def __init__(self, out: Path, meta: Callable[[], dict]):
        super().__init__()
        self.out = out
        self.meta = meta

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        meta = {
            **self.meta(),
            "mean_reward": float(self.parent.best_mean_reward),
            "vecnormalize": None,
            "num_timesteps": int(self.model.num_timesteps),
        }
        if vec_normalize is not None:
            _atomic(self.out / "best_vecnormalize.pkl", vec_normalize.save)
            meta["vecnormalize"] = "best_vecnormalize.pkl"
        _write_json(self.out / "best_model.json", meta)
        return True


class TqdmProgress(BaseCallback):
    """A tqdm bar of env steps, for when SB3's own (which needs rich) is unavailable. Shown
    on a terminal only (``disable=None``)."""

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        total = self.locals["total_timesteps"]
        self.bar = tqdm(
            total=total,
            initial=self.model.num_timesteps,
            unit="step",
            desc="PPO",
            mininterval=0.5,
            disable=None,
        )

    def _on_step(self) -> bool:
        self.bar.update(self.model.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        self.bar.update(self.model.num_timesteps - self.bar.n)
        self.bar.close()


EVAL_FIELDS = (
    "timesteps",
    "episodes",
    "wall_time_s",
    "mean_reward",
    "std_reward",
    "mean_score",
    "best_score",
    "success_rate",
    "mean_length",
)


def _write_rows(path: Path, rows: list[dict]) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(EVAL_FIELDS))
            writer.writeheader()
            writer.writerows(rows)

    _atomic(Path(path), write)


def read_eval_curve(path: str | Path) -> list[dict]:
    """The rows of an ``eval_curve.csv`` as numbers."""
    rows = []
    with open(path, newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            rows.append(
                {k: (float(v) if v not in ("", "nan") else float("nan")) for k, v in row.items()}
            )
            for key in ("timesteps", "episodes"):
                rows[-1][key] = int(rows[-1][key])
    return rows


_CHECKPOINT = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.json$")


def latest_checkpoint(out: str | Path) -> Path | None:
    """The newest whole checkpoint (``checkpoints/ppo_<N>_steps.zip``) in ``out``, or None."""
    folder = Path(out) / "checkpoints"
    if not folder.is_dir():
        return None
    found = []
    for path in folder.iterdir():
        match = _CHECKPOINT.match(path.name)
        if match and path.with_suffix(".zip").is_file():
            found.append((int(match.group(1)), path.with_suffix(".zip")))
    return max(found)[1] if found else None


# ---------------------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass
class TrainResult:
    """What :func:`train` leaves.

    Attributes:
        model: the trained model (its env is the training VecEnv).
        timesteps: env steps trained (``model.num_timesteps``).
        episodes: training episodes run (each one rollout).
        eval_episodes: episodes of the periodic evaluations.
        eval_curve: the rows of ``eval_curve.csv``.
        resumed_from: the checkpoint's step count if the run resumed, else None.
        train_time_s: seconds of this call.
        stopped_by_budget: whether an episode budget ended training.
    """

    model: Any
    timesteps: int
    episodes: int
    eval_episodes: int
    eval_curve: list[dict]
    resumed_from: int | None
    train_time_s: float
    stopped_by_budget: bool = False


def _run_config(env_id, scenario, settings, algo, seed, total, virtual_force) -> dict:
    return {
        "env_id": env_id,
        "algo": algo,
        "seed": seed,
        "total_timesteps": total,
        "virtual_force": bool(virtual_force),
        "hyperparams": settings.to_dict(),
        "scenario": scenario.to_dict(),
    }


def _check_config(out: Path, config: dict) -> None:
    path = out / "config.json"
    if not path.is_file():
        return
    old = json.loads(path.read_text(encoding="utf-8"))
    fresh = json.loads(json.dumps(config))  # the same JSON round trip as the stored one
    differ = sorted(k for k in fresh if old.get(k) != fresh[k])
    if differ:
        detail = ", ".join(
            f"{k}: was {old.get(k)!r}" if k != "scenario" else "scenario" for k in differ
        )
        raise RunMismatch(f"the run in {out} was made with other settings ({detail})")


def _clear_run(out: Path) -> None:
    """Remove what an earlier run left in ``out`` (only this module's own files)."""
    shutil.rmtree(out / "checkpoints", ignore_errors=True)
    for name in (
        "model.zip",
        "model.json",
        "vecnormalize.pkl",
        "best_model.zip",
        "best_model.json",
        "best_vecnormalize.pkl",
        "eval_curve.csv",
        "evaluations.npz",
        "config.json",
    ):
        (out / name).unlink(missing_ok=True)


def train(
    env_id: str = DEFAULT_ENV_ID,
    *,
    scenario: Scenario | str | Path | None = None,
    settings: PPOSettings | None = None,
    algo: str = "maskable",
    seed: int = 0,
    total_timesteps: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    virtual_force: bool = True,
    episode_budget: int | None = None,
    progress_bar: bool = False,
    threads: int | None = 1,
    verbose: int = 0,
) -> TrainResult:
    """Train a PPO policy on ``env_id``.

    Args:
        env_id: a ua-env id; for ``UnderactuatedAvoidRandom-v0``, ``scenario`` is the base
            whose obstacles every reset replaces.
        scenario: default the id's own (``"paper"``).
        settings: hyperparameters (default: the id's table of the packaged ``ppo.toml``).
        algo: ``"maskable"`` or ``"ppo"``.
        seed: seeds torch, NumPy and the envs.
        total_timesteps: env steps to train in all (default ``settings.total_timesteps``).
        out: folder for models, checkpoints and the evaluation curve (None: keep nothing,
            no evaluations, no checkpoints).
        resume: continue from the latest checkpoint in ``out`` towards the same
            ``total_timesteps`` (``reset_num_timesteps=False``); a run made with other
            arguments raises :class:`RunMismatch`; no checkpoint: a fresh start.
        virtual_force: the VSDM on (default) or off.
        episode_budget: stop before more than this many episodes would have started.
        progress_bar: SB3's bar if tqdm and rich are installed, else a tqdm bar.
        threads: torch and numba threads while training (see :func:`limited_threads`).
        verbose: SB3's verbosity.
    """
    with limited_threads(threads):
        return _train(
            env_id,
            scenario=scenario,
            settings=settings,
            algo=algo,
            seed=seed,
            total_timesteps=total_timesteps,
            out=out,
            resume=resume,
            virtual_force=virtual_force,
            episode_budget=episode_budget,
            progress_bar=progress_bar,
            verbose=verbose,
        )


def _train(
    env_id,
    *,
    scenario,
    settings,
    algo,
    seed,
    total_timesteps,
    out,
    resume,
    virtual_force,
    episode_budget,
    progress_bar,
    verbose,
) -> TrainResult:
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    kwargs = _registered(env_id)
    scenario = load_scenario(scenario if scenario is not None else kwargs["scenario"])
    settings = settings or load_hyperparams(env_id)
    total = settings.total_timesteps if total_timesteps is None else int(total_timesteps)
    if total < 1:
        raise ValueError(f"total_timesteps must be positive, got {total!r}")
    n_envs = settings.n_envs
    if episode_budget is not None:
        if episode_budget < 1:
            raise ValueError(f"episode_budget must be positive, got {episode_budget!r}")
        n_envs = min(n_envs, episode_budget)
    start_time = time.perf_counter()

    out = None if out is None else Path(out)
    config = _run_config(env_id, scenario, settings, algo, seed, total, virtual_force)
    checkpoint = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if resume:
            _check_config(out, config)
            checkpoint = latest_checkpoint(out)
        if checkpoint is None:
            _clear_run(out)
        _write_json(out / "config.json", config)

    venv = make_training_env(env_id, scenario, settings, virtual_force=virtual_force, n_envs=n_envs)
    venv = _transformed(venv, settings)
    tensorboard_log = None
    if out is not None and find_spec("tensorboard") is not None:
        tensorboard_log = str(out / "tb")

    state: dict[str, Any] = {
        "episodes": 0,
        "eval_episodes": 0,
        "eval_curve": [],
        "wall_time_s": 0.0,
    }
    resumed_from = None
    if checkpoint is not None:
        state.update(json.loads(checkpoint.with_suffix(".json").read_text(encoding="utf-8")))
        vn_name = state.get("vecnormalize")
        if vn_name:
            venv = VecNormalize.load(str(checkpoint.with_name(vn_name)), venv)
        model = _algo_class(algo).load(
            str(checkpoint),
            env=venv,
            device="cpu",
            tensorboard_log=tensorboard_log,
            verbose=verbose,
        )
        resumed_from = int(model.num_timesteps)
        # New episodes after the resume; deterministic, and apart from the first run's.
        venv.seed(seed + resumed_from)
    else:
        venv = _normalized(venv, settings)
        model = _build_model(algo, venv, settings, seed, tensorboard_log, verbose)
    if tensorboard_log is None:
        # Without a log folder SB3 would make an empty /tmp/SB3-<date> directory at every
        # learn(); a logger of our own writes only what verbose asks for, and nowhere else.
        model.set_logger(_stdout_logger(verbose))
    prior_wall = float(state.get("wall_time_s", 0.0))

    counter = EpisodeCounter(int(state["episodes"]), limit=episode_budget)
    eval_rows: list[dict] = list(state.get("eval_curve", []))

    def clock() -> dict:
        return {
            "episodes": counter.episodes,
            "wall_time_s": prior_wall + time.perf_counter() - start_time,
        }

    recorder = EvalRecorder(
        out / "eval_curve.csv" if out else None,
        eval_rows,
        settings.reward_scale,
        clock,
        int(state.get("eval_episodes", 0)),
    )

    def meta() -> dict:
        return {
            "algo": algo,
            "env_id": env_id,
            "seed": seed,
            "eval_episodes": recorder.eval_episodes,
            "reward_scale": settings.reward_scale,
            "scenario_name": scenario.name,
            **clock(),
        }

    callbacks: list = [counter]
    eval_callback = None
    if out is not None and settings.eval_freq > 0:
        eval_env = make_eval_env(env_id, scenario, settings, virtual_force=virtual_force)
        eval_class, extra = EvalCallback, {}
        if algo == "maskable":
            from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback

            eval_class, extra = MaskableEvalCallback, {"use_masking": True}
        eval_callback = eval_class(
            eval_env,
            callback_on_new_best=SaveBest(out, meta),
            callback_after_eval=recorder,
            n_eval_episodes=settings.n_eval_episodes,
            eval_freq=max(settings.eval_freq // n_envs, 1),
            log_path=str(out),
            best_model_save_path=str(out),
            deterministic=True,
            warn=False,
            verbose=verbose,
            **extra,
        )
        best_meta = out / "best_model.json"
        if checkpoint is not None:
            saved = state.get("evaluations", {})
            eval_callback.evaluations_timesteps = list(saved.get("timesteps", []))
            eval_callback.evaluations_results = list(saved.get("results", []))
            eval_callback.evaluations_length = list(saved.get("ep_lengths", []))
            eval_callback.evaluations_successes = list(saved.get("successes", []))
            if best_meta.is_file() and (out / "best_model.zip").is_file():
                # best_model.zip is the best any evaluation saw, even in a segment lost to
                # a kill after the checkpoint
                best = json.loads(best_meta.read_text(encoding="utf-8"))["mean_reward"]
                eval_callback.best_mean_reward = best
        callbacks.append(eval_callback)
    checkpointer = None
    if out is not None and settings.checkpoint_freq > 0:

        def checkpoint_state() -> dict:
            state = {**meta(), "episodes": counter.episodes, "eval_curve": eval_rows}
            if eval_callback is not None:
                state["evaluations"] = {
                    "timesteps": eval_callback.evaluations_timesteps,
                    "results": eval_callback.evaluations_results,
                    "ep_lengths": eval_callback.evaluations_length,
                    "successes": eval_callback.evaluations_successes,
                }
            return state

        checkpointer = RolloutCheckpoint(
            settings.checkpoint_freq, out / "checkpoints", checkpoint_state
        )
        callbacks.append(checkpointer)

    sb3_bar = progress_bar and find_spec("rich") is not None and find_spec("tqdm") is not None
    if progress_bar and not sb3_bar and find_spec("tqdm") is not None:
        callbacks.append(TqdmProgress())

    remaining = total - int(model.num_timesteps)
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=checkpoint is None,
            progress_bar=sb3_bar,
            tb_log_name="ppo",
        )
    if eval_callback is not None and not counter.stopped_by_budget:
        # One more evaluation at the final step, so that the last policy can be the best.
        last = eval_rows[-1]["timesteps"] if eval_rows else -1
        if last != model.num_timesteps:
            eval_callback.eval_freq = 1
            eval_callback.on_step()
    # A budget stop leaves episodes half run: each counts as a whole rollout.
    episodes = counter.episodes + counter.in_flight
    if out is not None:
        save_policy(model, out / "model.zip", {**meta(), "episodes": episodes}, "vecnormalize.pkl")
        _write_rows(out / "eval_curve.csv", eval_rows)
        if checkpointer is not None and not counter.stopped_by_budget:
            if not hasattr(checkpointer, "model"):  # learn() did not run: nothing was left
                checkpointer.init_callback(model)
            checkpointer.save()  # so that a --resume of a finished run trains nothing
    return TrainResult(
        model=model,
        timesteps=int(model.num_timesteps),
        episodes=episodes,
        eval_episodes=recorder.eval_episodes,
        eval_curve=eval_rows,
        resumed_from=resumed_from,
        train_time_s=time.perf_counter() - start_time,
        stopped_by_budget=counter.stopped_by_budget,
    )


# ---------------------------------------------------------------------------------------
# Saved policies: loading, rolling out, evaluating
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass
class Policy:
    """A trained model and the observation statistics it was trained with.

    Attributes:
        model: the SB3 model.
        algo: ``"maskable"`` (acts with masks) or ``"ppo"``.
        obs_normalizer: the VecNormalize whose ``normalize_obs`` the observations need, or
            None.
        meta: the model's sidecar JSON (env id, timesteps, episodes...), if any.
    """

    model: Any
    algo: str
    obs_normalizer: Any = None
    meta: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def from_model(cls, model, algo: str) -> Policy:
        """From a model in memory (its VecNormalize, if any, frozen by a copy)."""
        normalizer = model.get_vec_normalize_env()
        if normalizer is not None:
            normalizer = pickle.loads(pickle.dumps(normalizer))  # drops the venv
            normalizer.training = False
        return cls(model, algo, normalizer)

    def act(self, observation: np.ndarray, mask: np.ndarray | None) -> int:
        """The deterministic action at ``observation`` (masked for MaskablePPO)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        if self.algo == "maskable":
            action, _ = self.model.predict(obs, deterministic=True, action_masks=mask)
        else:
            action, _ = self.model.predict(obs, deterministic=True)
        return int(np.asarray(action).reshape(()))


def load_policy(
    model_path: str | Path, *, algo: str | None = None, vecnormalize_path: str | Path | None = None
) -> Policy:
    """A saved model (``model.zip``, ``best_model.zip``, a checkpoint) ready to act.

    The sidecar ``<stem>.json`` names the algorithm and the VecNormalize file saved with
    the model; ``algo`` and ``vecnormalize_path`` override it.
    """
    path = Path(model_path)
    if not path.is_file() and path.with_suffix(".zip").is_file():
        path = path.with_suffix(".zip")
    if not path.is_file():
        raise FileNotFoundError(f"no model at {str(model_path)!r}")
    sidecar = path.with_suffix(".json")
    meta = json.loads(sidecar.read_text(encoding="utf-8")) if sidecar.is_file() else {}
    algo = algo or meta.get("algo", "maskable")
    model = _algo_class(algo).load(str(path), device="cpu")
    if vecnormalize_path is None and meta.get("vecnormalize"):
        vecnormalize_path = path.with_name(meta["vecnormalize"])
    normalizer = None
    if vecnormalize_path is not None:
        with open(vecnormalize_path, "rb") as handle:
            normalizer = pickle.load(handle)
        normalizer.training = False
    return Policy(model, algo, normalizer, meta)


def _play(policy: Policy, env: UnderactuatedAvoidEnv, obs) -> np.ndarray:
    """Step ``env`` from ``obs`` to the end with the policy; the K-gene sequence it chose
    (after a failure padded with its last PSC, which the rollout never reaches)."""
    actions = []
    k = env.model.n_intervals
    while len(actions) < k:
        action = policy.act(obs, env.action_masks())
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    actions += [actions[-1]] * (k - len(actions))
    return np.asarray(actions, dtype=np.int64)


def rollout_policy(
    policy: Policy, scenario: Scenario | str | Path = "paper", *, virtual_force: bool = True
) -> SimulationResult:
    """The deterministic policy's sequence on ``scenario``, replayed by :func:`simulate`."""
    env = UnderactuatedAvoidEnv(scenario, virtual_force=virtual_force)
    obs, _ = env.reset(seed=0)
    sequence = _play(policy, env, obs)
    return simulate(env.scenario, sequence, virtual_force=virtual_force)


def evaluate_layouts(
    policy: Policy,
    seeds: Sequence[int] = HELDOUT_LAYOUT_SEEDS,
    *,
    base: Scenario | str | Path = "paper",
    virtual_force: bool = True,
) -> dict[str, Any]:
    """The deterministic policy on the layouts ``seeds`` of ``base`` (default the 100 held
    out): per-layout rows and the summary (success rate, mean E of the completed ones)."""
    env = UnderactuatedAvoidEnv(base, virtual_force=virtual_force, random_layouts=True)
    rows = []
    for seed in seeds:
        obs, _ = env.reset(options={"layout_seed": int(seed)})
        sequence = _play(policy, env, obs)
        result = simulate(env.scenario, sequence, virtual_force=virtual_force)
        rows.append(
            {
                "layout_seed": int(seed),
                "obstacles": len(env.scenario.obstacles),
                "outcome": result.outcome.label,
                "energy": result.energy,
                "score": result.score,
                "min_clearance": result.min_clearance,
                "sequence": " ".join(str(int(c)) for c in sequence),
            }
        )
    completed = [r["energy"] for r in rows if r["outcome"] == "completed"]
    return {
        "layouts": len(rows),
        "success_rate": len(completed) / len(rows) if rows else float("nan"),
        "mean_energy_completed": float(np.mean(completed)) if completed else float("nan"),
        "mean_score": float(np.mean([r["score"] for r in rows])) if rows else float("nan"),
        "rows": rows,
    }


# ---------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------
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
        model_path: a saved model to play instead of training one.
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
        verbose: int = 0,
    ):
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
        self.algo = algo
        self.hyperparams = load_hyperparams(
            DEFAULT_ENV_ID, hyperparams_file, **dict(hyperparams or {})
        )
        self.model_path = None if model_path is None else Path(model_path)
        self.verbose = verbose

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
        if self.model_path is not None:
            policy = load_policy(self.model_path)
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
            problem.evaluations += run.episodes  # each training episode was one rollout
            policy = Policy.from_model(run.model, self.algo)
            extra.update(timesteps=run.timesteps, training_episodes=run.episodes, seed=seed)
            run.model.get_env().close()
        result = rollout_policy(policy, problem.scenario, virtual_force=problem.virtual_force)
        problem.evaluate(result.sequence[None, :])
        return extra
