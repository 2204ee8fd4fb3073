"""Joint angles over time: :func:`plot_joint_angles` (one rollout, with the PSC strip and the
torques: the paper's Fig. 5 and 7) and :func:`plot_comparison` (several rollouts, one panel per
joint). Conventions as in :mod:`ua_env.viz.plotting`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ua_env.physics.model import psc_subsets
from ua_env.viz.figure_common import (
    CLOSEST,
    DPI,
    PSC_COLOURS,
    TEXT,
    angles_text,
    joint_colour,
    joint_name,
    literal_text,
    method_label,
    new_figure,
    outcome_text,
    save_png,
)

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ua_env.rollouts.simulate import SimulationResult

__all__ = ["plot_comparison", "plot_joint_angles"]


def _intervals(result: SimulationResult) -> list[tuple[float, float, int]]:
    """(start, end, PSC) of every switching interval that ran, the last one maybe cut short."""
    scenario = result.scenario
    per, dt, steps = scenario.steps_per_interval, scenario.time_step, result.steps
    out = []
    for j, first in enumerate(range(0, steps, per)):
        last = min(first + per, steps)
        out.append((first * dt, last * dt, int(result.sequence[j])))
    return out


def _switch_times(result: SimulationResult) -> np.ndarray:
    """The instants [s] at which the active PSC changed."""
    controllers = np.asarray(result.controllers)
    changed = np.flatnonzero(controllers[1:] != controllers[:-1]) + 1
    return changed * result.scenario.time_step


def _draw_psc_strip(ax: Axes, result: SimulationResult) -> None:
    """One cell per switching interval, coloured by and labelled with its PSC index."""
    from matplotlib.patches import Patch, Rectangle

    scenario = result.scenario
    subsets = psc_subsets(scenario.n_joints, len(scenario.arm.active))
    intervals = _intervals(result)
    narrow = (
        len(intervals) > 0 and (intervals[0][1] - intervals[0][0]) / scenario.horizon < 1.0 / 45.0
    )
    for start, end, psc in intervals:
        colour = PSC_COLOURS[psc % len(PSC_COLOURS)]
        ax.add_patch(Rectangle((start, 0.0), end - start, 1.0, fc=colour, ec="white", lw=0.8))
        if not narrow and end - start > 0.4 * scenario.switch_interval:
            ax.text(
                0.5 * (start + end),
                0.5,
                str(psc),
                ha="center",
                va="center",
                fontsize=8,
                color=TEXT,
            )
    ax.set_ylim(0.0, 1.0)
    ax.set_yticks([])
    ax.set_ylabel("PSC", rotation=0, ha="right", va="center", fontsize=9)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.tick_params(axis="x", bottom=False, labelbottom=False)
    used = sorted(set(int(c) for c in result.sequence[: len(intervals)]))
    handles = [
        Patch(
            fc=PSC_COLOURS[p % len(PSC_COLOURS)],
            ec="none",
            label=f"PSC {p}: controls " + ", ".join(f"$q_{{{i}}}$" for i in subsets[p]),
        )
        for p in used
    ]
    ax.legend(
        handles=handles,
        loc="center left",
        bbox_to_anchor=(1.01, 0.5),
        fontsize=8,
        frameon=False,
        handlelength=1.2,
        borderaxespad=0.0,
    )


#: How opaque the dashed goal lines of :func:`plot_joint_angles` are, in the plot and legend.
GOAL_ALPHA = 0.8


def _goal_handle(n: int) -> tuple:
    """Legend handle of the goals q_d,i: n short dashed lines in the joints' colours."""
    from matplotlib.lines import Line2D

    return tuple(
        Line2D([], [], color=joint_colour(i), lw=1.0, ls="--", alpha=GOAL_ALPHA)
        for i in range(n)
    )


def _tuple_handler() -> Any:
    from matplotlib.legend_handler import HandlerTuple

    return HandlerTuple(ndivide=None, pad=0.3)


def _side_legend(ax: Axes, *, title: str | None = None, **options: Any) -> None:
    """The legend of ``ax`` outside it, top right, unframed: the figures' one legend style.

    A ``title`` is set left-aligned at the legend's own size; ``options`` go to
    ``Axes.legend``.
    """
    if title is not None:
        options.update(title=title, title_fontsize=8.5, alignment="left")
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8.5,
        frameon=False,
        borderaxespad=0.0,
        **options,
    )


def _mark_switches(ax: Axes, result: SimulationResult, *, label: bool = False) -> None:
    """Thin grey lines where the PSC changed; a dotted red one where a failed rollout ended."""
    for t in _switch_times(result):
        ax.axvline(t, color="#b0b0b0", lw=0.6, zorder=0)
    if not result.completed:
        ax.axvline(
            result.times[-1],
            color=CLOSEST,
            lw=1.2,
            ls=":",
            zorder=1,
            label=outcome_text(result) if label else None,
        )


def plot_joint_angles(
    result: SimulationResult,
    path: str | Path,
    *,
    title: str | None = None,
    reference: Mapping[str, Sequence[float]] | None = None,
    dpi: float = DPI,
) -> Path:
    """Draw the joint angles of one rollout against time (the paper's Fig. 5 and 7).

    The figure has three panels sharing the time axis:

    1. a strip of cells, one per switching interval, coloured by and labelled with the PSC
       that was active; its legend says which coordinates each PSC controls;
    2. the joint angles q_i(t) [rad], one colour per joint, with each goal q_d,i as a dashed
       line of the same colour; passive joints are labelled "(passive)", the legend gives
       every final angle, and thin grey vertical lines mark the instants at which the PSC
       changed;
    3. the actuated joints' torques tau_i(t) [N m], as the controllers commanded them.

    A rollout that failed ends early: a dotted red line marks where, and the title says
    how it ended.

    Args:
        result: a :class:`~ua_env.rollouts.simulate.SimulationResult` from :func:`ua_env.simulate`.
        path: where to write the PNG; missing parent folders are created.
        title: the figure title; by default the scenario, the method (VSDM or CTM), the
            outcome and the largest final angle error.
        reference: final angles reported elsewhere, drawn as markers at t = T next to the
            rollout's own, e.g. ``{"paper, Fig. 5": (1.042, 1.022, 1.025)}``; each entry
            needs one angle [rad] per joint.
        dpi: resolution of the PNG.

    Returns:
        The path written, as a :class:`~pathlib.Path`.

    Raises:
        ImportError: matplotlib is not installed.
        ValueError: a ``reference`` entry does not have one angle per joint.
    """
    return save_png(joint_angles_figure(result, title=title, reference=reference), path, dpi)


def joint_angles_figure(
    result: SimulationResult,
    *,
    title: str | None = None,
    reference: Mapping[str, Sequence[float]] | None = None,
) -> Figure:
    """The figure :func:`plot_joint_angles` writes, not yet saved (same arguments)."""
    scenario = result.scenario
    n = scenario.n_joints
    references = _check_reference(reference, n)
    figure = new_figure((9.5, 6.8))
    strip, angles, torques = figure.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.28, 3.0, 1.45]}
    )
    horizon = scenario.horizon
    _draw_psc_strip(strip, result)

    times = result.times
    goal = np.asarray(scenario.goal[:n])
    final = result.final_angles
    for i in range(n):
        colour = joint_colour(i)
        angles.plot(
            times,
            result.states[:, i],
            color=colour,
            lw=1.8,
            label=f"{joint_name(scenario, i)}: final {final[i]:.3f}",
        )
        angles.axhline(goal[i], color=colour, lw=1.0, ls="--", alpha=GOAL_ALPHA)
    markers = ("D", "s", "^", "v", "P", "X")
    for k, (label, values) in enumerate(references.items()):
        marker = markers[k % len(markers)]
        offset = (0.012 + 0.014 * k) * horizon  # just right of t = T, clear of the curves
        for i in range(n):
            angles.plot(
                horizon + offset + 0.004 * horizon * i,
                values[i],
                marker=marker,
                ms=6,
                ls="none",
                mfc=joint_colour(i),
                mec="black",
                mew=0.6,
                zorder=5,
            )
        angles.plot(
            [],
            [],
            marker=marker,
            ms=6,
            ls="none",
            mfc="white",
            mec="black",
            label=f"{label}: {angles_text(values)}",
        )
    _mark_switches(angles, result, label=True)
    angles.set_ylabel("joint angle [rad]")
    angles.grid(True, color="#ececec", lw=0.6)
    handles, labels = angles.get_legend_handles_labels()
    # The goal's legend entry as the plot draws the goals: a dashed line in each joint's
    # colour, side by side (one grey line would stand for lines that are not grey).
    handles.insert(n, _goal_handle(n))
    labels.insert(n, "goal $q_{d,i}$")
    _side_legend(
        angles,
        title="final angles [rad]",
        handles=handles,
        labels=labels,
        handler_map={tuple: _tuple_handler()},
    )

    active = scenario.arm.active
    for column, i in enumerate(active):
        torques.plot(
            times[:-1],
            result.torques[:, column],
            color=joint_colour(i),
            lw=1.1,
            label=f"$\\tau_{{{i}}}$",
        )
    torques.axhline(0.0, color="#a0a0a0", lw=0.6)
    _mark_switches(torques, result)
    torques.set_ylabel("torque [N m]")
    torques.set_xlabel("time t [s]")
    torques.grid(True, color="#ececec", lw=0.6)
    _side_legend(torques, title="actuated joints")
    right = horizon * (1.0 + (0.03 + 0.014 * len(references) if references else 0.01))
    torques.set_xlim(0.0, right)

    if title is None:
        title = (
            f"{literal_text(scenario.name)}: joint angles, {method_label(result)}\n"
            f"{outcome_text(result)}; final max $|q_i - q_{{d,i}}|$ = "
            f"{result.max_angle_error:.3f} rad"
        )
    figure.suptitle(title, fontsize=11)
    return figure


def _check_reference(
    reference: Mapping[str, Sequence[float]] | None, n: int
) -> dict[str, tuple[float, ...]]:
    if reference is None:
        return {}
    out = {}
    for label, values in reference.items():
        values = tuple(float(v) for v in values)
        if len(values) != n:
            raise ValueError(
                f"reference {label!r} has {len(values)} angles; the arm has {n} joints"
            )
        out[str(label)] = values
    return out


def plot_comparison(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    *,
    title: str | None = None,
    dpi: float = DPI,
) -> Path:
    """Draw the joint angles of several rollouts on one figure, one panel per joint.

    Each rollout gets one colour and line style, the same in every panel; each panel
    shows q_i(t) [rad] for every rollout and the goal q_d,i as a grey dashed line. The
    legend names each rollout with its outcome and final angles. Use it to set the VSDM
    against the CTM (``virtual_force=False``), one scenario's variants against each other,
    or two optimisers' best sequences.

    Args:
        results: label -> :class:`~ua_env.rollouts.simulate.SimulationResult`, in legend order,
            e.g. ``{"VSDM": simulate(s, seq), "CTM": simulate(s, seq, virtual_force=False)}``.
            All must be arms with the same number of joints.
        path: where to write the PNG; missing parent folders are created.
        title: the figure title; by default the scenario names.
        dpi: resolution of the PNG.

    Returns:
        The path written, as a :class:`~pathlib.Path`.

    Raises:
        ImportError: matplotlib is not installed.
        ValueError: ``results`` is empty, or the arms have different numbers of joints.
    """
    if not results:
        raise ValueError("plot_comparison needs at least one result")
    items = list(results.items())
    n = items[0][1].scenario.n_joints
    for label, result in items:
        if result.scenario.n_joints != n:
            raise ValueError(
                f"result {label!r} has {result.scenario.n_joints} joints, "
                f"the first one has {n}: only arms of one size can share panels"
            )
    first = items[0][1].scenario
    figure = new_figure((9.5, 1.0 + 2.1 * n))
    axes = np.atleast_1d(figure.subplots(n, 1, sharex=True))
    styles = ("-", "--", "-.", ":")
    colours = ("#1f3a93", "#d35400", "#27ae60", "#8e44ad", "#7f8c8d", "#c0392b")
    for i, ax in enumerate(axes):
        goals = {round(float(r.scenario.goal[i]), 12) for _, r in items}
        for g in sorted(goals):
            ax.axhline(
                g,
                color="#808080",
                lw=1.0,
                ls="--",
                zorder=1,
                label="goal $q_{d,i}$" if i == 0 else None,
            )
        for k, (label, result) in enumerate(items):
            text = None
            if i == 0:
                text = (
                    f"{label}: {outcome_text(result)},\nfinal {angles_text(result.final_angles)}"
                )
            ax.plot(
                result.times,
                result.states[:, i],
                color=colours[k % len(colours)],
                ls=styles[(k // len(colours)) % len(styles)],
                lw=1.6,
                zorder=2 + k,
                label=text,
            )
        ax.set_ylabel(f"{joint_name(first, i)}\n[rad]")
        ax.grid(True, color="#ececec", lw=0.6)
    _side_legend(axes[0], labelspacing=0.9)
    horizon = max(r.scenario.horizon for _, r in items)
    axes[-1].set_xlim(0.0, horizon)
    axes[-1].set_xlabel("time t [s]")
    if title is None:
        names = sorted({literal_text(r.scenario.name) for _, r in items})
        title = f"{', '.join(names)}: joint angles, " + " vs ".join(label for label, _ in items)
    figure.suptitle(title, fontsize=11)
    return save_png(figure, path, dpi)
