"""Several training seeds on random layouts, the model picked on validation layouts only,
held-out figures over seeds as a mean with a 95 % interval (docs/rl.md, "Seeds and model
selection").

    python -m optimizers.cli.ppo_selection --seeds 0,1,2            # 3 x the table's 2.4M steps
    python -m optimizers.cli.ppo_selection --seeds 0,1 --timesteps 20000 --heldout 10
    python -m optimizers.cli.ppo_selection --seeds 0,1,2 --jobs 2   # two seeds at a time
    python -m optimizers.cli.ppo_selection --seeds 0,1,2 --resume   # go on after a stop
    python -m optimizers.cli.ppo_selection --seeds 0,1,2 --rescore  # score finished runs again
    python -m optimizers.cli.ppo_selection --seeds 0,1,2 --set n_envs=32 --set n_steps=32

``--set KEY=VALUE`` (repeatable) overrides a field of the table's
:class:`~optimizers.solvers.ppo.settings.PPOSettings` for every seed, so that a recipe change is one
command; the overrides are checked as the table's values are (an unknown key or a bad value
is a one-line error, exit 2) and recorded in ``summary.json``.

For each seed, :func:`~optimizers.solvers.ppo.training.train` trains on
``UnderactuatedAvoidRandom-v0`` (the compiled vector env, one layout per env row) and keeps
the policy of its best periodic evaluation, which plays the *validation* layouts
(:data:`~optimizers.solvers.ppo.settings.VALIDATION_LAYOUT_SEEDS`); that policy is scored again
on the validation layouts and then, once, on the held-out layouts
(:data:`~ua_env.scenarios.layouts.HELDOUT_LAYOUT_SEEDS_V2`).
The seed whose policy scores best on validation is the one to ship; the held-out layouts
pick nothing. The reported held-out figures are the mean over *all* seeds with a Student-t
95 % interval, so that they describe the training recipe rather than a lucky seed; the
picked seed's own held-out figures are printed too, marked as such.

Writes ``<out>/seed<S>/`` (each run, as ``train()`` writes it), ``<out>/seeds.csv`` (one
row per seed) and ``<out>/summary.json``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import json
import math
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from optimizers.cli.args import (
    OneLineErrorParser,
    check_ppo_overrides,
    output_path,
    positive_int,
    ppo_override,
    process_count,
    thread_count,
)
from optimizers.solvers.ppo.settings import load_hyperparams, validation_layout_seeds
from ua_env.io.atomic import atomic_write_text

__all__ = ["interval95", "main", "select_over_seeds"]

RANDOM_ID = "UnderactuatedAvoidRandom-v0"
_ANY = (-math.inf, math.inf)
#: the figures with a natural range, to which their intervals are clipped
_BOUNDS = {"heldout_success_rate": (0.0, 1.0)}


def interval95(
    values: Sequence[float], bounds: tuple[float, float] = (-math.inf, math.inf)
) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of ``values`` and its two-sided 95 % Student-t
    interval, clipped to ``bounds`` (a rate's 0 .. 1); nan bounds for fewer than two
    values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    mean = float(np.mean(x)) if x.size else math.nan
    if x.size < 2:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(0.975, x.size - 1) * np.std(x, ddof=1) / math.sqrt(x.size))
    return mean, max(mean - half, bounds[0]), min(mean + half, bounds[1])


def _score_seed(run_dir: Path, model, algo: str, validation: Sequence[int],
                heldout: Sequence[int]) -> dict:
    """Validation and held-out figures of one seed's reported policy: ``best_model.pt``,
    the policy of its best periodic evaluation (``model``, the final one, only if the run
    made no evaluation), and the run's length from its ``eval_curve.csv``."""
    from optimizers.solvers.ppo import Policy, evaluate_layouts, load_policy

    best = run_dir / "best_model.pt"
    if best.is_file():
        policy = load_policy(best)
    elif model is not None:
        policy = Policy.from_model(model, algo)
    else:
        raise FileNotFoundError(f"{best} is missing: the run made no evaluation")
    val = evaluate_layouts(policy, validation)
    held = evaluate_layouts(policy, heldout)
    with open(run_dir / "eval_curve.csv", encoding="utf-8") as curve:
        last = list(csv.DictReader(curve))[-1]
    return {
        "policy": "best_model" if best.is_file() else "model",
        "timesteps": int(last["timesteps"]),
        "train_time_s": float(last["wall_time_s"]),
        "validation_mean_score": val["mean_score"],
        "validation_success_rate": val["success_rate"],
        "heldout_success_rate": held["success_rate"],
        "heldout_mean_energy_completed": held["mean_energy_completed"],
        "heldout_mean_score": held["mean_score"],
    }


def _train_and_score(seed, out, settings, algo, total_timesteps, numba_threads, validation,
                     held, resume, rescore=False) -> dict:
    """One seed's run and its figures: a row of ``seeds.csv``. With ``resume``, a run that
    left checkpoints goes on from its latest one; with ``rescore``, the finished run in
    ``out`` is scored again without training."""
    from optimizers.solvers.ppo import train

    run_dir = out / f"seed{seed}"
    model = None
    if not rescore:
        resume = resume and any((run_dir / "checkpoints").glob("*.json"))
        model = train(RANDOM_ID, settings=settings, algo=algo, seed=seed, out=run_dir,
                      total_timesteps=total_timesteps, numba_threads=numba_threads,
                      resume=resume).model  # fmt: skip
    return {"seed": seed, **_score_seed(run_dir, model, algo, validation, held)}


def select_over_seeds(
    seeds: Sequence[int],
    out: Path,
    *,
    total_timesteps: int | None = None,
    heldout: int | None = None,
    algo: str = "maskable",
    numba_threads: int | None = None,
    processes: int = 1,
    resume: bool = False,
    rescore: bool = False,
    overrides: Mapping[str, object] | None = None,
) -> dict:
    """Train every seed, pick one on validation, summarise held-out over seeds; returns the
    summary written to ``summary.json``. ``processes`` > 1 trains that many seeds at once,
    each in a process of its own (the results do not depend on it). ``resume`` continues
    each seed's run from its latest checkpoint, if it left one (a run that was stopped);
    ``rescore`` trains nothing and scores the runs already in ``out``. ``overrides``
    replace fields of the table's settings (``{"n_envs": 32}``; a bad one raises
    ``ValueError`` before any training)."""
    from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

    overrides = dict(overrides or {})
    settings = load_hyperparams(RANDOM_ID, **overrides)
    validation = validation_layout_seeds(settings.n_eval_episodes)
    held = HELDOUT_LAYOUT_SEEDS_V2[: len(HELDOUT_LAYOUT_SEEDS_V2) if heldout is None else heldout]
    jobs = (out, settings, algo, total_timesteps, numba_threads, validation, held, resume,
            rescore)
    if processes <= 1:
        rows = [_train_and_score(seed, *jobs) for seed in seeds]
    else:
        # Seeds are independent runs: one process each (spawned, so numba and torch start
        # fresh), at most ``processes`` at a time; rows come back in the order of ``seeds``.
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=context) as pool:
            rows = list(pool.map(_train_and_score, seeds, *([j] * len(seeds) for j in jobs)))
    picked = min(rows, key=lambda r: r["validation_mean_score"])
    summary = {
        "env_id": RANDOM_ID,
        "seeds": list(seeds),
        "timesteps_per_seed": rows[0]["timesteps"],
        "validation_layouts": list(validation),
        "heldout_layouts": len(held),
        "heldout_set": f"HELDOUT_LAYOUT_SEEDS_V2[:{len(held)}]",
        "overrides": overrides,
        "settings": settings.to_dict(),
        "picked_seed": picked["seed"],
        "picked_by": "lowest mean penalised score on the validation layouts",
        "over_seeds": {
            key: dict(zip(("mean", "low95", "high95"),
                          interval95([r[key] for r in rows], _BOUNDS.get(key, _ANY)),
                          strict=True))
            for key in ("heldout_success_rate", "heldout_mean_energy_completed",
                        "heldout_mean_score", "train_time_s")
        },  # fmt: skip
        "picked": picked,
        "per_seed": rows,
    }
    out.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    lines = [",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in rows]
    atomic_write_text(out / "seeds.csv", "\n".join(lines) + "\n")
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"seeds must be integers like 0,1,2, got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"give distinct non-negative seeds, got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(
        prog="python -m optimizers.cli.ppo_selection", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--seeds", type=_seed_list, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=positive_int, default=None,
                        help="env steps per seed (default: the table's total_timesteps)")
    parser.add_argument("--heldout", type=positive_int, default=None,
                        help="score on the first N held-out layouts (default all 100)")
    parser.add_argument("--algo", choices=("maskable", "ppo"), default="maskable")
    parser.add_argument("--numba-threads", type=thread_count, default=None)
    parser.add_argument("--jobs", type=process_count, default=1,
                        help="seeds trained at once, one process each (default 1)")
    parser.add_argument("--resume", action="store_true",
                        help="continue each seed's run from its latest checkpoint in --out")
    parser.add_argument("--rescore", action="store_true",
                        help="train nothing: score the finished runs in --out again")
    parser.add_argument("--set", type=ppo_override, action="append", default=[],
                        metavar="KEY=VALUE", dest="overrides",
                        help="override a hyperparameter of the table (repeatable)")
    parser.add_argument("--out", type=output_path, default=Path("runs/ppo-random-seeds"))
    args = parser.parse_args(argv)  # fmt: skip
    overrides = dict(args.overrides)
    check_ppo_overrides(parser, [RANDOM_ID], overrides)
    start = time.perf_counter()
    s = select_over_seeds(args.seeds, args.out, total_timesteps=args.timesteps,
                          heldout=args.heldout, algo=args.algo,
                          numba_threads=args.numba_threads, processes=args.jobs,
                          resume=args.resume, rescore=args.rescore,
                          overrides=overrides)  # fmt: skip
    o = s["over_seeds"]

    def fmt(key, scale=1.0, spec=".3g"):
        m, lo, hi = (o[key][k] * scale for k in ("mean", "low95", "high95"))
        return f"{m:{spec}} [95% {lo:{spec}}, {hi:{spec}}]"

    print(f"{len(args.seeds)} seeds x {s['timesteps_per_seed']} steps on {RANDOM_ID}, "
          f"{time.perf_counter() - start:.0f} s in all")
    if overrides:
        print(f"overrides of the table: {overrides}")
    print(f"held-out ({s['heldout_layouts']} layouts), mean over seeds:")
    print(f"    success        {fmt('heldout_success_rate', 100, '.1f')} %")
    print(f"    mean E (compl) {fmt('heldout_mean_energy_completed')}")
    print(f"    mean score     {fmt('heldout_mean_score')}")
    p = s["picked"]
    print(f"picked on validation: seed {p['seed']} (validation mean score "
          f"{p['validation_mean_score']:.4g}); its own held-out success "
          f"{100 * p['heldout_success_rate']:.0f} %, "
          f"mean E {p['heldout_mean_energy_completed']:.4g}")
    print(f"wrote {args.out}/summary.json, seeds.csv")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
