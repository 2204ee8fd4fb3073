"""``ua-replay``: turn a trainer's ``result.json`` back into an animation of the rollout.

The GA trainer writes its best PSC sequence together with the scenario it was found on.
``ua-replay`` re-simulates that sequence with :func:`ua_env.simulate` (the same compiled
code the trainer ran, so the rollout is the same to the last bit), draws it with
:func:`ua_env.viz.render.render_frames` (each frame shows the time, the active PSC and the
energy E spent so far) and writes a looping GIF::

    ua-replay runs/paper/result.json                      # -> runs/paper/replay.gif
    ua-replay result.json --out best.gif --fps 25 --every 4 --size 500

Options:

``--out PATH``
    where to write the GIF; default ``replay.gif`` next to the JSON file.
``--fps FPS``
    frames per second of the animation (default 20). GIF viewers honour at most 50.
``--every K``
    draw every K-th RK4 step (default 5: with h = 0.01 s and 20 fps the animation runs at
    real time); the final state is always drawn.
``--size PX``
    width and height of the square frames in pixels (default 400, at most 4096).
``--progress MODE``
    how the drawing and the writing show on stderr: ``auto`` (default; a bar on a
    terminal, else a line every 10 s), ``bar``, ``lines[:SECONDS]`` or ``none``
    (:mod:`optimizers.common.progress`).

At most 10,000 frames are drawn (raise ``--every`` for a longer rollout), and the frames
must fit in half the memory available: both are checked before any work starts.

What ``result.json`` must hold (other keys are ignored)::

    {
      "scenario": {...},            # the full scenario, as Scenario.to_dict() writes it
      "virtual_force": true,        # VSDM on (true) or the CTM comparison (false)
      "best": {"sequence": [2, 2, 1, ...], ...}   # one PSC index per switching interval
    }

If ``best`` also records ``"score"`` or ``"energy"``, the replay checks that the
re-simulation reproduces them and warns on stderr if it does not (a changed scenario file or
a changed engine).

Exit status: 0 on success; 2 for bad input (missing file, not JSON, a missing or malformed
key, an invalid scenario or sequence), with a one-line message on stderr naming the problem;
also 2 if the output cannot be written (checked before anything is simulated: a directory,
a folder that cannot be written, a symbolic link, the input file itself, or an existing file
that is not a GIF, such as a run's checkpoint) or its write fails; 1 if the
animation cannot be made (pygame or imageio missing).

For use from Python, :func:`replay` does the same and returns the path written;
:func:`optimizers.cli.results.load_result` (also importable from here) reads and checks a result
file: :mod:`optimizers.cli.results` owns the format, writing and reading.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from optimizers.cli.args import add_progress_option, number_in, output_path, positive_int
from optimizers.cli.results import ResultFileError, load_result
from optimizers.common.progress import Progress, ProgressMode
from ua_env.io.checks import check_int
from ua_env.io.memory import ResourceLimitError, check_allocation
from ua_env.io.outdir import OutputError, check_output_file
from ua_env.viz.animation import FPS_RANGE, check_fps

__all__ = ["ReplayError", "load_result", "main", "replay"]

#: A result file cannot be replayed (it cannot be read as a ``result.json``).
ReplayError = ResultFileError

PROG = "ua-replay"
DEFAULT_NAME = "replay.gif"
#: The largest frame side [px], and the most frames, of an animation: a GIF viewer shows
#: neither more, and every frame is held in memory (3 bytes a pixel) before it is written.
MAX_SIZE = 4096
MAX_FRAMES = 10_000


def _check_reproduced(result: Any, best: dict[str, Any]) -> list[str]:
    """Warnings for recorded numbers the re-simulation does not reproduce."""
    warnings = []
    for key in ("score", "energy"):
        recorded = best.get(key)
        if isinstance(recorded, bool) or not isinstance(recorded, int | float):
            continue
        value = getattr(result, key)
        if not math.isclose(value, float(recorded), rel_tol=1e-9, abs_tol=1e-12):
            warnings.append(
                f"re-simulated {key} {value:.10g} differs from the recorded {float(recorded):.10g}"
            )
    return warnings


def replay(
    result_path: str | Path,
    out_path: str | Path | None = None,
    *,
    fps: float = 20.0,
    every: int = 5,
    size: int = 400,
    progress: ProgressMode | str = "none",
) -> Path:
    """Re-simulate the best sequence of ``result_path`` and write it as a GIF.

    Args:
        result_path: a ``result.json`` written by the GA trainer (see the module docstring).
        out_path: the GIF to write; default ``replay.gif`` next to ``result_path``. Missing
            parent folders are created.
        fps: frames per second of the animation.
        every: draw every ``every``-th RK4 step; the final state is always drawn.
        size: width and height of the (square) frames [px].
        progress: how the drawing and the writing show on stderr
            (:class:`~optimizers.common.progress.ProgressMode`; default nothing).

    Returns:
        The path written.

    Raises:
        ReplayError: the result file cannot be replayed (see :func:`load_result`).
        ValueError: ``fps`` is outside :data:`~ua_env.viz.animation.FPS_RANGE`, ``every``
            or ``size`` is not positive, or ``size`` is above :data:`MAX_SIZE`.
        ResourceLimitError: more than :data:`MAX_FRAMES` frames, or frames that would take
            more than half the available memory (a ``ValueError`` too).
        gymnasium.error.DependencyNotInstalled: pygame or imageio is missing.
    """
    path, _result, _frames, _warnings = _replay(result_path, out_path, fps, every, size,
                                                progress)  # fmt: skip
    return path


def _replay(
    result_path: str | Path,
    out_path: str | Path | None,
    fps: float,
    every: int,
    size: int,
    progress: ProgressMode | str,
) -> tuple[Path, Any, int, list[str]]:
    from ua_env.rollouts.simulate import simulate
    from ua_env.viz.render import render_frames, save_animation, status_lines

    check_fps(fps)
    check_int("every", every, minimum=1)
    check_int("size", size, minimum=1, maximum=MAX_SIZE)
    out = Path(result_path).with_name(DEFAULT_NAME) if out_path is None else Path(out_path)
    progress = ProgressMode.parse(progress)
    scenario, sequence, virtual_force, best = load_result(result_path)
    _check_frames(scenario.n_steps, every, size)
    _check_out(Path(result_path), out)  # before the simulation and the drawing
    result = simulate(scenario, sequence, virtual_force=virtual_force)
    total = _frame_count(result.steps, every)  # a failed rollout ends early
    with Progress(progress, "frames", total=total, unit="frame") as drawing:
        frames = render_frames(scenario, result.states, every=every, size=(size, size),
                               status=status_lines(result), on_frame=drawing.update)  # fmt: skip
    with Progress(progress, f"writing {out.name}"):
        save_animation(frames, out, fps=fps)
    return out, result, len(frames), _check_reproduced(result, best)


def _frame_count(n_steps: int, every: int) -> int:
    """The frames :func:`~ua_env.viz.render.render_frames` draws of ``n_steps`` steps."""
    return -(-n_steps // every) + 1  # every K-th state, and the last one


def _check_frames(n_steps: int, every: int, size: int) -> None:
    """Refuse an animation beyond :data:`MAX_FRAMES` or the memory, before any work."""
    frames = _frame_count(n_steps, every)
    if frames > MAX_FRAMES:
        raise ResourceLimitError(
            f"the rollout has {n_steps:,} steps: --every {every} draws {frames:,} frames, at "
            f"most {MAX_FRAMES:,} are allowed; raise --every to {-(-n_steps // (MAX_FRAMES - 1))}"
        )
    check_allocation(f"{frames:,} frames of {size}x{size} px", 3.0 * frames * size * size)


def _check_out(source: Path, out: Path) -> None:
    """The GIF can be written, is not the input, and replaces no file but a GIF (a run's
    checkpoint, say); raises :class:`OutputError`."""
    check_output_file(out, inputs=[source], magic=b"GIF8", kind="a GIF", label="--out")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Re-simulate the best PSC sequence of a GA result.json and write it "
        "as an animated GIF.",
    )
    parser.add_argument("result", metavar="RESULT_JSON", help="result.json written by the GA")
    parser.add_argument(
        "--out",
        type=output_path,
        metavar="PATH",
        default=None,
        help=f"GIF to write (default: {DEFAULT_NAME} next to RESULT_JSON)",
    )
    parser.add_argument(
        "--fps",
        type=number_in(*FPS_RANGE, "a GIF's frame delays are 1 to 65,535 hundredths of a second"),
        default=20.0,
        help=f"frames per second, {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g} (default: 20)",
    )
    parser.add_argument(
        "--every",
        type=positive_int,
        default=5,
        metavar="K",
        help="draw every K-th RK4 step (default: 5)",
    )
    parser.add_argument(
        "--size",
        type=positive_int,
        default=400,
        metavar="PX",
        help=f"frame width and height in pixels (default: 400, at most {MAX_SIZE})",
    )
    add_progress_option(parser)
    return parser


def _fail(message: str, code: int) -> SystemExit:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return SystemExit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``ua-replay`` command. Returns 0; exits with status 2 (bad input) or 1."""
    from gymnasium.error import DependencyNotInstalled

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.size > MAX_SIZE:
        parser.error(f"--size must be at most {MAX_SIZE} px, got {args.size}")
    try:
        out, result, n_frames, warnings = _replay(
            args.result, args.out, args.fps, args.every, args.size, args.progress
        )
    except (ReplayError, ResourceLimitError) as exc:
        raise _fail(str(exc), 2) from None
    except DependencyNotInstalled as exc:
        raise _fail(str(exc), 1) from None
    except OutputError as exc:
        raise _fail(str(exc), 2) from None
    except OSError as exc:
        raise _fail(f"cannot write the animation: {exc.strerror or exc}", 2) from None
    for warning in warnings:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    seconds = n_frames / args.fps
    print(
        f"wrote {out} ({n_frames} frames, {args.size}x{args.size} px, {seconds:.1f} s at "
        f"{args.fps:g} fps): {result.scenario.name}, "
        f"{'VSDM' if result.virtual_force else 'CTM'}, {result.outcome.label}, "
        f"E = {result.energy:.6g}"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
