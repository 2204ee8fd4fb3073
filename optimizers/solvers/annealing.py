"""Simulated annealing over PSC sequences: the solver ``annealing``.

What it is
    The textbook Metropolis chain with a cooling temperature, on the K genes of a switching
    sequence. A baseline the field expects (docs/solvers.md, "The built-in solvers"): every
    local-search method should beat it, and it needs no model of the problem.

The algorithm
    1. *Start*: the P constant sequences and ``initial`` uniformly random ones, in one
       batch; the chain starts from the best of them.
    2. *Moves* (each proposal one of them, drawn with the probabilities ``move_weights``):
       a *single-gene* change (one interval given another PSC), a *block* (a run of 2 ..
       ``block`` consecutive intervals set to one PSC, so that a PSC is held longer or
       shorter), or a *shift* (a run of 1 .. ``shift`` consecutive genes moved one interval
       earlier or later, which moves the switches between them in time together). These
       are the moves of ``receding``'s neighbourhood
       (:func:`optimizers.solvers.receding.neighbours`), drawn at random instead of listed.
    3. *Acceptance* on the logarithm of the score: a move from score f to f' is taken with
       probability min(1, exp(-(ln f' - ln f) / T)). In logs, T is a relative change (T =
       0.01: a move 1 % worse is taken with probability 1/e), so one schedule fits every
       scenario whatever its energy scale, and a move into a failure (whose score is
       30-500x a completed rollout's, :mod:`ua_env.physics.outcome`) is never taken once T
       is below ~1.
    4. *Temperature*. T0 is calibrated from the first scores: the first batch of moves
       from the start is scored, and T0 is set so that the median of their uphill steps
       (among those that at most double the score) is accepted with probability
       ``initial_acceptance``. Then, by default, T is *steered*: after every batch that
       tested an uphill move, T is multiplied by 1.1 if the running share of uphill moves
       accepted is below its target, else divided by 1.1; the target falls geometrically
       in the evaluations spent, from ``initial_acceptance`` to ``final_acceptance`` at
       the end of the budget. Why: T0's steps are a failure's when the start misses the
       goal. A miss scores in a band [N C, (N + 1) C) just below every failure
       (:mod:`ua_env.physics.outcome`), so from a miss a failure is only 1.02-2x worse,
       while two misses differ by 1e-5 in log score. A schedule fixed at T0 (measured on
       ``ua-bench-v3``'s ``four-segment``, start: the constant 4, a miss; T0 = 0.43) never
       gets below 1e-4 and walks among the misses at random; the steered T falls to the
       scale of the steps the chain meets, whatever band it is in, and rises again when a
       move into another band (the goal reached) changes that scale. With
       ``final_acceptance`` None the schedule is the geometric one of before:
       T(e) = T0 r^(e / budget), r = ``final_ratio``.
    5. *Batches*: the chain is sequential, but each call to
       :meth:`~optimizers.solvers.base.Problem.evaluate` scores several proposals from the
       current sequence at once; they are then tested in order and the first one accepted
       moves the chain (the rest are proposals the sequential chain would have rejected,
       or never made). The batch holds about 1/a proposals, a the running acceptance rate
       (between 1 and ``batch_size``), so that a batch holds on average about one accepted
       move: few scored proposals are thrown away while the chain is hot, and a cold chain,
       which rejects nearly everything, pays one call per ``batch_size`` proposals.
    6. *Returns to the best*: after ``restart_after`` evaluations without a new best
       sequence the chain goes back to the best one it found (the temperature goes on
       cooling). A cold chain can also get stuck where every move it proposes has been
       scored before (repeats are free, :meth:`~optimizers.solvers.base.Problem.evaluate`,
       and do not advance the schedule): after ``stall_batches`` such batches in a row it
       is *kicked*, restarted from the best sequence with a run of ``kick`` consecutive
       genes redrawn (as ``receding``'s iterated local search). After ``idle_batches``
       batches in a row that score nothing new, kicks included, the search stops: on a
       tiny problem the space is exhausted.
    7. *Restarts*: with ``restarts`` = R > 0 the budget is shared by R + 1 independent
       chains (:mod:`optimizers.solvers.restarts`), each with an equal share of what is
       left when it starts. A restart is steps 1-6 again on its share: started from the best
       of ``initial`` new random sequences (without the constants, which would start
       every chain at one place), its own T0 and cooling from T0 to T0 ``final_ratio``
       over its share, its returns and kicks to its own best. The result is the best of
       all chains. Meant for a chain that cools into one basin off the goal; measured on
       validation seeds 100-104 of ``four-segment`` with the geometric schedule, R = 2
       reached the goal in 0 of 5 runs (R = 0: 2 of 5), with the steered one 3 of 5
       (R = 0: 4 of 5), so the default stays R = 0.

Settings (constructor arguments; every one checked, a bad one is a one-line ValueError)
    initial: random sequences scored to pick the start (default 32 evaluations): cheap
        next to a budget of thousands, and enough to start from a completed rollout on
        every ua-bench-v2 scenario.
    initial_acceptance: the probability (0 < p < 1) that the median calibration uphill
        move is accepted at T0 (default 0.5: hot enough to leave the start's basin).
    final_acceptance: the steered schedule's target share of uphill moves accepted at the
        end of the budget (0 < a < 1; default 1e-3), or None for the geometric schedule
        of ``final_ratio``. Chosen on validation seeds 100-104 of ``four-segment``: the
        goal reached in 4 of 5 runs at 1e-3, 2 of 5 at 1e-2 and 2 of 5 with the geometric
        schedule (``benchmarks/bench_goal_reach.py``, docs/solvers.md).
    final_ratio: with the geometric schedule, T at the end of the budget over T0
        (0 < r < 1; default 1e-3: the last tenth of the budget is a near-greedy descent).
    block: longest run set to one PSC by a block move (default 4, >= 2).
    shift: longest run moved by a shift move (default 3, >= 1; as ``receding``).
    move_weights: relative frequencies of single-gene, block and shift moves (default
        (0.5, 0.3, 0.2): most moves local, enough of the others to move a switch).
    batch_size: the most proposals per evaluate call (default 16).
    restart_after: evaluations without a new best before the chain returns to the best
        (default 250: a few single-gene neighbourhoods of a K = 20 sequence).
    stall_batches: batches in a row that score nothing new before a kick (default 10).
    kick: genes redrawn by a kick (default 3, as ``receding``).
    idle_batches: batches in a row that score nothing new before the search stops
        (default 1000).
    restarts: chains after the first, sharing the budget (default 0: one chain, the
        search before restarts existed, bit for bit).
    stall_restart: evaluations in a row without a better best of the chain after which
        the chain ends and a new one starts on what is left (the ``stall_after`` of
        :func:`~optimizers.solvers.restarts.rounds`, as ``nevergrad``'s ``restart_after``),
        or None (default: chains end only with their share). On validation seeds 100-104
        of ``four-segment`` the default reached the goal in 4 of 5 runs, S = 1 000 in 3 of
        5, S = 2 000 in 4 of 5 (docs/solvers.md).
    failed_prefixes: a proposal that starts with the genes of a rollout that failed within
        them is scored from memory at no cost (default True;
        :attr:`optimizers.solvers.base.Solver.failed_prefixes`). On validation seeds 100-109
        of ``four-segment`` it reached the goal in 8 of 10 runs, off in 6; on seed 100 of the
        8 other board scenarios and the 11 of ``--set outside`` in 19 of 19 either way, at
        1.004 and 0.981 x E (docs/solvers.md). False: the chain before it, bit for bit.

The budget is spent exactly: a batch never holds more proposals than evaluations left.
Every random choice comes from ``problem.rng``, so a seed repeats a run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.registry import register_solver
from optimizers.solvers.restarts import Round, rounds
from ua_env.io.checks import check_bool, check_int, check_number

__all__ = ["SimulatedAnnealing", "propose"]

#: Scores are positive; this floor keeps a zero energy (start = goal) out of log(0).
_FLOOR = 1e-300
#: The steered schedule's factor on T after a batch (``final_acceptance``): 10 %, so that T
#: can cross the five decades between a failure's steps and a miss's in ~120 batches.
_STEER = 1.1


def propose(current: np.ndarray, rng: np.random.Generator, n_controllers: int, *,
            block: int, shift: int, weights: np.ndarray) -> np.ndarray:  # fmt: skip
    """One random move from ``current``: a single-gene change, a block or a shift (chosen
    with the probabilities ``weights``); the result differs from ``current`` unless no
    move can change it (K = 0, or P = 1)."""
    k = current.shape[0]
    for _ in range(16):
        kind = int(rng.choice(3, p=weights))
        new = current.copy()
        if kind == 0 or k < 2:
            i = int(rng.integers(k))
            new[i] = (current[i] + int(rng.integers(1, n_controllers))) % n_controllers
        elif kind == 1:
            length = int(rng.integers(2, min(block, k) + 1))
            start = int(rng.integers(k - length + 1))
            new[start : start + length] = int(rng.integers(n_controllers))
        else:
            length = int(rng.integers(1, min(shift, k - 1) + 1))
            start = int(rng.integers(k - length))
            if rng.random() < 0.5:  # genes start+1 .. start+length one interval earlier
                new[start : start + length] = current[start + 1 : start + length + 1]
            else:  # genes start .. start+length-1 one interval later
                new[start + 1 : start + length + 1] = current[start : start + length]
        if not np.array_equal(new, current):
            return new
    return new


@register_solver
class SimulatedAnnealing(Solver):
    """Simulated annealing on log-scores with a calibrated geometric schedule; see the
    module docstring (:mod:`optimizers.solvers.annealing`) for the algorithm and settings."""

    name = "annealing"

    def __init__(
        self,
        *,
        initial: int = 32,
        initial_acceptance: float = 0.5,
        final_ratio: float = 1e-3,
        block: int = 4,
        shift: int = 3,
        move_weights: tuple[float, float, float] | list[float] = (0.5, 0.3, 0.2),
        batch_size: int = 16,
        restart_after: int = 250,
        stall_batches: int = 10,
        kick: int = 3,
        idle_batches: int = 1_000,
        restarts: int = 0,
        final_acceptance: float | None = 1e-3,
        stall_restart: int | None = None,
        failed_prefixes: bool = True,
    ):
        self.failed_prefixes = check_bool("failed_prefixes", failed_prefixes, error=ValueError)
        self.initial = check_int("initial", initial, minimum=0)
        self.initial_acceptance = check_number(
            "initial_acceptance", initial_acceptance, above=0, below=1
        )
        self.final_ratio = check_number("final_ratio", final_ratio, above=0, below=1)
        self.block = check_int("block", block, minimum=2)
        self.shift = check_int("shift", shift, minimum=1)
        self.batch_size = check_int("batch_size", batch_size, minimum=1)
        self.restart_after = check_int("restart_after", restart_after, minimum=1)
        self.stall_batches = check_int("stall_batches", stall_batches, minimum=1)
        self.kick = check_int("kick", kick, minimum=1)
        self.idle_batches = check_int("idle_batches", idle_batches, minimum=1)
        self.restarts = check_int("restarts", restarts, minimum=0)
        self.stall_restart = (
            None if stall_restart is None
            else check_int("stall_restart", stall_restart, minimum=1)
        )  # fmt: skip
        self.final_acceptance = (
            None if final_acceptance is None
            else check_number("final_acceptance", final_acceptance, above=0, below=1)
        )  # fmt: skip
        weights = list(move_weights) if isinstance(move_weights, tuple | list) else None
        if (
            weights is None
            or len(weights) != 3
            or not all(
                isinstance(w, int | float) and not isinstance(w, bool) and math.isfinite(w)
                and w >= 0 for w in weights  # fmt: skip
            )
            or sum(weights) <= 0
        ):
            raise ValueError(
                "move_weights must be three non-negative numbers (single-gene, block, shift) "
                f"with a positive sum, got {move_weights!r}"
            )
        self.move_weights = tuple(float(w) for w in weights)

    def default_budget(self, scenario) -> int:
        return 5_000

    def _search(self, problem: Problem) -> dict[str, Any]:
        totals = {"t0": None, "accepted": 0, "returns": 0, "kicks": 0, "chains": 0}
        bests = []
        for chain in rounds(problem, self.restarts, stall_after=self.stall_restart):
            stats = self._chain(problem, chain)
            totals["chains"] += 1
            bests.append(chain.best_score)
            t0, exhausted = stats.pop("t0"), stats.pop("exhausted")
            totals["t0"] = t0 if totals["t0"] is None else totals["t0"]  # the first chain's
            for key, value in stats.items():
                totals[key] += value
            if exhausted:  # the space is spent: a later chain would find nothing new
                break
        return {**totals, "round_bests": bests}

    def _chain(self, problem: Problem, chain: Round) -> dict[str, Any]:
        """One chain over ``chain``'s share of the budget (all of it without restarts): its
        start, T0 and schedule are its own, and its returns and kicks go to its own best."""
        rng, k, p = problem.rng, problem.n_intervals, problem.n_controllers
        weights = np.array(self.move_weights) / sum(self.move_weights)
        moves = dict(block=self.block, shift=self.shift, weights=weights)
        stats = {"t0": None, "accepted": 0, "returns": 0, "kicks": 0, "exhausted": False}

        # 1. The start: the constants and `initial` random sequences, the best of them. A
        #    restart draws random ones only: the constants would start every chain alike.
        if chain.index == 0:
            starts = np.concatenate([
                np.repeat(np.arange(p)[:, None], k, axis=1),
                rng.integers(0, p, size=(self.initial, k)),
            ])  # fmt: skip
        else:
            starts = rng.integers(0, p, size=(max(self.initial, 1), k))
        starts = starts[: chain.remaining]
        scores = chain.evaluate(starts)
        best = int(np.argmin(scores))
        current, score = starts[best].copy(), float(scores[best])

        # 2. T0 from the first moves: the median uphill log-step that at most doubles
        #    the score is accepted with probability initial_acceptance.
        size = min(self.batch_size, chain.remaining)
        if size == 0:
            return stats
        calibration = np.array([propose(current, rng, p, **moves) for _ in range(size)])
        steps = np.log(np.maximum(chain.evaluate(calibration), _FLOOR)) - math.log(
            max(score, _FLOOR)
        )
        uphill = steps[(steps > 0) & (steps <= math.log(2.0))]
        typical = float(np.median(uphill)) if uphill.size else 0.01
        t0 = stats["t0"] = typical / -math.log(self.initial_acceptance)
        budget0, span = problem.evaluations, chain.span

        accepted = returns = idle = kicks = 0
        rate = 0.5  # running acceptance rate: sets the batch size
        uphill_rate, scale = self.initial_acceptance, 1.0  # the steered schedule's state
        last_best, last_best_at = chain.best_score, problem.evaluations
        while chain.remaining > 0 and idle < self.idle_batches:
            size = min(self.batch_size, chain.remaining, max(1, round(1.0 / max(rate, 1e-9))))
            batch = []
            for _ in range(size):
                candidate = propose(current, rng, p, **moves)
                if not any(np.array_equal(candidate, b) for b in batch):
                    batch.append(candidate)
            before = problem.evaluations
            new_scores = chain.evaluate(np.array(batch))
            idle = idle + 1 if problem.evaluations == before else 0
            if idle and idle % self.stall_batches == 0 and chain.remaining > 0:
                # Every neighbour tried here is a repeat: kick the best sequence instead.
                current = chain.best_sequence.copy()
                length = min(self.kick, k)
                first = int(rng.integers(0, k - length + 1))
                current[first : first + length] = rng.integers(0, p, size=length)
                (score,) = chain.evaluate(current[None, :])
                kicks += 1
                continue
            progress = (problem.evaluations - budget0) / span
            if self.final_acceptance is None:
                temperature = t0 * self.final_ratio**progress
            else:
                temperature = t0 * scale
            log_current = math.log(max(score, _FLOOR))
            tested, taken, uphill, uphill_taken = 0, 0, 0, 0
            for candidate, new_score in zip(batch, new_scores, strict=True):
                tested += 1
                step = math.log(max(float(new_score), _FLOOR)) - log_current
                uphill += step > 0
                if step <= 0 or rng.random() < math.exp(-step / temperature):
                    current, score = candidate, float(new_score)
                    accepted += 1
                    taken = 1
                    uphill_taken += step > 0
                    break
            rate = 0.9 * rate + 0.1 * taken / tested
            if self.final_acceptance is not None and uphill:
                # Steer the uphill acceptance to its target: T follows the scale of the
                # steps the chain meets, whatever band of the score it is in.
                uphill_rate = 0.9 * uphill_rate + 0.1 * uphill_taken / uphill
                target = self.initial_acceptance * (
                    self.final_acceptance / self.initial_acceptance
                ) ** progress
                scale *= _STEER if uphill_rate < target else 1 / _STEER
            if chain.best_score < last_best:
                last_best, last_best_at = chain.best_score, problem.evaluations
            elif problem.evaluations - last_best_at >= self.restart_after:
                current, score = chain.best_sequence.copy(), chain.best_score
                last_best_at = problem.evaluations
                returns += 1
        exhausted = idle >= self.idle_batches
        stats.update(accepted=accepted, returns=returns, kicks=kicks, exhausted=exhausted)
        return stats
