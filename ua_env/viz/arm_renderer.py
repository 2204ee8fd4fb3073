"""The pygame drawing of one frame: :class:`ArmRenderer` and its palette :data:`COLORS`.

What a frame shows and how to get one is in :mod:`ua_env.viz.render`. This module is over
500 lines on purpose: it is one class that draws one frame back to front, layer by layer
(background, ghost, zones, obstacles, trail, arm, labels), each layer a short method; cut
in two, each half would need the other's coordinate transform and palette.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from gymnasium.error import DependencyNotInstalled

from ua_env.physics.dynamics import ArmDynamics
from ua_env.scenarios.definition import Scenario
from ua_env.scenarios.parts import Circle, Obstacle, Polygon, Segment

if TYPE_CHECKING:  # pragma: no cover - typing only
    import pygame

__all__ = ["COLORS", "ArmRenderer"]

RGB = tuple[int, int, int]
Point = tuple[float, float]

#: The palette, by role. Tests read it to find things in a frame; change it freely.
COLORS: dict[str, RGB] = {
    "background": (250, 250, 247),
    "grid": (234, 234, 229),
    "axes": (206, 206, 200),
    "reach": (214, 214, 208),
    "danger": (245, 166, 35),  # drawn at DANGER_ALPHA over the background
    "danger_edge": (226, 150, 60),
    "obstacle": (200, 62, 52),
    "obstacle_edge": (150, 40, 34),
    "ghost": (120, 180, 120),  # drawn at GHOST_ALPHA
    "trail": (52, 120, 200),
    "link": (44, 54, 72),
    "active_joint": (30, 96, 170),
    "passive_fill": (255, 255, 255),
    "passive_ring": (30, 96, 170),
    "base": (128, 128, 124),
    "tip": (22, 28, 40),
    "text": (60, 60, 60),
    "text_faint": (140, 140, 136),
}
DANGER_ALPHA = 80  # of 255: light enough to read the grid through the band
EDGE_ALPHA = 230  # the band's outline
GHOST_ALPHA = 100
_SUPERSAMPLE = 4  # translucent layers are drawn at this many times the resolution
_PAD = 4  # [px] translucent layers overhang the frame by this much on every side

Mode = Literal["rgb_array", "human"]


def _import_pygame() -> Any:
    """Import pygame quietly, or explain how to get it."""
    # pygame prints a banner on import unless told not to; a library should not.
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
        import pygame.gfxdraw
    except ImportError as exc:
        raise DependencyNotInstalled(
            'pygame is needed to render ua-env; install it with pip install "ua-env[render]"'
        ) from exc
    return pygame


def _no_display_available() -> bool:
    """True on a Linux/BSD machine without an X11 or Wayland display (a server, CI)."""
    if sys.platform.startswith(("win", "darwin", "cygwin")):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class ArmRenderer:
    """Draws frames of one scenario: the arm, its obstacles, dangerous zones, goal and path.

    Args:
        scenario: the :class:`~ua_env.scenarios.scenario.Scenario` whose arm and obstacles to draw.
        mode: ``"rgb_array"`` (the default) draws off-screen and :meth:`render` returns the
            frame as an array; ``"human"`` opens a window on the first :meth:`render` and
            shows every frame there, returning None.
        size: frame size (width, height) in pixels.

    The view is fixed for the scenario: centred on the base, world y pointing up, scaled
    so that the disc of radius ``reach + margin`` fits the smaller side, where the margin is
    12 % of the reach or d_r, whichever is larger. Obstacles outside that disc are
    clipped by the frame edge. :meth:`to_pixel` maps world points to pixels.

    In ``"human"`` mode on a machine without a display (Linux with neither ``DISPLAY`` nor
    ``WAYLAND_DISPLAY`` set) the renderer sets ``SDL_VIDEODRIVER=dummy`` unless it is set
    already, so the window exists but is never seen; the frame rate is still kept.

    Raises:
        gymnasium.error.DependencyNotInstalled: pygame is not installed.
        ValueError: unknown ``mode`` or a non-positive ``size``.
    """

    def __init__(
        self,
        scenario: Scenario,
        mode: Mode = "rgb_array",
        size: tuple[int, int] = (600, 600),
    ):
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"mode must be 'rgb_array' or 'human', got {mode!r}")
        width, height = (int(v) for v in size)
        if width <= 0 or height <= 0:
            raise ValueError(f"size must be two positive pixel counts, got {size!r}")
        self.pygame = _import_pygame()
        self.scenario = scenario
        self.mode: Mode = mode
        self.size = (width, height)
        self._dynamics = ArmDynamics(scenario.arm)
        self._n = scenario.arm.n_joints
        self._passive = frozenset(scenario.arm.passive)

        reach = scenario.arm.reach
        self.danger_distance = float(scenario.vsdm.danger_distance)
        self.extent = reach + max(0.12 * reach, self.danger_distance)
        #: pixels per metre
        self.scale = min(width, height) / (2.0 * self.extent)
        self._origin = (width / 2.0, height / 2.0)
        # Lengths on screen follow the scale but never vanish on a small frame.
        self._link_width = max(4.0, 0.032 * self.scale)
        self._joint_radius = max(3.5, 0.022 * self.scale)

        pg = self.pygame
        self._canvas = pg.Surface(self.size)
        self._font, self._small_font = self._load_fonts()
        self._goal_joints = self._dynamics.joint_positions(np.asarray(scenario.goal[: self._n]))
        self._background = self._draw_background()
        # The dangerous zones only change when an obstacle moves: keyed by the offsets.
        self._zones_key: tuple[tuple[float, float], ...] | None = None
        self._zones: pygame.Surface | None = None
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None

    # ------------------------------------------------------------------------------
    # Coordinates
    # ------------------------------------------------------------------------------
    def to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """The pixel (column, row) of the world point (x, y) [m], rounded to integers."""
        px, py = self._to_pixel_f(x, y)
        return (round(px), round(py))

    def _to_pixel_f(self, x: float, y: float) -> tuple[float, float]:
        return (self._origin[0] + x * self.scale, self._origin[1] - y * self.scale)

    def _pixels(self, points: np.ndarray) -> list[tuple[float, float]]:
        return [self._to_pixel_f(float(x), float(y)) for x, y in points]

    # ------------------------------------------------------------------------------
    # Public API
    # ------------------------------------------------------------------------------
    def render(
        self, trajectory: np.ndarray, time: float, fps: float = 20, status: str = ""
    ) -> np.ndarray | None:
        """Draw the last state of ``trajectory`` at ``time`` and return or show the frame.

        Args:
            trajectory: states so far, shape (k + 1, 2n) (or (2n,) for a single state); the
                first n entries of a row are the relative joint angles q [rad], the rates are
                not used. The last row is the arm drawn, the tip's path runs over all rows.
            time: the time of the last row [s]; the obstacles are drawn where they are then.
            fps: in ``"human"`` mode, the frame rate to keep (the call sleeps as needed).
            status: a line drawn under the time, top left (``"PSC 2   E = 1234"``).

        Returns:
            ``"rgb_array"``: the frame, shape (height, width, 3), dtype uint8.
            ``"human"``: None.
        """
        states = np.asarray(trajectory, dtype=np.float64)
        if states.ndim == 1:
            states = states[None, :]
        if states.ndim != 2 or states.shape[0] == 0 or states.shape[1] != 2 * self._n:
            raise ValueError(
                f"trajectory must have shape (k + 1, {2 * self._n}) for a {self._n}-joint arm, "
                f"got {np.shape(trajectory)}"
            )
        angles = states[:, : self._n]
        finite = np.isfinite(angles).all(axis=1)
        if not finite.all():
            # A diverged rollout: draw what is finite rather than fail mid-episode.
            angles = angles[finite] if finite.any() else np.zeros((1, self._n))
        self._draw_frame(angles, float(time), str(status))
        if self.mode == "human":
            self._show(fps)
            return None
        frame = self.pygame.surfarray.array3d(self._canvas)  # (W, H, 3), x-major
        return np.ascontiguousarray(frame.transpose(1, 0, 2))

    def close(self) -> None:
        """Close the window if one was opened. Safe to call twice; rendering reopens it."""
        if self._window is not None:
            self.pygame.display.quit()
            self._window = None
            self._clock = None

    # ------------------------------------------------------------------------------
    # Drawing
    # ------------------------------------------------------------------------------
    def _draw_frame(self, angles: np.ndarray, time: float, status: str = "") -> None:
        canvas = self._canvas
        canvas.blit(self._background, (0, 0))
        if self.scenario.obstacles:
            canvas.blit(self._danger_zones(time), (-_PAD, -_PAD))
        for obstacle in self.scenario.obstacles:
            self._draw_obstacle(obstacle, time)
        self._draw_trail(angles)
        self._draw_arm(self._dynamics.joint_positions(angles[-1]))
        self._draw_labels(time, status)

    def _draw_background(self) -> pygame.Surface:
        """The static part of every frame: background, grid, axes, reach circle, goal."""
        pg = self.pygame
        surface = pg.Surface(self.size)
        surface.fill(COLORS["background"])
        width, height = self.size
        step = _grid_step(self.extent)
        half_w = width / (2.0 * self.scale)
        half_h = height / (2.0 * self.scale)
        for k in range(-math.ceil(half_w / step), math.ceil(half_w / step) + 1):
            x = self.to_pixel(k * step, 0.0)[0]
            color = COLORS["axes"] if k == 0 else COLORS["grid"]
            pg.draw.line(surface, color, (x, 0), (x, height - 1))
        for k in range(-math.ceil(half_h / step), math.ceil(half_h / step) + 1):
            y = self.to_pixel(0.0, k * step)[1]
            color = COLORS["axes"] if k == 0 else COLORS["grid"]
            pg.draw.line(surface, color, (0, y), (width - 1, y))
        cx, cy = self.to_pixel(0.0, 0.0)
        radius = round(self.scenario.arm.reach * self.scale)
        pg.gfxdraw.aacircle(surface, cx, cy, radius, COLORS["reach"])
        surface.blit(self._ghost_layer(), (-_PAD, -_PAD))
        return surface

    def _layer(self, fill: RGB) -> tuple[pygame.Surface, Callable[[Sequence[float]], Point]]:
        """A blank supersampled translucent layer and its world -> layer-pixel map.

        Translucent things are drawn without anti-aliasing at ``_SUPERSAMPLE`` times the
        resolution, every pixel written with its final colour and alpha (pygame.draw does
        not blend), then shrunk with a box filter by :meth:`_shrink`. That gives smooth
        edges *and* an even tint where shapes overlap; anti-aliased drawing on an alpha
        surface leaves faint seams wherever one shape's edge falls inside another. The
        layer is ``_PAD`` pixels larger on every side, so that outlines of shapes that run
        off the frame fall outside it instead of along the frame edge.
        """
        ss = _SUPERSAMPLE
        width, height = self.size
        surface = self.pygame.Surface(
            ((width + 2 * _PAD) * ss, (height + 2 * _PAD) * ss), self.pygame.SRCALPHA
        )
        # Transparent pixels carry the layer's colour, so the filter does not pull dark
        # fringes in from (0, 0, 0, 0) at the edges.
        surface.fill((*fill, 0))

        def to_px(point: Sequence[float]) -> Point:
            px, py = self._to_pixel_f(point[0], point[1])
            return ((px + _PAD) * ss, (py + _PAD) * ss)

        return surface, to_px

    def _shrink(self, layer: pygame.Surface) -> pygame.Surface:
        width, height = self.size
        return self.pygame.transform.smoothscale(layer, (width + 2 * _PAD, height + 2 * _PAD))

    def _danger_zones(self, time: float) -> pygame.Surface:
        """The obstacles grown by d_r at ``time``: one translucent band with an outline.

        The shapes are exact Minkowski sums (up to pixels), not approximations: a circle of
        radius R grows to radius R + d_r, a capsule of radius r to r + d_r, and a convex
        polygon to the polygon plus a 2 d_r wide band centred on each edge plus a disc of
        radius d_r at each vertex (the bands' round caps). Where zones overlap the band is
        their union, with a single outline.
        """
        key = tuple(o.motion.offset(time) for o in self.scenario.obstacles)
        if key == self._zones_key and self._zones is not None:
            return self._zones
        layer, to_px = self._layer(COLORS["danger_edge"])
        ss_scale = self.scale * _SUPERSAMPLE
        d = self.danger_distance
        # The outline is the zone minus the zone shrunk by the line width: paint the zones
        # in the edge colour, then their shrunk versions in the band colour over them.
        edge = 1.5 / self.scale  # [m], 1.5 pixels
        for colour, grow in (
            ((*COLORS["danger_edge"], EDGE_ALPHA), d),
            ((*COLORS["danger"], DANGER_ALPHA), max(0.0, d - edge)),
        ):
            for obstacle in self.scenario.obstacles:
                self._fill_obstacle(layer, obstacle, time, grow, colour, to_px, ss_scale, aa=False)
        self._zones, self._zones_key = self._shrink(layer), key
        return self._zones

    def _ghost_layer(self) -> pygame.Surface:
        """The goal configuration, faint, so the eye reads it as a target and not an arm."""
        layer, to_px = self._layer(COLORS["ghost"])
        ss = _SUPERSAMPLE
        colour = (*COLORS["ghost"], GHOST_ALPHA)
        pixels = [to_px(p) for p in self._goal_joints]
        width = 0.6 * self._link_width * ss
        for p, q in zip(pixels[:-1], pixels[1:], strict=True):
            self._capsule(layer, p, q, width, colour, aa=False)
        radius = 0.75 * self._joint_radius * ss
        for i, (x, y) in enumerate(pixels[:-1]):
            self._disc(layer, x, y, radius, colour, aa=False)
            if i in self._passive:  # a hollow ring, as on the arm itself
                self._disc(layer, x, y, 0.5 * radius, (*COLORS["ghost"], 0), aa=False)
        return self._shrink(layer)

    def _draw_obstacle(self, obstacle: Obstacle, time: float) -> None:
        canvas = self._canvas
        self._fill_obstacle(
            canvas, obstacle, time, 0.0, COLORS["obstacle"], self._to_px, self.scale, aa=True
        )
        # A darker edge makes a small shape read as a solid object, not as a stain.
        if isinstance(obstacle, Circle):
            cx, cy = self._to_px(_moved(obstacle.center, obstacle, time))
            r = max(1, round(obstacle.radius * self.scale))
            self.pygame.gfxdraw.aacircle(canvas, round(cx), round(cy), r, COLORS["obstacle_edge"])
        elif isinstance(obstacle, Polygon):
            points = [self._to_px(_moved(v, obstacle, time)) for v in obstacle.vertices]
            rounded = [(round(x), round(y)) for x, y in points]
            self.pygame.gfxdraw.aapolygon(canvas, rounded, COLORS["obstacle_edge"])

    def _to_px(self, point: Sequence[float]) -> Point:
        return self._to_pixel_f(point[0], point[1])

    def _fill_obstacle(
        self,
        surface: pygame.Surface,
        obstacle: Obstacle,
        time: float,
        grow: float,
        colour: tuple[int, ...],
        to_px: Callable[[Sequence[float]], Point],
        px_per_m: float,
        *,
        aa: bool,
    ) -> None:
        """Fill ``obstacle`` at ``time``, grown by ``grow`` [m], on ``surface``."""

        def at(point: Sequence[float]) -> Point:
            return to_px(_moved(point, obstacle, time))

        if isinstance(obstacle, Circle):
            cx, cy = at(obstacle.center)
            self._disc(surface, cx, cy, (obstacle.radius + grow) * px_per_m, colour, aa=aa)
        elif isinstance(obstacle, Segment):
            # A zero-radius segment is still drawn two pixels wide, or it would vanish.
            width = max(2.0 * px_per_m / self.scale, 2.0 * (obstacle.radius + grow) * px_per_m)
            self._capsule(surface, at(obstacle.a), at(obstacle.b), width, colour, aa=aa)
        else:
            points = [at(v) for v in obstacle.vertices]
            self._polygon(surface, points, colour, aa=aa)
            if grow > 0.0:
                width = 2.0 * grow * px_per_m
                for i, p in enumerate(points):
                    self._capsule(surface, p, points[(i + 1) % len(points)], width, colour, aa=aa)

    def _draw_trail(self, angles: np.ndarray) -> None:
        if angles.shape[0] < 2:
            return
        tips = np.array([self._dynamics.joint_positions(q)[-1] for q in angles])
        pixels = self._pixels(tips)
        self.pygame.draw.lines(self._canvas, COLORS["trail"], False, pixels, 2)
        self.pygame.draw.aalines(self._canvas, COLORS["trail"], False, pixels)

    def _draw_arm(self, joints: np.ndarray) -> None:
        pg = self.pygame
        canvas = self._canvas
        pixels = self._pixels(joints)
        for p, q in zip(pixels[:-1], pixels[1:], strict=True):
            self._capsule(canvas, p, q, self._link_width, COLORS["link"], aa=True)
        # The base: a block fixed to the ground (hatched below), under joint 0's marker.
        bx, by = pixels[0]
        half = 1.6 * self._joint_radius
        block = pg.Rect(0, 0, round(2 * half), round(1.3 * half))
        block.midtop = (round(bx), round(by))
        pg.draw.rect(canvas, COLORS["base"], block, border_radius=2)
        y0 = block.bottom + 1
        for k in range(5):
            x0 = block.left + k * block.width / 4.0
            pg.draw.aaline(canvas, COLORS["base"], (x0, y0), (x0 - 0.4 * half, y0 + 0.4 * half))
        for i, (x, y) in enumerate(pixels[:-1]):
            self._joint_marker(canvas, x, y, self._joint_radius, passive=i in self._passive)
        tx, ty = pixels[-1]
        self._disc(canvas, tx, ty, 0.55 * self._joint_radius, COLORS["tip"], aa=True)

    def _joint_marker(
        self, surface: pygame.Surface, x: float, y: float, radius: float, *, passive: bool
    ) -> None:
        """Actuated: a filled disc. Passive: a hollow ring (white inside)."""
        if passive:
            self._disc(surface, x, y, radius, COLORS["passive_ring"], aa=True)
            inner = radius - max(2.0, 0.3 * radius)
            self._disc(surface, x, y, inner, COLORS["passive_fill"], aa=True)
        else:
            self._disc(surface, x, y, radius, COLORS["active_joint"], aa=True)

    def _draw_labels(self, time: float, status: str = "") -> None:
        if self._font is None:
            return
        canvas = self._canvas
        margin = max(6, round(0.015 * min(self.size)))
        text = self._font.render(f"t = {time:.2f} s", True, COLORS["text"])
        canvas.blit(text, (margin, margin))
        if status:
            line = self._small_font.render(status, True, COLORS["text"])
            canvas.blit(line, (margin, margin + text.get_height() + 2))
        name = self._small_font.render(self.scenario.name, True, COLORS["text_faint"])
        canvas.blit(name, (self.size[0] - margin - name.get_width(), margin))
        self._draw_legend(margin)

    def _draw_legend(self, margin: int) -> None:
        """One line along the bottom: joint markers, goal and tip path, as many as fit."""
        canvas, font = self._canvas, self._small_font
        r = self._joint_radius
        y = self.size[1] - margin - font.get_height() / 2.0
        ghost = _mix(COLORS["ghost"], COLORS["background"], GHOST_ALPHA / 255.0)

        def joint(x: float, passive: bool) -> None:
            self._joint_marker(canvas, x + r, y, r, passive=passive)

        def line(x: float, colour: RGB, width: float) -> None:
            self._capsule(canvas, (x + 0.3 * r, y), (x + 1.7 * r, y), width, colour, aa=True)

        entries: list[tuple[Callable[[float], None], str]] = [
            (lambda x: joint(x, False), "actuated joint"),
            (lambda x: joint(x, True), "passive joint"),
            (lambda x: line(x, ghost, 0.6 * self._link_width), "goal"),
            (lambda x: line(x, COLORS["trail"], 2.0), "tip path"),
        ]
        x = float(margin)
        for draw_symbol, label in entries:
            caption = font.render(label, True, COLORS["text_faint"])
            needed = 2.8 * r + caption.get_width()
            if x + needed > self.size[0] - margin:
                break
            draw_symbol(x)
            canvas.blit(caption, (round(x + 2.8 * r), round(y - caption.get_height() / 2.0)))
            x += needed + 2.5 * r

    def _load_fonts(self) -> tuple[Any, Any]:
        """pygame's bundled default font, or (None, None) where SDL_ttf cannot start."""
        try:
            self.pygame.font.init()
            px = min(self.size)
            return (
                self.pygame.font.Font(None, max(14, round(0.04 * px))),
                self.pygame.font.Font(None, max(12, round(0.032 * px))),
            )
        except Exception:  # pygame.error, or a pygame built without SDL_ttf
            return (None, None)

    # ------------------------------------------------------------------------------
    # Primitives on float pixel coordinates: anti-aliased (gfxdraw, on the opaque
    # canvas) or plain (pygame.draw, which writes colour and alpha as given, on layers)
    # ------------------------------------------------------------------------------
    def _disc(
        self, surface: pygame.Surface, x: float, y: float, r: float, colour: Any, *, aa: bool
    ) -> None:
        if not aa:
            self.pygame.draw.circle(surface, colour, (x, y), r)
            return
        gfx = self.pygame.gfxdraw
        xi, yi, ri = round(x), round(y), max(1, round(r))
        gfx.filled_circle(surface, xi, yi, ri, colour)
        gfx.aacircle(surface, xi, yi, ri, colour)

    def _polygon(
        self, surface: pygame.Surface, points: Sequence[Point], colour: Any, *, aa: bool
    ) -> None:
        if not aa:
            self.pygame.draw.polygon(surface, colour, points)
            return
        gfx = self.pygame.gfxdraw
        rounded = [(round(x), round(y)) for x, y in points]
        gfx.filled_polygon(surface, rounded, colour)
        gfx.aapolygon(surface, rounded, colour)

    def _capsule(
        self, surface: pygame.Surface, p: Point, q: Point, width: float, colour: Any, *, aa: bool
    ) -> None:
        """A line ``width`` pixels wide with round caps (pygame's own thick lines have none)."""
        dx, dy = q[0] - p[0], q[1] - p[1]
        length = math.hypot(dx, dy)
        half = width / 2.0
        if length > 1e-9:
            nx, ny = -dy / length * half, dx / length * half
            quad = [
                (p[0] + nx, p[1] + ny),
                (q[0] + nx, q[1] + ny),
                (q[0] - nx, q[1] - ny),
                (p[0] - nx, p[1] - ny),
            ]
            self._polygon(surface, quad, colour, aa=aa)
        self._disc(surface, p[0], p[1], half, colour, aa=aa)
        self._disc(surface, q[0], q[1], half, colour, aa=aa)

    # ------------------------------------------------------------------------------
    # The window
    # ------------------------------------------------------------------------------
    def _show(self, fps: float) -> None:
        pg = self.pygame
        if self._window is None:
            if _no_display_available() and "SDL_VIDEODRIVER" not in os.environ:
                # Without this pygame fails with "No available video device"; a dummy
                # window keeps scripts written for "human" mode running on servers.
                os.environ["SDL_VIDEODRIVER"] = "dummy"
            try:
                pg.display.init()
                self._window = pg.display.set_mode(self.size)
            except pg.error as exc:
                raise RuntimeError(
                    f"cannot open a pygame window ({exc}); use render_mode='rgb_array', "
                    "or set SDL_VIDEODRIVER=dummy to render without a screen"
                ) from exc
            pg.display.set_caption(f"ua-env: {self.scenario.name}")
            self._clock = pg.time.Clock()
        self._window.blit(self._canvas, (0, 0))
        # Without pumping events the OS marks the window as not responding.
        pg.event.pump()
        pg.display.flip()
        if self._clock is not None and fps and fps > 0:
            self._clock.tick(fps)


def _mix(colour: RGB, background: RGB, alpha: float) -> RGB:
    """``colour`` seen at opacity ``alpha`` over ``background``."""
    return tuple(
        round(alpha * c + (1.0 - alpha) * b) for c, b in zip(colour, background, strict=True)
    )


def _moved(point: Sequence[float], obstacle: Obstacle, time: float) -> tuple[float, float]:
    """A reference point of ``obstacle`` carried along by its motion to ``time`` [m]."""
    dx, dy = obstacle.motion.offset(time)
    return (point[0] + dx, point[1] + dy)


def _grid_step(extent: float) -> float:
    """A round grid spacing [m] giving about five to ten lines across half the view."""
    for step in (0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0):
        if extent / step <= 6.0:
            return step
    return 10.0 ** math.ceil(math.log10(extent / 6.0))
