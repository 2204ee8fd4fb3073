"""Exact lower bounds on E over the goal-reaching sequences of a scenario (``ua-bench-v3``).

:func:`optimizers.benchmark.branch_and_bound.sequences_within` bounds E over *completed*
sequences. Every goal-reaching sequence is a completed one, so that bound holds for the
goal-reaching ones too; and where it lists every completed sequence under a threshold,
replaying them by increasing E finds the least goal-reaching one: the goal-reaching optimum.
"""

from __future__ import annotations

import numpy as np

from optimizers.benchmark.branch_and_bound import TooCostly, sequences_within, stop_beyond
from optimizers.benchmark.suite import BestKnown, LowerBound
from ua_env.rollouts.batch import simulate_batch
from ua_env.rollouts.simulate import simulate
from ua_env.scenarios.scenario import Scenario

__all__ = ["BOUND_FRACTIONS", "BOUND_REPLAYS", "BOUND_SECONDS", "BOUND_SURVIVORS", "lower_bound"]

#: Branch and bound gives up on a threshold after this many seconds or surviving prefixes.
BOUND_SECONDS, BOUND_SURVIVORS = 30.0, 2_000_000
#: The thresholds tried, as fractions of the best-known E, cheapest (lowest) first: the
#: low ones settle where the high ones cost too much (``middle-circle-physical`` has no
#: bound at 0.95 within the limits, but one at 0.8), and each that settles raises the bound.
BOUND_FRACTIONS = (0.5, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0 + 1e-9)

#: Most sequences under a threshold that :func:`lower_bound` replays to find the first
#: goal-reaching one (beyond, it gives up on that threshold).
BOUND_REPLAYS = 200_000


def _least_reaching(scenario: Scenario, sequences: np.ndarray) -> int | None:
    """The index of the first goal-reaching row of ``sequences`` (in their order), or None."""
    if len(sequences) > BOUND_REPLAYS:
        raise TooCostly
    for first in range(0, len(sequences), 4096):
        batch = simulate_batch(scenario, sequences[first : first + 4096])
        hits = np.flatnonzero(batch.reached_goal)
        if len(hits):
            return first + int(hits[0])
    return None


def lower_bound(
    scenario: Scenario, best: BestKnown, date: str
) -> tuple[LowerBound | None, BestKnown]:
    """The best lower bound on E of the goal-reaching sequences that branch and bound
    proves within its limits, and the best-known record (replaced if it met a better
    goal-reaching sequence).

    At each threshold T of :data:`BOUND_FRACTIONS` (times the best known) it enumerates
    every completed sequence with E <= T. None: no sequence, goal-reaching or not, is below
    T (``scope = "completed"``). Some, but none reaching the goal: no goal-reaching
    sequence is below T (``"goal-reaching"``). Some reaching it: the least of those is the
    goal-reaching optimum (``optimal``, ``"goal-reaching"``).
    """
    bound, limits = None, stop_beyond(BOUND_SECONDS, BOUND_SURVIVORS)
    for fraction in BOUND_FRACTIONS:
        threshold = fraction * best.energy
        try:
            result = sequences_within(scenario, threshold, progress=limits)
        except TooCostly:
            break
        if result.none_within:
            bound = LowerBound(threshold, threshold, False, date, scope="completed")
            continue
        try:
            hit = _least_reaching(scenario, result.sequences)
        except TooCostly:
            break
        if hit is None:
            bound = LowerBound(threshold, threshold, False, date, scope="goal-reaching")
            continue
        sequence = result.sequences[hit]
        played = simulate(scenario, sequence)
        if played.energy < best.energy * (1 - 1e-12):
            best = BestKnown(played.energy, tuple(int(g) for g in sequence), "branch_and_bound",
                             0, (), date, seed=None,
                             final_error=float(played.max_angle_error))  # fmt: skip
        bound = LowerBound(min(float(result.energies[hit]), played.energy), threshold, True,
                           date, scope="goal-reaching")  # fmt: skip
        break
    return bound, best
