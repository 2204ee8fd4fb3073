"""The fields of a saved model's sidecar and of a checkpoint's, checked before any is used.

A sidecar (``model.json``, ``best_model.json``, ``checkpoints/ppo_<N>_steps.json``) is a
file a user can hand us or edit; every field a load or a resume reads is checked here for
its type, its range and its shape, and a wrong one is a
:class:`~optimizers.solvers.ppo.weights.PolicyFileError` in one line naming the file and the
field (``episodes must be a non-negative integer, got 'abc'``), not a ``TypeError`` from
deep inside the resume or a forged figure reported as it is. The network's fields are
:func:`~optimizers.solvers.ppo.weights.build_policy`'s to check, the normaliser's
:func:`~optimizers.solvers.ppo.weights.read_normalizer`'s.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from optimizers.solvers.ppo.files import EVAL_FIELDS
from optimizers.solvers.ppo.settings import ALGOS
from optimizers.solvers.ppo.weights import PolicyFileError
from ua_env.io.checks import is_int

__all__ = ["checked_checkpoint_state", "checked_model_meta"]

#: The counts of a sidecar: non-negative integers.
_COUNTS = ("num_timesteps", "n_updates", "episodes", "eval_episodes", "seed")
#: The evaluation curve's integer columns (the rest are numbers, or null where undefined).
_CURVE_COUNTS = ("timesteps", "episodes")


class _Fields:
    """Checks of the fields of one sidecar ``data``, each error naming ``what`` ``path``."""

    def __init__(self, data: dict, what: str, path: Path):
        self.data, self.where = data, f"{what} {path}"

    def fail(self, message: str):
        raise PolicyFileError(f"{self.where}: {message}")

    def count(self, key: str, value: Any) -> None:
        if not is_int(value) or value < 0:
            self.fail(f"{key} must be a non-negative integer, got {value!r:.40}")

    def number(self, key: str, value: Any, *, null: bool = False, low: float = -math.inf):
        if value is None and null:
            return
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(f"{key} must be a number, got {value!r:.40}")
        if not (math.isfinite(value) and value >= low):
            self.fail(f"{key} must be a finite number >= {low:g}, got {value!r}")

    def meta(self) -> None:
        """The fields every sidecar may hold: the algorithm, the counts, the wall time,
        the statistics file's name."""
        data = self.data
        if "algo" in data and data["algo"] not in ALGOS:
            self.fail(f"algo must be one of {', '.join(ALGOS)}, got {data['algo']!r:.40}")
        for key in _COUNTS:
            if key in data:
                self.count(key, data[key])
        for key in ("wall_time_s", "reward_scale"):
            if key in data:
                self.number(key, data[key], low=0.0)
        if "mean_reward" in data:
            self.number("mean_reward", data["mean_reward"])
        name = data.get("vecnormalize")
        if name is not None and (
            not isinstance(name, str) or Path(name).name != name or name in ("", ".", "..")
        ):
            self.fail("'vecnormalize' must be a file name beside the model, or null")


def checked_model_meta(data: dict, path: Path) -> dict:
    """``data``, the sidecar ``path`` of a saved model, if its fields are of their types."""
    _Fields(data, "model sidecar", path).meta()
    return data


def checked_checkpoint_state(data: dict, path: Path) -> dict:
    """``data``, the sidecar ``path`` of a checkpoint, if every field a resume restores is of
    its type and shape: the counts (``num_timesteps`` required), the wall time, the
    evaluation curve's rows and the evaluations' history."""
    fields = _Fields(data, "checkpoint sidecar", path)
    fields.meta()
    fields.count("num_timesteps", data.get("num_timesteps"))
    curve = data.get("eval_curve", [])
    if not isinstance(curve, list):
        fields.fail("eval_curve must be a list of rows")
    for i, row in enumerate(curve):
        if not isinstance(row, dict) or set(row) != set(EVAL_FIELDS):
            fields.fail(f"eval_curve[{i}] must be an object of {', '.join(EVAL_FIELDS)}")
        for key in EVAL_FIELDS:
            if key in _CURVE_COUNTS:
                fields.count(f"eval_curve[{i}].{key}", row[key])
            else:  # a success rate without successes reported is null
                fields.number(f"eval_curve[{i}].{key}", row[key], null=key == "success_rate")
    _check_evaluations(fields, data.get("evaluations", {}))
    return data


def _check_evaluations(fields: _Fields, saved: Any) -> None:
    """SB3's EvalCallback history: per evaluation its step, and per episode the reward,
    the length and (where reported) the success; one list per evaluation."""
    if not isinstance(saved, dict) or set(saved) - {"timesteps", "results", "ep_lengths",
                                                    "successes"}:  # fmt: skip
        fields.fail("evaluations must be an object of timesteps, results, ep_lengths, successes")
    steps = saved.get("timesteps", [])
    if not isinstance(steps, list):
        fields.fail("evaluations.timesteps must be a list")
    for i, step in enumerate(steps):
        fields.count(f"evaluations.timesteps[{i}]", step)
    kinds = {"results": fields.number, "ep_lengths": fields.count, "successes": None}
    for key, check in kinds.items():
        rows = saved.get(key, [])
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
            fields.fail(f"evaluations.{key} must be a list of lists, one per evaluation")
        if key != "successes" and len(rows) != len(steps):
            fields.fail(f"evaluations.{key} has {len(rows)} evaluations, timesteps {len(steps)}")
        if key != "successes" and len({len(r) for r in rows}) > 1:
            fields.fail(f"evaluations.{key} must have as many episodes in every evaluation")
        for i, row in enumerate(rows):
            for j, value in enumerate(row):
                name = f"evaluations.{key}[{i}][{j}]"
                if check is None:
                    if not isinstance(value, bool):
                        fields.fail(f"{name} must be true or false, got {value!r:.40}")
                else:
                    check(name, value)
