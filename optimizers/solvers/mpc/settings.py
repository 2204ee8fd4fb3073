"""The settings of MPC, shared by the policy :class:`optimizers.solvers.mpc.solver.MPCPolicy`
and the solver ``mpc``: :class:`MPCSettings` (docs/robustness.md, "Closed loop: mpc")."""

from __future__ import annotations

import dataclasses

from ua_env.io.checks import check_int, check_number

__all__ = ["ROBUST_SETTING", "MPCSettings"]


#: The setting chosen for plants that are not the model (docs/robustness.md, "Closed loop:
#: mpc" on training draws; the state tracked and switches backed on the members chosen on
#: validation noise seeds, the guard on validation draws at +-8 %, "Measured: mpc against
#: the open-loop plans"; since 2026-12-24 10:07 ``reforecast`` and ``first_members``,
#: chosen on the noise seed 12345 and levels between the track's, "Where mpc lost to the
#: open-loop plans"; since 2026-12-24 12:48 ``reforecast_once``, chosen on the same
#: validation runs, "The reforecast read motion as noise"; since 2026-12-24 16:00
#: ``goal_band`` 0.01 rad, chosen on the same validation runs, "A goal band"; since
#: 2026-12-24 19:25 ``identify_delay`` 0.04 s and ``rescue_budget`` 480, chosen on the same
#: validation runs and mpc seeds 3-8 on the delays, "The controller's delay told from the
#: motion"; since 2026-12-24 21:05 ``lost_rescue``, chosen on the same validation runs, "A
#: rescue when the goal is lost"). The sweep's
#: ``--mpc`` runs it, and so does an ``mpc`` entrant of a sweep track that is given no
#: settings. The registered solver's own defaults stay those of :class:`MPCSettings` (the
#: nominal model, no margin), under which the closed loop on the nominal plant is never
#: worse than its first plan.
ROBUST_SETTING: dict = {
    "margin": 0.005, "hysteresis": 0.02, "identify": 64, "verify": 8, "verify_margin": 0.002,
    "track_state": True, "verify_cost": True, "guard": True, "reforecast": True,
    "reforecast_once": True, "first_members": 8, "goal_band": 0.01, "identify_delay": 0.04,
    "rescue_budget": 480, "lost_rescue": True,
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class MPCSettings:
    """The controller's settings, shared by :class:`~optimizers.solvers.mpc.solver.MPCPolicy`
    and the solver ``mpc``.

    Args:
        replan_budget: candidate rests scored per replanning (each interval).
        rescue_budget: with ``guard``, more candidates for a replanning in which the guard
            fired and whose best rest is predicted to miss the goal or fail (with
            ``lost_rescue`` also where it did not fire; its cost at least N C, what
            :func:`~ua_env.physics.outcome.penalised_score` charges a miss at the least; a
            rest that reaches is charged its energy, at most four times by ``margin`` and
            ``goal_band``, far below that): the search goes on from that rest with them
            (0: none, the default). A controller in trouble thinks longer.
        lost_rescue: with ``rescue_budget``, also a replanning in which the guard did not
            fire but the best rest found is predicted to miss the goal or fail (False: only
            where the guard fired, the default): the search starts again, with
            ``rescue_budget`` candidates, from the best of other starts, the first plan's
            rest and each PSC held to the horizon, and the better of the two rests found is
            proposed. A push can leave the plan in hand off the goal with no way back
            among its neighbours: a local search from a miss finds misses.
        first_budget: candidates for the first plan, at
            :meth:`~optimizers.solvers.mpc.solver.MPCPolicy.reset`.
        batch_size: candidates per round of the local search.
        margin: clearance margin [m] (0: none); see :mod:`optimizers.solvers.mpc.solver` for the
            cost.
        hysteresis: a replanned rest replaces the shifted plan only if its predicted cost
            is lower by more than this fraction (0: any improvement), so that measurement
            noise and model error do not make the plan chatter.
        block, shift, kick: the local search's moves, as in ``receding``
            (:func:`optimizers.solvers.receding.neighbours`).
        plants: M training plants the replanner predicts on (0: the nominal model alone);
            drawn once per scenario with :func:`ua_env.sample_models` from
            ``plants_seed`` (training draws, never the held-out ones) and the scenario's
            ``[uncertainty]`` table without its sensor noise; a candidate's cost is then
            the mean of its costs on the M plants (the robust objective of
            :mod:`optimizers.solvers.robust`, from the measured state).
        plants_seed: the seed of those draws.
        estimation: with training plants, weigh them by how well each predicted the
            measured motion so far (0: equal weights, the default). After each interval
            the state each plant predicts from the previous measured state under the PSC
            applied is compared with the new measured state; a plant's log-weight gains
            ``-estimation * sum(r**2) / 2``, r the residuals in units of the scenario's
            sensor noise (at least 1e-4 rad and 1e-3 rad/s); the cost is then the
            weighted mean. 1 is the Gaussian likelihood of the measurement noise alone;
            smaller values temper it (no training plant is the true arm).
        identify: M members of an ensemble Kalman filter that identifies the true arm's
            masses, lengths, centres of mass and inertias from the measured motion
            (:class:`optimizers.solvers.mpc.estimation.ArmEnsemble`; 0: off, the default; else at
            least 2). The members are training draws of ``plants_seed``; each interval
            rolls them once, over the interval just run, and from the second interval on
            the replanner predicts on ONE model, the identified arm (the members' mean),
            instead of the nominal one: a replanning costs what the nominal one does,
            plus M rows over one interval. Not with ``plants``.
        identify_delay: with ``identify``, the longest delay [s] of the arm's controller
            the closed loop considers (a whole number of time steps; 0: none, the
            default). The candidates are the scenario's own controller and sample-and-hold
            ones that see the state 1, 2, ... steps late; after each interval each
            candidate plays it on the identified arm from the state planned from, and the
            candidate whose end states have missed the measurements least so far becomes
            the controller of the replanner's model, the filter's members and their
            checks, once its misfit is below :data:`~optimizers.solvers.mpc.
            controller_delay.DELAY_RATIO` times the one in use's. A real controller's
            latency is seldom told, and a model that assumes none mispredicts every switch
            under one. Costs one row per candidate over one interval per interval.
        identify_noise: the filter's measurement noise in units of the scenario's sensor
            noise (> 0; 1 by default): larger trusts each measurement less.
        verify: with ``identify``, a replanned rest replaces the shifted plan only if it
            also completes, with a clearance of at least ``verify_margin``, on each of the
            first ``verify`` members of the filter (0: no check; at most ``identify``):
            the members carry what the motion leaves unknown, chiefly the link lengths,
            which the identified arm alone does not (:mod:`optimizers.solvers.mpc.estimation`).
            Costs ``verify`` rows over the intervals left, when a change is proposed.
        verify_margin: that clearance [m] (>= 0).
        verify_delay: with ``verify``, a replanned rest must also complete on the same
            members played by a digital controller that sees the state this many seconds
            late (sample-and-hold, a whole number of the scenario's time steps; 0: no such
            check, the default), unless the shifted plan does not complete there either.
            The members vary the arm, not the controller: a switch that holds on every
            member when the controller sees the arm at once can collide when it sees it a
            few steps late. Costs twice the members' rows when a change is proposed.
        track_state: with ``identify``, the filter also estimates the arm's state and the
            noise on the measured rates (:mod:`optimizers.solvers.mpc.estimation`), and the
            replanner plans from the estimated state instead of the measured one (False:
            the measured state, the default). The rates' noise the scenario's
            ``[uncertainty]`` states is a floor; what the innovations show beyond it is
            estimated, so that rates measured noisier than the controller was told do not
            pass for motion.
        verify_cost: with ``verify``, a replanned rest must also cost less than the shifted
            plan, by ``hysteresis``, in the mean over those members (with ``track_state``
            each from its own estimated state): a switch that the prediction on one state
            wants but the members do not back is refused.
        guard: with ``verify``, the plan in hand is also checked, at every interval, on
            those members (it must complete on each with a clearance of at least
            ``verify_margin``), not only a switch; when it fails on one, that interval's
            search predicts on the members instead of the identified arm (each from its own
            state with ``track_state``; the cost the mean over them), and its best rest
            replaces the plan in hand if it costs less on them by ``hysteresis``. The
            verify check judges only a switch: without the guard a plan in hand that the
            mean arm passes but the members do not is played on (False: off, the
            default). Costs ``verify`` rows over the intervals left per interval, and
            ``verify`` times ``replan_budget`` when the guard fires.
        guard_goal: with ``guard``, the plan in hand also fails on a member that it brings
            to the horizon outside the goal tolerance (False: only a failure or a clearance
            below ``verify_margin`` counts).
        first_members: with ``identify``, the first plan is searched on the first
            ``first_members`` members of the filter's prior (training draws of
            ``plants_seed``), its cost the mean over them, instead of on the nominal model
            (0: the nominal model, the default; at most ``identify``): a first plan that
            holds on the arms the prior allows, the robust objective of
            :mod:`optimizers.solvers.robust` from the start. On a scenario without model
            uncertainty every member is the nominal arm and the first plan is the nominal
            one.
        reforecast: with ``track_state``, when the rates measured at an interval's end
            differ from the members' forecast by more than twice the sensor noise the
            forecast assumed (the first interval, whose forecast knows only the noise the
            scenario states; rates noisier than ever told), the members are rolled over
            that interval again with controllers that see the noise the innovation shows,
            before the update (False: one forecast). Without it the forecast's spread is
            too small for the motion a noisy controller makes, the angles' innovation
            exceeds what it allows, and the estimate falls back to the noisy measurement
            (docs/robustness.md, "Closed loop: mpc"). Costs M rows over one interval when
            it forecasts again.
        reforecast_once: with ``reforecast``, the second forecast only at the filter's
            first update, whose forecast knows only the noise the scenario states; later
            updates forecast with the rates' noise estimated so far, and what an
            innovation shows beyond it is motion the forecast missed (a delay, a motor lag,
            torque noise, a push: the arm did move so), followed, not taken for noise
            (False: every update whose innovation exceeds twice the assumed noise).
        goal_margin: the replanner charges a rest whose predicted final error exceeds the
            goal tolerance minus this margin [rad] as a miss (0: the tolerance itself, the
            default; less than the tolerance): a plan predicted to end at the tolerance's
            edge ends outside it after a little torque noise or a push, which the
            prediction does not know of.
        goal_band: the replanner (not the first plan) scales the energy of a rest predicted
            to reach the goal with a final error e beyond the tolerance less this band
            [rad] by ``1 + (e - (tolerance - goal_band)) / goal_band``, up to 2x at the
            tolerance (0: off, the default; less than the tolerance), as ``margin`` does
            for the clearance: once moving, the closed loop prefers a rest that ends inside
            the tolerance over one on its edge, which a little torque noise or a push ends
            outside, without the cliff of ``goal_margin``.
    """

    replan_budget: int = 48
    rescue_budget: int = 0
    first_budget: int = 2_000
    batch_size: int = 16
    margin: float = 0.0
    hysteresis: float = 0.0
    block: int = 2
    shift: int = 2
    kick: int = 3
    plants: int = 0
    plants_seed: int = 0
    estimation: float = 0.0
    identify: int = 0
    identify_noise: float = 1.0
    identify_delay: float = 0.0
    verify: int = 0
    verify_margin: float = 0.0
    verify_delay: float = 0.0
    track_state: bool = False
    verify_cost: bool = False
    guard: bool = False
    guard_goal: bool = False
    reforecast: bool = False
    reforecast_once: bool = False
    goal_margin: float = 0.0
    goal_band: float = 0.0
    first_members: int = 0
    lost_rescue: bool = False

    def __post_init__(self) -> None:
        for label, low in [("replan_budget", 1), ("rescue_budget", 0), ("first_budget", 1),
                           ("batch_size", 1),
                           ("block", 1), ("shift", 0), ("kick", 1), ("plants", 0),
                           ("plants_seed", 0), ("identify", 0), ("verify", 0),
                           ("first_members", 0)]:  # fmt: skip
            check_int(label, getattr(self, label), minimum=low)
        for label in ("margin", "estimation", "goal_margin", "goal_band", "verify_margin",
                      "identify_delay", "verify_delay"):  # fmt: skip
            check_number(label, getattr(self, label), minimum=0)
        check_number("hysteresis", self.hysteresis, minimum=0, below=1)
        check_number("identify_noise", self.identify_noise, above=0)
        for label in ("track_state", "verify_cost", "guard", "guard_goal", "reforecast",
                      "reforecast_once", "lost_rescue"):
            if not isinstance(getattr(self, label), bool):
                raise ValueError(f"{label} must be True or False, got {getattr(self, label)!r}")
        for label, needed, why in _NEEDS:
            if getattr(self, label) and not getattr(self, needed):
                raise ValueError(f"{label} {why}")
        if self.identify == 1:
            raise ValueError("identify needs at least 2 ensemble members (0: off), got 1")
        if self.identify and self.plants:
            raise ValueError(
                f"identify ({self.identify}) and plants ({self.plants}) exclude each other: "
                "the replanner predicts on the identified arm or on training plants"
            )
        if self.first_members > self.identify:
            raise ValueError(
                f"first_members ({self.first_members}) plans on members of the "
                f"identification filter: it needs identify >= first_members, got identify = "
                f"{self.identify}"
            )
        if self.verify > self.identify:
            raise ValueError(
                f"verify ({self.verify}) checks plans on members of the identification "
                f"filter: it needs identify >= verify, got identify = {self.identify}"
            )

    @classmethod
    def merged(cls, settings: MPCSettings | None = None, **fields) -> MPCSettings:
        """``settings`` (default: the defaults) with ``fields`` replaced; checked."""
        return dataclasses.replace(settings or cls(), **fields)


#: (setting, the setting it needs, the error's text after the setting's name): a setting
#: that acts only through another is refused without it.
_NEEDS = [
    ("track_state", "identify",
     "estimates the state with the identification filter: it needs identify >= 2"),
    ("reforecast", "track_state", "re-rolls the members' states: it needs track_state = True"),
    ("reforecast_once", "reforecast",
     "limits the second forecast: it needs reforecast = True"),
    ("verify_cost", "verify", "compares plans on the verify members: it needs verify >= 1"),
    ("identify_delay", "identify", "tells the controller's delay from the motion with the "
     "identification filter: it needs identify >= 2"),
    ("verify_delay", "verify", "checks switches on the verify members: it needs verify >= 1"),
    ("guard", "verify", "checks the plan in hand on the verify members: it needs verify >= 1"),
    ("guard_goal", "guard", "widens the guard's check: it needs guard = True"),
    ("lost_rescue", "rescue_budget",
     "searches again with the rescue's candidates: it needs rescue_budget >= 1"),
]  # fmt: skip
