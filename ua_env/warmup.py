"""Compile every kernel family once, up front, with a line of progress per family.

numba compiles a kernel the first time it is called, and caches the machine code on disk
(see :mod:`ua_env.physics.jit`), so only the first process after an install or an edit of the
package pays for it (up to two minutes a family on a 2-core machine, docs/performance.md,
"Compile time"), on the first ``simulate``, ``simulate_batch``, ``env.step`` or ``make_vec``
call. This module pays it in one place instead, so that a command can say what it is doing
and time only its own work::

    python -m ua_env.warmup                          # every family, one line each
    python -m ua_env.warmup simulate simulate_batch  # only these

or from Python, :func:`compile_kernels`. The full ``setup.sh`` runs it at its end;
``ua-train-ga`` warms only :data:`GA_FAMILIES` before its search starts.

Each family is warmed by calling the public function that uses it on a tiny input, so it
compiles exactly the signatures the real callers need. Whether a family had to compile,
was loaded from the disk cache or was already in memory is read from numba's own counters
of every compiled function in the package, not guessed from the time it took.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

from ua_env.physics import compile_notice

__all__ = [
    "COLD_CACHE_NOTICE",
    "FAMILIES",
    "FamilyReport",
    "GA_FAMILIES",
    "compile_kernels",
    "disk_cache_is_cold",
    "main",
]

#: Printed before the first family when the disk cache is cold (:func:`disk_cache_is_cold`).
COLD_CACHE_NOTICE = f"compiling kernels (first run only, {compile_notice.EXPECTED})..."


def _simulate_paper() -> None:
    from ua_env.rollouts.simulate import simulate

    simulate("paper", [2] * 20)


def _simulate_general_n() -> None:
    from ua_env.rollouts.simulate import model_for, simulate

    _, model = model_for("four-link")
    simulate("four-link", [0] * model.n_intervals)


def _simulate_batch() -> None:
    from ua_env.rollouts.batch import simulate_batch

    simulate_batch("paper", np.array([[2] * 20, [0] * 20]))


def _simulate_batch_general_n() -> None:
    from ua_env.rollouts.batch import simulate_batch
    from ua_env.rollouts.simulate import model_for

    _, model = model_for("four-link")
    simulate_batch("four-link", np.zeros((2, model.n_intervals), dtype=np.int64))


def _simulate_torques() -> None:
    import dataclasses

    from ua_env.rollouts.simulate import model_for
    from ua_env.rollouts.torques import simulate_torques

    scenario, model = model_for("paper")
    simulate_torques(dataclasses.replace(scenario, plant="physical"),
                     np.zeros((model.n_steps, model.m)))  # fmt: skip


def _advance_states() -> None:
    from ua_env.rollouts.batch import advance_states
    from ua_env.rollouts.simulate import model_for

    _, model = model_for("paper")
    advance_states("paper", np.tile(model.start, (2, 1)), 0, [0, 2])


def _env_step() -> None:
    import gymnasium as gym

    import ua_env  # noqa: F401  (registers the ids)

    env = gym.make("UnderactuatedAvoid-v0")
    _, info = env.reset(seed=0)
    env.step(int(np.flatnonzero(info["action_mask"])[0]))
    env.close()


def _torque_env_step() -> None:
    import gymnasium as gym

    import ua_env  # noqa: F401  (registers the ids)

    env = gym.make("UnderactuatedAvoidTorque-v0")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    env.close()


def _torque_vector_env_step() -> None:
    import gymnasium as gym

    import ua_env  # noqa: F401  (registers the ids)

    envs = gym.make_vec("UnderactuatedAvoidTorque-v0", num_envs=2)
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2), dtype=np.float32))
    envs.close()


def _vector_env_step() -> None:
    import gymnasium as gym

    import ua_env  # noqa: F401  (registers the ids)

    # the paper's arm (loops unrolled) and an n-link one: two compiled variants
    for scenario in ("paper", "four-link"):
        envs = gym.make_vec("UnderactuatedAvoid-v0", num_envs=2, scenario=scenario)
        _, info = envs.reset(seed=0)
        envs.step(np.argmax(info["action_mask"], axis=1))
        envs.close()


#: (name, what it covers, the call that compiles it), in the order they are warmed.
FAMILIES: tuple[tuple[str, str, Callable[[], None]], ...] = (
    ("simulate", "one sequence on the paper's arm (n = 3: loops unrolled)", _simulate_paper),
    ("simulate general-n", "one sequence on four-link (n at run time)", _simulate_general_n),
    ("simulate_torques", "one motor-torque sequence on the physical plant", _simulate_torques),
    ("simulate_batch", "many sequences in parallel", _simulate_batch),
    ("batch general-n", "simulate_batch on four-link (n at run time)", _simulate_batch_general_n),
    ("advance_states", "many states one interval on", _advance_states),
    ("env step", "UnderactuatedAvoidEnv.reset / step", _env_step),
    ("torque env step", "UnderactuatedAvoidTorque-v0 reset / step", _torque_env_step),
    ("vector env step", "gym.make_vec: the vector engine", _vector_env_step),
    ("torque vector env", "gym.make_vec of the torque env", _torque_vector_env_step),
)

#: The families ``ua-train-ga`` runs: the batch evaluations and the replay of the best plan.
GA_FAMILIES = ("simulate", "simulate_batch")


@dataclass(frozen=True)
class FamilyReport:
    """What warming one family took: ``status`` is ``"compiled"`` (numba compiled at least
    one function), ``"loaded"`` (everything came from the disk cache) or ``"in memory"``
    (this process had every function already)."""

    name: str
    description: str
    status: str
    seconds: float
    compiled: int
    loaded: int

    def line(self) -> str:
        if self.status == "compiled":
            what = f"compiled in {self.seconds:.1f} s"
        elif self.status == "loaded":
            what = f"loaded from the disk cache in {self.seconds:.1f} s"
        else:
            what = "already in memory (this process)"
        return f"  {self.name:<20}{what}"


def _dispatchers() -> list[Dispatcher]:
    """Every numba-compiled function of the package that is imported so far."""
    found: dict[int, Dispatcher] = {}
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "ua_env" or name.startswith("ua_env.")):
            continue
        for value in vars(module).values():
            if isinstance(value, Dispatcher):
                found[id(value)] = value
    return list(found.values())


def _counts() -> tuple[int, int]:
    """(compilations, disk-cache loads) so far, summed over the package's compiled functions."""
    compiled = loaded = 0
    for dispatcher in _dispatchers():
        stats = dispatcher.stats
        compiled += sum(stats.cache_misses.values())
        loaded += sum(stats.cache_hits.values())
    return compiled, loaded


def _cache_dir() -> Path:
    import ua_env.physics.jit  # noqa: F401  (it chooses the cache folder on import)

    return Path(numba.config.CACHE_DIR)


def disk_cache_is_cold() -> bool:
    """True if numba's disk cache holds no machine code yet for
    :func:`~ua_env.physics.integrator.advance`, the kernel every family is built on (compiling
    it is most of a first run's wait). Loading a scenario compiles a few small kernels of its
    own, so an empty cache folder would be the wrong test."""
    from ua_env.physics.integrator import advance

    function = advance.py_func
    index = f"{function.__module__.rpartition('.')[2]}.{function.__qualname__}-*.nbi"
    return next(Path(advance.stats.cache_path).glob(index), None) is None


def _chosen_families(names: Sequence[str] | None) -> list[tuple[str, str, Callable[[], None]]]:
    if names is None:
        return list(FAMILIES)
    known = [name for name, _, _ in FAMILIES]
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown kernel family {unknown[0]!r}; the families are "
                         f"{', '.join(known)}")  # fmt: skip
    return [family for family in FAMILIES if family[0] in names]


def compile_kernels(
    progress: Callable[[str], object] | None = print,
    *,
    only_compiling: bool = False,
    families: Sequence[str] | None = None,
) -> list[FamilyReport]:
    """Compile (or load from the disk cache) kernel families; report one line each.

    Args:
        progress: called with each line of progress (``None``: silent). The first line is
            :data:`COLD_CACHE_NOTICE` when the disk cache is cold.
        only_compiling: report only the families that had to compile (and the notice),
            so that a command whose cache is warm prints nothing.
        families: the names (of :data:`FAMILIES`) to warm, in :data:`FAMILIES`' order;
            ``None``: all. A command warms only what it runs (``ua-train-ga``:
            :data:`GA_FAMILIES`); the others compile on first use, with the notice of
            :mod:`ua_env.physics.compile_notice`. An unknown name is a ``ValueError``.

    Returns one :class:`FamilyReport` per family warmed, in :data:`FAMILIES`' order.
    """
    chosen = _chosen_families(families)

    def say(line: str) -> None:
        if progress is not None:
            progress(line)
            sys.stdout.flush()  # a line per family as it happens, in a log file too

    if disk_cache_is_cold():
        say(COLD_CACHE_NOTICE)
    reports = []
    for name, description, warm in chosen:
        compiled_before, loaded_before = _counts()
        start = time.perf_counter()
        with compile_notice.silenced():  # this function announces the compilation itself
            warm()
        seconds = time.perf_counter() - start
        compiled_after, loaded_after = _counts()
        compiled = compiled_after - compiled_before
        loaded = loaded_after - loaded_before
        status = "compiled" if compiled else "loaded" if loaded else "in memory"
        report = FamilyReport(name, description, status, seconds, compiled, loaded)
        reports.append(report)
        if status == "compiled" or not only_compiling:
            say(report.line())
    return reports


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ua_env.warmup",
        description="Compile every numba kernel family of ua-env now (cached on disk for "
        "every later process), printing one line per family.",
    )
    parser.add_argument("families", nargs="*", metavar="FAMILY",
                        help="only these families (default: all): "
                        + ", ".join(repr(name) for name, _, _ in FAMILIES))  # fmt: skip
    args = parser.parse_args(argv)
    try:
        _chosen_families(args.families or None)
    except ValueError as exc:
        parser.error(str(exc))
    start = time.perf_counter()
    compile_kernels(print, families=args.families or None)
    folder = _cache_dir()
    if folder.is_relative_to(Path.home()):
        folder = Path("~") / folder.relative_to(Path.home())
    print(f"kernels ready in {time.perf_counter() - start:.1f} s (cache: {folder})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
