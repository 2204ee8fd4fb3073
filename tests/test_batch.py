"""The batch engine: row for row against ``simulate``, thread independence, errors, scores."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from ua_env import (
    BatchResult,
    Outcome,
    ScenarioError,
    builtin_scenarios,
    load_scenario,
    simulate,
    simulate_batch,
)
from ua_env.physics.model import model_for
from ua_env.rollouts.batch import validate_sequences

REPO = Path(__file__).resolve().parents[1]
BUILTINS = builtin_scenarios()
FIELDS = ("outcome", "energy", "score", "steps", "min_clearance", "final_state")


def n_pscs(name) -> int:
    scenario = load_scenario(name)
    return math.comb(scenario.n_joints, len(scenario.arm.active))


def random_batch(name, rows, seed) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, n_pscs(name), (rows, load_scenario(name).n_intervals))


def paper_batch(rows=300, seed=11) -> np.ndarray:
    """Random rows plus a completing one (PSC 2 throughout) and a diverging one (PSC 0)."""
    return np.vstack([random_batch("paper", rows, seed), np.full(20, 2), np.zeros(20, int)])


def check_rows_against_simulate(name, sequences, virtual_force):
    """Assert row b of the batch equals simulate(name, sequences[b]); return the outcomes."""
    batch = simulate_batch(name, sequences, virtual_force=virtual_force, trajectories=True)
    plain = simulate_batch(name, sequences, virtual_force=virtual_force)
    scenario = load_scenario(name)
    n_steps, n2 = scenario.n_intervals * scenario.steps_per_interval, 2 * scenario.n_joints
    rows = len(sequences)
    assert isinstance(batch, BatchResult) and len(batch) == rows
    assert batch.outcome.dtype == np.int8 and batch.outcome.shape == (rows,)
    assert batch.final_state.shape == (rows, n2)
    assert batch.trajectories.dtype == np.float32
    assert batch.trajectories.shape == (rows, n_steps + 1, n2)
    assert plain.trajectories is None
    for field in FIELDS:  # recording the trajectories changes nothing else
        np.testing.assert_array_equal(getattr(plain, field), getattr(batch, field), err_msg=field)
    outcomes = set()
    for b, sequence in enumerate(sequences):
        result = simulate(name, sequence, virtual_force=virtual_force)
        where = f"{name} row {b} ({result.outcome.label})"
        assert Outcome(batch.outcome[b]) is result.outcome, where
        assert batch.steps[b] == result.steps, where
        np.testing.assert_allclose(batch.energy[b], result.energy, rtol=1e-12, err_msg=where)
        np.testing.assert_allclose(batch.score[b], result.score, rtol=1e-12, err_msg=where)
        assert batch.min_clearance[b] == pytest.approx(result.min_clearance, rel=1e-12), where
        np.testing.assert_allclose(
            batch.final_state[b], result.final_state, rtol=0, atol=1e-12, err_msg=where
        )
        traj = batch.trajectories[b]
        np.testing.assert_array_equal(
            traj[: result.steps + 1], result.states.astype(np.float32), err_msg=where
        )
        # after a failure the last accepted state is held to the end
        held = np.broadcast_to(result.states[-1].astype(np.float32), traj[result.steps + 1 :].shape)
        np.testing.assert_array_equal(traj[result.steps + 1 :], held, err_msg=where)
        outcomes.add(result.outcome)
    return outcomes


# ---------------------------------------------------------------------------------------
# Row b of a batch is simulate(sequences[b])
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("virtual_force", [True, False])
def test_paper_rows_match_simulate(virtual_force):
    outcomes = check_rows_against_simulate("paper", paper_batch(), virtual_force)
    # every kind of ending was compared
    assert outcomes == set(Outcome)


@pytest.mark.parametrize("virtual_force", [True, False])
@pytest.mark.parametrize("name", BUILTINS)
def test_every_scenario_rows_match_simulate(name, virtual_force):
    check_rows_against_simulate(name, random_batch(name, 25, seed=12), virtual_force)


def test_virtual_force_changes_the_result():
    sequences = paper_batch(60)
    on = simulate_batch("paper", sequences, virtual_force=True)
    off = simulate_batch("paper", sequences, virtual_force=False)
    assert not np.array_equal(on.energy, off.energy)


def test_single_row_and_duplicate_rows():
    sequence = np.full((1, 20), 2)
    one = simulate_batch("paper", sequence)
    many = simulate_batch("paper", np.repeat(sequence, 37, axis=0))
    assert len(one) == 1 and one.outcome[0] == Outcome.COMPLETED
    for field in FIELDS:
        values = getattr(many, field)
        np.testing.assert_array_equal(values, np.repeat(getattr(one, field), 37, axis=0))


def test_accepts_lists_and_any_integer_dtype():
    sequences = paper_batch(20)
    reference = simulate_batch("paper", sequences)
    for variant in (sequences.tolist(), sequences.astype(np.int8), sequences.astype(np.uint16)):
        result = simulate_batch("paper", variant)
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(result, field), getattr(reference, field))
    # a Scenario object or a path works as well as a name
    scenario = load_scenario("paper")
    path = REPO / "ua_env" / "scenarios" / "paper.toml"
    for spec in (scenario, path, str(path)):
        np.testing.assert_array_equal(simulate_batch(spec, sequences).score, reference.score)


def test_sequences_are_not_modified():
    sequences = paper_batch(10)
    before = sequences.copy()
    simulate_batch("paper", sequences, trajectories=True)
    np.testing.assert_array_equal(sequences, before)


# ---------------------------------------------------------------------------------------
# The same whatever the number of threads
# ---------------------------------------------------------------------------------------

THREAD_SCRIPT = """
import sys
import numba
import numpy as np
from ua_env import simulate_batch

out = {"threads": np.array(numba.get_num_threads())}
for name in ("paper", "three-obstacles"):
    sequences = np.load(sys.argv[1])[name]
    for vf in (True, False):
        r = simulate_batch(name, sequences, virtual_force=vf, trajectories=True)
        for field in ("outcome", "energy", "score", "steps", "min_clearance", "final_state",
                      "trajectories"):
            out[f"{name}-{vf}-{field}"] = getattr(r, field)
np.savez(sys.argv[2], **out)
"""


def thread_sequences():
    return {
        "paper": paper_batch(257, seed=13),  # not a multiple of any chunk count
        "three-obstacles": random_batch("three-obstacles", 130, seed=14),
    }


def run_with_threads(threads, inputs, tmp_path):
    output = tmp_path / f"threads-{threads}.npz"
    environ = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    environ["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [environ.get("PYTHONPATH")])])
    done = subprocess.run(
        [sys.executable, "-c", THREAD_SCRIPT, str(inputs), str(output)],
        cwd=str(REPO),
        env=environ,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    with np.load(output) as data:
        return {key: data[key] for key in data.files}


def test_same_result_with_one_and_two_threads(tmp_path):
    inputs = tmp_path / "sequences.npz"
    np.savez(inputs, **thread_sequences())
    one = run_with_threads(1, inputs, tmp_path)
    two = run_with_threads(2, inputs, tmp_path)
    assert int(one.pop("threads")) == 1 and int(two.pop("threads")) == 2
    assert one.keys() == two.keys()
    for key in one:
        assert one[key].dtype == two[key].dtype, key
        assert np.array_equal(one[key], two[key]), key
    # and the same as in this process, whatever its thread count
    for name, sequences in thread_sequences().items():
        result = simulate_batch(name, sequences, virtual_force=True, trajectories=True)
        for field in (*FIELDS, "trajectories"):
            assert np.array_equal(getattr(result, field), one[f"{name}-True-{field}"]), field


def test_same_result_for_every_thread_count_in_process():
    sequences = paper_batch(101, seed=15)
    launched = numba.get_num_threads()
    results = []
    try:
        for threads in range(1, launched + 1):
            numba.set_num_threads(threads)
            results.append(simulate_batch("paper", sequences, trajectories=True))
    finally:
        numba.set_num_threads(launched)
    for result in results[1:]:
        for field in (*FIELDS, "trajectories"):
            assert np.array_equal(getattr(result, field), getattr(results[0], field)), field


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(20,), (3, 19), (3, 21), (3, 20, 1), (1, 1, 20), (), (20, 3)])
def test_wrong_shape(shape):
    with pytest.raises(ValueError, match=r"shape \(B, 20\)"):
        simulate_batch("paper", np.zeros(shape, dtype=np.int64))


def test_wrong_k_for_another_scenario():
    with pytest.raises(ValueError, match=r"shape \(B, 50\)"):
        simulate_batch("paper-k50", np.zeros((4, 20), dtype=np.int64))


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.bool_, np.complex128, object, str])
def test_non_integer_dtype(dtype):
    sequences = np.full((2, 20), 1).astype(dtype)
    with pytest.raises(TypeError, match="integer"):
        simulate_batch("paper", sequences)


def test_float_list_is_a_type_error():
    with pytest.raises(TypeError, match="dtype float64"):
        simulate_batch("paper", [[2.0] * 20])
    with pytest.raises(TypeError, match="dtype bool"):
        simulate_batch("paper", [[True] * 20])


@pytest.mark.parametrize(("row", "col", "value"), [(0, 0, 3), (3, 7, -1), (4, 19, 100)])
def test_index_out_of_range_names_row_and_column(row, col, value):
    sequences = np.full((5, 20), 2)
    sequences[row, col] = value
    with pytest.raises(ValueError, match=rf"sequences\[{row}, {col}\] = {value}.*0 \.\. 2"):
        simulate_batch("paper", sequences)


def test_first_bad_index_is_reported():
    sequences = np.full((6, 20), 2)
    sequences[2, 15] = 5
    sequences[4, 0] = -3
    with pytest.raises(ValueError, match=r"sequences\[2, 15\] = 5"):
        simulate_batch("paper", sequences)


@pytest.mark.parametrize(
    "empty", [np.zeros((0, 20), dtype=np.int64), np.zeros((0, 20)), [], np.array([], dtype=int)]
)
def test_empty_batch(empty):
    with pytest.raises(ValueError, match="empty"):
        simulate_batch("paper", empty)


def test_unknown_scenario():
    with pytest.raises(ScenarioError, match="no-such-scenario"):
        simulate_batch("no-such-scenario", np.zeros((1, 20), dtype=np.int64))
    # a missing scenario file is documented (docs/scenario_format.md) as FileNotFoundError
    with pytest.raises(FileNotFoundError, match="such.toml"):
        simulate_batch(REPO / "no" / "such.toml", np.zeros((1, 20), dtype=np.int64))


def test_validate_sequences_returns_contiguous_int64():
    sequences = np.arange(120, dtype=np.int16).reshape(3, 40) % 3
    view = sequences[::-1, ::2]  # not contiguous
    out = validate_sequences(view, 20, 3)
    assert out.dtype == np.int64 and out.flags.c_contiguous
    np.testing.assert_array_equal(out, view)


# ---------------------------------------------------------------------------------------
# BatchResult helpers
# ---------------------------------------------------------------------------------------


def test_batch_result_helpers():
    sequences = paper_batch(200, seed=16)
    result = simulate_batch("paper", sequences)
    assert len(result) == len(sequences)
    completed = result.completed
    assert completed.dtype == np.bool_ and completed.shape == (len(sequences),)
    np.testing.assert_array_equal(completed, result.outcome == Outcome.COMPLETED)
    assert completed[-2] and not completed[-1]  # PSC 2 throughout completes, PSC 0 does not
    counts = result.outcome_counts()
    assert list(counts) == [o.label for o in Outcome]
    assert sum(counts.values()) == len(sequences)
    for outcome in Outcome:
        assert counts[outcome.label] == int(np.sum(result.outcome == outcome.value))
    assert all(counts.values())  # every outcome occurs in this batch
    best = result.best()
    assert isinstance(best, int)
    assert result.score[best] == result.score.min()
    assert completed[best]  # a completed row beats every failure
    reached = result.reached_goal
    assert reached[best] == reached.any()  # ... and a goal-reaching one every miss
    np.testing.assert_array_equal(result.score[reached], result.energy[reached])
    np.testing.assert_array_equal(
        result.final_state[best], simulate("paper", sequences[best]).final_state
    )


def test_batch_result_is_frozen():
    result = simulate_batch("paper", np.full((2, 20), 2))
    with pytest.raises(AttributeError):
        result.score = np.zeros(2)


# ---------------------------------------------------------------------------------------
# docs/outcomes.md: the score ordering, as documented in ua_env/physics/outcome.py
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "rows"), [("paper", 4000), ("paper-k50", 2000), ("three-obstacles", 2000)]
)
def test_score_ordering(name, rows):
    sequences = random_batch(name, rows, seed=17)
    if name == "paper":
        sequences = np.vstack([sequences, np.full(20, 2)])
    result = simulate_batch(name, sequences)
    _, model = model_for(name)
    n_steps, bound = model.n_steps, model.step_cost_bound
    assert bound > 0 and math.isfinite(bound)
    done = result.completed
    assert done.any() and (~done).any()
    reached, missed = result.reached_goal, done & ~result.reached_goal
    np.testing.assert_array_equal(result.score[reached], result.energy[reached])
    # a completed rollout that misses the goal scores in [N C, (N + 1) C) (docs/outcomes.md)
    assert np.all(result.score[missed] >= n_steps * bound)
    assert np.all(result.score[missed] < (n_steps + 1) * bound)
    np.testing.assert_array_equal(result.steps[done], n_steps)
    assert np.all(result.energy >= 0)
    assert np.all(result.energy[done] <= n_steps * bound)
    failed_score, failed_steps = result.score[~done], result.steps[~done]
    assert np.all(failed_steps <= n_steps)
    # every failure ranks below every completed rollout, with the documented bounds
    assert failed_score.min() > result.score[done].max()
    assert np.all(failed_score >= (n_steps + 1) * bound)
    assert np.all(result.score < (2 * n_steps + 2) * bound)
    assert np.all(failed_score > result.energy[~done])
    # among failures, fewer steps run => score no lower, checked over all pairs: after
    # sorting by steps, each failure's score is >= the largest score of every later one
    order = np.argsort(failed_steps, kind="stable")
    steps, scores = failed_steps[order], failed_score[order]
    assert len(np.unique(steps)) > 20
    later_max = np.maximum.accumulate(scores[::-1])[::-1]  # max score at index >= i
    first_later = np.searchsorted(steps, steps, side="right")  # first failure strictly later
    has_later = first_later < len(steps)
    bad = np.flatnonzero(has_later & (scores < later_max[np.minimum(first_later, len(steps) - 1)]))
    assert bad.size == 0, [(int(steps[i]), float(scores[i])) for i in bad[:5]]
