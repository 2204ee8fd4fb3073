"""``ua-reproduce``: regenerate ``docs/reproduction.md``, the paper's experiment redone.

Runs the paper's GA (population 100, 300 generations) on the paper scenario with the
virtual spring-damper (VSDM) and without it (the paper's CTM comparison), for seeds
0..S-1, and writes a Markdown page with every run, the mean and spread, the paper's reported
numbers beside them, and figures (joint angles and motion diagrams of the best runs).

    ua-reproduce                      # 5 seeds, writes docs/reproduction.md and figures
    ua-reproduce --seeds 10 --out /tmp/repro.md
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from optimizers.cli.args import DefaultsHelpFormatter, check_ga_size, output_path, positive_int
from optimizers.cli.results import PAPER_FINAL_ANGLES, package_versions
from optimizers.cli.run_options import write_errors_exit_2
from optimizers.solvers.ga import PAPER_SETTINGS, GeneticAlgorithm
from ua_env.io.atomic import atomic_write_text
from ua_env.io.outdir import OutputError, check_writable_file, prepare_output_dir
from ua_env.scenarios.scenario import load_scenario

__all__ = ["main"]

METHODS = {"VSDM": True, "CTM": False}  # label -> virtual force on?


def _run(virtual_force: bool, seed: int, population: int, generations: int) -> dict:
    paper = PAPER_SETTINGS | {"population": population, "generations": generations}
    solver = GeneticAlgorithm(**paper)
    start = time.perf_counter()
    result = solver.solve("paper", seed=seed, virtual_force=virtual_force)
    rollout = result.rollout
    return {
        "seed": seed,
        "result": result,
        "angles": rollout.final_angles.copy(),
        "energy": rollout.energy,
        "max_error": rollout.max_angle_error,
        "clearance": rollout.min_clearance,
        "outcome": rollout.outcome.label,
        "evaluations": result.evaluations,
        "wall": time.perf_counter() - start,
    }


def _spread(values) -> str:
    values = list(values)
    mean = statistics.fmean(values)
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{mean:.4g} ± {spread:.2g}"


def _table(runs: list[dict]) -> list[str]:
    lines = [
        "| seed | final angles (rad) | max \\|q − q_d\\| (rad) | E | min clearance (m) "
        "| outcome | evaluations | wall (s) |",
        "| ---: | --- | ---: | ---: | ---: | --- | ---: | ---: |",
    ]
    for r in runs:
        angles = ", ".join(f"{a:.4f}" for a in r["angles"])
        lines.append(
            f"| {r['seed']} | ({angles}) | {r['max_error']:.4f} | {r['energy']:.6g} | "
            f"{r['clearance']:.3g} | {r['outcome']} | {r['evaluations']} | {r['wall']:.1f} |"
        )
    mean_angles = np.mean([r["angles"] for r in runs], axis=0)
    std_angles = np.std([r["angles"] for r in runs], axis=0, ddof=1 if len(runs) > 1 else 0)
    angles = ", ".join(f"{m:.4f} ± {s:.1g}" for m, s in zip(mean_angles, std_angles, strict=True))
    lines.append(
        f"| mean ± sd | ({angles}) | {_spread(r['max_error'] for r in runs)} | "
        f"{_spread(r['energy'] for r in runs)} | {_spread(r['clearance'] for r in runs)} | "
        f"{sum(r['outcome'] == 'completed' for r in runs)}/{len(runs)} completed | "
        f"{_spread(r['evaluations'] for r in runs)} | {_spread(r['wall'] for r in runs)} |"
    )
    return lines


def _figures(runs: dict[str, list[dict]], folder: Path, base: Path) -> dict[str, str]:
    """Figures of each method's best run in ``folder``; paths returned relative to ``base``."""
    from ua_env.viz import plotting

    folder.mkdir(parents=True, exist_ok=True)
    best = {label: min(rs, key=lambda r: r["result"].score)["result"].rollout
            for label, rs in runs.items()}  # fmt: skip
    paths = {}
    for label, rollout in best.items():
        tag = label.lower()
        paths[f"{label} joint angles"] = plotting.plot_joint_angles(
            rollout, folder / f"{tag}_joint_angles.png", title=f"paper scenario, GA, {label}",
            reference={f"paper, {label}": PAPER_FINAL_ANGLES[f"paper, {label}"]},
        )  # fmt: skip
        paths[f"{label} motion"] = plotting.plot_motion_diagram(
            rollout, folder / f"{tag}_motion.png", title=f"paper scenario, GA, {label}"
        )
    paths["comparison"] = plotting.plot_comparison(best, folder / "comparison.png")
    return {k: Path(v).relative_to(base).as_posix() for k, v in paths.items()}


#: Fewer seeds per method than this support no statement about seeds or spread.
MIN_SEEDS = 3
#: Seeds "agree" when the sd of their E is below this fraction of its mean.
AGREE_CV = 0.02


def _last_improvement(run: dict) -> tuple[int, int] | None:
    """(evaluations at the last improvement of the best, evaluations in all) of a run."""
    history = list(getattr(run["result"], "history", None) or [])
    if not history:
        return None
    best, at = history[0][1], history[0][0]
    for evaluations, score in history:
        if score < best:
            best, at = score, evaluations
    return int(at), int(history[-1][0])


def conclusions(vsdm: list[dict], ctm: list[dict], population: int = 100,
                generations: int = 300) -> list[str]:  # fmt: skip
    """The section's bullets, each written from the runs with the numbers that support it;
    a statement the runs are too few for (fewer than :data:`MIN_SEEDS` seeds) is left out,
    and the section says so."""
    n = min(len(vsdm), len(ctm))
    v_err = [r["max_error"] for r in vsdm]
    c_err = [r["max_error"] for r in ctm]
    v_e, c_e = [r["energy"] for r in vsdm], [r["energy"] for r in ctm]
    done_v = sum(r["outcome"] == "completed" for r in vsdm)
    done_c = sum(r["outcome"] == "completed" for r in ctm)
    mean = statistics.fmean
    lines = []
    if n < MIN_SEEDS:
        lines.append(
            f"* **{n} seed(s) per method are too few for conclusions** (at least {MIN_SEEDS} "
            "are needed to say anything about the ranking's robustness, the spread or whether "
            "seeds agree): the tables above are observations. Rerun with `--seeds 5`."
        )
    order = mean(v_err) < mean(c_err)
    lines.append(
        f"* **The ranking {'agrees' if order else 'does not agree'} with the paper's"
        f"{'' if n >= MIN_SEEDS else ' in this run'}.** Mean largest final error "
        f"{mean(v_err):.4f} rad (VSDM, {done_v}/{len(vsdm)} completed) against "
        f"{mean(c_err):.4f} rad (CTM, {done_c}/{len(ctm)} completed); mean E "
        f"{mean(v_e):.4g} against {mean(c_e):.4g}. The paper: 0.042 against 0.191 rad."
    )
    if n >= MIN_SEEDS:
        sd_v, sd_c = statistics.stdev(v_err), statistics.stdev(c_err)
        overlap = (max(v_err) >= min(c_err)) if order else (max(c_err) >= min(v_err))
        lines.append(
            f"  Per seed the final errors {'overlap' if overlap else 'do not overlap'}: "
            f"VSDM {min(v_err):.4f}-{max(v_err):.4f} rad (sd {sd_v:.2g}), CTM "
            f"{min(c_err):.4f}-{max(c_err):.4f} rad (sd {sd_c:.2g})."
        )
    closer = mean(v_err) < 0.042
    lines.append(
        f"* **Our VSDM result is {'closer to' if closer else 'farther from'} the goal than "
        f"the paper's** ({mean(v_err):.4f} rad against 0.042 rad). The paper does not say how "
        "its GA was tuned or what its integrator and inertias were; ours integrates with RK4 "
        "at h = 0.01 s, uses uniform-rod inertias (I = m l²/12, which the paper omits) and "
        "runs the GA with elitism, so its best sequences need not be the paper's. Eq. (21) "
        "weighs the whole trajectory, not the end state, so the optimum may trade a small "
        "final error for a faster approach."
    )
    lines.append(
        f"* **Clearance.** The VSDM rollouts pass within {min(r['clearance'] for r in vsdm):.2g} "
        f"m of the obstacle (CTM: {min(r['clearance'] for r in ctm):.2g} m). With the paper's "
        "constants the virtual force is weak (k_i = 0.3 N/m, at most 0.03 N at the obstacle's "
        "surface). A collision ends a rollout ({doc}`outcomes`), so every completed run is "
        "collision-free."
    )
    if n >= MIN_SEEDS:
        sd_ve, sd_ce = statistics.stdev(v_e), statistics.stdev(c_e)
        wider = sd_ce > sd_ve
        lines.append(
            f"* **CTM's spread is {'wider' if wider else 'not wider'} than VSDM's:** sd of E "
            f"{sd_ce:.3g} (CTM) against {sd_ve:.3g} (VSDM), {done_c} against {done_v} of "
            f"{n} seeds completed."
        )
        cv = sd_ve / mean(v_e) if mean(v_e) else float("inf")
        agree = cv < AGREE_CV
        lines.append(
            f"* **Different seeds {'agree' if agree else 'do not agree'} for VSDM:** E "
            f"{min(v_e):.6g}-{max(v_e):.6g}, sd {100 * cv:.2g} % of the mean "
            f"({'below' if agree else 'above'} the {100 * AGREE_CV:.0f} % we call agreement)."
        )
    stops = [x for x in (_last_improvement(r) for r in vsdm) if x is not None]
    if stops:
        used = mean(total for _, total in stops)
        last = max(at / total for at, total in stops if total)
        lines.append(
            f"* **Evaluations.** The VSDM runs spent {used:.0f} distinct rollouts on average "
            f"of the {population} × {generations} = {population * generations} the GA's "
            "generations could ask for (the memory of evaluated sequences skips repeats, and "
            "with `failed_prefixes` sequences that start with a failed rollout's genes)"
            + (f"; the best last improved after {100 * last:.0f} % of a run's rollouts at "
               "the latest, so the search had settled." if n >= MIN_SEEDS and last < 0.8
               else ".")
        )
    return lines


def render_page(
    runs: dict[str, list[dict]],
    figures: dict[str, str],
    seconds: float,
    population: int = 100,
    generations: int = 300,
) -> str:
    """The Markdown of docs/reproduction.md."""
    paper_vsdm = np.array(PAPER_FINAL_ANGLES["paper, VSDM"])
    paper_ctm = np.array(PAPER_FINAL_ANGLES["paper, CTM"])
    vsdm, ctm = runs["VSDM"], runs["CTM"]
    versions = ", ".join(f"{k} {v}" for k, v in package_versions().items())
    paper_budget = (population, generations) == (100, 300)
    budget_note = "" if paper_budget else "; the paper's: 100 and 300"
    lines = [
        "# Reproducing the paper",
        "",
        "```{note}",
        "This page is generated by `ua-reproduce` (``optimizers/cli/reproduce.py``); rerun it to",
        f"refresh the numbers. Last run: {len(vsdm)} seeds per method, {seconds:.0f} s in all,",
        f"with {versions}.",
        "```",
        "",
        "The experiment of section 5.2: the planar 3R arm with its last joint passive, one",
        "circular obstacle, 20 switching intervals of 0.5 s, and the paper's GA (population",
        f"{population}, {generations} generations{budget_note}) minimising eq. (21).",
        "**VSDM** is the paper's method (virtual",
        "spring-damper on); **CTM** its comparison, the switching computed-torque method of",
        "its ref. 15, run here as the same PSC switching with",
        "the virtual force off, collisions only penalised. The fitness is the penalised",
        "score (see {doc}`outcomes`).",
        "",
        "## The paper's numbers",
        "",
        "| method | final angles (rad) | max \\|q − q_d\\| (rad) |",
        "| --- | --- | ---: |",
        f"| VSDM | ({', '.join(f'{a:.3f}' for a in paper_vsdm)}) | "
        f"{np.max(np.abs(paper_vsdm - 1)):.3f} |",
        f"| CTM | ({', '.join(f'{a:.3f}' for a in paper_ctm)}) | "
        f"{np.max(np.abs(paper_ctm - 1)):.3f} |",
        "",
        "The paper reports no energy, clearance or run time.",
        "",
        "## Ours: VSDM",
        "",
        *_table(vsdm),
        "",
        "## Ours: CTM (no virtual force)",
        "",
        *_table(ctm),
        "",
        "## Where we agree, and where we do not",
        "",
        *conclusions(vsdm, ctm, population, generations),
        "",
        "## Figures",
        "",
    ]
    for label, path in figures.items():
        lines += [f"### {label}", "", f"![{label}]({path})", ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="ua-reproduce",
        description="Regenerate docs/reproduction.md: the paper's GA experiment redone on the "
        "paper scenario with the virtual spring-damper (VSDM) and without it (CTM), one run "
        "per seed and method, with figures.",
        formatter_class=DefaultsHelpFormatter,
    )
    parser.add_argument("--seeds", type=positive_int, default=5, help="seeds 0..S-1 per method")
    parser.add_argument(
        "--pop", type=positive_int, default=100, help="GA population (the paper: 100)"
    )
    parser.add_argument(
        "--gens", type=positive_int, default=300, help="GA generations (the paper: 300)"
    )
    parser.add_argument(
        "--out",
        type=output_path,
        default=Path("docs/reproduction.md"),
        help="the Markdown page to write; its figures go to _static/reproduction/ beside it",
    )
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    check_ga_size(parser, args.pop, args.gens)
    try:  # before any GA runs: an unwritable page or figure folder is found now
        check_writable_file(args.out, label="--out")
        prepare_output_dir(args.out.parent / "_static" / "reproduction", label="--out's figures")
    except OutputError as exc:
        parser.error(str(exc))
    load_scenario("paper")
    with write_errors_exit_2("ua-reproduce", args.out):
        return _reproduce(args)


def _reproduce(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    runs: dict[str, list[dict]] = {}
    for label, virtual_force in METHODS.items():
        runs[label] = []
        for seed in range(args.seeds):
            run = _run(virtual_force, seed, args.pop, args.gens)
            runs[label].append(run)
            print(f"{label} seed {seed}: E = {run['energy']:.6g}, max error "
                  f"{run['max_error']:.4f} rad, {run['outcome']}, {run['wall']:.1f} s")  # fmt: skip
    out: Path = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    figures = _figures(runs, out.parent / "_static" / "reproduction", out.parent)
    atomic_write_text(
        out, render_page(runs, figures, time.perf_counter() - start, args.pop, args.gens)
    )
    print(f"wrote {out} and its figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
