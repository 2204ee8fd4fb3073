"""Drawing the arm, its obstacles and its path: frames for humans, arrays for videos.

:class:`ArmRenderer` draws one frame of a rollout with pygame, either into an off-screen
surface that it returns as an RGB array (``mode="rgb_array"``) or into a window
(``mode="human"``). The environment's ``render()`` uses it; so can anyone holding a
scenario and a state trajectory::

    from ua_env import load_scenario, simulate
    from ua_env.viz.render import render_frames, save_animation

    scenario = load_scenario("paper")
    result = simulate(scenario, [2] * scenario.n_intervals)
    save_animation(render_frames(scenario, result.states), "paper.gif", fps=20)

What a frame shows, back to front:

* a light background with a faint grid, the axes through the base and the reach circle
  (radius = the arm's reach, the farthest the tip can get);
* the goal configuration as a faint green "ghost" arm (its passive joints hollow);
* every obstacle's *dangerous zone* (the obstacle grown by ``vsdm.danger_distance`` d_r,
  where the virtual spring-damper acts) as a translucent amber band with an outline;
* the obstacles themselves, filled red, at their position at the frame's time;
* the path of the end effector (tip) over the trajectory so far, in blue;
* the arm: links as thick dark capsules, actuated joints as filled blue discs, passive
  joints as hollow rings, the base as a small fixed grey block, the tip as a dark dot;
* the time (top left), the scenario name (top right) and a one-line legend (bottom);
  text is skipped if ``pygame.font`` cannot start.

pygame is an optional dependency (``pip install "ua-env[render]"``), imported on the first
:class:`ArmRenderer`; importing this module costs nothing. ``rgb_array`` mode never opens a
display, so it works on headless machines as it is.

The code lives in :mod:`~ua_env.viz.arm_renderer` (one frame) and
:mod:`~ua_env.viz.animation` (whole trajectories, GIF files); this module is their documented
import path.
"""

from __future__ import annotations

from ua_env.viz.animation import render_frames, save_animation, status_lines
from ua_env.viz.arm_renderer import COLORS, ArmRenderer

__all__ = ["COLORS", "ArmRenderer", "render_frames", "save_animation", "status_lines"]
