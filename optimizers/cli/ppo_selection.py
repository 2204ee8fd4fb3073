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
row per seed) and ``<out>/summary.json`` (strict JSON: a figure that is not defined, the
interval of a single seed or the mean E of a seed that completed no layout, is ``null``,
with a ``note``). The ``--out`` folder is locked while a selection runs (a second one on it
stops at once), and a fresh selection refuses a folder that holds a finished selection
(``summary.json``) or a finished seed run (``seed<S>/model.json``) unless ``--force``:
``--resume`` continues those runs, ``--rescore`` scores them again. Bad arguments, an
``--out`` that cannot be used, and ``--rescore`` of a folder without finished runs exit
with code 2 and one line.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import io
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
from optimizers.cli.run_options import write_errors_exit_2
from optimizers.common.run_files import write_csv, write_json
from optimizers.solvers.ppo.settings import load_hyperparams, validation_layout_seeds
from ua_env.io.outdir import (
    OutputError,
    lock_output_dir,
    prepare_output_dir,
    refuse_finished_run,
    release_output_dir,
    remove_stale_temps,
)
from ua_env.io.text_input import read_text_file

__all__ = ["SelectionError", "claim_selection_out", "interval95", "main", "select_over_seeds"]

RANDOM_ID = "UnderactuatedAvoidRandom-v0"
_ANY = (-math.inf, math.inf)
#: the figures with a natural range, to which their intervals are clipped
_BOUNDS = {"heldout_success_rate": (0.0, 1.0), "heldout_completion_rate": (0.0, 1.0)}
#: The file a finished selection writes last, and the one a finished seed run leaves.
SUMMARY, SEED_DONE = "summary.json", "model.json"
UNDEFINED_NOTE = ("null: not defined (an interval needs the figure of at least two seeds; "
                  "a mean E needs a completed layout)")  # fmt: skip


class SelectionError(ValueError):
    """A run that ``--rescore`` cannot score, in one line naming the file."""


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
    made no evaluation), and the run's length from its ``eval_curve.csv``. Success is the
    goal reached with no failure, completion no failure; E over the stored plans' is
    :func:`~optimizers.benchmark.layout_scores.summarize_layout_rows`' (the layouts reached).
    The held-out rows go to ``<run>/heldout_rows.csv``."""
    from optimizers.benchmark.layout_scores import summarize_layout_rows
    from optimizers.solvers.ppo import Policy, evaluate_layouts, load_policy

    best = run_dir / "best_model.pt"
    if best.is_file():
        policy = load_policy(best)
    elif model is not None:
        policy = Policy.from_model(model, algo)
    else:
        raise FileNotFoundError(f"{best} is missing: the run made no evaluation")
    timesteps, train_time = _run_length(run_dir)
    val = evaluate_layouts(policy, validation)
    held = evaluate_layouts(policy, heldout)
    stored = summarize_layout_rows(held["rows"], "heldout")
    write_csv(run_dir / "heldout_rows.csv", held["rows"])
    return {
        "policy": "best_model" if best.is_file() else "model",
        "timesteps": timesteps,
        "train_time_s": train_time,
        "validation_mean_score": val["mean_score"],
        "validation_success_rate": val["success_rate"],
        "validation_completion_rate": val["completion_rate"],
        "heldout_success_rate": held["success_rate"],
        "heldout_reached_goal": stored["reached_goal"],
        "heldout_completion_rate": held["completion_rate"],
        "heldout_energy_over_stored": _defined(stored["energy_over_receding"]),
        "heldout_mean_energy_completed": _defined(held["mean_energy_completed"]),
        "heldout_mean_score": held["mean_score"],
    }


def _defined(value: float) -> float | None:
    """``value``, or None where it is not a number (NaN has no place in JSON)."""
    return float(value) if math.isfinite(value) else None


def _run_length(run_dir: Path) -> tuple[int, float]:
    """The env steps and seconds of a run, from the last row of its ``eval_curve.csv``;
    :class:`SelectionError` naming the file if it cannot tell them."""
    path = run_dir / "eval_curve.csv"
    try:
        text = read_text_file(path, what="evaluation curve", error=SelectionError)
    except FileNotFoundError:
        raise SelectionError(f"{path} is missing: {run_dir} holds no finished run") from None
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows:
        raise SelectionError(f"{path} has no evaluation row")
    last = rows[-1]
    try:
        timesteps, seconds = int(last["timesteps"]), float(last["wall_time_s"])
    except (KeyError, TypeError, ValueError):
        raise SelectionError(f"{path}: its last row has no timesteps and wall_time_s") from None
    if timesteps < 0 or not (math.isfinite(seconds) and seconds >= 0):
        raise SelectionError(f"{path}: its last row's timesteps or wall_time_s is negative")
    return timesteps, seconds


def _finished_run(run_dir: Path) -> None:
    """Refuse (:class:`SelectionError`) a seed's run that ``--rescore`` cannot score: no
    loadable ``best_model.pt`` or no evaluation curve."""
    from optimizers.solvers.ppo import PolicyFileError, load_policy

    best = run_dir / "best_model.pt"
    if not best.is_file():
        raise SelectionError(f"{best} is missing: {run_dir} holds no finished run to rescore")
    try:
        load_policy(best)
    except PolicyFileError as exc:
        raise SelectionError(str(exc)) from None
    _run_length(run_dir)


def claim_selection_out(
    out: Path,
    seeds: Sequence[int],
    *,
    resume: bool = False,
    rescore: bool = False,
    force: bool = False,
    label: str = "--out",
) -> None:
    """Before any training: nothing finished lost, then ``out`` made, writable and locked
    for this process (:mod:`ua_env.io.outdir`: a second selection on it stops at once).

    A fresh selection (neither ``resume`` nor ``rescore``) refuses a folder that holds a
    finished selection (``summary.json``) or a finished run of one of ``seeds``
    (``seed<S>/model.json``: training it afresh would clear it) unless ``force``; so does
    ``resume`` for a finished run without a checkpoint; ``rescore`` needs every seed's
    finished run. Raises :class:`~ua_env.io.outdir.OutputError` or
    :class:`SelectionError`, one line each."""
    out = Path(out)
    kept = resume or rescore
    refuse_finished_run(out, resume=kept, force=force, label=label, done=SUMMARY)
    for seed in seeds:
        refuse_finished_run(out / f"seed{seed}", resume=kept, force=force, done=SEED_DONE,
                            label=f"{label}'s run of seed {seed}")  # fmt: skip
    if resume and not rescore:
        for seed in seeds:
            _resumable(out / f"seed{seed}", seed, force)
    if rescore and not out.is_dir():
        raise SelectionError(f"--rescore: {str(out)!r} is not a folder of finished runs")
    prepare_output_dir(out, label=label)
    lock_output_dir(out, label=label)
    remove_stale_temps(out, (SUMMARY, "seeds.csv"))
    if rescore:
        for seed in seeds:
            try:
                _finished_run(out / f"seed{seed}")
            except SelectionError as exc:
                raise SelectionError(f"--rescore: {exc}") from None


def _resumable(run_dir: Path, seed: int, force: bool) -> None:
    """``--resume`` of a seed's finished run that left no checkpoint would train it afresh
    (:func:`~optimizers.solvers.ppo.train` starts over without one), clearing it: refused
    (:class:`SelectionError`) unless ``force``."""
    from optimizers.solvers.ppo import latest_checkpoint

    if force or not (run_dir / SEED_DONE).exists() or latest_checkpoint(run_dir) is not None:
        return
    raise SelectionError(
        f"--resume: the run of seed {seed} in {str(run_dir)!r} is finished and left no "
        "checkpoint to continue from: --rescore scores it again, --force trains it afresh"
    )


def _over_seeds(rows: Sequence[dict], key: str) -> dict:
    """The mean over seeds of the figure ``key`` and its 95 % interval (:func:`interval95`),
    over the seeds where it is defined; null (with a note) where it is not."""
    values = [r[key] for r in rows if r[key] is not None]
    mean, low, high = interval95(values, _BOUNDS.get(key, _ANY))
    entry = {"mean": _defined(mean), "low95": _defined(low), "high95": _defined(high),
             "seeds": len(values)}  # fmt: skip
    if entry["low95"] is None:
        entry["note"] = UNDEFINED_NOTE
    return entry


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
    force: bool = False,
) -> dict:
    """Train every seed, pick one on validation, summarise held-out over seeds; returns the
    summary written to ``summary.json``. ``processes`` > 1 trains that many seeds at once,
    each in a process of its own (the results do not depend on it). ``resume`` continues
    each seed's run from its latest checkpoint, if it left one (a run that was stopped);
    ``rescore`` trains nothing and scores the runs already in ``out``. ``overrides``
    replace fields of the table's settings (``{"n_envs": 32}``; a bad one raises
    ``ValueError`` before any training). ``out`` is claimed first
    (:func:`claim_selection_out`; ``force`` replaces finished runs) and let go at the end."""
    overrides = dict(overrides or {})
    settings = load_hyperparams(RANDOM_ID, **overrides)
    claim_selection_out(out, seeds, resume=resume, rescore=rescore, force=force)
    try:
        return _select(seeds, Path(out), settings, overrides, total_timesteps=total_timesteps,
                       heldout=heldout, algo=algo, numba_threads=numba_threads,
                       processes=processes, resume=resume, rescore=rescore)  # fmt: skip
    finally:
        release_output_dir(out)


def _select(seeds, out: Path, settings, overrides, *, total_timesteps, heldout, algo,
            numba_threads, processes, resume, rescore) -> dict:  # fmt: skip
    from ua_env.rollouts.robustness import wilson_interval
    from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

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
            key: _over_seeds(rows, key)
            for key in ("heldout_success_rate", "heldout_completion_rate",
                        "heldout_energy_over_stored", "heldout_mean_energy_completed",
                        "heldout_mean_score", "train_time_s")
        },  # fmt: skip
        # the seeds' held-out layouts pooled: the reached-goal count and its Wilson interval
        "heldout_pooled_success_wilson95": list(wilson_interval(
            sum(r["heldout_reached_goal"] for r in rows), len(held) * len(rows))),
        "picked": picked,
        "per_seed": rows,
    }
    write_csv(out / "seeds.csv", rows)
    write_json(out / SUMMARY, summary)  # strict: a NaN left anywhere is an error, not JSON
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


def _shown(value: float | None, scale: float, spec: str) -> str:
    """A figure of the summary as printed: ``n/a`` where it is null (not defined)."""
    return "n/a" if value is None else format(value * scale, spec)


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
    parser.add_argument("--force", action="store_true",
                        help="start afresh in an --out that holds a finished selection or "
                        "seed run, replacing them")
    parser.add_argument("--set", type=ppo_override, action="append", default=[],
                        metavar="KEY=VALUE", dest="overrides",
                        help="override a hyperparameter of the table (repeatable)")
    parser.add_argument("--out", type=output_path, default=Path("runs/ppo-random-seeds"))
    args = parser.parse_args(argv)  # fmt: skip
    overrides = dict(args.overrides)
    check_ppo_overrides(parser, [RANDOM_ID], overrides)
    try:  # before any training: the folder, its lock, and what --rescore would score
        claim_selection_out(args.out, args.seeds, resume=args.resume, rescore=args.rescore,
                            force=args.force)  # fmt: skip
    except (OutputError, SelectionError) as exc:
        parser.error(str(exc))
    start = time.perf_counter()
    with write_errors_exit_2(parser.prog, args.out):  # a full disk: one line, exit 2
        s = select_over_seeds(args.seeds, args.out, total_timesteps=args.timesteps,
                              heldout=args.heldout, algo=args.algo,
                              numba_threads=args.numba_threads, processes=args.jobs,
                              resume=args.resume, rescore=args.rescore,
                              overrides=overrides, force=args.force)  # fmt: skip
    o = s["over_seeds"]

    def fmt(key, scale=1.0, spec=".3g"):
        m, lo, hi = (_shown(o[key][k], scale, spec) for k in ("mean", "low95", "high95"))
        return f"{m} [95% {lo}, {hi}]"

    print(f"{len(args.seeds)} seeds x {s['timesteps_per_seed']} steps on {RANDOM_ID}, "
          f"{time.perf_counter() - start:.0f} s in all")
    if overrides:
        print(f"overrides of the table: {overrides}")
    print(f"held-out ({s['heldout_layouts']} layouts), mean over seeds:")
    print(f"    success (goal) {fmt('heldout_success_rate', 100, '.1f')} %")
    print(f"    completed      {fmt('heldout_completion_rate', 100, '.1f')} %")
    print(f"    E / stored     {fmt('heldout_energy_over_stored', 1.0, '.4g')} (layouts reached)")
    print(f"    mean E (compl) {fmt('heldout_mean_energy_completed')}")
    print(f"    mean score     {fmt('heldout_mean_score')}")
    p = s["picked"]
    print(f"picked on validation: seed {p['seed']} (validation mean score "
          f"{p['validation_mean_score']:.4g}); its own held-out success "
          f"{100 * p['heldout_success_rate']:.0f} %, "
          f"mean E {_shown(p['heldout_mean_energy_completed'], 1.0, '.4g')}")
    print(f"wrote {args.out}/summary.json, seeds.csv")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
