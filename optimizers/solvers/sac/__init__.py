"""SAC on the torque env: a continuous-action RL baseline (Stable-Baselines3's ``SAC``).

The agent commands the motors directly, one control period at a time, on one of two tasks:

* **the paper torque task** (``UnderactuatedAvoidTorque-v0``: the paper scenario on the
  physical plant with the torque task's limits), trained on
  :class:`~ua_env.envs.torque_sb3_vec_env.UnderactuatedAvoidTorqueVecEnv` (all envs in one
  compiled call); each evaluation plays the task once (the policy is deterministic, as
  PPO's fixed-scenario evaluation), and the kept policy's torques are replayed once at the
  end by :func:`ua_env.simulate_torques` (the reported E, final error and goal);
* **random layouts** (``validation=`` layout seeds), trained on SB3's ``DummyVecEnv`` of
  :class:`~optimizers.common.torque_layouts.TorqueLayoutEnv`, a fresh layout of the paper
  scenario at every reset, with the same motor limits (:func:`layout_training_env`); each
  evaluation plays the validation layouts once, and the policy of the best mean score is
  kept, for the caller to score once on the held-out layouts (:func:`play_layouts`).

Training keeps the discipline of the PPO baseline (:mod:`optimizers.solvers.ppo`), with its
pieces: ``VecMonitor``, PPO's :class:`~optimizers.solvers.ppo.envs.ScoreRewardTransform` (the
agent learns from ``-log(1 + score / log_offset)``, the ranking of the score with a failure a
few times a good completion instead of hundreds) and ``VecNormalize`` of the observations;
torch on one thread (:func:`optimizers.solvers.ppo.models.limited_threads`). The command is
:mod:`optimizers.cli.sac`; docs/rl.md, "Continuous actions: SAC", has the figures.
"""

from optimizers.solvers.sac.training import (
    SACSettings,
    layout_training_env,
    play_deterministic,
    play_layouts,
    train_sac,
)

__all__ = ["SACSettings", "layout_training_env", "play_deterministic", "play_layouts",
           "train_sac"]  # fmt: skip
