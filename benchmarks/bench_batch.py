"""Throughput of the batch engine and the native vector env on the paper scenario.

(a) 30,000 random PSC sequences (the paper's whole GA budget, 100 x 300) through
    ``simulate_batch``: wall time, rollouts/s, and the ratio against a plain Python loop over
    ``env.step`` timed on a subset in the same run. The first-call (compile) time is measured
    separately in fresh processes: once with an empty numba cache, once with it warm.
(b) The vector env with 64 sub-envs and random actions: env steps (switching intervals)/s.
    And the thread policy's own cost per call: ``parallel_rows`` around an empty body.
(c) Peak resident memory of a fresh process that runs (a) without trajectories.

    python benchmarks/bench_batch.py [--rollouts 30000] [--skip-compile] [--background-load]

``--background-load`` then measures (a) and (b) again, quiet and loaded in turn, in the
same run: for each loaded measurement it starts its own busy process (one Python loop
spinning on one core, which ends by itself after at most ``--load-seconds`` and is killed
when the measurement is done, also on an error), and it prints the quiet and loaded figures
side by side with their ratio (the median over rounds of each round's loaded figure against
its quiet one) and the load average (docs/performance.md, "Threads under
load"). The busy process counts its loop turns: their rate during loaded (a), against its
rate alone (measured each round), is the share of its core it kept, and says how much of
the machine (a) had; and during loaded (a) a thread of the benchmark samples (Linux's /proc)
which core each of our running threads is on, and counts how often two of them share one.
The busy process is pinned to the last core, or with ``--unpinned-load`` runs wherever the
scheduler puts it. (b) is measured in each thread mode of :mod:`ua_env.physics.threads` (adaptive,
the default; all threads; one thread), and, in subprocesses, with the default again, with
the setting ua-env had before that policy (libgomp's spinning waits, all threads: the
baseline of the quiet figure, compared with the default measured the same way, round by
round) and with passive waits (``OMP_WAIT_POLICY=PASSIVE``) under the adaptive choice;
``--spin-counts 30000,...`` adds the adaptive choice at other ``GOMP_SPINCOUNT`` values.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import resource
import subprocess
import sys
import tempfile
import textwrap
import threading
import time

import gymnasium as gym
import numba
import numpy as np

import ua_env
from ua_env.physics.threads import parallel_rows, set_thread_mode

FIRST_CALL = textwrap.dedent(
    """
    import time, numpy as np
    start = time.perf_counter()
    import ua_env
    ua_env.simulate_batch("paper", np.full((2, 20), 2))
    print(time.perf_counter() - start)
    """
)

PEAK_MEMORY = textwrap.dedent(
    """
    import resource, sys, numpy as np, ua_env
    seqs = np.random.default_rng(0).integers(0, 3, size=(int(sys.argv[1]), 20))
    ua_env.simulate_batch("paper", seqs)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    """
)


def run_python(code: str, *args: str, env: dict | None = None) -> float:
    out = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, env=env
    )
    return float(out.stdout.strip().splitlines()[-1])


def loop_over_env_step(sequences: np.ndarray) -> float:
    """Seconds for a plain loop over env.step playing ``sequences``."""
    env = gym.make("UnderactuatedAvoid-v0").unwrapped
    start = time.perf_counter()
    for seq in sequences:
        env.reset()
        for action in seq:
            if env.step(int(action))[2]:
                break
    return time.perf_counter() - start


# One core kept busy for at most argv[1] seconds: the stand-in for another program, pinned to
# the last core (argv[2] "pinned") or wherever the scheduler puts it ("unpinned"). It counts
# its loop turns and, when told to stop (SIGTERM), prints how many it made per second.
BUSY_CORE = textwrap.dedent(
    """
    import os, signal, sys, time
    if sys.argv[2] == "pinned" and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    turns, began = 0, time.perf_counter()
    def report(*_):
        print(turns / (time.perf_counter() - began), flush=True)
        sys.exit(0)
    signal.signal(signal.SIGTERM, report)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        turns += 1
    """
)


@dataclasses.dataclass
class BusyCore:
    """What :func:`busy_core` measured: the busy process's loop turns per second while it
    ran (None if it could not say)."""

    rate: float | None = None


@contextlib.contextmanager
def busy_core(seconds: float, pinned: bool = True):
    """Run the body while a process of our own spins on one core (for at most ``seconds``;
    ``pinned`` to the last core, else wherever the scheduler puts it); yields a
    :class:`BusyCore` whose ``rate`` is set when the body is done."""
    where = "pinned" if pinned else "unpinned"
    spinner = subprocess.Popen(
        [sys.executable, "-c", BUSY_CORE, str(seconds), where], stdout=subprocess.PIPE, text=True
    )
    measured = BusyCore()
    try:
        time.sleep(0.5)  # let it start spinning before we measure
        if spinner.poll() is not None:
            raise RuntimeError(f"the background load exited early (code {spinner.returncode})")
        yield measured
    finally:
        spinner.terminate()
        try:
            out, _ = spinner.communicate(timeout=5)
            measured.rate = float(out.strip().splitlines()[-1])
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            spinner.kill()
            spinner.wait()


@dataclasses.dataclass
class Placement:
    """What :func:`thread_placement` saw: samples in which two or more of this process's
    threads were running, and how many of those had two of them on one core."""

    running: int = 0
    stacked: int = 0


@contextlib.contextmanager
def thread_placement(interval: float = 0.02):
    """Sample, every ``interval`` seconds while the body runs, which core each running
    thread of this process is on (Linux's /proc; elsewhere nothing is counted): the
    scheduler's placement of our threads beside the busy process."""
    seen, stop = Placement(), threading.Event()

    def sample() -> None:
        own, tasks = threading.get_native_id(), f"/proc/{os.getpid()}/task"
        while not stop.wait(interval):
            cores = []
            for tid in os.listdir(tasks):
                try:
                    with open(f"{tasks}/{tid}/stat") as handle:
                        fields = handle.read().rsplit(")", 1)[1].split()
                except OSError:  # the thread ended meanwhile
                    continue
                if int(tid) != own and fields[0] == "R":  # fields[36]: the core it last ran on
                    cores.append(int(fields[36]))
            if len(cores) >= 2:
                seen.running += 1
                seen.stacked += len(set(cores)) < len(cores)

    if not os.path.isdir("/proc/self/task"):
        yield seen
        return
    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    try:
        yield seen
    finally:
        stop.set()
        thread.join()


def busy_rate_alone(pinned: bool, seconds: float = 1.5) -> float | None:
    """The busy process's loop rate with nothing of ours running beside it."""
    with busy_core(seconds + 10, pinned) as alone:
        time.sleep(seconds)
    return alone.rate


def time_simulate_batch(sequences: np.ndarray) -> float:
    """Seconds of wall time for one ``simulate_batch`` call over ``sequences``."""
    start = time.perf_counter()
    ua_env.simulate_batch("paper", sequences)
    return time.perf_counter() - start


def vector_env_rate(venv, actions: np.ndarray) -> float:
    """Env steps/s of ``venv`` playing the rows of ``actions`` (after 20 warm-up steps)."""
    for a in actions[:20]:
        venv.step(a)
    start = time.perf_counter()
    for a in actions:
        venv.step(a)
    return actions.size / (time.perf_counter() - start)


# (b) in a process of its own, for a setting that must be made before numba loads.
VECTOR_RATE = textwrap.dedent(
    """
    import sys, numpy as np, gymnasium as gym, ua_env
    sys.path.insert(0, sys.argv[2])
    from bench_batch import vector_env_rate
    venv = gym.make_vec("UnderactuatedAvoid-v0", num_envs=64)
    venv.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 3, size=(int(sys.argv[1]), 64))
    vector_env_rate(venv, actions)  # load the kernels, let the thread choice settle
    print(vector_env_rate(venv, actions))
    """
)
#: libgomp's own default, which ua-env used before docs/performance.md's thread policy:
#: idle threads spin ~300,000 times (a few ms) before they sleep; all threads on every call.
SPINNING_BASELINE = {"GOMP_SPINCOUNT": "300000", "UA_ENV_THREADS": "parallel"}
#: The default measured as the old setting is: in a fresh process of its own.
DEFAULT_OWN_PROCESS = {"UA_ENV_THREADS": "adaptive"}
#: The rows of (b): (label, thread mode in this process, or the environment of a
#: subprocess for a setting that must be made before numba loads).
VECTOR_SETTINGS = (
    ("(b) vector env steps/s, adaptive (default)", "adaptive"),
    ("    all threads every call", "parallel"),
    ("    one thread", "serial"),
    ("    adaptive, in a process of its own", DEFAULT_OWN_PROCESS),
    ("    spinning waits, all threads (old)", SPINNING_BASELINE),
    ("    passive waits, adaptive", {"OMP_WAIT_POLICY": "PASSIVE", "UA_ENV_THREADS": "adaptive"}),
)


def bookkeeping_per_call(mode: str, calls: int = 5_000) -> float:
    """Microseconds that ``parallel_rows`` of 64 rows costs around an empty body in
    ``mode``: what the thread policy adds to every vector step."""
    previous = set_thread_mode(mode)
    try:
        for _ in range(100):
            with parallel_rows(64, "bookkeeping"):
                pass
        start = time.perf_counter()
        for _ in range(calls):
            with parallel_rows(64, "bookkeeping"):
                pass
        return (time.perf_counter() - start) / calls * 1e6
    finally:
        set_thread_mode(previous)


def spinning_settings(spin_counts: list[int]) -> tuple:
    """Extra rows of (b): the adaptive mode with libgomp spinning ``n`` times before it
    sleeps (``GOMP_SPINCOUNT``, which overrides ``OMP_WAIT_POLICY``), one per ``n``."""
    return tuple(
        (
            f"    adaptive, spin count {n:,}",
            {"GOMP_SPINCOUNT": str(n), "UA_ENV_THREADS": "adaptive"},
        )
        for n in spin_counts
    )


def vector_rates(venv, actions: np.ndarray, settings) -> list[float]:
    """(b) in every setting of ``settings``, in that order."""
    rates = []
    for _, mode in settings:
        if isinstance(mode, dict):
            env = dict(os.environ, **mode)
            here = os.path.dirname(os.path.abspath(__file__))
            rates.append(run_python(VECTOR_RATE, str(len(actions)), here, env=env))
            continue
        previous = set_thread_mode(mode)
        try:
            vector_env_rate(venv, actions[:100])  # let the adaptive choice settle
            rates.append(vector_env_rate(venv, actions))
        finally:
            set_thread_mode(previous)
    return rates


def compare_under_load(
    sequences, venv, actions, rounds: int, load_seconds: float, settings=VECTOR_SETTINGS,
    pinned: bool = True,
) -> None:  # fmt: skip
    """(a) and (b) quiet and with one busy core (``pinned`` to the last core, or not),
    alternating, printed side by side; and the share of its core the busy process kept
    during (a)."""
    rows = [("(a) simulate_batch wall [s]", "{:.2f}")]
    rows += [(label, "{:,.0f}") for label, _ in settings]
    figures = {"quiet": [[] for _ in rows], "loaded": [[] for _ in rows]}
    loads = {"quiet": [], "loaded": []}
    shares, placements = [], []
    for _ in range(rounds):
        alone = busy_rate_alone(pinned)
        quiet_took = 0.0
        for setting in ("quiet", "loaded"):
            # bounded: three times the quiet phase (a slowed-down loaded phase) plus a margin
            bound = min(load_seconds, 3 * quiet_took + 30)
            began = time.perf_counter()
            if setting == "loaded":
                with busy_core(bound, pinned) as during_a, thread_placement() as placement:
                    values = [time_simulate_batch(sequences)]
                placements.append(placement)
                if alone and during_a.rate:
                    shares.append(during_a.rate / alone)
                with busy_core(bound, pinned):
                    values += vector_rates(venv, actions, settings)
                    loads[setting].append(os.getloadavg()[0])
            else:
                values = [time_simulate_batch(sequences), *vector_rates(venv, actions, settings)]
                loads[setting].append(os.getloadavg()[0])
            for column, value in zip(figures[setting], values, strict=True):
                column.append(value)
            quiet_took = time.perf_counter() - began
    where = "pinned to the last core" if pinned else "unpinned"
    print(f"background load: one busy core ({where}), {rounds} alternating rounds "
          "(median; range)")  # fmt: skip
    print(f"    {'':42} {'quiet':>24} {'loaded':>24} {'loaded/quiet':>18}")
    for i, (label, fmt) in enumerate(rows):
        cells = []
        for setting in ("quiet", "loaded"):
            values = figures[setting][i]
            cells.append(f"{fmt.format(np.median(values))} ({fmt.format(min(values))}-"
                         f"{fmt.format(max(values))})")  # fmt: skip
        # Each round's loaded figure against its own quiet one, taken just before: the
        # host's drift between rounds cancels.
        ratios = [b / a for a, b in zip(figures["quiet"][i], figures["loaded"][i], strict=True)]
        cells.append(f"{np.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f})")
        print(f"    {label:42} {cells[0]:>24} {cells[1]:>24} {cells[2]:>18}")
    # Like against like: both in fresh processes, one right after the other in each round,
    # so that the host's drift between rounds (here up to 1.5x) cancels in the ratio.
    modes = [mode for _, mode in settings]
    own, old = (1 + modes.index(mode) for mode in (DEFAULT_OWN_PROCESS, SPINNING_BASELINE))
    paired = [a / b for a, b in zip(figures["quiet"][own], figures["quiet"][old], strict=True)]
    print(f"    quiet, adaptive against the old spinning setting, each in its own process: "
          f"{np.median(paired):.2f}x (median of the rounds; {min(paired):.2f}-"
          f"{max(paired):.2f})")  # fmt: skip
    if shares:
        threads, cores = numba.get_num_threads(), len(os.sched_getaffinity(0))
        share = float(np.median(shares))
        # A fair scheduler gives each of the threads + 1 busy threads cores / (threads + 1)
        # of a core, or a whole core when there are enough.
        per_thread = min(1.0, cores / (threads + 1))
        fair = min(threads, cores) / (threads * per_thread)
        print(f"    (a): the busy process kept {share:.2f} of its core (median; "
              f"{min(shares):.2f}-{max(shares):.2f}), so (a) had {cores - share:.2f} of "
              f"{cores} cores, {cores / (cores - share):.2f}x its quiet time; a fair share "
              f"({per_thread:.2f} core per thread) gives {fair:.2f}x")  # fmt: skip
    running = sum(p.running for p in placements)
    if running:
        stacked = sum(p.stacked for p in placements) / running
        each = [p.stacked / p.running for p in placements if p.running]
        print(f"    (a): two of our threads on one core in {stacked:.0%} of the {running} "
              f"samples in which two ran (rounds {min(each):.0%}-{max(each):.0%})")  # fmt: skip
    print("    1-min load average during: quiet {:.2f}, loaded {:.2f}".format(
        np.mean(loads["quiet"]), np.mean(loads["loaded"])))  # fmt: skip
    print("    targets: (a) loaded <= 1.5x quiet; (b) adaptive loaded >= 0.6x quiet, and quiet"
          " >= 0.9x the old setting's")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=30_000)
    parser.add_argument("--subset", type=int, default=1_000, help="rollouts for the env loop")
    parser.add_argument("--skip-compile", action="store_true", help="skip the cold-cache run")
    parser.add_argument(
        "--background-load",
        action="store_true",
        help="also measure (a) and (b) quiet and with one busy core, alternating",
    )
    parser.add_argument("--rounds", type=int, default=3, help="quiet/loaded rounds")
    parser.add_argument(
        "--spin-counts",
        default="",
        help="comma-separated GOMP_SPINCOUNT values: (b) also in the adaptive mode with each",
    )
    parser.add_argument(
        "--unpinned-load",
        action="store_true",
        help="let the busy process run on any core (default: pinned to the last one)",
    )
    parser.add_argument(
        "--load-seconds",
        type=float,
        default=120.0,
        help="cap on a background load's life [s] (it is killed when its phase ends)",
    )
    args = parser.parse_args()

    print(f"numba threads: {numba.get_num_threads()}")
    # The machine may be shared: say how busy it was, the numbers depend on it.
    print("load average (1, 5, 15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if not args.skip_compile:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            cold = run_python(FIRST_CALL, env=env)
            warm = run_python(FIRST_CALL, env=env)
        print(f"first call, empty numba cache (compile): {cold:.1f} s")
        print(f"first call, warm numba cache (load):     {warm:.1f} s")

    rng = np.random.default_rng(0)
    sequences = rng.integers(0, 3, size=(args.rollouts, 20))
    ua_env.simulate_batch("paper", sequences[:4])  # load the kernels
    start = time.perf_counter()
    result = ua_env.simulate_batch("paper", sequences)
    wall = time.perf_counter() - start
    subset = sequences[: args.subset]
    loop = loop_over_env_step(subset)
    start = time.perf_counter()
    ua_env.simulate_batch("paper", subset)
    batch_subset = time.perf_counter() - start
    print(f"(a) simulate_batch, {args.rollouts} random sequences: {wall:.2f} s wall, "
          f"{args.rollouts / wall:,.0f} rollouts/s (target <= 6 s for 30,000)")  # fmt: skip
    print(f"    outcomes: {result.outcome_counts()}")
    print(f"    loop over env.step on {args.subset}: {loop:.2f} s; simulate_batch on the same: "
          f"{batch_subset:.3f} s; ratio {loop / batch_subset:.1f}x")  # fmt: skip

    venv = gym.make_vec("UnderactuatedAvoid-v0", num_envs=64)
    venv.reset(seed=0)
    actions = rng.integers(0, 3, size=(1000, 64))
    rate = vector_env_rate(venv, actions)
    print(f"(b) vector env, 64 envs, random actions: {rate:,.0f} env steps/s (target >= 50,000)")
    costs = {mode: bookkeeping_per_call(mode) for mode in ("adaptive", "parallel")}
    print(
        f"    the thread policy's bookkeeping per call: {costs['adaptive']:.1f} us adaptive, "
        f"{costs['parallel']:.1f} us all threads (of a step of {1e6 * 64 / rate:,.0f} us)"
    )
    print(f"    load average at the end: {os.getloadavg()[0]:.2f}")
    if args.background_load:
        spins = [int(n) for n in args.spin_counts.split(",") if n.strip()]
        settings = VECTOR_SETTINGS + spinning_settings(spins)
        compare_under_load(sequences, venv, actions, args.rounds, args.load_seconds, settings,
                           pinned=not args.unpinned_load)  # fmt: skip

    peak = run_python(PEAK_MEMORY, str(args.rollouts))
    print(f"(c) peak RSS of a fresh process running (a): {peak:.0f} MiB (target <= 1024 MiB)")
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"    (this benchmark process, with gymnasium and the env loop: {own:.0f} MiB)")


if __name__ == "__main__":
    main()
