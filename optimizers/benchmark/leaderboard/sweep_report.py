"""The sweep track's part of a leaderboard (``--suite ua-robust-v2``, docs/robustness.md,
"The robustness track: ``ua-robust-v2``"): the sweep score per solver and entry, the
ranking by it, the Markdown section and the figures.

Each row of a sweep track holds ``sweep`` (:func:`optimizers.benchmark.suite_robust_v2.
sweep_row`): the robustness sweep of its plan, or of a closed-loop entrant's policy, on the
entry's grid. Per solver and entry (:func:`add_sweep_fields`) the aggregate gains
``sweep_score_mean``, the mean over the seeds' rows of the overall sweep score, with its
95 % t interval over the seeds (``sweep_score_low`` / ``_high``; None below
:data:`~optimizers.benchmark.leaderboard.stats.MIN_SEEDS_FOR_INTERVAL` seeds, printed as
undefined), ``sweep_<criterion>`` (the mean score per criterion), ``sweep_mode`` and
``sweep_runs``; its ``rank`` on the entry becomes the rank by the sweep score (highest
first), so the overall ranking (:func:`~optimizers.benchmark.leaderboard.stats.rank`, the
mean rank over the entries) ranks by it. :func:`sweep_ranking` adds the mean sweep score
over the entries to each ranking row, its interval over the seeds (each seed's mean over
the entries it ran), and the mean score per criterion.

The figures are the sweep command's (:func:`ua_env.viz.sweep_figures.write_sweep_figures`),
one folder ``sweep-<entry>/`` per entry: the success rate against the level per
criterion, one line per solver, and the bars of the scores. With several seeds a solver's
line pools its seeds' runs (each level's successes over all of them), so its figures can
differ from the table's means; with one seed they are the same sweep.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.benchmark.leaderboard.columns import SWEEP_NOTE
from optimizers.benchmark.leaderboard.stats import (
    MIN_SEEDS_FOR_INTERVAL,
    average_ranks,  # the board's one rule for ties
    entry_labels,
    t_quantile_975,
)
from ua_env.io.names import safe_file_name
from ua_env.rollouts.robustness_sweep import CRITERIA, CriterionResult, SweepResult

__all__ = [
    "SWEEP_KEYS",
    "add_sweep_fields",
    "figure_label",
    "figure_labels",
    "is_sweep_board",
    "sweep_markdown",
    "sweep_ranking",
    "sweep_sentence",
    "write_sweep_track_figures",
]

#: The keys :func:`add_sweep_fields` adds to an aggregate (and ``leaderboard.csv`` holds).
SWEEP_KEYS = ("sweep_mode", "sweep_runs", "sweep_score_mean", "sweep_score_low",
              "sweep_score_high", *(f"sweep_{c}" for c in CRITERIA))  # fmt: skip


def is_sweep_board(aggregates: Sequence[Mapping[str, Any]]) -> bool:
    """Whether any aggregate carries the sweep track's score."""
    return any("sweep_score_mean" in a for a in aggregates)


def _interval(values: Sequence[float]) -> tuple[float | None, float | None]:
    """The 95 % t interval of the mean of ``values`` (None below the minimum of seeds),
    cut to [0, 1], the range of a sweep score (a t interval of three seeds far apart
    reaches beyond it)."""
    if len(values) < MIN_SEEDS_FOR_INTERVAL:
        return None, None
    mean = float(np.mean(values))
    half = t_quantile_975(len(values) - 1) * float(np.std(values, ddof=1)) / math.sqrt(
        len(values))  # fmt: skip
    return max(mean - half, 0.0), min(mean + half, 1.0)


def figure_label(label: str) -> str:
    """An entry's name in the figures' legends: its settings' JSON objects shortened to
    ``{…}`` (``ga[population=20,robust={…}]``), so that the legend leaves room for the
    axes (unless two entries would then share a name); the tables keep the full name."""
    return re.sub(r"\{.*\}", "{…}", label)


def figure_labels(labels: Iterable[str]) -> dict[str, str]:
    """Each entry's name in a legend: its :func:`figure_label`, or every full name when two
    would then share one (two settings alike but for an object)."""
    short = {label: figure_label(label) for label in labels}
    return short if len(set(short.values())) == len(short) else {label: label for label in short}


def _fields(group: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    sweeps = [r["sweep"] for r in group]
    scores = [s["score"] for s in sweeps]
    low, high = _interval(scores)
    out = {
        "sweep_mode": sweeps[0]["mode"],
        "sweep_runs": len(sweeps),
        "sweep_score_mean": float(np.mean(scores)),
        "sweep_score_low": low,
        "sweep_score_high": high,
        # seed -> score, for the ranking's interval over the seeds (a submission: None)
        "sweep_seed_scores": {str(r["seed"]): r["sweep"]["score"] for r in group},
    }
    for name in CRITERIA:
        mine = [s["scores"][name] for s in sweeps if name in s["scores"]]
        out[f"sweep_{name}"] = float(np.mean(mine)) if len(mine) == len(sweeps) else None
    return out


def add_sweep_fields(aggregates: list[dict[str, Any]], rows: Sequence[Mapping[str, Any]]) -> None:
    """Add the sweep fields to each aggregate whose rows all hold a sweep, and rank each
    entry's aggregates by the sweep score, highest first (ties share their places;
    aggregates without a sweep take the last places), in place (module docstring)."""
    labels = entry_labels(rows)
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for label, row in zip(labels, rows, strict=True):
        groups.setdefault((label, row["scenario"]), []).append(row)
    for a in aggregates:
        group = groups.get((a["solver"], a["scenario"]), [])
        if group and all("sweep" in r for r in group):
            a.update(_fields(group))
    if not is_sweep_board(aggregates):
        return
    for scenario_id in dict.fromkeys(a["scenario"] for a in aggregates):
        here = [a for a in aggregates if a["scenario"] == scenario_id]
        # rounded: a mean over three seeds and one seed's score tie only to the last bits
        keys = [-round(a.get("sweep_score_mean", -math.inf), 12) for a in here]
        for a, place in zip(here, average_ranks(keys), strict=True):
            a["rank"] = place
    order = {s: i for i, s in enumerate(dict.fromkeys(a["scenario"] for a in aggregates))}
    aggregates.sort(key=lambda a: (order[a["scenario"]], a["rank"], a["solver"]))


def sweep_ranking(ranking: Sequence[dict[str, Any]], aggregates: Sequence[Mapping[str, Any]]):
    """Add to each ranking row (in place) ``sweep_score_mean`` (its mean over the entries
    with a sweep), ``sweep_score_low`` / ``_high`` (the 95 % t interval over the seeds that
    ran every one of those entries, each seed's mean over them) and ``sweep_<criterion>``."""
    for row in ranking:
        mine = [a for a in aggregates if a["solver"] == row["solver"] and "sweep_score_mean" in a]
        if not mine:
            continue
        row["sweep_score_mean"] = float(np.mean([a["sweep_score_mean"] for a in mine]))
        seeds = set.intersection(*(set(a["sweep_seed_scores"]) for a in mine))
        per_seed = [float(np.mean([a["sweep_seed_scores"][s] for a in mine])) for s in seeds]
        row["sweep_score_low"], row["sweep_score_high"] = _interval(per_seed)
        for name in CRITERIA:
            values = [a[f"sweep_{name}"] for a in mine if a.get(f"sweep_{name}") is not None]
            row[f"sweep_{name}"] = float(np.mean(values)) if values else None


def _pooled(rows: Sequence[Mapping[str, Any]]) -> SweepResult:
    """One solver's rows on one entry as one :class:`SweepResult` for the figures: each
    (group, level) holds the seeds' successes as runs (the figures read the successes
    only; the outcomes and final errors, which a row does not store, are left at zero)."""
    first = rows[0]["sweep"]
    criteria = {}
    for name, c in first["criteria"].items():
        counts = np.sum([r["sweep"]["criteria"][name]["successes"] for r in rows], axis=0)
        total = c["repeats"] * len(rows)
        success = np.arange(total)[None, None, :] < np.asarray(counts)[:, :, None]
        criteria[name] = CriterionResult(
            name=name, levels=np.asarray(c["levels"]), groups=tuple(c["groups"]),
            success=success, outcome=np.zeros(success.shape, dtype=np.int8),
            final_error=np.zeros(success.shape),
        )  # fmt: skip
    return SweepResult(rows[0]["scenario"], first["mode"], first["seed"], criteria, math.nan)


def write_sweep_track_figures(
    rows: Sequence[Mapping[str, Any]], out: Path, palette: Mapping[str, str] | None = None
) -> dict[str, list[Path]]:
    """The sweep command's figures of every entry with sweeps, in ``out/sweep-<entry>/``:
    entry id -> the PNGs ({} without matplotlib)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return {}
    from ua_env.viz.sweep_figures import write_sweep_figures

    labels = entry_labels(rows)
    by_entry: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
    for label, row in zip(labels, rows, strict=True):
        if "sweep" in row:
            by_entry.setdefault(row["scenario"], {}).setdefault(label, []).append(row)
    written = {}
    for scenario_id, solvers in by_entry.items():
        folder = out / f"sweep-{safe_file_name(scenario_id)}"
        folder.mkdir(parents=True, exist_ok=True)
        short = figure_labels(solvers)
        results = {short[label]: _pooled(group) for label, group in sorted(solvers.items())}
        colours = {short[label]: c for label, c in (palette or {}).items() if label in short}
        written[scenario_id] = write_sweep_figures(results, folder, colours)
    return written


def sweep_markdown(
    aggregates: Sequence[Mapping[str, Any]],
    figures: Mapping[str, Sequence[Path]],
    out: Path,
    table,
) -> str:
    """The section ``## Robustness sweep track`` of ``leaderboard.md``: per entry the
    solver x criterion table (``table(rows)``: the Markdown lines of
    :data:`~optimizers.benchmark.leaderboard.columns.SWEEP_TABLE`) and its figures."""
    lines = ["## Robustness sweep track", "", SWEEP_NOTE]
    for scenario_id in dict.fromkeys(a["scenario"] for a in aggregates):
        here = [a for a in aggregates if a["scenario"] == scenario_id and "sweep_score_mean" in a]
        if not here:
            continue
        lines += ["", f"### Sweep: {scenario_id}", "", *table(here)]
        paths = figures.get(scenario_id, ())
        if paths:
            names = ", ".join(f"`{p.relative_to(out).as_posix()}`" for p in paths)
            lines += ["", f"Figures: {names}."]
    return "\n".join(lines) + "\n"


def sweep_sentence(ranking: Sequence[Mapping[str, Any]]) -> str:
    """Who leads a sweep board, from the data: the first two of the ranking (by the mean
    rank of the sweep score over the entries) with their mean ranks and sweep scores."""
    def said(row: Mapping[str, Any]) -> str:
        score = row.get("sweep_score_mean")
        if score is None:
            return f"mean rank {row['mean_rank']:.2f}, no sweep"
        low = row.get("sweep_score_low")
        ci = "CI undefined" if low is None else f"{low:.3f} .. {row['sweep_score_high']:.3f}"
        return f"mean rank {row['mean_rank']:.2f}, sweep score {score:.3f} ({ci})"

    if not ranking:
        return "No results yet."
    first = ranking[0]
    if len(ranking) < 2:
        return f"By the sweep score only {first['solver']} is on the board ({said(first)})."
    second = ranking[1]
    verb = "shares the first place with" if first["mean_rank"] == second["mean_rank"] else (
        "ranks ahead of")  # fmt: skip
    return (f"By the sweep score {first['solver']} ({said(first)}) {verb} "
            f"{second['solver']} ({said(second)}).")
