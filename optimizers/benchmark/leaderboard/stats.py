"""The tables' numbers: rows of the suite, aggregates per solver and scenario, the ranking."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from optimizers.benchmark.leaderboard.jobs import canonical_json, scenario_digest
from optimizers.benchmark.suite import Suite
from ua_env.rollouts.robustness import wilson_interval

#: Two-sided 95 % quantiles of Student's t, t_{0.975, df}, for df = 1 .. 30.
_T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
          2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
          2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: the half-width of a 95 % interval is this times the standard error.

    Taken from a table for df 1 .. 30 and 1.96 (the normal quantile) beyond, so that the
    tables do not depend on whether scipy is installed.
    """
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    return _T_975[df - 1] if df <= len(_T_975) else 1.96


def suite_rows(rows: Iterable[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """The rows that belong to ``suite``: its name, version and current scenario contents."""
    digests = {e.id: scenario_digest(e.scenario) for e in suite.entries}
    return [
        dict(row)
        for row in rows
        if row["suite"] == suite.name
        and row["suite_version"] == suite.version
        and digests.get(row["scenario"]) == row["scenario_digest"]
    ]


def entry_labels(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each row's leaderboard entry: the solver name, plus the budget and/or settings when
    the same solver appears in several configurations (they must not be averaged)."""
    configs: dict[str, set[tuple[Any, str]]] = {}
    for row in rows:
        configs.setdefault(row["solver"], set()).add(
            (row["budget"], canonical_json(row["settings"]))
        )
    labels = []
    for row in rows:
        variants = configs[row["solver"]]
        parts = []
        if len({b for b, _ in variants}) > 1:
            parts.append(f"budget={row['budget']}")
        if len({s for _, s in variants}) > 1:
            settings = row["settings"]
            parts.append(
                ",".join(f"{k}={canonical_json(v)}" for k, v in settings.items()) or "defaults"
            )
        labels.append(f"{row['solver']}[{';'.join(parts)}]" if parts else row["solver"])
    return labels


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def aggregate(rows: Iterable[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """One aggregate per leaderboard entry x scenario, over the seeds, with its rank.

    Fields: ``solver`` (the entry label), ``kind`` (``run`` or ``submission``),
    ``scenario``, ``runs``, ``seeds`` (list, or ``"-"`` for a submission), ``budget``,
    ``settings``, ``score_mean`` and ``score_ci95`` (half-width of the 95 % t interval over
    the runs; None for a single run), ``energy_mean`` (E over the *completed* runs),
    ``success_rate`` (completed / runs), ``final_error_mean`` (max_i |q_i - q_d,i| at the
    end [rad], completed runs), ``min_clearance`` (smallest link-obstacle distance of any
    completed run [m]), ``evaluations_mean``, ``wall_time_mean`` [s] (``"-"`` / None for a
    submission), ``wall_time_total`` [s], and ``rank`` (by mean score on the scenario,
    lower is better, tied means share the mean of their places).

    On a robustness suite (rows with ``robust``, :mod:`optimizers.benchmark.suite_robust`) the
    aggregate also has :func:`robust_fields`.

    Energy, final error and clearance count completed runs only: a failed rollout stopped
    early, so its energy and final state say nothing about a finished motion. Its score
    carries the failure (:mod:`ua_env.physics.outcome`).
    """
    rows = suite_rows(rows, suite)
    labels = entry_labels(rows)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for label, row in zip(labels, rows, strict=True):
        groups.setdefault((label, row["scenario"]), []).append(row)
    order = {scenario_id: i for i, scenario_id in enumerate(suite.ids())}
    aggregates = []
    for (label, scenario_id), group in groups.items():
        group.sort(key=lambda r: (r["seed"] is None, r["seed"] or 0))
        scores = [r["score"] for r in group]
        done = [r for r in group if r["outcome"] == "completed"]
        clearances = [r["min_clearance"] for r in done if r["min_clearance"] is not None]
        ci = None
        if len(scores) > 1:
            sem = float(np.std(scores, ddof=1)) / math.sqrt(len(scores))
            ci = t_quantile_975(len(scores) - 1) * sem
        submission = group[0]["kind"] == "submission"
        walls = [r["wall_time"] for r in group if r["wall_time"] is not None]
        aggregates.append(
            {
                "solver": label,
                "kind": group[0]["kind"],
                "scenario": scenario_id,
                "runs": len(group),
                "seeds": "-" if submission else [r["seed"] for r in group],
                "budget": group[0]["budget"],
                "settings": group[0]["settings"],
                "score_mean": float(np.mean(scores)),
                "score_ci95": ci,
                "energy_mean": _mean([r["energy"] for r in done]),
                "success_rate": len(done) / len(group),
                "final_error_mean": _mean([r["max_angle_error"] for r in done]),
                "min_clearance": min(clearances) if clearances else None,
                "evaluations_mean": "-" if submission else _mean([r["evaluations"] for r in group]),
                "wall_time_mean": _mean(walls),
                "wall_time_total": float(sum(walls)),
                **robust_fields(group),
            }
        )
    for scenario_id in suite.ids():
        here = [a for a in aggregates if a["scenario"] == scenario_id]
        for a, r in zip(here, _average_ranks([a["score_mean"] for a in here]), strict=True):
            a["rank"] = r
    aggregates.sort(key=lambda a: (order[a["scenario"]], a["rank"], a["solver"]))
    return aggregates


#: The keys :func:`robust_fields` adds to an aggregate.
ROBUST_KEYS = ("robust_level", "robust_plant", "robust_trials", "robust_successes",
               "robust_success_rate", "robust_success_low", "robust_success_high",
               "robust_energy_mean", "robust_cvar")  # fmt: skip


def robust_fields(group: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The robustness track's figures of one entry on one scenario, over its seeds' plans
    (empty unless every row has ``robust``).

    Pooled over the seeds: ``robust_trials`` (plans x held-out plants), ``robust_successes``,
    ``robust_success_rate`` and its 95 % Wilson interval ``robust_success_low`` /
    ``_high`` (the seeds' plans meet the same held-out plants, so with several seeds the
    interval is narrower than independent trials would justify; one seed is exact);
    ``robust_energy_mean``, the mean E of all completed rollouts (None if none);
    ``robust_cvar``, the mean over the seeds of each plan's CVaR-90 of the penalised score;
    ``robust_level`` and ``robust_plant``, the entry's.
    """
    if not group or not all("robust" in r for r in group):
        return {}
    figures = [r["robust"] for r in group]
    trials = sum(f["n_models"] for f in figures)
    successes = sum(f["successes"] for f in figures)
    low, high = wilson_interval(successes, trials)
    done = [(f["energy_mean"], f["successes"]) for f in figures if f["successes"] > 0]
    energy = sum(e * k for e, k in done) / successes if successes else None
    return {
        "robust_level": figures[0]["level"],
        "robust_plant": figures[0]["plant"],
        "robust_trials": trials,
        "robust_successes": successes,
        "robust_success_rate": successes / trials,
        "robust_success_low": low,
        "robust_success_high": high,
        "robust_energy_mean": energy,
        "robust_cvar": float(np.mean([f["score_cvar"] for f in figures])),
    }


def _average_ranks(values: Sequence[float]) -> list[float]:
    """Ranks 1 .. n of ``values`` (smallest first); equal values share their mean place."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


def rank(aggregates: Sequence[Mapping[str, Any]], suite: Suite) -> list[dict[str, Any]]:
    """The overall ranking: each entry's mean rank over the scenarios that have results.

    On each scenario the entries are ranked by mean score (ties share the mean of their
    places); an entry with no result on a scenario takes, with any others missing there,
    the last places, so leaving a hard scenario out never helps. Fields: ``solver``,
    ``kind``, ``mean_rank``, ``scenarios`` (with results of this entry), ``solved``
    (scenarios with a success rate > 0) and ``wall_time_total`` [s] (sum over its jobs;
    None for a submission). Sorted by mean rank, then most solved.
    """
    entries = sorted({a["solver"] for a in aggregates})
    kinds = {a["solver"]: a["kind"] for a in aggregates}
    scenarios = [s for s in suite.ids() if any(a["scenario"] == s for a in aggregates)]
    ranks: dict[str, list[float]] = {e: [] for e in entries}
    for scenario_id in scenarios:
        here = {a["solver"]: a for a in aggregates if a["scenario"] == scenario_id}
        missing = [e for e in entries if e not in here]
        for e, a in here.items():
            ranks[e].append(a["rank"])
        last = len(here) + (len(missing) + 1) / 2  # the mean of the places left
        for e in missing:
            ranks[e].append(last)
    table = []
    for e in entries:
        mine = [a for a in aggregates if a["solver"] == e]
        table.append(
            {
                "solver": e,
                "kind": kinds[e],
                "mean_rank": float(np.mean(ranks[e])),
                "scenarios": len(mine),
                "solved": sum(a["success_rate"] > 0 for a in mine),
                "wall_time_total": (
                    None if kinds[e] == "submission" else sum(a["wall_time_total"] for a in mine)
                ),
            }
        )
    table.sort(key=lambda r: (r["mean_rank"], -r["solved"], r["solver"]))
    for place, row in enumerate(table, start=1):
        row["place"] = place
    return table
