"""Submission mode: score the sequences of a planner that ran elsewhere."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.benchmark.leaderboard.jobs import rollout_fields, scenario_digest
from optimizers.benchmark.suite import Suite
from optimizers.benchmark.suite_robust_v2 import sweep_row
from optimizers.solvers.registry import available_solvers
from ua_env.io.text_input import parse_json, read_text_file
from ua_env.rollouts.simulate import simulate, validate_sequence

#: What a submission name may hold: it becomes a table cell and a plot label.
SUBMISSION_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")


class SubmissionError(ValueError):
    """A submission file that cannot be scored; the message names the problem."""


def load_submission(path: str | Path, suite: Suite) -> tuple[str, dict[str, np.ndarray]]:
    """Read and check a submission file: its name and its sequences by scenario id.

    Raises :class:`SubmissionError` naming the problem: no such file, not JSON, not an
    object with exactly ``name`` and ``sequences`` (strict JSON:
    :func:`ua_env.io.text_input.parse_json`, so a key given twice is an error), a bad name,
    unknown scenario ids (all of them named), or a sequence that
    :func:`ua_env.rollouts.simulate.validate_sequence` refuses.
    """
    path = Path(path)
    try:
        text = read_text_file(path, what="submission", error=SubmissionError)
    except FileNotFoundError:
        raise SubmissionError(f"{path}: no such file") from None
    data = parse_json(text, str(path), error=SubmissionError)
    if not isinstance(data, dict):
        raise SubmissionError(f"{path}: expected a JSON object with 'name' and 'sequences'")
    unknown = sorted(set(data) - {"name", "sequences"})
    missing = [k for k in ("name", "sequences") if k not in data]
    if unknown or missing:
        problems = [f"unknown key(s) {unknown}"] * bool(unknown) + [
            f"missing key(s) {missing}"
        ] * bool(missing)
        raise SubmissionError(f"{path}: {'; '.join(problems)}")
    name = data["name"]
    if not isinstance(name, str) or not SUBMISSION_NAME.fullmatch(name):
        raise SubmissionError(
            f"{path}: name must be 1-64 letters, digits or . _ + - (starting with a letter "
            f"or digit), got {name!r}"
        )
    if name in available_solvers():
        raise SubmissionError(f"{path}: name {name!r} is a registered solver; choose another")
    sequences = data["sequences"]
    if not isinstance(sequences, dict) or not sequences:
        raise SubmissionError(f"{path}: 'sequences' must be a non-empty object of scenario ids")
    unknown_ids = [i for i in sequences if i not in suite.ids()]
    if unknown_ids:
        raise SubmissionError(
            f"{path}: unknown scenario id(s) {unknown_ids} for suite {suite.name!r}; "
            f"it has {suite.ids()}"
        )
    checked: dict[str, np.ndarray] = {}
    for scenario_id in suite.ids():  # the suite's order
        if scenario_id not in sequences:
            continue
        genes = sequences[scenario_id]
        where = f"{path}: sequences[{scenario_id!r}]"
        if not isinstance(genes, list):
            raise SubmissionError(f"{where} must be a list of PSC indices")
        for i, gene in enumerate(genes):
            # JSON true/false would pass as 1/0 through numpy; they are not indices.
            if isinstance(gene, bool) or not isinstance(gene, int | float):
                raise SubmissionError(
                    f"{where}[{i}] = {json.dumps(gene)} is not an integer PSC index"
                )
        scenario = suite[scenario_id].scenario
        n_controllers = scenario.n_pscs
        try:
            checked[scenario_id] = validate_sequence(genes, scenario.n_intervals, n_controllers)
        except (TypeError, ValueError) as exc:
            raise SubmissionError(f"{where}: {exc}") from None
    return name, checked


def score_submission(
    name: str, sequences: Mapping[str, np.ndarray], suite: Suite
) -> list[dict[str, Any]]:
    """Rows for a checked submission: each sequence played with :func:`ua_env.simulate`."""
    rows = []
    for scenario_id, sequence in sequences.items():
        scenario = suite[scenario_id].scenario
        rollout = simulate(scenario, sequence)
        rows.append(
            {
                "kind": "submission",
                "suite": suite.name,
                "suite_version": suite.version,
                "scenario": scenario_id,
                "scenario_digest": scenario_digest(scenario),
                "solver": name,
                "settings": {},
                "seed": None,
                "budget": None,
                "virtual_force": True,
                **rollout_fields(rollout),
                "evaluations": None,
                "wall_time": None,
            }
        )
        if suite[scenario_id].sweep is not None:  # a sweep track scores the plan's sweep
            rows[-1]["sweep"] = sweep_row(scenario, suite[scenario_id].sweep, sequence)
    return rows
