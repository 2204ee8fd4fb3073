"""Figures of rollouts, written as PNG files (a solver's convergence: :mod:`optimizers.figures`).

Three functions, each of which draws one figure, saves it and returns the path written:

* :func:`plot_joint_angles` -- the joint angles q_i(t) against their goals, the PSC that
  was active in every switching interval, and the actuated torques (the paper's Fig. 5
  and 7);
* :func:`plot_motion_diagram` -- a stroboscopic picture of the arm moving past the
  obstacles, with the tip's path, the dangerous zones and the closest approach (the
  paper's Fig. 6 and 8);
* :func:`plot_comparison` -- the joint angles of several rollouts on one figure, one panel
  per joint (for example the VSDM against the CTM, Fig. 5 against Fig. 7);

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

from ua_env.viz.figure_common import DPI
from ua_env.viz.joint_angles import plot_comparison, plot_joint_angles
from ua_env.viz.motion_diagram import plot_motion_diagram

__all__ = ["DPI", "plot_comparison", "plot_joint_angles", "plot_motion_diagram"]
