"""Saved models as data, never code: weights, normaliser statistics and a JSON sidecar.

A saved model is three files beside each other (``docs/rl.md``, "Saved models"):

``<stem>.pt``
    the model's tensors, ``model.get_parameters()`` (the policy's ``state_dict`` and its
    Adam state) through ``torch.save``, read back with ``torch.load(weights_only=True)``,
    which refuses anything but tensors and plain containers: a crafted file cannot run code.
``<stem>.json``
    the sidecar: the algorithm, the network (observation size, action count, layers,
    activation) and the run's bookkeeping.
``vecnormalize.json`` (or the name the sidecar gives)
    the VecNormalize statistics: running means, variances and counts, the clip limits.

Stable-Baselines3's own ``.zip`` and a pickled VecNormalize are loaded through pickle
(cloudpickle), so :func:`optimizers.solvers.ppo.load_policy` takes them only with
``trust_pickle=True``. Every reader here raises :class:`PolicyFileError`, one line naming
the file and the problem, for a file that is missing, corrupt or of the wrong shape.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.solvers.ppo.settings import MAX_LAYER_WIDTH, MAX_LAYERS
from ua_env.io.atomic import atomic_write, atomic_write_text
from ua_env.io.text_input import parse_json, read_file_bytes

__all__ = [
    "ACTIVATIONS",
    "ObsNormalizer",
    "PolicyFileError",
    "build_policy",
    "load_weights",
    "network_of",
    "read_json_object",
    "read_normalizer",
    "restore_vecnormalize",
    "save_weights",
    "write_normalizer",
]

ACTIVATIONS = ("tanh", "relu")


class PolicyFileError(ValueError):
    """A saved model, sidecar or statistics file that cannot be used; the message names it."""


def read_json_object(path: Path, what: str) -> dict:
    """The JSON object in ``path``, or :class:`PolicyFileError`: strict JSON
    (:func:`ua_env.io.text_input.parse_json`: no ``NaN`` or ``Infinity``, no key twice), from
    a regular file of at most 64 MiB (no FIFO, no ``/dev/zero``)."""
    try:
        data = read_file_bytes(path, what=what, error=PolicyFileError)
    except FileNotFoundError:
        raise PolicyFileError(f"{what} {path}: cannot read it (it does not exist)") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PolicyFileError(f"{what} {path} is not JSON (not UTF-8 text)") from None
    data = parse_json(text, f"{what} {path}", error=PolicyFileError)
    if not isinstance(data, dict):
        raise PolicyFileError(f"{what} {path} must hold a JSON object")
    return data


# -- the tensors -----------------------------------------------------------------------


def save_weights(model, path: Path) -> None:
    """``model.get_parameters()`` to ``path`` with ``torch.save``, atomically."""
    import torch

    params = model.get_parameters()
    atomic_write(path, lambda handle: torch.save(params, handle))


def load_weights(model, path: Path, *, optimizer: bool = True) -> None:
    """Put the tensors of ``path`` into ``model`` (an SB3 model, or a bare policy when
    ``optimizer`` is False), refusing anything but tensors (``weights_only=True``) and
    tensors of another network's shapes."""
    import torch

    try:
        params = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as exc:
        raise PolicyFileError(f"weights {path}: cannot read it ({exc.strerror})") from None
    except Exception as exc:  # torch raises many kinds for a corrupt or unsafe file
        first = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else ""
        raise PolicyFileError(
            f"weights {path} are not a torch tensor file of ua-env ({type(exc).__name__}: {first})"
        ) from None
    if not isinstance(params, dict) or not isinstance(params.get("policy"), dict):
        raise PolicyFileError(f"weights {path} have no 'policy' state_dict")
    try:
        if optimizer:
            if set(params) != {"policy", "policy.optimizer"}:
                raise ValueError(f"keys {sorted(params)}, not policy and policy.optimizer")
            model.set_parameters(params, exact_match=True, device="cpu")
        else:
            model.load_state_dict(params["policy"], strict=True)
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        first = str(exc).strip().splitlines()[0][:160]
        raise PolicyFileError(f"weights {path} do not fit the network: {first}") from None


def network_of(model) -> dict[str, Any]:
    """The sidecar's ``network``: what :func:`build_policy` needs to rebuild the policy."""
    import torch

    kwargs = model.policy_kwargs
    names = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}
    return {
        "obs_dim": int(np.prod(model.observation_space.shape)),
        "n_actions": int(model.action_space.n),
        "net_arch": list(kwargs.get("net_arch", [64, 64])),
        "activation": names[kwargs.get("activation_fn", torch.nn.Tanh)],
    }


def build_policy(algo: str, network: Any, where: Path):
    """A fresh SB3 policy of ``network`` (the sidecar's) for ``algo``, weights unset."""
    import torch
    from gymnasium import spaces

    checked = _checked_network(network, where)
    if algo == "maskable":
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy as cls
    elif algo == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy as cls
    else:
        raise PolicyFileError(f"sidecar {where}: 'algo' must be one of maskable, ppo")
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[checked["activation"]]
    obs_space = spaces.Box(-np.inf, np.inf, (checked["obs_dim"],), np.float32)
    policy = cls(
        obs_space,
        spaces.Discrete(checked["n_actions"]),
        lambda _: 0.0,
        net_arch=checked["net_arch"],
        activation_fn=activation,
    )
    policy.set_training_mode(False)
    return policy


def _checked_network(network: Any, where: Path) -> dict[str, Any]:
    def positive(value, name: str, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
            raise PolicyFileError(f"sidecar {where}: network {name} must be an integer in "
                                  f"[1, {high}], got {value!r:.40}")  # fmt: skip
        return value

    if not isinstance(network, dict):
        raise PolicyFileError(f"sidecar {where} has no 'network' object (the policy's shape)")
    arch = network.get("net_arch")
    if not isinstance(arch, list) or not 1 <= len(arch) <= MAX_LAYERS:
        raise PolicyFileError(f"sidecar {where}: network net_arch must be a list of 1 to "
                              f"{MAX_LAYERS} layer sizes")  # fmt: skip
    if network.get("activation") not in ACTIVATIONS:
        raise PolicyFileError(f"sidecar {where}: network activation must be one of "
                              f"{', '.join(ACTIVATIONS)}")  # fmt: skip
    checked = {
        "obs_dim": positive(network.get("obs_dim"), "obs_dim", 1_000_000),
        "n_actions": positive(network.get("n_actions"), "n_actions", 1_000_000),
        "net_arch": [positive(size, "layer size", MAX_LAYER_WIDTH) for size in arch],
        "activation": network["activation"],
    }
    # The settings' widest layers bound every weight matrix the network could be trained
    # with; a forged obs_dim x width (10^6 x 4 096: 16 GB) would take the memory first.
    largest = MAX_LAYER_WIDTH**2
    ends = (("obs_dim", checked["obs_dim"], checked["net_arch"][0]),
            ("n_actions", checked["n_actions"], checked["net_arch"][-1]))
    for name, size, width in ends:
        if size * width > largest:
            raise PolicyFileError(
                f"sidecar {where}: network {name} x its layer = {size:,} x {width:,} weights, "
                f"more than the {largest:,} of the widest layers a run may train"
            )
    return checked


# -- the normaliser's statistics -------------------------------------------------------


def write_normalizer(vec_normalize, path: Path) -> None:
    """A VecNormalize's statistics (not its env) to ``path`` as JSON, atomically."""

    def rms(stats) -> dict[str, Any]:
        return {
            "mean": np.asarray(stats.mean, dtype=float).ravel().tolist(),
            "var": np.asarray(stats.var, dtype=float).ravel().tolist(),
            "count": float(stats.count),
        }

    data = {
        "format": "ua-env VecNormalize statistics",
        "version": 1,
        "norm_obs": bool(vec_normalize.norm_obs),
        "norm_reward": bool(vec_normalize.norm_reward),
        "clip_obs": float(vec_normalize.clip_obs),
        "clip_reward": float(vec_normalize.clip_reward),
        "gamma": float(vec_normalize.gamma),
        "epsilon": float(vec_normalize.epsilon),
        "obs_rms": rms(vec_normalize.obs_rms),
        "ret_rms": rms(vec_normalize.ret_rms),
    }
    atomic_write_text(path, json.dumps(data, allow_nan=False, indent=1) + "\n")


def read_normalizer(path: Path, obs_dim: int | None = None) -> dict[str, Any]:
    """The checked statistics of ``path`` (``obs_dim``: the size the means must have)."""
    data = read_json_object(path, "normaliser statistics")

    def fail(message: str):
        raise PolicyFileError(f"normaliser statistics {path}: {message}")

    def number(key: str, value, low: float = -math.inf) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"{key} must be a number")
        if not (math.isfinite(value) and value >= low):
            fail(f"{key} must be finite and at least {low}, got {value}")
        return float(value)

    if data.get("format") != "ua-env VecNormalize statistics" or data.get("version") != 1:
        fail("not a VecNormalize statistics file of version 1")
    for key in ("norm_obs", "norm_reward"):
        if not isinstance(data.get(key), bool):
            fail(f"{key} must be true or false")
    for key in ("clip_obs", "clip_reward", "epsilon"):
        number(key, data.get(key), 0.0)
    number("gamma", data.get("gamma"), 0.0)
    for key, size in (("obs_rms", obs_dim), ("ret_rms", None)):
        stats = data.get(key)
        if not isinstance(stats, dict):
            fail(f"{key} must be an object of mean, var and count")
        mean, var = stats.get("mean"), stats.get("var")
        if not isinstance(mean, list) or not isinstance(var, list) or len(mean) != len(var):
            fail(f"{key} must have lists mean and var of one length")
        if size is not None and len(mean) != size:
            fail(f"{key} has {len(mean)} means, the policy observes {size} numbers")
        for value in mean:
            number(f"{key}.mean", value)
        for value in var:
            number(f"{key}.var", value, 0.0)
        number(f"{key}.count", stats.get("count"), 0.0)
        # VecNormalize divides by sqrt(var + epsilon): 0 / 0 would be NaN in every logit
        used = data["norm_obs"] if key == "obs_rms" else data["norm_reward"]
        zero = next((i for i, value in enumerate(var) if value + data["epsilon"] <= 0), None)
        if used and zero is not None:
            fail(f"{key}.var[{zero}] and epsilon are 0: normalising would divide by zero "
                 "(NaN observations); a saved VecNormalize has epsilon > 0")  # fmt: skip
    return data


def restore_vecnormalize(venv, stats: Mapping[str, Any]):
    """A VecNormalize on ``venv`` holding the statistics ``stats`` (:func:`read_normalizer`)."""
    from stable_baselines3.common.vec_env import VecNormalize

    wrapped = VecNormalize(
        venv,
        norm_obs=stats["norm_obs"],
        norm_reward=stats["norm_reward"],
        clip_obs=stats["clip_obs"],
        clip_reward=stats["clip_reward"],
        gamma=stats["gamma"],
        epsilon=stats["epsilon"],
    )
    for key in ("obs_rms", "ret_rms"):
        target, saved = getattr(wrapped, key), stats[key]
        if np.size(target.mean) != len(saved["mean"]):
            raise PolicyFileError(f"normaliser statistics: {key} does not fit the env")
        target.mean = np.asarray(saved["mean"], dtype=np.float64).reshape(np.shape(target.mean))
        target.var = np.asarray(saved["var"], dtype=np.float64).reshape(np.shape(target.var))
        target.count = float(saved["count"])
    return wrapped


class ObsNormalizer:
    """The observation half of a frozen VecNormalize: ``normalize_obs`` as VecNormalize
    computes it, from the statistics alone (no env, nothing unpickled)."""

    def __init__(self, mean, var, clip_obs: float, epsilon: float, norm_obs: bool = True):
        self.mean = np.asarray(mean, dtype=np.float64)
        self.var = np.asarray(var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.norm_obs = bool(norm_obs)

    @classmethod
    def from_stats(cls, stats: Mapping[str, Any]) -> ObsNormalizer:
        rms = stats["obs_rms"]
        return cls(rms["mean"], rms["var"], stats["clip_obs"], stats["epsilon"], stats["norm_obs"])

    @classmethod
    def from_vecnormalize(cls, vec_normalize) -> ObsNormalizer:
        rms = vec_normalize.obs_rms
        return cls(
            np.copy(rms.mean), np.copy(rms.var), vec_normalize.clip_obs,
            vec_normalize.epsilon, vec_normalize.norm_obs,
        )  # fmt: skip

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return np.array(obs, copy=True)
        scaled = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)
