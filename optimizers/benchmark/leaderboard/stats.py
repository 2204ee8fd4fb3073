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
    ``energy_reached_mean`` (E over the runs that reached the goal; None if none did),
    ``success_rate`` (runs that reached the goal / runs: completed within the scenario's
    ``goal_tolerance``, docs/outcomes.md), ``completion_rate`` (completed / runs, goal
    reached or not), ``final_error_mean`` (max_i |q_i - q_d,i| at the
    end [rad], completed runs), ``min_clearance`` (smallest link-obstacle distance of any
    completed run [m]), ``cost_mean`` (the mean episode safety cost over the runs:
    switching intervals inside the dangerous zone d_r, :mod:`ua_env.envs.safety`; None
    unless every run's row has one, as rows written before the field do not),
    ``evaluations_mean``, ``wall_time_mean`` [s] (``"-"`` / None for a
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
                "energy_reached_mean": _mean([r["energy"] for r in done if r.get("reached_goal")]),
                "success_rate": sum(bool(r.get("reached_goal")) for r in group) / len(group),
                "completion_rate": len(done) / len(group),
                "final_error_mean": _mean([r["max_angle_error"] for r in done]),
                "min_clearance": min(clearances) if clearances else None,
                "cost_mean": _mean([r["cost"] for r in group])
                if all("cost" in r for r in group) else None,
                "evaluations_mean": "-" if submission else _mean([r["evaluations"] for r in group]),
                "wall_time_mean": _mean(walls),
                "wall_time_total": float(sum(walls)),
                **robust_fields(group),
            }
        )
    for scenario_id in suite.ids():
        here = [a for a in aggregates if a["scenario"] == scenario_id]
        for a, r in zip(here, average_ranks([a["score_mean"] for a in here]), strict=True):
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


def average_ranks(values: Sequence[float]) -> list[float]:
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

    On a robustness suite the entries of one scenario and plant at several uncertainty
    levels (:func:`scenario_groups`) are one scenario: an entry's ranks there are averaged
    before the mean over the scenarios, so no scenario weighs more for having more levels.
    """
    entries = sorted({a["solver"] for a in aggregates})
    kinds = {a["solver"]: a["kind"] for a in aggregates}
    scenarios = [s for s in suite.ids() if any(a["scenario"] == s for a in aggregates)]
    groups = scenario_groups(suite)
    ranks: dict[str, dict[str, list[float]]] = {e: {} for e in entries}
    for scenario_id in scenarios:
        here = {a["solver"]: a for a in aggregates if a["scenario"] == scenario_id}
        missing = [e for e in entries if e not in here]
        group = groups.get(scenario_id, scenario_id)
        for e, a in here.items():
            ranks[e].setdefault(group, []).append(a["rank"])
        last = len(here) + (len(missing) + 1) / 2  # the mean of the places left
        for e in missing:
            ranks[e].setdefault(group, []).append(last)
    table = []
    for e in entries:
        mine = [a for a in aggregates if a["solver"] == e]
        table.append(
            {
                "solver": e,
                "kind": kinds[e],
                # a scenario at several levels counts once: its ranks are averaged first
                "mean_rank": float(np.mean([np.mean(r) for r in ranks[e].values()])),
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


#: Below this many seeds an interval over the seeds is reported as undefined, never as a
#: degenerate [x, x]: a bootstrap of one or two seeds says nothing about their spread.
MIN_SEEDS_FOR_INTERVAL = 3


def scenario_groups(suite: Suite) -> dict[str, str]:
    """Scenario id -> the scenario it is an instance of, for pooling: on a robustness suite
    the nominal scenario and plant (``paper/physical`` for ``paper-physical-1pct`` and
    ``paper-physical-5pct``), the levels of one scenario pooled; else the id itself."""
    groups = {}
    for e in suite.entries:
        if getattr(e, "robustness", None) is None:
            groups[e.id] = e.id
            continue
        plant = getattr(e.scenario, "plant", None)
        plant = getattr(plant, "kind", plant)
        groups[e.id] = f"{e.scenario.name}/{plant}" if plant is not None else e.scenario.name
    return groups


def _group_mean(values: Sequence[tuple[str, float]]) -> float | None:
    """The mean over groups of the mean within each group of (group, value) pairs."""
    by_group: dict[str, list[float]] = {}
    for group, value in values:
        by_group.setdefault(group, []).append(value)
    return float(np.mean([np.mean(v) for v in by_group.values()])) if by_group else None


def ranking_details(
    ranking: Sequence[dict[str, Any]],
    aggregates: Sequence[Mapping[str, Any]],
    suite: Suite,
    best_known: Mapping[str, float | None],
    stats: Mapping[str, Any] | None = None,
) -> None:
    """Add to each ranking row (in place) what says who wins by how much:

    ``score_iqm``, ``score_low``, ``score_high``: the IQM of the normalised score with its
    95 % bootstrap interval (the suite statistics; the interval None below
    :data:`MIN_SEEDS_FOR_INTERVAL` seeds; all None without rliable); ``seeds_min``: the
    fewest seeds the entry ran on a scenario; ``success_rate``: successes / runs over all
    its runs; ``gap_best`` and ``gap_bound``: the mean over the scenarios it solved of
    (mean E of its goal-reaching runs / the best known E, resp. the suite's proven lower
    bound) − 1 (None where it solved no scenario with that reference: a run that misses
    the goal may cost less than the best known, so it says nothing of how near it came);
    ``evaluations_mean`` and ``budget`` (None if the entry ran several) and
    ``evaluations_share`` (their ratio); on a robust board ``robust_success_rate`` with its
    Wilson interval over all held-out rollouts and ``robust_cvar`` (mean over the
    scenarios). Means over scenarios pool the levels of one
    scenario first (:func:`scenario_groups`).
    """
    groups = scenario_groups(suite)
    bounds = {e.id: (e.lower_bound.energy if getattr(e, "lower_bound", None) else None)
              for e in suite.entries}  # fmt: skip
    entries = (stats or {}).get("entries", {})
    for row in ranking:
        mine = [a for a in aggregates if a["solver"] == row["solver"]]
        runs = sum(a["runs"] for a in mine)
        seeds = min((a["runs"] for a in mine), default=0)
        row["seeds_min"] = seeds
        row["success_rate"] = (sum(a["success_rate"] * a["runs"] for a in mine) / runs
                               if runs else None)  # fmt: skip
        for key, reference in (("gap_best", best_known), ("gap_bound", bounds)):
            gaps = [(groups.get(a["scenario"], a["scenario"]),
                     a["energy_reached_mean"] / reference[a["scenario"]] - 1.0)
                    for a in mine if a.get("energy_reached_mean") is not None
                    and reference.get(a["scenario"])]  # fmt: skip
            row[key] = _group_mean(gaps)
        evaluations = [a["evaluations_mean"] for a in mine
                       if isinstance(a.get("evaluations_mean"), int | float)]  # fmt: skip
        budgets = {a.get("budget") for a in mine}
        budget = budgets.pop() if len(budgets) == 1 else None
        row["evaluations_mean"] = float(np.mean(evaluations)) if evaluations else None
        row["budget"] = budget
        row["evaluations_share"] = (row["evaluations_mean"] / budget
                                    if budget and row["evaluations_mean"] is not None
                                    else None)  # fmt: skip
        iqm = entries.get(row["solver"], {}).get("IQM")
        row["score_iqm"] = None if iqm is None else iqm["value"]
        defined = iqm is not None and seeds >= MIN_SEEDS_FOR_INTERVAL
        row["score_low"] = iqm["low"] if defined else None
        row["score_high"] = iqm["high"] if defined else None
        robust = [a for a in mine if "robust_trials" in a]
        if robust:
            trials = sum(a["robust_trials"] for a in robust)
            successes = sum(a["robust_successes"] for a in robust)
            low, high = wilson_interval(successes, trials)
            row.update(robust_success_rate=successes / trials, robust_success_low=low,
                       robust_success_high=high, robust_trials=trials,
                       robust_successes=successes,
                       robust_cvar=_group_mean([(groups.get(a["scenario"], a["scenario"]),
                                                 a["robust_cvar"]) for a in robust]))  # fmt: skip


def summary_sentence(ranking: Sequence[Mapping[str, Any]],
                     stats: Mapping[str, Any] | None) -> str:  # fmt: skip
    """Who wins and by how much, from the data: the leader by the IQM of the normalised
    score against the runner-up, with the intervals and the probability of improvement
    that support it, or saying that the seeds cannot tell them apart."""
    if not ranking:
        return "No results yet."
    if stats is None or len(stats.get("order", ())) < 2:
        first = ranking[0]
        if len(ranking) < 2:
            return f"Only {first['solver']} is on the board."
        return (f"{first['solver']} has the best mean rank ({first['mean_rank']:.2f} against "
                f"{ranking[1]['solver']}'s {ranking[1]['mean_rank']:.2f}); without the suite "
                "statistics (rliable) there is no interval to say by how much.")  # fmt: skip
    order = stats["order"]
    x, y = order[0], order[1]
    ex, ey = stats["entries"][x]["IQM"], stats["entries"][y]["IQM"]
    seeds = min(stats["entries"][k]["runs"] for k in (x, y))
    lead = ex["value"] - ey["value"]
    head = (f"{x} leads with an IQM normalised score of {ex['value']:.3f} against "
            f"{y}'s {ey['value']:.3f} (a difference of {lead:.3f})")  # fmt: skip
    if seeds < MIN_SEEDS_FOR_INTERVAL:
        return (f"{head}; with {seeds} seed(s) per scenario the intervals are undefined, so "
                "the seeds cannot tell whether the lead is more than chance.")
    p = next((r for r in stats["improvement"] if r["x"] == x and r["y"] == y), None)
    poi = ("" if p is None else f", P({x} > {y}) = {p['probability']:.2f} "
           f"[{p['low']:.2f}, {p['high']:.2f}]")  # fmt: skip
    ci = (f"95 % intervals [{ex['low']:.3f}, {ex['high']:.3f}] and "
          f"[{ey['low']:.3f}, {ey['high']:.3f}]")  # fmt: skip
    if ex["low"] > ey["high"] or (p is not None and p["low"] > 0.5):
        return f"{x} wins: {head}; {ci}{poi}, so the lead holds beyond the seeds' noise."
    return (f"{head}, but the seeds cannot tell them apart: {ci} overlap{poi}.")
