"""The VecEnvs PPO trains and evaluates on, and the reward transform it learns from.

Every id trains on the compiled :class:`ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv`
(the random-layout id with ``random_layouts=True``, a layout per env row; the robust id
with ``random_plants=True``, a true plant per env row), or the random ids on SB3's
``DummyVecEnv``/``SubprocVecEnv`` of scalar envs with ``vec_env`` (see
:mod:`optimizers.solvers.ppo`)."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

import ua_env  # noqa: F401  (registers the env ids)
from optimizers.solvers.ppo.layout_replay import LayoutReplay
from optimizers.solvers.ppo.settings import (
    VALIDATION_PLANT_SEED_BASE,
    PPOSettings,
    validation_layout_seeds,
)
from ua_env.envs.registration import ENV_IDS
from ua_env.scenarios.scenario import Scenario, load_scenario


def registered(env_id: str) -> dict:
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; ua-env registers {sorted(ENV_IDS)}")
    return ENV_IDS[env_id]


def is_random_id(env_id: str) -> bool:
    """Whether ``env_id`` draws a new layout at every reset."""
    return bool(registered(env_id).get("random_layouts", False))


def is_robust_id(env_id: str) -> bool:
    """Whether ``env_id`` draws a new true plant at every reset."""
    return bool(registered(env_id).get("random_plants", False))


def id_scenario(env_id: str, scenario: Scenario | str | None = None) -> Scenario:
    """The scenario ``env_id`` runs: ``scenario`` (default the id's own) with the plant and
    the ``[uncertainty]`` table the id sets, if it sets them."""
    kwargs = registered(env_id)
    base = kwargs["scenario"] if scenario is None else scenario
    return load_scenario(base).with_plant(kwargs.get("plant"), kwargs.get("uncertainty"))


class _EvalEpisodes(gym.Wrapper):
    """For evaluation envs: ``info["is_success"]`` at the end of every episode (the env's:
    the goal reached; False for an episode cut by a time limit), and with ``seeds`` each
    reset plays the next of them as reset option ``option`` (``"layout_seed"`` or
    ``"plant_seed"``), round and round."""

    def __init__(self, env, seeds: Sequence[int] | None = None, option: str = "layout_seed"):
        super().__init__(env)
        self.seeds = None if seeds is None else tuple(seeds)
        self.option = option
        self._next = 0

    def reset(self, *, seed=None, options=None):
        if self.seeds:
            options = {**(options or {}), self.option: self.seeds[self._next]}
            self._next = (self._next + 1) % len(self.seeds)
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info["is_success"] = bool(info.get("is_success", False))
        return obs, reward, terminated, truncated, info


def _make_scalar_env(
    env_id, scenario, virtual_force, reward_scale, seeds=None, evaluation=False,
    option="layout_seed",
):  # fmt: skip
    """One scalar env (module level, so that SubprocVecEnv can pickle the factory)."""
    env = gym.make(
        env_id,
        scenario=scenario,
        virtual_force=virtual_force,
        reward_scale=reward_scale,
        max_episode_steps=scenario.n_intervals,
        disable_env_checker=True,
    )
    return _EvalEpisodes(env, seeds, option) if evaluation else env


def check_layout_replay(env_id: str, settings: PPOSettings) -> None:
    """A ``ValueError`` if ``settings`` ask for layout replay where there are no layouts
    to replay: it needs the random-layout id on the native VecEnv."""
    if settings.layout_replay and not (is_random_id(env_id) and settings.vec_env == "native"):
        raise ValueError(
            "layout_replay needs a random-layout id on the native VecEnv "
            f'(vec_env = "native"); got {env_id} with vec_env = {settings.vec_env!r}'
        )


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
    random, robust = is_random_id(env_id), is_robust_id(env_id)
    check_layout_replay(env_id, settings)
    if (random or robust) and settings.vec_env != "native":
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
        random_layouts=random,
        random_plants=robust,
    )
    if settings.layout_replay:
        return LayoutReplay(
            venv,
            settings.layout_replay,
            capacity=settings.replay_capacity,
            retire_after=settings.replay_retire_after,
        )
    return VecMonitor(venv)


def make_eval_env(
    env_id: str, scenario: Scenario, settings: PPOSettings, *, virtual_force: bool = True
):
    """One scalar env for the periodic evaluation, wrapped as the training env is (so that
    SB3 can copy the VecNormalize statistics over): the fixed scenario, for the random id
    the validation layouts (:func:`~optimizers.solvers.ppo.settings.validation_layout_seeds`)
    in turn, for the robust id
    the validation plants of seeds ``VALIDATION_PLANT_SEED_BASE + i``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    seeds, option = None, "layout_seed"
    if is_random_id(env_id):
        seeds = list(validation_layout_seeds(settings.n_eval_episodes))
    elif is_robust_id(env_id):
        base, option = VALIDATION_PLANT_SEED_BASE, "plant_seed"
        seeds = list(range(base, base + settings.n_eval_episodes))
    factory = functools.partial(
        _make_scalar_env, env_id, scenario, virtual_force, settings.reward_scale, seeds, True,
        option,
    )  # fmt: skip
    venv = transformed(VecMonitor(DummyVecEnv([factory])), settings, evaluation=True)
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


def transformed(venv, settings: PPOSettings, *, evaluation: bool = False):
    transform = "linear" if evaluation else settings.reward_transform
    return ScoreRewardTransform(venv, transform, settings.reward_scale, settings.log_offset)


def normalized(venv, settings: PPOSettings):
    from stable_baselines3.common.vec_env import VecNormalize

    if not settings.normalize and not settings.normalize_reward:
        return venv
    return VecNormalize(
        venv,
        norm_obs=settings.normalize,
        norm_reward=settings.normalize_reward,
        gamma=settings.gamma,
    )
