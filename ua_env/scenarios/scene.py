"""The scene: a scenario's obstacles as pymunk shapes, and distance queries on them.

This is the only module of ua-env that imports pymunk (docs/architecture.md, "pymunk owns
the scene"). A :class:`Scene` holds one pymunk body and shape per obstacle of a
:class:`~ua_env.scenarios.scenario.Scenario`: a static body for a static obstacle, a
kinematic body for a moving one, whose position and velocity :meth:`Scene.set_time` sets
from the obstacle's :class:`~ua_env.scenarios.scenario.Motion`. Its queries are the
reference for every distance in the
package:

* :meth:`Scene.link_closest`: the closest points between a link segment and one obstacle,
  as a :class:`ClosestPoints` ``(d, p, q, n)``;
* :meth:`Scene.point_distance`: the signed distance from a point to one obstacle;
* :meth:`Scene.clearances` and :meth:`Scene.min_clearance`: every link of the arm against
  every obstacle, for a joint configuration q at a time t.

The rollout loop cannot afford a Python call per query, so it uses the compiled twin
:mod:`ua_env.physics.closest_points`; ``tests/test_closest_points.py`` checks the twin against this
module on many random configurations.

:func:`check_scenario_geometry` uses the scene to reject a scenario whose base lies inside
an obstacle, or whose start or goal configuration touches one; ``Scenario`` runs it when it
is constructed.

Conventions, as in :mod:`ua_env.physics.closest_points`: links are segments of radius 0; ``d`` is
negative when link and obstacle overlap; ``n`` is the unit normal pointing from the obstacle
towards the link, and ``q = p + d n`` (also when they overlap).

>>> from ua_env import load_scenario
>>> scene = Scene(load_scenario("paper"))
>>> round(scene.link_closest((0.0, 0.0), (1.0, 0.0), 0).d, 12)  # circle at (0.5, 0.55), r 0.06
0.49
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pymunk

from ua_env.scenarios.kinematics import joint_positions
from ua_env.scenarios.parts import Circle, Obstacle, Polygon, ScenarioError, Segment

if TYPE_CHECKING:  # Scenario runs check_scenario_geometry: only the type is needed here.
    from ua_env.scenarios.definition import Scenario

__all__ = ["PROBE_RADIUS", "ClosestPoints", "Scene", "check_scenario_geometry"]

Vec2 = tuple[float, float]

#: Radius [m] to which a link is inflated for a pymunk contact query (see
#: :meth:`Scene.link_closest`). Larger distances are handled with a larger radius.
PROBE_RADIUS = 10.0


class ClosestPoints(NamedTuple):
    """Closest points between a link segment and an obstacle.

    Attributes:
        d: signed distance [m]; negative when they overlap (then ``-d`` is the depth).
        p: the point P on the obstacle's surface [m].
        q: the point Q on the link [m]; ``q = p + d n``.
        n: unit normal from the obstacle towards the link.
    """

    d: float
    p: Vec2
    q: Vec2
    n: Vec2

    def flat(self) -> tuple[float, float, float, float, float, float, float]:
        """``(d, px, py, qx, qy, nx, ny)``, the layout of the compiled twin's result."""
        return (self.d, *self.p, *self.q, *self.n)


def _shape_name(obstacle: Obstacle) -> str:
    return type(obstacle).__name__.lower()


class Scene:
    """A scenario's obstacles in a :class:`pymunk.Space`, at one time :attr:`time`.

    Args:
        scenario: the scenario whose obstacles (and arm, for :meth:`clearances`) to use.

    Attributes:
        scenario: the scenario.
        space: the :class:`pymunk.Space` holding one body and one shape per obstacle.
        bodies: the bodies, in the order of ``scenario.obstacles``. A body's position is
            the obstacle's reference point (circle centre, segment midpoint, polygon vertex
            mean) plus its motion offset at :attr:`time`; the shape is given relative to it.
        shapes: the shapes, in the same order: :class:`pymunk.Circle`,
            :class:`pymunk.Segment` (with the capsule radius) or :class:`pymunk.Poly`
            (radius 0).
        time: the time [s] the kinematic bodies are placed at (see :meth:`set_time`).

    The scene is never stepped: obstacles move only by :meth:`set_time`, and the arm is not
    part of the space.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.space = pymunk.Space()
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Shape] = []
        self._references: list[Vec2] = []
        self._moving: list[int] = []
        for index, obstacle in enumerate(scenario.obstacles):
            static = obstacle.motion.is_static
            body = pymunk.Body(body_type=pymunk.Body.STATIC if static else pymunk.Body.KINEMATIC)
            reference, shape = _make_shape(body, obstacle)
            body.position = reference
            self.space.add(body, shape)
            self.bodies.append(body)
            self.shapes.append(shape)
            self._references.append(reference)
            if not static:
                self._moving.append(index)
        # The body that link probes (see link_closest) sit on: at the origin, never added
        # to the space. Shapes hold only a weak reference to their body, so the scene does.
        self._probe_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._lengths = scenario.arm.lengths
        self.time = math.nan
        self.set_time(0.0)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.scenario.obstacles

    def set_time(self, t: float) -> None:
        """Place every moving obstacle where its motion puts it at time ``t`` [s].

        A kinematic body gets position ``reference + motion.offset(t)`` and velocity
        ``motion.velocity_at(t)``; its shapes are reindexed, which also refreshes the
        world coordinates that pymunk's queries read. Static obstacles do not move.
        """
        t = float(t)
        if t == self.time:
            return
        for index in self._moving:
            motion = self.scenario.obstacles[index].motion
            body = self.bodies[index]
            rx, ry = self._references[index]
            ox, oy = motion.offset(t)
            body.position = (rx + ox, ry + oy)
            body.velocity = motion.velocity_at(t)
            self.space.reindex_shapes_for_body(body)
        self.time = t

    def point_distance(self, point: Sequence[float], index: int) -> float:
        """Signed distance [m] from ``point`` to obstacle ``index`` (negative inside)."""
        return float(self.shapes[index].point_query(_vec(point)).distance)

    def link_closest(
        self, link_a: Sequence[float], link_b: Sequence[float], index: int
    ) -> ClosestPoints:
        """Closest points between the link segment ``link_a``-``link_b`` and obstacle
        ``index`` at the scene's :attr:`time`, computed by pymunk.

        pymunk has no distance query between two shapes, only contacts between overlapping
        ones. So the link becomes a capsule of a large radius R (:data:`PROBE_RADIUS`, or
        more for far-away obstacles), which always overlaps the obstacle, and
        ``shape.shapes_collide(probe)`` reports the contact: its normal is n (obstacle
        first, so it points from the obstacle to the link), and the depth of the deepest
        contact point is d - R.

        Quirks of pymunk 7.4.0 that this works around:

        * ``shapes_collide`` raises ``AssertionError`` when the shapes do not touch, which
          the bound on R rules out.
        * ``ContactPoint.distance`` has the wrong sign when pymunk swaps the shapes
          internally (it orders them circle < segment < polygon), so the depth is computed
          here as ``(point_b - point_a) . normal``.
        * ``Segment.unsafe_set_endpoints`` leaves the segment's normal with the opposite
          sign to the one the constructor gives it. Against a polygon, such a segment's
          contact points come out paired crosswise (and with a wrong depth), so the probe
          is built afresh for every query instead of being moved.
        * Shapes hold only a weak reference to their body: the probe's body is kept here.
        * Against a polygon, a link end exactly in line with one of its sides (say a link
          end at x = 0.30 under a box whose left side is x = 0.30) can make the contact come
          out along that side, with depth R: a distance of 0 for a link far from it. So a
          polygon contact of d <= 0 is checked against plain geometry
          (:func:`_disjoint_polygon_closest`), which wins where the two are apart.
        """
        ax, ay = float(link_a[0]), float(link_a[1])
        bx, by = float(link_b[0]), float(link_b[1])
        shape = self.shapes[index]
        radius = _probe_radius(shape.bb, ax, ay, bx, by)
        probe = pymunk.Segment(self._probe_body, (ax, ay), (bx, by), radius)
        probe.cache_bb()  # computes its world coordinates, as the query reads those
        contacts = shape.shapes_collide(probe)
        n = contacts.normal
        deepest = min(contacts.points, key=lambda c: (c.point_b - c.point_a).dot(n))
        d = (deepest.point_b - deepest.point_a).dot(n) + radius
        p = deepest.point_a  # on the obstacle's surface
        q = deepest.point_b + n * radius  # point_b is on the probe's surface, R short of Q
        if d <= 0.0 and isinstance(shape, pymunk.Poly):
            apart = _disjoint_polygon_closest(shape, (ax, ay), (bx, by))
            if apart is not None:
                return apart
        return ClosestPoints(float(d), (p.x, p.y), (q.x, q.y), (n.x, n.y))

    def clearances(self, q: Sequence[float], t: float) -> np.ndarray:
        """Signed distance [m] of every link to every obstacle at joint angles ``q``
        (relative, radians) and time ``t`` [s]; shape (n_links, n_obstacles)."""
        self.set_time(t)
        joints = joint_positions(self._lengths, q)
        n_links = len(self._lengths)
        out = np.empty((n_links, len(self.shapes)))
        for link in range(n_links):
            for index in range(len(self.shapes)):
                out[link, index] = self.link_closest(joints[link], joints[link + 1], index).d
        return out

    def min_clearance(self, q: Sequence[float], t: float) -> float:
        """The smallest of :meth:`clearances` [m]; ``math.inf`` without obstacles (the
        compiled :func:`ua_env.physics.integrator.clearance_at` returns 1e300 there)."""
        if not self.shapes:
            return math.inf
        return float(self.clearances(q, t).min())


def _vec(point: Sequence[float]) -> Vec2:
    return (float(point[0]), float(point[1]))


def _make_shape(body: pymunk.Body, obstacle: Obstacle) -> tuple[Vec2, pymunk.Shape]:
    """The obstacle's reference point and its pymunk shape on ``body``, relative to it."""
    if isinstance(obstacle, Circle):
        return obstacle.center, pymunk.Circle(body, obstacle.radius)
    if isinstance(obstacle, Segment):
        (ax, ay), (bx, by) = obstacle.a, obstacle.b
        mx, my = 0.5 * (ax + bx), 0.5 * (ay + by)
        shape = pymunk.Segment(body, (ax - mx, ay - my), (bx - mx, by - my), obstacle.radius)
        return (mx, my), shape
    if isinstance(obstacle, Polygon):
        # pymunk wants the vertices around the body's origin.
        k = len(obstacle.vertices)
        mx = sum(v[0] for v in obstacle.vertices) / k
        my = sum(v[1] for v in obstacle.vertices) / k
        local = [(x - mx, y - my) for x, y in obstacle.vertices]
        return (mx, my), pymunk.Poly(body, local, radius=0.0)
    raise TypeError(f"not an obstacle: {obstacle!r}")


def _point_segment(point: Vec2, a: Vec2, b: Vec2) -> Vec2:
    """The point of segment ``a``-``b`` closest to ``point``."""
    (px, py), (ax, ay), (bx, by) = point, a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return (ax + t * dx, ay + t * dy)


def _cross(o: Vec2, a: Vec2, b: Vec2) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_cross(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool:
    """Whether the segments ``a``-``b`` and ``c``-``d`` properly cross (touching segments
    are caught by their zero distance instead)."""
    return (
        _cross(c, d, a) * _cross(c, d, b) < 0.0 and _cross(a, b, c) * _cross(a, b, d) < 0.0
    )


def _disjoint_polygon_closest(shape: pymunk.Poly, a: Vec2, b: Vec2) -> ClosestPoints | None:
    """The closest points of the link ``a``-``b`` and a polygon they do not touch, by plain
    geometry (the least distance between the link and a side), or None if they touch or
    overlap (then pymunk's contact, with its depth, stands)."""
    body = shape.body
    corners = [tuple(body.local_to_world(v)) for v in shape.get_vertices()]
    sides = list(zip(corners, corners[1:] + corners[:1], strict=True))
    if shape.point_query(a).distance <= 0.0 or shape.point_query(b).distance <= 0.0:
        return None
    if any(_segments_cross(a, b, c, d) for c, d in sides):
        return None
    best = None
    for c, d in sides:
        for on_obstacle, on_link in (
            (_point_segment(a, c, d), a),
            (_point_segment(b, c, d), b),
            (c, _point_segment(c, a, b)),
            (d, _point_segment(d, a, b)),
        ):
            gap = math.hypot(on_link[0] - on_obstacle[0], on_link[1] - on_obstacle[1])
            if best is None or gap < best[0]:
                best = (gap, on_obstacle, on_link)
    gap, p, q = best
    if gap == 0.0:
        return None  # they touch
    n = ((q[0] - p[0]) / gap, (q[1] - p[1]) / gap)
    return ClosestPoints(float(gap), p, q, n)


def _probe_radius(bb: pymunk.BB, ax: float, ay: float, bx: float, by: float) -> float:
    """A probe radius safely above the link-obstacle distance, so that they always touch."""
    cx, cy = 0.5 * (bb.left + bb.right), 0.5 * (bb.bottom + bb.top)
    bound = math.hypot(ax - cx, ay - cy) + 0.5 * math.hypot(bb.right - bb.left, bb.top - bb.bottom)
    return max(PROBE_RADIUS, 2.0 * bound)


def segment_circle_distance(a, b, center, radius: float) -> float:
    """Signed distance [m] from the segment ``a``-``b`` to a circle (negative inside).

    Closed form, in plain float arithmetic: the closest point of the segment to the centre,
    less the radius. Exact like pymunk's query (``tests/test_layouts.py`` compares them), and
    a hundred times cheaper, which matters where a circle is checked at every env reset
    (:func:`check_scenario_geometry` for static circles, the random layouts' draw).
    """
    ax, ay = a
    abx, aby = b[0] - ax, b[1] - ay
    cx, cy = center[0] - ax, center[1] - ay
    s = min(max((cx * abx + cy * aby) / (abx * abx + aby * aby), 0.0), 1.0)
    return math.hypot(ax + s * abx - center[0], ay + s * aby - center[1]) - radius


@functools.lru_cache(maxsize=64)
def link_segments(arm, q: tuple[float, ...]) -> tuple[tuple[list[float], list[float]], ...]:
    """The links of ``arm`` at joint angles ``q`` as (a, b) point pairs, base first.

    Cached: the start and goal configurations of one arm are asked for again at every
    random-layout draw and every scenario check.
    """
    joints = joint_positions(arm.lengths, q).tolist()
    return tuple(zip(joints[:-1], joints[1:], strict=True))


def _static_circle_clearances(scenario: Scenario, q) -> np.ndarray:
    """:meth:`Scene.clearances` for a scenario whose obstacles are all static circles."""
    return np.array([
        [segment_circle_distance(a, b, c.center, c.radius) for c in scenario.obstacles]
        for a, b in link_segments(scenario.arm, tuple(q))
    ])  # fmt: skip


def check_scenario_geometry(scenario: Scenario) -> None:
    """Reject a scenario whose geometry makes the problem meaningless.

    Raises :class:`~ua_env.scenarios.scenario.ScenarioError` naming the obstacle, the link and the
    depth when

    * the base (the origin) lies inside or on an obstacle, at t = 0 or at any
      switching-interval boundary up to the horizon (a moving obstacle may reach it later);
    * the start configuration touches or overlaps an obstacle at t = 0 (some link has
      signed distance <= 0);
    * the goal configuration touches or overlaps an obstacle at t = horizon.

    ``Scenario`` calls this at the end of its own validation.
    """
    if not scenario.obstacles:
        return
    # Static circles have a closed form; everything else asks pymunk.
    circles = all(isinstance(o, Circle) for o in scenario.obstacles)
    scene = None if circles and not scenario.has_moving_obstacles else Scene(scenario)
    k = scenario.n_intervals
    times = (
        [scenario.horizon * i / k for i in range(k + 1)] if scenario.has_moving_obstacles else [0.0]
    )
    for t in times:
        if scene is not None:
            scene.set_time(t)
        for index, obstacle in enumerate(scenario.obstacles):
            if scene is None:
                d = math.hypot(*obstacle.center) - obstacle.radius
            else:
                d = scene.point_distance((0.0, 0.0), index)
            if d <= 0.0:
                where = f"inside obstacles[{index}]" if d < 0.0 else f"on obstacles[{index}]"
                raise ScenarioError(
                    f"the arm's base (the origin) lies {where} ({_shape_name(obstacle)}) "
                    f"at t = {t:g} s, {-d:.3g} m deep"
                )
    n = scenario.n_joints
    for what, state, t in (
        ("start", scenario.start, 0.0),
        ("goal", scenario.goal, scenario.horizon),
    ):
        q = state[:n]
        clear = _static_circle_clearances(scenario, q) if scene is None else scene.clearances(q, t)
        link, index = np.unravel_index(np.argmin(clear), clear.shape)
        d = float(clear[link, index])
        if d <= 0.0:
            obstacle = scenario.obstacles[index]
            depth = f"is {-d:.3g} m inside" if d < 0.0 else "touches it"
            raise ScenarioError(
                f"{what} configuration overlaps obstacles[{index}] ({_shape_name(obstacle)}) "
                f"at t = {t:g} s: link {link} {depth}"
            )
