"""Which controller the arm runs, and one that sees it late: MPC's ``identify_delay`` and
``verify_delay`` (:class:`~optimizers.solvers.mpc.settings.MPCSettings`; docs/robustness.md,
"The controller's delay told from the motion").

The replanner's model runs the controller the scenario states, continuous unless it says
otherwise; a real controller samples and holds and sees the arm some steps late, and its
latency is seldom told. :class:`ControllerCandidates` tells it from the motion;
:func:`late_scenario` is the scenario under a controller that sees the state a given delay
late, the one the switch check's late members play.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from optimizers.solvers.mpc.prediction import sensor_sigma
from ua_env.physics.model_batch import ModelBatch, take_rows
from ua_env.rollouts.batch import advance_states
from ua_env.rollouts.controller_memory import ControllerMemory, empty_memory
from ua_env.scenarios.parts import ScenarioError
from ua_env.scenarios.plant import delay_steps
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "DELAY_RATIO",
    "ControllerCandidates",
    "delay_in_steps",
    "late_scenario",
    "run_by_controller",
]

#: A candidate controller replaces the one in use once its squared error to the measured
#: motion so far is below this share of that one's. Where the controller is what the model
#: gets wrong, the right candidate's error is far below the others' from the first interval
#: on (on the validation runs 0.01-0.1 times the continuous controller's at the first
#: update); under noise or pushes, which no candidate explains, the errors stay alike (in
#: single intervals 0.06-1 times, mostly 0.2-0.7, and the rule compares the sums since the
#: start: docs/robustness.md "The controller's delay told from the motion"), and the model
#: stays.
DELAY_RATIO = 0.2


def delay_in_steps(label: str, delay: float, scenario: Scenario) -> int:
    """``delay`` [s] (the setting ``label``) in whole time steps of ``scenario``;
    ValueError naming the setting for a delay off the time grid."""
    try:
        return delay_steps(delay, scenario.time_step)
    except ScenarioError:
        raise ValueError(f"{label} ({delay} s) must be a whole number of time steps of "
                         f"{scenario.time_step} s") from None  # fmt: skip


def run_by_controller(batch: ModelBatch, sample_hold, delay_steps) -> ModelBatch:
    """``batch`` with its rows run by a digital controller that samples and holds (or not)
    and sees the state ``delay_steps`` late: one value for every row or one per row; in
    place, returned."""
    batch.sample_hold[:] = sample_hold
    batch.delay_steps[:] = delay_steps
    return batch


def late_scenario(scenario: Scenario, delay: float) -> Scenario:
    """``scenario`` played by a sample-and-hold controller that sees the state ``delay``
    seconds late (checked on the time grid as ``verify_delay``)."""
    delay_in_steps("verify_delay", delay, scenario)
    late = dataclasses.replace(scenario.disturbances, sample_hold=True, delay=delay)
    return dataclasses.replace(scenario, disturbances=late)


class ControllerCandidates:
    """The controllers the arm may run, each with its misfit to the motion so far and its
    memory, and the one in use (:attr:`in_use`).

    Args:
        scenario: the nominal scenario.
        longest: the longest delay considered [s] (``identify_delay``).
        own: the scenario's own controller, (sample-and-hold, delay in steps), the one in
            use until another explains the motion better.

    The candidates are ``own``, then sample-and-hold with 1 .. D steps of delay (without a
    delay, sampling and holding moves the arm too little from a continuous controller for
    the motion to tell them apart).
    """

    def __init__(self, scenario: Scenario, longest: float, own: tuple[bool, int]):
        steps = delay_in_steps("identify_delay", longest, scenario)
        self.scenario = scenario
        self.candidates = [own] + [(True, d) for d in range(1, steps + 1) if (True, d) != own]
        self.misfit = np.zeros(len(self.candidates))
        self.index = 0  # the candidate in use
        # Each candidate's controller memory at the current interval's start.
        self.memories: list[ControllerMemory | None] = [None] * len(self.candidates)

    @property
    def in_use(self) -> tuple[bool, int]:
        return self.candidates[self.index]

    @property
    def memory(self) -> ControllerMemory | None:
        """The controller in use's memory at the current interval's start."""
        return self.memories[self.index]

    def tell(self, arm: ModelBatch, last, measured, virtual_force: bool):
        """Take in the interval just measured: play ``last`` = (the state planned from, its
        interval, the PSC applied) on ``arm`` (the identified arm, one row) under each
        candidate, each from its own memory; add each end state's squared error to the
        ``measured`` state, in units of :func:`~optimizers.solvers.mpc.prediction.
        sensor_sigma`, to its misfit; the least misfit candidate comes into use once its
        misfit is below :data:`DELAY_RATIO` times the one in use's. Returns (whether the
        controller in use changed, its memory at the start of that last interval, for the
        filter's update); the memories move on to this interval's start."""
        c = len(self.candidates)
        rows = run_by_controller(take_rows(arm, np.zeros(c, dtype=np.int64)),
                                 *zip(*self.candidates, strict=True))  # fmt: skip
        longest, n2 = int(rows.delay_steps.max()), 2 * self.scenario.n_joints
        memories = [
            (m or empty_memory(1, 0, n2, int(rows.m[0]))).fitted(longest, last[0])
            for m in self.memories
        ]  # fmt: skip
        stacked = ControllerMemory(np.concatenate([m.measurements for m in memories]),
                                   np.concatenate([m.torques for m in memories]))  # fmt: skip
        step = advance_states(rows, np.repeat(last[0][None, :], c, axis=0), last[1], last[2],
                              virtual_force=virtual_force, memory=stacked)  # fmt: skip
        residual = (np.asarray(measured)[None, :] - step.state) / sensor_sigma(self.scenario)
        self.misfit += np.where(step.completed, np.sum(residual**2, axis=1), np.inf)
        best = int(np.argmin(self.misfit))
        changed = bool(self.misfit[best] < DELAY_RATIO * self.misfit[self.index])
        if changed:
            self.index = best
        at_start = self.memories[self.index]
        self.memories = [step.memory.take([b]) for b in range(c)]
        return changed, at_start
