"""One state, one switching interval at a time, with nothing but the compiled step per call.

:func:`ua_env.advance_states` takes many states one interval on and checks everything it is
given (shapes, finiteness, the interval, every PSC index) and allocates its results at
every call: right for a tree search that grows hundreds of rows at once, ~200 us of
overhead for one row. A caller that asks for one state at a time, many thousand times
(OMPL's state propagator, :mod:`optimizers.solvers.ompl_planners`), wants the other trade:
:class:`IntervalStepper` checks the scenario and the virtual-force switch once, allocates
one workspace and one state buffer once, and then each :meth:`IntervalStepper.step` is one
call of the compiled :func:`ua_env.physics.integrator.advance` (the step loop every engine
runs: :func:`ua_env.simulate`, :func:`ua_env.simulate_batch`, the env), through the
compiled entry point of its overload, without numba's per-call type dispatch.

Same code, same numbers: playing a sequence interval by interval from the start gives
:func:`ua_env.simulate`'s energy and final state to the last bit
(``tests/test_ompl_solvers.py``).

>>> stepper = IntervalStepper("paper")
>>> start = stepper.reset()
>>> status, energy, steps, clearance = stepper.step(0, 2)
>>> status == 0, steps == stepper.steps_per_interval
(True, True)

Nothing is checked per call: ``interval`` must lie in ``0 .. K-1`` and ``psc`` in
``0 .. P-1``, and :attr:`IntervalStepper.state` must hold a finite ``[q, qdot]``; a
caller that cannot promise that uses :func:`ua_env.advance_states`. The stepper is not
thread-safe (one workspace): one per thread. Its workspace carries a digital controller's
memory (a delay or a torque response) from one step to the next: right for one run played
interval by interval from :meth:`IntervalStepper.reset`, wrong for steps from unrelated
states (the memory is the last step's, not the state's); those want
:func:`ua_env.advance_states` with ``memory=``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np

from ua_env.io.checks import check_bool
from ua_env.physics.integrator import NO_OBSTACLE, advance
from ua_env.physics.model import Model, make_workspace, model_for
from ua_env.scenarios.scenario import Scenario

__all__ = ["IntervalStepper"]


class IntervalStepper:
    """Step one state through one switching interval per call (see the module docstring).

    Args:
        scenario: a scenario (name, path or object) or its compiled
            :class:`~ua_env.physics.model.Model`.
        virtual_force: VSDM on (the paper's method) or off; a bool.

    Attributes:
        model: the compiled model.
        state: (2n,) float64, the state buffer ``[q, qdot]`` :meth:`step` advances in
            place: write the interval's start state into it, read the end state from it.
        n_intervals: K.
        n_controllers: P (valid PSC indices are 0 .. P-1).
        steps_per_interval: RK4 steps per interval.
    """

    def __init__(self, scenario: Scenario | str | Path | Model, *, virtual_force: bool = True):
        check_bool("virtual_force", virtual_force)
        model = scenario if isinstance(scenario, Model) else model_for(scenario)[1]
        self.model = model
        self.virtual_force = bool(virtual_force)
        self.n_intervals = int(model.n_intervals)
        self.n_controllers = int(model.psc_controlled.shape[0])
        self.steps_per_interval = int(model.steps_per_interval)
        n2 = 2 * int(model.n)
        self.state = np.zeros(n2)
        self._workspace = make_workspace(model)
        # advance() records nothing into arrays with zero rows.
        self._no_states = np.zeros((0, n2))
        self._no_clearances = np.zeros(0)
        self._no_torques = np.zeros((0, int(model.m)))
        self._call = self._entry_point()
        self.reset()

    def _args(self, step: int, psc: int) -> tuple:
        return (self.model, self._workspace, self.state, np.int64(step), np.int64(psc),
                np.int64(self.steps_per_interval), self.virtual_force, self._no_states,
                self._no_clearances, self._no_torques)  # fmt: skip

    def _entry_point(self):
        """The compiled overload of ``advance`` for these argument types, called without
        the dispatcher's per-call typing (~12 us of ~15 us per call); the dispatcher
        itself if numba does not expose it."""
        args = self._args(0, 0)
        saved = self.state.copy()
        advance(*args)  # compiles, or loads from the cache, the overload
        self.state[:] = saved
        try:
            signature = tuple(numba.typeof(a) for a in args)
            return advance.overloads[signature].entry_point
        except (AttributeError, KeyError, TypeError):  # pragma: no cover - numba internals
            return advance

    def reset(self) -> np.ndarray:
        """Put the scenario's start state into :attr:`state` and return the buffer."""
        self.state[:] = self.model.start
        return self.state

    def step(self, interval: int, psc: int) -> tuple[int, float, int, float]:
        """Run switching interval ``interval`` under PSC ``psc`` from :attr:`state`, which
        ends as the last accepted state.

        Returns ``(status, energy, steps, min_clearance)``: the
        :class:`~ua_env.physics.outcome.Outcome` value (0: the whole interval ran), eq.
        (21) over the accepted steps, how many were accepted, and their smallest clearance
        [m] (inf without obstacles). Nothing is checked (see the module docstring).
        """
        status, energy, steps, clearance = self._call(
            self.model, self._workspace, self.state, interval * self.steps_per_interval, psc,
            self.steps_per_interval, self.virtual_force, self._no_states, self._no_clearances,
            self._no_torques,
        )  # fmt: skip
        return status, energy, steps, math.inf if clearance >= NO_OBSTACLE else clearance
