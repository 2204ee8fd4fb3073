"""Random obstacle layouts: new scenarios drawn from a base scenario and a generator.

:func:`random_layout` keeps everything of the base scenario (arm, gains, start, goal, time
grid, cost) and replaces its obstacles by 1 to 3 static circles. A draw is rejected and
redrawn while any circle would put the start or the goal configuration within the
dangerous zone (clearance <= d_r), or would come within d_r of the base. The draw depends
only on the generator, so a seed names a layout for good. The benchmark suite stores such
layouts, and the randomized env (``UnderactuatedAvoidRandom-v0``) draws one at every reset.

:func:`seeded_layout` names a layout by an integer: it draws from
``np.random.default_rng([LAYOUT_SEED_KEY, seed])``. :data:`HELDOUT_LAYOUT_SEEDS_V2` are the
100 layouts held out for evaluating a policy trained on the randomized env, each one on
which a goal-reaching plan was found; :data:`HELDOUT_LAYOUT_SEEDS` (version 1, 10 000 to
10 099 as drawn) stays for the results made on it. Training never draws from their
streams: its resets draw from the env's own ``np_random`` (seeded by ``reset(seed=...)``, a
different seed sequence), and only ``reset(options={"layout_seed": s})`` draws layout ``s``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ua_env.io.checks import check_int
from ua_env.scenarios.scenario import Circle, Scenario
from ua_env.scenarios.scene import link_segments, segment_circle_distance

__all__ = [
    "HELDOUT_LAYOUT_SEEDS",
    "HELDOUT_LAYOUT_SEEDS_V1",
    "HELDOUT_LAYOUT_SEEDS_V2",
    "LAYOUT_SEED_KEY",
    "LayoutSettings",
    "check_layout_arguments",
    "layout_rng",
    "layout_seed_set",
    "random_layout",
    "seeded_layout",
]

#: The first word of every seeded layout's seed sequence (:func:`layout_rng`); keeps the
#: named layouts apart from the suite's ``[2026, i]`` streams and from any single-integer seed.
LAYOUT_SEED_KEY = 7_919

#: Version 1 of the held-out set, 100 layout seeds as drawn: no training run may draw
#: these layouts. A policy trained on ``UnderactuatedAvoidRandom-v0`` was scored on
#: ``reset(options={"layout_seed": s})`` for every ``s`` here until version 2
#: (:data:`HELDOUT_LAYOUT_SEEDS_V2`) left out the layouts without a goal-reaching plan.
#: Fixed for good: changing the tuple changes every reported held-out number.
HELDOUT_LAYOUT_SEEDS: tuple[int, ...] = tuple(range(10_000, 10_100))
HELDOUT_LAYOUT_SEEDS_V1 = HELDOUT_LAYOUT_SEEDS
#: Seeds from 10 000 on whose layout no search reached the goal within its tolerance
#: (``python -m optimizers.benchmark.layout_feasibility --set heldout``, which stores the
#: searches' plans in ``optimizers/benchmark/suites/heldout-feasibility.json``).
_HELDOUT_V2_LEFT_OUT: frozenset[int] = frozenset({
    10016, 10024, 10028, 10032, 10042, 10044, 10047, 10048, 10049, 10050, 10057, 10058, 10060,
    10064, 10073, 10076, 10079, 10092, 10099, 10102, 10103, 10113,
})  # fmt: skip


@dataclasses.dataclass(frozen=True)
class LayoutSettings:
    """What a random layout may hold.

    Attributes:
        min_obstacles, max_obstacles: how many circles (inclusive range).
        min_radius, max_radius: circle radii [m].
        min_distance: closest a circle centre may be to the base, as a fraction of the
            arm's reach; max_distance: farthest (beyond the reach it could never matter).
        min_angle, max_angle: the polar angle range of circle centres [rad]; the default,
            the upper half plane, is where the paper's arm sweeps on its way to the goal.
        max_tries: draws before giving up with an error.
    """

    min_obstacles: int = 1
    max_obstacles: int = 3
    min_radius: float = 0.04
    max_radius: float = 0.08
    min_distance: float = 0.25
    max_distance: float = 0.95
    min_angle: float = 0.0
    max_angle: float = math.pi
    max_tries: int = 1000


def _end_links(scenario: Scenario) -> tuple:
    """The link segments of the start and the goal configuration."""
    n = scenario.n_joints
    return link_segments(scenario.arm, scenario.start[:n]) + link_segments(
        scenario.arm, scenario.goal[:n]
    )


def _clearance(links: tuple, circles: list[tuple[tuple[float, float], float]]) -> float:
    """Smallest distance [m] of ``links`` to ``circles``, given as (centre, radius)."""
    return min(
        segment_circle_distance(a, b, centre, radius)
        for centre, radius in circles
        for a, b in links
    )


def random_layout(
    base: Scenario,
    rng: np.random.Generator,
    *,
    name: str | None = None,
    settings: LayoutSettings = LayoutSettings(),  # noqa: B008  (frozen, so safe to share)
) -> Scenario:
    """``base`` with 1-3 random circular obstacles drawn from ``rng`` (see module docstring)."""
    reach = base.arm.reach
    d_r = base.vsdm.danger_distance
    links = _end_links(base)
    for _ in range(settings.max_tries):
        count = int(rng.integers(settings.min_obstacles, settings.max_obstacles + 1))
        # Plain (centre, radius) pairs until a draw is kept: the randomised env draws a
        # layout at every reset, and most draws are rejected.
        circles = []
        for _ in range(count):
            radius = float(rng.uniform(settings.min_radius, settings.max_radius))
            distance = float(rng.uniform(settings.min_distance, settings.max_distance)) * reach
            angle = float(rng.uniform(settings.min_angle, settings.max_angle))
            centre = (round(distance * math.cos(angle), 4), round(distance * math.sin(angle), 4))
            circles.append((centre, round(radius, 4)))
        near_base = any(math.hypot(*centre) <= radius + d_r for centre, radius in circles)
        if near_base or _clearance(links, circles) <= d_r:
            continue
        return dataclasses.replace(
            base,
            name=name or f"{base.name}-random",
            obstacles=tuple(Circle(center=centre, radius=radius) for centre, radius in circles),
            description=f"{base.description} Obstacles: {count} random circles.",
        )
    raise RuntimeError(
        f"no valid layout in {settings.max_tries} draws: the settings leave no room for "
        "obstacles clear of the start and goal"
    )


def check_layout_arguments(random_layouts, layout_settings) -> None:
    """Check the ``random_layouts`` and ``layout_settings`` arguments of the envs."""
    if not isinstance(random_layouts, bool | np.bool_):
        raise TypeError(f"random_layouts must be True or False, got {random_layouts!r}")
    if layout_settings is not None:
        if not random_layouts:
            raise ValueError("layout_settings needs random_layouts=True")
        if not isinstance(layout_settings, LayoutSettings):
            raise TypeError(
                "layout_settings must be a ua_env.scenarios.layouts.LayoutSettings, "
                f"got {type(layout_settings).__name__}"
            )


def layout_seed_set(first: int, size: int, left_out=frozenset()) -> tuple[int, ...]:
    """The first ``size`` seeds from ``first`` on that are not in ``left_out``: a set of
    layouts that keeps its size when some of its seeds are found unfit for it."""
    seeds, seed = [], check_int("first", first, minimum=0)
    while len(seeds) < check_int("size", size, minimum=0):
        if seed not in left_out:
            seeds.append(seed)
        seed += 1
    return tuple(seeds)


#: Version 2 of the held-out set, the default of every evaluation: the first 100 seeds
#: from 10 000 on whose layout has a goal-reaching plan, so that a layout a policy fails
#: is the policy's failure, not the layout's. Fixed for good, as version 1.
HELDOUT_LAYOUT_SEEDS_V2: tuple[int, ...] = layout_seed_set(10_000, 100, _HELDOUT_V2_LEFT_OUT)


def layout_rng(seed: int) -> np.random.Generator:
    """The generator that draws layout ``seed``: ``default_rng([LAYOUT_SEED_KEY, seed])``."""
    seed = check_int("a layout seed", seed, minimum=0)
    return np.random.default_rng([LAYOUT_SEED_KEY, seed])


def seeded_layout(
    base: Scenario,
    seed: int,
    *,
    settings: LayoutSettings = LayoutSettings(),  # noqa: B008  (frozen, so safe to share)
) -> Scenario:
    """Layout number ``seed`` of ``base``, named ``<base>-layout<seed>``; the same for good.

    >>> from ua_env.scenarios.scenario import load_scenario
    >>> layout = seeded_layout(load_scenario("paper"), HELDOUT_LAYOUT_SEEDS[0])
    >>> layout.name, 1 <= len(layout.obstacles) <= 3
    ('paper-layout10000', True)
    """
    return random_layout(
        base, layout_rng(seed), name=f"{base.name}-layout{int(seed)}", settings=settings
    )
