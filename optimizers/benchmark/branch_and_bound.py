"""Exact branch and bound on the energy: every sequence with E <= a threshold, or a proof
that there is none.

Why it is exact: eq. (21) is a sum of non-negative step costs, and a rollout is causal (the
first j intervals do not depend on the genes after them). So the energy a prefix spends in
its first j intervals is a lower bound on the energy of every sequence that starts with it,
and a prefix that fails (collision, singular PSC, divergence) fails in every completion.
Growing the prefixes one interval at a time and dropping those that fail or spend more than
the threshold T therefore drops no sequence with E <= T; the prefixes left after the last
interval are exactly the completed sequences with E <= T. If none is left at some interval,
no sequence reaches T: a bound no search can beat.

Each level advances the surviving states by one interval with
:func:`ua_env.advance_states` (no prefix is replayed from the start), so a level costs one
interval per child, and memory holds the states of one level plus a parent pointer and a
gene per node of the tree. The cost is set by how many prefixes stay under T: a threshold
near the optimum keeps few, a generous one can keep hundreds of millions
(``benchmarks/k50_bound.py`` measures it on ``paper-k50``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ua_env import advance_states
from ua_env.io.checks import check_int
from ua_env.physics.model import model_for
from ua_env.scenarios.scenario import Scenario

__all__ = ["BoundLevel", "BoundResult", "TooCostly", "sequences_within", "stop_beyond"]


@dataclass(frozen=True)
class BoundLevel:
    """One level of the search: prefixes of ``length`` intervals.

    Attributes:
        length: intervals in each prefix.
        children: prefixes advanced to this level (3 per survivor of the level before,
            for 3 PSCs).
        survivors: those that completed the interval with energy <= the threshold.
        min_energy: the least energy among the survivors (nan if none): a lower bound on E
            of every sequence.
        seconds: wall time since the search started.
    """

    length: int
    children: int
    survivors: int
    min_energy: float
    seconds: float


@dataclass(frozen=True)
class BoundResult:
    """What :func:`sequences_within` found.

    Attributes:
        threshold: T.
        sequences: (S, K) every completed sequence with E <= T, by increasing E.
        energies: (S,) their energies.
        levels: one :class:`BoundLevel` per interval searched.
    """

    threshold: float
    sequences: np.ndarray
    energies: np.ndarray
    levels: list[BoundLevel] = field(default_factory=list)

    @property
    def expansions(self) -> int:
        """Intervals simulated in all: one per child, over every level."""
        return sum(level.children for level in self.levels)

    @property
    def none_within(self) -> bool:
        """True if no sequence reaches the threshold (a proof, not a search result)."""
        return len(self.energies) == 0

    @property
    def lower_bound(self) -> float:
        """The deepest level's least surviving energy: every sequence has E >= it, unless
        ``none_within``, when every sequence has E > ``threshold``."""
        if self.none_within:
            return self.threshold
        return float(self.levels[-1].min_energy)


class TooCostly(Exception):
    """A search stopped by the limits of :func:`stop_beyond` (or a caller's own)."""


def stop_beyond(seconds: float, survivors: int):
    """A ``progress`` callback for :func:`sequences_within` that raises :class:`TooCostly`
    once a level has taken more than ``seconds`` or kept more than ``survivors``
    prefixes: the suites' way to try a bound only where it is cheap."""

    def check(level: BoundLevel) -> None:
        if level.seconds > seconds or level.survivors > survivors:
            raise TooCostly

    return check


def sequences_within(
    scenario: Scenario | str | Path,
    threshold: float,
    *,
    virtual_force: bool = True,
    chunk_size: int = 1_000_000,
    progress: Callable[[BoundLevel], None] | None = None,
) -> BoundResult:
    """Every completed PSC sequence of ``scenario`` with E <= ``threshold``, by exact branch
    and bound (see the module docstring).

    Args:
        scenario: a Scenario, built-in name or TOML path.
        threshold: T, finite; a lower T prunes more and costs less.
        virtual_force: as in :func:`ua_env.simulate`.
        chunk_size: survivors advanced per :func:`ua_env.advance_states` call (bounds the
            temporary memory: about 600 bytes per survivor in a chunk, for 3 PSCs).
        progress: called with each finished :class:`BoundLevel`.

    Example: every sequence of the paper scenario at most 1 % above the GA's best E::

        result = sequences_within("paper", 1.01 * 6_680_334.13)
        result.sequences[0], result.energies[0]    # the optimum, certified
    """
    if isinstance(threshold, bool) or not isinstance(threshold, int | float):
        raise TypeError(f"threshold must be a number, got {threshold!r}")
    if not math.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold!r}")
    chunk_size = check_int("chunk_size", chunk_size, minimum=1)
    scenario, model = model_for(scenario)
    k, p = model.n_intervals, model.psc_controlled.shape[0]
    genes_of_children = np.arange(p, dtype=np.int64)
    states = np.asarray(model.start, dtype=np.float64)[None, :].copy()
    energies = np.zeros(1)
    parents: list[np.ndarray] = []  # per level: index of each survivor's parent
    genes: list[np.ndarray] = []  # per level: each survivor's last gene
    levels: list[BoundLevel] = []
    started = time.perf_counter()
    for interval in range(k):
        kept_states, kept_energy, kept_parent, kept_gene = [], [], [], []
        for first in range(0, len(states), chunk_size):
            block = states[first : first + chunk_size]
            rows = len(block)
            step = advance_states(
                scenario,
                np.repeat(block, p, axis=0),
                interval,
                np.tile(genes_of_children, rows),
                virtual_force=virtual_force,
            )
            energy = np.repeat(energies[first : first + rows], p) + step.energy
            keep = np.flatnonzero(step.completed & (energy <= threshold))
            kept_states.append(step.state[keep])
            kept_energy.append(energy[keep])
            kept_parent.append(first + keep // p)
            kept_gene.append((keep % p).astype(np.uint8))
        children = len(states) * p
        states = np.concatenate(kept_states)
        energies = np.concatenate(kept_energy)
        parents.append(np.concatenate(kept_parent))
        genes.append(np.concatenate(kept_gene))
        level = BoundLevel(
            length=interval + 1,
            children=children,
            survivors=len(states),
            min_energy=float(energies.min()) if len(energies) else math.nan,
            seconds=time.perf_counter() - started,
        )
        levels.append(level)
        if progress is not None:
            progress(level)
        if len(states) == 0:
            break
    order = np.argsort(energies, kind="stable")
    sequences = np.zeros((len(order), k), dtype=np.int64)
    if len(order):
        node = order
        for depth in range(k - 1, -1, -1):  # walk the parent pointers back to the root
            sequences[:, depth] = genes[depth][node]
            node = parents[depth][node]
    return BoundResult(
        threshold=float(threshold),
        sequences=sequences,
        energies=energies[order],
        levels=levels,
    )
