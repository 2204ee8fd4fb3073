"""``advance_states`` (one interval from many states) and the exact branch and bound on it.

Interval by interval from the start, ``advance_states`` must replay ``simulate_batch`` to the
last bit, failures included; the branch and bound must return exactly the sequences that
exhaustive enumeration finds under its threshold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers_solvers import paper_k6, paper_k6_enumerated

from optimizers.benchmark.branch_and_bound import sequences_within
from ua_env import IntervalResult, Outcome, advance_states, load_scenario, simulate_batch


def replay_by_intervals(scenario, sequences, virtual_force=True):
    """Play each row of ``sequences`` one interval at a time; a failed row stops there.

    Returns (outcome, energy, final state) per row, as ``simulate_batch`` reports them.
    """
    rows, k = sequences.shape
    states = np.tile(scenario.start, (rows, 1))
    energy = np.zeros(rows)
    outcome = np.zeros(rows, dtype=np.int8)
    for interval in range(k):
        running = np.flatnonzero(outcome == 0)
        if len(running) == 0:
            break
        step = advance_states(
            scenario, states[running], interval, sequences[running, interval],
            virtual_force=virtual_force,
        )  # fmt: skip
        assert isinstance(step, IntervalResult) and len(step) == len(running)
        states[running] = step.state
        energy[running] += step.energy
        outcome[running] = step.outcome
    return outcome, energy, states


@pytest.mark.parametrize(
    "name", ["paper", "three-obstacles", "moving-obstacle", "four-link", "paper-passive-first"]
)
@pytest.mark.parametrize("virtual_force", [True, False])
def test_interval_by_interval_equals_simulate_batch(name, virtual_force):
    scenario = load_scenario(name)
    p = math.comb(scenario.n_joints, len(scenario.arm.active))
    rng = np.random.default_rng(5)
    sequences = rng.integers(0, p, (150, scenario.n_intervals))
    sequences[0] = p - 1  # PSC P-1 throughout completes the paper's scenarios
    batch = simulate_batch(scenario, sequences, virtual_force=virtual_force)
    outcome, energy, final = replay_by_intervals(scenario, sequences, virtual_force)
    np.testing.assert_array_equal(outcome, batch.outcome)
    np.testing.assert_array_equal(energy, batch.energy)  # bitwise: same code, same order
    np.testing.assert_array_equal(final, batch.final_state)
    assert len(set(outcome.tolist())) >= 2, "the sample should hold several outcomes"


def test_broadcasts_one_state_over_pscs_and_one_psc_over_states():
    scenario = load_scenario("paper")
    start = np.array([scenario.start])
    fan = advance_states(scenario, start, 0, [0, 1, 2])
    assert fan.state.shape == (3, 6) and fan.completed.all()
    for psc in range(3):
        alone = advance_states(scenario, start, 0, psc)
        np.testing.assert_array_equal(alone.state[0], fan.state[psc])
        assert alone.energy[0] == fan.energy[psc]
    same = advance_states(scenario, np.repeat(fan.state, 2, axis=0), 1, 2)
    np.testing.assert_array_equal(same.state[0], same.state[1])


def test_the_interval_sets_the_time_of_a_moving_obstacle():
    scenario = load_scenario("moving-obstacle")
    start = np.array([scenario.start])
    # without the virtual force the obstacle does not act on the arm: same state, same
    # PSC, so only the clearance to the obstacle, which has moved, may differ
    early = advance_states(scenario, start, 0, 2, virtual_force=False)
    late = advance_states(scenario, start, 10, 2, virtual_force=False)
    np.testing.assert_array_equal(early.state, late.state)
    assert early.min_clearance[0] != late.min_clearance[0]


def test_inputs_are_not_modified():
    scenario = load_scenario("paper")
    states = np.tile(scenario.start, (4, 1))
    pscs = np.array([0, 1, 2, 2])
    kept_states, kept_pscs = states.copy(), pscs.copy()
    advance_states(scenario, states, 3, pscs)
    np.testing.assert_array_equal(states, kept_states)
    np.testing.assert_array_equal(pscs, kept_pscs)


@pytest.mark.parametrize(
    ("states", "interval", "pscs", "error", "message"),
    [
        (np.zeros((2, 5)), 0, 0, ValueError, r"shape \(B, 6\)"),
        (np.zeros((0, 6)), 0, 0, ValueError, r"shape \(B, 6\)"),
        (np.zeros(6), 0, 0, ValueError, r"shape \(B, 6\)"),
        (np.array([[0, 0, np.nan, 0, 0, 0]]), 0, 0, ValueError, r"states\[0\] is not finite"),
        (np.zeros((1, 6)), 20, 0, ValueError, r"interval 20 is outside 0 \.\. 19"),
        (np.zeros((1, 6)), -1, 0, ValueError, "outside"),
        (np.zeros((1, 6)), 1.0, 0, TypeError, "interval must be an integer"),
        (np.zeros((1, 6)), True, 0, TypeError, "interval must be an integer"),
        (np.zeros((1, 6)), 0, 3, ValueError, r"valid are 0 \.\. 2"),
        (np.zeros((2, 6)), 0, [0, 1, 2], ValueError, "3 PSC indices for 2 states"),
        (np.zeros((2, 6)), 0, [[0], [1]], ValueError, "one PSC index per row"),
        (np.zeros((1, 6)), 0, 1.5, TypeError, "integer array"),
        (np.zeros((1, 6)), 0, [2.0], TypeError, "dtype float64"),
        (np.zeros((3, 6)), 0, [0, 1, 5], ValueError, r"pscs\[2\] = 5"),
    ],
)
def test_bad_input_is_named(states, interval, pscs, error, message):
    with pytest.raises(error, match=message):
        advance_states("paper", states, interval, pscs)


# ---------------------------------------------------------------------------------------
# Branch and bound
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("quantile", [0.0, 0.05, 0.5])
def test_branch_and_bound_finds_exactly_the_enumerated_sequences(quantile):
    # Branch and bound bounds E over completed sequences (goal reached or not).
    sequences, _ = paper_k6_enumerated()
    enumerated = simulate_batch(paper_k6(), sequences)
    completed, scores = enumerated.completed, enumerated.energy
    threshold = float(np.quantile(scores[completed], quantile))
    result = sequences_within(paper_k6(), threshold, chunk_size=7)  # chunks split levels
    expected = sequences[completed & (scores <= threshold)]
    assert {tuple(row) for row in result.sequences} == {tuple(row) for row in expected}
    np.testing.assert_array_equal(simulate_batch(paper_k6(), result.sequences).energy,
                                  result.energies)  # fmt: skip
    assert np.all(np.diff(result.energies) >= 0)
    assert result.energies[0] == scores[completed].min()
    assert [level.length for level in result.levels] == list(range(1, 7))
    # every survivor has 3 children at the next level, and each child costs one interval
    survivors = [1] + [level.survivors for level in result.levels[:-1]]
    assert [level.children for level in result.levels] == [3 * n for n in survivors]
    assert result.expansions == 3 * sum(survivors)
    assert not result.none_within and result.lower_bound == result.levels[-1].min_energy


def test_branch_and_bound_below_the_optimum_proves_there_is_none():
    sequences, _ = paper_k6_enumerated()
    enumerated = simulate_batch(paper_k6(), sequences)
    completed, scores = enumerated.completed, enumerated.energy
    optimum = float(scores[completed].min())
    seen = []
    result = sequences_within(paper_k6(), optimum * (1 - 1e-9), progress=seen.append)
    assert result.none_within and result.sequences.shape == (0, 6)
    assert result.lower_bound == pytest.approx(optimum * (1 - 1e-9))
    assert seen == result.levels and seen[-1].survivors == 0
    # every level's least energy is a lower bound: never above the optimum's partial energy
    assert all(level.min_energy <= optimum for level in seen[:-1])


@pytest.mark.parametrize(
    ("threshold", "error"),
    [(math.inf, ValueError), (math.nan, ValueError), ("1e6", TypeError), (True, TypeError)],
)
def test_branch_and_bound_rejects_a_bad_threshold(threshold, error):
    with pytest.raises(error, match="threshold"):
        sequences_within("paper", threshold)


def test_outcome_values_are_the_outcome_enum():
    scenario = load_scenario("paper")
    step = advance_states(scenario, np.tile(scenario.start, (3, 1)), 0, [0, 1, 2])
    assert set(step.outcome.tolist()) <= {o.value for o in Outcome}
