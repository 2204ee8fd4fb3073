"""The robustness track's part of a leaderboard (``--suite ua-robust-v1``,
docs/robustness.md): the summary per solver, plant and uncertainty level, its Markdown
section and the figure ``leaderboard-robust.png``.

The aggregates of a robustness suite carry the ``robust_*`` fields of
:func:`optimizers.benchmark.leaderboard.stats.robust_fields`, one per solver and entry. The summary
pools them over the entry's scenarios: for each solver, plant and level (so each scenario
counts once per level, and the levels are never summed), the successes over
all held-out rollouts of all its plans there, with the 95 % Wilson interval, the mean E of
the completed rollouts and the mean CVaR-90 of the penalised score over the scenarios.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ua_env.io.atomic import atomic_write
from ua_env.rollouts.robustness import wilson_interval
from ua_env.viz.figure_common import literal_text, plain_unparsable_math

__all__ = ["FIGURE", "is_robust_board", "robust_markdown", "robust_summary", "write_figure"]

FIGURE = "leaderboard-robust.png"


def is_robust_board(aggregates: Sequence[Mapping[str, Any]]) -> bool:
    """Whether any aggregate carries the robustness track's figures."""
    return any("robust_trials" in a for a in aggregates)


def robust_summary(aggregates: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (solver, plant, level), pooled over the scenarios (module docstring);
    sorted by solver, plant, level."""
    groups: dict[tuple[str, str, float], list[Mapping[str, Any]]] = {}
    for a in aggregates:
        if "robust_trials" in a:
            key = (a["solver"], a["robust_plant"], a["robust_level"])
            groups.setdefault(key, []).append(a)
    summary = []
    for (solver, plant, level), group in sorted(groups.items()):
        trials = sum(a["robust_trials"] for a in group)
        successes = sum(a["robust_successes"] for a in group)
        low, high = wilson_interval(successes, trials)
        energies = [(a["robust_energy_mean"], a["robust_successes"]) for a in group
                    if a["robust_successes"] > 0]  # fmt: skip
        summary.append(
            {
                "solver": solver,
                "plant": plant,
                "level": level,
                "scenarios": len(group),
                "trials": trials,
                "successes": successes,
                "success_rate": successes / trials,
                "success_low": low,
                "success_high": high,
                "energy_mean": sum(e * k for e, k in energies) / successes if successes else None,
                "cvar_mean": float(np.mean([a["robust_cvar"] for a in group])),
            }
        )
    return summary


def robust_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """The section ``## Robustness track`` of ``leaderboard.md``."""
    lines = [
        "## Robustness track",
        "",
        "Each plan played on held-out true plants of its entry (`ua_env.evaluate_robustness`), "
        "pooled over the scenarios of each plant and uncertainty level: success = completed "
        "rollouts / rollouts, with the 95 % Wilson interval; E = mean energy of the completed "
        "rollouts; CVaR-90 = mean over the scenarios of each plan's CVaR-90 of the penalised "
        f"score (failures at their penalty). Figure: `{FIGURE}`.",
        "",
        "| solver | plant | level | scenarios | success (95 % CI) | E | CVaR-90 |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        energy = "—" if s["energy_mean"] is None else f"{s['energy_mean']:.6g}"
        lines.append(
            f"| {s['solver'].replace('|', chr(92) + '|')} | {s['plant']} | {s['level']:.0%} | "
            f"{s['scenarios']} | {s['successes']}/{s['trials']} = {s['success_rate']:.1%} "
            f"({s['success_low']:.1%} .. {s['success_high']:.1%}) | {energy} | "
            f"{s['cvar_mean']:.4g} |"
        )
    return "\n".join(lines) + "\n"


def write_figure(
    summary: Sequence[Mapping[str, Any]], path: Path, palette: Mapping[str, str] | None = None
) -> Path | None:
    """``leaderboard-robust.png``: three panels against the uncertainty level, success rate
    (with the Wilson intervals as error bars), robust E and CVaR-90, one line per solver and
    plant (solid: physical, dashed: paper) in the board's ``palette``. Lines that would lie
    on top of each other (four solvers at 100 %) are told apart by a small horizontal offset
    per solver and a marker of their own. None (nothing written) without matplotlib or
    without a summary."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    if not summary:
        return None
    from optimizers.benchmark.palette import board_palette, marker_of

    solvers = sorted({s["solver"] for s in summary})
    colours = dict(palette) if palette else board_palette(solvers)
    fig = Figure(figsize=(12.5, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    levels = sorted({100 * s["level"] for s in summary})
    span = (levels[-1] - levels[0]) or 1.0
    step = 0.025 * span  # the offset between neighbouring solvers
    styles = {"physical": "-", "paper": "--"}
    for k, solver in enumerate(solvers):
        offset = (k - (len(solvers) - 1) / 2) * step
        for plant, line in styles.items():
            mine = sorted((s for s in summary if s["solver"] == solver and s["plant"] == plant),
                          key=lambda s: s["level"])  # fmt: skip
            if not mine:
                continue
            x = [100 * s["level"] + offset for s in mine]
            style = dict(linestyle=line, marker=marker_of(solver, colours), ms=6,
                         color=colours.get(solver, "k"),
                         label=f"{literal_text(solver)} ({plant})")  # fmt: skip
            err = [[s["success_rate"] - s["success_low"] for s in mine],
                   [s["success_high"] - s["success_rate"] for s in mine]]  # fmt: skip
            axes[0].errorbar(x, [s["success_rate"] for s in mine], yerr=err, capsize=3, **style)
            energy = [(xi, s["energy_mean"]) for xi, s in zip(x, mine, strict=True)
                      if s["energy_mean"] is not None]  # fmt: skip
            if energy:
                axes[1].plot(*zip(*energy, strict=True), **style)
            axes[2].plot(x, [s["cvar_mean"] for s in mine], **style)
    titles = ("success rate on held-out plants (95 % Wilson)", "robust E (completed rollouts)",
              "CVaR-90 of the penalised score")  # fmt: skip
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xticks(levels, [f"±{v:g} %" for v in levels])
        ax.set_xlim(levels[0] - 0.15 * span - step * len(solvers),
                    levels[-1] + 0.15 * span + step * len(solvers))  # fmt: skip
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylim(-0.04, 1.06)
    for ax in axes[1:]:
        ax.margins(y=0.12)
        values = [v for line in ax.get_lines() for v in line.get_ydata()]
        if values and min(values) > 0 and max(values) / min(values) > 10:  # over a decade
            ax.set_yscale("log")
    if len(levels) == 1:
        fig.text(0.01, 0.01, "one uncertainty level: no trend to read", fontsize="small")
    fig.supxlabel("parameter uncertainty (physical plant at the top level: + measurement noise);"
                  " solvers offset sideways so equal values stay visible")  # fmt: skip
    fig.suptitle("Robustness track: success, E and CVaR-90 against uncertainty")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize="small")
    plain_unparsable_math(fig)
    atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110,
                                                  facecolor="white"))  # fmt: skip
    return path
