"""SAC's training: the settings, the training envs, the periodic evaluation that keeps the
best policy, and :func:`train_sac` (the package docstring is the manual)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["SACSettings", "layout_training_env", "play_deterministic", "play_layouts",
           "train_sac"]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class SACSettings:
    """Hyperparameters of a SAC run (SB3's names; the defaults are SB3's where not said).

    Attributes:
        n_envs: envs stepped together.
        learning_rate, buffer_size, batch_size, tau, gamma, train_freq, gradient_steps:
            SB3's SAC arguments (``gamma`` 0.99: with bootstrapping from a replay buffer an
            undiscounted target drifts; the time left is observed anyway).
        learning_starts: random steps before the first update.
        net_arch: hidden widths of the actor and the critics.
        reward_scale: the env's reward scale (1e-7: a completed paper episode near -1).
        log_offset: the offset of the log reward transform.
        control_steps: integration steps each action is held.
        eval_freq: env steps between evaluations of the deterministic policy.
    """

    n_envs: int = 4
    learning_rate: float = 3e-4
    buffer_size: int = 200_000
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    learning_starts: int = 1_000
    net_arch: tuple[int, ...] = (256, 256)
    reward_scale: float = 1e-7
    log_offset: float = 1e6
    control_steps: int = 5
    eval_freq: int = 2_000


def _normalized(model, obs: np.ndarray) -> np.ndarray:
    normalizer = model.get_vec_normalize_env()
    return obs if normalizer is None else normalizer.normalize_obs(obs)


def _act(model):
    """The deterministic policy of ``model`` as a function of the raw observation."""
    return lambda obs: model.predict(_normalized(model, obs), deterministic=True)[0]


def play_deterministic(model, scenario=None, *, control_steps: int = 5):
    """The deterministic policy of ``model`` on the torque env of ``scenario`` (default the
    torque task), its torques replayed by :func:`ua_env.simulate_torques`: the
    :class:`~ua_env.rollouts.simulate.SimulationResult` and the (periods, m) actions."""
    from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
    from ua_env.rollouts.torques import simulate_torques

    env = UnderactuatedAvoidTorqueEnv(scenario, control_steps=control_steps)
    obs, _ = env.reset()
    act = _act(model)
    actions = []
    periods = env.model.n_steps // control_steps
    while len(actions) < periods:
        action = act(obs)
        actions.append(np.asarray(action, dtype=np.float64))
        obs, _, terminated, _, _ = env.step(action)
        if terminated:
            break
    # After a failure the rest never runs; zero torques fill the sequence's shape.
    actions += [np.zeros(env.model.m)] * (periods - len(actions))
    held = np.repeat(np.asarray(actions), control_steps, axis=0)
    limits = np.asarray(env.scenario.limits.torque)
    return simulate_torques(env.scenario, np.clip(held, -limits, limits)), np.asarray(actions)


def _layout_env(settings: SACSettings, reward_scale: float):
    from optimizers.common.torque_layouts import TorqueLayoutEnv

    return TorqueLayoutEnv(control_steps=settings.control_steps, reward_scale=reward_scale)


def play_layouts(model, seeds: Sequence[int], settings: SACSettings = SACSettings()) -> list[dict]:  # noqa: B008  # fmt: skip
    """The deterministic policy of ``model`` once on each random layout of ``seeds``
    (:class:`~optimizers.common.torque_layouts.TorqueLayoutEnv`, the torque task's limits):
    the rows of :func:`~optimizers.common.torque_layouts.play_torque_layouts`, E and score
    unscaled."""
    from optimizers.common.torque_layouts import play_torque_layouts

    return play_torque_layouts(_act(model), _layout_env(settings, 1.0), seeds)


def layout_training_env(settings: SACSettings = SACSettings()):  # noqa: B008
    """The random-layout training env: SB3's ``DummyVecEnv`` of ``n_envs``
    :class:`~optimizers.common.torque_layouts.TorqueLayoutEnv`, each reset a fresh layout
    drawn from the env's ``np_random`` (seeded by ``VecEnv.seed``), never a named one, so
    no held-out or validation layout is trained on."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    factory = [lambda: _layout_env(settings, settings.reward_scale)] * settings.n_envs
    return DummyVecEnv(factory)


def _training_env(settings: SACSettings, scenario, layouts: bool, seed: int):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from optimizers.solvers.ppo.envs import ScoreRewardTransform
    from ua_env.envs.torque_sb3_vec_env import UnderactuatedAvoidTorqueVecEnv

    if layouts:
        venv = layout_training_env(settings)
    else:
        venv = UnderactuatedAvoidTorqueVecEnv(settings.n_envs, scenario,
                                              control_steps=settings.control_steps,
                                              reward_scale=settings.reward_scale)  # fmt: skip
    venv = ScoreRewardTransform(VecMonitor(venv), "log", settings.reward_scale,
                                settings.log_offset)  # fmt: skip
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=settings.gamma)
    venv.seed(seed)
    return venv


def _evaluator(settings: SACSettings, scenario, validation: Sequence[int] | None):
    """``evaluate(model) -> (row, score)``: one evaluation's curve row and the score the
    selection minimises (the task's score, or the mean score over the validation layouts)."""
    if validation is None:
        def evaluate(model):
            result, _ = play_deterministic(model, scenario, control_steps=settings.control_steps)
            return {"outcome": result.outcome.label, "score": result.score,
                    "energy": result.energy, "final_error": result.max_angle_error,
                    "reached_goal": result.reached_goal}, result.score  # fmt: skip
    else:
        def evaluate(model):
            rows = play_layouts(model, validation, settings)
            score = float(np.mean([r["score"] for r in rows]))
            return {"mean_score": score, "reached_goal": sum(r["reached_goal"] for r in rows),
                    "completed": sum(r["outcome"] == "completed" for r in rows),
                    "layouts": len(rows)}, score  # fmt: skip
    return evaluate


def _evaluation_callback(settings: SACSettings, evaluate, curve: list, best: dict, started):
    from stable_baselines3.common.callbacks import BaseCallback

    class Evaluate(BaseCallback):
        """Every ``eval_freq`` steps: the deterministic policy's score; the best kept."""

        def __init__(self):
            super().__init__()
            self._next = settings.eval_freq

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                self._next += settings.eval_freq
                self.evaluate()
            return True

        def evaluate(self):
            row, score = evaluate(self.model)
            wall = round(time.perf_counter() - started, 2)
            curve.append({"timesteps": self.num_timesteps, "wall_s": wall, **row})
            if "score" not in best or score < best["score"]:
                best.update(score=score, timesteps=self.num_timesteps,
                            policy={k: v.clone() for k, v in
                                    self.model.policy.state_dict().items()},
                            obs_rms=_copy_rms(self.model))  # fmt: skip

    return Evaluate()


def _copy_rms(model):
    normalizer = model.get_vec_normalize_env()
    return None if normalizer is None else normalizer.obs_rms.copy()


def train_sac(timesteps: int, *, seed: int = 0, scenario=None,
              validation: Sequence[int] | None = None,
              settings: SACSettings = SACSettings(), verbose: int = 0) -> dict[str, Any]:  # noqa: B008  # fmt: skip
    """Train SAC for ``timesteps`` env steps and keep the policy of the best evaluation.

    With ``validation`` None, on the torque env of ``scenario`` (default the torque task),
    each evaluation the task itself, and the kept policy replayed once at the end by
    ``simulate_torques`` (``result``, ``actions``). With ``validation`` a sequence of layout
    seeds, on random layouts (:func:`layout_training_env`), each evaluation the mean score
    over those layouts; ``result`` is then None: score the kept policy with
    :func:`play_layouts`. Returns the model (the kept weights and observation statistics
    loaded), the evaluation curve, ``best_timesteps``, ``result``, ``actions`` and the
    timings ``train_s`` and ``wall_s``."""
    from stable_baselines3 import SAC

    from optimizers.solvers.ppo.models import limited_threads, without_log_folder

    if timesteps < 1:
        raise ValueError(f"timesteps must be >= 1, got {timesteps!r}")
    if validation is not None and (scenario is not None or not len(validation)):
        raise ValueError("validation layouts need at least one seed, and no scenario "
                         "(the layouts are drawn from the paper scenario)")  # fmt: skip
    started = time.perf_counter()
    venv = _training_env(settings, scenario, validation is not None, seed)
    curve: list[dict] = []
    best: dict = {}
    with limited_threads(1):
        model = SAC("MlpPolicy", venv, learning_rate=settings.learning_rate,
                    buffer_size=settings.buffer_size, learning_starts=settings.learning_starts,
                    batch_size=settings.batch_size, tau=settings.tau, gamma=settings.gamma,
                    train_freq=settings.train_freq, gradient_steps=settings.gradient_steps,
                    policy_kwargs={"net_arch": list(settings.net_arch)}, seed=seed,
                    device="cpu", verbose=verbose)  # fmt: skip
        without_log_folder(model, verbose)  # no empty <tempdir>/SB3-<date> folder
        evaluate = _evaluator(settings, scenario, validation)
        callback = _evaluation_callback(settings, evaluate, curve, best, started)
        model.learn(total_timesteps=timesteps, callback=callback)
        train_s = time.perf_counter() - started
        if not curve or curve[-1]["timesteps"] != model.num_timesteps:
            callback.evaluate()  # the final policy is a candidate too
        model.policy.load_state_dict(best["policy"])
        normalizer = model.get_vec_normalize_env()
        if best["obs_rms"] is not None:
            normalizer.obs_rms = best["obs_rms"]
        normalizer.training = False
        result, actions = None, None
        if validation is None:
            result, actions = play_deterministic(model, scenario,
                                                 control_steps=settings.control_steps)  # fmt: skip
    return {"model": model, "curve": curve, "best_timesteps": best["timesteps"],
            "result": result, "actions": actions, "train_s": train_s,
            "wall_s": time.perf_counter() - started}  # fmt: skip
