"""What a solve returns: :class:`SolveResult`, the best sequence, its replay, the
evaluations and time spent and the history of the best (:meth:`optimizers.solvers.base.
Solver.solve` makes it; ``optimizers.solvers.base`` exports it too)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ua_env.rollouts.simulate import SimulationResult

__all__ = ["SolveResult"]


@dataclass(frozen=True)
class SolveResult:
    """What a solver found.

    Attributes:
        solver: the registry name of the solver.
        sequence: the best PSC sequence found, shape (K,).
        rollout: its replay with :func:`ua_env.simulate` (outcome, energy, trajectory...).
        evaluations: rollouts spent.
        wall_time: seconds for the whole solve.
        seed: the seed of the run.
        history: (evaluations, best score so far) after every evaluated batch.
        history_seconds: the seconds since the solve started at each entry of ``history``.
        extra: solver-specific details (e.g. the GA's logbook).
        budget: the evaluations allowed.
        time_limit: the wall-time limit in seconds, or None for none.
        stopped_by: what ended the solve: ``"budget"`` (spent, or a request past it
            refused), ``"time"`` (the time limit refused new work), or None (the solver
            stopped by its own rule); see the module docstring.
    """

    solver: str
    sequence: np.ndarray
    rollout: SimulationResult
    evaluations: int
    wall_time: float
    seed: int
    history: list[tuple[int, float]]
    extra: dict[str, Any] = field(default_factory=dict)
    history_seconds: list[float] = field(default_factory=list)
    budget: int | None = None
    time_limit: float | None = None
    stopped_by: str | None = None

    def timed_history(self) -> list[list[float]]:
        """``[[evaluations, best score, seconds], ...]``: the history with its wall times
        (what a leaderboard row stores).

        Seconds are None where none were recorded: the entries a run resumed from a
        checkpoint inherited, which come first (their clock was another process's).
        """
        seconds = list(self.history_seconds)
        seconds = [None] * (len(self.history) - len(seconds)) + seconds
        return [[int(e), float(s), t] for (e, s), t in zip(self.history, seconds, strict=True)]

    @property
    def score(self) -> float:
        return self.rollout.score

    @property
    def energy(self) -> float:
        return self.rollout.energy

    @property
    def outcome(self):
        return self.rollout.outcome

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``best`` block of ``result.json``)."""
        return {
            "solver": self.solver,
            "seed": self.seed,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time,
            "budget": self.budget,
            "time_limit": self.time_limit,
            "stopped_by": self.stopped_by,
            "best": self.rollout.to_dict(),
            "history": [[int(e), float(s)] for e, s in self.history],
        }
