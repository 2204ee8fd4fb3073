"""Online identification of the true arm for MPC: :class:`ArmEnsemble`, an ensemble Kalman
filter on the arm's parameters (:mod:`optimizers.solvers.mpc.solver`, docs/robustness.md "Closed
loop: mpc").

The controller knows the nominal arm; the arm that moves has other masses, lengths, centres
of mass and inertias (within the scenario's ``[uncertainty]`` ranges). Each interval's
measured motion tells which: the filter keeps an *ensemble* of M candidate arms, the
parameter vector ``p = (masses, lengths, com, inertias)`` (4n numbers) of each, drawn from
the prior (:func:`ua_env.rollouts.sampling.draw_plants` with a training seed, never the
held-out draws). After an interval run under a known PSC from a measured state it

1. rolls every member over that interval from the measured start plus the member's own
   fixed draw of the sensor noise (so that the predictions spread as a noisy start spreads
   the motion; :func:`ua_env.advance_states`, one call for the M rows): predictions y_i
   (2n),
2. updates the ensemble towards the measured end state y with the Kalman gain of the
   ensemble's own covariances, ``K = C_py (C_yy + R)^-1``, R the sensor noise variance
   times ``noise_scale**2`` (the controller also saw noisy states during the interval: a
   larger scale allows for that). The update is the *deterministic* ensemble filter
   (Sakov and Oke 2008): the mean moves by ``K (y - ybar)``, the deviations by
   ``-K dy / 2``, so no random numbers are drawn and a run repeats exactly,
3. clips every member into the prior's box (the uncertainty ranges; a centre of mass stays
   on its link).

The dynamics are M(q) q'' + h = B tau with M and h linear in the coupling matrix A and the
inertias (docs/physics.md), and A is smooth in p, so a member's predicted motion is
smooth in p and the linear update of the filter fits it well. The *identified arm* is the
ensemble mean: a real arm (its masses, lengths, centres of mass and inertias within the
prior's box), whose model row :meth:`ArmEnsemble.mean_model` builds as
:func:`ua_env.sample_models` builds a training plant's, without noise. The members
themselves are what the motion leaves possible: :meth:`ArmEnsemble.clears_on_members`
checks a plan on them.

The state, too (``track_state``). The replanner predicts from one state, and a measured
rate that is off by its noise moves the predicted end of the motion: near the goal
tolerance a noisy measurement alone can make the plan in hand look like a miss. With
``track_state`` every member also carries a state: it starts the interval from its own,
its controller sees sensor noise of the estimated size (so that the forecast spreads as
the noisy controller spreads the motion), and the update moves the states as the
parameters, towards the measurement with the gain of the forecast's covariances. Their
mean, :attr:`ArmEnsemble.estimate`, is what the replanner plans from: the motion the
members predict, corrected by what the sensors add. The rates' noise is estimated from
the innovations (the noise the scenario states is its floor); the angles' is the stated
one, and when they show more than the forecast and that noise allow, the forecast's
covariance is inflated for the update so that a push or a model error the members miss
is followed, not filtered away.

What the motion cannot tell. The joint angles and rates are measured, not where the links
are: a length enters the motion only through the coupling matrix A (docs/physics.md), and
the last link's length not at all (A holds its centre of mass, not its length), while the
clearance to an obstacle depends on every length directly. So the filter learns the
dynamics well (tests/test_mpc_estimation.py) and the geometry hardly: the identified arm
predicts the joint motion closely and its clearance only as well as the prior knows the
lengths.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from optimizers.solvers.mpc.controller_delay import run_by_controller
from optimizers.solvers.mpc.prediction import predict_rests, prediction_memory, sensor_sigma
from ua_env.physics.dynamics import coupling_matrix
from ua_env.physics.model import Disturbances, compile_model
from ua_env.physics.model_batch import ModelBatch, batch_rows, stack_models, take_rows
from ua_env.rollouts.batch import advance_states
from ua_env.rollouts.sampling import draw_plants
from ua_env.scenarios.scenario import Scenario

__all__ = ["ArmEnsemble", "arm_parameters", "models_of"]

#: The median of chi-squared with one degree of freedom: median(x**2) / sigma**2 of a
#: Gaussian x.
CHI2_MEDIAN = 0.454936423119572
#: The mean squared angle innovation, in units of its forecast variance, beyond which
#: the state update takes the measurement instead of the forecast: 9 (three standard
#: deviations on average over the joints) happens by chance with probability ~1e-5 for
#: three joints; a push or a model error beyond the prior passes it.
SURPRISE = 9.0
#: The parameter groups of p, in order (n numbers each).
GROUPS = ("masses", "lengths", "com", "inertias")


def arm_parameters(arm) -> np.ndarray:
    """The parameter vector p = (masses, lengths, com, inertias) of an Arm (4n numbers)."""
    return np.concatenate([np.asarray(getattr(arm, g), dtype=np.float64) for g in GROUPS])


def models_of(template: ModelBatch, parameters) -> ModelBatch:
    """One model row per parameter vector (rows of ``parameters``, (B, 4n)): ``template``'s
    single row (the controller's nominal model and the plant's disturbances) with its true
    arm replaced by that arm, as :func:`ua_env.physics.model.compile_model` builds it."""
    p = np.asarray(parameters, dtype=np.float64)
    n = int(template.n[0])
    masses, lengths, com, inertias = (p[:, i * n : (i + 1) * n] for i in range(4))
    batch = take_rows(template, np.zeros(len(p), dtype=np.int64))
    batch.plant_lengths[:] = lengths
    batch.plant_inertias[:] = inertias
    for b in range(len(p)):
        batch.plant_coupling[b] = coupling_matrix(masses[b], lengths[b], com[b])
    return batch


class ArmEnsemble:
    """An ensemble Kalman filter on the true arm's parameters (see the module docstring).

    Args:
        scenario: the nominal scenario, on the physical plant, with its ``[uncertainty]``
            table (the prior: the members are its training draws).
        size: M, the number of members (>= 2).
        seed: the training seed of the members' draws.
        noise_scale: R's standard deviations in units of the scenario's sensor noise (at
            least 1e-4 rad and 1e-3 rad/s).
        start_noise: the members' fixed start offsets, in the same units (see
            :meth:`update`).
        virtual_force: the VSDM on or off, as in the closed loop.

    ``parameters`` (M, 4n) are the members; :meth:`update` after each interval,
    :meth:`mean_model` the identified arm, :meth:`members` rows of the members.
    """

    def __init__(
        self,
        scenario: Scenario,
        size: int,
        seed: int,
        *,
        noise_scale: float = 1.0,
        start_noise: float = 1.0,
        track_state: bool = False,
        reforecast: bool = False,
        reforecast_once: bool = False,
        virtual_force: bool = True,
    ):
        if size < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {size}")
        u = scenario.uncertainty
        # The prior: the uncertainty table without its sensor and torque noise (the members
        # predict noise-free), the friction at the middle of its range.
        quiet = dataclasses.replace(u, q_noise=0.0, qd_noise=0.0, torque_noise=0.0)
        draws = draw_plants(scenario, size, seed, uncertainty=quiet)
        self.initial = np.array([arm_parameters(d.plant.arm) for d in draws])
        friction = (0.5 * sum(u.friction),) * scenario.n_joints if u.friction else ()
        self.template = stack_models(
            [compile_model(scenario, disturbances=Disturbances(friction=friction))]
        )
        self.scenario = scenario
        nominal = arm_parameters(scenario.arm)
        spread = np.concatenate([np.full(scenario.n_joints, getattr(u, g)) for g in GROUPS])
        self.low, self.high = nominal * (1.0 - spread), nominal * (1.0 + spread)
        n = scenario.n_joints
        sigma = sensor_sigma(scenario)
        self.noise_variance = (noise_scale * sigma) ** 2
        # Each member starts an interval from the measured state plus its own fixed draw of
        # the sensor noise, so that the ensemble's predictions spread as the noisy start
        # makes the motion spread, and the gain weighs the measurement accordingly.
        offsets = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
        self.start_offsets = offsets.standard_normal((size, 2 * n)) * sigma * start_noise
        self.virtual_force = virtual_force
        self.n = n
        self.track_state = bool(track_state)
        self.reforecast = bool(reforecast)
        self.reforecast_once = bool(reforecast_once)
        self.sigma, self.noise_scale = sigma, noise_scale
        # The noise the controller is told (0 if none): the floor of the estimated noise.
        self.told = np.concatenate([np.full(n, u.q_noise), np.full(n, u.qd_noise)])
        # Each member's own noise stream, for the sensor noise its controller sees.
        self.noise_seeds = np.random.default_rng(
            np.random.SeedSequence(seed, spawn_key=(3,))).integers(0, 2**62, size)
        self.reset()

    def reset(self) -> None:
        """Back to the prior members (no motion seen) on the scenario's own controller."""
        self.parameters = self.initial.copy()
        self.controller: tuple[bool, int] | None = None  # see set_controller
        self._members: ModelBatch | None = None
        self.states: np.ndarray | None = None  # (M, 2n) with track_state, once begun
        self.estimate: np.ndarray | None = None  # (2n,) the estimated state
        self.noise = self.told.copy()  # the sensor noise's std as estimated so far (2n)
        self._excess: list[float] = []  # the rates' squared innovations beyond the forecast
        self.update_rows = 0  # the rows over one interval the last update rolled
        self.reforecasts: list[int] = []  # the intervals whose update forecast again

    def copy(self) -> ArmEnsemble:
        """An independent filter in the same state (the prior and template shared)."""
        twin = object.__new__(ArmEnsemble)
        twin.__dict__.update(self.__dict__)
        twin.parameters = self.parameters.copy()
        twin.noise = self.noise.copy()
        twin._excess = list(self._excess)
        twin.reforecasts = list(self.reforecasts)
        return twin

    @property
    def size(self) -> int:
        return len(self.parameters)

    def set_controller(self, controller: tuple[bool, int] | None) -> None:
        """Play the members (and :meth:`mean_model`) with this controller from now on:
        (sample-and-hold, its delay in steps), or None for the scenario's own."""
        if controller != self.controller:
            self.controller = controller
            self._members = None

    def _on_controller(self, batch: ModelBatch) -> ModelBatch:
        return batch if self.controller is None else run_by_controller(batch, *self.controller)

    def members(self) -> ModelBatch:
        """The members as model rows (built once per update), on :attr:`controller`."""
        if self._members is None:
            self._members = self._on_controller(models_of(self.template, self.parameters))
        return self._members

    def verify_members(self, count: int) -> tuple[ModelBatch, np.ndarray | None]:
        """The first ``count`` members (all, if there are fewer) as model rows, and with
        ``track_state`` their states (else None): the members a plan is checked on."""
        rows = np.arange(min(count, self.size))
        return take_rows(self.members(), rows), None if self.states is None else self.states[rows]

    def mean_parameters(self) -> np.ndarray:
        return self.parameters.mean(axis=0)

    def mean_model(self) -> ModelBatch:
        """The identified arm (the members' mean) as a one-row ModelBatch, on
        :attr:`controller`."""
        return self._on_controller(models_of(self.template, self.mean_parameters()[None, :]))

    def begin(self, measured, start=None) -> np.ndarray:
        """Start estimating the state (``track_state``): every member at the known ``start``
        (the scenario's, where the arm starts) unless the ``measured`` angles lie more than
        6 noise deviations from it or no start is given, then at the measurement. The
        angles decide: the rates' noise is not known yet, and may be far above the told."""
        measured = np.asarray(measured, dtype=np.float64)
        x, n = measured, self.n
        if start is not None:
            start = np.asarray(start, dtype=np.float64)
            off = np.abs(measured[:n] - start[:n])
            if np.all(off <= 6.0 * np.maximum(self.noise[:n], self.sigma[:n])):
                x = start
        self.states = np.repeat(x[None, :], self.size, axis=0)
        self.estimate = x.copy()
        return x.copy()

    def update(self, start, interval: int, psc: int, measured, memory=None) -> None:
        """Take in the motion of ``interval``: from the measured ``start`` under ``psc`` to
        the ``measured`` state at its end (the filter step of the module docstring); a
        digital controller starts from ``memory`` (:func:`~optimizers.solvers.mpc.
        prediction.prediction_memory`). With ``track_state`` the members start from their
        own states, and their controllers see sensor noise of the estimated size (a noisy
        controller moves the arm off the noise-free path, and the forecast must spread as
        much); the update then also moves the states and :attr:`estimate`."""
        measured = np.asarray(measured, dtype=np.float64)
        step = self._forecast(start, interval, psc, memory, self.noise)
        self.update_rows = self.size  # rows over one interval this update rolled
        if self.track_state and self.reforecast:
            # The forecast spreads by the noise its controllers saw; rates measured far
            # noisier than that (the first interval, a noise never told) spread the motion
            # more than it shows, and the angles' innovation would pass for a push: forecast
            # again at the noise this innovation shows.
            y = step.state[step.completed]
            if len(y) >= 2:
                n = self.n
                var = y[:, n:].var(axis=0, ddof=1)
                innovation = measured[n:] - y[:, n:].mean(axis=0)
                shown = math.sqrt(max(0.0, float(np.mean(innovation**2 - var))))
                # Once: after the first update the noise is estimated, and what later
                # innovations show beyond it is motion the forecast missed, to be followed.
                if shown > 2.0 * max(self.noise[n], self.sigma[n]) and not (
                    self.reforecast_once and self._excess
                ):
                    noise = self.noise.copy()
                    noise[n:] = shown
                    step = self._forecast(start, interval, psc, memory, noise)
                    self.update_rows += self.size
                    self.reforecasts.append(interval)
        done = step.completed
        if done.sum() < 2:  # nothing to learn from: the members cannot tell the motion
            if self.track_state:
                self.begin(measured)
            return
        p, y = self.parameters[done], step.state[done]
        y_mean = y[0] + (y - y[0]).mean(axis=0)  # exactly the members' state if they agree
        dp, dy = p - p.mean(axis=0), y - y_mean
        scale = 1.0 / (len(p) - 1)
        c_py, c_yy = scale * dp.T @ dy, scale * dy.T @ dy
        innovation = measured - y_mean
        r = self.noise_variance
        if self.track_state:
            r = self._noise_variance(innovation, np.diag(c_yy))
        gain = np.linalg.solve(c_yy + np.diag(r), c_py.T).T
        updated = p.mean(axis=0) + gain @ innovation + (dp - 0.5 * dy @ gain.T)
        # A member that failed the interval cannot be the arm that completed it: its place
        # goes to a copy of an updated member that completed it.
        order = np.cumsum(~done) - 1  # the k-th failed member takes survivor k (cycling)
        parameters = np.empty_like(self.parameters)
        parameters[done] = updated
        parameters[~done] = updated[order[~done] % len(p)]
        self.parameters = self._clipped(parameters)
        self._members = None
        if self.track_state:
            states = self._state_update(y_mean, dy, c_yy, r, innovation)
            self.states = np.empty_like(self.states)
            self.states[done] = states
            self.states[~done] = states[order[~done] % len(p)]

    def _forecast(self, start, interval: int, psc: int, memory, noise):
        """The members rolled over ``interval`` under ``psc``: from their own states with
        controllers that see sensor noise of std ``noise`` (2n; ``track_state``), else
        from the measured ``start`` plus their fixed offsets."""
        members = self.members()
        if self.track_state:
            if self.states is None:
                self.begin(start)
            models, starts = take_rows(members, np.arange(self.size)), self.states
            models.q_noise[:], models.qd_noise[:] = noise[0], noise[self.n]
            models.noise_seed[:] = self.noise_seeds
        else:
            models, starts = members, np.asarray(start)[None, :] + self.start_offsets
        return advance_states(models, starts, interval, psc, virtual_force=self.virtual_force,
                              memory=prediction_memory(members, start, memory, self.size))

    def _noise_variance(self, innovation, forecast_variance) -> np.ndarray:
        """R of this update (2n): for the rates, the squared innovations beyond the
        forecast's variance, pooled over the joints and the updates so far, their median
        read as a Gaussian's (median of chi-squared(1): 0.4549), never below the noise the
        controller was told; for the angles the told noise. Each at least the floor of
        :func:`~optimizers.solvers.mpc.prediction.sensor_sigma`, times ``noise_scale``,
        squared. The median, so that one push of the arm does not pass for noise; the
        angles keep the told noise, so that what they show beyond it (a model error, a
        push) moves the estimate (:meth:`_state_update`) instead of passing for noise."""
        n = self.n
        self._excess.extend((innovation[n:] ** 2 - forecast_variance[n:]).tolist())
        estimate = math.sqrt(max(0.0, float(np.median(self._excess))) / CHI2_MEDIAN)
        self.noise[n:] = max(self.told[n], estimate)
        return (self.noise_scale * np.maximum(self.noise, self.sigma)) ** 2

    def _state_update(self, y_mean, dy, c_yy, r, innovation) -> np.ndarray:
        """The members' states after the update: the estimate moves to ``y_mean + K
        innovation`` with K = C (C + R)^-1 (the deterministic filter, as the parameters);
        C is inflated when the angles' innovation exceeds what C and R allow, since the
        angles are measured well and then tell of motion the forecast missed (a push);
        beyond :data:`SURPRISE` the measured state is taken as it is."""
        n = self.n
        q_ratio = innovation[:n] ** 2 / (np.diag(c_yy)[:n] + r[:n])
        inflation = max(1.0, float(np.mean(q_ratio)))
        if inflation > SURPRISE:  # the forecast missed the motion: take the measurement
            self.estimate = y_mean + innovation
            return self.estimate + dy
        c = inflation * c_yy
        gain = np.linalg.solve(c + np.diag(r), c).T  # C symmetric: C (C + R)^-1
        self.estimate = y_mean + gain @ innovation
        deviations = math.sqrt(inflation) * dy
        return self.estimate + deviations - 0.5 * deviations @ gain.T

    def _clipped(self, parameters: np.ndarray) -> np.ndarray:
        p = np.clip(parameters, self.low, self.high)
        n = self.n
        lengths, com = p[:, n : 2 * n], p[:, 2 * n : 3 * n]
        p[:, 2 * n : 3 * n] = np.minimum(com, lengths)
        return p

    def clears_on_members(self, state, interval: int, rest, members: int, margin: float,
                          memory=None, backing=None, goal=False, late=None):  # fmt: skip
        """Whether ``rest`` (K - interval genes), rolled from ``state`` (and a digital
        controller's ``memory``, as for :func:`~optimizers.solvers.mpc.prediction.
        predict_rests`) on each of the first ``members`` members, completes on every one
        with a clearance of at least ``margin`` [m]; and the row-intervals that took. With
        ``track_state`` each member starts from its own state. ``backing`` = (kept, costs,
        hysteresis): also require that the mean of ``costs(prediction)`` over the members
        is below (1 - hysteresis) times the ``kept`` rest's. ``goal``: also require that
        ``rest`` ends within the scenario's goal tolerance on every member. ``late`` =
        (D, its memory, kept): also require that ``rest`` completes on the same members
        played by a sample-and-hold controller that sees the state D steps late,
        whose memory at ``state`` is the one given (the measurements of the D steps before;
        None: ``state`` itself, :func:`~optimizers.solvers.mpc.prediction.
        prediction_memory`), unless the ``kept`` rest fails that check too (then the delay
        speaks for neither); rolled only if ``rest`` passes the other checks."""
        models, states = self.verify_members(members)
        s = batch_rows(models)
        rests = np.repeat(np.asarray(rest, dtype=np.int64)[None, :], s, axis=0)
        if backing is not None:
            kept = np.asarray(backing[0], dtype=np.int64)
            rests = np.concatenate([rests, np.repeat(kept[None, :], s, axis=0)])
        rows_all = np.tile(np.arange(s), len(rests) // s)
        starts = None if states is None else states[rows_all]
        pred = predict_rests(self.scenario, state, interval, rests,
                             models=take_rows(models, rows_all),
                             virtual_force=self.virtual_force, memory=memory,
                             starts=starts)  # fmt: skip
        work = pred.interval_rows(self.scenario, interval)
        safe = bool(np.all(pred.outcome[:s] == 0) and np.all(pred.min_clearance[:s] >= margin))
        if goal:
            safe &= bool(np.all(pred.final_error[:s] <= self.scenario.goal_tolerance))
        if backing is not None and safe:
            costs = backing[1](pred)
            safe = bool(costs[:s].mean() < (1.0 - backing[2]) * costs[s:].mean())
        if late is not None and safe:
            delay, late_memory, kept = late
            pair = np.concatenate([rests[:s], np.repeat(np.asarray(kept, dtype=np.int64)[None, :],
                                                        s, axis=0)])  # fmt: skip
            delayed = run_by_controller(take_rows(models, np.tile(np.arange(s), 2)), True, delay)
            on_late = predict_rests(self.scenario, state, interval, pair, models=delayed,
                                    virtual_force=self.virtual_force, memory=late_memory,
                                    starts=None if states is None else np.tile(states, (2, 1)))
            work += on_late.interval_rows(self.scenario, interval)
            clears = on_late.outcome == 0
            safe = bool(clears[:s].all() or not clears[s:].all())
        return safe, work
