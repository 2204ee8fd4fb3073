"""The sweep track's part of the row checks (:mod:`~optimizers.benchmark.leaderboard.row_checks`):
a row's ``sweep`` field (:func:`optimizers.benchmark.suite_robust_v2.sweep_row`) checked on read.

1. :func:`sweep_problem`, its shape and its arithmetic: every criterion's successes per
   (group, level) within its repeats, each criterion's score the share of its cases with
   more than half the repeats successful, the overall score their mean. A score that its
   own counts do not give is refused here, whatever the rest of the row says.
2. :func:`forged_sweeps`, its truth against the suite entry: the grid (criteria, levels,
   repeats, seed) must be the entry's, the mode the solver's (closed loop for the runs of
   :data:`~optimizers.benchmark.suite_robust_v2.CLOSED_LOOP`, open loop for every plan);
   an open-loop row's plan is swept again (:func:`ua_env.robustness_sweep`, well under a
   second per row) and must give the row's successes run for run. A closed-loop row's
   counts are not replayed (its sweep replans at every interval of every run, minutes per
   row): they are checked by step 1 only, and a rerun of the job is their check.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from optimizers.benchmark.suite_robust_v2 import expected_mode, result_fields, run_sweep
from ua_env.rollouts.robustness_sweep import CRITERIA, criterion_groups

__all__ = ["forged_sweeps", "passed_share", "sweep_problem"]

_MAX_INT = 2**63 - 1


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and abs(value) <= _MAX_INT


def _is_finite(value) -> bool:
    return (isinstance(value, float) or _is_int(value)) and math.isfinite(value)


def passed_share(successes, repeats: int) -> float:
    """A criterion's score from its successes per (group, level): the share of cases in
    which more than half of the ``repeats`` runs succeeded (RealAIGym's rule, as
    :attr:`ua_env.rollouts.robustness_sweep.CriterionResult.score`)."""
    cases = [2 * k > repeats for group in successes for k in group]
    return sum(cases) / len(cases)


def _criterion_problem(name: str, c: Any) -> str | None:
    where = f"'sweep.criteria.{name}'"
    if not isinstance(c, dict) or sorted(c) != ["groups", "levels", "repeats", "successes"]:
        return f"{where} must be an object of levels, groups, repeats and successes"
    levels, groups, repeats, successes = c["levels"], c["groups"], c["repeats"], c["successes"]
    if not isinstance(levels, list) or not levels or not all(map(_is_finite, levels)):
        return f"{where}.levels must be a non-empty list of finite numbers"
    if not isinstance(groups, list) or not groups or not all(isinstance(g, str) for g in groups):
        return f"{where}.groups must be a non-empty list of strings"
    if not _is_int(repeats) or repeats < 1:
        return f"{where}.repeats must be a positive integer"
    if (not isinstance(successes, list) or len(successes) != len(groups) or not all(
            isinstance(g, list) and len(g) == len(levels) for g in successes)):  # fmt: skip
        return f"{where}.successes must hold one count per group and level"
    if not all(_is_int(k) and 0 <= k <= repeats for g in successes for k in g):
        return f"{where}.successes must be integers in [0, repeats]"
    return None


def sweep_problem(sweep: Any) -> str | None:
    """What is wrong with a row's ``sweep`` (one line), or None: its shape, and whether its
    scores are the ones its own counts give (module docstring, step 1)."""
    if not isinstance(sweep, dict):
        return "'sweep' must be an object"
    if sweep.get("mode") not in ("open-loop", "closed-loop"):
        return "'sweep.mode' must be 'open-loop' or 'closed-loop'"
    if not _is_int(sweep.get("seed")) or sweep["seed"] < 0:
        return "'sweep.seed' must be a non-negative integer"
    criteria, scores = sweep.get("criteria"), sweep.get("scores")
    if not isinstance(criteria, dict) or not criteria or not set(criteria) <= set(CRITERIA):
        return f"'sweep.criteria' must be an object of criteria from {', '.join(CRITERIA)}"
    if not isinstance(scores, dict) or sorted(scores) != sorted(criteria):
        return "'sweep.scores' must hold one score per criterion of 'sweep.criteria'"
    if not _is_finite(sweep.get("score")):
        return "'sweep.score' must be a finite number"
    for name, c in criteria.items():
        problem = _criterion_problem(name, c)
        if problem is not None:
            return problem
        given = scores[name]
        share = passed_share(c["successes"], c["repeats"])
        if not _is_finite(given) or not math.isclose(given, share, rel_tol=0, abs_tol=1e-12):
            return f"'sweep.scores.{name}' is {given!r}, but its successes give {share:.6g}"
    overall = sum(scores.values()) / len(scores)
    if not math.isclose(sweep["score"], overall, rel_tol=0, abs_tol=1e-12):
        return f"'sweep.score' is {sweep['score']!r}, but its criteria's mean is {overall:.6g}"
    return None


def _grid_problem(sweep: Mapping[str, Any], spec, n_joints: int) -> str | None:
    """Whether ``sweep`` ran ``spec``'s grid (criteria in order, levels, repeats, seed)."""
    if list(sweep["criteria"]) != [c for c in CRITERIA if c in spec.criteria]:
        return "its sweep ran other criteria than the entry's"
    if sweep["seed"] != spec.seed:
        return f"its sweep ran seed {sweep['seed']}, not the entry's {spec.seed}"
    for name, c in sweep["criteria"].items():
        if c["levels"] != [float(v) for v in spec.levels[name]]:
            return f"its sweep's {name} levels are not the entry's"
        groups = list(criterion_groups(name, n_joints))
        if c["repeats"] != spec.repeats[name] or c["groups"] != groups:
            return f"its sweep's {name} repeats or groups are not the entry's"
    return None


def forged_sweeps(
    rows: Iterable[Mapping[str, Any]], scenarios: Mapping[str, Any], sweeps: Mapping[str, Any]
) -> list[tuple[Mapping[str, Any], str]]:
    """The rows whose ``sweep`` is not their entry's grid, not their solver's mode, or (an
    open-loop row) not what their plan's sweep gives, each with the reason (module
    docstring, step 2). ``scenarios``: scenario id -> (digest, Scenario); ``sweeps``:
    scenario id -> the entry's :class:`~optimizers.benchmark.suite.SweepSpec`. Rows of
    entries without one, or of another digest, are left to the other checks."""
    forged = []
    for row in rows:
        spec, known = sweeps.get(row["scenario"]), scenarios.get(row["scenario"])
        if spec is None or known is None or known[0] != row["scenario_digest"]:
            continue
        sweep = row.get("sweep")
        if sweep is None:
            forged.append((row, "it has no sweep, and its entry is scored by one"))
            continue
        scenario = known[1]
        why = _grid_problem(sweep, spec, scenario.n_joints)
        if why is None and sweep["mode"] != expected_mode(row):
            why = f"its sweep is {sweep['mode']}, but {row['solver']}'s is {expected_mode(row)}"
        if why is None and sweep["mode"] == "open-loop":
            replay = result_fields(run_sweep(scenario, spec, row["sequence"]))["criteria"]
            wrong = [n for n, c in sweep["criteria"].items()
                     if c["successes"] != replay[n]["successes"]]  # fmt: skip
            if wrong:
                why = f"its plan's sweep gives other successes on {', '.join(wrong)}"
        if why is not None:
            forged.append((row, why))
    return forged
