"""Figures of rollouts and of optimiser runs, written as PNG files.

Four functions, each of which draws one figure, saves it and returns the path written:

* :func:`plot_joint_angles` -- the joint angles q_i(t) against their goals, the PSC that
  was active in every switching interval, and the actuated torques (the paper's Fig. 5
  and 7);
* :func:`plot_motion_diagram` -- a stroboscopic picture of the arm moving past the
  obstacles, with the tip's path, the dangerous zones and the closest approach (the
  paper's Fig. 6 and 8);
* :func:`plot_comparison` -- the joint angles of several rollouts on one figure, one panel
  per joint (for example the VSDM against the CTM, Fig. 5 against Fig. 7);
* :func:`plot_convergence` -- the best score an optimiser has found against the number of
  rollouts it has spent.

Typical use::

    from ua_env import simulate
    from ua_env.viz.plotting import plot_joint_angles, plot_motion_diagram

    result = simulate("paper", sequence)
    plot_joint_angles(result, "angles.png", reference={"paper, Fig. 5": (1.042, 1.022, 1.025)})
    plot_motion_diagram(result, "motion.png")

The figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas,
never through :mod:`matplotlib.pyplot`: nothing opens a window, nothing needs a display,
nothing is left in pyplot's list of open figures, and the caller's matplotlib backend is
left alone. matplotlib is an optional dependency (``pip install "ua-env[ga]"``), imported
when a function is first called; importing this module costs nothing.

Conventions follow the rest of ua-env: joints are numbered from 0 at the base (the paper's
passive joint 3 is ``q_2`` here), PSCs are numbered as in the sequences (0-based, in the
lexicographic order of :func:`ua_env.physics.model.psc_subsets`), angles are in radians, lengths in
metres, times in seconds.

The figures share :mod:`~ua_env.viz.figure_common`; :func:`plot_joint_angles` and
:func:`plot_comparison` live in :mod:`~ua_env.viz.joint_angles`, :func:`plot_motion_diagram`
in :mod:`~ua_env.viz.motion_diagram`; this module is their documented import path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ua_env.viz.figure_common import DPI, _new_figure, _save
from ua_env.viz.joint_angles import plot_comparison, plot_joint_angles
from ua_env.viz.motion_diagram import plot_motion_diagram

__all__ = ["plot_comparison", "plot_convergence", "plot_joint_angles", "plot_motion_diagram"]


# --------------------------------------------------------------------------------------
# Optimiser convergence
# --------------------------------------------------------------------------------------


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
    figure = _new_figure((7.5, 4.6))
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
    if "mean" in columns:
        ax.plot(
            evaluations,
            columns["mean"],
            color="#d35400",
            lw=1.2,
            ls="--",
            label="population mean",
            zorder=2,
        )
    if "median" in columns:
        ax.plot(
            evaluations,
            columns["median"],
            color="#27ae60",
            lw=1.2,
            ls=":",
            label="population median",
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
    return _save(figure, path, dpi)
