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
from ua_env.viz.figure_common import literal_text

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
            # Each curve ends where its own jobs stopped (the last effort of any of its
            # seeds: a job a wall-time limit stopped after 300 of its 5 000 evaluations
            # ends at 300), not at the panel's largest effort.
            by_scenario[scenario_id] = {label: _curve(r, max(x[-1] for x, _ in r))
                                        for label, r in runs.items()}  # fmt: skip
        data[axis] = by_scenario
    return data


#: The smallest gap to the best known drawn on the log axis: a curve at or below the best
#: known sits on this line, the reference line "best known E reached".
GAP_FLOOR = 1e-3


def _gap(values: Sequence[float], best: float) -> np.ndarray:
    return np.maximum(np.asarray(values, dtype=float) / best - 1.0, GAP_FLOOR)


def write_figures(
    curves: Mapping[str, Any],
    out: Path,
    *,
    palette: Mapping[str, str] | None = None,
    best_known: Mapping[str, float | None] | None = None,
    names: Mapping[str, str] | None = None,
) -> dict[str, Path]:
    """``anytime-evaluations.png`` and ``anytime-time.png`` in ``out`` (only those with
    data): one panel per scenario, the median as a line, the interquartile range shaded,
    each curve ending where its jobs stopped (a bar marks the end).

    With ``best_known`` (E per scenario) the y axis is the **gap to the best known**,
    score / best known − 1, on a log scale (the few-percent gaps between good solvers are
    decades apart there; a failure's penalty is far above), clipped at :data:`GAP_FLOOR`,
    where a dashed reference line marks the best known; without it, the score itself.
    ``palette``: the board's colour per entry; ``names``: an entry's name in the legend where
    it differs from its key (as in :func:`optimizers.benchmark.rliable_stats.write_figures`).
    A panel whose curves have one seed says so.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import NullFormatter

    entries = sorted({e for axis in AXES for s in curves[axis].values() for e in s})
    if palette is None:
        from optimizers.benchmark.palette import board_palette

        palette = board_palette(entries)
    colours = dict(palette)
    best_known = best_known or {}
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
            best = best_known.get(scenario_id)
            panel = curves[axis][scenario_id]
            for entry, curve in panel.items():
                x = np.asarray(curve["x"])
                if best:
                    median, low, high = (_gap(curve[k], best) for k in ("median", "low", "high"))
                else:
                    median, low, high = curve["median"], curve["low"], curve["high"]
                if len(x) == 1:  # one point: a marker, no line
                    ax.plot(x, median, color=colours[entry], marker="o", ms=6, ls="none")
                    continue
                ax.plot(x, median, color=colours[entry], lw=1.6, label=literal_text(entry),
                        drawstyle="steps-post", marker="o", markevery=[0], ms=4)  # fmt: skip
                ax.plot(x[-1:], median[-1:], color=colours[entry], marker="|", ms=10, mew=2)
                if curve["runs"] > 1:
                    ax.fill_between(x, low, high, color=colours[entry], alpha=0.2,
                                    step="post", linewidth=0)  # fmt: skip
            seeds = {c["runs"] for c in panel.values()}
            title = literal_text(scenario_id) + (" (1 seed: no spread)" if seeds == {1} else "")
            ax.set_title(title, fontsize="medium")
            ax.set_xscale("log")
            ax.margins(x=0.04, y=0.08)
            if best:
                ax.set_yscale("log")
                ax.axhline(GAP_FLOOR, color="k", lw=0.9, ls="--", zorder=0)
                ax.annotate("best known", (0.99, GAP_FLOOR), xycoords=("axes fraction", "data"),
                            ha="right", va="bottom", fontsize="x-small")  # fmt: skip
            elif all(min(c["low"]) > 0 for c in panel.values()):
                ax.set_yscale("log")
            ax.grid(True, which="major", alpha=0.3)
            for axis_ in (ax.xaxis, ax.yaxis):  # log axes label their minor ticks, unreadably
                axis_.set_minor_formatter(NullFormatter())
            ax.tick_params(labelsize="small")
        handles = [Line2D([], [], color=colours[e], lw=1.6, label=(names or {}).get(e, e))
                   for e in entries]  # fmt: skip
        figure.legend(handles=handles, loc="outside right center", fontsize="small")
        figure.supxlabel(LABELS[axis], fontsize="medium")
        figure.supylabel("gap to best known E (best score / best known − 1)"
                         if best_known else "best score so far (E once completed)",
                         fontsize="medium")  # fmt: skip
        figure.suptitle(f"Anytime curves: median and interquartile range over seeds, "
                        f"against {LABELS[axis]}")  # fmt: skip
        paths[axis] = save_report_png(figure, out / FIGURES[axis])
    return paths
