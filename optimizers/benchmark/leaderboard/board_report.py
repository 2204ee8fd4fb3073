"""The leaderboard's report beyond its tables: statistics, curves, figures and a web page.

:func:`write_board_report` is what ``ua-leaderboard`` calls after every run, with the
suite's rows of ``results.jsonl`` and what :mod:`optimizers.benchmark.leaderboard` computed from
them (aggregates, ranking, metadata). It

1. takes the best known E of every scenario (the suite file's ``best_known_energy``, else
   the board's best; :func:`optimizers.benchmark.rliable_stats.best_known_energies`);
2. computes the suite statistics of :mod:`optimizers.benchmark.rliable_stats` and writes their
   figures (``leaderboard-rliable.png``, ``leaderboard-profiles.png``,
   ``leaderboard-improvement.png``);
3. computes the anytime curves of :mod:`optimizers.benchmark.anytime` and writes their figures
   (``anytime-evaluations.png``, ``anytime-time.png``);
4. draws the motion diagram of the best sequence of each scenario and writes
   ``leaderboard.html`` (:mod:`optimizers.benchmark.leaderboard.web_report`) with all of the above
   embedded;

and returns the data for ``leaderboard.json`` (keys ``best_known_energy``, ``rliable``,
``anytime``) and the section for ``leaderboard.md``. Without rliable (the ``stats`` extra)
the statistics are left out and the section says how to get them; without matplotlib
there are no figures.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from optimizers.benchmark import anytime, rliable_stats
from optimizers.benchmark.leaderboard import web_report
from optimizers.benchmark.leaderboard.stats import (
    ranking_details,
    scenario_groups,
    summary_sentence,
)
from optimizers.benchmark.leaderboard.sweep_report import figure_labels, sweep_sentence
from optimizers.benchmark.palette import board_palette

__all__ = ["REGENERATE", "write_board_report"]

#: What the figures' captions say regenerates them.
REGENERATE = "regenerate: ua-leaderboard --out DIR (with the same options; no job is rerun)"


def write_board_report(
    rows: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    suite: Any,
    out: Path,
    *,
    aggregates: Sequence[Mapping[str, Any]],
    ranking: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
    reps: int = rliable_stats.DEFAULT_REPS,
    seed: int = rliable_stats.DEFAULT_SEED,
    robust: Mapping[str, Any] | None = None,
    sweep: Mapping[str, Any] | None = None,
    palette: Mapping[str, str] | None = None,
    links: Mapping[str, str] | None = None,
) -> tuple[dict[str, Any], str]:
    """Write the figures and ``leaderboard.html`` in ``out``; return (JSON part, Markdown).

    ``rows`` are the suite's rows (``labels[i]`` the leaderboard entry of ``rows[i]``) and
    ``suite`` the :class:`~optimizers.benchmark.suite.Suite` they belong to. ``robust``: the
    robustness track's summary and figure file name in ``out``
    (:mod:`optimizers.benchmark.leaderboard.robust_report`), shown on the page; ``sweep``:
    the sweep track's figures (``{"figures": {entry: [PNG paths]}}``,
    :mod:`optimizers.benchmark.leaderboard.sweep_report`), shown with its table.
    ``palette``: the board's colour per entry (:func:`optimizers.benchmark.palette.
    board_palette` of the labels if not given), used by every figure. ``links``: the data
    files beside the page, by label. Adds :func:`~optimizers.benchmark.leaderboard.stats.
    ranking_details` to the ``ranking`` rows (in place); the JSON part has ``palette``,
    ``summary`` (the sentence), ``pooling`` and the statistics.

    On a robustness suite the suite statistics pool the entries of one scenario and plant
    at several uncertainty levels into one column (their mean normalised score per seed,
    :func:`~optimizers.benchmark.rliable_stats.pool_columns`), so that a scenario on two
    levels is not counted twice.
    """
    palette = dict(palette) if palette else board_palette(labels)
    groups = scenario_groups(suite)
    pooled = len(set(groups.values())) < len(groups)
    stored = {e.id: e.best_known_energy for e in suite.entries}
    best_known = rliable_stats.best_known_energies(rows, suite.ids(), stored)
    best_known = {s: e for s, e in best_known.items() if any(r["scenario"] == s for r in rows)}
    have_plots = importlib.util.find_spec("matplotlib") is not None
    figures: dict[str, tuple[bytes, str]] = {}

    stats = None
    if not rows:
        section = ""
    elif importlib.util.find_spec("rliable") is None:
        missing = rliable_stats.MISSING_RLIABLE
        section = f"## Suite statistics (rliable)\n\nNot computed: {missing}.\n"
    else:
        matrices, columns = rliable_stats.score_matrices(rows, labels, suite.ids(), best_known)
        matrices, _ = rliable_stats.pool_columns(matrices, columns, groups)
        stats = rliable_stats.suite_statistics(matrices, reps=reps, seed=seed)
        section = rliable_stats.render_markdown(stats, best_known)
        if have_plots:
            captions = {
                "intervals": "IQM, median, mean and optimality gap of the normalised score "
                "with 95 % stratified bootstrap intervals",
                "profiles": "performance profiles: the fraction of runs scoring above each "
                "threshold, with 95 % bootstrap bands",
                "improvement": "probability of improvement P(X > Y) with 95 % intervals",
            }
            names = figure_labels(stats["order"])
            for name, path in rliable_stats.write_figures(stats, out, palette, names).items():
                figures[name] = (path.read_bytes(), f"{path.name}: {captions[name]}. {REGENERATE}")
    if section:
        section += "\nFigures: " + ", ".join(
            f"`{rliable_stats.FIGURES[k]}`" for k in rliable_stats.FIGURES if k in figures
        ) + (f"; anytime curves: `{anytime.FIGURES['evaluations']}`, "
             f"`{anytime.FIGURES['seconds']}`; the web report: `{web_report.REPORT_FILE}`.\n")

    curves = anytime.anytime_curves(rows, labels, suite.ids())
    if have_plots:
        written = anytime.write_figures(curves, out, palette=palette, best_known=best_known,
                                        names=figure_labels(set(labels)))  # fmt: skip
        for axis, path in written.items():
            caption = (f"{path.name}: gap of the best score so far to the best known E "
                       f"(log; dashed: the best known) against {anytime.LABELS[axis]}, median "
                       "and interquartile range over seeds; each curve ends where its jobs "
                       f"stopped (bar). {REGENERATE}")  # fmt: skip
            figures[axis] = (path.read_bytes(), caption)

    ranking_details(ranking, aggregates, suite, best_known, stats)  # type: ignore[arg-type]
    summary = summary_sentence(ranking, stats)
    if sweep is not None:  # a sweep board ranks by the sweep score: say that first
        summary = f"{sweep_sentence(ranking)} On the nominal score: {summary}"
    pooling = ("the entries of one scenario and plant at several uncertainty levels are "
               "pooled: their mean normalised score per seed is one column of the suite "
               "statistics, their ranks are averaged before the mean rank" if pooled
               else "each scenario is one column")  # fmt: skip
    motions = {}
    if have_plots:
        motions = web_report.motion_pictures(rows, {e.id: e.scenario for e in suite.entries})
    web_report.write_report(out / web_report.REPORT_FILE, meta=meta, ranking=ranking,
                            aggregates=aggregates, stats=stats, figures=figures,
                            motions=motions, robust=_robust_part(robust, out),
                            sweep=None if sweep is None else {
                                s: [(p.name, p.read_bytes()) for p in paths]
                                for s, paths in sweep["figures"].items()},
                            palette=palette, summary=summary, links=links or {},
                            figure_solvers=_figure_solvers(stats, curves),
                            pooling=pooling if pooled else None)  # fmt: skip
    return {"best_known_energy": best_known, "rliable": stats, "anytime": curves,
            "palette": palette, "summary": summary, "pooling": pooling}, section  # fmt: skip


def _robust_part(robust: Mapping[str, Any] | None, out: Path) -> dict[str, Any] | None:
    """The web report's robustness section: the summary and the figure's PNG bytes."""
    if robust is None:
        return None
    figure = robust.get("figure")
    png = (out / figure).read_bytes() if figure else None
    return {"summary": robust["summary"], "png": png, "figure": figure}


def _figure_solvers(stats: Mapping[str, Any] | None, curves: Mapping[str, Any]) -> dict:
    """The entries each figure of the page draws (its ``data-solvers``)."""
    drawn: dict[str, list[str]] = {}
    if stats is not None:
        drawn["intervals"] = drawn["profiles"] = list(stats["order"])
    for axis in anytime.AXES:
        drawn[axis] = sorted({e for panel in curves.get(axis, {}).values() for e in panel})
    return drawn
