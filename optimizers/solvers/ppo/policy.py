"""Saved policies: loading one, playing it on a scenario, scoring it on held-out layouts,
and handing it to :func:`ua_env.evaluate_robustness` as a closed-loop plan."""

from __future__ import annotations

import dataclasses
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.solvers.ppo.models import algo_class
from optimizers.solvers.ppo.sidecars import checked_model_meta
from optimizers.solvers.ppo.weights import (
    ObsNormalizer,
    PolicyFileError,
    build_policy,
    load_weights,
    read_json_object,
    read_normalizer,
)
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.physics.integrator import admissible_into
from ua_env.physics.model import make_workspace, model_for
from ua_env.physics.observation import observation_size
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2
from ua_env.scenarios.scenario import Scenario


@dataclasses.dataclass
class Policy:
    """A trained model and the observation statistics it was trained with.

    Attributes:
        model: the SB3 model, or its bare policy (a saved model is loaded as one); either
            acts through ``predict``.
        algo: ``"maskable"`` (acts with masks) or ``"ppo"``.
        obs_normalizer: what ``normalize_obs`` the observations need (an
            :class:`~optimizers.solvers.ppo.weights.ObsNormalizer`, or a VecNormalize), or None.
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
            normalizer = ObsNormalizer.from_vecnormalize(normalizer)  # a frozen copy
        return cls(model, algo, normalizer)

    @property
    def obs_dim(self) -> int:
        """How many numbers the policy observes (its network's input size)."""
        return int(np.prod(self.model.observation_space.shape))

    def check_fits(self, obs_dim: int, where: str = "the env") -> None:
        """A one-line ``ValueError`` unless the policy observes ``obs_dim`` numbers, as
        ``where`` (an env, a scenario) gives them: an observation of another size meets the
        network (or its normaliser) as numpy's broadcast error, which names neither."""
        if int(obs_dim) != self.obs_dim:
            trained = self.meta.get("scenario_name")
            on = f" (trained on {trained!r})" if isinstance(trained, str) else ""
            raise ValueError(
                f"the policy observes {self.obs_dim} numbers{on}, {where} gives {int(obs_dim)} "
                "(9 per joint and 1): the policy was trained on an arm of other joints"
            )

    def act(self, observation: np.ndarray, mask: np.ndarray | None) -> int:
        """The deterministic action at ``observation`` (masked for MaskablePPO)."""
        obs = np.asarray(observation, dtype=np.float32)
        self.check_fits(obs.shape[-1] if obs.ndim else 1, "the observation")
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        if self.algo == "maskable":
            action, _ = self.model.predict(obs, deterministic=True, action_masks=mask)
        else:
            action, _ = self.model.predict(obs, deterministic=True)
        return int(np.asarray(action).reshape(()))

    def act_batch(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """The deterministic actions at a batch of observations ``(B, 9n+1)`` (``masks``
        ``(B, P)`` for MaskablePPO), as ``(B,)`` int64."""
        obs = np.asarray(observations, dtype=np.float32)
        self.check_fits(obs.shape[-1] if obs.ndim else 1, "the observations")
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        if self.algo == "maskable":
            actions, _ = self.model.predict(obs, deterministic=True, action_masks=masks)
        else:
            actions, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(actions, dtype=np.int64).reshape(obs.shape[0])

    def closed_loop(self, scenario: Scenario | str | Path):
        """This policy as a closed-loop plan of :func:`ua_env.evaluate_robustness` on
        ``scenario`` (the nominal one): each plant's action at its observation, masked by
        the controller's admissibility test at the measured state with the nominal model,
        as ``UnderactuatedAvoidRobust-v0`` masks it."""
        _, nominal = model_for(scenario)
        self.check_fits(observation_size(nominal.n), "the scenario")
        ws = make_workspace(nominal)
        n_pscs = int(nominal.psc_controlled.shape[0])

        def plan(observations: np.ndarray, measured: np.ndarray, interval: int) -> np.ndarray:
            t = interval * nominal.steps_per_interval * nominal.time_step
            masks = np.zeros((measured.shape[0], n_pscs), dtype=np.bool_)
            for row, state in zip(masks, measured, strict=True):
                admissible_into(nominal, ws, t, np.ascontiguousarray(state), row)
            return self.act_batch(observations, masks)

        return plan


def load_policy(
    model_path: str | Path,
    *,
    algo: str | None = None,
    vecnormalize_path: str | Path | None = None,
    trust_pickle: bool = False,
) -> Policy:
    """A saved model (``model.pt``, ``best_model.pt``, a checkpoint) ready to act.

    The sidecar ``<stem>.json`` names the algorithm, the network and the statistics file
    saved with the model; ``algo`` and ``vecnormalize_path`` override it. Nothing is
    unpickled (:mod:`optimizers.solvers.ppo.weights`): a Stable-Baselines3 ``.zip`` or a pickled
    VecNormalize ``.pkl`` is refused unless ``trust_pickle=True``, since loading one runs
    whatever code it holds; pass that only for a file you made yourself. Raises
    ``FileNotFoundError`` for a missing model and
    :class:`~optimizers.solvers.ppo.weights.PolicyFileError` for a corrupt or unsafe one.
    """
    path = Path(model_path)
    if not path.exists():
        for suffix in (".pt", ".zip"):
            if path.with_suffix(suffix).is_file():
                path = path.with_suffix(suffix)
                break
    if not path.is_file():
        raise FileNotFoundError(f"no model at {str(model_path)!r}")
    sidecar = path.with_suffix(".json")
    meta = read_json_object(sidecar, "model sidecar") if sidecar.is_file() else {}
    checked_model_meta(meta, sidecar)
    algo = algo or meta.get("algo", "maskable")
    if vecnormalize_path is None and meta.get("vecnormalize"):
        vecnormalize_path = path.with_name(meta["vecnormalize"])
    unsafe = [p for p in (path, vecnormalize_path) if p is not None and _is_pickled(Path(p))]
    if unsafe and not trust_pickle:
        raise PolicyFileError(
            f"{unsafe[0]} is loaded through pickle, which can run code: it is refused; "
            "pass trust_pickle=True (ua-leaderboard: --trust-pickle) only for a file you "
            "made yourself"
        )
    if path.suffix == ".zip":
        return _load_pickled(path, algo, vecnormalize_path, meta)
    if not sidecar.is_file():
        raise PolicyFileError(f"model {path} has no sidecar {sidecar.name} (its network)")
    policy = build_policy(algo, meta.get("network"), sidecar)
    load_weights(policy, path, optimizer=False)
    normalizer = _load_normalizer(vecnormalize_path, meta["network"]["obs_dim"])
    return Policy(policy, algo, normalizer, meta)


def _load_normalizer(path, obs_dim: int | None = None) -> ObsNormalizer | None:
    """The observation normaliser saved at ``path`` (None: no normalisation); a pickled
    one only reaches here when the caller trusts pickles."""
    if path is None:
        return None
    path = Path(path)
    if _is_pickled(path):
        return _unpickle_normalizer(path)
    return ObsNormalizer.from_stats(read_normalizer(path, obs_dim))


def _is_pickled(path: Path) -> bool:
    """A file only pickle reads: SB3's model zip, or a pickled VecNormalize."""
    return path.suffix in (".zip", ".pkl")


def _load_pickled(path: Path, algo: str, vecnormalize_path, meta: dict) -> Policy:
    """A Stable-Baselines3 zip (and pickled VecNormalize): only with ``trust_pickle``."""
    model = algo_class(algo).load(str(path), device="cpu")
    return Policy(model, algo, _load_normalizer(vecnormalize_path), meta)


def _unpickle_normalizer(path: Path):
    with open(path, "rb") as handle:
        normalizer = pickle.load(handle)  # trust_pickle=True was given: the caller's choice
    normalizer.training = False
    return normalizer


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
    policy.check_fits(env.observation_space.shape[0], f"the scenario {env.scenario.name!r}")
    obs, _ = env.reset(seed=0)
    sequence = _play(policy, env, obs)
    return simulate(env.scenario, sequence, virtual_force=virtual_force)


def evaluate_layouts(
    policy: Policy,
    seeds: Sequence[int] = HELDOUT_LAYOUT_SEEDS_V2,
    *,
    base: Scenario | str | Path = "paper",
    virtual_force: bool = True,
) -> dict[str, Any]:
    """The deterministic policy on the layouts ``seeds`` of ``base`` (default the 100 held
    out, version 2): per-layout rows and the summary (success rate: the goal reached with
    no failure; completion rate: no failure, goal or not; mean E of the completed ones)."""
    env = UnderactuatedAvoidEnv(base, virtual_force=virtual_force, random_layouts=True)
    policy.check_fits(env.observation_space.shape[0], f"the layouts of {env.scenario.name!r}")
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
                "final_error": result.max_angle_error,
                "reached_goal": result.reached_goal,
                "sequence": " ".join(str(int(c)) for c in sequence),
            }
        )
    completed = [r["energy"] for r in rows if r["outcome"] == "completed"]
    reached = [r for r in rows if r["reached_goal"]]
    return {
        "layouts": len(rows),
        "success_rate": len(reached) / len(rows) if rows else float("nan"),
        "completion_rate": len(completed) / len(rows) if rows else float("nan"),
        "mean_energy_completed": float(np.mean(completed)) if completed else float("nan"),
        "mean_score": float(np.mean([r["score"] for r in rows])) if rows else float("nan"),
        "rows": rows,
    }
