"""Closed-loop receding-horizon control, the solver ``mpc``: the controller
(:mod:`~optimizers.solvers.mpc.solver`) and its search over the rest of a plan
(:mod:`~optimizers.solvers.mpc.rest_search`), its settings
(:mod:`~optimizers.solvers.mpc.settings`), the arm identification it can run
(:mod:`~optimizers.solvers.mpc.estimation`), the predicted measurements that identification
weighs (:mod:`~optimizers.solvers.mpc.prediction`) and one controller per plant for
:func:`ua_env.evaluate_robustness` (:mod:`~optimizers.solvers.mpc.batch`).
"""

from optimizers.solvers.mpc.settings import MPCSettings
from optimizers.solvers.mpc.solver import MPC, MPCPolicy

__all__ = ["MPC", "MPCPolicy", "MPCSettings"]
