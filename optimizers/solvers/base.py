"""The one interface every solver implements, and the bookkeeping it gets for free.

A solver searches for the PSC switching sequence with the lowest penalised score
(:mod:`ua_env.physics.outcome`) on one scenario. Subclasses write only :meth:`Solver._search`; the
public :meth:`Solver.solve` does everything else once, for all of them:

* resolves the scenario (name, path or object);
* seeds a :class:`numpy.random.Generator` and a :class:`random.Random` from ``seed``;
* gives the search a :class:`Problem` whose :meth:`Problem.evaluate` runs
  :func:`ua_env.simulate_batch`, counts evaluations against the budget, keeps the best
  sequence so far and a history of it (with the wall time of each entry), and calls the
  user's ``callback``;
* times the run and replays the best sequence with :func:`ua_env.simulate` into a
  :class:`SolveResult`.

An *evaluation* is one rollout of one sequence. Budgets are in evaluations, so solvers are
compared at equal cost whatever they do with them.

A *time limit* (``solve(..., time_limit=seconds)``, wall time; the field's convention, one
limit for every planner) is a deadline the :class:`Problem` checks where it checks the
budget: once it has passed, :meth:`Problem.evaluate` refuses new work as it refuses work
past the budget (:class:`TimeLimitReached`, a :class:`BudgetExhausted`), so every solver
honours it without code of its own and ends, as at the end of its budget, with its best so
far. The first evaluation is never refused (a solve always ends with a scored sequence), and
a batch that started before the deadline runs to its end. :attr:`SolveResult.stopped_by`
says what ended the solve: ``"budget"``, ``"time"``, or None (the solver stopped by its own
rule with budget and time left: generations done, a local optimum, a next batch larger than
the budget left). With the robust objective
(``solve(..., robust={...})``, :mod:`optimizers.solvers.robust`) a sequence is scored on M sampled
plants, and scoring it is still one evaluation.
"""

from __future__ import annotations

import abc
import math
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from optimizers.solvers.robust import BoundObjective, RobustObjective
from optimizers.solvers.solve_result import SolveResult
from ua_env.io.checks import check_int, check_number
from ua_env.rollouts.batch import simulate_batch, validate_sequences
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = [
    "STOPPED_BY",
    "BudgetExhausted",
    "Problem",
    "SolveResult",
    "Solver",
    "TimeLimitReached",
    "check_time_limit",
]

#: What can end a solve (:attr:`SolveResult.stopped_by`), None aside: the solver's own rule.
STOPPED_BY = ("budget", "time")


class BudgetExhausted(Exception):
    """Raised by :meth:`Problem.evaluate` when a search asks for more than its budget."""


class TimeLimitReached(BudgetExhausted):
    """Raised by :meth:`Problem.evaluate` when a search asks for new work after the
    deadline of its time limit (a :class:`BudgetExhausted`: what ends a search at the end
    of its budget ends it at the end of its time)."""


def check_time_limit(time_limit) -> float | None:
    """``time_limit`` as a float number of seconds (positive, finite), or None for none;
    ValueError otherwise."""
    if time_limit is None:
        return None
    return check_number("time_limit", time_limit, above=0)


@dataclass
class Progress:
    """What a ``callback`` receives after every batch of evaluations."""

    evaluations: int
    budget: int
    best_score: float
    best_sequence: np.ndarray


@dataclass
class Problem:
    """One scenario under search: evaluation with budget accounting and best-so-far.

    Attributes:
        scenario: the scenario being solved.
        budget: the most evaluations allowed.
        virtual_force: VSDM on (the paper's method) or off (its CTM comparison).
        rng: a NumPy generator seeded from the run's seed; use it, or ``py_random``, for
            every random choice so that a run repeats exactly.
        py_random: a :class:`random.Random` seeded from the same seed.
        history: (evaluations, best score so far) after every batch that evaluated
            something new.
        history_seconds: beside each entry of ``history``, the seconds since ``started``.
            A separate list, not a third element: ``history`` is a pure function of the
            seed (runs compare equal), the times are not.
        started: the :func:`time.perf_counter` reading the times count from (the start
            of the solve).
        time_limit: the solve's wall-time limit in seconds, or None for none.
        deadline: the :func:`time.perf_counter` reading after which no new work starts
            (``started + time_limit``; inf without a limit).
        stopped_by: ``"time"`` once the deadline refused work (:meth:`time_is_up`);
            :meth:`Solver.solve` fills in ``"budget"`` at the end.
    """

    scenario: Scenario
    budget: int
    virtual_force: bool
    rng: np.random.Generator
    py_random: random.Random
    callback: Callable[[Progress], Any] | None = None
    #: scores sequences instead of their nominal rollout (the robust objective,
    #: :mod:`optimizers.solvers.robust`); None: the nominal score.
    objective: BoundObjective | None = None
    evaluations: int = 0
    best_score: float = math.inf
    best_sequence: np.ndarray | None = None
    history: list[tuple[int, float]] = field(default_factory=list)
    history_seconds: list[float] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)
    time_limit: float | None = None
    deadline: float = math.inf
    stopped_by: str | None = None
    #: answer a sequence from memory, at no cost, when its first genes are those of a
    #: rollout that failed within them (:meth:`evaluate`); nominal objective only
    failed_prefixes: bool = False
    _memo: dict[bytes, float] = field(default_factory=dict, repr=False)
    _dead: dict[bytes, float] = field(default_factory=dict, repr=False)

    @property
    def n_intervals(self) -> int:
        """K, the length of a sequence."""
        return self.scenario.n_intervals

    @property
    def n_controllers(self) -> int:
        """P, the number of PSCs (valid genes are 0 .. P-1)."""
        return self.scenario.n_pscs

    @property
    def remaining(self) -> int:
        return self.budget - self.evaluations

    def evaluate(self, sequences, *, closing: bool = False) -> np.ndarray:
        """Penalised scores of the rows of ``sequences`` (B, K).

        Rollouts are deterministic, so a sequence seen before is answered from memory and
        costs nothing; each distinct new sequence is one evaluation, all of them run in one
        :func:`ua_env.simulate_batch` call. Raises :class:`BudgetExhausted` (evaluating
        nothing) if the new sequences exceed what is left of the budget, and
        :class:`TimeLimitReached` (evaluating nothing) if there are new sequences and the
        time is up (:meth:`time_is_up`). ``closing=True`` scores what a batch begun before
        the deadline produced (the path of an OMPL planning run the deadline cut short):
        the budget is checked, the deadline not.

        With ``failed_prefixes`` (the solver's setting of that name), a sequence whose first
        genes are those of an earlier rollout that failed within them is answered from
        memory too: it fails at the same step with the same score
        (:meth:`_record_failures` says why), so it costs no evaluation.
        """
        seqs = validate_sequences(sequences, self.n_intervals, self.n_controllers)
        keys = [row.tobytes() for row in seqs]
        new: dict[bytes, int] = {}
        for row, key in enumerate(keys):
            if key not in self._memo and key not in new and not self._known_failure(seqs[row]):
                new[key] = row
        self._check_budget(len(new))
        if new and not closing and self.time_is_up():
            raise TimeLimitReached(
                f"the time limit of {self.time_limit:g} s has passed: {len(new)} new "
                f"evaluations refused, {self.remaining} of {self.budget} left"
            )
        if new:
            rows = list(new.values())
            if self.objective is None:
                result = simulate_batch(
                    self.scenario, seqs[rows], virtual_force=self.virtual_force
                )
                scores = result.score
                if self.failed_prefixes:
                    self._record_failures(seqs[rows], result)
            else:
                scores = self.objective.scores(seqs[rows])
            self.evaluations += len(rows)
            for key, score in zip(new, scores, strict=True):
                self._memo[key] = float(score)
            best = int(np.argmin(scores))
            if scores[best] < self.best_score:
                self.best_score = float(scores[best])
                self.best_sequence = seqs[rows[best]].copy()
            self._record()
        return np.array([self._memo[key] for key in keys])

    def failed_prefix(self, sequence: np.ndarray) -> int:
        """With ``failed_prefixes``: the length of the shortest prefix of ``sequence`` (an
        int64 row) that a failed rollout ran on, so that ``sequence`` fails as it did; 0 if
        there is none (always, with the setting off)."""
        if self._dead:
            for end in range(1, len(sequence) + 1):
                if sequence[:end].tobytes() in self._dead:
                    return end
        return 0

    def _known_failure(self, sequence: np.ndarray) -> bool:
        """With ``failed_prefixes``: whether ``sequence`` starts with the genes of a rollout
        that failed within them; if so its score goes into the memory."""
        end = self.failed_prefix(sequence)
        if end:
            self._memo[sequence.tobytes()] = self._dead[sequence[:end].tobytes()]
        return bool(end)

    def _record_failures(self, seqs: np.ndarray, result) -> None:
        """Remember the genes each failed rollout of ``result`` ran on, with its score.
        Rollouts are causal and deterministic: every sequence that shares genes 0 .. j with
        a rollout that failed during interval j fails at the same step with the same
        energy, so the same score. A failure after k steps keeps genes 0 .. k // steps per
        interval (the next interval's too when it came at its first step, an inadmissible
        switch): at most one gene more than needed."""
        per = self.scenario.steps_per_interval
        rows = zip(seqs, result.completed, result.steps, result.score, strict=True)
        for row, completed, steps, score in rows:
            if not completed:
                end = min(len(row), int(steps) // per + 1)
                self._dead[row[:end].tobytes()] = float(score)

    def is_scored(self, sequence) -> bool:
        """Whether ``sequence`` (K genes) was scored before, so that :meth:`evaluate` would
        answer it from memory at no cost. Not checked: for a solver's own candidates."""
        return np.asarray(sequence, dtype=np.int64).tobytes() in self._memo

    def charge(self, n: int) -> None:
        """Count ``n`` evaluations made outside :meth:`evaluate` (a solver that runs
        rollouts of its own, such as PPO's training episodes).

        They count against the budget as :meth:`evaluate`'s do: :class:`BudgetExhausted`
        (charging nothing) if ``n`` is more than what is left. The best is unchanged (the
        rollouts' sequences are not known here). A positive ``n`` then records
        ``(evaluations, best score so far)`` in the history and reports it to the
        ``callback``, as an evaluated batch does -- once there is a best so far: before the
        first :meth:`evaluate` there is no best score to record (the history holds finite
        scores only), so the evaluations are counted and nothing is recorded.
        ``n`` is a non-negative integer. The time limit is not checked here: ``n`` books work
        already done (a solver that runs rollouts of its own checks :meth:`time_is_up`
        before starting more, or lets its next :meth:`evaluate` refuse it).
        """
        n = check_int("n", n, minimum=0)
        self._check_budget(n)
        if n == 0:
            return
        self.evaluations += n
        if self.best_sequence is not None:
            self._record()

    def time_is_up(self) -> bool:
        """Whether the deadline has passed and there is a best so far to end with (the
        first evaluation is never refused). True also records ``stopped_by = "time"``."""
        if self.best_sequence is None or time.perf_counter() < self.deadline:
            return False
        self.stopped_by = "time"
        return True

    def _record(self) -> None:
        """``(evaluations, best)`` into the history (its wall time into ``history_seconds``),
        and a :class:`Progress` to the callback."""
        self.history.append((self.evaluations, self.best_score))
        self.history_seconds.append(time.perf_counter() - self.started)
        if self.callback is not None:
            self.callback(
                Progress(self.evaluations, self.budget, self.best_score, self.best_sequence)
            )

    def _check_budget(self, n: int) -> None:
        if n > self.remaining:
            raise BudgetExhausted(
                f"{n} evaluations asked for, {self.remaining} left of {self.budget}"
            )

    def snapshot(self) -> dict[str, Any]:
        """The search's state as plain data (numbers and lists, JSON-ready but for an
        infinite ``best_score`` before any evaluation): what :meth:`restore` takes back,
        e.g. from a checkpoint. The scenario, budget and random generators are not in it.
        ``dead`` holds the failed prefixes with their scores (``failed_prefixes``), so that
        a resumed search answers from memory what the uninterrupted one would."""
        return {
            "evaluations": self.evaluations,
            "best_score": self.best_score,
            "best_sequence": None if self.best_sequence is None else self.best_sequence.tolist(),
            "history": [[int(e), float(score)] for e, score in self.history],
            "memo": _scored_rows(self._memo),
            "dead": _scored_rows(self._dead),
        }

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """Put back the state of :meth:`snapshot`: evaluations, best, history, the memory
        of evaluated sequences and of failed prefixes (none in a snapshot from before it
        was kept)."""
        best = snapshot["best_sequence"]
        self.evaluations = int(snapshot["evaluations"])
        self.best_score = float(snapshot["best_score"])
        self.best_sequence = None if best is None else np.asarray(best, dtype=np.int64)
        self.history = [(int(e), float(score)) for e, score in snapshot["history"]]
        # The restored entries' wall times were another process's clock: none are kept.
        self.history_seconds = []
        self._memo = _scored_keys(snapshot["memo"])
        self._dead = _scored_keys(snapshot.get("dead", []))


def _scored_rows(table: Mapping[bytes, float]) -> list[list]:
    """A memory of scored genes (keyed by their int64 bytes) as ``[[genes...], score]``
    pairs: how :meth:`Problem.snapshot` writes it."""
    return [[np.frombuffer(key, dtype=np.int64).tolist(), score] for key, score in table.items()]


def _scored_keys(rows) -> dict[bytes, float]:
    """:func:`_scored_rows` read back: the memory keyed by the genes' int64 bytes."""
    return {np.asarray(genes, dtype=np.int64).tobytes(): float(score) for genes, score in rows}


class Solver(abc.ABC):
    """Base class of every solver. Subclasses set ``name`` and implement :meth:`_search`.

    Hyperparameters are constructor arguments (explicit, typed, with defaults); the
    evolving state of a run lives in the :class:`Problem` and in :meth:`_search`'s locals.
    """

    #: the registry name, e.g. "ga"
    name: ClassVar[str] = ""
    #: a wall-time limit of the solver's own in seconds (None: none), met through the
    #: same deadline as ``solve``'s ``time_limit`` (the smaller wins)
    time_limit: float | None = None
    #: score a sequence that starts with the genes of a failed rollout from memory, at no cost
    #: (:meth:`Problem.evaluate`); a constructor setting of the search solvers, default off
    failed_prefixes: bool = False
    #: the settings the solver gained after leaderboard rows were first written, each with
    #: the value that does what it did before (``{"failed_prefixes": False}``): a stored row
    #: that lacks one ran as if with it
    #: (:func:`optimizers.benchmark.leaderboard.jobs.stale_settings`)
    ADDED_SETTINGS: ClassVar[Mapping[str, Any]] = {}

    def default_budget(self, scenario: Scenario) -> int:
        """Evaluations used when ``solve`` gets ``budget=None``."""
        return 30_000

    def solve(
        self,
        scenario: Scenario | str | Path,
        *,
        budget: int | None = None,
        seed: int = 0,
        virtual_force: bool = True,
        callback: Callable[[Progress], Any] | None = None,
        robust: RobustObjective | Mapping[str, Any] | None = None,
        time_limit: float | None = None,
    ) -> SolveResult:
        """Search ``scenario`` with at most ``budget`` evaluations; see the module docstring.

        ``time_limit``: seconds of wall time after which no new work starts (positive, or
        None for none); a solver with a ``time_limit`` setting of its own (the OMPL
        planners) runs to the smaller of the two.

        ``robust``: score sequences by the robust objective of :mod:`optimizers.solvers.robust`
        (M training plants drawn from ``seed``). The result's ``rollout`` is still the
        nominal replay; ``extra["robust"]`` holds the options, the best robust score and
        the rollouts run.
        """
        scenario = load_scenario(scenario)
        if budget is None:
            budget = self.default_budget(scenario)
        budget = check_int("budget", budget, minimum=1)
        seed = check_int("seed", seed, minimum=0)
        limits = [t for t in (check_time_limit(time_limit), self.time_limit) if t is not None]
        problem = Problem(
            scenario=scenario,
            budget=budget,
            virtual_force=bool(virtual_force),
            rng=np.random.default_rng(seed),
            py_random=random.Random(seed),
            callback=callback,
            time_limit=min(limits) if limits else None,
        )
        options = None if robust is None else RobustObjective.parse(robust)
        # the robust objective scores M perturbed plants: one plant's failure says nothing
        problem.failed_prefixes = bool(self.failed_prefixes) and options is None
        if options is not None:
            problem.objective = options.bind(scenario, seed, virtual_force=virtual_force)
        start = problem.started = time.perf_counter()
        if problem.time_limit is not None:
            problem.deadline = start + problem.time_limit
        exhausted = False
        try:
            extra = self._search(problem) or {}
        except BudgetExhausted:  # also TimeLimitReached: stopped_by says which
            extra = {}
            exhausted = True
        if problem.stopped_by is None and (exhausted or problem.remaining == 0):
            problem.stopped_by = "budget"
        if problem.best_sequence is None:
            raise RuntimeError(f"solver {self.name!r} finished without evaluating any sequence")
        rollout = simulate(scenario, problem.best_sequence, virtual_force=virtual_force)
        if options is not None:
            extra = {
                **extra,
                "robust": {
                    **options.to_dict(),
                    "best_score": problem.best_score,
                    "rollouts": problem.evaluations * options.models,
                },
            }
        return SolveResult(
            solver=self.name,
            sequence=problem.best_sequence,
            rollout=rollout,
            evaluations=problem.evaluations,
            wall_time=time.perf_counter() - start,
            seed=seed,
            history=problem.history,
            extra=extra,
            history_seconds=problem.history_seconds,
            budget=budget,
            time_limit=problem.time_limit,
            stopped_by=problem.stopped_by,
        )

    @abc.abstractmethod
    def _search(self, problem: Problem) -> dict[str, Any] | None:
        """Search using ``problem.evaluate``; return solver-specific extras (or None).

        Stop when ``problem.remaining`` is too small for another batch; an evaluate call
        past the budget raises :class:`BudgetExhausted`, which ``solve`` treats as the end.
        """
