"""The random-layout draw gives the layouts it always gave (the held-out, validation and
training streams), and its closed-form circle distance agrees with pymunk's."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils import seeding

from ua_env.scenarios.layouts import LayoutSettings, random_layout, seeded_layout
from ua_env.scenarios.scenario import Circle, ScenarioError, load_scenario
from ua_env.scenarios.scene import Scene, segment_circle_distance

# Taken from the draw before its closed-form rewrite (pymunk and numpy per circle).
DRAWS = json.loads((Path(__file__).parent / "data" / "layout_draws.json").read_text())
TIGHT = LayoutSettings(max_obstacles=3, min_obstacles=3, max_radius=0.12, min_distance=0.3,
                       max_distance=0.7)  # fmt: skip


def circles(scenario):
    return [[*c.center, c.radius] for c in scenario.obstacles]


@pytest.mark.parametrize("base_name", ["paper", "four-link"])
def test_every_stored_layout_is_drawn_again_to_the_bit(base_name):
    base = load_scenario(base_name)
    stored = DRAWS["layouts"][base_name]
    stream, _ = seeding.np_random(0)
    tight = np.random.default_rng(5)
    for key, expected in stored.items():
        if key.startswith("seed"):
            got = circles(seeded_layout(base, int(key[4:])))
        elif key.startswith("stream0"):
            got = circles(random_layout(base, stream))
        else:
            got = circles(random_layout(base, tight, settings=TIGHT))
        assert got == expected, key


def test_closed_form_distance_equals_pymunks_on_random_links_and_circles():
    base = load_scenario("paper")
    rng = np.random.default_rng(11)
    compared = 0
    while compared < 200:
        circle = Circle(center=tuple(rng.uniform(-1, 1, 2).round(4)),
                        radius=float(rng.uniform(0.01, 0.3)))  # fmt: skip
        try:
            scene = Scene(dataclasses.replace(base, obstacles=(circle,)))
        except ScenarioError:  # on the start or goal arm: not a valid scenario
            continue
        a, b = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        reference = scene.link_closest(a, b, 0).d
        got = segment_circle_distance(tuple(a), tuple(b), circle.center, circle.radius)
        assert got == pytest.approx(reference, abs=1e-12)
        compared += 1


def test_the_geometry_check_still_rejects_circles_on_the_start_arm_and_the_base():
    base = load_scenario("paper")
    touching = Circle(center=(0.45, 0.03), radius=0.05)  # the straight start arm lies on x
    with pytest.raises(ScenarioError, match=r"start configuration overlaps obstacles\[0\]"):
        dataclasses.replace(base, obstacles=(touching,))
    with pytest.raises(ScenarioError, match=r"base \(the origin\) lies inside obstacles\[0\]"):
        dataclasses.replace(base, obstacles=(Circle(center=(0.02, 0.0), radius=0.05),))
