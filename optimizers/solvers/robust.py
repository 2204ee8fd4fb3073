"""The robust objective: score a sequence on M sampled training plants (docs/solvers.md,
"Robust objective"; docs/robustness.md).

``Solver.solve(scenario, robust={...})`` makes the :class:`~optimizers.solvers.base.Problem` score
each sequence by a statistic of its penalised score over M true plants drawn once per run
from the run's seed (:func:`ua_env.sample_models`, training draws: never the held-out set),
instead of by its one nominal rollout:

* ``models`` (M, default 16): how many plants;
* ``statistic`` (``"mean"``, the default, or ``"cvar"``) and ``alpha`` (0.9): the mean of
  the M scores, or their CVaR at ``alpha`` (the mean of the worst ceil((1 - alpha) M));
* ``clearance_margin`` [m] (default 0): a completed rollout whose min clearance d is below
  the margin pays ``N C (margin - d) / margin`` on top of its energy (C the step-cost
  bound of :mod:`ua_env.physics.outcome`): a graze costs up to what a failure does;
* ``plant`` (``"physical"``, the default, ``"paper"``, or ``None`` to keep the scenario's):
  the plant the sampled arms run; on the paper plant a draw is the scenario with the
  draw's arm on the paper's model (:func:`optimizers.solvers.paper_draws.sample_paper_models`:
  parameter error only, no friction or noise);
* ``uncertainty`` (a table or :class:`~ua_env.Uncertainty`; default the scenario's): the
  ranges to draw from.

Budget: one sequence scored is **one evaluation**, as on the nominal objective (it runs M
rollouts; ``SolveResult.extra["robust"]["rollouts"]`` says how many). So solvers keep their
budgets and hyperparameters, and a robust run costs about M times the wall time of a
nominal one. Without ``robust`` nothing changes: the nominal path is the same code.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from optimizers.solvers.paper_draws import sample_true_arms
from ua_env.io.checks import check_number
from ua_env.physics.model_batch import ModelBatch, batch_rows, take_rows
from ua_env.rollouts.batch import simulate_batch
from ua_env.rollouts.robustness import cvar
from ua_env.scenarios.plant import PLANT_KINDS
from ua_env.scenarios.scenario import Scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["BoundObjective", "RobustObjective"]

_KEYS = ("models", "statistic", "alpha", "clearance_margin", "plant", "uncertainty")


@dataclass(frozen=True)
class RobustObjective:
    """The options of the robust objective (see the module docstring)."""

    models: int = 16
    statistic: str = "mean"
    alpha: float = 0.9
    clearance_margin: float = 0.0
    plant: str | None = "physical"
    uncertainty: Uncertainty | None = None

    def __post_init__(self) -> None:
        if isinstance(self.models, bool) or not isinstance(self.models, int) or self.models < 1:
            raise ValueError(f"robust.models must be an integer >= 1, got {self.models!r}")
        if self.statistic not in ("mean", "cvar"):
            raise ValueError(f"robust.statistic must be 'mean' or 'cvar', got {self.statistic!r}")
        check_number("robust.alpha", self.alpha, minimum=0, below=1)
        check_number("robust.clearance_margin", self.clearance_margin, minimum=0)
        if self.plant is not None and self.plant not in PLANT_KINDS:
            raise ValueError(
                f"robust.plant must be 'physical', 'paper' or None, got {self.plant!r}"
            )
        if self.uncertainty is not None:
            object.__setattr__(self, "uncertainty", Uncertainty.from_dict(self.uncertainty))

    @classmethod
    def parse(cls, value: RobustObjective | Mapping[str, Any]) -> RobustObjective:
        """From a dict of options (unknown keys are errors)."""
        if isinstance(value, RobustObjective):
            return value
        if not isinstance(value, Mapping):
            raise TypeError(f"robust must be a dict of options, got {type(value).__name__}")
        unknown = sorted(set(value) - set(_KEYS))
        if unknown:
            raise ValueError(f"unknown robust option(s) {unknown}; allowed are {list(_KEYS)}")
        return cls(**value)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["uncertainty"] = None if self.uncertainty is None else self.uncertainty.to_dict()
        return out

    def bind(self, scenario: Scenario, seed: int, *, virtual_force: bool = True) -> BoundObjective:
        """The objective of one run: its M training plants drawn from ``seed``."""
        if self.plant is not None and scenario.plant != self.plant:
            scenario = dataclasses.replace(scenario, plant=self.plant)
        models = sample_true_arms(scenario, self.models, seed, uncertainty=self.uncertainty)
        return BoundObjective(self, models, bool(virtual_force))


@dataclass(frozen=True)
class BoundObjective:
    """A :class:`RobustObjective` with its plants: ``scores(sequences)`` -> (B,) scores."""

    options: RobustObjective
    models: ModelBatch
    virtual_force: bool

    def rollout_scores(self, sequences: np.ndarray) -> np.ndarray:
        """(B, M) per-plant scores (clearance penalty included) of the (B, K) sequences."""
        m = batch_rows(self.models)
        b = sequences.shape[0]
        tiled = take_rows(self.models, np.tile(np.arange(m), b))
        result = simulate_batch(
            tiled, np.repeat(sequences, m, axis=0), virtual_force=self.virtual_force
        )
        score = result.score.copy()
        margin = self.options.clearance_margin
        if margin > 0:
            short = result.reached_goal & (result.min_clearance < margin)  # misses rank below
            charge = self.models.n_steps[0] * np.concatenate([self.models.step_cost_bound] * b)
            score[short] += charge[short] * (margin - result.min_clearance[short]) / margin
        return score.reshape(b, m)

    def scores(self, sequences: np.ndarray) -> np.ndarray:
        """The statistic of each sequence's scores over the M plants."""
        per_plant = self.rollout_scores(sequences)
        if self.options.statistic == "mean":
            return per_plant.mean(axis=1)
        return np.array([cvar(row, self.options.alpha) for row in per_plant])
