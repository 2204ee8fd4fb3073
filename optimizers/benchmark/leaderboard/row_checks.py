"""The rows of ``results.jsonl`` checked on read: a bad row is reported and skipped, never
ranked.

``results.jsonl`` is a file anyone can edit or hand over, so every row read back goes
through two checks before it can reach a table:

1. :func:`row_problem`, its shape: every field present with its type and range (a finite
   score and energy, a known outcome, a sequence of PSC indices, ...);
2. :func:`forged_rows`, its truth: each row's sequence is replayed (one
   :func:`ua_env.simulate_batch` per scenario of the suite) and must give the row's
   outcome, score and energy (and its safety cost, replayed by :func:`ua_env.simulate`,
   where the row has one); a row whose numbers its sequence does not produce is forged.

On a sweep track (``ua-robust-v2``) both checks also cover the row's ``sweep``
(:mod:`~optimizers.benchmark.leaderboard.sweep_checks`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from optimizers.benchmark.leaderboard.sweep_checks import forged_sweeps, sweep_problem
from ua_env.envs.safety import episode_cost
from ua_env.io.names import check_label
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.batch import simulate_batch
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.plant import PLANT_KINDS

__all__ = ["forged_rows", "row_problem"]

_OUTCOMES = {o.label for o in Outcome}


#: The largest integer a row may hold: what SQLite (the OMPL export) and numpy's int64
#: hold; a JSON integer has no limit, and 10^400 overflows every float conversion.
_MAX_INT = 2**63 - 1


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and abs(value) <= _MAX_INT


def _is_label(value) -> bool:
    """A name for the tables: a non-empty string without control characters."""
    try:
        return check_label("name", value) != ""
    except ValueError:
        return False


def _is_number(value) -> bool:
    return isinstance(value, float) or _is_int(value)


def _finite(value) -> bool:
    return _is_number(value) and math.isfinite(value)


# field -> (the test, what it must be)
_FIELDS: dict[str, tuple[Any, str]] = {
    "kind": (lambda v: v in ("run", "submission"), "'run' or 'submission'"),
    "solver": (lambda v: _is_label(v), "a non-empty string without control characters"),
    "scenario": (lambda v: _is_label(v), "a non-empty string without control characters"),
    "scenario_digest": (lambda v: isinstance(v, str), "a string"),
    "seed": (lambda v: v is None or (_is_int(v) and v >= 0), "a non-negative integer or null"),
    "budget": (lambda v: v is None or (_is_int(v) and v >= 1), "a positive integer or null"),
    "suite": (lambda v: isinstance(v, str), "a string"),
    "suite_version": (_is_int, "an integer"),
    "settings": (lambda v: isinstance(v, dict), "an object"),
    "virtual_force": (lambda v: isinstance(v, bool), "true or false"),
    "score": (_finite, "a finite number"),
    "energy": (_finite, "a finite number"),
    "outcome": (lambda v: v in _OUTCOMES, f"one of {', '.join(sorted(_OUTCOMES))}"),
    "steps": (lambda v: _is_int(v) and v >= 0, "a non-negative integer"),
    "max_angle_error": (_is_number, "a number"),
    "min_clearance": (lambda v: v is None or _is_number(v), "a number or null"),
    "sequence": (
        lambda v: isinstance(v, list) and len(v) > 0 and all(_is_int(c) and c >= 0 for c in v),
        "a list of PSC indices",
    ),
    "evaluations": (lambda v: v is None or (_is_int(v) and v >= 0), "an integer or null"),
    "wall_time": (lambda v: v is None or (_finite(v) and v >= 0), "a time in s or null"),
}


# Fields a row has only since they were introduced: checked when present (rows written
# before them are read as they are; see optimizers.benchmark.leaderboard.report).
_LATER_FIELDS: dict[str, tuple[Any, str]] = {
    "reached_goal": (lambda v: isinstance(v, bool), "true or false"),
    # every setting the solver ran with (jobs.resolved_settings); rows before it have none
    "resolved_settings": (lambda v: isinstance(v, dict), "an object"),
    "time_limit": (lambda v: v is None or (_finite(v) and v > 0), "a time in s or null"),
    "stopped_by": (lambda v: v in (None, "budget", "time"), "'budget', 'time' or null"),
    "capped": (lambda v: isinstance(v, bool), "true or false"),
    "cost": (lambda v: _finite(v) and v >= 0, "a non-negative number"),
    "history": (
        lambda v: isinstance(v, list) and all(map(_is_improvement, v)),
        "a list of [evaluations, best score, seconds]",
    ),
}


def _is_improvement(entry) -> bool:
    """One entry of a row's ``history``: [evaluations, best score so far, seconds]."""
    return (
        isinstance(entry, list)
        and len(entry) == 3
        and _is_int(entry[0])
        and entry[0] >= 0
        and _finite(entry[1])
        and _finite(entry[2])
        and entry[2] >= 0
    )


def _share(v) -> bool:
    return _finite(v) and 0.0 <= v <= 1.0


# The fields of a robustness suite's ``robust`` (optional: rows of other suites have none).
_ROBUST_FIELDS: dict[str, tuple[Any, str]] = {
    "level": (_share, "a number in [0, 1]"),
    "plant": (lambda v: v in PLANT_KINDS, " or ".join(map(repr, PLANT_KINDS))),
    "n_models": (lambda v: _is_int(v) and v >= 1, "a positive integer"),
    "successes": (lambda v: _is_int(v) and v >= 0, "a non-negative integer"),
    "success_rate": (_share, "a number in [0, 1]"),
    "success_low": (_share, "a number in [0, 1]"),
    "success_high": (_share, "a number in [0, 1]"),
    "energy_mean": (lambda v: v is None or _finite(v), "a finite number or null"),
    "score_mean": (_finite, "a finite number"),
    "score_cvar": (_finite, "a finite number"),
}


def _fields_problem(row: Mapping[str, Any], fields, prefix: str = "") -> str | None:
    for name, (test, expected) in fields.items():
        if name not in row:
            return f"no {prefix + name!r}"
        if not test(row[name]):
            return f"{prefix + name!r} must be {expected}, got {str(row[name])[:40]!r}"
    return None


def row_problem(row: Any) -> str | None:
    """What is wrong with the shape of ``row`` (one line), or None for a usable row."""
    if not isinstance(row, dict):
        return f"a row is a JSON object, not {type(row).__name__}"
    problem = _fields_problem(row, _FIELDS) or _fields_problem(
        row, {k: v for k, v in _LATER_FIELDS.items() if k in row}
    )
    if problem is None and "sweep" in row:
        problem = sweep_problem(row["sweep"])
    if problem is not None or "robust" not in row:
        return problem
    robust = row["robust"]
    if not isinstance(robust, dict):
        return "'robust' must be an object"
    problem = _fields_problem(robust, _ROBUST_FIELDS, "robust.")
    if problem is not None:
        return problem
    if robust["successes"] > robust["n_models"] or row.get("heldout_models") != robust["n_models"]:
        return "'robust' counts do not match its heldout_models"
    if not robust["success_low"] <= robust["success_rate"] <= robust["success_high"]:
        return "'robust.success_rate' lies outside its interval"
    return None


def forged_rows(
    rows: Iterable[Mapping[str, Any]],
    scenarios: Mapping[str, Any],
    sweeps: Mapping[str, Any] | None = None,
) -> list[tuple[Mapping[str, Any], str]]:
    """The rows whose sequence does not replay to their outcome, score and energy, each
    with the reason. ``scenarios`` maps a scenario id to ``(digest, Scenario)``; rows of
    another scenario or digest are not replayed (no table ranks them). ``sweeps``: scenario
    id -> the entry's :class:`~optimizers.benchmark.suite.SweepSpec` on a sweep track, whose
    rows' sweeps are then checked too (:func:`~optimizers.benchmark.leaderboard.sweep_checks.
    forged_sweeps`)."""
    by_scenario: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        known = scenarios.get(row["scenario"])
        if known is not None and known[0] == row["scenario_digest"]:
            by_scenario.setdefault(row["scenario"], []).append(row)
    forged = []
    for scenario_id, group in by_scenario.items():
        scenario = scenarios[scenario_id][1]
        k = scenario.n_intervals
        playable = [r for r in group if len(r["sequence"]) == k]
        forged += [(r, f"its sequence is not {k} PSCs long") for r in group if r not in playable]
        if not playable:
            continue
        top = scenario.n_pscs
        legal = [r for r in playable if max(r["sequence"]) < top]
        forged += [(r, f"its sequence has a PSC >= {top}") for r in playable if r not in legal]
        if not legal:
            continue
        sequences = np.array([r["sequence"] for r in legal], dtype=np.int64)
        replay = simulate_batch(scenario, sequences, virtual_force=True)
        for i, row in enumerate(legal):
            outcome = Outcome(int(replay.outcome[i])).label
            score, energy = float(replay.score[i]), float(replay.energy[i])
            if not row["virtual_force"]:
                forged.append((row, "virtual_force is false (every board row plays with it)"))
            elif outcome != row["outcome"]:
                forged.append((row, f"its sequence ends {outcome}, not {row['outcome']}"))
            elif "reached_goal" in row and row["reached_goal"] != bool(replay.reached_goal[i]):
                said = "reached" if row["reached_goal"] else "missed"
                forged.append((row, f"it says the goal was {said}; its sequence says otherwise"))
            elif not (_close(score, row["score"]) and _close(energy, row["energy"])):
                forged.append((row, f"its sequence scores {score:.9g}, not {row['score']:.9g}"))
            elif not _close(float(replay.final_error[i]), row["max_angle_error"]):
                forged.append((row, f"its sequence ends {replay.final_error[i]:.9g} rad from the "
                                    f"goal, not {row['max_angle_error']:.9g}"))
            elif not _same_clearance(float(replay.min_clearance[i]), row["min_clearance"]):
                forged.append((row, f"its sequence's min clearance is "
                                    f"{replay.min_clearance[i]:.9g} m, not {row['min_clearance']}"))
            elif "cost" in row and (cost := _replayed_cost(scenario, row)) != row["cost"]:
                forged.append((row, f"its sequence's safety cost is {cost:g}, not {row['cost']}"))
    if sweeps:
        bad = {id(r) for r, _ in forged}
        honest = [r for group in by_scenario.values() for r in group if id(r) not in bad]
        forged += forged_sweeps(honest, scenarios, sweeps)
    return forged


def _replayed_cost(scenario, row: Mapping[str, Any]) -> float:
    """The episode cost of a row's sequence (:func:`ua_env.envs.safety.episode_cost`): it
    needs every step's clearance, which only the single rollout records (under 1 ms)."""
    return episode_cost(simulate(scenario, np.asarray(row["sequence"], dtype=np.int64)))


def _same_clearance(replayed: float, stored: float | None) -> bool:
    """A row stores None for no obstacles (an infinite clearance: JSON has no infinity)."""
    return stored is None if math.isinf(replayed) else (
        stored is not None and _close(replayed, stored)
    )


def _close(a: float, b: float) -> bool:
    # The replay runs the same compiled engine: equal to the last bits; the tolerance
    # only absorbs a decimal round trip of the stored number.
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
