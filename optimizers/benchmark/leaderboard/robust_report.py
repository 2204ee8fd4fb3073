"""The robustness track's part of a leaderboard (``--suite ua-robust-v1``,
docs/robustness.md): the summary per solver, plant and uncertainty level, its Markdown
section and the figure ``leaderboard-robust.png``.

The aggregates of a robustness suite carry the ``robust_*`` fields of
:func:`optimizers.benchmark.leaderboard.stats.robust_fields`, one per solver and entry. The summary
pools them over the entry's scenarios: for each solver, plant and level, the successes over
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


def write_figure(summary: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    """``leaderboard-robust.png``: success rate against the uncertainty level, one line per
    solver and plant (solid: physical, dashed: paper), with the Wilson intervals as error
    bars. None (nothing written) without matplotlib or without a summary."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    if not summary:
        return None
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    solvers = sorted({s["solver"] for s in summary})
    colours = {name: f"C{i % 10}" for i, name in enumerate(solvers)}
    styles = {"physical": ("-", "o"), "paper": ("--", "s")}
    for solver in solvers:
        for plant, (line, marker) in styles.items():
            mine = sorted((s for s in summary if s["solver"] == solver and s["plant"] == plant),
                          key=lambda s: s["level"])  # fmt: skip
            if not mine:
                continue
            x = [100 * s["level"] for s in mine]
            y = [s["success_rate"] for s in mine]
            err = [[s["success_rate"] - s["success_low"] for s in mine],
                   [s["success_high"] - s["success_rate"] for s in mine]]  # fmt: skip
            ax.errorbar(x, y, yerr=err, linestyle=line, marker=marker, capsize=3,
                        color=colours[solver], label=f"{solver} ({plant})")  # fmt: skip
    levels = sorted({100 * s["level"] for s in summary})
    ax.set_xticks(levels, [f"±{v:g} %" for v in levels])
    ax.set_xlabel("parameter uncertainty (physical plant at the top level: + measurement noise)")
    ax.set_ylabel("success rate on held-out plants")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(True, alpha=0.3)
    fig.suptitle("Robustness track: success against uncertainty (95 % Wilson intervals)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=120))
    return path
