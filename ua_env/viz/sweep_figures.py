"""Figures of :func:`ua_env.robustness_sweep` (docs/robustness.md, "The robustness sweep"):
one per criterion, the success rate against the level with one line per plan, and a
summary bar chart of the scores per criterion and overall.

``results`` maps a label (a plan's or a solver's name) to its
:class:`~ua_env.rollouts.robustness_sweep.SweepResult`; ``palette`` (label -> colour) keeps
a board's colours, by default matplotlib's ``tab10`` in the labels' order. The legend
stands to the right of the axes, outside them: a board's eight entrants with labels such as
``ga[population=20,robust={...}]: 0.72`` would otherwise cover bars and lines near 1. Drawn
without pyplot (:mod:`ua_env.viz.figure_common`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ua_env.rollouts.robustness_sweep import CRITERIA, SweepResult
from ua_env.viz.figure_common import TEXT, literal_text, new_figure, save_png

__all__ = ["plot_criterion", "plot_summary", "write_sweep_figures"]

_TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
          "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
_MARKERS = "osD^vP*Xph<>"
_TITLES = {
    "model": "model parameters, each alone",
    "velocity_noise": "velocity measurement noise",
    "torque_noise": "torque noise",
    "torque_response": "torque step response",
    "delay": "measurement delay",
    "perturbation": "perturbations (torque pulses)",
}
#: How a level is shown on the x axis: (scale, axis label).
_AXES = {
    "model": (1.0, "factor on the varied parameter (true arm / nominal)"),
    "velocity_noise": (1.0, "std of the measured rates' noise [rad/s]"),
    "torque_noise": (1.0, "std of each motor's torque error [N m]"),
    "torque_response": (1.0, "response factor k (1: none, < 1 lags, > 1 overshoots)"),
    "delay": (1e3, "delay [ms]"),
    "perturbation": (1.0, "pulse amplitude [N m] (one per joint, 50 ms)"),
}


def _colours(labels, palette: Mapping[str, str] | None) -> dict[str, str]:
    palette = dict(palette or {})
    free = iter(c for c in _TAB10 * 2 if c not in palette.values())
    return {label: palette.get(label) or next(free) for label in labels}


def plot_criterion(results: Mapping[str, SweepResult], criterion: str, path: str | Path,
                   palette: Mapping[str, str] | None = None) -> Path:  # fmt: skip
    """``path`` (a PNG): the success rate of every plan against the levels of
    ``criterion``, with the pass line at one half; the legend gives each plan's score."""
    return save_png(_criterion_figure(results, criterion, palette), path)


def _legend_outside(figure) -> None:
    """The figure's legend right of its axes, centred on them below the title (constrained
    layout makes room for it)."""
    figure.legend(fontsize="small", loc="outside right center")


def _criterion_figure(results: Mapping[str, SweepResult], criterion: str,
                      palette: Mapping[str, str] | None):  # fmt: skip
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}: choose from {', '.join(CRITERIA)}")
    ran = {label: r.criteria[criterion] for label, r in results.items()
           if criterion in r.criteria}  # fmt: skip
    if not ran:
        raise ValueError(f"no result holds criterion {criterion!r}")
    colours = _colours(list(ran), palette)
    scale, xlabel = _AXES[criterion]
    figure = new_figure((9.6, 4.2))
    ax = figure.add_subplot()
    span = max(float(np.ptp(c.levels)) for c in ran.values()) * scale or 1.0
    for k, (label, c) in enumerate(ran.items()):
        offset = (k - (len(ran) - 1) / 2) * 0.006 * span  # equal lines stay visible
        ax.plot(c.levels * scale + offset, c.success_rate, color=colours[label],
                marker=_MARKERS[k % len(_MARKERS)], ms=5,
                label=f"{literal_text(label)}: score {c.score:.2f}")  # fmt: skip
    first = next(iter(ran.values()))
    if criterion == "model":  # every (parameter, factor) case is passed or not on its own
        how = f"the share of the {len(first.groups)} parameters whose run reaches the goal"
    else:
        ax.axhline(0.5, color=TEXT, linestyle=":", linewidth=1)
        how = (f"{first.repeats} run{'s' if first.repeats > 1 else ''} per level, "
               "passed above the dotted line")  # fmt: skip
    ax.set_ylim(-0.04, 1.06)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (goal reached, no failure)")
    ax.set_title(f"{_TITLES[criterion]}: {how}", fontsize="medium")
    scenario = literal_text(_first(results).scenario)
    figure.suptitle(f"Robustness sweep on {scenario} (physical plant)")
    ax.grid(True, alpha=0.3)
    _legend_outside(figure)
    return figure


def _first(results: Mapping[str, SweepResult]) -> SweepResult:
    return next(iter(results.values()))


def plot_summary(results: Mapping[str, SweepResult], path: str | Path,
                 palette: Mapping[str, str] | None = None) -> Path:  # fmt: skip
    """``path`` (a PNG): one group of bars per criterion and one for the overall score,
    one bar per plan."""
    return save_png(_summary_figure(results, palette), path)


def _summary_figure(results: Mapping[str, SweepResult], palette: Mapping[str, str] | None):
    if not results:
        raise ValueError("no sweep results to plot")
    colours = _colours(list(results), palette)
    names = [c for c in CRITERIA if any(c in r.criteria for r in results.values())]
    groups = [*names, "overall"]
    figure = new_figure((11.0, 4.2))
    ax = figure.add_subplot()
    width = 0.8 / len(results)
    for k, (label, r) in enumerate(results.items()):
        scores = [r.criteria[c].score if c in r.criteria else np.nan for c in names]
        x = np.arange(len(groups)) - 0.4 + (k + 0.5) * width
        ax.bar(x, [*scores, r.score], width=width, color=colours[label],
               label=f"{literal_text(label)}: {r.score:.2f}")  # fmt: skip
    ax.set_xticks(np.arange(len(groups)), [g.replace("_", "\n") for g in groups])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("score (fraction of levels passed)")
    ax.grid(True, axis="y", alpha=0.3)
    _legend_outside(figure)
    scenario = literal_text(_first(results).scenario)
    figure.suptitle(f"Robustness sweep on {scenario} (physical plant): score per criterion")
    return figure


def write_sweep_figures(results: Mapping[str, SweepResult], out: str | Path,
                        palette: Mapping[str, str] | None = None) -> list[Path]:  # fmt: skip
    """``sweep-<criterion>.png`` for every criterion run and ``sweep-summary.png`` in the
    folder ``out``; returns their paths."""
    out = Path(out)
    names = [c for c in CRITERIA if any(c in r.criteria for r in results.values())]
    paths = [plot_criterion(results, c, out / f"sweep-{c}.png", palette) for c in names]
    return [*paths, plot_summary(results, out / "sweep-summary.png", palette)]
