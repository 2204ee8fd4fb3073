"""The files of a training run: saved models with their sidecars (the formats of
:mod:`optimizers.solvers.ppo.weights`: no pickle), ``eval_curve.csv``, ``config.json``, and finding
the latest checkpoint. Every file is written atomically (:mod:`ua_env.io.atomic`)."""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

from optimizers.common.run_files import write_json
from optimizers.solvers.ppo.settings import CHECKPOINT_PREFIX, RunMismatch
from optimizers.solvers.ppo.weights import (
    network_of,
    read_json_object,
    save_weights,
    write_normalizer,
)
from ua_env.io.atomic import atomic_write


def save_policy(model, path: Path, meta: Mapping[str, Any], vecnormalize_name: str) -> None:
    """``model``'s tensors to ``path`` (``.pt``), its VecNormalize statistics as
    ``vecnormalize_name`` (JSON) beside it, and ``<stem>.json`` describing both (written
    last: its presence marks a whole save)."""
    path = Path(path)
    save_weights(model, path)
    vec_normalize = model.get_vec_normalize_env()
    meta = dict(meta)
    meta["vecnormalize"] = None
    if vec_normalize is not None:
        write_normalizer(vec_normalize, path.with_name(vecnormalize_name))
        meta["vecnormalize"] = vecnormalize_name
    meta["network"] = network_of(model)
    meta["num_timesteps"] = int(model.num_timesteps)
    meta["n_updates"] = int(model._n_updates)
    write_json(path.with_suffix(".json"), meta)


EVAL_FIELDS = (
    "timesteps",
    "episodes",
    "wall_time_s",
    "mean_reward",
    "std_reward",
    "mean_score",
    "best_score",
    "success_rate",
    "mean_length",
)


def write_eval_curve(path: Path, rows: list[dict]) -> None:
    """``rows`` as ``eval_curve.csv`` (the header even with no rows), atomically."""

    def write(handle: IO[bytes]) -> None:
        text = io.TextIOWrapper(handle, encoding="utf-8", newline="")
        writer = csv.DictWriter(text, fieldnames=list(EVAL_FIELDS))
        writer.writeheader()
        writer.writerows(rows)
        text.flush()
        text.detach()  # leave the handle open for atomic_write's fsync

    atomic_write(Path(path), write)


def read_eval_curve(path: str | Path) -> list[dict]:
    """The rows of an ``eval_curve.csv`` as numbers."""
    rows = []
    with open(path, newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            rows.append(
                {k: (float(v) if v not in ("", "nan") else float("nan")) for k, v in row.items()}
            )
            for key in ("timesteps", "episodes"):
                rows[-1][key] = int(rows[-1][key])
    return rows


_CHECKPOINT = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.json$")


def latest_checkpoint(out: str | Path) -> Path | None:
    """The newest whole checkpoint (``checkpoints/ppo_<N>_steps.pt``) in ``out``, or None."""
    folder = Path(out) / "checkpoints"
    if not folder.is_dir():
        return None
    found = []
    for path in folder.iterdir():
        match = _CHECKPOINT.match(path.name)
        if match and path.with_suffix(".pt").is_file():
            found.append((int(match.group(1)), path.with_suffix(".pt")))
    return max(found)[1] if found else None


def check_config(out: Path, config: dict) -> None:
    path = out / "config.json"
    if not path.is_file():
        return
    old = read_json_object(path, "run configuration")
    fresh = json.loads(json.dumps(config))  # the same JSON round trip as the stored one
    differ = sorted(k for k in fresh if old.get(k) != fresh[k])
    if differ:
        detail = ", ".join(
            f"{k}: was {old.get(k)!r}" if k != "scenario" else "scenario" for k in differ
        )
        raise RunMismatch(f"the run in {out} was made with other settings ({detail})")


def clear_run(out: Path) -> None:
    """Remove what an earlier run left in ``out`` (only this module's own files)."""
    shutil.rmtree(out / "checkpoints", ignore_errors=True)
    for name in (
        "model.pt",
        "model.json",
        "vecnormalize.json",
        "best_model.pt",
        "best_model.json",
        "best_vecnormalize.json",
        # an older ua-env's pickle-based files, never read again
        "model.zip",
        "vecnormalize.pkl",
        "best_model.zip",
        "best_vecnormalize.pkl",
        "eval_curve.csv",
        "evaluations.npz",
        "config.json",
    ):
        (out / name).unlink(missing_ok=True)
