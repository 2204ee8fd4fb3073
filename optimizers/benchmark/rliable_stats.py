"""Suite-wide statistics of a leaderboard, in the manner of Agarwal et al. (NeurIPS 2021).

The per-scenario tables of :mod:`optimizers.benchmark.leaderboard` compare solvers scenario by
scenario; this module says how they compare *across the suite*, with the reporting of
"Deep RL at the Edge of the Statistical Precipice", computed by its library, `rliable`
(``pip install "ua-env[stats]"``):

**Normalised score.** One number per run (solver, scenario, seed) in which higher is
better and 1 is the best known: ``best known E / E`` for a rollout that reached the goal,
0 for any other (a failure, however late, or a completed rollout that missed the goal:
docs/outcomes.md). The best known E of a scenario is the ``best_known_energy`` its suite
file stores (:class:`optimizers.benchmark.suite.SuiteEntry`) when it has one, else the
lowest E of a goal-reaching run among the rows themselves (so the best run of the board
scores 1). A run that beats a stored best known scores above 1. An entry
with no run on a scenario (or for a seed the others ran) scores 0 there, as a failure
would: leaving a hard scenario out never helps, as in the overall ranking.

**Aggregates.** Of one entry's matrix of scores (seeds x scenarios), as ``rliable.metrics``
defines them: the interquartile mean (IQM: the mean of the middle 50 % of all its scores,
``scipy.stats.trim_mean(..., 0.25)``), the median and the mean of the per-scenario mean
scores, and the optimality gap (``1 - mean(min(score, 1))``: how far below the best known,
lower is better), each with a 95 % stratified bootstrap interval
(``rliable.library.get_interval_estimates``, percentile method: the seeds are resampled
within each scenario).

**Performance profiles.** For each threshold tau, the fraction of an entry's runs with a
normalised score above tau (``rliable.library.create_performance_profile``), with its 95 %
bootstrap band.

**Probability of improvement.** P(X > Y): the probability that a run of X scores above a
run of Y on a scenario drawn at random (the Mann-Whitney U statistic per scenario,
averaged; ties count half), for each pair of entries, with its 95 % interval from an
independent stratified bootstrap of both. P(Y > X) = 1 - P(X > Y), so each unordered pair
is computed once.

Two of rliable's functions are given vectorised equivalents, as rliable's API allows
(a ``func`` for the bootstrap, a ``custom_profile_func`` for the profiles):
:func:`probability_of_improvement` computes what ``rliable.metrics.probability_of_improvement``
does (one SciPy Mann-Whitney test per scenario and bootstrap sample, milliseconds each, so
minutes for a board) by comparing all pairs of runs at once, and :func:`score_distribution`
what rliable's default profile function does, for all thresholds at once. The tests check
both against rliable's own on the same scores.

rliable draws its bootstrap samples from NumPy's *global* random state (it ignores its own
``random_state`` argument there), so :func:`suite_statistics` seeds that state with
``seed`` for the duration of the call and puts the caller's state back afterwards: the
same rows give the same intervals, run after run.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.common.run_files import markdown_text
from ua_env.io.checks import check_int
from ua_env.viz.figure_common import save_png

__all__ = [
    "METRICS",
    "SCORE_NOTE",
    "best_known_energies",
    "normalised_score",
    "pool_columns",
    "probability_of_improvement",
    "render_markdown",
    "score_distribution",
    "score_matrices",
    "suite_statistics",
    "write_figures",
]

#: The aggregate metrics, in the order of the tables; the last one is lower-is-better.
METRICS = ("IQM", "median", "mean", "optimality gap")
#: Bootstrap replications. rliable's own default (50 000) takes minutes on a full board.
DEFAULT_REPS = 2_000
#: The most replications: rliable holds replications x entries x scenarios numbers at once.
MAX_REPS = 100_000
DEFAULT_SEED = 0
#: Thresholds of the performance profiles: 0 .. 1 (further if some score is above 1).
PROFILE_POINTS = 101
FIGURES = {
    "intervals": "leaderboard-rliable.png",
    "profiles": "leaderboard-profiles.png",
    "improvement": "leaderboard-improvement.png",
}
MISSING_RLIABLE = 'the suite statistics need rliable: pip install "ua-env[stats]"'


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError:
        raise ImportError(MISSING_RLIABLE) from None
    return library, metrics


# -- scores -------------------------------------------------------------------------------


def best_known_energies(
    rows: Sequence[Mapping[str, Any]],
    scenario_ids: Sequence[str],
    stored: Mapping[str, float | None] | None = None,
) -> dict[str, float | None]:
    """The best known E per scenario: ``stored[id]`` when given, else the lowest E of a row
    of that scenario that reached the goal (None when none did and nothing is stored)."""
    stored = stored or {}
    best: dict[str, float | None] = {}
    for scenario_id in scenario_ids:
        if stored.get(scenario_id) is not None:
            best[scenario_id] = float(stored[scenario_id])
            continue
        energies = [
            r["energy"]
            for r in rows
            if r["scenario"] == scenario_id and r.get("reached_goal")
        ]
        best[scenario_id] = float(min(energies)) if energies else None
    return best


def normalised_score(row: Mapping[str, Any], best_known: float | None) -> float:
    """``best_known / E`` for a row that reached the goal, 0 for any other (see the module
    docstring)."""
    if not row.get("reached_goal") or best_known is None:
        return 0.0
    energy = float(row["energy"])
    if energy <= 0:  # E is an integral of squared torques: 0 only if nothing moved
        return 1.0
    return best_known / energy


def score_matrices(
    rows: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    scenario_ids: Sequence[str],
    best_known: Mapping[str, float | None],
) -> tuple[dict[str, np.ndarray], list[str]]:
    """The (runs x scenarios) matrix of normalised scores of each leaderboard entry.

    ``labels[i]`` is the entry of ``rows[i]`` (a solver name, or a name with its
    configuration, as the leaderboard labels them). The columns are the scenarios of
    ``scenario_ids`` that have a row; the runs of an entry are its seeds (one run for a
    submission, whose seed is None), sorted. A missing (seed, scenario) scores 0.
    Returns the matrices by entry (in ``sorted`` order) and the scenario ids of the columns.
    """
    columns = [s for s in scenario_ids if any(r["scenario"] == s for r in rows)]
    where = {s: j for j, s in enumerate(columns)}
    by_entry: dict[str, list[Mapping[str, Any]]] = {}
    for label, row in zip(labels, rows, strict=True):
        if row["scenario"] in where:
            by_entry.setdefault(label, []).append(row)
    matrices = {}
    for label in sorted(by_entry):
        mine = by_entry[label]
        seeds = sorted({r["seed"] for r in mine}, key=lambda s: (s is None, s or 0))
        matrix = np.zeros((len(seeds), len(columns)))
        for row in mine:
            i, j = seeds.index(row["seed"]), where[row["scenario"]]
            matrix[i, j] = normalised_score(row, best_known[row["scenario"]])
        matrices[label] = matrix
    return matrices, columns


# -- statistics ---------------------------------------------------------------------------


@contextlib.contextmanager
def _global_numpy_seed(seed: int) -> Iterator[None]:
    """Seed NumPy's global random state (which rliable samples from), then restore it."""
    state = np.random.get_state()  # noqa: NPY002 - rliable samples from the global state
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _aggregates(scores: np.ndarray) -> np.ndarray:
    _, metrics = _rliable()
    return np.array(
        [
            metrics.aggregate_iqm(scores),
            metrics.aggregate_median(scores),
            metrics.aggregate_mean(scores),
            metrics.aggregate_optimality_gap(scores),
        ]
    )


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """P(X > Y) averaged over the scenarios (columns): the Mann-Whitney U statistic of each
    column over the number of pairs of runs, ties counting half."""
    x, y = scores_x[:, None, :], scores_y[None, :, :]
    per_scenario = (x > y).mean(axis=(0, 1)) + 0.5 * (x == y).mean(axis=(0, 1))
    return float(per_scenario.mean())


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """For each threshold tau, the fraction of all runs of all scenarios scoring above it."""
    return (np.asarray(scores)[..., None] > np.asarray(taus)).reshape(-1, len(taus)).mean(axis=0)


def _interval(value: float, low: float, high: float) -> dict[str, float]:
    return {"value": float(value), "low": float(low), "high": float(high)}


def suite_statistics(
    matrices: Mapping[str, np.ndarray],
    *,
    reps: int = DEFAULT_REPS,
    seed: int = DEFAULT_SEED,
) -> dict[str, Any]:
    """The rliable summary of ``matrices`` (from :func:`score_matrices`), JSON-ready.

    Keys: ``metrics`` (:data:`METRICS`), ``reps``, ``seed``, ``confidence`` (0.95),
    ``entries`` (by entry: each metric as ``{"value", "low", "high"}``, plus ``runs`` and
    ``scenarios``, the matrix's shape), ``order`` (the entries by IQM, best first),
    ``profiles`` (``taus`` and, by entry, ``fraction``, ``low``, ``high`` lists) and
    ``improvement`` (one ``{"x", "y", "probability", "low", "high"}`` per ordered pair).
    """
    reps = check_int("reps", reps, minimum=1, maximum=MAX_REPS)
    library, _ = _rliable()
    if not matrices:
        raise ValueError("no scores: the suite statistics need at least one entry with a row")
    data = {k: np.asarray(v, dtype=np.float64) for k, v in matrices.items()}
    top = max(1.0, max(float(m.max()) for m in data.values()))
    taus = np.linspace(0.0, top, PROFILE_POINTS)
    with _global_numpy_seed(seed):
        points, intervals = library.get_interval_estimates(
            data, _aggregates, reps=reps, confidence_interval_size=0.95
        )
        profiles, bands = library.create_performance_profile(
            data, taus, custom_profile_func=score_distribution, reps=reps
        )
        pairs = {
            (x, y): (data[x], data[y]) for x, y in itertools.combinations(sorted(data), 2)
        }
        p_points, p_intervals = library.get_interval_estimates(
            {f"{x}\0{y}": v for (x, y), v in pairs.items()},
            probability_of_improvement,
            reps=reps,
            confidence_interval_size=0.95,
        )
    entries = {}
    for key in sorted(data):
        entries[key] = {
            name: _interval(points[key][i], *intervals[key][:, i])
            for i, name in enumerate(METRICS)
        }
        entries[key]["runs"], entries[key]["scenarios"] = data[key].shape
    improvement = []
    for x, y in pairs:
        p = float(p_points[f"{x}\0{y}"])
        low, high = np.asarray(p_intervals[f"{x}\0{y}"], dtype=float).ravel()
        low, high = float(low), float(high)
        improvement.append({"x": x, "y": y, "probability": p, "low": low, "high": high})
        improvement.append(
            {"x": y, "y": x, "probability": 1.0 - p, "low": 1.0 - high, "high": 1.0 - low}
        )
    order = sorted(entries, key=lambda k: (-entries[k]["IQM"]["value"], k))
    improvement.sort(key=lambda r: (order.index(r["x"]), order.index(r["y"])))
    return {
        "metrics": list(METRICS),
        "reps": reps,
        "seed": seed,
        "confidence": 0.95,
        "entries": entries,
        "order": order,
        "profiles": {
            "taus": taus.tolist(),
            **{
                k: {
                    "fraction": np.asarray(profiles[k]).tolist(),
                    "low": np.asarray(bands[k][0]).tolist(),
                    "high": np.asarray(bands[k][1]).tolist(),
                }
                for k in sorted(data)
            },
        },
        "improvement": improvement,
    }


# -- tables and figures -------------------------------------------------------------------


_cell = markdown_text


#: Below this many seeds (runs per scenario) an interval is reported as undefined.
MIN_SEEDS = 3
UNDEFINED = "CI undefined"


def _estimate(interval: Mapping[str, float], runs: int = MIN_SEEDS) -> str:
    if runs < MIN_SEEDS:
        return f"{interval['value']:.3f} ({UNDEFINED})"
    return f"{interval['value']:.3f} [{interval['low']:.3f}, {interval['high']:.3f}]"


def pool_columns(
    matrices: Mapping[str, np.ndarray], columns: Sequence[str], groups: Mapping[str, str]
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Average the columns of the same group (``groups[scenario id]``): the entries of one
    scenario at several uncertainty levels become one column, so that the suite statistics
    count each scenario once. Returns the pooled matrices and the groups of the columns."""
    names = list(dict.fromkeys(groups.get(c, c) for c in columns))
    if len(names) == len(columns):
        return dict(matrices), list(columns)
    index = {n: [j for j, c in enumerate(columns) if groups.get(c, c) == n] for n in names}
    pooled = {k: np.stack([np.asarray(m)[:, index[n]].mean(axis=1) for n in names], axis=1)
              for k, m in matrices.items()}  # fmt: skip
    return pooled, names


#: What a run's normalised score is, as the reports say it.
SCORE_NOTE = (
    "Normalised score per run: best known E / E for a rollout that reached the goal, 0 for a "
    "failure, a miss of the goal or a missing run; 1 is the best known."
)


def render_markdown(stats: Mapping[str, Any], best_known: Mapping[str, float | None]) -> str:
    """The ``## Suite statistics`` section of ``leaderboard.md``: the aggregates table,
    the probability of improvement table and the best known E per scenario."""
    order = stats["order"]
    lines = [
        "## Suite statistics (rliable)",
        "",
        SCORE_NOTE + " Each cell: the estimate and its 95 % stratified bootstrap interval "
        f"({stats['reps']} replications, seed {stats['seed']}). IQM: mean of the middle "
        "50 % of all runs' scores; median and mean: of the per-scenario mean scores; "
        "optimality gap: 1 − mean(min(score, 1)), lower is better.",
        "",
        "| solver | runs × scenarios | " + " | ".join(stats["metrics"]) + " |",
        "|---|---:|" + "---:|" * len(stats["metrics"]),
    ]
    for key in order:
        e = stats["entries"][key]
        cells = " | ".join(_estimate(e[m], e["runs"]) for m in stats["metrics"])
        lines.append(f"| {_cell(key)} | {e['runs']} × {e['scenarios']} | {cells} |")
    lines += [
        "",
        "Probability of improvement P(row > column): that a run of the row's solver scores "
        "above a run of the column's on a random scenario (ties count half), with its 95 % "
        "interval.",
        "",
        "| P(row > column) | " + " | ".join(_cell(k) for k in order) + " |",
        "|---|" + "---:|" * len(order),
    ]
    table = {(r["x"], r["y"]): r for r in stats["improvement"]}
    for x in order:
        cells = []
        for y in order:
            r = table.get((x, y))
            few = min(stats["entries"][x]["runs"], stats["entries"][y]["runs"]) < MIN_SEEDS
            interval = "(undefined)" if few else "[{low:.2f}, {high:.2f}]"
            cells.append("—" if r is None else f"{r['probability']:.2f} "
                         + interval.format(low=r["low"], high=r["high"]))  # fmt: skip
        lines.append(f"| {_cell(x)} | " + " | ".join(cells) + " |")
    lines += ["", "Best known E per scenario (the denominator's numerator):", ""]
    lines += [
        f"- {s}: {'—' if e is None else format(e, '.9g')}" for s, e in best_known.items()
    ]
    return "\n".join(lines) + "\n"


def _figure(figsize: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def save_report_png(figure, path: Path, **savefig) -> Path:
    """:func:`ua_env.viz.figure_common.save_png` at the resolution and background of the
    leaderboard's figures (``savefig`` adds to them)."""
    return save_png(figure, path, **{"dpi": 110, **savefig})


def _colours(keys: Sequence[str]) -> dict[str, Any]:
    import seaborn as sns

    return dict(zip(keys, sns.color_palette("colorblind", n_colors=len(keys)), strict=True))


def _padded(lo: float, hi: float, fraction: float = 0.08, least: float = 0.02):
    """(lo, hi) widened on both sides, so no mark lies on the frame."""
    pad = max(fraction * (hi - lo), least)
    return lo - pad, hi + pad


def write_figures(
    stats: Mapping[str, Any], out: Path, palette: Mapping[str, str] | None = None,
    names: Mapping[str, str] | None = None,
) -> dict[str, Path]:  # fmt: skip
    """The three PNGs of :data:`FIGURES` in ``out``: the aggregates with their intervals,
    the performance profiles (``rliable.plot_utils``) and the probability of improvement.

    ``palette``: the board's colour per entry (:mod:`optimizers.benchmark.palette`);
    without it, seaborn's colour-blind palette in the order of the entries. ``names``: an
    entry's name on the figures where it differs from its key (the leaderboard shortens
    settings' objects, :func:`optimizers.benchmark.leaderboard.sweep_report.figure_labels`,
    so that a long name does not push the axes out). With fewer than :data:`MIN_SEEDS` seeds
    the intervals and bands are not drawn and the figure says so.
    """
    from rliable import plot_utils

    order = stats["order"]
    colours = dict(palette) if palette else _colours(order)
    shown = {k: (names or {}).get(k, k) for k in order}
    few = min(stats["entries"][k]["runs"] for k in order) < MIN_SEEDS
    note = (f"{min(stats['entries'][k]['runs'] for k in order)} seed(s): intervals undefined, "
            "estimates only")  # fmt: skip
    paths = {}

    figure = _figure((3.0 * len(METRICS), 0.5 * len(order) + 1.6))
    for i, name in enumerate(stats["metrics"]):
        ax = figure.add_subplot(1, len(METRICS), i + 1)
        for y, key in enumerate(order):
            e = stats["entries"][key][name]
            if not few:
                ax.barh(y, e["high"] - e["low"], left=e["low"], height=0.6, color=colours[key])
            # a marker, not only a bar: an interval of zero width (all runs equal) shows too
            ax.plot(e["value"], y, marker="|" if not few else "o", ms=16 if not few else 7,
                    mew=2, color="k" if not few else colours[key],
                    markeredgecolor="k")  # fmt: skip
        values = [stats["entries"][k][name][f] for k in order for f in ("low", "high", "value")]
        ax.set_xlim(*_padded(min(values), max(values)))
        ax.set_yticks(range(len(order)), [shown[k] for k in order] if i == 0 else [""] * len(order))
        ax.set_ylim(len(order) - 0.4, -0.6)
        ax.set_title(name)
        ax.grid(True, axis="x", alpha=0.25)
    figure.supxlabel("normalised score (best known E / E; optimality gap: lower is better)"
                     + (f"\n{note}" if few else ""))  # fmt: skip
    paths["intervals"] = save_report_png(figure, out / FIGURES["intervals"])

    figure = _figure((8.0, 4.5))
    ax = figure.add_subplot()
    taus = np.asarray(stats["profiles"]["taus"])
    profiles = {k: np.asarray(stats["profiles"][k]["fraction"]) for k in order}
    bands = None if few else {k: (stats["profiles"][k]["low"], stats["profiles"][k]["high"])
                              for k in order}  # fmt: skip
    plot_utils.plot_performance_profiles(
        profiles, taus, performance_profile_cis=bands, colors=colours, ax=ax,
        xlabel=r"normalised score $\tau$", ylabel=r"fraction of runs with score $> \tau$",
        labelsize="medium", ticklabelsize="medium", legend=False,
    )  # fmt: skip
    ax.set_xlim(*_padded(float(taus[0]), float(taus[-1]), least=0.0))
    ax.set_ylim(-0.04, 1.04)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colours[k], lw=2, label=shown[k]) for k in order]
    figure.legend(handles=handles, loc="outside right center", fontsize="small")
    ax.set_title("Performance profiles" + (f" ({note})" if few else " (95 % bootstrap bands)"))
    paths["profiles"] = save_report_png(figure, out / FIGURES["profiles"])

    forward = [r for r in stats["improvement"] if order.index(r["x"]) < order.index(r["y"])]
    figure = _figure((7.0, 0.45 * max(len(forward), 1) + 1.5))
    ax = figure.add_subplot()
    if forward:
        plot_utils.plot_probability_of_improvement(
            {f"{shown[r['x']]}\0{shown[r['y']]}": r["probability"] for r in forward},
            {f"{shown[r['x']]}\0{shown[r['y']]}": ((r["probability"],) * 2 if few
                                                  else (r["low"], r["high"]))
             for r in forward},
            pair_separator="\0", ax=ax, labelsize="medium", ticklabelsize="small",
            xticks=[0.0, 0.25, 0.5, 0.75, 1.0],
        )  # fmt: skip
        ax.axvline(0.5, color="0.5", lw=0.8, ls="--")
    ax.set_title("Probability of improvement P(X > Y), "
                 + (f"\n{note}" if few else "95 % intervals"))
    # rliable writes its "Algorithm X / Y" labels outside the axes: a tight box keeps them.
    improvement = out / FIGURES["improvement"]
    paths["improvement"] = save_report_png(figure, improvement, bbox_inches="tight")
    return paths

