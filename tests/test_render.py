"""Rendering: frames from the env and from ua_env.viz.render, found pixel by pixel.

The checks look up colours at the projected positions of things (``ArmRenderer.to_pixel``)
rather than comparing against stored images, so restyling the palette in
``ua_env.viz.render.COLORS`` does not break them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ua_env  # noqa: F401  (registers the ids)
from ua_env import load_scenario, simulate
from ua_env.physics.dynamics import ArmDynamics

pytest.importorskip("pygame")

from ua_env.viz.render import COLORS, ArmRenderer, render_frames, save_animation  # noqa: E402

ENV_ID = "UnderactuatedAvoid-v0"


def pixel(frame: np.ndarray, renderer: ArmRenderer, x: float, y: float) -> tuple[int, ...]:
    """The colour of ``frame`` at the world point (x, y) [m]."""
    col, row = renderer.to_pixel(x, y)
    return tuple(int(v) for v in frame[row, col])


def amber(colour: tuple[int, ...]) -> bool:
    """Tinted by the dangerous zone: much more red than blue (the background is grey)."""
    return colour[0] - colour[2] > 30


@pytest.fixture
def rgb_env():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    yield env
    env.close()


def test_rgb_array_frame_shows_obstacle_and_changes(rgb_env):
    rgb_env.reset()
    frame = rgb_env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[:2] == (600, 600)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # not a blank image

    renderer = rgb_env.unwrapped._renderer
    obstacle = rgb_env.unwrapped.scenario.obstacles[0]
    (cx, cy), radius = obstacle.center, obstacle.radius
    d_r = rgb_env.unwrapped.scenario.vsdm.danger_distance
    assert pixel(frame, renderer, cx, cy) == COLORS["obstacle"]
    # The dangerous zone: tinted inside R + d_r, untinted just beyond it.
    assert amber(pixel(frame, renderer, cx + radius + d_r / 2, cy))
    beyond = radius + d_r + 4.0 / renderer.scale
    assert not amber(pixel(frame, renderer, cx, cy - beyond))

    for _ in range(3):
        rgb_env.step(2)
    later = rgb_env.render()
    assert later.shape == frame.shape
    assert np.count_nonzero(np.any(later != frame, axis=2)) > 500  # the arm moved


@pytest.mark.parametrize("name", ["paper", "paper-passive-first", "paper-passive-middle"])
def test_passive_joints_are_marked_differently(name):
    scenario = load_scenario(name)
    renderer = ArmRenderer(scenario)
    frame = renderer.render(np.asarray(scenario.start), 0.0)
    n = scenario.arm.n_joints
    joints = ArmDynamics(scenario.arm).joint_positions(np.asarray(scenario.start[:n]))
    colours = {i: pixel(frame, renderer, *joints[i]) for i in range(n)}
    for i in range(n):
        expected = "passive_fill" if i in scenario.arm.passive else "active_joint"
        assert colours[i] == COLORS[expected], (i, colours[i])
    assert COLORS["passive_fill"] != COLORS["active_joint"]
    renderer.close()


def test_moving_obstacle_is_drawn_where_it_is():
    env = gym.make(ENV_ID, scenario="moving-obstacle", render_mode="rgb_array")
    env.reset()
    obstacle = env.unwrapped.scenario.obstacles[0]
    renderer_frame0 = env.render()
    renderer = env.unwrapped._renderer
    start = obstacle.center
    assert pixel(renderer_frame0, renderer, *start) == COLORS["obstacle"]

    for _ in range(5):  # 2.5 s: a quarter period of the 0.1 Hz swing, the full 0.12 m
        _, _, terminated, _, info = env.step(1)
        assert not terminated
    frame = env.render()
    dx, dy = obstacle.motion.offset(info["time"])
    assert dx == pytest.approx(0.12)
    assert pixel(frame, renderer, start[0] + dx, start[1] + dy) == COLORS["obstacle"]
    assert pixel(frame, renderer, *start) != COLORS["obstacle"]
    env.close()


def test_polygon_and_segment_obstacles():
    scenario = load_scenario("three-obstacles")
    renderer = ArmRenderer(scenario, size=(400, 400))
    frame = renderer.render(np.asarray(scenario.start), 0.0)
    d_r = scenario.vsdm.danger_distance
    for obstacle in scenario.obstacles:
        if hasattr(obstacle, "vertices"):
            centre = np.mean(obstacle.vertices, axis=0)
            # Beyond the middle of an edge by d_r / 2: inside the grown polygon.
            a, b = np.asarray(obstacle.vertices[0]), np.asarray(obstacle.vertices[1])
            normal = np.array([b[1] - a[1], a[0] - b[0]]) / np.linalg.norm(b - a)
            probe = (a + b) / 2 + normal * d_r / 2  # counter-clockwise: outward normal
        elif hasattr(obstacle, "a"):
            a, b = np.asarray(obstacle.a), np.asarray(obstacle.b)
            centre = (a + b) / 2
            probe = b + (b - a) / np.linalg.norm(b - a) * (obstacle.radius + d_r / 2)
        else:
            continue
        assert pixel(frame, renderer, *centre) == COLORS["obstacle"]
        assert amber(pixel(frame, renderer, *probe))


def test_human_mode_headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode="human")
    env.reset()
    env.step(2)  # renders into the window as a side effect
    assert env.render() is None
    renderer = env.unwrapped._renderer
    assert renderer._window is not None
    env.close()
    assert env.unwrapped._renderer is None
    assert not renderer.pygame.display.get_init()


def test_render_frames_and_gif(tmp_path):
    iio = pytest.importorskip("imageio.v3")
    scenario = load_scenario("paper")
    result = simulate(scenario, [2] * scenario.n_intervals)
    frames = render_frames(scenario, result.states, every=100, size=(160, 120))
    # rows 0, 100, ..., N (the last one always drawn)
    assert len(frames) == len(range(0, len(result.states), 100)) + (
        (len(result.states) - 1) % 100 != 0
    )
    assert all(f.shape == (120, 160, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[-1])

    path = save_animation(frames, tmp_path / "replay.gif", fps=10)
    assert path.exists() and path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    back = iio.imread(path, index=None)
    assert back.shape[0] == len(frames)
    assert back.shape[1:3] == (120, 160)


def test_render_without_mode_warns():
    env = gym.make(ENV_ID)
    env.reset()
    with pytest.warns(UserWarning, match="render"):
        assert env.render() is None
    env.close()


def test_bad_arguments():
    scenario = load_scenario("paper")
    with pytest.raises(ValueError, match="mode"):
        ArmRenderer(scenario, mode="ansi")
    with pytest.raises(ValueError, match="size"):
        ArmRenderer(scenario, size=(0, 100))
    renderer = ArmRenderer(scenario, size=(100, 100))
    with pytest.raises(ValueError, match="shape"):
        renderer.render(np.zeros((3, 5)), 0.0)
    with pytest.raises(ValueError, match="every"):
        render_frames(scenario, np.zeros((3, 6)), every=0)
    with pytest.raises(ValueError, match="frame"):
        save_animation([], "unused.gif", fps=10)


def test_missing_pygame_is_explained(monkeypatch):
    from gymnasium.error import DependencyNotInstalled

    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    monkeypatch.setitem(sys.modules, "pygame.gfxdraw", None)
    with pytest.raises(DependencyNotInstalled, match=r"ua-env\[render\]"):
        ArmRenderer(load_scenario("paper"))


def test_importing_the_module_does_not_import_pygame():
    code = "import sys, ua_env.viz.render; assert 'pygame' not in sys.modules"
    root = Path(ua_env.__file__).resolve().parents[1]  # so the package imports uninstalled
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the fallback is for X11/Wayland")
def test_human_mode_falls_back_to_dummy_video_without_display(monkeypatch):
    for name in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.setenv(name, "placeholder")  # recorded, so the deletion is undone too
        monkeypatch.delenv(name)
    renderer = ArmRenderer(load_scenario("paper"), mode="human", size=(120, 120))
    assert renderer.render(np.zeros(6), 0.0, fps=0) is None
    assert renderer.pygame.display.get_driver() == "dummy"
    renderer.close()
    renderer.close()  # idempotent
