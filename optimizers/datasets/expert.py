"""Expert datasets in Minari's format: planners' plans of training layouts, as episodes of the
PSC env and of the torque env.

One plan per layout of ``UnderactuatedAvoidRandom-v0``'s base (a PSC sequence, from
``receding`` or from a demonstration set, :mod:`optimizers.solvers.ppo.demonstrations`)
makes up to two episodes:

* **PSC** (:data:`PSC_DATASET`): the sequence played in ``UnderactuatedAvoidRandom-v0``
  reset to the layout, kept when it reaches the goal; its actions are PSC indices.
* **torque** (:data:`TORQUE_DATASET`): the torques the same plan makes the motors apply on
  the physical plant (:func:`ua_env.rollouts.torques.applied_torques`), replayed open-loop
  in the torque env on that layout
  (:class:`~optimizers.common.torque_layouts.TorqueLayoutEnv`, one action per
  integration step, ``control_steps=1``), kept when the plan reaches the goal on the
  physical plant too. The replay is what the episode records (its rewards are the torque
  env's), whether it reaches the goal or not: open-loop replay of a closed-loop plan drifts
  (docs/trajopt.md). All episodes share the motor limits :func:`dataset_torque_limits`
  picks, the largest torque any kept plan applies, so that nothing saturates.

Each episode stores its layout as the reset option (``options={"layout_seed": s}``,
Minari's episode metadata), and each dataset its env spec, so that
``dataset.recover_environment()`` makes the env again and
``env.reset(options=episode_metadata)`` replays the layout. Datasets are written by
:func:`minari.create_dataset_from_buffers` under ``MINARI_DATASETS_PATH = <root>`` (a folder
of the caller's, :func:`minari_root`), never to a remote.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import shutil
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

import ua_env  # noqa: F401  (registers the env ids)
from optimizers.common.torque_layouts import (
    TORQUE_LAYOUTS_ENV_ID,
    TorqueLayoutEnv,
)
from ua_env.rollouts.simulate import simulate
from ua_env.rollouts.torques import applied_torques
from ua_env.scenarios.layouts import seeded_layout
from ua_env.scenarios.scenario import load_scenario

__all__ = [
    "DATASETS",
    "PSC_DATASET",
    "PSC_ENV_ID",
    "TORQUE_DATASET",
    "ExpertPlan",
    "dataset_exists",
    "dataset_torque_limits",
    "episode_layout_seeds",
    "minari_root",
    "plan_torques",
    "psc_episode",
    "torque_episode",
    "write_datasets",
]

PSC_ENV_ID = "UnderactuatedAvoidRandom-v0"
#: The Minari dataset ids, by kind.
PSC_DATASET = "ua-env/random-layouts-psc-v0"
TORQUE_DATASET = "ua-env/random-layouts-torque-v0"
DATASETS = {"psc": PSC_DATASET, "torque": TORQUE_DATASET}


@dataclasses.dataclass(frozen=True)
class ExpertPlan:
    """One layout's plan: ``layout_seed``, ``sequence`` (K PSC indices) and the planner."""

    layout_seed: int
    sequence: tuple[int, ...]
    source: str


@contextlib.contextmanager
def minari_root(root: str | Path):
    """Inside the block Minari reads and writes datasets under ``root`` only
    (``MINARI_DATASETS_PATH``, restored after)."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield Path(root)
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def dataset_exists(root: str | Path, dataset_id: str) -> bool:
    """Whether ``root`` holds a dataset (or anything) at ``dataset_id``'s folder."""
    return (Path(root) / dataset_id).exists()


def episode_layout_seeds(dataset) -> list[int]:
    """The layout seed of every episode of a loaded dataset (``minari.load_dataset``), in
    episode order: the reset option each episode was recorded with."""
    rows = dataset.storage.get_episode_metadata(dataset.episode_indices)
    return [int(row["options"]["layout_seed"]) for row in rows]


def _buffer(seed: int, observations, actions, rewards, terminations, truncations):
    from minari.data_collector import EpisodeBuffer

    return EpisodeBuffer(
        options={"layout_seed": int(seed)},
        observations=np.asarray(observations),
        actions=np.asarray(actions),
        rewards=list(map(float, rewards)),
        terminations=list(map(bool, terminations)),
        truncations=list(map(bool, truncations)),
    )


def _play(env: gym.Env, seed: int, actions: Iterable):
    """Reset ``env`` to layout ``seed``, step ``actions`` until the episode ends: the
    episode's arrays and the last info."""
    obs, info = env.reset(options={"layout_seed": int(seed)})
    observations, played, rewards, terms, truncs = [obs], [], [], [], []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        played.append(action)
        rewards.append(reward)
        terms.append(terminated)
        truncs.append(truncated)
        if terminated or truncated:
            break
    return (observations, played, rewards, terms, truncs), info


def psc_episode(env: gym.Env, plan: ExpertPlan):
    """``plan`` played in the PSC random-layout env ``env``: (EpisodeBuffer, last info)."""
    arrays, info = _play(env, plan.layout_seed, [int(c) for c in plan.sequence])
    observations, actions, *rest = arrays
    return _buffer(plan.layout_seed, observations, np.asarray(actions, np.int64), *rest), info


def plan_torques(base, plan: ExpertPlan):
    """The motor torques ``plan`` applies on the physical plant of its layout, (N, m)
    [N m], and that PSC rollout (a :class:`~ua_env.rollouts.simulate.SimulationResult`)."""
    physical = seeded_layout(load_scenario(base), plan.layout_seed).with_plant("physical")
    result = simulate(physical, plan.sequence)
    if result.outcome.label != "completed":  # no torque for the steps it did not run
        return None, result
    return applied_torques(result), result


def torque_episode(env: TorqueLayoutEnv, plan: ExpertPlan, torques: np.ndarray):
    """``torques`` ((N, m), one row per integration step) replayed open-loop in ``env``
    (``control_steps=1``) on ``plan``'s layout: (EpisodeBuffer, last info)."""
    actions = np.asarray(torques, dtype=env.action_space.dtype)
    arrays, info = _play(env, plan.layout_seed, actions)
    observations, played, *rest = arrays
    return _buffer(plan.layout_seed, observations, np.asarray(played), *rest), info


def dataset_torque_limits(torques: Sequence[np.ndarray]) -> tuple[float, ...]:
    """Each motor's largest torque over ``torques`` (arrays (N, m)), rounded up to 1 mN m:
    the action box of a torque dataset, in which none of them saturates."""
    peak = np.max([np.abs(t).max(axis=0) for t in torques], axis=0)
    return tuple(math.ceil(float(x) * 1000.0) / 1000.0 for x in peak)


def write_datasets(plans: Sequence[ExpertPlan], root: str | Path, *, base: str = "paper",
                   kinds: Sequence[str] = ("psc", "torque"), force: bool = False,
                   description: str = "") -> dict:  # fmt: skip
    """Write the datasets ``kinds`` (keys of :data:`DATASETS`) of ``plans`` under ``root``
    (see the module docstring); an existing dataset is a ``FileExistsError`` unless
    ``force``. Returns, per kind, the dataset id, its path, episodes, steps, the layouts
    left out and why, and (torque) the limits and how many replays reached the goal."""
    import minari

    unknown = sorted(set(kinds) - set(DATASETS))
    if unknown or not kinds:
        raise ValueError(f"kinds must be some of {sorted(DATASETS)}, got {list(kinds)}")
    existing = [DATASETS[k] for k in kinds if dataset_exists(root, DATASETS[k])]
    if existing and not force:
        raise FileExistsError(
            f"{Path(root) / existing[0]} exists; pass --force to replace it"
        )
    psc_env = gym.make(PSC_ENV_ID, scenario=base)
    buffers, summary = {k: [] for k in kinds}, {}
    reaching = []
    for plan in plans:  # the PSC episodes decide which plans are experts
        buffer, info = psc_episode(psc_env, plan)
        if info.get("is_success", False):
            reaching.append(plan)
            if "psc" in kinds:
                buffers["psc"].append(buffer)
    left_out = {"psc": len(plans) - len(reaching)}
    if "torque" in kinds:
        kept = []
        for plan in reaching:
            torques, result = plan_torques(base, plan)
            if torques is not None and result.reached_goal:
                kept.append((plan, torques))
        left_out["torque"] = len(plans) - len(kept)
        limits = dataset_torque_limits([t for _, t in kept]) if kept else None
        replays_reached = 0
        if kept:
            env = gym.make(TORQUE_LAYOUTS_ENV_ID, base=base, torque_limits=limits,
                           control_steps=1)  # fmt: skip
            for plan, torques in kept:
                buffer, info = torque_episode(env, plan, torques)
                buffers["torque"].append(buffer)
                replays_reached += bool(info.get("is_success", False))
        summary["torque"] = {"torque_limits": limits, "replays_reached_goal": replays_reached}
    with minari_root(root):
        for kind in kinds:
            dataset_id = DATASETS[kind]
            if not buffers[kind]:
                raise ValueError(f"no plan of the {len(plans)} given makes a {kind} episode")
            if dataset_exists(root, dataset_id):
                shutil.rmtree(Path(root) / dataset_id)  # force was given
            env = psc_env if kind == "psc" else gym.make(
                TORQUE_LAYOUTS_ENV_ID, base=base, torque_limits=summary["torque"]["torque_limits"],
                control_steps=1,
            )  # fmt: skip
            with warnings.catch_warnings():
                # Minari asks for a code permalink and an author's e-mail: local datasets
                # have neither.
                warnings.simplefilter("ignore", UserWarning)
                dataset = minari.create_dataset_from_buffers(
                    dataset_id,
                    buffers[kind],
                    env=env,
                    eval_env=env,
                    algorithm_name=", ".join(sorted({p.source for p in plans})),
                    author="ua-env (optimizers.datasets.expert)",
                    description=description or f"{kind} episodes of experts' plans",
                    data_format="hdf5",
                )
            summary[kind] = {
                **summary.get(kind, {}),
                "dataset_id": dataset_id,
                "path": str(Path(root) / dataset_id),
                "episodes": dataset.total_episodes,
                "steps": dataset.total_steps,
                "plans_left_out": left_out[kind],
            }
    return summary
