"""Closest points between a link segment and an obstacle, compiled for the hot loop.

pymunk owns the scene (:mod:`ua_env.scenarios.scene`) and is the reference for every distance here,
but a pymunk query costs a Python call (about 2.5 us), and one rollout of the paper scenario
makes tens of thousands of them. This module is the compiled twin of the same computation
for the three shapes a scenario may hold (circle, capsule segment, convex polygon), static or
translating; ``tests/test_closest_points.py`` checks it against pymunk on many random
configurations.

Every query returns ``(d, px, py, qx, qy, nx, ny)``: the signed distance d (negative when the
shapes overlap), the closest point P on the obstacle, the closest point Q on the link, and the
unit normal n pointing from the obstacle towards the link (from P to Q when they are apart).
Links are segments of radius 0.
"""

from __future__ import annotations

import math

from ua_env.physics.jit import inline_kernel, kernel
from ua_env.physics.model import MOTION_LINEAR, MOTION_PERIODIC, SHAPE_CIRCLE, SHAPE_SEGMENT

__all__ = ["link_obstacle_closest", "obstacle_motion_at", "segment_segment_params"]

_TINY = 1e-300


@inline_kernel
def _clamp01(u):
    if u < 0.0:
        return 0.0
    if u > 1.0:
        return 1.0
    return u


@inline_kernel
def obstacle_motion_at(model, o, t):
    """Offset (ox, oy) [m] and velocity (vx, vy) [m/s] of obstacle ``o`` at time ``t``."""
    kind = model.obstacle_motion[o]
    prm = model.obstacle_motion_params  # indexed in 2-D: a row view would cost a refcount
    if kind == MOTION_LINEAR:
        return prm[o, 0] * t, prm[o, 1] * t, prm[o, 0], prm[o, 1]
    if kind == MOTION_PERIODIC:
        w = 2.0 * math.pi * prm[o, 2]
        arg = w * t + prm[o, 3]
        s = math.sin(arg)
        c = w * math.cos(arg)
        return prm[o, 0] * s, prm[o, 1] * s, prm[o, 0] * c, prm[o, 1] * c
    return 0.0, 0.0, 0.0, 0.0


@inline_kernel
def segment_segment_params(ax, ay, bx, by, cx, cy, dx, dy):
    """Parameters (s, u) in [0, 1] of the closest points A + s(B-A) and C + u(D-C).

    Ericson, Real-Time Collision Detection, section 5.1.9.
    """
    d1x = bx - ax
    d1y = by - ay
    d2x = dx - cx
    d2y = dy - cy
    rx = ax - cx
    ry = ay - cy
    a = d1x * d1x + d1y * d1y
    e = d2x * d2x + d2y * d2y
    f = d2x * rx + d2y * ry
    if a <= _TINY and e <= _TINY:
        return 0.0, 0.0
    if a <= _TINY:
        return 0.0, _clamp01(f / e)
    c = d1x * rx + d1y * ry
    if e <= _TINY:
        return _clamp01(-c / a), 0.0
    b = d1x * d2x + d1y * d2y
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 0.0 else 0.0
    u = (b * s + f) / e
    if u < 0.0:
        return _clamp01(-c / a), 0.0
    if u > 1.0:
        return _clamp01((b - c) / a), 1.0
    return s, u


@inline_kernel
def _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """True if segments A-B and C-D cross: each has its ends strictly on both sides of the
    other's line. Their closest points then coincide only up to rounding, a distance of
    ~1e-16 that would pass for a (tiny) clearance; the callers report the overlap instead."""
    ex = bx - ax
    ey = by - ay
    fx = dx - cx
    fy = dy - cy
    side_c = ex * (cy - ay) - ey * (cx - ax)
    side_d = ex * (dy - ay) - ey * (dx - ax)
    side_a = fx * (ay - cy) - fy * (ax - cx)
    side_b = fx * (by - cy) - fy * (bx - cx)
    return side_c * side_d < 0.0 and side_a * side_b < 0.0


@inline_kernel
def _separation(px, py, qx, qy, radius, ax, ay, bx, by):
    """Result tuple for a core point P0 (thickened by ``radius``) and a link point Q."""
    vx = qx - px
    vy = qy - py
    dist = math.sqrt(vx * vx + vy * vy)
    if dist > 0.0:
        nx = vx / dist
        ny = vy / dist
    else:  # Q lies on the core: use the link's left normal, any unit vector would do
        lx = bx - ax
        ly = by - ay
        ll = math.sqrt(lx * lx + ly * ly)
        nx = -ly / ll
        ny = lx / ll
    return dist - radius, px + radius * nx, py + radius * ny, qx, qy, nx, ny


@kernel
def _point_in_convex(verts, o, count, x, y):
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        ex = verts[o, j, 0] - verts[o, i, 0]
        ey = verts[o, j, 1] - verts[o, i, 1]
        if ex * (y - verts[o, i, 1]) - ey * (x - verts[o, i, 0]) < 0.0:
            return False
    return True


@kernel
def _polygon_closest(verts, o, count, ox, oy, ax, ay, bx, by):
    best = math.inf
    bpx = bpy = bqx = bqy = 0.0
    crossed = False
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        cx = verts[o, i, 0] + ox
        cy = verts[o, i, 1] + oy
        dx = verts[o, j, 0] + ox
        dy = verts[o, j, 1] + oy
        crossed = crossed or _segments_cross(ax, ay, bx, by, cx, cy, dx, dy)
        s, u = segment_segment_params(ax, ay, bx, by, cx, cy, dx, dy)
        qx = ax + s * (bx - ax)
        qy = ay + s * (by - ay)
        px = cx + u * (dx - cx)
        py = cy + u * (dy - cy)
        dist2 = (qx - px) ** 2 + (qy - py) ** 2
        if dist2 < best:
            best = dist2
            bpx, bpy, bqx, bqy = px, py, qx, qy
    inside = _point_in_convex(verts, o, count, ax - ox, ay - oy) or _point_in_convex(
        verts, o, count, bx - ox, by - oy
    )
    if best > 0.0 and not inside and not crossed:
        return _separation(bpx, bpy, bqx, bqy, 0.0, ax, ay, bx, by)
    return _polygon_penetration(verts, o, count, ox, oy, ax, ay, bx, by)


@kernel
def _polygon_penetration(verts, o, count, ox, oy, ax, ay, bx, by):
    """Overlapping link and polygon: the separating-axis minimum overlap as -d."""
    best = math.inf
    bnx = bny = 0.0
    for k in range(count + 1):
        if k < count:  # outward normal of polygon edge k
            j = k + 1 if k + 1 < count else 0
            ex = verts[o, j, 0] - verts[o, k, 0]
            ey = verts[o, j, 1] - verts[o, k, 1]
            nx, ny = ey, -ex
        else:  # the link's normal
            nx, ny = -(by - ay), bx - ax
        norm = math.sqrt(nx * nx + ny * ny)
        nx /= norm
        ny /= norm
        pmin = math.inf
        pmax = -math.inf
        for i in range(count):
            proj = (verts[o, i, 0] + ox) * nx + (verts[o, i, 1] + oy) * ny
            pmin = min(pmin, proj)
            pmax = max(pmax, proj)
        sa = ax * nx + ay * ny
        sb = bx * nx + by * ny
        smin = min(sa, sb)
        smax = max(sa, sb)
        # Push the link along +n (overlap pmax - smin) or along -n (overlap smax - pmin).
        if pmax - smin < best:
            best = pmax - smin
            bnx, bny = nx, ny
        if smax - pmin < best:
            best = smax - pmin
            bnx, bny = -nx, -ny
    # Deepest link point along -n, and where it would leave the polygon.
    if ax * bnx + ay * bny <= bx * bnx + by * bny:
        qx, qy = ax, ay
    else:
        qx, qy = bx, by
    return -best, qx + best * bnx, qy + best * bny, qx, qy, bnx, bny


@inline_kernel
def link_obstacle_closest(model, o, t, ax, ay, bx, by):
    """Closest points between the link segment A-B and obstacle ``o`` at time ``t``.

    Returns ``(d, px, py, qx, qy, nx, ny)`` as described in the module docstring.
    """
    ox, oy, _, _ = obstacle_motion_at(model, o, t)
    shape = model.obstacle_shape[o]
    g = model.obstacle_geometry  # indexed in 2-D, see obstacle_motion_at
    if shape == SHAPE_CIRCLE:
        cx = g[o, 0] + ox
        cy = g[o, 1] + oy
        lx = bx - ax
        ly = by - ay
        s = _clamp01(((cx - ax) * lx + (cy - ay) * ly) / (lx * lx + ly * ly))
        return _separation(cx, cy, ax + s * lx, ay + s * ly, g[o, 2], ax, ay, bx, by)
    if shape == SHAPE_SEGMENT:
        cx = g[o, 0] + ox
        cy = g[o, 1] + oy
        dx = g[o, 2] + ox
        dy = g[o, 3] + oy
        s, u = segment_segment_params(ax, ay, bx, by, cx, cy, dx, dy)
        qx = ax + s * (bx - ax)
        qy = ay + s * (by - ay)
        px = cx + u * (dx - cx)
        py = cy + u * (dy - cy)
        if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
            px = qx  # the link passes through the core: distance 0 exactly, d = -radius
            py = qy
        return _separation(px, py, qx, qy, g[o, 4], ax, ay, bx, by)
    return _polygon_closest(
        model.obstacle_vertices, o, model.obstacle_vertex_count[o], ox, oy, ax, ay, bx, by
    )
