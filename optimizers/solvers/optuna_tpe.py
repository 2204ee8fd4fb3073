"""Optuna's Tree-structured Parzen Estimator on the K genes: the solver ``optuna-tpe``.

What it is
    An established black-box optimiser from PyPI, used as a practitioner would:
    the sequence is K categorical variables ``g0`` .. ``g{K-1}``, each with the P PSCs as
    its choices, and Optuna's :class:`optuna.samplers.TPESampler` (Bergstra et al. 2011;
    Watanabe 2023) proposes them. Needs the ``blackbox`` extra
    (``pip install 'ua-env[blackbox]'``, Optuna >= 4); constructing the solver without it
    raises an ImportError that says so.

The algorithm
    The ask-and-tell interface of an in-memory study, in batches: ``batch_size`` trials are
    asked (with the constant liar, so that the trials of one batch differ), their sequences
    scored in one :meth:`~optimizers.solvers.base.Problem.evaluate` call, and told. The first
    ``n_startup_trials`` trials are uniformly random (Optuna's own startup); after them TPE
    splits the trials told so far into the best ``gamma`` fraction and the rest, fits a
    categorical Parzen estimator to each and asks for the sequence that maximises their
    ratio among its candidates. With ``multivariate`` the genes are modelled jointly (the
    value of gene i depends on its neighbours: a switch is a pair of genes), not one at a
    time.

    TPE proposes repeats as it converges: Problem memoises them, so a repeat costs no
    evaluation (it is told its known score). The search stops when the budget is spent or
    after ``max_repeats`` trials in a row that were all repeats.

Settings (constructor arguments; each checked, a bad one is a one-line ValueError)
    n_startup_trials: random trials before TPE starts (default 100: Optuna's 10 is for a
        handful of continuous variables; with K = 20-50 categorical genes the densities
        need ~ a hundred points to say anything, and 100 is 2 % of a budget of 5 000).
    n_ei_candidates: the candidates TPE draws per trial to pick from (default 24, Optuna's).
    multivariate: model the genes jointly (default True: measured better on ua-bench-v2
        than the independent TPE, docs/solvers.md).
    batch_size: trials asked per evaluate call (default 16).
    max_repeats: trials in a row that were all repeats before the search stops (default
        1 000).

Cost: TPE's own work grows with the trials told (each ask refits to all of them), so at a
budget of 5 000 the sampler, not the rollouts, takes most of the wall time (docs/solvers.md
gives the measured times). The sampler is seeded from the run's generator (``problem.rng``),
so a seed repeats a run; Optuna's log messages below WARNING are silenced during the solve.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.registry import register_solver
from ua_env.io.checks import check_int

__all__ = ["OptunaTPE", "import_optuna"]


def import_optuna():
    """The ``optuna`` module, or an ImportError naming the extra that provides it."""
    try:
        import optuna
    except ImportError as exc:
        raise ImportError(
            "the optuna-tpe solver needs the `blackbox` extra: pip install 'ua-env[blackbox]' "
            f"(import optuna failed: {exc})"
        ) from None
    return optuna


@register_solver
class OptunaTPE(Solver):
    """Optuna's TPE sampler on K categorical genes, asked and told in batches; see the
    module docstring (:mod:`optimizers.solvers.optuna_tpe`) for the algorithm and settings."""

    name = "optuna-tpe"

    def __init__(
        self,
        *,
        n_startup_trials: int = 100,
        n_ei_candidates: int = 24,
        multivariate: bool = True,
        batch_size: int = 16,
        max_repeats: int = 1_000,
    ):
        self.n_startup_trials = check_int("n_startup_trials", n_startup_trials, minimum=0)
        self.n_ei_candidates = check_int("n_ei_candidates", n_ei_candidates, minimum=1)
        if not isinstance(multivariate, bool):
            raise ValueError(f"multivariate must be true or false, got {multivariate!r}")
        self.multivariate = multivariate
        self.batch_size = check_int("batch_size", batch_size, minimum=1)
        self.max_repeats = check_int("max_repeats", max_repeats, minimum=1)
        import_optuna()  # fail now, with the extra's name, not in the middle of a board

    def default_budget(self, scenario) -> int:
        return 5_000

    def _search(self, problem: Problem) -> dict[str, Any]:
        optuna = import_optuna()
        k, p = problem.n_intervals, problem.n_controllers
        space = {
            f"g{i}": optuna.distributions.CategoricalDistribution(list(range(p))) for i in range(k)
        }
        verbosity = optuna.logging.get_verbosity()
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        trials = repeats = 0
        try:
            with warnings.catch_warnings():
                # multivariate and constant_liar are "experimental" in Optuna 4-5.
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                sampler = optuna.samplers.TPESampler(
                    seed=int(problem.rng.integers(0, 2**31 - 1)),
                    n_startup_trials=self.n_startup_trials,
                    n_ei_candidates=self.n_ei_candidates,
                    multivariate=self.multivariate,
                    constant_liar=True,
                )
                study = optuna.create_study(direction="minimize", sampler=sampler)
                while problem.remaining > 0 and repeats < self.max_repeats:
                    size = min(self.batch_size, problem.remaining)
                    asked = [study.ask(space) for _ in range(size)]
                    batch = np.array(
                        [[t.params[f"g{i}"] for i in range(k)] for t in asked], dtype=np.int64
                    )
                    before = problem.evaluations
                    scores = problem.evaluate(batch)
                    for trial, score in zip(asked, scores, strict=True):
                        study.tell(trial, float(score) if math.isfinite(score) else None)
                    trials += size
                    repeats = repeats + size if problem.evaluations == before else 0
        finally:
            optuna.logging.set_verbosity(verbosity)
        return {"trials": trials, "stopped_by_repeats": repeats >= self.max_repeats}
