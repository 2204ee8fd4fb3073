"""The stroboscopic motion diagram of one rollout (the paper's Fig. 6 and 8):
:func:`plot_motion_diagram`, drawn layer by layer by the small ``_draw_*`` functions below.
Conventions as in :mod:`ua_env.viz.plotting`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ua_env.io.checks import check_int
from ua_env.physics.dynamics import ArmDynamics
from ua_env.physics.outcome import Outcome
from ua_env.scenarios.parts import Circle, Obstacle, Segment
from ua_env.viz.figure_common import (
    CLOSEST,
    DANGER,
    DPI,
    GOAL,
    OBSTACLE,
    OBSTACLE_EDGE,
    START,
    TEXT,
    TIP,
    angles_text,
    literal_text,
    method_label,
    new_figure,
    outcome_text,
    save_png,
)

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes

    from ua_env.rollouts.simulate import SimulationResult

__all__ = ["plot_motion_diagram"]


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
    ax.add_patch(PolygonPatch(points, closed=True, fc=DANGER, ec="none", alpha=0.10, zorder=1))
    ax.add_patch(
        PolygonPatch(
            points, closed=True, fill=False, ec=DANGER, lw=1.2, ls="--", zorder=1.1, label=label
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
    every = check_int("every (RK4 steps between snapshots)", every, minimum=1)
    rows = list(range(0, steps + 1, every))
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
    figure = new_figure((9.0, 7.0))  # first: it raises the ImportError if need be
    scenario = result.scenario
    rows = _snapshot_rows(result.steps, every)
    dynamics = ArmDynamics(scenario.arm)
    d_r = scenario.vsdm.danger_distance
    view = _view(result, dynamics, rows, d_r)
    ax, side = _layout(figure, view)
    cmap, norm = _time_colours(result)
    _draw_obstacles(ax, result, rows, d_r)
    _draw_legend_proxies(ax, result)
    _draw_goal_and_tip_path(ax, result, dynamics)
    _draw_snapshots(ax, result, dynamics, rows, cmap, norm)
    _draw_closest_approach(ax, result, dynamics)
    _style_workspace(ax, view)
    _draw_summary(side, ax, result, rows, d_r)
    _draw_time_bar(figure, ax, cmap, norm)
    if title is None:
        title = f"{literal_text(scenario.name)}: motion diagram, {method_label(result)}"
    figure.suptitle(title, fontsize=11)
    return save_png(figure, path, dpi)


View = tuple[tuple[float, float], tuple[float, float]]


def _layout(figure: Any, view: View) -> tuple[Axes, Axes]:
    """The workspace axes and the side column (legend, summary), the figure sized to the view.

    Sizing the figure to the view leaves no empty bands around an equal-aspect plot.
    """
    (x0, x1), (y0, y1) = view
    plot_width, side_width = 5.9, 2.9  # [in]
    plot_height = min(8.0, max(3.8, plot_width * (y1 - y0) / (x1 - x0)))
    figure.set_size_inches(plot_width + side_width + 0.4, plot_height + 1.6)
    ax, side = figure.subplots(1, 2, gridspec_kw={"width_ratios": [plot_width, side_width]})
    return ax, side


def _time_colours(result: SimulationResult) -> tuple[Any, Any]:
    """The colour map (light to dark blue) and the normalisation of the snapshot times."""
    import matplotlib
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    blues = matplotlib.colormaps["Blues"]
    cmap = LinearSegmentedColormap.from_list("fade", blues(np.linspace(0.28, 1.0, 256)))
    norm = Normalize(0.0, max(result.times[-1], result.scenario.time_step))
    return cmap, norm


def _moving(result: SimulationResult) -> list[Obstacle]:
    return [o for o in result.scenario.obstacles if not o.motion.is_static]


def _draw_obstacles(ax: Axes, result: SimulationResult, rows: list[int], d_r: float) -> None:
    """Moving obstacles' outlines at the snapshot times, then every obstacle and its zone."""
    scenario = result.scenario
    dt, t_end = scenario.time_step, result.times[-1]
    moving = _moving(result)
    for k in rows[:-1]:
        for obstacle in moving:
            _draw_obstacle(
                ax, obstacle, k * dt, fill="none", edge=OBSTACLE, alpha=0.25, lw=0.7, zorder=1.5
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
            fill=OBSTACLE,
            edge=OBSTACLE_EDGE,
            alpha=0.9,
            lw=1.0,
            zorder=2,
            label=label,
        )


def _draw_legend_proxies(ax: Axes, result: SimulationResult) -> None:
    """Legend entries for what has no single artist: moving outlines, joint markers."""
    if _moving(result):
        ax.plot([], [], color=OBSTACLE, lw=0.7, alpha=0.5, label="obstacle at snapshot times")
    ax.plot([], [], "o", ms=6, mfc=START, mec=START, ls="none", label="actuated joint")
    ax.plot([], [], "o", ms=6, mfc="white", mec=START, mew=1.6, ls="none", label="passive joint")


def _draw_goal_and_tip_path(ax: Axes, result: SimulationResult, dynamics: ArmDynamics) -> None:
    scenario = result.scenario
    n = scenario.n_joints
    goal = dynamics.joint_positions(np.asarray(scenario.goal[:n]))
    # On top of everything, thin, without joint markers: it often lies on the final arm.
    ax.plot(
        goal[:, 0], goal[:, 1], color=GOAL, lw=2.0, ls=(0, (4, 2.5)), zorder=7, label="goal $q_d$"
    )
    ax.plot(*goal[-1], "+", ms=9, mew=1.8, color=GOAL, zorder=7)
    tips = np.array([dynamics.joint_positions(q)[-1] for q in result.states[:, :n]])
    ax.plot(tips[:, 0], tips[:, 1], color=TIP, lw=1.4, zorder=3.5, label="tip path")


def _draw_snapshots(
    ax: Axes,
    result: SimulationResult,
    dynamics: ArmDynamics,
    rows: list[int],
    cmap: Any,
    norm: Any,
) -> None:
    """The arm at the snapshot rows (fading in time), then the start and the final arm."""
    n, dt = result.scenario.n_joints, result.scenario.time_step
    passive = frozenset(result.scenario.arm.passive)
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
    _draw_arm(ax, start, passive, colour=START, lw=3.2, ms=7, zorder=5.5, label="start (t = 0)")
    final = dynamics.joint_positions(result.states[-1, :n])
    _draw_arm(
        ax,
        final,
        passive,
        colour=cmap(1.0),
        lw=3.4,
        ms=7,
        zorder=6,
        label=f"final (t = {result.times[-1]:.2f} s)",
    )


def _draw_closest_approach(ax: Axes, result: SimulationResult, dynamics: ArmDynamics) -> None:
    """The arm nearest to an obstacle and the shortest segment; after a collision, a cross."""
    closest = _closest_approach(result)
    if closest is None:
        return
    n, dt = result.scenario.n_joints, result.scenario.time_step
    row, points = closest
    (px, py), (qx, qy) = points.p, points.q
    if result.outcome is Outcome.COLLISION and row == result.steps:
        # The arm of closest approach is the final one: mark where it hit instead.
        ax.plot(
            0.5 * (px + qx),
            0.5 * (py + qy),
            "X",
            ms=11,
            mfc=CLOSEST,
            mec="white",
            mew=1.0,
            zorder=8,
            ls="none",
            label=f"collision (t = {row * dt:.2f} s)",
        )
        return
    joints = dynamics.joint_positions(result.states[row, :n])
    _draw_arm(
        ax,
        joints,
        frozenset(result.scenario.arm.passive),
        colour=CLOSEST,
        lw=1.8,
        ls=":",
        ms=4.5,
        zorder=5.2,
        label=f"closest approach (t = {row * dt:.2f} s)",
    )
    ax.plot([px, qx], [py, qy], color=CLOSEST, lw=1.2, zorder=5.3)
    ax.plot([px, qx], [py, qy], "o", ms=2.5, color=CLOSEST, zorder=5.3)


def _style_workspace(ax: Axes, view: View) -> None:
    """The base (a grey block under joint 0), the limits, equal scales, labels and grid."""
    ax.plot(0.0, 0.0, "s", ms=10, mfc="#9a9a96", mec="#6a6a66", zorder=3.8)
    (x0, x1), (y0, y1) = view
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#ececec", lw=0.6, zorder=0)
    ax.set_axisbelow(True)


def _draw_summary(
    side: Axes, ax: Axes, result: SimulationResult, rows: list[int], d_r: float
) -> None:
    """The side column: the workspace legend, and a box with the outcome and the numbers."""
    dt = result.scenario.time_step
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
            f"outcome: {outcome_text(result)}",
            f"min clearance: {clearance}",
            f"$d_r$ = {d_r:g} m",
            f"energy E = {result.energy:.4g}",
            f"final q = {angles_text(result.final_angles)}",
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
        color=TEXT,
        linespacing=1.5,
        bbox={"boxstyle": "round,pad=0.5", "fc": "#f7f7f4", "ec": "#d0d0cc"},
    )


def _draw_time_bar(figure: Any, ax: Axes, cmap: Any, norm: Any) -> None:
    from matplotlib.cm import ScalarMappable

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


def _view(result: SimulationResult, dynamics: ArmDynamics, rows: list[int], d_r: float) -> View:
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
