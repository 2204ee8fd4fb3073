"""MPC on a batch of sampled plants: :class:`MPCBatchPolicy`, the closed-loop policy that
:func:`ua_env.evaluate_robustness` plays (docs/robustness.md, "Closed loop: mpc").

``evaluate_robustness`` calls a policy once per switching interval with the measured
states of all draws still running; :class:`optimizers.solvers.mpc.solver.MPCPolicy` controls one
arm. This adapter keeps one controller per draw, so MPC and the open-loop plans are evaluated by the
same code, on the same draws and with the same sensor noise
(``benchmarks/bench_mpc.py``).
"""

from __future__ import annotations

import numpy as np

from optimizers.solvers.mpc.solver import MPCPolicy
from ua_env.scenarios.scenario import load_scenario

__all__ = ["MPCBatchPolicy"]


class MPCBatchPolicy:
    """MPC on many plants at once, as a closed-loop policy of
    :func:`ua_env.evaluate_robustness`: one :class:`MPCPolicy` controller per draw.

    ``MPCBatchPolicy(scenario, policy, initial=...)``: at interval 0 the policy is reset on
    the nominal ``scenario`` (its first plan made once, warm-started from ``initial``) and
    forked (:meth:`MPCPolicy.fork`) into one controller per draw; at each interval every
    draw still running replans from its own measured state. So each draw's run is exactly
    ``policy``'s run after a fresh reset on that draw, and the batch policy can be passed
    to ``evaluate_robustness`` again (interval 0 starts over). After an evaluation,
    ``controllers`` maps each draw to its controller (``plan``, ``replan_seconds``) and
    :attr:`replan_seconds` holds all the replanning times.
    """

    wants_rows = True  # evaluate_robustness passes the draws' indices

    def __init__(self, scenario, policy: MPCPolicy | None = None, *, initial=None):
        self.scenario = load_scenario(scenario)
        self.policy = MPCPolicy() if policy is None else policy
        self.initial = None if initial is None else [int(g) for g in initial]
        self.controllers: dict[int, MPCPolicy] = {}

    def __call__(self, observations, measured, interval: int, rows=None) -> np.ndarray:
        measured = np.asarray(measured, dtype=np.float64)
        rows = np.arange(len(measured)) if rows is None else np.asarray(rows)
        if rows.shape != (len(measured),):
            raise ValueError(f"rows must give one draw per measured state, got {rows.shape}")
        if interval == 0:
            self.policy.reset(self.scenario, initial=self.initial)
            self.controllers = {int(r): self.policy.fork() for r in rows}
        missing = [int(r) for r in rows if int(r) not in self.controllers]
        if missing:
            raise ValueError(f"draws {missing} did not start at interval 0")
        return np.array(
            [
                self.controllers[int(r)](state, interval)
                for r, state in zip(rows, measured, strict=True)
            ],
            dtype=np.int64,
        )

    @property
    def replan_seconds(self) -> list[float]:
        """The wall time of every replanning of the last evaluation, draw by draw."""
        return [t for c in self.controllers.values() for t in c.replan_seconds]
