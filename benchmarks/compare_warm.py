"""Warm speed of this checkout against another commit, in interleaved processes.

    python benchmarks/compare_warm.py --base 6aaff84 [--rounds 19] [--env-rounds 7]
    python benchmarks/compare_warm.py --base-checkout ../other-checkout

Clones ``--base`` into a temporary folder (``git clone --shared``, nothing of this checkout
changes; numba keys its cache by the sources' paths, so a fresh clone compiles its kernels
once, in the discarded first round), or takes an existing checkout of the other commit
(``--base-checkout``, whose kernel cache may be warm already), then runs ``bench_batch.py
--skip-compile`` and ``bench_env.py --steps 2000`` of each side in turn, base first, in
fresh processes with each side's own sources on ``PYTHONPATH`` (and so each side's own
kernel cache, which the first, discarded round fills). Interleaving puts both sides under
the same load, round by round, so the ratios compare like with like on a shared machine; the
spread over the rounds says how far to trust them.

It prints, per figure, the median and the range of each side, the ratio of the medians
(this checkout over the base) and the median of the rounds' paired ratios, and the load
average at the start and at the end. A ratio above 1 means more of the figure here: faster
for a throughput, slower for a time (the table says which). docs/performance.md quotes it.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

#: (name, benchmark, pattern of its output, unit, "higher" or "lower" is better)
FIGURES = (
    ("simulate_batch, 30 000 sequences", "batch",
     r"\(a\) simulate_batch, \d+ random sequences: ([\d.]+) s", "s", "lower"),
    ("vector env, 64 envs", "batch", r"random actions: ([\d,]+) env steps/s", "steps/s", "higher"),
    ("env.step median", "env", r"-v0 env.step median: ([\d.]+) ms", "ms", "lower"),
    ("env.step / Acrobot's", "env", r"ratio ours / Acrobot: +([\d.]+)", "x", "lower"),
)  # fmt: skip

COMMANDS = {
    "batch": ["benchmarks/bench_batch.py", "--skip-compile"],
    "env": ["benchmarks/bench_env.py", "--steps", "2000"],
}


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def run(source: Path, bench: str) -> str:
    """One fresh process of ``bench`` on the sources in ``source``; its standard output."""
    env = dict(os.environ, PYTHONPATH=str(source))
    done = subprocess.run(
        [sys.executable, *COMMANDS[bench]], cwd=source, env=env, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"compare_warm: {bench} failed in {source}: {done.stderr.strip()[-300:]}")
    return done.stdout


def figure(text: str, pattern: str) -> float:
    match = re.search(pattern, text)
    if match is None:
        raise SystemExit(f"compare_warm: no match for {pattern!r} in a benchmark's output")
    return float(match.group(1).replace(",", ""))


def refuse(message: str) -> int:
    print(f"compare_warm: error: {message}", file=sys.stderr)
    return 2


def positive(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 200:
        raise argparse.ArgumentTypeError(f"expected 1 to 200 rounds, got {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--base", help="the commit to compare against (cloned)")
    which.add_argument("--base-checkout", type=Path, help="a checkout of the commit to compare")
    parser.add_argument("--rounds", type=positive, default=19, help="rounds of bench_batch.py")
    parser.add_argument("--env-rounds", type=positive, default=7, help="rounds of bench_env.py")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="compare-warm-") as scratch:
        base = args.base_checkout or Path(scratch) / "base"
        if args.base_checkout is not None:
            if not (base / "ua_env" / "__init__.py").is_file():
                return refuse(f"--base-checkout {str(base)!r} holds no ua_env")
        else:
            cloned = subprocess.run(
                ["git", "clone", "-q", "--shared", "--no-checkout", str(HERE), str(base)],
                capture_output=True, text=True,
            )  # fmt: skip
            checked = (
                cloned.returncode == 0
                and subprocess.run(
                    ["git", "-C", str(base), "checkout", "-q", args.base], capture_output=True
                ).returncode
                == 0
            )
            if not checked:
                return refuse(f"cannot check out --base {args.base!r}")
        start = load_average()
        print(f"load average at the start (1, 5, 15 min): {start}", flush=True)
        sides = {"base": base, "here": HERE}
        for side in sides.values():  # the warm-up round: compiles a side's cache if it must
            for bench in COMMANDS:
                run(side, bench)
        values: dict[tuple[str, str], list[float]] = {}
        for bench, rounds in (("batch", args.rounds), ("env", args.env_rounds)):
            for _ in range(rounds):
                for name, source in sides.items():
                    out = run(source, bench)
                    for label, which, pattern, _unit, _better in FIGURES:
                        if which == bench:
                            values.setdefault((label, name), []).append(figure(out, pattern))
        print(f"load average at the end: {load_average()}")
    print(f"\nthis checkout against {args.base or base}, {args.rounds} rounds of bench_batch.py"
          f" and {args.env_rounds} of bench_env.py, interleaved")  # fmt: skip
    print("| figure | base: median (range) | here: median (range) | here / base, medians "
          "| paired | better |")  # fmt: skip
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for label, _which, _pattern, unit, better in FIGURES:
        b, h = values[(label, "base")], values[(label, "here")]
        paired = statistics.median(x / y for x, y in zip(h, b, strict=True))
        print(
            f"| {label} [{unit}] | {statistics.median(b):.4g} ({min(b):.4g}-{max(b):.4g}) "
            f"| {statistics.median(h):.4g} ({min(h):.4g}-{max(h):.4g}) "
            f"| {statistics.median(h) / statistics.median(b):.3f} | {paired:.3f} | {better} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
