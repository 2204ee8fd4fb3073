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
) -> tuple[dict[str, Any], str]:
    """Write the figures and ``leaderboard.html`` in ``out``; return (JSON part, Markdown).

    ``rows`` are the suite's rows (``labels[i]`` the leaderboard entry of ``rows[i]``) and
    ``suite`` the :class:`~optimizers.benchmark.suite.Suite` they belong to. ``robust``: the
    robustness track's summary and figure file name in ``out``
    (:mod:`optimizers.benchmark.leaderboard.robust_report`), shown on the page.
    """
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
        matrices, _ = rliable_stats.score_matrices(rows, labels, suite.ids(), best_known)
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
            for name, path in rliable_stats.write_figures(stats, out).items():
                figures[name] = (path.read_bytes(), f"{path.name}: {captions[name]}. {REGENERATE}")
    if section:
        section += "\nFigures: " + ", ".join(
            f"`{rliable_stats.FIGURES[k]}`" for k in rliable_stats.FIGURES if k in figures
        ) + (f"; anytime curves: `{anytime.FIGURES['evaluations']}`, "
             f"`{anytime.FIGURES['seconds']}`; the web report: `{web_report.REPORT_FILE}`.\n")

    curves = anytime.anytime_curves(rows, labels, suite.ids())
    if have_plots:
        for axis, path in anytime.write_figures(curves, out).items():
            caption = (f"{path.name}: best score so far against {anytime.LABELS[axis]}, median "
                       f"and interquartile range over seeds. {REGENERATE}")  # fmt: skip
            figures[axis] = (path.read_bytes(), caption)

    motions = {}
    if have_plots:
        motions = web_report.motion_pictures(rows, {e.id: e.scenario for e in suite.entries})
    web_report.write_report(out / web_report.REPORT_FILE, meta=meta, ranking=ranking,
                            aggregates=aggregates, stats=stats, figures=figures,
                            motions=motions, robust=_robust_part(robust, out))  # fmt: skip
    return {"best_known_energy": best_known, "rliable": stats, "anytime": curves}, section


def _robust_part(robust: Mapping[str, Any] | None, out: Path) -> dict[str, Any] | None:
    """The web report's robustness section: the summary and the figure's PNG bytes."""
    if robust is None:
        return None
    figure = robust.get("figure")
    png = (out / figure).read_bytes() if figure else None
    return {"summary": robust["summary"], "png": png, "figure": figure}
