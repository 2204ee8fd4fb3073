"""Demonstrations from a planner: a behaviour-cloning term beside PPO's own loss.

PPO on ``UnderactuatedAvoidRandom-v0`` learns the common path well and the rare detours
not at all: a few layouts in a hundred need another opening PSC and a run of switches the
policy's own exploration never strings together, and neither more steps nor replaying the
failed layouts (:mod:`optimizers.solvers.ppo.layout_replay`) taught it them (docs/rl.md, "Seeds
and model selection"). The planner ``receding`` finds those detours in two seconds a
layout. Here its plans teach them, as demonstrations teach policy-gradient methods in
DAPG (Rajeswaran et al., RSS 2018): after every rollout, ``n_epochs`` mini-batches of
``batch_size`` demonstrated (observation, PSC) pairs take a gradient step each on
``demo_coef`` times the negative log-likelihood of the planner's PSC, with PPO's own
optimizer; PPO's update itself is unchanged. The demonstrated layouts are training draws:
a set that holds a held-out or a validation layout is refused.

A demonstration set is a TOML file (:func:`read_demonstrations`): the base scenario and,
per layout, its seed and the planner's K-gene sequence (``[[layouts]]``). For the robust id
(``UnderactuatedAvoidRobust-v0``) a set holds ``[[plants]]`` instead: per training plant
its seed (at or above ``TRAINING_PLANT_SEED_MIN``, so never a validation or held-out
plant) and a plan that reaches the goal on it, replayed on that true plant with the
run's noise (:mod:`optimizers.datasets.plant_demonstrations` writes such a set); its
``base`` may name a leaderboard entry, ``"SUITE:ID"``. The packaged one,
``optimizers/solvers/ppo/demonstration_sets/random-layouts.toml``, holds ``receding``'s plans
(budget 2000, seed 0) of the layouts of a training range that PPO alone failed; it was made by
:mod:`optimizers.cli.plan_demonstrations`, which says how.

The observations are not stored: :func:`demonstration_pairs` replays each sequence in the
env (deterministic), so a set stays valid for as long as its scenario and the env's
observation are, and is checked against them when loaded.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from optimizers.common.packaged_toml import read_packaged_toml
from optimizers.solvers.ppo.settings import (
    VALIDATION_LAYOUT_SEED_BASE,
    PPOSettings,
    validation_layout_seeds,
)
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.envs.plant_draws import TRAINING_PLANT_SEED_MIN
from ua_env.io.checks import check_int, is_int
from ua_env.physics.model import model_for
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V1, HELDOUT_LAYOUT_SEEDS_V2
from ua_env.scenarios.scenario import Scenario, load_scenario

__all__ = [
    "MAX_DEMONSTRATIONS",
    "DemonstrationLoss",
    "Demonstrations",
    "check_demonstrations",
    "demonstration_pairs",
    "read_demonstrations",
    "reserved_layouts",
]

_SETS = "solvers/ppo/demonstration_sets"  # the packaged sets, under optimizers/
#: Most layouts one set may hold (each replays in the env when training starts).
MAX_DEMONSTRATIONS = 20_000


class Demonstrations:
    """A demonstration set: ``base`` (a scenario name) and ``layouts``, a tuple of
    ``(layout_seed, sequence)`` with each sequence a tuple of K PSC indices; ``energies``,
    the plans' E by layout seed where the file gives it as a number (training does not use
    it; :mod:`benchmarks.probe_cloning` compares policies against it). ``option`` says
    what the seeds are: ``"layout_seed"`` (``[[layouts]]``) or ``"plant_seed"``
    (``[[plants]]``, the robust id's)."""

    def __init__(self, base: str, layouts: Sequence[tuple[int, tuple[int, ...]]], source: str,
                 energies: dict[int, float] | None = None,
                 option: str = "layout_seed"):  # fmt: skip
        self.base = base
        self.layouts = tuple(layouts)
        self.source = source
        self.energies = dict(energies or {})
        self.option = option

    def __len__(self) -> int:
        return len(self.layouts)

    def seeds(self) -> set[int]:
        return {seed for seed, _ in self.layouts}


def read_demonstrations(name_or_path: str | Path) -> Demonstrations:
    """The set named ``name_or_path`` (a file of ``optimizers/solvers/ppo/demonstration_sets``) or
    in that file; a ``ValueError`` naming the source and the first bad entry otherwise.

    A process parses each file once while it is unchanged (a run checks its set before it
    trains and reads it again to train; the packaged one takes a second to parse); every
    call still returns an object of its own, so a caller that cuts its ``layouts`` down
    changes no later read."""
    path = Path(name_or_path)
    stat = path.stat() if path.is_file() else None
    stamp = None if stat is None else (stat.st_ino, stat.st_size, stat.st_mtime_ns)
    parsed = _read_demonstrations(str(name_or_path), stamp)
    return Demonstrations(parsed.base, parsed.layouts, parsed.source, parsed.energies,
                          parsed.option)  # fmt: skip


def base_scenario(base: str) -> Scenario:
    """The scenario a set's ``base`` names: a scenario name or path, or ``"SUITE:ID"``, the
    scenario of a leaderboard entry (:func:`optimizers.common.entries.entry_scenario`: read
    by the benchmark room, which a command that takes such a set has imported);
    a ``ValueError`` naming it otherwise."""
    from optimizers.common.entries import entry_scenario
    from ua_env.scenarios.parts import ScenarioError

    if ":" in base and not Path(base).exists():
        return entry_scenario(base)
    try:
        return load_scenario(base)
    except (ScenarioError, FileNotFoundError) as exc:
        raise ValueError(str(exc)) from None


@functools.lru_cache(maxsize=4)
def _read_demonstrations(name_or_path: str, _stamp: tuple | None) -> Demonstrations:
    table, source = read_packaged_toml(_SETS, name_or_path, what="demonstrations")
    base = table.get("base")
    if not isinstance(base, str):
        raise ValueError(f"{source}: 'base' must name a scenario, got {base!r}")
    try:
        scenario = base_scenario(base)
    except ValueError as exc:
        raise ValueError(f"{source}: base: {exc}") from None
    _, model = model_for(scenario)
    k, n_pscs = scenario.n_intervals, int(model.psc_controlled.shape[0])
    key, option = ("plants", "plant_seed") if "plants" in table else ("layouts", "layout_seed")
    if "plants" in table and "layouts" in table:
        raise ValueError(f"{source}: give 'layouts' or 'plants', not both")
    layouts = table.get(key)
    if not isinstance(layouts, list) or not layouts:
        raise ValueError(f"{source}: '{key}' must be a non-empty array of tables")
    if len(layouts) > MAX_DEMONSTRATIONS:
        raise ValueError(f"{source}: {len(layouts)} {key}, at most {MAX_DEMONSTRATIONS}")
    rows, seen, energies = [], set(), {}
    for i, entry in enumerate(layouts):
        where = f"{source}: {key}[{i}]"
        if not isinstance(entry, dict) or set(entry) - {option, "sequence", "energy"}:
            raise ValueError(f"{where} must hold {option} and sequence (and energy)")
        seed = check_int(f"{where}.{option}", entry.get(option), minimum=0)
        if seed in seen:
            raise ValueError(f"{where}: {key[:-1]} {seed} is given twice")
        seen.add(seed)
        sequence = entry.get("sequence")
        if (
            not isinstance(sequence, list)
            or len(sequence) != k
            or not all(is_int(c) and 0 <= c < n_pscs for c in sequence)
        ):
            raise ValueError(f"{where}.sequence must be {k} PSC indices in 0..{n_pscs - 1}")
        rows.append((seed, tuple(int(c) for c in sequence)))
        if "energy" in entry:
            energy = entry["energy"]
            if isinstance(energy, bool) or not isinstance(energy, int | float) or not (
                math.isfinite(energy) and energy >= 0
            ):  # TOML reads nan and inf as floats
                line = _entry_line(name_or_path, i, "energy")
                at = f", line {line}" if line is not None else ""
                raise ValueError(f"{source}{at}: {key}[{i}].energy must be a finite number "
                                 f">= 0 (the plan's E), got {energy!r:.40}")  # fmt: skip
            energies[seed] = float(energy)
    return Demonstrations(base, rows, source, energies, option)


_LAYOUTS_HEADER = re.compile(r"\s*\[\[\s*layouts\s*\]\]")


def _entry_line(name_or_path: str, index: int, key: str) -> int | None:
    """The line number of ``key`` in the ``index``-th ``[[layouts]]`` table of the set, for
    an error message (the TOML parser keeps no line numbers); None if the file gives its
    layouts otherwise (an inline array)."""
    packaged = resources.files("optimizers") / _SETS / f"{name_or_path}.toml"
    text = (packaged.read_text(encoding="utf-8") if packaged.is_file() else
            Path(name_or_path).read_text(encoding="utf-8", errors="replace"))  # fmt: skip
    lines = text.splitlines()
    starts = [n for n, line in enumerate(lines) if _LAYOUTS_HEADER.match(line)]
    if index >= len(starts):
        return None
    end = starts[index + 1] if index + 1 < len(starts) else len(lines)
    wanted = re.compile(rf"\s*{re.escape(key)}\s*=")
    return next((n + 1 for n in range(starts[index], end) if wanted.match(lines[n])), None)


def reserved_layouts(n_validation: int) -> set[int]:
    """The layouts no demonstration may show: the held-out ones and the first
    ``n_validation`` validation layouts (the ones a run's evaluations play), of both
    versions of each set, so that no demonstration leaks into an old figure either."""
    start = VALIDATION_LAYOUT_SEED_BASE
    validation = {*validation_layout_seeds(n_validation), *range(start, start + n_validation)}
    return {*HELDOUT_LAYOUT_SEEDS_V1, *HELDOUT_LAYOUT_SEEDS_V2, *validation}


def check_demonstrations(env_id: str, settings: PPOSettings, scenario: Scenario) -> None:
    """A ``ValueError`` if ``settings`` ask for demonstrations that cannot teach this run:
    not the random-layout id with layouts or the robust id with plants, another base
    scenario, or a held-out or validation layout or plant among them (it would leak into the
    figures that pick and judge the policy)."""
    from optimizers.solvers.ppo.envs import is_random_id, is_robust_id

    if not settings.demo_coef:
        return
    if not (is_random_id(env_id) or is_robust_id(env_id)):
        raise ValueError(f"demo_coef needs the random-layout id (layouts) or the robust id "
                         f"(plants), got {env_id}")
    if not settings.demonstrations:
        raise ValueError("demo_coef > 0 needs a demonstrations file (demonstrations = ...)")
    demos = read_demonstrations(settings.demonstrations)
    wanted = "plant_seed" if is_robust_id(env_id) else "layout_seed"
    if demos.option != wanted:
        kind = "plants" if wanted == "plant_seed" else "layouts"
        raise ValueError(f"{demos.source} does not demonstrate {kind}, which {env_id} draws")
    base = base_scenario(demos.base).name
    if base != scenario.name:
        raise ValueError(f"{demos.source} demonstrates base {base!r}, "
                         f"the run's base is {scenario.name!r}")  # fmt: skip
    if wanted == "plant_seed":
        low = min(demos.seeds())
        if low < TRAINING_PLANT_SEED_MIN:
            raise ValueError(f"{demos.source} holds plant seed {low}, below the training "
                             f"plants' {TRAINING_PLANT_SEED_MIN} (validation plants)")  # fmt: skip
        return
    leaked = sorted(demos.seeds() & reserved_layouts(settings.n_eval_episodes))
    if leaked:
        raise ValueError(f"{demos.source} holds held-out or validation layout {leaked[0]}")


def demonstration_pairs(
    demos: Demonstrations, *, virtual_force: bool = True, scenario: Scenario | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Every (observation, PSC) pair of the set: each sequence replayed in the env from
    its layout's (or its plant's) reset to the episode's end, as ``(N, 9n+1)`` float32 and
    ``(N,)`` int64 (read-only: a process replays a set once, and every run that trains on
    it shares them). A set of plants replays in ``scenario``, the run's (its plant and
    ``[uncertainty]`` included; default: the base's)."""
    if demos.option == "plant_seed":
        scenario = base_scenario(demos.base) if scenario is None else scenario
        return _replayed(scenario, demos.layouts, bool(virtual_force), demos.option)
    return _replayed(demos.base, demos.layouts, bool(virtual_force), demos.option)


@functools.lru_cache(maxsize=4)
def _replayed(base, layouts: tuple, virtual_force: bool,
              option: str) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    draws = {"random_plants": True} if option == "plant_seed" else {"random_layouts": True}
    env = UnderactuatedAvoidEnv(base, virtual_force=virtual_force, **draws)
    observations, actions = [], []
    for seed, sequence in layouts:
        obs, _ = env.reset(options={option: seed})
        for psc in sequence:
            observations.append(obs)
            actions.append(psc)
            obs, _, terminated, truncated, _ = env.step(psc)
            if terminated or truncated:
                break
    pairs = np.asarray(observations, dtype=np.float32), np.asarray(actions, dtype=np.int64)
    for array in pairs:
        array.setflags(write=False)
    return pairs


class DemonstrationLoss(BaseCallback):
    """After every rollout, ``steps`` gradient steps on ``coef`` times the negative
    log-likelihood of the demonstrated PSCs (mini-batches of ``batch_size`` pairs drawn
    with the generator of ``seed``), through the model's optimizer and its gradient clip.
    The observations are normalised with the training env's current statistics.

    With ``pretrain_steps``, a fresh run (no step taken yet; a resumed one is past it) first
    adds the demonstrations' observations to the training env's statistics, so that the
    normalisation the cloned policy sees is the one its rollouts will keep, and takes that
    many steps of cloning alone: PPO starts from the planner's behaviour instead of a
    uniform policy."""

    def __init__(self, observations: np.ndarray, actions: np.ndarray, *, coef: float,
                 steps: int, batch_size: int, seed: int, pretrain_steps: int = 0):  # fmt: skip
        super().__init__()
        self.observations = observations
        self.actions = actions
        self.coef = float(coef)
        self.steps = steps
        self.pretrain_steps = pretrain_steps
        self.batch_size = min(batch_size, len(actions))
        self.rng = np.random.default_rng(seed)

    def _on_step(self) -> bool:
        return True

    def _on_training_start(self) -> None:
        if not self.pretrain_steps or self.model.num_timesteps > 0:
            return
        normalizer = self.model.get_vec_normalize_env()
        if normalizer is not None and normalizer.norm_obs:
            normalizer.obs_rms.update(self.observations.astype(np.float64))
            # The first rollout starts from the reset's observations, normalised before.
            self.model._last_obs = normalizer.normalize_obs(normalizer.get_original_obs())
        self.logger.record("train/demo_pretrain_loss", self._clone(self.pretrain_steps))

    def _on_rollout_end(self) -> None:
        self.logger.record("train/demo_loss", self._clone(self.steps))

    def _clone(self, steps: int) -> float:
        """``steps`` cloning steps; their mean loss."""
        import torch

        policy = self.model.policy
        normalizer = self.model.get_vec_normalize_env()
        losses = []
        policy.set_training_mode(True)
        for _ in range(steps):
            rows = self.rng.integers(len(self.actions), size=self.batch_size)
            obs = self.observations[rows]
            if normalizer is not None:
                obs = normalizer.normalize_obs(obs)
            obs_tensor = torch.as_tensor(obs, dtype=torch.float32)
            actions = torch.as_tensor(self.actions[rows])
            log_prob = policy.get_distribution(obs_tensor).log_prob(actions)
            loss = -self.coef * log_prob.mean()
            policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), self.model.max_grad_norm)
            policy.optimizer.step()
            losses.append(loss.item())
        return float(np.mean(losses))


def demonstration_callback(settings: PPOSettings, *, seed: int, virtual_force: bool,
                           scenario: Scenario | None = None):  # fmt: skip
    """The run's :class:`DemonstrationLoss`, or None when ``settings.demo_coef`` is 0
    (``scenario``: the run's, where a set of plants replays)."""
    if not settings.demo_coef:
        return None
    observations, actions = demonstration_pairs(
        read_demonstrations(settings.demonstrations), virtual_force=virtual_force,
        scenario=scenario,
    )
    return DemonstrationLoss(observations, actions, coef=settings.demo_coef,
                             steps=settings.n_epochs, batch_size=settings.batch_size,
                             seed=seed,
                             pretrain_steps=settings.demo_pretrain_steps)  # fmt: skip
