"""SAC on the torque env: a continuous-action RL baseline (Stable-Baselines3's ``SAC``).

The agent commands the motors of ``UnderactuatedAvoidTorque-v0`` (the paper scenario on the
physical plant, the torque task's limits) directly, one control period at a time. Training
keeps the discipline of the PPO baseline (:mod:`optimizers.solvers.ppo`), with its pieces:

* the training env is :class:`~ua_env.envs.torque_sb3_vec_env.UnderactuatedAvoidTorqueVecEnv`
  (all envs in one compiled call) under ``VecMonitor``, PPO's
  :class:`~optimizers.solvers.ppo.envs.ScoreRewardTransform` (the agent learns from
  ``-log(1 + score / log_offset)``, the ranking of the score with a failure a few times a
  good completion instead of hundreds) and ``VecNormalize`` of the observations;
* every ``eval_freq`` steps the deterministic policy is played on the *validation* task and
  the best one is kept (on the fixed scenario that is the scenario itself, one
  deterministic episode, as for PPO's fixed id);
* the kept policy is scored once at the end: its torques replayed by
  :func:`ua_env.simulate_torques` (the reported E, final error and goal);
* torch runs on one thread (:func:`optimizers.solvers.ppo.models.limited_threads`).

Command (writes ``OUT/result.json``, ``OUT/eval_curve.csv`` and the kept policy's weights
``OUT/best_policy.pt``, tensors only)::

    python -m optimizers.cli.sac --timesteps 20000 --seed 0 --out runs/sac-torque-seed0
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
import time
from typing import Any

import numpy as np

__all__ = ["SACSettings", "play_deterministic", "train_sac", "main"]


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


def play_deterministic(model, scenario=None, *, control_steps: int = 5):
    """The deterministic policy of ``model`` on the torque env of ``scenario`` (default the
    torque task), its torques replayed by :func:`ua_env.simulate_torques`: the
    :class:`~ua_env.rollouts.simulate.SimulationResult` and the (periods, m) actions."""
    from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
    from ua_env.rollouts.torques import simulate_torques

    env = UnderactuatedAvoidTorqueEnv(scenario, control_steps=control_steps)
    obs, _ = env.reset()
    actions = []
    periods = env.model.n_steps // control_steps
    while len(actions) < periods:
        action, _ = model.predict(_normalized(model, obs), deterministic=True)
        actions.append(np.asarray(action, dtype=np.float64))
        obs, _, terminated, _, _ = env.step(action)
        if terminated:
            break
    # After a failure the rest never runs; zero torques fill the sequence's shape.
    actions += [np.zeros(env.model.m)] * (periods - len(actions))
    held = np.repeat(np.asarray(actions), control_steps, axis=0)
    limits = np.asarray(env.scenario.limits.torque)
    return simulate_torques(env.scenario, np.clip(held, -limits, limits)), np.asarray(actions)


def _evaluation_callback(settings: SACSettings, scenario, curve: list, best: dict, started):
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
            result, _ = play_deterministic(self.model, scenario,
                                           control_steps=settings.control_steps)  # fmt: skip
            wall = round(time.perf_counter() - started, 2)
            row = {"timesteps": self.num_timesteps, "wall_s": wall,
                   "outcome": result.outcome.label, "score": result.score,
                   "energy": result.energy, "final_error": result.max_angle_error,
                   "reached_goal": result.reached_goal}  # fmt: skip
            curve.append(row)
            if "score" not in best or result.score < best["score"]:
                best.update(score=result.score, timesteps=self.num_timesteps,
                            policy={k: v.clone() for k, v in
                                    self.model.policy.state_dict().items()},
                            obs_rms=_copy_rms(self.model))  # fmt: skip

    return Evaluate()


def _copy_rms(model):
    normalizer = model.get_vec_normalize_env()
    return None if normalizer is None else normalizer.obs_rms.copy()


def train_sac(timesteps: int, *, seed: int = 0, scenario=None,
              settings: SACSettings = SACSettings(), verbose: int = 0) -> dict[str, Any]:  # noqa: B008  # fmt: skip
    """Train SAC for ``timesteps`` env steps on the torque env of ``scenario`` (default the
    torque task) and score the policy of the best evaluation (see the module docstring).
    Returns the model (with the best policy's weights loaded), the evaluation curve, the
    final result and the timings."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from optimizers.solvers.ppo.envs import ScoreRewardTransform
    from optimizers.solvers.ppo.models import limited_threads, without_log_folder
    from ua_env.envs.torque_sb3_vec_env import UnderactuatedAvoidTorqueVecEnv

    if timesteps < 1:
        raise ValueError(f"timesteps must be >= 1, got {timesteps!r}")
    started = time.perf_counter()
    venv = UnderactuatedAvoidTorqueVecEnv(settings.n_envs, scenario,
                                          control_steps=settings.control_steps,
                                          reward_scale=settings.reward_scale)  # fmt: skip
    venv = ScoreRewardTransform(VecMonitor(venv), "log", settings.reward_scale,
                                settings.log_offset)  # fmt: skip
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=settings.gamma)
    venv.seed(seed)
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
        callback = _evaluation_callback(settings, scenario, curve, best, started)
        model.learn(total_timesteps=timesteps, callback=callback)
        train_s = time.perf_counter() - started
        if not curve or curve[-1]["timesteps"] != model.num_timesteps:
            callback.evaluate()  # the final policy is a candidate too
        model.policy.load_state_dict(best["policy"])
        normalizer = model.get_vec_normalize_env()
        if best["obs_rms"] is not None:
            normalizer.obs_rms = best["obs_rms"]
        normalizer.training = False
        result, actions = play_deterministic(model, scenario,
                                             control_steps=settings.control_steps)  # fmt: skip
    return {"model": model, "curve": curve, "best_timesteps": best["timesteps"],
            "result": result, "actions": actions, "train_s": train_s,
            "wall_s": time.perf_counter() - started}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    from optimizers.cli.args import OneLineErrorParser, output_path, positive_int

    parser = OneLineErrorParser(
        prog="python -m optimizers.cli.sac",
        description="SAC (Stable-Baselines3) on the torque env UnderactuatedAvoidTorque-v0.",
    )
    parser.add_argument("--timesteps", type=positive_int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-freq", type=positive_int, default=SACSettings.eval_freq)
    parser.add_argument("--learning-starts", type=int, default=SACSettings.learning_starts)
    parser.add_argument("--out", required=True, type=output_path)
    parser.add_argument("--force", action="store_true", help="replace a finished run in --out")
    args = parser.parse_args(argv)
    if args.seed < 0 or args.learning_starts < 0:
        parser.error("--seed and --learning-starts must be >= 0")
    from ua_env.io.outdir import prepare_output_dir

    if (args.out / "result.json").exists() and not args.force:
        parser.error(f"{args.out} holds a finished run (result.json); pass --force to replace it")
    try:
        prepare_output_dir(args.out)
    except OSError as exc:
        parser.error(str(exc))
    settings = SACSettings(eval_freq=args.eval_freq, learning_starts=args.learning_starts)
    run = train_sac(args.timesteps, seed=args.seed, settings=settings)
    import torch

    from ua_env.io.atomic import atomic_write_text

    torch.save(run["model"].policy.state_dict(), args.out / "best_policy.pt")
    with open(args.out / "eval_curve.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(run["curve"][0]))
        writer.writeheader()
        writer.writerows(run["curve"])
    result = run["result"]
    given = sys.argv[1:] if argv is None else argv
    summary = {
        "command": " ".join(["python -m optimizers.cli.sac", *given]),
        "algo": "SAC (stable-baselines3)", "seed": args.seed, "timesteps": args.timesteps,
        "settings": dataclasses.asdict(settings), "best_timesteps": run["best_timesteps"],
        "train_s": round(run["train_s"], 2), "wall_s": round(run["wall_s"], 2),
        "best": {"outcome": result.outcome.label, "energy": result.energy,
                 "score": result.score, "final_error": result.max_angle_error,
                 "reached_goal": result.reached_goal, "min_clearance": result.min_clearance},
    }  # fmt: skip
    atomic_write_text(args.out / "result.json", json.dumps(summary, indent=2) + "\n")
    print(f"SAC seed {args.seed}, {args.timesteps} steps in {run['train_s']:.0f} s: best policy "
          f"(at {run['best_timesteps']} steps) {result.outcome.label}, E {result.energy:.4g}, "
          f"final error {result.max_angle_error:.3f} rad, goal "
          f"{'reached' if result.reached_goal else 'missed'}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
