"""Closed-loop receding-horizon control, the solver ``mpc``
(:mod:`~optimizers.solvers.mpc.nominal_solver`): the controller
(:mod:`~optimizers.solvers.mpc.solver`) and its search over the rest of a plan
(:mod:`~optimizers.solvers.mpc.rest_search`), the controllers it tells the arm's from
(:mod:`~optimizers.solvers.mpc.controller_delay`), its settings
(:mod:`~optimizers.solvers.mpc.settings`), the arm identification it can run
(:mod:`~optimizers.solvers.mpc.estimation`), the predicted measurements that identification
weighs (:mod:`~optimizers.solvers.mpc.prediction`) and one controller per plant for
:func:`ua_env.evaluate_robustness` (:mod:`~optimizers.solvers.mpc.batch`).
"""

from optimizers.solvers.mpc.nominal_solver import MPC
from optimizers.solvers.mpc.settings import MPCSettings
from optimizers.solvers.mpc.solver import MPCPolicy

__all__ = ["MPC", "MPCPolicy", "MPCSettings"]
