"""Replay of the layouts a policy failed on: a curriculum for the random-layout id.

A fresh draw of ``UnderactuatedAvoidRandom-v0`` seldom needs a detour: in 100 held-out
layouts four do (the planner pays 3 to 10 times the median energy there, with another
opening PSC), and a policy that learns from fresh draws only meets each such layout once
and settles on the common path (docs/rl.md, "Seeds and model selection"). Prioritised
level replay (Jiang, Grefenstette and Rocktäschel, ICML 2021) plays the levels an agent
still gets wrong again and again until it gets them right; :class:`LayoutReplay` does that
with the simplest priority, failure:

- a training episode that fails (collision, singular PSC, divergence) puts its layout in a
  buffer of at most ``capacity`` layouts (the oldest leaves when it is full);
- a buffered layout that completes ``retire_after`` times in a row leaves it;
- each reset plays a buffered layout, picked uniformly, with probability ``fraction`` (when
  the buffer holds any), and a fresh draw otherwise.

The choice for a row's next episode is made when its current episode starts (the vector env
resets a row inside ``step``, before a wrapper sees that it ended), so a failure is
replayed from the row's next-but-one episode on. Only training envs replay: the periodic
evaluation and the held-out scores play their fixed layouts. The replay's own generator is
seeded with the training env (``seed``), so a run repeats; the buffer is not saved in
checkpoints, so a resumed run starts with an empty one (its fresh draws also differ, as
:func:`optimizers.solvers.ppo.training.train` reseeds the envs on a resume).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from stable_baselines3.common.vec_env import VecMonitor

from ua_env.scenarios.scenario import Scenario

__all__ = ["FailedLayouts", "LayoutReplay"]


class FailedLayouts:
    """The replay buffer's rule (see the module docstring), apart from any env.

    Layouts are kept by a key of the caller's choosing (:class:`LayoutReplay` numbers the
    episodes' layouts); :meth:`record` takes an episode's outcome, :meth:`pick` draws a
    buffered key uniformly.
    """

    def __init__(self, capacity: int = 256, retire_after: int = 3):
        if capacity < 1 or retire_after < 1:
            raise ValueError("capacity and retire_after must be positive")
        self.capacity = int(capacity)
        self.retire_after = int(retire_after)
        self._entries: OrderedDict[int, list] = OrderedDict()  # key -> [layout, streak]
        #: layouts that left by completing ``retire_after`` times in a row
        self.retired = 0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: int) -> bool:
        return key in self._entries

    def layout(self, key: int):
        return self._entries[key][0]

    def record(self, key: int, layout, failed: bool) -> None:
        """An episode on ``layout`` (known as ``key``) ended, failed or completed."""
        entry = self._entries.get(key)
        if failed:
            if entry is not None:
                entry[1] = 0
                return
            self._entries[key] = [layout, 0]
            if len(self._entries) > self.capacity:
                self._entries.popitem(last=False)  # the oldest leaves
        elif entry is not None:
            entry[1] += 1
            if entry[1] >= self.retire_after:
                del self._entries[key]
                self.retired += 1

    def pick(self, rng: np.random.Generator) -> int:
        """A buffered key, uniformly (the buffer must not be empty)."""
        keys = list(self._entries)
        return keys[int(rng.integers(len(keys)))]


class LayoutReplay(VecMonitor):
    """Replay failed layouts on a compiled random-layout VecEnv (see the module docstring).

    It is also the training env's ``VecMonitor`` (the episode statistics): the training
    stack keeps the evaluation env's depth, which SB3 needs to copy the VecNormalize
    statistics over.

    Args:
        venv: an :class:`~ua_env.envs.sb3_vec_env.UnderactuatedAvoidVecEnv` made with
            ``random_layouts=True`` (not wrapped: the replay queues layouts in its episodes).
        fraction: probability that a reset plays a buffered layout, in (0, 1].
        capacity: most layouts buffered.
        retire_after: consecutive completions after which a layout leaves the buffer.
        seed: seeds the replay's choices (``seed()`` reseeds them with the envs).

    Attributes:
        buffer: the :class:`FailedLayouts`.
        failures_seen: training episodes that failed so far; ``replayed``: episodes that
            played a buffered layout.
    """

    def __init__(
        self, venv, fraction: float, capacity: int = 256, retire_after: int = 3,
        seed: int | None = None,
    ):  # fmt: skip
        episodes = getattr(venv, "episodes", None)
        if episodes is None or not episodes.random_layouts:
            raise ValueError("LayoutReplay needs the compiled VecEnv with random_layouts=True")
        if not 0 < fraction <= 1:
            raise ValueError(f"the replay fraction must lie in (0, 1], got {fraction!r}")
        super().__init__(venv)
        self.episodes = episodes
        self.fraction = float(fraction)
        #: the failed layouts, by episode number
        self.buffer = FailedLayouts(capacity, retire_after)
        self._rng = np.random.default_rng(seed)
        self._episodes_started = 0
        # Per row: the layout of its current episode and that layout's key (the number of
        # the episode that first played it), and the key queued for its next episode.
        self._layouts: list[Scenario | None] = [None] * self.num_envs
        self._keys: list[int] = [-1] * self.num_envs
        self._queued: list[int | None] = [None] * self.num_envs
        self.failures_seen = 0
        self.replayed = 0

    def seed(self, seed: int | None = None):
        self._rng = np.random.default_rng(seed)
        return self.venv.seed(seed)

    def reset(self) -> np.ndarray:
        observations = super().reset()
        for e in range(self.num_envs):
            self._started(e)
        return observations

    def step_wait(self):
        observations, rewards, dones, infos = super().step_wait()
        for e in np.flatnonzero(dones):
            e = int(e)
            # an episode cut by a time limit has not failed (training runs to K anyway)
            cut = infos[e].get("TimeLimit.truncated", False)
            failed = infos[e].get("outcome") != "completed" and not cut
            self.failures_seen += failed
            self.buffer.record(self._keys[e], self._layouts[e], failed)
            self._started(e)
        return observations, rewards, dones, infos

    def _started(self, e: int) -> None:
        """Row ``e`` has just been reset (by the vector env, inside its step): note the
        layout it plays now, which is the one queued for it, if any, and queue the next."""
        self._layouts[e] = self.episodes.scenarios[e]
        if self._queued[e] is not None:
            self._keys[e] = self._queued[e]
            self.replayed += 1
        else:
            self._keys[e] = self._episodes_started
        self._episodes_started += 1
        self._queue_next(e)

    def _queue_next(self, e: int) -> None:
        self._queued[e] = None
        if len(self.buffer) and self._rng.random() < self.fraction:
            key = self.buffer.pick(self._rng)
            self._queued[e] = key
            self.episodes.queue_layout(e, self.buffer.layout(key))
