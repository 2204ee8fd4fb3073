"""Anytime curves: how good a solver's best sequence is after a given effort.

Every leaderboard row of a run stores the solve's history
(:func:`optimizers.benchmark.leaderboard.run_job`):
``[[evaluations, best score, seconds], ...]``, the entries of the solve's history where
the best improved and its last entry (:func:`improvements`), ``seconds`` counted from the
start of the solve. This module turns those
histories into curves of the **best score so far** (the penalised score of
:mod:`ua_env.physics.outcome`: the energy E once a completed rollout has been found, far
higher before) against

* **evaluations** (rollouts spent: the budget's unit, independent of the machine), and
* **wall time** [s] (what a user waits; it depends on the machine and its load).

For each leaderboard entry and scenario the seeds' step functions (a run's best holds
from one entry to the next, and after its last entry until the end of the axis) are
sampled on a common grid, geometric from the first point where *every* seed has an entry
to the largest effort of any run on that scenario (of any entry), and summarised by the
**median** over the seeds and the **interquartile range** (25th to 75th percentile,
NumPy's linear interpolation; with two seeds that is the middle half of the segment
between them). Rows without a history
(written before histories were stored, or submissions) give no curve; entries whose time
is missing (the part of a run resumed from a checkpoint) are left out of the time curve.

:func:`anytime_curves` returns the data (it goes into ``leaderboard.json``);
:func:`write_figures` draws ``anytime-evaluations.png`` and ``anytime-time.png``, one panel
per scenario, a line and band per entry, on a logarithmic score axis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.benchmark.rliable_stats import save_report_png

__all__ = ["AXES", "FIGURES", "anytime_curves", "improvements", "step_values", "write_figures"]

#: The two effort axes: the name used in the JSON and the index of its column in a history.
AXES = {"evaluations": 0, "seconds": 2}
FIGURES = {"evaluations": "anytime-evaluations.png", "seconds": "anytime-time.png"}
LABELS = {"evaluations": "evaluations (rollouts)", "seconds": "wall time [s]"}
GRID_POINTS = 60


def improvements(history: Sequence[Sequence[Any]]) -> list[list[Any]]:
    """The entries of ``history`` where the best score improved, and the last entry.

    What a leaderboard row stores: the best is constant between two improvements, so the
    curves along either axis are the same from these entries as from all of them, and a
    row of a solver that evaluates thousands of batches stays small.
    """
    kept: list[list[Any]] = []
    for i, entry in enumerate(history):
        if not kept or entry[1] < kept[-1][1] or i == len(history) - 1:
            kept.append(list(entry))
    return kept


def step_values(points: Sequence[float], values: Sequence[float], grid: np.ndarray) -> np.ndarray:
    """A step function sampled on ``grid``: at x, the value of the last point <= x (NaN
    before the first point). ``points`` must be non-decreasing."""
    index = np.searchsorted(np.asarray(points, dtype=float), grid, side="right") - 1
    out = np.asarray(values, dtype=float)[np.clip(index, 0, None)]
    out[index < 0] = np.nan
    return out


def _grid(starts: Sequence[float], ends: Sequence[float]) -> np.ndarray:
    """Geometric from the latest first point to the largest last one (linear if either
    is not positive)."""
    lo, hi = max(starts), max(ends)
    if hi <= lo:
        return np.array([lo])
    if lo > 0:
        return np.geomspace(lo, hi, GRID_POINTS)
    return np.linspace(lo, hi, GRID_POINTS)


def _runs(histories: Sequence[Sequence[Sequence[Any]]], column: int) -> list[tuple[list, list]]:
    """Each history as (efforts, best scores), without entries lacking that effort."""
    runs = []
    for history in histories:
        entries = [e for e in history if e[column] is not None and math.isfinite(e[column])]
        if entries:
            runs.append(([float(e[column]) for e in entries], [float(e[1]) for e in entries]))
    return runs


def _curve(runs: Sequence[tuple[list, list]], end: float) -> dict[str, Any]:
    """Median and interquartile range over the runs' step functions, up to ``end``."""
    grid = _grid([x[0] for x, _ in runs], [end])
    samples = np.vstack([step_values(x, y, grid) for x, y in runs])
    low, median, high = np.percentile(samples, [25, 50, 75], axis=0)
    return {
        "x": grid.tolist(),
        "median": median.tolist(),
        "low": low.tolist(),
        "high": high.tolist(),
        "runs": len(runs),
    }


def anytime_curves(
    rows: Sequence[Mapping[str, Any]], labels: Sequence[str], scenario_ids: Sequence[str]
) -> dict[str, Any]:
    """The curves of every entry on every scenario, JSON-ready.

    ``labels[i]`` is the leaderboard entry of ``rows[i]``. Returns ``{"interval":
    "interquartile range (25th-75th percentile) over seeds", "evaluations": {scenario:
    {entry: curve}}, "seconds": {...}}`` where a curve is ``{"x", "median", "low",
    "high", "runs"}`` (lists of equal length; ``runs``: the seeds with a history).
    Scenarios and entries without any history are absent.
    """
    groups: dict[tuple[str, str], list[Any]] = {}
    for label, row in zip(labels, rows, strict=True):
        if row.get("history"):
            groups.setdefault((row["scenario"], label), []).append(row["history"])
    data: dict[str, Any] = {"interval": "interquartile range (25th-75th percentile) over seeds"}
    for axis, column in AXES.items():
        by_scenario: dict[str, dict[str, Any]] = {}
        for scenario_id in scenario_ids:
            runs = {
                label: _runs(histories, column)
                for (s, label), histories in sorted(groups.items())
                if s == scenario_id
            }
            runs = {label: r for label, r in runs.items() if r}
            if not runs:
                continue
            # Every curve of a panel runs to the panel's largest effort: a run that stopped
            # early (a solver that spent less than its budget) keeps its best to the end.
            end = max(x[-1] for r in runs.values() for x, _ in r)
            by_scenario[scenario_id] = {label: _curve(r, end) for label, r in runs.items()}
        data[axis] = by_scenario
    return data


def write_figures(curves: Mapping[str, Any], out: Path) -> dict[str, Path]:
    """``anytime-evaluations.png`` and ``anytime-time.png`` in ``out`` (only those with
    data): one panel per scenario, the median as a line, the interquartile range shaded."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import NullFormatter

    entries = sorted({e for axis in AXES for s in curves[axis].values() for e in s})
    cycle = ["#0173b2", "#de8f05", "#029e73", "#d55e00", "#cc78bc", "#ca9161", "#fbafe4",
             "#949494", "#ece133", "#56b4e9"]  # fmt: skip  (seaborn's colorblind palette)
    colours = {e: cycle[i % len(cycle)] for i, e in enumerate(entries)}
    paths = {}
    for axis in AXES:
        scenarios = list(curves[axis])
        if not scenarios:
            continue
        ncols = min(3, len(scenarios))
        nrows = math.ceil(len(scenarios) / ncols)
        figure = Figure(figsize=(4.2 * ncols, 3.0 * nrows + 0.6), layout="constrained")
        FigureCanvasAgg(figure)
        for i, scenario_id in enumerate(scenarios):
            ax = figure.add_subplot(nrows, ncols, i + 1)
            for entry, curve in curves[axis][scenario_id].items():
                x = np.asarray(curve["x"])
                ax.plot(x, curve["median"], color=colours[entry], lw=1.6, label=entry,
                        drawstyle="steps-post", marker="o", markevery=[0], ms=4)  # fmt: skip
                ax.fill_between(x, curve["low"], curve["high"], color=colours[entry],
                                alpha=0.2, step="post", linewidth=0)  # fmt: skip
            ax.set_title(scenario_id, fontsize="medium")
            ax.set_xscale("log")
            if all(min(c["low"]) > 0 for c in curves[axis][scenario_id].values()):
                ax.set_yscale("log")
            ax.grid(True, which="major", alpha=0.3)
            for axis_ in (ax.xaxis, ax.yaxis):  # log axes label their minor ticks, unreadably
                axis_.set_minor_formatter(NullFormatter())
            ax.tick_params(labelsize="small")
        handles = [Line2D([], [], color=colours[e], lw=1.6, label=e) for e in entries]
        figure.legend(handles=handles, loc="outside right center", fontsize="small")
        figure.supxlabel(LABELS[axis], fontsize="medium")
        figure.supylabel("best score so far (E once completed)", fontsize="medium")
        figure.suptitle(f"Anytime curves: median and interquartile range over seeds, "
                        f"against {LABELS[axis]}")  # fmt: skip
        paths[axis] = save_report_png(figure, out / FIGURES[axis])
    return paths
