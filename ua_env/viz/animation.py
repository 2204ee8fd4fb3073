"""Animations of whole trajectories: :func:`render_frames` draws a frame every few RK4 steps
with :class:`~ua_env.viz.arm_renderer.ArmRenderer`; :func:`save_animation` writes them as a
looping GIF, atomically (:mod:`ua_env.io.atomic`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from gymnasium.error import DependencyNotInstalled

from ua_env.io.atomic import atomic_write_bytes
from ua_env.io.checks import check_int, check_number
from ua_env.viz.arm_renderer import ArmRenderer

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ua_env.rollouts.simulate import SimulationResult
    from ua_env.scenarios.definition import Scenario

__all__ = ["FPS_RANGE", "check_fps", "render_frames", "save_animation", "status_lines"]

#: The frame rates a GIF can hold: its frame delays are whole hundredths of a second, at
#: least 1 and at most 65,535 (16 bits), so 100 fps at most and one frame in 655 s at least;
#: a rate outside them cannot be written (imageio: "int too big to convert").
FPS_RANGE = (0.01, 100.0)


def check_fps(fps: object) -> float:
    """``fps`` as a float in :data:`FPS_RANGE`, else a ``ValueError`` naming it."""
    return check_number("fps", fps, minimum=FPS_RANGE[0], maximum=FPS_RANGE[1])


def render_frames(
    scenario: Scenario,
    states: np.ndarray,
    *,
    every: int = 5,
    size: tuple[int, int] = (400, 400),
    time_step: float | None = None,
    status: Sequence[str] | None = None,
    on_frame: Callable[[int], object] | None = None,
) -> list[np.ndarray]:
    """Animation frames of a whole trajectory, one every ``every`` RK4 steps.

    Args:
        scenario: the scenario the trajectory belongs to.
        states: the trajectory, shape (N + 1, 2n): row k is the state at ``k * time_step``.
        every: draw rows 0, every, 2 every, ...; the last row is always drawn, so the
            animation ends on the final state.
        size: frame size (width, height) in pixels.
        time_step: seconds between rows; defaults to ``scenario.time_step``.
        status: one line of text per row of ``states`` (say the active PSC and the
            running E, as :func:`status_lines` makes them), drawn under the time.
        on_frame: called after each frame with the number of frames drawn so far (a
            progress display: drawing a long rollout takes a minute).

    Returns:
        A list of uint8 arrays of shape (height, width, 3); each frame shows the tip's path
        up to its row. Feed it to :func:`save_animation`.
    """
    every = check_int("every", every, minimum=1)
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[0] == 0:
        raise ValueError(f"states must have shape (N + 1, 2n), got {states.shape}")
    dt = scenario.time_step if time_step is None else float(time_step)
    if status is not None and len(status) != states.shape[0]:
        raise ValueError(
            f"status must have one line per row of states ({states.shape[0]}), got {len(status)}"
        )
    rows = list(range(0, states.shape[0], every))
    if rows[-1] != states.shape[0] - 1:
        rows.append(states.shape[0] - 1)
    renderer = ArmRenderer(scenario, mode="rgb_array", size=size)
    try:
        frames = []
        for k in rows:
            frame = renderer.render(states[: k + 1], k * dt, status=status[k] if status else "")
            assert frame is not None
            frames.append(frame)
            if on_frame is not None:
                on_frame(len(frames))
        return frames
    finally:
        renderer.close()


def status_lines(result: SimulationResult) -> list[str]:
    """One line per recorded state of a rollout: the PSC that drives the arm from it and the
    energy E spent up to it (:meth:`~ua_env.rollouts.simulate.SimulationResult.running_energy`),
    ``"PSC 2   E = 1.234e+05"``; the last line gives the outcome instead of a PSC."""
    energy = result.running_energy()
    controllers = np.asarray(result.controllers)
    lines = [f"PSC {int(controllers[k])}   E = {energy[k]:.4g}" for k in range(result.steps)]
    lines.append(f"{result.outcome.label}   E = {energy[result.steps]:.4g}")
    return lines


def save_animation(frames: Sequence[np.ndarray], path: str | Path, fps: float = 20) -> Path:
    """Write ``frames`` (uint8, (H, W, 3) each) as a looping GIF at ``fps`` frames per second.

    imageio is imported here (``pip install "ua-env[render]"``). GIF stores frame delays in
    hundredths of a second, so rates above 50 fps are not honoured by most viewers.

    Returns:
        The path written.
    """
    if len(frames) == 0:
        raise ValueError("save_animation needs at least one frame")
    fps = check_fps(fps)
    try:
        import imageio.v3 as iio
    except ImportError as exc:
        raise DependencyNotInstalled(
            'imageio is needed to save animations; install it with pip install "ua-env[render]"'
        ) from exc
    stack = np.stack([np.asarray(f, dtype=np.uint8) for f in frames])
    # The pillow plugin takes the frame duration in milliseconds; loop=0 loops forever.
    data = iio.imwrite("<bytes>", stack, extension=".gif", duration=1000.0 / fps, loop=0)
    return atomic_write_bytes(Path(path), data)
