"""PPO on ua-env with Stable-Baselines3: training, saved policies, and the solver ``ppo``.

>>> from optimizers.solvers.ppo import train, load_policy, rollout_policy      # doctest: +SKIP
>>> run = train("UnderactuatedAvoid-v0", out="runs/ppo-paper")               # doctest: +SKIP
>>> policy = load_policy("runs/ppo-paper/best_model.pt")                   # doctest: +SKIP
>>> rollout_policy(policy, "paper").summary()                               # doctest: +SKIP

The algorithm is sb3-contrib's ``MaskablePPO`` (``algo="maskable"``, the default): the env's
``action_masks()`` keeps it off the PSCs that are inadmissible at the current state. Plain
SB3 ``PPO`` (``algo="ppo"``) sees no masks and must learn to avoid them (choosing one ends
the episode "singular").

**Environments.** A fixed-scenario id (``UnderactuatedAvoid-v0``, with any ``scenario``)
trains on :class:`ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv`, all envs in one compiled
call. ``UnderactuatedAvoidRandom-v0`` trains on the same engine with ``random_layouts=True``
(each env row on its own layout, drawn at each autoreset from the row's stream), or on
SB3's ``DummyVecEnv``/``SubprocVecEnv`` of scalar envs (hyperparameter ``vec_env``), whose
``action_masks()`` MaskablePPO reaches through ``env_method``, no ``ActionMasker`` needed.
Both are wrapped in ``VecMonitor`` (episode statistics in the logs) and ``VecNormalize``.

**Hyperparameters** live in ``optimizers/solvers/ppo/hyperparams/ppo.toml``, one table per env id,
as the RL Zoo keeps them; :class:`PPOSettings` documents every key, and an unknown key is an
error that names it.

**Rewards: a fixed scale, a log transform, no reward normalisation.** The env's return is
``-reward_scale * score`` (:mod:`ua_env.physics.outcome`); ``reward_scale = 1e-7`` puts a
completed paper rollout near -1 and a failure near -300, what the episode statistics and
evaluations report (``mean_score = -mean_reward / reward_scale``). The agent learns, by
default (``reward_transform = "log"``), from :class:`ScoreRewardTransform`: interval rewards
that sum to ``-log(1 + score / 1e6)``, strictly decreasing in the score, so the ranking of
rollouts and the best deterministic policy are unchanged, while a failure costs a few times a
good completion instead of hundreds (why, and what it measured: docs/rl.md, "Rewards").
VecNormalize normalises the observations (their units differ) but not the rewards (a running
scale that early failures inflate would drift); its statistics are saved beside each model
and :func:`load_policy` applies them. ``gamma = 1``: the horizon is finite and the time left
is observed, so the undiscounted return, the quantity to optimise, is what the critic learns.

**Evaluation accounting** (what ``evaluations`` means for PPO, so that it compares with the
other solvers' budgets): every training episode is one rollout of one sequence and counts as
one evaluation, a failed (shorter) one too; so do the episodes of the periodic evaluations
that pick the best model, and the final deterministic rollout. In the solver the budget
bounds that number: training stops before the episodes started would exceed
``budget - 1`` (the envs' episodes in flight count as whole ones), and the last evaluation
is the deterministic policy's sequence, scored by ``Problem.evaluate``. Repeated sequences
are not free here, unlike in :class:`optimizers.solvers.base.Problem`: the agent pays for each
episode it runs.

**Files** a training run with ``out`` writes: ``model.pt`` + ``vecnormalize.json`` (the final
policy's weights and normaliser statistics), ``best_model.pt`` + ``best_vecnormalize.json``
(the best evaluation's), ``*.json`` sidecars describing each model, ``eval_curve.csv``,
``config.json`` (what a resume must match) and ``checkpoints/`` (see
:class:`RolloutCheckpoint`); ``tb/`` too if TensorBoard is installed. None of them is a
pickle (:mod:`~optimizers.solvers.ppo.weights`); SB3's own zip is read only with
``load_policy(..., trust_pickle=True)``.

**Modules**: :mod:`~optimizers.solvers.ppo.settings` (hyperparameters),
:mod:`~optimizers.solvers.ppo.envs` (VecEnvs and the reward transform),
:mod:`~optimizers.solvers.ppo.models` (the SB3 model, threads),
:mod:`~optimizers.solvers.ppo.callbacks`, :mod:`~optimizers.solvers.ppo.files` (what a run
writes), :mod:`~optimizers.solvers.ppo.training` (:func:`train`),
:mod:`~optimizers.solvers.ppo.policy` (saved policies) and
:mod:`~optimizers.solvers.ppo.solver` (the solver ``ppo``); every public name is importable
from ``optimizers.solvers.ppo`` itself.
"""

from optimizers.solvers.ppo.callbacks import RolloutCheckpoint
from optimizers.solvers.ppo.envs import (
    ScoreRewardTransform,
    is_random_id,
    make_eval_env,
    make_training_env,
)
from optimizers.solvers.ppo.files import latest_checkpoint, read_eval_curve, save_policy
from optimizers.solvers.ppo.models import limited_threads, without_log_folder
from optimizers.solvers.ppo.policy import Policy, evaluate_layouts, load_policy, rollout_policy
from optimizers.solvers.ppo.settings import (
    ALGOS,
    DEFAULT_ENV_ID,
    RANDOM_ENV_ID,
    VALIDATION_LAYOUT_SEED_BASE,
    VALIDATION_LAYOUT_SEEDS,
    PPOSettings,
    RunMismatch,
    load_hyperparams,
)
from optimizers.solvers.ppo.solver import PPOSolver
from optimizers.solvers.ppo.training import TrainResult, train
from optimizers.solvers.ppo.weights import ObsNormalizer, PolicyFileError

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
    "VALIDATION_LAYOUT_SEEDS",
    "evaluate_layouts",
    "is_random_id",
    "latest_checkpoint",
    "limited_threads",
    "load_hyperparams",
    "load_policy",
    "ObsNormalizer",
    "PolicyFileError",
    "make_eval_env",
    "make_training_env",
    "read_eval_curve",
    "rollout_policy",
    "save_policy",
    "train",
    "without_log_folder",
]
