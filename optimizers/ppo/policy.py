"""Saved policies: loading one, playing it on a scenario, scoring it on held-out layouts."""

from __future__ import annotations

import dataclasses
import json
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.ppo.models import algo_class
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.rollouts.simulate import SimulationResult, simulate
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS
from ua_env.scenarios.scenario import Scenario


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
    model = algo_class(algo).load(str(path), device="cpu")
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
