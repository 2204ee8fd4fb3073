"""OMPL's kinodynamic planners as solvers: ``ompl-rrt``, ``ompl-kpiece`` and ``ompl-est``.

The switching problem is posed to OMPL's control planners (``ompl.control``, the ``planning``
extra) as kinodynamic planning:

* **state**: ``(q, qdot, j)``, the arm's state at the start of switching interval ``j``,
  a real vector of 2n + 1 coordinates (see :class:`StateCodec` for their scaling);
* **control**: one PSC held for exactly one switching interval: a real control ``u`` in
  ``[0, P)``, floored to the PSC index; every motion lasts one control step;
* **propagation**: :class:`ua_env.rollouts.stepper.IntervalStepper`, one call of the
  project's compiled interval step (:func:`ua_env.physics.integrator.advance`, the one
  every engine runs) per state, as OMPL asks for them, from time ``j * switch_interval``,
  into a workspace and a state buffer allocated once per solve and checked once; a
  propagation asked for again is answered from memory (see *Repeated propagations*);
* **validity**: not failed: an interval that ends in a collision, a singular inertia
  matrix or a divergence gives an invalid state, which the planner discards;
* **goal**: all K intervals played (``j = K``), so a solution path is a whole switching
  sequence.

RRT, KPIECE1 and EST do not optimise a cost: each planning run stops at its first whole
sequence. So the solver plans again and again, a fresh tree each time, until the budget is
spent, and :class:`~optimizers.solvers.base.Problem` keeps the best sequence. A run that the budget
cuts short ends with OMPL's *approximate* solution, the path that got furthest; its last PSC
is held to the end to make a whole sequence (the tail the ``receding`` solver uses).

**Budget**: K interval propagations count as one evaluation (a whole rollout's worth of
compiled work), charged with :meth:`~optimizers.solvers.base.Problem.charge` after every planning
run; the sequence the run returns is then scored by
:meth:`~optimizers.solvers.base.Problem.evaluate` (one more evaluation, unless seen before), so the
result, its history and the leaderboard all use the same scores. A run may propagate only
what the budget has left after reserving that one evaluation.

**Repeated propagations**: every planning run grows a fresh tree from the same start, and
a node is extended again by controls that floor to a PSC it had: of a job's propagations on
``middle-circle``, 73-97 % repeat an earlier one. The step is deterministic, so a result is
kept by its start state (the decoded ``[q, qdot]``, bit for bit), interval and PSC, and a
repeat is answered from it without stepping: the same trees, paths, scores and evaluations.
A repeat still counts as a propagation (the budget counts what the planner asks for, as if
each were stepped); ``extra`` gives ``reused``, and ``steps`` counts the RK4 steps run. A
model whose controller remembers past steps (a delay, a torque response) is stepped every
time: its result depends on the stepper's memory, not on the state alone.

**Seeding**: ``ompl.util.RNG.setSeed`` with a seed drawn from the run's ``problem.rng``,
before any of the run's OMPL objects exist; OMPL then repeats exactly (it logs an error that
seeding after the first RNG "will not lead to deterministic sampling", which is silenced:
every RNG a run uses is made after the call, and the tests check that runs repeat).

**Wall-time cap** (``time_limit``, seconds, default none): the deadline every solver meets
through its :class:`~optimizers.solvers.base.Problem` (``solve(..., time_limit=...)``; the
setting here is the same deadline, the smaller of the two winning). No planning run starts
after it, and the running one is terminated there (OMPL's termination condition), its path
still scored, even with budget left; the result's ``stopped_by`` is then ``"time"`` and its
``extra`` says ``capped``. A capped run depends on the machine's speed, so it repeats only
where the cap does not bite. The leaderboard gives every solver the same time limit;
``benchmarks/bench_ompl.py`` measures what one OMPL evaluation costs (docs/leaderboard.md).

SST and PDST, OMPL's other control planners, have Python classes but no constructor in the
``ompl`` 2.0.1 wheel, so they are not offered; see :data:`PLANNERS`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numba

from optimizers.solvers.base import Problem, Solver, check_time_limit
from optimizers.solvers.ompl_library import import_ompl, ompl_log_level, ompl_version
from optimizers.solvers.ompl_states import PlannedPath, StateCodec
from optimizers.solvers.registry import register_solver
from ua_env.io.checks import check_bool
from ua_env.physics.outcome import Outcome
from ua_env.rollouts.batch import advance_states
from ua_env.rollouts.controller_memory import has_memory
from ua_env.rollouts.stepper import IntervalStepper
from ua_env.scenarios.scenario import Scenario

__all__ = [
    "PLANNERS",
    "IntervalPlanner",
    "OMPLEST",
    "OMPLKPIECE",
    "OMPLPlanner",
    "OMPLRRT",
    "PlannedPath",
    "StateCodec",
    "STEPPINGS",
    "import_ompl",
]

#: How :class:`IntervalPlanner` may step a state (its ``stepping``): the lean stepper, or
#: the checked batch function of before (for the cost comparison of bench_ompl.py).
STEPPINGS = ("stepper", "advance_states")

#: The most propagation results one :class:`IntervalPlanner` keeps for repeats (a few
#: hundred bytes each): past it, new results are no longer kept (those kept are still reused).
REUSE_LIMIT = 1 << 18


@dataclass
class _Ledger:
    """The propagation count, its cap, the RK4 steps run, the propagations answered from
    ``known`` (the results by start state, interval and PSC: the module's *Repeated
    propagations*) and the energy of every interval the planner played.

    The OMPL callbacks close over this and nothing of OMPL's: a callback that referred to an
    OMPL object would make a reference cycle through C++ that Python cannot collect.
    """

    propagations: int = 0
    cap: int = 0
    steps: int = 0
    reused: int = 0
    known: dict[tuple[bytes, int, int], tuple[tuple[float, ...] | None, float]] = field(
        default_factory=dict
    )
    energies: dict[tuple[float, ...], float] = field(default_factory=dict)


class IntervalPlanner:
    """One OMPL control planner set up on one scenario (the formulation of the module).

    Args:
        scenario: what to plan on.
        planner: an ``ompl.control`` class name: ``"RRT"``, ``"KPIECE1"`` or ``"EST"``.
        virtual_force: VSDM on (the paper's method) or off.
        seed: for ``ompl.util.RNG.setSeed`` (a positive integer), or None to leave OMPL's
            generator alone (then runs do not repeat).
        angle_cells: KPIECE1 and EST grid their projection (the interval index and the
            joint angles): one cell per interval, ``angle_cells`` cells across each angle's
            range.
        stepping: how ``propagate`` steps a state: ``"stepper"`` (the default,
            :class:`ua_env.rollouts.stepper.IntervalStepper`: one compiled call, nothing
            checked or allocated per call) or ``"advance_states"`` (the checked batch
            function on one row, the path before it; kept for ``benchmarks/bench_ompl.py``'s
            comparison). Both give the same numbers to the last bit.
        reuse: answer a propagation asked for again from the first one's result (the
            module's *Repeated propagations*; ``"stepper"`` only, and never for a model
            whose controller remembers past steps); False steps every time. The same
            plans either way.

    :meth:`plan` runs the planner once, a fresh tree each time, the generator going on.
    """

    def __init__(
        self,
        scenario: Scenario,
        planner: str,
        *,
        virtual_force: bool = True,
        seed: int | None = None,
        angle_cells: int = 16,
        stepping: str = "stepper",
        reuse: bool = True,
    ):
        ob, oc, ou = import_ompl()
        if not hasattr(oc, planner):
            raise ValueError(f"ompl.control has no planner {planner!r}")
        if seed is not None:
            with ompl_log_level(ou, ou.LOG_NONE):  # "generation already started": see above
                ou.RNG.setSeed(int(seed))
        self.scenario = scenario
        self.codec = codec = StateCodec.for_scenario(scenario)
        self._ledger = ledger = _Ledger()
        self._ob, self._ou = ob, ou
        n, k = scenario.arm.n_joints, scenario.n_intervals
        self.n_controllers = n_controllers = scenario.n_pscs
        index = codec.dimension - 1  # the coordinate of the interval index

        space = ob.RealVectorStateSpace(codec.dimension)
        bounds = ob.RealVectorBounds(codec.dimension)
        for d in range(codec.dimension):
            bounds.setLow(d, float(codec.low[d]))
            bounds.setHigh(d, float(codec.high[d]))
        space.setBounds(bounds)
        cells = [float(codec.scale[-1])] + [
            float(codec.high[d] - codec.low[d]) / angle_cells for d in range(n)
        ]
        self._projection = ob.RealVectorOrthogonalProjectionEvaluator(
            space, cells, [index, *range(n)]
        )
        space.registerDefaultProjection(self._projection)
        controls = oc.RealVectorControlSpace(space, 1)
        control_bounds = ob.RealVectorBounds(1)
        control_bounds.setLow(0.0)
        control_bounds.setHigh(float(n_controllers))
        controls.setBounds(control_bounds)

        info = oc.SpaceInformation(space, controls)
        info.setPropagationStepSize(1.0)
        info.setMinMaxControlDuration(1, 1)  # one motion = one switching interval
        force = bool(virtual_force)

        if stepping == "stepper":
            # The lean path: one compiled advance() per call into a buffer allocated once,
            # checked once here (ua_env.rollouts.stepper); the codec's powers of two in
            # plain floats, so decoding and encoding stay exact.
            stepper = IntervalStepper(scenario, virtual_force=force)
            x, step = stepper.state, stepper.step
            scales = [float(v) for v in codec.scale]
            state_dims = range(codec.dimension - 1)
            interval_scale = scales[index]
            top = n_controllers - 1
            # The results kept for repeats; None steps every time (the stepper's controller
            # memory would make a result depend on the call before it).
            known = ledger.known if reuse and not has_memory(stepper.model) else None

            def propagate(start, control, duration, result):
                coordinate = start[index]
                interval = -1 if coordinate < 0 else round(coordinate / interval_scale)
                if interval >= k or ledger.propagations >= ledger.cap:
                    result[index] = -1.0  # nothing left to play, or no budget: no motion
                    return
                for d in state_dims:
                    x[d] = start[d] / scales[d]
                psc = int(control[0])
                if psc > top:
                    psc = top
                ledger.propagations += 1
                # Keyed by the decoded state's bytes: the very input of the step (0.0 and
                # -0.0, equal as floats, are told apart).
                key = (x.tobytes(), interval, psc) if known is not None else None
                outcome = known.get(key) if key is not None else None
                if outcome is None:
                    status, energy, steps, _ = step(interval, psc)
                    ledger.steps += steps
                    values = None
                    if not status:
                        values = (*[v * s for v, s in zip(x.tolist(), scales, strict=False)],
                                  (interval + 1) * interval_scale)  # fmt: skip
                    outcome = values, energy
                    if key is not None and len(known) < REUSE_LIMIT:
                        known[key] = outcome
                else:
                    ledger.reused += 1
                values, energy = outcome
                if values is None:
                    result[index] = -1.0  # failed: invalid
                    return
                for d, value in enumerate(values):
                    result[d] = value
                ledger.energies[values] = energy

        elif stepping == "advance_states":  # the old path, for benchmarks/bench_ompl.py

            def propagate(start, control, duration, result):
                interval = codec.decode_interval(start[index])
                if interval >= k or ledger.propagations >= ledger.cap:
                    result[index] = -1.0  # nothing left to play, or no budget: no motion
                    return
                x = codec.decode_state([start[d] for d in range(codec.dimension)])
                psc = min(int(control[0]), n_controllers - 1)
                step = advance_states(scenario, x[None], interval, psc, virtual_force=force)
                ledger.propagations += 1
                ledger.steps += int(step.steps[0])
                if step.outcome[0] != Outcome.COMPLETED:
                    result[index] = -1.0  # failed: invalid
                    return
                values = codec.encode(step.state[0], interval + 1)
                for d, value in enumerate(values):
                    result[d] = value
                ledger.energies[values] = float(step.energy[0])

        else:
            raise ValueError(f"stepping must be one of {', '.join(STEPPINGS)}, got {stepping!r}")

        info.setStatePropagator(propagate)
        info.setStateValidityChecker(lambda state: state[index] >= 0.0)

        goal_value, half = float(k * codec.scale[-1]), 0.5 * float(codec.scale[-1])

        class AllIntervalsPlayed(ob.GoalRegion):
            """Reached when the interval index is K; the distance counts intervals left."""

            def distanceGoal(self, state):
                return goal_value - state[index]

        self._goal = AllIntervalsPlayed(info)
        self._goal.setThreshold(half)
        self._setup = oc.SimpleSetup(info)
        start = space.allocState()
        for d, value in enumerate(codec.encode(scenario.start, 0)):
            start[d] = value
        self._setup.setStartState(start)
        self._setup.setGoal(self._goal)
        self._setup.setPlanner(getattr(oc, planner)(info))
        with ompl_log_level(ou, ou.LOG_WARN):
            self._setup.setup()

    @property
    def propagations(self) -> int:
        """Interval propagations spent so far, over every :meth:`plan`."""
        return self._ledger.propagations

    @property
    def steps(self) -> int:
        """RK4 steps those propagations ran (a failed one stops at its failure; a reused
        one runs none)."""
        return self._ledger.steps

    @property
    def reused(self) -> int:
        """Propagations answered from an earlier one's result (see ``reuse``)."""
        return self._ledger.reused

    def plan(self, max_propagations: int, deadline: float = math.inf) -> PlannedPath:
        """Plan once, with at most ``max_propagations`` interval propagations, from a fresh
        tree; the run stops at its first whole sequence, or once ``time.perf_counter()``
        passes ``deadline``."""
        ledger = self._ledger
        before = ledger.propagations
        ledger.cap = before + max_propagations
        ledger.energies.clear()  # a fresh tree: the last run's intervals are gone
        self._setup.clear()

        def done() -> bool:
            return ledger.propagations >= ledger.cap or time.perf_counter() >= deadline

        with ompl_log_level(self._ou, self._ou.LOG_WARN):  # no progress report per run
            self._setup.solve(self._ob.PlannerTerminationCondition(done))
        pscs, energy = [], 0.0
        if self._setup.haveSolutionPath():
            path = self._setup.getSolutionPath()
            dimension = self.codec.dimension
            for i in range(path.getControlCount()):
                pscs.append(min(int(path.getControl(i)[0]), self.n_controllers - 1))
                state = path.getState(i + 1)
                energy += ledger.energies[tuple(state[d] for d in range(dimension))]
        return PlannedPath(
            pscs=tuple(pscs),
            energy=energy,
            exact=bool(self._setup.haveExactSolutionPath()),
            propagations=ledger.propagations - before,
        )


class OMPLPlanner(Solver):
    """Base of the OMPL solvers: plan again and again within the budget, keep the best.

    Args:
        angle_cells: cells across each joint angle's range in the grid of KPIECE1 and EST
            (see :class:`IntervalPlanner`).
        time_limit: the wall-time cap of one solve in seconds (positive), or None for none
            (see the module docstring): the same :class:`~optimizers.solvers.base.Problem`
            deadline as ``solve(..., time_limit=...)``, the smaller of the two winning.
        stepping: how a state is propagated (:class:`IntervalPlanner`'s ``stepping``): the
            lean ``"stepper"`` (default) or the old ``"advance_states"``, kept for the cost
            comparison of ``benchmarks/bench_ompl.py``.
        reuse: answer repeated propagations from memory (default; the same results, see
            :class:`IntervalPlanner`); False for the cost comparison of bench_ompl.py.

    Needs the ``planning`` extra (``ompl``); constructing a solver without it raises an
    ImportError that says so.
    """

    #: the ``ompl.control`` class, set by each subclass
    planner: ClassVar[str] = ""
    #: a board row written before ``reuse`` existed stepped every propagation, which gives
    #: the results of reusing them (:func:`optimizers.benchmark.leaderboard.jobs.stale_settings`)
    ADDED_SETTINGS: ClassVar[dict[str, Any]] = {"reuse": True}

    def __init__(
        self,
        angle_cells: int = 16,
        time_limit: float | None = None,
        stepping: str = "stepper",
        reuse: bool = True,
    ):
        if isinstance(angle_cells, bool) or not isinstance(angle_cells, int) or angle_cells < 1:
            raise ValueError(f"angle_cells must be a positive integer, got {angle_cells!r}")
        if stepping not in STEPPINGS:
            raise ValueError(f"stepping must be one of {', '.join(STEPPINGS)}, got {stepping!r}")
        time_limit = check_time_limit(time_limit)
        check_bool("reuse", reuse)
        import_ompl()
        self.angle_cells = angle_cells
        self.time_limit = time_limit  # Solver.solve makes it the Problem's deadline
        self.stepping = stepping
        self.reuse = reuse

    def default_budget(self, scenario) -> int:
        return 5_000

    def _search(self, problem: Problem) -> dict[str, Any]:
        k = problem.n_intervals
        if problem.budget < 2:
            raise ValueError(
                f"a budget of {problem.budget} leaves nothing to plan with: {self.name} needs "
                "2 evaluations at least (K propagations, and the sequence's evaluation)"
            )
        deadline = problem.deadline  # the solve's time limit (Solver.solve), inf without
        threads = numba.get_num_threads()
        # OMPL asks for one state at a time; a one-row parallel kernel that wakes every
        # thread per call is many times slower than one thread on a loaded machine.
        numba.set_num_threads(1)
        try:
            planner = IntervalPlanner(
                problem.scenario,
                self.planner,
                virtual_force=problem.virtual_force,
                seed=int(problem.rng.integers(1, 2**31)),
                angle_cells=self.angle_cells,
                stepping=self.stepping,
                reuse=self.reuse,
            )
            runs = exact = charged = 0
            while True:
                # Evaluations spent on scoring sequences, and what the next run may
                # propagate: the rest of the budget but one evaluation, to score its path.
                # (So neither call below can exceed the budget.)
                scored = problem.evaluations - charged
                allowed = (problem.budget - scored - 1) * k - planner.propagations
                if allowed <= 0:
                    break
                if problem.time_is_up():  # never before the first run's sequence is scored
                    break
                path = planner.plan(allowed, deadline)
                runs += 1
                exact += path.exact
                # The run's propagations first, then its sequence: so the history says
                # what the sequence cost when it was found.
                owed = planner.propagations // k - charged
                problem.charge(owed)
                charged += owed
                # The run began before the deadline: its sequence is scored even past it
                # (a batch that started runs to its end).
                problem.evaluate(path.sequence(k)[None], closing=True)
                if path.propagations == 0:  # the planner cannot move (or the cap stopped it)
                    problem.time_is_up()  # records a stop by the deadline, if it was that
                    break
            if planner.propagations % k:  # a started evaluation counts as a whole one
                problem.charge(1)
                charged += 1
        finally:
            numba.set_num_threads(threads)
        return {
            "planner": self.planner,
            "ompl_version": ompl_version(),
            "runs": runs,
            "exact_runs": exact,
            "propagations": planner.propagations,
            "steps": planner.steps,
            "reused": planner.reused,
            "propagation_evaluations": charged,
            "time_limit": problem.time_limit,
            "stepping": self.stepping,
            # stopped by the wall-time cap with budget left (SolveResult.stopped_by "time")
            "capped": problem.stopped_by == "time",
        }


@register_solver
class OMPLRRT(OMPLPlanner):
    """OMPL's kinodynamic RRT (``ompl.control.RRT``), replanned within the budget."""

    name = "ompl-rrt"
    planner = "RRT"


@register_solver
class OMPLKPIECE(OMPLPlanner):
    """OMPL's KPIECE1 (``ompl.control.KPIECE1``), replanned within the budget."""

    name = "ompl-kpiece"
    planner = "KPIECE1"


@register_solver
class OMPLEST(OMPLPlanner):
    """OMPL's EST (``ompl.control.EST``), replanned within the budget."""

    name = "ompl-est"
    planner = "EST"


#: Registry name -> the ``ompl.control`` class it runs.
PLANNERS = {cls.name: cls.planner for cls in (OMPLRRT, OMPLKPIECE, OMPLEST)}
