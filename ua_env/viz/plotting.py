"""Figures of rollouts and of optimiser runs, written as PNG files.

Three functions, each of which draws one figure, saves it and returns the path written:

* :func:`plot_joint_angles` -- the joint angles q_i(t) against their goals, the PSC that
  was active in every switching interval, and the actuated torques (the paper's Fig. 5
  and 7);
* :func:`plot_motion_diagram` -- a stroboscopic picture of the arm moving past the
  obstacles, with the tip's path, the dangerous zones and the closest approach (the
  paper's Fig. 6 and 8);
* :func:`plot_comparison` -- the joint angles of several rollouts on one figure, one panel
  per joint (for example the VSDM against the CTM, Fig. 5 against Fig. 7).

An optimiser's convergence is drawn by :func:`optimizers.figures.plot_convergence`.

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
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ua_env.physics.dynamics import ArmDynamics
from ua_env.physics.model import psc_subsets
from ua_env.physics.outcome import Outcome
from ua_env.scenarios.scenario import Circle, Obstacle, Scenario, Segment

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ua_env.rollouts.simulate import SimulationResult

__all__ = ["plot_comparison", "plot_joint_angles", "plot_motion_diagram"]

#: Resolution of the PNG files [dots per inch].
DPI = 120

# One colour per joint (matplotlib's tab10 without its red, which the obstacles own).
_JOINT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
# One colour per PSC in the switching strip: light enough to print numbers on.
_PSC_COLOURS = ("#a6cee3", "#fdbf6f", "#b2df8a", "#cab2d6", "#fb9a99", "#ffff99", "#d9d9d9")
_OBSTACLE = "#c83e34"
_OBSTACLE_EDGE = "#962822"
_DANGER = "#e2963c"
_GOAL = "#2ca02c"
_START = "#6f6f6f"
_TIP = "#ff7f0e"
_CLOSEST = "#d62728"
_TEXT = "#404040"


# --------------------------------------------------------------------------------------
# matplotlib, without pyplot
# --------------------------------------------------------------------------------------


def _new_figure(figsize: tuple[float, float]) -> Figure:
    """A figure on its own Agg canvas, or an ImportError that says how to get matplotlib."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError(
            'matplotlib is needed for ua_env.viz.plotting; install it with pip install "ua-env[ga]"'
        ) from exc
    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: str | Path, dpi: float) -> Path:
    path = Path(path)
    if path.parent != Path():
        path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi, format="png", facecolor="white")
    return path


def _joint_colour(i: int) -> str:
    return _JOINT_COLOURS[i % len(_JOINT_COLOURS)]


def _joint_name(scenario: Scenario, i: int) -> str:
    name = f"$q_{{{i}}}$"
    if i in scenario.arm.passive:
        name += " (passive)"
    return name


def _method(result: SimulationResult) -> str:
    return "VSDM" if result.virtual_force else "CTM (no virtual force)"


def _outcome_text(result: SimulationResult) -> str:
    """``completed`` or ``collision at t = 3.42 s``."""
    if result.completed:
        return result.outcome.label
    return f"{result.outcome.label} at t = {result.times[-1]:.2f} s"


def _angles_text(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in values) + ")"


# --------------------------------------------------------------------------------------
# Joint angles
# --------------------------------------------------------------------------------------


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
        colour = _PSC_COLOURS[psc % len(_PSC_COLOURS)]
        ax.add_patch(Rectangle((start, 0.0), end - start, 1.0, fc=colour, ec="white", lw=0.8))
        if not narrow and end - start > 0.4 * scenario.switch_interval:
            ax.text(
                0.5 * (start + end),
                0.5,
                str(psc),
                ha="center",
                va="center",
                fontsize=8,
                color=_TEXT,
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
            fc=_PSC_COLOURS[p % len(_PSC_COLOURS)],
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
            color=_CLOSEST,
            lw=1.2,
            ls=":",
            zorder=1,
            label=_outcome_text(result) if label else None,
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
    scenario = result.scenario
    n = scenario.n_joints
    references = _check_reference(reference, n)
    figure = _new_figure((9.5, 6.8))
    strip, angles, torques = figure.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.28, 3.0, 1.45]}
    )
    horizon = scenario.horizon
    _draw_psc_strip(strip, result)

    times = result.times
    goal = np.asarray(scenario.goal[:n])
    final = result.final_angles
    for i in range(n):
        colour = _joint_colour(i)
        angles.plot(
            times,
            result.states[:, i],
            color=colour,
            lw=1.8,
            label=f"{_joint_name(scenario, i)}: final {final[i]:.3f}",
        )
        angles.axhline(goal[i], color=colour, lw=1.0, ls="--", alpha=0.8)
    angles.plot([], [], color="#808080", lw=1.0, ls="--", label="goal $q_{d,i}$")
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
                mfc=_joint_colour(i),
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
            label=f"{label}: {_angles_text(values)}",
        )
    _mark_switches(angles, result, label=True)
    angles.set_ylabel("joint angle [rad]")
    angles.grid(True, color="#ececec", lw=0.6)
    _side_legend(angles, title="final angles [rad]")

    active = scenario.arm.active
    for column, i in enumerate(active):
        torques.plot(
            times[:-1],
            result.torques[:, column],
            color=_joint_colour(i),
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
            f"{scenario.name}: joint angles, {_method(result)}\n"
            f"{_outcome_text(result)}; final max $|q_i - q_{{d,i}}|$ = "
            f"{result.max_angle_error:.3f} rad"
        )
    figure.suptitle(title, fontsize=11)
    return _save(figure, path, dpi)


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


# --------------------------------------------------------------------------------------
# Motion diagram
# --------------------------------------------------------------------------------------


def _outline(obstacle: Obstacle, time: float, grow: float = 0.0, arc: int = 48) -> np.ndarray:
    """The boundary of ``obstacle`` at ``time``, grown by ``grow`` [m], as (k, 2) points.

    Growing is the Minkowski sum with a disc: a circle's radius grows, a capsule's radius
    grows, and a polygon's edges move out by ``grow`` with round corners between them.
    """
    dx, dy = obstacle.motion.offset(time)
    shift = np.array([dx, dy])
    if isinstance(obstacle, Circle):
        angle = np.linspace(0.0, 2.0 * math.pi, 4 * arc, endpoint=False)
        radius = obstacle.radius + grow
        ring = np.column_stack([np.cos(angle), np.sin(angle)]) * radius
        return ring + np.asarray(obstacle.center) + shift
    if isinstance(obstacle, Segment):
        a, b = np.asarray(obstacle.a), np.asarray(obstacle.b)
        radius = obstacle.radius + grow
        if radius <= 0.0:
            return np.vstack([a, b]) + shift
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        half = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 2 * arc)
        cap_b = b + radius * np.column_stack([np.cos(heading + half), np.sin(heading + half)])
        cap_a = a + radius * np.column_stack(
            [np.cos(heading + math.pi + half), np.sin(heading + math.pi + half)]
        )
        return np.vstack([cap_b, cap_a]) + shift
    vertices = np.asarray(obstacle.vertices)  # counter-clockwise
    if grow <= 0.0:
        return vertices + shift
    k = len(vertices)
    points = []
    for i in range(k):
        before, here, after = vertices[i - 1], vertices[i], vertices[(i + 1) % k]
        e_in, e_out = here - before, after - here
        start = math.atan2(-e_in[0], e_in[1])  # outward normal of the edge arriving here
        end = math.atan2(-e_out[0], e_out[1])  # ... and of the edge leaving
        if end < start:
            end += 2.0 * math.pi
        angle = np.linspace(start, end, max(2, int(arc * (end - start) / math.pi) + 2))
        points.append(here + grow * np.column_stack([np.cos(angle), np.sin(angle)]))
    return np.vstack(points) + shift


def _is_line(obstacle: Obstacle, grow: float) -> bool:
    return isinstance(obstacle, Segment) and obstacle.radius + grow <= 0.0


def _draw_obstacle(
    ax: Axes,
    obstacle: Obstacle,
    time: float,
    *,
    fill: str,
    edge: str,
    alpha: float,
    lw: float,
    zorder: float,
    label: str | None = None,
) -> None:
    from matplotlib.patches import Polygon as PolygonPatch

    points = _outline(obstacle, time)
    if _is_line(obstacle, 0.0):
        ax.plot(
            points[:, 0],
            points[:, 1],
            color=fill,
            lw=2.5,
            alpha=alpha,
            zorder=zorder,
            solid_capstyle="round",
            label=label,
        )
        return
    ax.add_patch(
        PolygonPatch(
            points, closed=True, fc=fill, ec=edge, lw=lw, alpha=alpha, zorder=zorder, label=label
        )
    )


def _draw_danger_zone(
    ax: Axes, obstacle: Obstacle, time: float, grow: float, *, label: str | None
) -> None:
    from matplotlib.patches import Polygon as PolygonPatch

    points = _outline(obstacle, time, grow)
    ax.add_patch(PolygonPatch(points, closed=True, fc=_DANGER, ec="none", alpha=0.10, zorder=1))
    ax.add_patch(
        PolygonPatch(
            points, closed=True, fill=False, ec=_DANGER, lw=1.2, ls="--", zorder=1.1, label=label
        )
    )


def _draw_arm(
    ax: Axes,
    joints: np.ndarray,
    passive: frozenset[int],
    *,
    colour: Any,
    lw: float,
    zorder: float,
    ms: float,
    ls: str = "-",
    alpha: float = 1.0,
    label: str | None = None,
) -> None:
    """Links as a polyline; actuated joints filled, passive joints hollow; the tip a dot."""
    ax.plot(
        joints[:, 0],
        joints[:, 1],
        color=colour,
        lw=lw,
        ls=ls,
        alpha=alpha,
        zorder=zorder,
        solid_capstyle="round",
        label=label,
    )
    for i, (x, y) in enumerate(joints[:-1]):
        hollow = i in passive
        ax.plot(
            x,
            y,
            "o",
            ms=ms,
            mfc="white" if hollow else colour,
            mec=colour,
            mew=max(0.8, 0.25 * ms),
            alpha=alpha,
            zorder=zorder + 0.01,
        )
    ax.plot(*joints[-1], "o", ms=0.55 * ms, color=colour, alpha=alpha, zorder=zorder + 0.01)


def _snapshot_rows(steps: int, every: int | None) -> list[int]:
    if every is None:
        every = max(1, round(steps / 20))
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
        raise ValueError(f"every must be a positive integer (RK4 steps), got {every!r}")
    rows = list(range(0, steps + 1, int(every)))
    if rows[-1] != steps:
        rows.append(steps)
    return rows


def _closest_approach(result: SimulationResult) -> tuple[int, Any] | None:
    """(row, ClosestPoints) of the state nearest to any obstacle, or None without obstacles."""
    scenario = result.scenario
    if not scenario.obstacles or not np.isfinite(result.min_clearance):
        return None
    from ua_env.scenarios.scene import Scene

    row = int(np.argmin(result.clearances))
    t = row * scenario.time_step
    scene = Scene(scenario)
    scene.set_time(t)
    joints = ArmDynamics(scenario.arm).joint_positions(result.states[row, : scenario.n_joints])
    best = None
    for link in range(scenario.n_joints):
        for index in range(len(scenario.obstacles)):
            found = scene.link_closest(joints[link], joints[link + 1], index)
            if best is None or found.d < best.d:
                best = found
    return row, best


def plot_motion_diagram(
    result: SimulationResult,
    path: str | Path,
    *,
    every: int | None = None,
    title: str | None = None,
    dpi: float = DPI,
) -> Path:
    """Draw a stroboscopic motion diagram of one rollout (the paper's Fig. 6 and 8).

    What the figure shows, in the workspace plane (x, y) [m] with the base at the origin:

    * the arm at regular times, fading from light to dark blue as time goes on (the colour
      bar reads the time); actuated joints are filled dots, passive joints hollow rings,
      the tip a small dot;
    * the start configuration (grey), the goal configuration (green, dashed) and the final
      configuration (dark blue, thick) drawn heavier than the snapshots;
    * the path of the tip over the whole rollout (orange);
    * the obstacles, filled red at the final time, and, if they move, as faint outlines at
      every snapshot time; around each, its dangerous zone (the obstacle grown by the
      VSDM stand-off distance d_r, where the virtual spring-damper acts), dashed amber;
    * the configuration of closest approach (red, dotted) with the shortest segment
      between arm and obstacle, if there are obstacles; after a collision, a red cross
      where the arm hit instead;
    * a box with the outcome, the minimum clearance, d_r and the energy.

    The axes have equal scales, so angles and distances look as they are.

    Args:
        result: a :class:`~ua_env.rollouts.simulate.SimulationResult` from :func:`ua_env.simulate`.
        path: where to write the PNG; missing parent folders are created.
        every: draw the arm every this many RK4 steps; by default about 20 snapshots over
            the rollout. The final state is always drawn.
        title: the figure title; by default the scenario and the method (VSDM or CTM).
        dpi: resolution of the PNG.

    Returns:
        The path written, as a :class:`~pathlib.Path`.

    Raises:
        ImportError: matplotlib is not installed.
        ValueError: ``every`` is not a positive integer.
    """
    figure = _new_figure((9.0, 7.0))  # first: it raises the ImportError if need be
    import matplotlib
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    scenario = result.scenario
    n, dt = scenario.n_joints, scenario.time_step
    rows = _snapshot_rows(result.steps, every)
    dynamics = ArmDynamics(scenario.arm)
    passive = frozenset(scenario.arm.passive)
    d_r = scenario.vsdm.danger_distance
    t_end = result.times[-1]
    (x0, x1), (y0, y1) = _view(result, dynamics, rows, d_r)
    # Size the figure to the view, so that an equal-aspect plot leaves no empty bands; the
    # right-hand column holds the legend and the summary.
    plot_width, side_width = 5.9, 2.9  # [in]
    plot_height = min(8.0, max(3.8, plot_width * (y1 - y0) / (x1 - x0)))
    figure.set_size_inches(plot_width + side_width + 0.4, plot_height + 1.6)
    ax, side = figure.subplots(1, 2, gridspec_kw={"width_ratios": [plot_width, side_width]})
    blues = matplotlib.colormaps["Blues"]
    cmap = LinearSegmentedColormap.from_list("fade", blues(np.linspace(0.28, 1.0, 256)))
    norm = Normalize(0.0, max(t_end, dt))

    # Obstacles and their zones, behind the arm.
    moving = [o for o in scenario.obstacles if not o.motion.is_static]
    for k in rows[:-1]:
        for obstacle in moving:
            _draw_obstacle(
                ax, obstacle, k * dt, fill="none", edge=_OBSTACLE, alpha=0.25, lw=0.7, zorder=1.5
            )
    for index, obstacle in enumerate(scenario.obstacles):
        _draw_danger_zone(
            ax,
            obstacle,
            t_end,
            d_r,
            label=f"dangerous zone ($d_r$ = {d_r:g} m)" if index == 0 else None,
        )
        label = None
        if index == 0:
            label = f"obstacle at t = {t_end:.2f} s" if moving else "obstacle"
        _draw_obstacle(
            ax,
            obstacle,
            t_end,
            fill=_OBSTACLE,
            edge=_OBSTACLE_EDGE,
            alpha=0.9,
            lw=1.0,
            zorder=2,
            label=label,
        )
    if moving:
        ax.plot([], [], color=_OBSTACLE, lw=0.7, alpha=0.5, label="obstacle at snapshot times")
    ax.plot([], [], "o", ms=6, mfc=_START, mec=_START, ls="none", label="actuated joint")
    ax.plot([], [], "o", ms=6, mfc="white", mec=_START, mew=1.6, ls="none", label="passive joint")

    # The goal, the tip path and the snapshots.
    goal = dynamics.joint_positions(np.asarray(scenario.goal[:n]))
    # On top of everything, thin, without joint markers: it often lies on the final arm.
    ax.plot(
        goal[:, 0], goal[:, 1], color=_GOAL, lw=2.0, ls=(0, (4, 2.5)), zorder=7, label="goal $q_d$"
    )
    ax.plot(*goal[-1], "+", ms=9, mew=1.8, color=_GOAL, zorder=7)
    tips = np.array([dynamics.joint_positions(q)[-1] for q in result.states[:, :n]])
    ax.plot(tips[:, 0], tips[:, 1], color=_TIP, lw=1.4, zorder=3.5, label="tip path")
    start = dynamics.joint_positions(result.states[0, :n])
    for order, k in enumerate(rows[1:-1], start=1):
        joints = dynamics.joint_positions(result.states[k, :n])
        _draw_arm(
            ax,
            joints,
            passive,
            colour=cmap(norm(k * dt)),
            lw=1.5,
            ms=4.0,
            zorder=4 + order / len(rows),
        )
    _draw_arm(ax, start, passive, colour=_START, lw=3.2, ms=7, zorder=5.5, label="start (t = 0)")
    final = dynamics.joint_positions(result.states[-1, :n])
    _draw_arm(
        ax,
        final,
        passive,
        colour=cmap(1.0),
        lw=3.4,
        ms=7,
        zorder=6,
        label=f"final (t = {t_end:.2f} s)",
    )

    closest = _closest_approach(result)
    if closest is not None:
        row, points = closest
        (px, py), (qx, qy) = points.p, points.q
        if result.outcome is Outcome.COLLISION and row == result.steps:
            # The arm of closest approach is the final one: mark where it hit instead.
            ax.plot(
                0.5 * (px + qx),
                0.5 * (py + qy),
                "X",
                ms=11,
                mfc=_CLOSEST,
                mec="white",
                mew=1.0,
                zorder=8,
                ls="none",
                label=f"collision (t = {row * dt:.2f} s)",
            )
        else:
            joints = dynamics.joint_positions(result.states[row, :n])
            _draw_arm(
                ax,
                joints,
                passive,
                colour=_CLOSEST,
                lw=1.8,
                ls=":",
                ms=4.5,
                zorder=5.2,
                label=f"closest approach (t = {row * dt:.2f} s)",
            )
            ax.plot([px, qx], [py, qy], color=_CLOSEST, lw=1.2, zorder=5.3)
            ax.plot([px, qx], [py, qy], "o", ms=2.5, color=_CLOSEST, zorder=5.3)

    # The base: a grey block under joint 0.
    ax.plot(0.0, 0.0, "s", ms=10, mfc="#9a9a96", mec="#6a6a66", zorder=3.8)

    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#ececec", lw=0.6, zorder=0)
    ax.set_axisbelow(True)

    side.axis("off")
    side.legend(
        *ax.get_legend_handles_labels(),
        loc="upper left",
        fontsize=8.5,
        frameon=False,
        borderaxespad=0.0,
    )
    clearance = (
        f"{result.min_clearance:.4f} m" if math.isfinite(result.min_clearance) else "- (none)"
    )
    info = "\n".join(
        [
            f"outcome: {_outcome_text(result)}",
            f"min clearance: {clearance}",
            f"$d_r$ = {d_r:g} m",
            f"energy E = {result.energy:.4g}",
            f"final q = {_angles_text(result.final_angles)}",
            f"snapshots every {rows[1] * dt if len(rows) > 1 else 0:g} s",
        ]
    )
    side.text(
        0.02,
        0.0,
        info,
        transform=side.transAxes,
        ha="left",
        va="bottom",
        fontsize=8.5,
        color=_TEXT,
        linespacing=1.5,
        bbox={"boxstyle": "round,pad=0.5", "fc": "#f7f7f4", "ec": "#d0d0cc"},
    )
    bar = figure.colorbar(
        ScalarMappable(norm=norm, cmap=cmap),
        ax=ax,
        location="bottom",
        shrink=0.6,
        aspect=40,
        pad=0.01,
    )
    bar.set_label("snapshot time [s]", fontsize=9)
    bar.ax.tick_params(labelsize=8)
    if title is None:
        title = f"{scenario.name}: motion diagram, {_method(result)}"
    figure.suptitle(title, fontsize=11)
    return _save(figure, path, dpi)


def _view(
    result: SimulationResult, dynamics: ArmDynamics, rows: list[int], d_r: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits [m] around the arm, the goal, the obstacles and their zones."""
    scenario = result.scenario
    n = scenario.n_joints
    points = [dynamics.joint_positions(result.states[k, :n]) for k in rows]
    points.append(dynamics.joint_positions(np.asarray(scenario.goal[:n])))
    for obstacle in scenario.obstacles:
        for k in rows:
            points.append(_outline(obstacle, k * scenario.time_step, d_r))
    cloud = np.vstack(points)
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    margin = 0.06 * float(np.max(high - low)) + 0.02
    return (low[0] - margin, high[0] + margin), (low[1] - margin, high[1] + margin)


# --------------------------------------------------------------------------------------
# Several rollouts
# --------------------------------------------------------------------------------------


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
    figure = _new_figure((9.5, 1.0 + 2.1 * n))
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
                    f"{label}: {_outcome_text(result)},\nfinal {_angles_text(result.final_angles)}"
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
        ax.set_ylabel(f"{_joint_name(first, i)}\n[rad]")
        ax.grid(True, color="#ececec", lw=0.6)
    _side_legend(axes[0], labelspacing=0.9)
    horizon = max(r.scenario.horizon for _, r in items)
    axes[-1].set_xlim(0.0, horizon)
    axes[-1].set_xlabel("time t [s]")
    if title is None:
        names = sorted({r.scenario.name for _, r in items})
        title = f"{', '.join(names)}: joint angles, " + " vs ".join(label for label, _ in items)
    figure.suptitle(title, fontsize=11)
    return _save(figure, path, dpi)
