"""Training a PPO policy: :func:`train` and what it leaves (:class:`TrainResult`).

A run's arguments are resolved once into a :class:`RunSpec` (checked, the scenario loaded,
the settings and the step total filled in); :class:`RunBook` keeps what the run counts as it
goes (episodes, evaluations, wall time) and the states it saves; the steps of a run are the
small functions below, in the order :func:`_train` calls them.
"""

from __future__ import annotations

import dataclasses
import time
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.common.progress import ProgressMode
from optimizers.solvers.ppo.callbacks import (
    EpisodeCounter,
    EvalRecorder,
    RolloutCheckpoint,
    SaveBest,
    StepProgress,
)
from optimizers.solvers.ppo.demonstrations import check_demonstrations, demonstration_callback
from optimizers.solvers.ppo.envs import (
    check_layout_replay,
    id_scenario,
    make_eval_env,
    make_training_env,
    normalized,
    registered,
    transformed,
)
from optimizers.solvers.ppo.files import (
    check_config,
    clear_run,
    latest_checkpoint,
    save_policy,
    write_eval_curve,
    write_json,
)
from optimizers.solvers.ppo.models import (
    build_model,
    limited_threads,
    unchecked_distributions,
    without_log_folder,
)
from optimizers.solvers.ppo.settings import (
    ALGOS,
    DEFAULT_ENV_ID,
    PPOSettings,
    RunMismatch,  # noqa: F401  (raised by check_config)
    load_hyperparams,
)
from optimizers.solvers.ppo.sidecars import checked_checkpoint_state
from optimizers.solvers.ppo.weights import (
    PolicyFileError,
    load_weights,
    read_json_object,
    read_normalizer,
    restore_vecnormalize,
)
from ua_env.scenarios.scenario import Scenario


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


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """The arguments of one :func:`train` call (see there), as given, or resolved by
    :meth:`resolved`: checked, the scenario loaded, the settings and ``total`` filled in."""

    env_id: str
    scenario: Scenario | str | Path | None
    settings: PPOSettings | None
    algo: str
    seed: int
    total: int | None
    out: Path | str | None
    resume: bool
    virtual_force: bool
    episode_budget: int | None
    progress: ProgressMode
    verbose: int

    def resolved(self) -> RunSpec:
        """Check the arguments (a one-line error naming the bad one) and fill in defaults."""
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        registered(self.env_id)  # an unknown id is an error naming the known ones
        scenario = id_scenario(self.env_id, self.scenario)
        settings = self.settings or load_hyperparams(self.env_id)
        check_layout_replay(self.env_id, settings)
        check_demonstrations(self.env_id, settings, scenario)
        total = settings.total_timesteps if self.total is None else int(self.total)
        if total < 1:
            raise ValueError(f"total_timesteps must be positive, got {total!r}")
        budget = self.episode_budget
        if budget is not None and budget < 1:
            raise ValueError(f"episode_budget must be positive, got {budget!r}")
        out = None if self.out is None else Path(self.out)
        return dataclasses.replace(self, scenario=scenario, settings=settings, total=total, out=out)

    @property
    def n_envs(self) -> int:
        """The settings' envs, fewer if the episode budget is smaller."""
        if self.episode_budget is None:
            return self.settings.n_envs
        return min(self.settings.n_envs, self.episode_budget)

    @property
    def tensorboard_log(self) -> str | None:
        """``out/tb`` if there is an ``out`` and TensorBoard is installed."""
        if self.out is not None and find_spec("tensorboard") is not None:
            return str(self.out / "tb")
        return None

    def config(self) -> dict:
        """What ``config.json`` records and a resume must match."""
        return {
            "env_id": self.env_id,
            "algo": self.algo,
            "seed": self.seed,
            "total_timesteps": self.total,
            "virtual_force": bool(self.virtual_force),
            "hyperparams": self.settings.to_dict(),
            "scenario": self.scenario.to_dict(),
        }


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
    progress: ProgressMode | str = "none",
    threads: int | None = 1,
    numba_threads: int | None = None,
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
        progress: how the env steps run show on stderr, a
            :class:`~optimizers.common.progress.ProgressMode` or its text (``"auto"``: a
            bar on a terminal, else a line every 10 s; ``"bar"``, ``"lines"``,
            ``"lines:SECONDS"``; the default ``"none"``: nothing).
        threads: torch threads while training (default 1, so that torch's pool does not
            fight numba's; see :func:`~optimizers.solvers.ppo.models.limited_threads`).
        numba_threads: numba threads for the compiled vector env (default: ``threads``).
        verbose: SB3's verbosity.
    """
    with limited_threads(threads, numba_threads), unchecked_distributions():
        spec = RunSpec(
            env_id, scenario, settings, algo, seed, total_timesteps, out, resume,
            virtual_force, episode_budget, ProgressMode.parse(progress), verbose,
        )  # fmt: skip
        return _train(spec.resolved())


def _train(spec: RunSpec) -> TrainResult:
    start_time = time.perf_counter()
    checkpoint = _prepare_out(spec)
    model, state, resumed_from = _model_and_state(spec, checkpoint)
    book = RunBook(spec, state, start_time)
    callbacks: list = [book.counter]
    demos = demonstration_callback(spec.settings, seed=spec.seed + int(model.num_timesteps),
                                   virtual_force=spec.virtual_force,
                                   scenario=spec.scenario)  # fmt: skip
    if demos is not None:
        callbacks.append(demos)
    if spec.out is not None and spec.settings.eval_freq > 0:
        book.eval_callback = _eval_callback(spec, book)
        if checkpoint is not None:
            _restore_evaluations(book.eval_callback, state, spec.out)
        callbacks.append(book.eval_callback)
    checkpointer = None
    if spec.out is not None and spec.settings.checkpoint_freq > 0:
        checkpointer = RolloutCheckpoint(
            spec.settings.checkpoint_freq, spec.out / "checkpoints", book.checkpoint_state
        )
        callbacks.append(checkpointer)
    if spec.progress.kind != "none":
        callbacks.append(StepProgress(spec.progress))
    _learn(model, spec, callbacks, fresh=checkpoint is None)
    if book.eval_callback is not None and not book.counter.stopped_by_budget:
        _evaluate_last(book, model)
    # A budget stop leaves episodes half run: each counts as a whole rollout.
    episodes = book.counter.episodes + book.counter.in_flight
    if spec.out is not None:
        _save_final(spec, model, book, checkpointer, episodes)
    return TrainResult(
        model=model,
        timesteps=int(model.num_timesteps),
        episodes=episodes,
        eval_episodes=book.recorder.eval_episodes,
        eval_curve=book.eval_rows,
        resumed_from=resumed_from,
        train_time_s=time.perf_counter() - start_time,
        stopped_by_budget=book.counter.stopped_by_budget,
    )


def _prepare_out(spec: RunSpec) -> Path | None:
    """Make ``out``, check a resume against its ``config.json``, clear an earlier run's files
    unless resuming from a checkpoint, and write the config; the checkpoint to resume, if any."""
    if spec.out is None:
        return None
    config = spec.config()
    checkpoint = None
    spec.out.mkdir(parents=True, exist_ok=True)
    if spec.resume:
        check_config(spec.out, config)
        checkpoint = latest_checkpoint(spec.out)
    if checkpoint is None:
        clear_run(spec.out)
    write_json(spec.out / "config.json", config)
    return checkpoint


def _model_and_state(spec: RunSpec, checkpoint: Path | None) -> tuple[Any, dict, int | None]:
    """The model on its training VecEnv, the run's saved bookkeeping, and the step count
    resumed from: loaded from ``checkpoint``, or a fresh model and state."""
    venv = make_training_env(
        spec.env_id,
        spec.scenario,
        spec.settings,
        virtual_force=spec.virtual_force,
        n_envs=spec.n_envs,
    )
    venv = transformed(venv, spec.settings)
    state: dict[str, Any] = {
        "episodes": 0,
        "eval_episodes": 0,
        "eval_curve": [],
        "wall_time_s": 0.0,
    }
    resumed_from = None
    if checkpoint is not None:
        sidecar = checkpoint.with_suffix(".json")
        state.update(
            checked_checkpoint_state(read_json_object(sidecar, "checkpoint sidecar"), sidecar)
        )
        model, resumed_from = _resumed_model(spec, checkpoint, state, venv)
    else:
        venv = normalized(venv, spec.settings)
        model = build_model(
            spec.algo, venv, spec.settings, spec.seed, spec.tensorboard_log, spec.verbose
        )
    if spec.tensorboard_log is None:
        without_log_folder(model, spec.verbose)
    return model, state, resumed_from


def _resumed_model(spec: RunSpec, checkpoint: Path, state: dict, venv):
    """The model of ``checkpoint`` on ``venv`` and its step count: a fresh model of the
    run's settings given the checkpoint's tensors (weights and Adam state), step and update
    counts, and its VecNormalize statistics; nothing is unpickled."""
    steps, updates = state["num_timesteps"], state.get("n_updates", 0)  # checked_checkpoint_state
    vn_name = state.get("vecnormalize")
    if vn_name:
        obs_dim = int(np.prod(venv.observation_space.shape))
        stats = read_normalizer(checkpoint.with_name(vn_name), obs_dim)
        venv = restore_vecnormalize(venv, stats)
    model = build_model(
        spec.algo, venv, spec.settings, spec.seed + steps, spec.tensorboard_log, spec.verbose
    )
    load_weights(model, checkpoint)
    model.num_timesteps = steps
    model._n_updates = updates
    # New episodes after the resume; deterministic, and apart from the first run's.
    venv.seed(spec.seed + steps)
    return model, steps


class RunBook:
    """What a run counts as it goes, carried over a resume: the training episodes
    (:class:`EpisodeCounter`), the evaluation rows (:class:`EvalRecorder`), the wall time
    over every segment; and the states saved with models and checkpoints."""

    def __init__(self, spec: RunSpec, state: dict, start_time: float):
        self.spec = spec
        self.start_time = start_time
        self.prior_wall = float(state.get("wall_time_s", 0.0))
        self.counter = EpisodeCounter(int(state["episodes"]), limit=spec.episode_budget)
        self.eval_rows: list[dict] = list(state.get("eval_curve", []))
        self.recorder = EvalRecorder(
            spec.out / "eval_curve.csv" if spec.out else None,
            self.eval_rows,
            spec.settings.reward_scale,
            self.clock,
            int(state.get("eval_episodes", 0)),
        )
        self.eval_callback = None  # set by _train when the run evaluates

    def clock(self) -> dict:
        """Episodes so far and the wall time of all segments of the run."""
        return {
            "episodes": self.counter.episodes,
            "wall_time_s": self.prior_wall + time.perf_counter() - self.start_time,
        }

    def meta(self) -> dict:
        """The sidecar JSON of a saved model."""
        return {
            "algo": self.spec.algo,
            "env_id": self.spec.env_id,
            "seed": self.spec.seed,
            "eval_episodes": self.recorder.eval_episodes,
            "reward_scale": self.spec.settings.reward_scale,
            "scenario_name": self.spec.scenario.name,
            **self.clock(),
        }

    def checkpoint_state(self) -> dict:
        """The sidecar of a checkpoint: the meta, plus all a resume restores."""
        state = {**self.meta(), "episodes": self.counter.episodes, "eval_curve": self.eval_rows}
        if self.eval_callback is not None:
            state["evaluations"] = {
                "timesteps": self.eval_callback.evaluations_timesteps,
                "results": self.eval_callback.evaluations_results,
                "ep_lengths": self.eval_callback.evaluations_length,
                "successes": self.eval_callback.evaluations_successes,
            }
        return state


def _eval_callback(spec: RunSpec, book: RunBook):
    """SB3's EvalCallback (MaskableEvalCallback for MaskablePPO) of the periodic evaluations."""
    from stable_baselines3.common.callbacks import EvalCallback

    eval_env = make_eval_env(
        spec.env_id, spec.scenario, spec.settings, virtual_force=spec.virtual_force
    )
    eval_class, extra = EvalCallback, {}
    if spec.algo == "maskable":
        from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback

        eval_class, extra = MaskableEvalCallback, {"use_masking": True}
    return eval_class(
        eval_env,
        callback_on_new_best=SaveBest(spec.out, book.meta),
        callback_after_eval=book.recorder,
        n_eval_episodes=spec.settings.n_eval_episodes,
        eval_freq=max(spec.settings.eval_freq // spec.n_envs, 1),
        log_path=str(spec.out),
        best_model_save_path=None,  # SaveBest writes best_model.pt (SB3 would pickle a zip)
        deterministic=True,
        warn=False,
        verbose=spec.verbose,
        **extra,
    )


def _restore_evaluations(eval_callback, state: dict, out: Path) -> None:
    """A resumed run's evaluation history, and the best mean reward seen so far."""
    saved = state.get("evaluations", {})
    eval_callback.evaluations_timesteps = list(saved.get("timesteps", []))
    eval_callback.evaluations_results = list(saved.get("results", []))
    eval_callback.evaluations_length = list(saved.get("ep_lengths", []))
    eval_callback.evaluations_successes = list(saved.get("successes", []))
    best_meta = out / "best_model.json"
    if best_meta.is_file() and (out / "best_model.pt").is_file():
        # best_model.pt is the best any evaluation saw, even in a segment lost to
        # a kill after the checkpoint
        best = read_json_object(best_meta, "model sidecar").get("mean_reward")
        if isinstance(best, bool) or not isinstance(best, (int, float)) or best != best:
            raise PolicyFileError(f"model sidecar {best_meta}: mean_reward must be a number")
        eval_callback.best_mean_reward = float(best)


def _learn(model, spec: RunSpec, callbacks: list, *, fresh: bool) -> None:
    """Train the steps still missing to ``spec.total`` (none: nothing)."""
    from stable_baselines3.common.callbacks import CallbackList

    remaining = spec.total - int(model.num_timesteps)
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=fresh,
            # never SB3's own bar (rich, on stdout, its total the target, which PPO's
            # whole rollouts overshoot): StepProgress shows the steps
            progress_bar=False,
            tb_log_name="ppo",
        )


def _evaluate_last(book: RunBook, model) -> None:
    """One more evaluation at the final step, so that the last policy can be the best."""
    last = book.eval_rows[-1]["timesteps"] if book.eval_rows else -1
    if last != model.num_timesteps:
        book.eval_callback.eval_freq = 1
        book.eval_callback.on_step()


def _save_final(spec: RunSpec, model, book: RunBook, checkpointer, episodes: int) -> None:
    """The final policy, the evaluation curve and (unless a budget stopped the run) a last
    checkpoint, so that a ``--resume`` of a finished run trains nothing."""
    save_policy(
        model, spec.out / "model.pt", {**book.meta(), "episodes": episodes}, "vecnormalize.json"
    )
    write_eval_curve(spec.out / "eval_curve.csv", book.eval_rows)
    if checkpointer is not None and not book.counter.stopped_by_budget:
        if not hasattr(checkpointer, "model"):  # learn() did not run: nothing was left
            checkpointer.init_callback(model)
        checkpointer.save()
