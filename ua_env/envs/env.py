"""The Gymnasium environment: pick the active partly stable controller, interval by interval."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ua_env.envs.episode_rules import play_interval
from ua_env.envs.plant_draws import (
    check_plant_seed,
    draw_plant_seed,
    measured,
    plant_model,
)
from ua_env.envs.settings import EnvSettings
from ua_env.envs.single_env import SingleArmEnv
from ua_env.io.checks import check_int
from ua_env.io.pscs import check_psc
from ua_env.physics.integrator import (
    admissible_into,
    clearance_at,
    reported_clearance,
)
from ua_env.physics.model import with_obstacles
from ua_env.physics.observation import observation_bounds, observe_into
from ua_env.rollouts.sampling import PlantDraw
from ua_env.scenarios.layouts import (
    LayoutSettings,
    random_layout,
    seeded_layout,
)
from ua_env.scenarios.scenario import Scenario

__all__ = ["UnderactuatedAvoidEnv"]


class UnderactuatedAvoidEnv(SingleArmEnv, gym.Env):
    """Collision-free rest-to-rest motion of an underactuated planar arm by switching PSCs.

    ## Description

    A planar arm of n revolute joints, some of them passive (no motor), must move from its
    start state to a goal state without touching the obstacles. It cannot be commanded
    directly: at the start of every switching interval the agent picks one of the C(n, m)
    *partly stable controllers* (PSC) of Liu, Yu, Liu and Zhang, each of which drives m of
    the n coordinates to the goal with a PD law (eq. 19) while the others move as the passive
    dynamics dictate. A virtual spring-damper around every obstacle (VSDM, eq. 15-18) pushes
    the arm away from it. The default scenario is the paper's: a 3-link arm with its last
    joint passive, one circular obstacle, 20 intervals of 0.5 s (see
    ``ua_env/scenarios/paper.toml`` and ``docs/``).

    ## Action Space

    ``Discrete(C(n, m))``: the index of the PSC to hold for the next interval, PSCs numbered
    in lexicographic order of the coordinates they control. For the paper's arm: 0 controls
    (q1, q2), 1 controls (q1, q3), 2 controls (q2, q3) -- the paper's control laws 1-3.
    A PSC whose passive block is near-singular at the current state is *inadmissible*:
    ``info["action_mask"]`` and :meth:`action_masks` mark it False. Choosing it anyway ends
    the episode with outcome "singular".

    ## Observation Space

    ``Box(shape=(9 n + 1,), dtype=float32)``, every entry clipped to the box:

    | index               | observation                                               | unit  |
    |---------------------|-----------------------------------------------------------|-------|
    | 0 .. n-1            | sin q_i (relative joint angles)                           | -     |
    | n .. 2n-1           | cos q_i                                                   | -     |
    | 2n .. 3n-1          | q_i - q_d,i(t), error to the desired angles               | rad   |
    | 3n .. 4n-1          | qdot_i                                                    | rad/s |
    | 4n                  | time left in the horizon                                  | s     |
    | 4n+1+5i .. 4n+5+5i  | link i's nearest obstacle: P - Q (x, y), signed distance  | m     |
    |                     | d, and that obstacle's velocity (x, y)                    | m/s   |

    P is the closest obstacle point and Q the closest link point. Beyond
    ``limits.sensing_range`` the offset is shortened to that range and d reads as the range.
    The box is fixed when the env is made, from the scenario passed in; with
    ``random_layouts=True`` it is the base scenario's box, and every layout fits in it (its
    static circles move at 0 m/s, inside the at least 1 m/s the box allows).

    ## Rewards

    ``reward = -reward_scale * (sum of e_k^T W e_k over the interval's steps)``, eq. (21)
    with e_k = x_k - x_d(t_k). An episode that fails additionally receives
    ``-reward_scale * failure_penalty(E, k, N, C)`` on its last step (E its energy so far,
    k steps run, C the per-step cost bound; see :mod:`ua_env.physics.outcome`). So the undiscounted
    return is always ``-reward_scale * score``, and with the default ``reward_scale = 1`` it
    is exactly ``-E`` for a completed episode. Every failure returns less than every
    completed episode, and an earlier failure never returns more than a later one.

    ## Starting State

    The scenario's start state (the paper: all zero). With the default
    ``random_layouts=False`` the env is deterministic; ``seed`` only seeds ``np_random``
    for wrappers and subclasses.

    With ``random_layouts=True`` (``UnderactuatedAvoidRandom-v0``) every ``reset`` draws a
    new obstacle layout, 1 to 3 static circles
    (:func:`ua_env.scenarios.layouts.random_layout`, which keeps the start and goal
    configurations out of the dangerous zone), from the env's own
    ``np_random``: ``reset(seed=s)`` repeats the same sequence of layouts, and the arm,
    gains, start, goal, time grid and cost stay the base scenario's.
    ``reset(options={"layout_seed": s})`` draws layout ``s`` instead, the same for good
    (:func:`ua_env.scenarios.layouts.seeded_layout`), without touching ``np_random``; the reset's
    info then holds ``layout_seed``. The seeds in
    :data:`ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2` (and those of version 1,
    ``HELDOUT_LAYOUT_SEEDS``) are reserved for evaluation.
    ``env.unwrapped.scenario`` is the current layout
    (the base scenario before the first reset), ``env.unwrapped.base_scenario`` the base.

    With ``random_plants=True`` (``UnderactuatedAvoidRobust-v0``) every ``reset`` draws the
    episode's *true plant* from the scenario's ``[uncertainty]`` table (masses, lengths,
    centres of mass, inertias, friction, noise; :mod:`ua_env.envs.plant_draws`) while the
    controller keeps the nominal model, as :func:`ua_env.evaluate_robustness` plays a
    policy; the observation and the action mask are computed from the *measured* state
    (the true one plus the step's measurement noise) with the nominal model. The plant is
    draw 0 of a plant seed from ``np_random`` (``reset(seed=s)`` repeats the plants),
    always >= :data:`~ua_env.envs.plant_draws.TRAINING_PLANT_SEED_MIN`, in the training
    namespace of :func:`ua_env.sample_models`: the held-out draws are never played.
    ``reset(options={"plant_seed": s})`` plays the plant of seed ``s`` instead (seeds
    below that minimum are never drawn by a reset: use them for validation). The reset's
    info holds ``plant_seed``; ``env.unwrapped.plant`` is the current
    :class:`~ua_env.rollouts.sampling.PlantDraw` (its true arm and disturbances) and
    ``env.unwrapped.model`` the compiled model of both.

    ## Episode End

    * Termination, outcome "completed": all K intervals ran. If the final angles miss the
      goal by more than the scenario's ``goal_tolerance``, the last reward also pays
      :func:`~ua_env.physics.outcome.goal_miss_penalty` (the return is still minus the
      score, which ranks every goal-reaching episode above every miss).
    * Termination, outcome "collision": a link touched an obstacle (signed distance <= 0).
    * Termination, outcome "singular": the active PSC became inadmissible.
    * Termination, outcome "diverged": non-finite state or speed/angle error past the limits.
    * Truncation: only by a ``max_episode_steps=`` passed to ``gym.make``. The registered
      ids have no ``TimeLimit`` (``env.spec.max_episode_steps`` is None): every episode
      ends by itself after the scenario's K intervals, whatever ``scenario=`` names.

    ## Info

    ``energy`` (this interval's cost), ``total_energy``, ``min_clearance`` (this interval, m),
    ``episode_min_clearance``, ``torque`` (the actuated torques at the start of the
    interval's last step, shape (m,), N m; zeros if no step ran), ``peak_torque`` (the
    largest absolute actuated torques over the interval, shape (m,), N m; every step's
    torques are in :attr:`torques`), ``outcome`` ("running" until the end),
    ``action_mask``, ``time`` (s), ``steps`` (RK4 steps run so far), ``cost`` (the safety
    cost in Safety-Gymnasium's convention: 1.0 if this interval's ``min_clearance`` fell
    below the dangerous zone's d_r, else 0.0) and ``cost_continuous`` (its depth,
    ``clip((d_r - min_clearance) / d_r, 0, 1)``; :mod:`ua_env.envs.safety`), and at the end
    ``score``, ``final_error`` (``max_i |q_i - q_d,i|``, rad), ``episode_cost`` (the sum of
    the costs) and ``is_success``: the
    episode *reached the goal*, i.e. completed within the scenario's ``goal_tolerance``
    of it (a completed episode farther away is no success; docs/outcomes.md). The reset's
    info has the same keys (zeros for this interval), plus
    ``layout_seed`` when ``options`` named one. :class:`ua_env.wrappers.SafetyStep` turns
    ``step`` into Safety-Gymnasium's ``(obs, reward, cost, terminated, truncated, info)``.

    ## Arguments

    ``scenario``: a built-in name, a TOML path or a :class:`~ua_env.scenarios.scenario.Scenario`
    (default ``"paper"``). ``virtual_force``: False turns the VSDM off (the paper's CTM
    comparison). ``reward_scale``: multiplies every reward (default 1.0). ``render_mode``:
    ``"rgb_array"`` or ``"human"`` (pygame, imported on first render).
    ``random_layouts``: draw a new obstacle layout of ``scenario`` at every reset (see
    Starting State; default False). ``layout_settings``: a
    :class:`~ua_env.scenarios.layouts.LayoutSettings` for those draws (default: its defaults, 1 to 3
    circles); only with ``random_layouts=True``.
    ``random_plants``: draw a true plant per reset (see Starting State; default False); it
    needs the physical plant and a non-zero ``[uncertainty]`` table. ``plant`` and
    ``uncertainty`` (an :class:`~ua_env.scenarios.uncertainty.Uncertainty` or a table)
    replace the scenario's plant and table where given; ``uncertainty`` only with
    ``random_plants=True`` (without it every episode runs the nominal plant).

    ``gym.make("UnderactuatedAvoidRandom-v0")`` is ``scenario="paper"`` with
    ``random_layouts=True``. ``gym.make_vec`` on it returns the native vector env, each
    sub-env on its own layout, drawn from its own stream at every autoreset
    (:class:`~ua_env.envs.vector_env.UnderactuatedAvoidVectorEnv`); for Stable-Baselines3
    use :class:`~ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv` with
    ``random_layouts=True``.

    ``gym.make("UnderactuatedAvoidRobust-v0")`` is the robustness benchmark's setting
    (:mod:`ua_env.scenarios.robust_benchmark`: the paper scenario, ``plant="physical"``,
    +-5 % masses, lengths, centres of mass and inertias, measurement noise 1 mrad and
    10 mrad/s) with ``random_plants=True``; ``gym.make_vec`` on it gives the native vector
    env, each sub-env drawing its plants from its own stream.

    ``gym.make("UnderactuatedAvoid-v0", scenario="paper-k50")`` plays all 50 intervals of
    that scenario: the episode length is always the scenario's K
    (``env.unwrapped.scenario.n_intervals``), unless ``max_episode_steps=`` cuts it shorter.

    ## Version History

    * v0: first release. ``UnderactuatedAvoidRandom-v0`` (randomized layouts, options
      ``layout_seed``) added later without changing anything of ``UnderactuatedAvoid-v0``.
      ``UnderactuatedAvoidRobust-v0`` (random true plants, option ``plant_seed``) likewise.
      Later the ids' ``TimeLimit`` of 20 intervals went: an episode of any scenario runs its
      K intervals, and the last step of a completed one is no longer also ``truncated``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: Scenario | str | Path = "paper",
        *,
        virtual_force: bool = True,
        reward_scale: float = 1.0,
        render_mode: str | None = None,
        random_layouts: bool = False,
        layout_settings: LayoutSettings | None = None,
        random_plants: bool = False,
        plant: str | None = None,
        uncertainty=None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        settings, self.model = EnvSettings(
            scenario,
            virtual_force=virtual_force,
            reward_scale=reward_scale,
            random_layouts=random_layouts,
            layout_settings=layout_settings,
            random_plants=random_plants,
            plant=plant,
            uncertainty=uncertainty,
        ).resolve()
        self.scenario = settings.scenario
        self.base_scenario, self._base_model = self.scenario, self.model
        self.random_layouts = settings.random_layouts
        self.random_plants = settings.random_plants
        #: the current true plant with ``random_plants`` (None before the first reset)
        self.plant: PlantDraw | None = None
        #: the seed of the current true plant, None without ``random_plants``
        self.plant_seed: int | None = None
        self.layout_settings = settings.layout_settings
        #: the ``layout_seed`` of the current layout, None if drawn from ``np_random``
        self.layout_seed: int | None = None
        self.virtual_force = settings.virtual_force
        self.reward_scale = settings.reward_scale
        self.render_mode = render_mode

        model = self.model
        self.n_controllers = int(model.psc_controlled.shape[0])
        self.action_space = spaces.Discrete(self.n_controllers)
        # Fixed here for good: the layouts drawn later share the base's arm, goal, limits
        # and horizon, and their static circles fit the obstacle-speed bound (>= 1 m/s).
        self._obs_low, self._obs_high = observation_bounds(self.scenario, model)
        self.observation_space = spaces.Box(self._obs_low, self._obs_high, dtype=np.float32)

        self._allocate_episode(model)
        self._torques = np.zeros((model.n_steps, model.m))
        self._mask = np.zeros(self.n_controllers, dtype=np.bool_)

    # ------------------------------------------------------------------------------
    def _sensed_state(self) -> np.ndarray:
        """The state the controller sees: the true one, or with random plants the measured
        one (plus this step's measurement noise)."""
        if self.random_plants:
            return measured(self.model, self._state, self._steps)
        return self._state

    def _observation(self) -> np.ndarray:
        t = self._steps * self.model.time_step
        observe_into(self.model, self._ws, t, self._sensed_state(), self._obs64)
        return np.clip(self._obs64.astype(np.float32), self._obs_low, self._obs_high)

    def _update_mask(self) -> np.ndarray:
        t = self._steps * self.model.time_step
        admissible_into(self.model, self._ws, t, self._sensed_state(), self._mask)
        return self._mask.copy()

    def _info(self, interval_energy: float, interval_clearance: float, steps_run: int) -> dict:
        interval = self._torques[self._steps - steps_run : self._steps]
        # Fixed shapes, so that Gymnasium's SyncVectorEnv can batch the infos.
        last = interval[-1].copy() if steps_run else np.zeros(self.model.m)
        peak = np.abs(interval).max(axis=0) if steps_run else np.zeros(self.model.m)
        return {
            "energy": interval_energy,
            "total_energy": self._energy,
            "min_clearance": interval_clearance,
            "episode_min_clearance": self._min_clearance,
            "torque": last,
            "peak_torque": peak,
            "outcome": "running" if self._outcome is None else self._outcome.label,
            "action_mask": self._update_mask(),
            "time": self._steps * self.model.time_step,
            "steps": self._steps,
        }

    # ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Return the arm to the scenario's start state.

        With ``random_layouts`` a new layout is drawn first: from ``np_random``, or layout
        ``options["layout_seed"]``; with ``random_plants`` a new true plant: from
        ``np_random``, or that of ``options["plant_seed"]``. Those are the only options;
        any other key is an error.
        """
        super().reset(seed=seed)
        layout_seed, plant_seed = self._reset_options(options)
        if self.random_layouts:
            self._draw_layout(layout_seed)
        if self.random_plants:
            self._draw_plant(plant_seed)
        model = self.model
        self._state[:] = model.start
        self._steps = 0
        self._energy = 0.0
        clear = clearance_at(model, self._ws, 0.0, self._state)
        self._min_clearance = float(reported_clearance(clear))
        self._states[0] = self._state
        self._clearances[0] = clear
        self._outcome = None
        self._needs_reset = False
        info = self._info(0.0, self._min_clearance, 0)
        if layout_seed is not None:
            info["layout_seed"] = layout_seed
        if self.random_plants:
            info["plant_seed"] = self.plant_seed
        return self._observation(), self._start_costs(info)

    def _reset_options(self, options: dict | None) -> tuple[int | None, int | None]:
        """Check ``reset``'s options; the layout seed and the plant seed they name, if any."""
        if options is None:
            return None, None
        if not isinstance(options, Mapping):
            raise TypeError(
                f"reset options must be a dict (such as {{'layout_seed': 3}}) or None, "
                f"got {options!r} of type {type(options).__name__}"
            )
        unknown = sorted(set(options) - {"layout_seed", "plant_seed"})
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown}; the options are 'layout_seed' and "
                "'plant_seed'"
            )
        layout_seed, plant_seed = options.get("layout_seed"), options.get("plant_seed")
        if layout_seed is not None:
            if not self.random_layouts:
                raise ValueError(
                    "reset option 'layout_seed' needs random_layouts=True "
                    "(e.g. gym.make('UnderactuatedAvoidRandom-v0'))"
                )
            layout_seed = check_int("layout_seed", layout_seed, minimum=0)
        if plant_seed is not None:
            if not self.random_plants:
                raise ValueError(
                    "reset option 'plant_seed' needs random_plants=True "
                    "(e.g. gym.make('UnderactuatedAvoidRobust-v0'))"
                )
            plant_seed = check_plant_seed(plant_seed)
        return layout_seed, plant_seed

    def _draw_plant(self, plant_seed: int | None) -> None:
        """Run the next episode on a new true plant: that of ``plant_seed``, or of the next
        training plant seed of ``np_random``."""
        if plant_seed is None:
            plant_seed = draw_plant_seed(self.np_random)
        self.plant, self.model = plant_model(self.base_scenario, plant_seed)
        self.plant_seed = plant_seed

    def _draw_layout(self, layout_seed: int | None) -> None:
        """Replace the obstacles by a random layout of the base scenario (cached model)."""
        base, settings = self.base_scenario, self.layout_settings
        if layout_seed is None:
            layout = random_layout(base, self.np_random, name=f"{base.name}-random",
                                   settings=settings)  # fmt: skip
        else:
            layout = seeded_layout(base, layout_seed, settings=settings)
        # Only the obstacle fields change (and the kernels' types do not depend on the
        # number of obstacles, so a new layout compiles no code either).
        self.scenario, self.model = layout, with_obstacles(self._base_model, layout.obstacles)
        self.layout_seed = layout_seed
        if self._renderer is not None:  # it drew the previous layout's obstacles
            self._renderer.close()
            self._renderer = None

    def step(self, action):
        """Hold PSC ``action`` for one switching interval (``steps_per_interval`` RK4 steps)."""
        if self._needs_reset:
            if self._outcome is None:
                raise RuntimeError("call reset() before step()")
            raise RuntimeError(
                f"the episode has ended (outcome {self._outcome.label!r}); call reset() first"
            )
        psc = check_psc(action, self.n_controllers)
        (self._steps, self._energy, self._min_clearance, steps_run, energy, interval_clearance,
         reward, outcome, score) = play_interval(
            self.model, self._ws, self._state, self._steps, self._energy, self._min_clearance,
            psc, self.virtual_force, self._states, self._clearances, self._torques,
        )  # fmt: skip
        return self._end_step(
            outcome, score, reward, lambda: self._info(energy, interval_clearance, steps_run)
        )

    def action_masks(self) -> np.ndarray:
        """Admissible PSCs at the current state (True = allowed), as sb3-contrib expects."""
        return self._mask.copy()

    # ------------------------------------------------------------------------------

    @property
    def torques(self) -> np.ndarray:
        """Actuated torques at the start of every step run so far, shape (steps, m) [N m]."""
        return self._torques[: self._steps].copy()
