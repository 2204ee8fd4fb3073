"""Figures of solver runs, written as PNG files (atomically, :mod:`ua_env.io.atomic`):

* :func:`plot_convergence` -- the best score a solver has found against the rollouts it has
  spent (``convergence.png`` of ``ua-train-ga``);
* :func:`plot_eval_curve` -- the periodic evaluations of a PPO training run
  (``eval_curve.png`` of ``ua-train-ppo``).

The figures of a rollout (joint angles, motion diagram) are :mod:`ua_env.viz.plotting`'s.
As there, figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas,
never through :mod:`matplotlib.pyplot`, and matplotlib is imported only when a function is
called.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ua_env.viz.figure_common import DPI, new_figure, save_png

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

__all__ = ["plot_convergence", "plot_eval_curve"]


def _history_columns(history: Any) -> dict[str, np.ndarray]:
    """``history`` as columns: "evaluations", "best" and, if given, "mean" and "median"."""
    rows = list(history)
    if not rows:
        raise ValueError("plot_convergence needs a non-empty history")
    if all(isinstance(row, Mapping) for row in rows):
        for j, row in enumerate(rows):
            missing = [key for key in ("evaluations", "best") if key not in row]
            if missing:
                raise ValueError(
                    f"history[{j}] lacks the key(s) {missing}; rows need 'evaluations' and "
                    f"'best' (and may have 'mean', 'median'), got keys {sorted(row)}"
                )
        keys = ["evaluations", "best"]
        keys += [k for k in ("mean", "median") if all(row.get(k) not in (None, "") for row in rows)]
        try:
            return {key: np.array([float(row[key]) for row in rows]) for key in keys}
        except (TypeError, ValueError) as exc:
            raise ValueError(f"history rows must hold numbers: {exc}") from None
    try:
        pairs = np.array(rows, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            "history must be a list of dict rows ('evaluations', 'best', ...) or of "
            "(evaluations, best_score) pairs"
        ) from None
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise ValueError(
            f"history given as pairs must have shape (k, 2): (evaluations, best_score), "
            f"got {pairs.shape}"
        )
    return {"evaluations": pairs[:, 0], "best": pairs[:, 1]}


def plot_convergence(
    history: Sequence[Mapping[str, float]] | Sequence[tuple[float, float]],
    path: str | Path,
    *,
    title: str | None = None,
    log: bool = True,
    dpi: float = DPI,
) -> Path:
    """Draw an optimiser's progress: best score against the number of rollouts spent.

    Args:
        history: either a list of dict rows with the keys ``"evaluations"`` (rollouts so
            far) and ``"best"`` (the best score, so far or of the current population),
            optionally ``"mean"`` and ``"median"`` (of the current population; drawn when
            every row has them), other keys ignored -- the GA's logbook rows, or the rows of
            its ``logbook.csv`` read with :class:`csv.DictReader` (values are converted with
            ``float``); or a sequence of ``(evaluations, best_score)`` pairs, such as a
            solver result's ``history`` (a (k, 2) array will do).
        path: where to write the PNG; missing parent folders are created.
        title: the figure title; by default "convergence".
        log: a logarithmic score axis (the default; scores of failed rollouts are many
            orders of magnitude above those of completed ones). Falls back to a linear
            axis if some score is not positive.
        dpi: resolution of the PNG.

    Returns:
        The path written, as a :class:`~pathlib.Path`.

    Raises:
        ImportError: matplotlib is not installed.
        ValueError: ``history`` is empty or in neither form.
    """
    columns = _history_columns(history)
    evaluations, best = columns["evaluations"], columns["best"]
    figure = new_figure((7.5, 4.6))
    ax = figure.add_subplot()
    ax.plot(
        evaluations,
        best,
        color="#1f3a93",
        lw=2.0,
        drawstyle="steps-post",
        label=f"best (last: {best[-1]:.4g})",
        zorder=3,
    )
    ax.plot(evaluations[-1], best[-1], "o", color="#1f3a93", ms=5, zorder=4)
    for key, colour, style in (("mean", "#d35400", "--"), ("median", "#27ae60", ":")):
        if key in columns:
            ax.plot(
                evaluations,
                columns[key],
                color=colour,
                lw=1.2,
                ls=style,
                label=f"population {key}",
                zorder=2,
            )
    values = np.concatenate([columns[k] for k in ("best", "mean", "median") if k in columns])
    if log and np.all(values[np.isfinite(values)] > 0.0):
        ax.set_yscale("log")
    ax.set_xlabel("evaluations (rollouts)")
    ax.set_ylabel("score (energy E, penalised)")
    ax.grid(True, which="major", color="#e4e4e4", lw=0.7)
    ax.grid(True, which="minor", color="#f2f2f2", lw=0.5)
    ax.legend(loc="upper right", fontsize=9, frameon=True, framealpha=0.9)
    ax.set_title(title if title is not None else "convergence", fontsize=11)
    return save_png(figure, path, dpi=dpi)


def plot_eval_curve(rows: list[dict], path: Path, *, title: str = "") -> Path:
    """Score of the deterministic policy (and success rate, if it varies) against steps.

    One legend for both axes, below the plot, where it covers no line.
    """
    return save_png(eval_curve_figure(rows, title=title), path)


def eval_curve_figure(rows: list[dict], *, title: str = "") -> Figure:
    """The figure :func:`plot_eval_curve` writes, not yet saved."""
    figure = new_figure((7, 4.4), dpi=DPI, layout="constrained")
    axes = figure.add_subplot(1, 1, 1)
    steps = [r["timesteps"] for r in rows]
    axes.plot(steps, [r["mean_score"] for r in rows], marker="o", ms=3, label="evaluation")
    axes.plot(steps, [r["best_score"] for r in rows], ls="--", label="best so far")
    scores = [v for r in rows for v in (r["mean_score"], r["best_score"])
              if v is not None and math.isfinite(v) and v > 0]  # fmt: skip
    # A log axis only over more than a decade: over a narrow range (one evaluation) it
    # labels its minor ticks with the same number, over and over.
    if scores and max(scores) / min(scores) > 10:
        axes.set_yscale("log")
    else:
        axes.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    axes.margins(x=0.05, y=0.1)
    if len(rows) == 1:
        axes.annotate("one evaluation so far: no curve yet", (0.5, 0.5),
                      xycoords="axes fraction", ha="center", va="bottom", color="0.4")  # fmt: skip
    axes.set_xlabel("training env steps (switching intervals)")
    axes.set_ylabel("mean penalised score (E if completed)")
    axes.grid(True, which="both", alpha=0.3)
    handles, labels = axes.get_legend_handles_labels()
    rates = [r["success_rate"] for r in rows if not math.isnan(r["success_rate"])]
    if rates:
        twin = axes.twinx()
        twin.plot(
            steps,
            [r["success_rate"] for r in rows],
            color="tab:green",
            alpha=0.6,
            label="success rate (right axis)",
        )
        twin.set_ylabel("success rate")
        twin.set_ylim(-0.05, 1.05)
        more_handles, more_labels = twin.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    figure.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)
    axes.set_title(title or "PPO evaluations")
    return figure
