"""The compiled twin (ua_env.physics.closest_points) against pymunk (ua_env.scenarios.scene).

pymunk is the reference for every link-obstacle distance; the twin serves the hot loop.
They must agree on many random configurations of every shape type, static and moving:
the signed distance to 1e-9 whenever the link is clear of the obstacle, the closest points
and the normal to 1e-7 wherever the closest pair is unique, and the sign (overlap or not)
always. The file also checks a few distances by hand, the scenario geometry checks that
use the scene, and the scene's clearance against the integrator's along a trajectory.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numba import njit

from ua_env.physics.closest_points import link_obstacle_closest
from ua_env.physics.integrator import clearance_at, rollout
from ua_env.physics.model import compile_model, make_workspace
from ua_env.scenarios.scenario import (
    Circle,
    Motion,
    Polygon,
    ScenarioError,
    Segment,
    load_scenario,
)
from ua_env.scenarios.scene import Scene, check_scenario_geometry

PAPER = load_scenario("paper")
FOLDED = (math.pi, 0.0, 0.0, 0.0, 0.0, 0.0)  # the arm along -x: clear of everything at x > 0

CONFIGS_PER_KIND = 10_000
LINKS_PER_OBSTACLE = 20  # at random times: a moving obstacle is somewhere else each time
D_TOL = 1e-9  # signed distance, separated configurations
POINT_TOL = 1e-7  # P, Q and n where the closest pair is unique
SEPARATED = 1e-6  # below this distance only the sign is compared
PARALLEL = 1e-3  # |sin| between the link and an edge through P: closest pair ill-defined


def folded_scenario(obstacles):
    """The paper scenario with other obstacles, its arm folded back along -x at start and goal."""
    return dataclasses.replace(PAPER, obstacles=tuple(obstacles), start=FOLDED, goal=FOLDED)


@njit(cache=True)
def twin_batch(model, index, times, links, out):
    """out[k] = link_obstacle_closest for obstacle index[k], time times[k], link links[k]."""
    for k in range(index.shape[0]):
        out[k] = link_obstacle_closest(
            model, index[k], times[k], links[k, 0], links[k, 1], links[k, 2], links[k, 3]
        )


def twin(model, index, times, links):
    out = np.empty((len(index), 7))
    twin_batch(
        model,
        np.asarray(index, dtype=np.int64),
        np.asarray(times, dtype=np.float64),
        np.asarray(links, dtype=np.float64),
        out,
    )
    return out


# ----------------------------------------------------------------------------------------
# Random configurations
# ----------------------------------------------------------------------------------------

CENTRE = np.array([1.5, 0.0])  # obstacles live around here, well clear of the folded arm


def cross(u, v):
    """z-component of u x v for 2-vectors (or rows of them)."""
    u, v = np.asarray(u), np.asarray(v)
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def convex_hull(points):
    """Counter-clockwise hull without collinear points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def random_polygon(rng, centre):
    """A random convex hull of 3..8 vertices, not too thin nor too flat at any corner."""
    while True:
        points = centre + rng.uniform(-0.3, 0.3, (rng.integers(3, 13), 2))
        hull = np.array(convex_hull(points))
        if not 3 <= len(hull) <= 8:
            continue
        edges = np.roll(hull, -1, axis=0) - hull
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        turns = cross(edges, np.roll(edges, -1, axis=0)) / (lengths * np.roll(lengths, -1))
        if lengths.min() > 0.01 and turns.min() > 0.02:  # sin of every corner's turn
            return Polygon(tuple(map(tuple, hull)))


def random_motion(rng):
    """Static, linear or periodic, small enough to keep obstacles clear of the base."""
    kind = rng.choice(["static", "linear", "periodic"], p=[0.4, 0.3, 0.3])
    if kind == "linear":
        return Motion("linear", velocity=tuple(rng.uniform(-0.03, 0.03, 2)))
    if kind == "periodic":
        return Motion(
            "periodic",
            amplitude=tuple(rng.uniform(-0.3, 0.3, 2)),
            frequency=float(rng.uniform(0.05, 2.0)),
            phase=float(rng.uniform(-math.pi, math.pi)),
        )
    return Motion()


def random_obstacle(rng, kind):
    centre = CENTRE + rng.uniform(-0.5, 0.5, 2)
    motion = random_motion(rng)
    if kind == "circle":
        return Circle(tuple(centre), float(rng.uniform(0.02, 0.3)), motion)
    if kind in ("capsule", "segment"):
        half = rng.uniform(-0.3, 0.3, 2)
        radius = float(rng.uniform(0.01, 0.2)) if kind == "capsule" else 0.0
        return Segment(tuple(centre - half), tuple(centre + half), radius, motion)
    return dataclasses.replace(random_polygon(rng, centre), motion=motion)


def obstacle_edges(obstacle, offset):
    """The straight edges of an obstacle's core at a given offset, as (k, 4) arrays."""
    if isinstance(obstacle, Segment):
        return np.array([[*obstacle.a, *obstacle.b]]) + np.tile(offset, 2)
    if isinstance(obstacle, Polygon):
        v = np.array(obstacle.vertices) + offset
        return np.hstack([v, np.roll(v, -1, axis=0)])
    return np.zeros((0, 4))


def edges_through(obstacle, offset, result):
    """Directions of the obstacle's straight edges that pass through the twin's closest
    point P (or through P's foot on the core of a capsule)."""
    _, px, py, _, _, nx, ny = result
    radius = obstacle.radius if isinstance(obstacle, Segment) else 0.0
    core = np.array([px - radius * nx, py - radius * ny])
    for e in obstacle_edges(obstacle, offset):
        a, u = e[:2], e[2:] - e[:2]
        s = np.clip(np.dot(core - a, u) / np.dot(u, u), 0.0, 1.0)
        if np.hypot(*(a + s * u - core)) < 1e-9:
            yield u


def check_kind(kind, seed):
    rng = np.random.default_rng(seed)
    count = CONFIGS_PER_KIND // LINKS_PER_OBSTACLE
    obstacles = [random_obstacle(rng, kind) for _ in range(count)]
    scenario = folded_scenario(obstacles)
    scene = Scene(scenario)
    model = compile_model(scenario)

    index = np.repeat(np.arange(count), LINKS_PER_OBSTACLE)
    # A few dozen distinct times: each set_time moves every moving obstacle of the scene.
    times = rng.choice(rng.uniform(0.0, scenario.horizon, 40), index.size)
    offsets = np.array([obstacles[o].motion.offset(t) for o, t in zip(index, times, strict=True)])
    if kind == "polygon":
        centres = np.array([np.mean(o.vertices, axis=0) for o in obstacles])
    elif kind == "circle":
        centres = np.array([o.center for o in obstacles])
    else:
        centres = np.array([np.add(o.a, o.b) / 2 for o in obstacles])
    middle = centres[index] + offsets + rng.uniform(-0.6, 0.6, (index.size, 2))
    angle = rng.uniform(0.0, 2.0 * math.pi, index.size)
    half = 0.5 * rng.uniform(0.05, 0.6, index.size)
    direction = np.column_stack([np.cos(angle), np.sin(angle)]) * half[:, None]
    links = np.hstack([middle - direction, middle + direction])

    expected = np.empty((index.size, 7))
    for k in np.argsort(times, kind="stable"):
        scene.set_time(times[k])
        expected[k] = scene.link_closest(links[k, :2], links[k, 2:], int(index[k])).flat()
    got = twin(model, index, times, links)

    # Sign: overlapping for pymunk iff overlapping for the twin.
    disagree = np.flatnonzero((expected[:, 0] <= 0.0) != (got[:, 0] <= 0.0))
    assert disagree.size == 0, (kind, disagree[:5], expected[disagree[:5]], got[disagree[:5]])
    separated = expected[:, 0] > SEPARATED
    assert np.abs(got[separated, 0] - expected[separated, 0]).max() <= D_TOL, kind

    # Points and normal, where the closest pair is unique: not where the link is (nearly)
    # parallel to an obstacle edge through P, for then a whole stretch is equally close.
    checked = 0
    for k in np.flatnonzero(separated):
        obstacle = obstacles[index[k]]
        link = links[k, 2:] - links[k, :2]
        edges = edges_through(obstacle, offsets[k], got[k])
        if any(abs(cross(link, u)) < PARALLEL * np.hypot(*link) * np.hypot(*u) for u in edges):
            continue
        checked += 1
        error = np.abs(got[k, 1:] - expected[k, 1:]).max()
        assert error <= POINT_TOL, (kind, k, obstacle, links[k], times[k], got[k], expected[k])
    overlapping = int((~separated).sum())
    return index.size, int(separated.sum()), checked, overlapping, scenario


@pytest.mark.parametrize("kind", ["circle", "capsule", "segment", "polygon"])
def test_twin_agrees_with_pymunk(kind):
    seed = ["circle", "capsule", "segment", "polygon"].index(kind)
    total, separated, checked, overlapping, scenario = check_kind(kind, seed)
    assert total >= CONFIGS_PER_KIND
    # The sampling must exercise both sides, and moving obstacles.
    assert separated > total // 3 and overlapping > total // 20
    assert checked >= 0.95 * separated
    assert scenario.has_moving_obstacles
    if kind == "polygon":
        sizes = {len(o.vertices) for o in scenario.obstacles}
        assert sizes == set(range(3, 9))


# ----------------------------------------------------------------------------------------
# Hand-computed cases
# ----------------------------------------------------------------------------------------

S = math.sqrt(0.45)
HAND_CASES = [
    # (obstacle, t, link A, link B, d, P, Q)
    # Circle above the middle of a horizontal link.
    (Circle((0.5, 0.3), 0.1), 0.0, (0, 0), (1, 0), 0.2, (0.5, 0.2), (0.5, 0.0)),
    # Circle beyond the link's end: the end point is closest, |(0.3, 0.4)| = 0.5.
    (Circle((1.3, 0.4), 0.1), 0.0, (0, 0), (1, 0), 0.4, (1.24, 0.32), (1.0, 0.0)),
    # A circle overlapping the link by 0.05.
    (Circle((0.5, 0.05), 0.1), 0.0, (0, 0), (1, 0), -0.05, (0.5, -0.05), (0.5, 0.0)),
    # Moving: linear from (0.3, 0.3) at 0.05 m/s along x is at (0.5, 0.3) at t = 4 s.
    (
        Circle((0.3, 0.3), 0.1, Motion("linear", velocity=(0.05, 0.0))),
        4.0, (0, 0), (1, 0), 0.2, (0.5, 0.2), (0.5, 0.0),
    ),
    # Moving: periodic, offset (0, 0.2) sin(2 pi 0.25 t) is (0, 0.2) at t = 1 s.
    (
        Circle((0.5, 0.1), 0.1, Motion("periodic", amplitude=(0.0, 0.2), frequency=0.25)),
        1.0, (0, 0), (1, 0), 0.2, (0.5, 0.2), (0.5, 0.0),
    ),
    # Capsule along x = 2 (radius 0.25); the link's end (1.5, 2) faces its middle.
    (Segment((2, 1), (2, 3), 0.25), 0.0, (1.5, 2), (0.5, 2.5), 0.25, (1.75, 2.0), (1.5, 2.0)),
    # Bare segment: the link's end (1, 0.5) is closest to its end (1.3, 0.9): d = 0.5.
    (Segment((1.3, 0.9), (2.3, 1.9)), 0.0, (0, 0.5), (1, 0.5), 0.5, (1.3, 0.9), (1.0, 0.5)),
    # Box [2, 3] x [-1, 1]: the link's end (1.5, 0.2) faces the left edge.
    (
        Polygon(((2, -1), (3, -1), (3, 1), (2, 1))),
        0.0, (1, 0), (1.5, 0.2), 0.5, (2.0, 0.2), (1.5, 0.2),
    ),
    # Same box, corner (2, 1) against the link's end (1.4, 1.3): d = |(-0.6, 0.3)|.
    (
        Polygon(((2, -1), (3, -1), (3, 1), (2, 1))),
        0.0, (1.4, 1.3), (1.0, 1.6), S, (2.0, 1.0), (1.4, 1.3),
    ),
    # Triangle pointing down at the middle of the link.
    (
        Polygon(((0.5, 0.1), (0.7, 0.4), (0.3, 0.4))),
        0.0, (0, 0), (1, 0), 0.1, (0.5, 0.1), (0.5, 0.0),
    ),
    # Box [0.30, 0.42] x [0.60, 0.72], its left side in line with the link's end (0.3, 0):
    # pymunk's contact runs along that side with a depth of its whole probe (d = 0).
    (
        Polygon(((0.30, 0.60), (0.42, 0.60), (0.42, 0.72), (0.30, 0.72))),
        0.0, (0, 0), (0.3, 0), 0.6, (0.3, 0.6), (0.3, 0.0),
    ),
]  # fmt: skip


@pytest.mark.parametrize("case", range(len(HAND_CASES)))
def test_hand_computed(case):
    obstacle, t, a, b, d, p, q = HAND_CASES[case]
    n = (np.subtract(q, p) / d).tolist()  # from the obstacle towards the link, also if d < 0
    expected = np.array([d, *p, *q, *n])
    scenario = folded_scenario([obstacle])
    scene = Scene(scenario)
    scene.set_time(t)
    from_pymunk = np.array(scene.link_closest(a, b, 0).flat())
    from_twin = twin(compile_model(scenario), [0], [t], [[*a, *b]])[0]
    np.testing.assert_allclose(from_pymunk, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(from_twin, expected, rtol=0, atol=1e-12)


def test_crossing_a_bare_segment_is_a_collision():
    """A link crossing a radius-0 segment (or a polygon's edges, both ends outside) overlaps
    it. Rounding used to leave the twin a distance of ~1e-16 > 0 there: no collision."""
    rng = np.random.default_rng(7)
    obstacles = [
        Segment((1.0, -0.3), (1.2, 0.4)),
        Polygon(((1.0, -0.3), (1.2, -0.3), (1.2, 0.4), (1.0, 0.4))),
    ]
    scenario = folded_scenario(obstacles)
    scene = Scene(scenario)
    model = compile_model(scenario)
    # Links through random points of the segment, both ends far outside the box.
    s = rng.uniform(0.0, 1.0, 500)
    hit = np.column_stack([1.0 + 0.2 * s, -0.3 + 0.7 * s])
    angle = rng.uniform(-0.4, 0.4, s.size)
    direction = 0.5 * np.column_stack([np.cos(angle), np.sin(angle)])
    links = np.hstack([hit - direction, hit + direction])
    for o in range(2):
        got = twin(model, np.full(s.size, o), np.zeros(s.size), links)[:, 0]
        assert (got <= 0.0).all()
        assert all(scene.link_closest(c[:2], c[2:], o).d < 0.0 for c in links)


# ----------------------------------------------------------------------------------------
# Scenario geometry checks
# ----------------------------------------------------------------------------------------


def test_paper_scenario_is_valid():
    check_scenario_geometry(PAPER)


def test_a_box_in_line_with_a_link_end_of_the_start_is_valid():
    """The start's first link ends at x = 0.3, under the box's left side: far from it."""
    box = Polygon(((0.30, 0.60), (0.42, 0.60), (0.42, 0.72), (0.30, 0.72)))
    scenario = dataclasses.replace(PAPER, obstacles=(box,))
    assert Scene(scenario).min_clearance(scenario.start[:3], 0.0) == pytest.approx(0.6)


def test_base_inside_obstacle():
    with pytest.raises(ScenarioError, match=r"base .* inside obstacles\[1\] \(polygon\)"):
        dataclasses.replace(
            PAPER,
            obstacles=(PAPER.obstacles[0], Polygon(((-0.1, -0.1), (0.1, -0.1), (0.0, 0.1)))),
        )
    # A moving obstacle that reaches the base only later is caught at an interval boundary.
    later = Circle((3.0, -2.0), 0.1, Motion("linear", velocity=(-0.3, 0.2)))
    with pytest.raises(ScenarioError, match=r"base .* obstacles\[0\] \(circle\) at t = 10 s"):
        dataclasses.replace(PAPER, obstacles=(later,))


def test_start_inside_obstacle():
    # The start arm lies along the x axis, 0 .. 0.9 m; link 2 covers 0.6 .. 0.9.
    with pytest.raises(
        ScenarioError,
        match=r"start configuration overlaps obstacles\[0\] \(circle\) at t = 0 s: "
        r"link 2 is 0\.013 m inside",
    ):
        dataclasses.replace(PAPER, obstacles=(Circle((0.75, 0.037), 0.05),))
    with pytest.raises(ScenarioError, match=r"start .* obstacles\[0\] \(segment\).* link 1 is"):
        dataclasses.replace(PAPER, obstacles=(Segment((0.45, -0.1), (0.45, 0.3)),))


def test_goal_inside_obstacle():
    tip = PAPER.goal[:3]
    q = np.cumsum(tip)
    joints = np.cumsum(0.3 * np.column_stack([np.cos(q), np.sin(q)]), axis=0)
    middle = tuple((joints[1] + joints[2]) / 2)  # middle of link 2
    with pytest.raises(ScenarioError, match=r"goal configuration overlaps .*link 2 is"):
        dataclasses.replace(PAPER, obstacles=(Circle(middle, 0.02),))
    # A moving obstacle that is on the goal configuration only at the horizon.
    away = (middle[0] + 0.5, middle[1])
    moving = Circle(away, 0.02, Motion("linear", velocity=(-0.05, 0.0)))
    with pytest.raises(ScenarioError, match=r"goal .* at t = 10 s"):
        dataclasses.replace(PAPER, obstacles=(moving,))
    # ... but then the start is fine and so is a goal that it has left by then.
    dataclasses.replace(PAPER, obstacles=(dataclasses.replace(moving, center=middle),))


# ----------------------------------------------------------------------------------------
# The scene's clearance against the integrator's, along a trajectory
# ----------------------------------------------------------------------------------------


# PSC 2 throughout completes the paper scenario and enters the danger zone (d_m < d_r);
# the switching sequence ends in a collision at step 809.
COMPLETES = [2] * 20
COLLIDES = [2, 2, 2, 1, 2, 2, 0, 0, 1, 2, 0, 0, 1, 2, 0, 1, 1, 0, 2, 1]


@pytest.mark.parametrize(
    ("sequence", "moving"),
    [(COMPLETES, False), (COLLIDES, False), (COMPLETES, True)],
    ids=["completes", "collides", "completes-moving-obstacle"],
)
def test_min_clearance_along_trajectory(sequence, moving):
    scenario = PAPER
    if moving:
        swaying = Motion("periodic", amplitude=(0.15, -0.1), frequency=0.2, phase=0.3)
        scenario = dataclasses.replace(
            PAPER, obstacles=(dataclasses.replace(PAPER.obstacles[0], motion=swaying),)
        )
    model = compile_model(scenario)
    ws = make_workspace(model)
    n, steps = model.n, model.n_steps
    states = np.zeros((steps + 1, 2 * n))
    clearances = np.zeros(steps + 1)
    torques = np.zeros((steps, model.m))
    genes = np.asarray(sequence, dtype=np.int64)
    x = np.zeros(2 * n)
    _, _, done, least = rollout(model, ws, genes, True, x, states, clearances, torques)
    assert done > 500 and least < scenario.vsdm.danger_distance
    scene = Scene(scenario)
    for k in range(done + 1):  # the collision step too, where the circle overlaps a link
        t = k * model.time_step
        expected = scene.min_clearance(states[k, :n], t)
        assert abs(clearance_at(model, ws, t, states[k]) - expected) <= D_TOL
        assert abs(clearances[k] - expected) <= D_TOL
    assert (least <= 0.0) == (sequence is COLLIDES)
    assert scene.clearances(states[done, :n], done * model.time_step).shape == (n, 1)
