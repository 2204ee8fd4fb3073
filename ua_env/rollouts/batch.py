"""Many rollouts at once, compiled, on all cores, without the GIL.

:func:`simulate_batch` plays whole switching sequences; :func:`advance_states` takes many
states one switching interval further, the building block of tree searches (beam search,
branch and bound), which grow their sequences interval by interval.

The batch engine is a parallel loop around the same :func:`ua_env.physics.integrator.rollout` that
:func:`ua_env.simulate` and the env run, so row b of a batch equals
``simulate(scenario, sequences[b])`` to the last bit, whatever the number of threads (each
row is computed by one thread from its own workspace; rows never interact).

Per-row models: both functions also take a list of scenarios (or compiled models), or a
:class:`~ua_env.physics.model_batch.ModelBatch` stacked from them, and then run row b on
model b: one compiled call for many scenarios that share their structure (joints, passive
joints, time grid), for instance one plan on many sampled true plants
(``compile_model(nominal, plant=true_scenario)``, docs/batch.md). Row b again equals the
rollout of its model alone to the last bit.

Threads: numba's, ``numba.set_num_threads(k)`` or the ``NUMBA_NUM_THREADS`` environment
variable choose how many (default: all cores); :func:`ua_env.physics.threads.parallel_rows`
decides how the rows are shared among them (docs/performance.md, "Threads under load").
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import prange

from ua_env.io.checks import as_array, check_bool, check_int
from ua_env.io.cost import check_job_cost
from ua_env.io.memory import check_allocation
from ua_env.io.pscs import check_pscs
from ua_env.physics.integrator import advance, reported_clearance, rollout
from ua_env.physics.jit import allocating_kernel, parallel_kernel
from ua_env.physics.model import Model, model_for, sized_workspace
from ua_env.physics.model_batch import ModelBatch, batch_rows, row_model, stack_models
from ua_env.physics.outcome import Outcome, goal_error, penalised_score, reaches_goal
from ua_env.physics.plant import load_memory, store_memory
from ua_env.physics.threads import parallel_rows
from ua_env.rollouts.controller_memory import (
    ControllerMemory,
    empty_memory,
    has_memory,
    interval_memory,
)
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "BatchResult",
    "ControllerMemory",
    "IntervalResult",
    "Models",
    "advance_states",
    "batch_workspace",
    "has_memory",
    "resolve_models",
    "simulate_batch",
    "validate_sequences",
]


def validate_sequences(sequences, n_intervals: int, n_controllers: int) -> np.ndarray:
    """Check a (B, K) array of PSC indices and return it as C-contiguous int64; see
    :mod:`ua_env.io.pscs` for the contract (integers only, the first bad row and column named)."""
    return check_pscs(
        sequences,
        n_controllers,
        name="sequences",
        shape=("B", n_intervals),
        meaning=f": one row of K = {n_intervals} PSC indices per rollout",
    )


#: What the batch functions take as their models: one scenario (a name, a path, a
#: Scenario) or one compiled Model for every row, or one per row: a list of those, or a
#: ModelBatch.
Models = Scenario | str | Path | Model | ModelBatch | Sequence[Scenario | str | Path | Model]


@functools.lru_cache(maxsize=64)
def _single_batch(scenario: Scenario) -> ModelBatch:
    return stack_models([model_for(scenario)[1]])


def resolve_models(models: Models) -> tuple[ModelBatch, bool]:
    """``(batch, per_row)``: the models as a batch, and whether row b runs on model b
    (a list or a ModelBatch) rather than every row on the one model (a scenario or a
    Model). Raises :class:`~ua_env.physics.model_batch.StructureError` for a list whose
    models differ in structure."""
    if isinstance(models, ModelBatch):
        return models, True
    if isinstance(models, Model):
        return stack_models([models]), False
    if isinstance(models, list | tuple):
        if not models:
            raise ValueError("the list of scenarios is empty: give at least one")
        compiled = [m if isinstance(m, Model) else model_for(m)[1] for m in models]
        return stack_models(compiled), True
    scenario, _ = model_for(models)
    return _single_batch(scenario), False


def _broadcast_rows(name: str, array: np.ndarray, rows: int) -> np.ndarray:
    """One row per model: ``array`` as it is with ``rows`` rows, repeated if it has one."""
    if array.ndim >= 1 and array.shape[0] == 1 and rows > 1:
        return np.repeat(array, rows, axis=0)
    if array.ndim >= 1 and array.shape[0] != rows:
        raise ValueError(
            f"{array.shape[0]} rows of {name} for {rows} models: give one per model, or one"
        )
    return array


# The parallel loops below never hold a Model in a variable of their own (numba's parfor
# lowering cannot name the type there): these helpers take the batch and a row instead.


@allocating_kernel
def batch_workspace(batch):
    """A workspace for any row of ``batch`` (its rows share their shapes; its history holds
    the longest delay of any row)."""
    return sized_workspace(row_model(batch, 0), batch.delay_steps.max() + 1)


@allocating_kernel
def _rollout_row(batch, row, ws, sequence, virtual_force, x, states, clearances, torques):
    return rollout(row_model(batch, row), ws, sequence, virtual_force, x, states, clearances,
                   torques)  # fmt: skip


@allocating_kernel
def _advance_row(batch, row, ws, x, step, psc, virtual_force, states, clearances, torques,
                 slot, memory, motors, out_memory, out_motors):  # fmt: skip
    """One interval of model row ``row``; with ``slot`` >= 0 from the controller memory in
    row ``slot`` of ``memory`` (measurements) and ``motors`` (u_{k-1}), its memory after
    the interval into that row of ``out_memory`` and ``out_motors`` (docs/batch.md)."""
    model = row_model(batch, row)
    if slot >= 0:
        load_memory(model, ws, step, memory[slot], motors[slot])
    status, energy, done, clear = advance(model, ws, x, step, psc, model.steps_per_interval,
                                          virtual_force, states, clearances, torques)  # fmt: skip
    if slot >= 0:
        store_memory(model, ws, step + done, out_memory[slot], out_motors[slot])
    return status, energy, done, clear


@parallel_kernel
def _rollout_rows(batch, per_row, sequences, virtual_force, record, chunks, out_status,
                  out_energy, out_steps, out_clear, out_final, out_traj):  # fmt: skip
    rows = sequences.shape[0]
    n2 = 2 * batch.n[0]
    n_steps = batch.n_steps[0]
    for c in prange(chunks):
        ws = batch_workspace(batch)
        x = np.zeros(n2)
        length = n_steps + 1 if record else 0
        states = np.zeros((length, n2))
        clearances = np.zeros(length)
        torques = np.zeros((max(length - 1, 0), batch.m[0]))
        for b in range(c, rows, chunks):
            status, energy, steps, clear = _rollout_row(
                batch, b if per_row else 0, ws, sequences[b], virtual_force, x, states,
                clearances, torques,
            )  # fmt: skip
            out_status[b] = status
            out_energy[b] = energy
            out_steps[b] = steps
            out_clear[b] = reported_clearance(clear)
            for i in range(n2):
                out_final[b, i] = x[i]
            if record:
                for k in range(n_steps + 1):
                    row = k if k <= steps else steps  # hold the last state after a failure
                    for i in range(n2):
                        out_traj[b, k, i] = states[row, i]


@dataclass(frozen=True)
class BatchResult:
    """Per-row results of :func:`simulate_batch` (B rows).

    Attributes:
        outcome: (B,) int8, :class:`~ua_env.physics.outcome.Outcome` values.
        energy: (B,) eq. (21) over the steps each rollout ran.
        score: (B,) the penalised score of :mod:`ua_env.physics.outcome`.
        steps: (B,) RK4 steps run.
        min_clearance: (B,) [m]; inf without obstacles.
        final_state: (B, 2n) the last accepted state of each rollout.
        final_error: (B,) ``max_i |q_i - q_d,i|`` of the final state [rad].
        reached_goal: (B,) bool, the rollouts that *succeeded*: completed, and within the
            scenario's ``goal_tolerance`` of the goal (docs/outcomes.md).
        trajectories: (B, N+1, 2n) float32 if asked for, else None; after a failure the
            last accepted state is repeated to the end.
    """

    outcome: np.ndarray
    energy: np.ndarray
    score: np.ndarray
    steps: np.ndarray
    min_clearance: np.ndarray
    final_state: np.ndarray
    final_error: np.ndarray
    reached_goal: np.ndarray
    trajectories: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.outcome.shape[0])

    @property
    def completed(self) -> np.ndarray:
        """(B,) bool, the rollouts that ran the whole horizon (goal reached or not)."""
        return self.outcome == Outcome.COMPLETED

    def outcome_counts(self) -> dict[str, int]:
        """How many rows ended in each outcome, by label."""
        return {o.label: int(np.sum(self.outcome == o)) for o in Outcome}

    def best(self) -> int:
        """Index of the row with the lowest score."""
        return int(np.argmin(self.score))


def simulate_batch(
    scenario: Models,
    sequences,
    *,
    virtual_force: bool = True,
    trajectories: bool = False,
) -> BatchResult:
    """Play every row of ``sequences`` (shape (B, K), PSC indices) on ``scenario``.

    Runs in compiled code over all numba threads and releases the GIL. Row b equals
    ``ua_env.simulate(scenario, sequences[b], virtual_force=...)``.

    ``scenario`` may also be a list of scenarios or compiled models, or a
    :class:`~ua_env.physics.model_batch.ModelBatch`: row b then runs on model b, and
    ``sequences`` has one row per model (or a single row, played on every model).

    ``virtual_force`` and ``trajectories`` must be bools (``TypeError`` otherwise). A
    request whose arrays would take more than half the available memory (say
    ``trajectories=True`` on 10^6 rows: 4 bytes x rows x (N + 1) x 2n) raises
    :class:`ua_env.io.memory.ResourceLimitError` (a ``ValueError``) naming the size, before
    anything is allocated.

    >>> import numpy as np
    >>> result = simulate_batch("paper", np.full((4, 20), 2))
    >>> result.outcome_counts()["completed"]
    4
    """
    check_bool("virtual_force", virtual_force)
    check_bool("trajectories", trajectories)
    batch, per_row = resolve_models(scenario)
    n_intervals, n_steps = int(batch.n_intervals[0]), int(batch.n_steps[0])
    seqs = validate_sequences(sequences, n_intervals, batch.psc_controlled.shape[1])
    if per_row:
        seqs = np.ascontiguousarray(_broadcast_rows("sequences", seqs, batch_rows(batch)))
    rows, n2 = seqs.shape[0], 2 * int(batch.n[0])
    # The whole job's work, refused before anything runs if absurd (ua_env.io.cost).
    check_job_cost("simulate_batch", rows=rows, steps=n_steps, links=n2 // 2,
                   obstacles=int(batch.obstacle_count.max()))  # fmt: skip
    # The result arrays (8 bytes a number), and the float32 trajectories if asked for.
    recorded = 4 * rows * (n_steps + 1) * n2 if trajectories else 0
    check_allocation(
        f"simulate_batch of {rows:,} rows" + (" with trajectories" if trajectories else ""),
        8 * rows * (n2 + 5) + recorded,
    )
    status = np.zeros(rows, dtype=np.int64)
    energy = np.zeros(rows)
    steps = np.zeros(rows, dtype=np.int64)
    clear = np.zeros(rows)
    final = np.zeros((rows, n2))
    traj = np.zeros((rows, n_steps + 1, n2) if trajectories else (0, 1, n2), np.float32)
    # The thread policy of docs/performance.md (serial for a few rows, dynamic chunks).
    with parallel_rows(rows, "simulate") as chunks:
        _rollout_rows(
            batch, per_row, seqs, bool(virtual_force), bool(trajectories), chunks, status,
            energy, steps, clear, final, traj,
        )  # fmt: skip
    bound = batch.step_cost_bound if per_row else np.repeat(batch.step_cost_bound, rows)
    tolerance = batch.goal_tolerance if per_row else np.repeat(batch.goal_tolerance, rows)
    goal = batch.goal if per_row else np.repeat(batch.goal[:1], rows, axis=0)
    final_error = np.zeros(rows)
    score = _scores(energy, status, steps, n_steps, bound, final, goal, tolerance, final_error)
    return BatchResult(
        outcome=status.astype(np.int8),
        energy=energy,
        score=score,
        steps=steps,
        min_clearance=clear,
        final_state=final,
        final_error=final_error,
        reached_goal=reaches_goal(status, final_error, tolerance),
        trajectories=traj if trajectories else None,
    )


@allocating_kernel
def _scores(energy, status, steps, n_steps, step_cost_bound, final, goal, tolerance,
            out_error):  # fmt: skip
    """Each row's penalised score; its final angle error into ``out_error``."""
    out = np.empty(energy.shape[0])
    n = final.shape[1] // 2
    for b in range(energy.shape[0]):
        out_error[b] = goal_error(final[b], goal[b], n)
        out[b] = penalised_score(energy[b], status[b], steps[b], n_steps, step_cost_bound[b],
                                 out_error[b], tolerance[b])  # fmt: skip
    return out


@parallel_kernel
def _advance_rows(batch, per_row, states, step, pscs, virtual_force, memory, motors, chunks,
                  out_state, out_status, out_energy, out_clear, out_steps, out_memory,
                  out_motors):  # fmt: skip
    """The controller memory in ``memory`` (B, D, 2n) and ``motors`` (B, m), and after the
    interval in ``out_memory``, ``out_motors``; all four with no rows when the batch
    carries none."""
    rows = states.shape[0]
    n2 = 2 * batch.n[0]
    carry = motors.shape[0] > 0
    for c in prange(chunks):
        ws = batch_workspace(batch)
        x = np.zeros(n2)
        no_states = np.zeros((0, n2))
        no_clear = np.zeros(0)
        no_torque = np.zeros((0, batch.m[0]))
        for b in range(c, rows, chunks):
            for i in range(n2):
                x[i] = states[b, i]
            status, energy, done, clear = _advance_row(
                batch, b if per_row else 0, ws, x, step, pscs[b], virtual_force, no_states,
                no_clear, no_torque, b if carry else -1, memory, motors, out_memory, out_motors,
            )  # fmt: skip
            for i in range(n2):
                out_state[b, i] = x[i]
            out_status[b] = status
            out_energy[b] = energy
            out_clear[b] = reported_clearance(clear)
            out_steps[b] = done


@dataclass(frozen=True)
class IntervalResult:
    """Per-row results of :func:`advance_states` (B rows).

    Attributes:
        state: (B, 2n) the state at the end of the interval, or the last accepted state of
            a row that failed in it.
        outcome: (B,) int8, :class:`~ua_env.physics.outcome.Outcome` values: COMPLETED (0) if the
            row ran the whole interval, else what ended it.
        energy: (B,) eq. (21) over the interval's accepted steps.
        min_clearance: (B,) [m] over the interval's accepted steps; inf without obstacles.
        steps: (B,) int64, the RK4 steps accepted (the interval's length if completed):
            what a failure's penalised score needs (:mod:`ua_env.physics.outcome`).
        memory: the digital controllers' memory at the end of the interval (a
            :class:`~ua_env.rollouts.controller_memory.ControllerMemory` of B rows), the
            ``memory=`` of the next interval; None when no row has a delay or a torque
            response (nothing to remember).
    """

    state: np.ndarray
    outcome: np.ndarray
    energy: np.ndarray
    min_clearance: np.ndarray
    steps: np.ndarray | None = None
    memory: ControllerMemory | None = None

    def __len__(self) -> int:
        return int(self.outcome.shape[0])

    @property
    def completed(self) -> np.ndarray:
        """(B,) bool, the rows that ran the whole interval."""
        return self.outcome == Outcome.COMPLETED


def advance_states(
    scenario: Models,
    states,
    interval: int,
    pscs,
    *,
    virtual_force: bool = True,
    memory: ControllerMemory | None = None,
) -> IntervalResult:
    """Run switching interval ``interval`` from each row of ``states`` under ``pscs``.

    ``states`` is (B, 2n), ``[q, qdot]`` at the start of the interval (time
    ``interval * switch_interval``, which moving obstacles and the quintic nominal depend
    on); ``pscs`` is one PSC index per row, or one for every row. The same compiled code
    as :func:`simulate_batch` runs, so playing a sequence interval by interval from the
    scenario's start, summing the energies, gives ``simulate_batch``'s energy and final
    state to the last bit (as long as no interval fails: a failed row ends its rollout).
    The energy is a sum of non-negative step costs, so a prefix's energy is a lower bound
    on the energy of every sequence that starts with it: what branch and bound needs
    (``benchmarks/k50_bound.py``).

    >>> import numpy as np, ua_env
    >>> scenario = ua_env.load_scenario("paper")
    >>> step = advance_states(scenario, [scenario.start], 0, [2, 1, 0])
    >>> step.state.shape, step.completed.all()
    ((3, 6), True)

    One state and several PSCs broadcast, as above: the state is repeated for each PSC.
    With per-row models (a list of scenarios or models, or a ModelBatch, as for
    :func:`simulate_batch`) row b runs on model b; ``states`` and ``pscs`` then have one
    row per model, or one for all.
    **A digital controller with memory** (a delay or a torque response, docs/robustness.md)
    remembers past steps that the state does not hold: pass the previous interval's
    ``result.memory`` as ``memory`` (one row per row of ``states``, repeated with them);
    None at interval 0 is the start memory (x_{m,0} measured, u_{-1} = 0), and past
    interval 0 it is refused. With the memory passed on, interval by interval gives
    ``simulate_batch``'s result to the last bit here too. For rows that remember nothing
    ``memory`` is not read and ``result.memory`` is None.

    Raises ``ValueError`` for a wrong shape, a non-finite state, an interval outside
    ``0 .. K-1``, a PSC index out of range or a missing or misshapen memory;
    ``TypeError`` for a ``virtual_force`` that is not a bool or a ``memory`` that is not a
    :class:`~ua_env.rollouts.controller_memory.ControllerMemory`.
    """
    check_bool("virtual_force", virtual_force)
    batch, per_row = resolve_models(scenario)
    n2, k, p = 2 * int(batch.n[0]), int(batch.n_intervals[0]), batch.psc_controlled.shape[1]
    x = as_array("states", states, np.float64)
    if x.ndim != 2 or x.shape[1] != n2 or x.shape[0] == 0:
        raise ValueError(
            f"states must have shape (B, {n2}): one [q, qdot] row per state, B >= 1; "
            f"got shape {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        row = int(np.argwhere(~np.isfinite(x))[0, 0])
        raise ValueError(f"states[{row}] is not finite: {x[row].tolist()}")
    interval = check_int("interval", interval, error=TypeError)
    if not 0 <= interval < k:
        raise ValueError(f"interval {interval} is outside 0 .. {k - 1} (K = {k})")
    psc = as_array("pscs", pscs)
    if psc.ndim == 0:
        psc = psc.reshape(1)
    if psc.ndim != 1:
        raise ValueError(f"pscs must be one PSC index per row, got shape {psc.shape}")
    psc = check_pscs(psc, p, name="pscs", shape=("B",))
    if x.shape[0] == 1 and psc.shape[0] > 1:
        x = np.repeat(x, psc.shape[0], axis=0)
    elif psc.shape[0] == 1:
        psc = np.repeat(psc, x.shape[0])
    if psc.shape[0] != x.shape[0]:
        raise ValueError(
            f"{psc.shape[0]} PSC indices for {x.shape[0]} states: give one per state, or one"
        )
    psc = np.ascontiguousarray(psc)
    memory = interval_memory(batch, memory, interval, x.shape[0], psc.shape[0])
    if per_row:
        x = _broadcast_rows("states", x, batch_rows(batch))
        psc = _broadcast_rows("pscs", psc, batch_rows(batch))
        if memory is not None:
            memory = ControllerMemory(
                _broadcast_rows("memory", memory.measurements, batch_rows(batch)),
                _broadcast_rows("memory", memory.torques, batch_rows(batch)),
            )
    rows = x.shape[0]
    x = np.ascontiguousarray(x)
    out_state = np.empty((rows, n2))
    status = np.zeros(rows, dtype=np.int64)
    energy = np.zeros(rows)
    clear = np.zeros(rows)
    done = np.zeros(rows, dtype=np.int64)
    m = int(batch.m[0])
    carried = memory if memory is not None else empty_memory(0, 0, n2, m)
    out = empty_memory(len(carried), carried.measurements.shape[1], n2, m)
    with parallel_rows(rows, "advance") as chunks:
        _advance_rows(
            batch, per_row, x, interval * int(batch.steps_per_interval[0]), psc,
            bool(virtual_force), np.ascontiguousarray(carried.measurements),
            np.ascontiguousarray(carried.torques), chunks, out_state, status, energy, clear,
            done, out.measurements, out.torques,
        )  # fmt: skip
    return IntervalResult(
        state=out_state, outcome=status.astype(np.int8), energy=energy, min_clearance=clear,
        steps=done, memory=None if memory is None else out,
    )
