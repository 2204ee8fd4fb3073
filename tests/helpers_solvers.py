"""Shared fixtures of the solver tests (test_ga, test_solvers, test_train_ga).

Not a test module: plain helpers, imported as ``from helpers_solvers import ...``.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from ua_env import load_scenario, simulate_batch

REPO_ROOT = Path(__file__).resolve().parents[1]

#: Columns of a logbook that hold wall-clock times (none today); never compared.
TIME_COLUMNS = ("time", "wall", "seconds")


def paper_k6():
    """The paper scenario cut to 3 s: K = 6 intervals, 3**6 = 729 sequences."""
    return dataclasses.replace(
        load_scenario("paper"), name="paper-k6", horizon=3.0, switch_interval=0.5
    )


@lru_cache(maxsize=1)
def paper_k6_enumerated() -> tuple[np.ndarray, np.ndarray]:
    """Every sequence of :func:`paper_k6` and its score (exhaustive enumeration)."""
    sequences = np.array(list(itertools.product(range(3), repeat=6)), dtype=np.int64)
    result = simulate_batch(paper_k6(), sequences)
    return sequences, result.score


def train_ga_command(*args: str) -> list[str]:
    """The ``ua-train-ga`` command line, run with this interpreter."""
    return [sys.executable, "-m", "optimizers.cli.train_ga", *args]


def run_train_ga(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        train_ga_command(*args),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def read_result(folder: Path) -> dict:
    return json.loads((Path(folder) / "result.json").read_text(encoding="utf-8"))


def read_logbook(folder: Path) -> list[dict[str, str]]:
    """logbook.csv rows without any time column."""
    with open(Path(folder) / "logbook.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return [
        {k: v for k, v in row.items() if not any(t in k.lower() for t in TIME_COLUMNS)}
        for row in rows
    ]


def read_checkpoint(path: Path) -> dict:
    """A whole JSON checkpoint (raises on a truncated or corrupt file)."""
    return json.loads(Path(path).read_text(encoding="utf-8"))
