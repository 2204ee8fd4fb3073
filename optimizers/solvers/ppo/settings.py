"""PPO's hyperparameters: :class:`PPOSettings` (one table of ``hyperparams/ppo.toml``), the
env ids and algorithms it knows, and :func:`load_hyperparams`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from optimizers.common.packaged_toml import read_packaged_toml, read_toml
from ua_env.io.checks import check_int, check_number, is_int
from ua_env.io.text_input import parse_toml
from ua_env.scenarios.layouts import layout_seed_set

DEFAULT_ENV_ID = "UnderactuatedAvoid-v0"
RANDOM_ENV_ID = "UnderactuatedAvoidRandom-v0"
ROBUST_ENV_ID = "UnderactuatedAvoidRobust-v0"
#: ``maskable``: sb3-contrib MaskablePPO (masks in training and evaluation); ``ppo``: SB3 PPO.
ALGOS = ("maskable", "ppo")
#: The first validation layout seed: the validation set lies apart from the held-out
#: seeds (10 000 onwards) that stay unseen. Version 1 of the set was ``BASE .. BASE + n - 1``.
VALIDATION_LAYOUT_SEED_BASE = 20_000
#: Seeds from BASE on whose layout no search reached the goal within its tolerance
#: (``python -m optimizers.benchmark.layout_feasibility --set validation``, which stores the
#: searches' plans in ``optimizers/benchmark/suites/validation-feasibility.toml``).
_VALIDATION_LEFT_OUT: frozenset[int] = frozenset({
    20001, 20007, 20008, 20012, 20013, 20015, 20018, 20021, 20029, 20041, 20043, 20044, 20049,
    20051, 20068, 20072, 20074, 20081, 20085, 20086, 20088, 20089, 20103, 20109, 20111, 20116,
    20124, 20126,
})  # fmt: skip
#: The validation layouts a random-layout run's periodic evaluation plays (its first
#: ``n_eval_episodes``, :func:`validation_layout_seeds`): the first 100 from BASE on whose
#: layout has a goal-reaching plan, as the held-out set of version 2.
VALIDATION_LAYOUT_SEEDS: tuple[int, ...] = layout_seed_set(
    VALIDATION_LAYOUT_SEED_BASE, 100, _VALIDATION_LEFT_OUT
)
#: The periodic evaluation of a random-plant run plays the plants of seeds ``BASE .. BASE +
#: n - 1``: training-namespace draws that no training reset makes (resets draw their plant
#: seeds >= :data:`ua_env.envs.plant_draws.TRAINING_PLANT_SEED_MIN`), apart from the
#: held-out draws, which no seed reaches.
VALIDATION_PLANT_SEED_BASE = 20_000
CHECKPOINT_PREFIX = "ppo"
#: Most behaviour-cloning steps before training (``demo_pretrain_steps``): ~100 per second.
MAX_PRETRAIN_STEPS = 1_000_000
#: Most parallel envs (``n_envs``): each holds a workspace and a row of the batch, and a
#: rollout of n_steps x n_envs observations is kept in memory.
MAX_ENVS = 4_096
#: Most rollout steps per env (``n_steps``) and the largest rollout buffer (n_steps x n_envs).
MAX_ROLLOUT = 1_048_576
#: The widest layer and the most layers of ``net_arch``: far above what this task needs, and
#: below what takes the machine's memory.
MAX_LAYER_WIDTH, MAX_LAYERS = 4_096, 16
_ACTIVATIONS = ("tanh", "relu")


class RunMismatch(ValueError):
    """``resume`` found a run in ``out`` made with other arguments than the ones given."""


def validation_layout_seeds(n: int) -> tuple[int, ...]:
    """The first ``n`` validation layouts; a ``ValueError`` beyond the checked set."""
    n = check_int("n_eval_episodes", n, minimum=0)
    if n > len(VALIDATION_LAYOUT_SEEDS):
        raise ValueError(
            f"n_eval_episodes = {n}: the random-layout id validates on at most "
            f"{len(VALIDATION_LAYOUT_SEEDS)} layouts (VALIDATION_LAYOUT_SEEDS)"
        )
    return VALIDATION_LAYOUT_SEEDS[:n]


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
        vec_env: the random id's VecEnv: ``"native"`` (default, the compiled
            :class:`~ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv`, one layout per row),
            or SB3's ``"dummy"`` or ``"subproc"`` of scalar envs (the same episodes, slower).
        layout_replay: the random id on the native VecEnv: the probability that a training
            reset replays a layout the policy failed on instead of a fresh draw
            (:mod:`optimizers.solvers.ppo.layout_replay`); 0 (default): fresh draws only.
        replay_capacity: most failed layouts kept for replay.
        replay_retire_after: a replayed layout leaves after this many completions in a row.
        demonstrations: the random id (a set of layouts) or the robust id (a set of
            plants): a demonstration set, by the name of a file of
            ``optimizers/solvers/ppo/demonstration_sets`` or a path
            (:mod:`optimizers.solvers.ppo.demonstrations`).
        demo_coef: the weight of the behaviour-cloning term on ``demonstrations``; 0
            (default): PPO alone.
        demo_pretrain_steps: gradient steps of behaviour cloning alone (mini-batches of
            ``batch_size``) before a fresh run's first rollout, the observation statistics
            first set from the demonstrations; 0 (default): none. ``demo_coef = 0`` turns
            the demonstrations off, this too.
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
    vec_env: str = "native"
    layout_replay: float = 0.0
    replay_capacity: int = 256
    replay_retire_after: int = 3
    demonstrations: str = ""
    demo_coef: float = 0.0
    demo_pretrain_steps: int = 0

    def __post_init__(self):
        object.__setattr__(self, "net_arch", tuple(self.net_arch))
        positive = (
            "n_envs",
            "n_steps",
            "batch_size",
            "n_epochs",
            "total_timesteps",
            "n_eval_episodes",
            "replay_capacity",
            "replay_retire_after",
        )
        for name in positive:
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum=1))
        if self.n_envs > MAX_ENVS:
            raise ValueError(f"n_envs must be at most {MAX_ENVS:,}, got {self.n_envs:,}")
        if self.n_steps * self.n_envs > MAX_ROLLOUT:
            raise ValueError(
                f"a rollout of n_steps x n_envs = {self.n_steps * self.n_envs:,} steps is more "
                f"than {MAX_ROLLOUT:,}: lower n_steps or n_envs"
            )
        for name in ("eval_freq", "checkpoint_freq"):
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum=0))
        object.__setattr__(self, "demo_pretrain_steps", check_int(
            "demo_pretrain_steps", self.demo_pretrain_steps, minimum=0,
            maximum=MAX_PRETRAIN_STEPS))  # fmt: skip
        floats = {  # name: the bounds of check_number
            "log_offset": {"above": 0},
            "learning_rate": {"above": 0},
            "gamma": {"above": 0, "maximum": 1},
            "gae_lambda": {"minimum": 0, "maximum": 1},
            "ent_coef": {"minimum": 0},
            "clip_range": {"above": 0},
            "vf_coef": {"minimum": 0},
            "max_grad_norm": {"minimum": 0},
            "reward_scale": {"above": 0},
            "layout_replay": {"minimum": 0, "maximum": 1},
            "demo_coef": {"minimum": 0},
        }
        for name, bounds in floats.items():
            object.__setattr__(self, name, check_number(name, getattr(self, name), **bounds))
        if not self.net_arch or any(not is_int(w) or w < 1 for w in self.net_arch):
            raise ValueError(
                f"net_arch must be a list of positive layer widths, got {self.net_arch}"
            )
        if len(self.net_arch) > MAX_LAYERS or max(self.net_arch) > MAX_LAYER_WIDTH:
            raise ValueError(
                f"net_arch must have at most {MAX_LAYERS} layers of at most {MAX_LAYER_WIDTH:,} "
                f"units, got {len(self.net_arch)} layers, the widest {max(self.net_arch):,}"
            )
        for name, allowed in (
            ("learning_rate_schedule", ("constant", "linear")),
            ("activation", _ACTIVATIONS),
            ("vec_env", ("native", "dummy", "subproc")),
            ("reward_transform", ("linear", "log")),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not isinstance(self.demonstrations, str):
            raise ValueError(f"demonstrations must be a file name, got {self.demonstrations!r}")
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

    @classmethod
    def parse_override(cls, text: str) -> tuple[str, Any]:
        """``KEY=VALUE`` from a command line (``--set n_envs=32``) as ``(key, value)``: KEY a
        field of these settings, VALUE a TOML value as the table would write it
        (``32``, ``1e-3``, ``true``, ``[128, 128]``, ``"linear"``; a bare word is taken as a
        string). The value itself is checked where the settings are built, as the table's
        values are; here a ``ValueError`` names a malformed pair or an unknown key."""
        key, sep, value = (part.strip() for part in text.partition("="))
        if not sep or not key or not value:
            raise ValueError(f"give KEY=VALUE, got {text!r}")
        known = sorted(f.name for f in dataclasses.fields(cls))
        if key not in known:
            raise ValueError(f"unknown key {key!r} in {text!r}; known: {known}")
        if value.isidentifier() and value not in ("true", "false"):
            return key, value  # vec_env=native: a bare word, a string
        try:
            return key, parse_toml(f"v = {value}", f"{key}={value}")["v"]
        except ValueError as exc:
            raise ValueError(str(exc).splitlines()[0]) from None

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
        tables, source = read_packaged_toml(
            "solvers/ppo/hyperparams", "ppo", what="hyperparameter file"
        )
    elif Path(path).is_file():  # a path only: never taken for the name of a packaged file
        tables, source = read_toml(path)
    else:
        raise FileNotFoundError(f"hyperparameter file {str(path)!r} does not exist")
    if env_id not in tables:
        raise ValueError(f"{source} has no table [{env_id!r}]; it has {sorted(tables)}")
    return PPOSettings.from_mapping({**tables[env_id], **overrides}, source=f"{source} [{env_id}]")
