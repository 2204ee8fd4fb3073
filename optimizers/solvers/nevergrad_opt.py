"""Nevergrad's discrete optimisers on the K genes: the solver ``nevergrad``.

What it is
    An established black-box optimiser from PyPI, Meta's nevergrad (Rapin and Teytaud
    2018), with one of its discrete optimisers: by default
    ``PortfolioDiscreteOnePlusOne``, the (1+1) evolution strategy whose every mutation
    redraws a uniformly random number of genes (the "portfolio" of mutation rates of
    arXiv:1606.05551, which nevergrad's code cites), chosen among the
    optimisers of :data:`OPTIMIZERS` on data outside the board (docs/solvers.md): on
    validation seeds 100-104 of the four ``ua-bench-v3`` scenarios where the board's runs
    missed the goal, none of the others reached it in more runs. Needs the
    ``blackbox`` extra (``pip install 'ua-env[blackbox]'``, nevergrad 1.0.12);
    constructing the solver without it raises an ImportError that says so.

The variables
    The sequence is a K-vector of reals (``ng.p.Array``), one per gene; a gene is the bin
    its value falls in among P bins of equal probability under the standard normal
    distribution (nevergrad's own rule for a discrete variable,
    ``nevergrad.parametrization.discretization.threshold_discretization``). The discrete
    mutation of these optimisers draws a mutated coordinate afresh from the standard
    normal, so a mutated gene takes a uniformly random PSC. (A ``TransitionChoice``
    parametrization would instead move each mutated gene to another PSC, at several times
    the optimiser's cost per candidate, which is already above a rollout's.)

The algorithm
    Ask and tell in batches: ``batch_size`` candidates are asked (the optimiser's
    ``num_workers``, so the (1+1) strategy proposes that many mutants of its parent before
    hearing of any), decoded, scored in one
    :meth:`~optimizers.solvers.base.Problem.evaluate` call, and told. Problem memoises
    sequences, so a repeat costs no evaluation and is told its known score. The search stops
    when the budget is spent or after ``max_repeats`` candidates in a row that were all
    repeats.

Restarts
    A (1+1) strategy converges: once its parent is a local optimum, it proposes mutants of
    that parent until the budget ends (on ``ua-bench-v3``'s ``middle-circle`` it returned
    the same plan, 0.6 rad short of the goal, at 10 000 evaluations as at 5 000). After
    ``restart_after`` evaluations in a row that did not better the current optimiser's best,
    a fresh optimiser of the same kind starts from the beginning (a new parametrization,
    seeded from the run's generator, and what is left of the budget); the result is the
    best over every restart (:class:`~optimizers.solvers.base.Problem` keeps it). The
    candidates told since the restart are the new optimiser's only knowledge, so it
    explores afresh; the run of repeats that stops the search counts across restarts. Each
    optimiser's run is a round of :func:`optimizers.solvers.restarts.rounds` with
    ``stall_after = restart_after`` (the restart mechanism ``annealing`` and ``mcts`` use
    to share a budget).

Settings (constructor arguments; each checked, a bad one is a one-line ValueError)
    optimizer: a name of :data:`OPTIMIZERS` (default ``"PortfolioDiscreteOnePlusOne"``).
    batch_size: candidates asked per evaluate call (default 16).
    max_repeats: candidates in a row that were all repeats before the search stops
        (default 1 000).
    restart_after: evaluations without a better score of the current optimiser before a
        fresh one starts (see Restarts), or None: never restart (default 2 000: on
        validation seeds 100-102 of the four ``ua-bench-v3`` scenarios where the board's
        runs missed the goal, 8 of 12 runs reached it, 6 of 12 without restarts and with
        restarts after 1 000; docs/solvers.md).
    failed_prefixes: a sequence that starts with the genes of a rollout that failed within
        them is scored from memory at no cost
        (:attr:`optimizers.solvers.base.Solver.failed_prefixes`; default True since
        2026-12-24, with ``repair`` and ``max_asked``; False: the search before them, bit
        for bit). Alone it reached the goal in more validation runs (``four-segment``
        100-109: 8 of 10 against 5), but a job took 2.6-4.6 times as long: the free
        candidates are asked and told all the same, and nevergrad's own work per candidate
        costs more than the rollout it saves (docs/solvers.md); ``repair`` asks fewer.
    polish: the share of the budget kept from the optimisers for ``receding``'s iterated
        local search from the best at the end (:func:`~optimizers.solvers.restarts.polish_best`;
        0 <= polish < 1; default 0.1 since 2026-12-24; 0: none, the search before it, bit
        for bit). The optimisers find a plan near the goal, the descent finishes it: on
        validation seeds 100-109 of the four ``ua-bench-v3`` scenarios where the board's
        runs missed the goal, 0.1 reached it in 30 of 40 runs, 0 in 25 (one run lost,
        six gained; 0.2: 13 of 20 against 12 on seeds 100-104, two lost), with E x 0.969
        where both reach; elsewhere no run lost, E x 0.99 (docs/solvers.md).
    repair: with ``failed_prefixes``, redraw the gene at which an asked candidate would
        repeat a known failure among the PSCs not known to fail there
        (:func:`repair_failing_genes`) and tell nevergrad the candidate that ran, so that
        it asks about one candidate an evaluation, not several (default True since
        2026-12-24; False: the search before it, bit for bit; without ``failed_prefixes``
        it changes nothing). On ``last-polygon`` its repaired candidates keep repeating
        known sequences, so that nevergrad asks up to 300 000 candidates a job: hence
        ``max_asked``. With both, on validation seeds 100-109 of the four ``ua-bench-v3``
        scenarios where the board's runs missed the goal, 37 of 40 runs reached it against
        30 (three lost, ten gained), at E x 0.721 where both reach; elsewhere no run lost,
        E x 1.00 (docs/solvers.md).
    max_asked: no new batch is asked once ``max_asked`` x the budget candidates were asked
        in all, repeats and known failures included (a number >= 1, or None: no limit;
        default 4 since 2026-12-24, None before; the last batch may pass it by less than
        ``batch_size``); the optimisers
        then stop and the polish has what is left of the budget. A bound on
        nevergrad's own work (0.68 ms a candidate), where it asks many candidates an
        evaluation (with ``repair`` on ``last-polygon``, above).

Seeding: the parametrization's ``random_state`` (the one generator nevergrad's optimisers
draw from) is seeded from the run's generator (``problem.rng``), so a seed repeats a run.
"""

from __future__ import annotations

import functools
import math
from typing import Any, ClassVar

import numpy as np

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.registry import register_solver
from optimizers.solvers.restarts import Round, check_polish, polish_best, rounds
from ua_env.io.checks import check_bool, check_int, check_number

__all__ = ["OPTIMIZERS", "NevergradSolver", "import_nevergrad"]

#: The optimisers of nevergrad's registry that the solver offers: its (1+1) strategies with
#: a discrete mutation (the plain one, Lengler's, the portfolio, the portfolio with
#: recombination, the double fast GA's) and its differential evolutions for discrete
#: variables (``DiscreteDE``: crossover rate 1/K; ``TwoPointsDE``: two-point crossover),
#: each under its registry name and nevergrad's own settings.
OPTIMIZERS = (
    "DiscreteDE",
    "DiscreteLenglerOnePlusOne",
    "DiscreteOnePlusOne",
    "DoubleFastGADiscreteOnePlusOne",
    "PortfolioDiscreteOnePlusOne",
    "RecombiningPortfolioDiscreteOnePlusOne",
    "TwoPointsDE",
)


def import_nevergrad():
    """The ``nevergrad`` module, or an ImportError naming the extra that provides it."""
    try:
        import nevergrad
    except ImportError as exc:
        raise ImportError(
            "the nevergrad solver needs the `blackbox` extra: pip install 'ua-env[blackbox]' "
            f"(import nevergrad failed: {exc})"
        ) from None
    return nevergrad


def decode(data: np.ndarray, n_controllers: int) -> np.ndarray:
    """The PSC sequences (B, K) of nevergrad's coordinates ``data`` (B, K): each coordinate's
    bin among ``n_controllers`` of equal normal probability (nevergrad's own rule)."""
    from nevergrad.parametrization.discretization import threshold_discretization

    flat = threshold_discretization(data.ravel(), arity=n_controllers)
    return np.asarray(flat, dtype=np.int64).reshape(data.shape)


def repair_failing_genes(problem: Problem, row: np.ndarray, coordinates: np.ndarray) -> bool:
    """Redraw, in place, the gene at which ``row`` would repeat a known failure, among the
    PSCs not known to fail there (uniformly, the run's generator), and its coordinate in
    ``coordinates`` (the middle of that PSC's bin, which decodes to it), gene after gene
    from the first, until no known failure is left or a gene has no such PSC (the row is
    then left to be scored from memory). Returns whether anything changed."""
    n = problem.n_controllers
    changed = False
    for _ in range(len(row)):
        end = problem.failed_prefix(row)
        if not end:
            break
        gene, trial = end - 1, row[:end].copy()
        untried = []
        for psc in range(n):
            trial[gene] = psc  # no shorter prefix of it fails: end was the shortest
            if not problem.failed_prefix(trial):
                untried.append(psc)
        if not untried:
            break
        row[gene] = untried[int(problem.rng.integers(len(untried)))]
        coordinates[gene] = _bin_middle(int(row[gene]), n)
        changed = True
    return changed


@functools.cache
def _bin_middle(psc: int, n_controllers: int) -> float:
    """The coordinate in the middle (in probability) of ``psc``'s bin: decodes to ``psc``."""
    from scipy.stats import norm

    return float(norm.ppf((psc + 0.5) / n_controllers))


@register_solver
class NevergradSolver(Solver):
    """A nevergrad discrete (1+1) strategy on K genes, asked and told in batches; see the
    module docstring (:mod:`optimizers.solvers.nevergrad_opt`) for the encoding and
    settings."""

    name = "nevergrad"
    #: what a leaderboard row from before these settings existed ran with (``stale_settings``)
    ADDED_SETTINGS: ClassVar[dict[str, Any]] = {"failed_prefixes": False, "polish": 0.0,
                                                "repair": False, "max_asked": None}  # fmt: skip

    def __init__(
        self,
        *,
        optimizer: str = "PortfolioDiscreteOnePlusOne",
        batch_size: int = 16,
        max_repeats: int = 1_000,
        restart_after: int | None = 2_000,
        failed_prefixes: bool = True,
        polish: float = 0.1,
        repair: bool = True,
        max_asked: float | None = 4.0,
    ):
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {optimizer!r}")
        self.optimizer = optimizer
        self.batch_size = check_int("batch_size", batch_size, minimum=1)
        self.max_repeats = check_int("max_repeats", max_repeats, minimum=1)
        self.restart_after = (
            None if restart_after is None else check_int("restart_after", restart_after, minimum=1)
        )
        self.failed_prefixes = check_bool("failed_prefixes", failed_prefixes, error=ValueError)
        self.polish = check_polish(polish)
        self.repair = check_bool("repair", repair, error=ValueError)
        self.max_asked = (
            None if max_asked is None else check_number("max_asked", max_asked, minimum=1)
        )
        import_nevergrad()  # fail now, with the extra's name, not in the middle of a board

    def default_budget(self, scenario) -> int:
        return 5_000

    def _optimizer(self, ng, run: Round):
        """A fresh optimiser for what is left of the budget, its generator seeded from the
        run's."""
        parametrization = ng.p.Array(shape=(run.problem.n_intervals,))
        parametrization.random_state = np.random.RandomState(
            int(run.problem.rng.integers(0, 2**32 - 1))
        )
        return ng.optimizers.registry[self.optimizer](
            parametrization=parametrization, budget=run.remaining, num_workers=self.batch_size
        )

    def _search(self, problem: Problem) -> dict[str, Any]:
        ng = import_nevergrad()
        asked_total = repeats = optimizers = repaired = 0
        ask_limit = math.inf if self.max_asked is None else self.max_asked * problem.budget
        # One round per optimiser: a round ends when restart_after evaluations in a row
        # did not better its best, and the next one has all that is left.
        reserve = round(self.polish * problem.remaining)
        for run in rounds(problem, 0, reserve, stall_after=self.restart_after):
            optimizer = self._optimizer(ng, run)
            optimizers += 1
            while run.remaining > 0 and repeats < self.max_repeats and asked_total < ask_limit:
                size = min(self.batch_size, run.remaining)
                asked = [optimizer.ask() for _ in range(size)]
                data = np.array([c.value for c in asked])
                batch = decode(data, problem.n_controllers)
                if self.repair:
                    for i, (row, coordinates) in enumerate(zip(batch, data, strict=True)):
                        if repair_failing_genes(problem, row, coordinates):
                            # an asked candidate is frozen: nevergrad is told the one that
                            # ran, as a candidate it did not ask for
                            asked[i] = asked[i].spawn_child(new_value=coordinates)
                            repaired += 1
                before = problem.evaluations
                scores = run.evaluate(batch)
                for candidate, score in zip(asked, scores, strict=True):
                    optimizer.tell(candidate, float(score))
                asked_total += size
                repeats = repeats + size if problem.evaluations == before else 0
            if repeats >= self.max_repeats or asked_total >= ask_limit:
                break
        extra = {"repaired": repaired} if self.repair else {}
        if self.max_asked is not None:
            extra["stopped_by_asks"] = asked_total >= ask_limit
        if self.polish and problem.remaining > 0:  # the reserve: a descent from the best
            extra["polish_improvements"] = polish_best(problem)
        return {
            **extra,
            "optimizer": self.optimizer,
            "nevergrad_version": ng.__version__,
            "asked": asked_total,
            "restarts": max(optimizers - 1, 0),
            "stopped_by_repeats": repeats >= self.max_repeats,
        }
