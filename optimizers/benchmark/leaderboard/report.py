"""Writing a leaderboard: ``leaderboard.md``, ``.csv``, ``.json`` and ``.png``, and the ranking
printed at the end."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from optimizers.benchmark.leaderboard.board_report import write_board_report
from optimizers.benchmark.leaderboard.columns import (
    CSV_NUMBERS,
    RANKING_NOTE,
    SCENARIO_NOTE,
    SWEEP_TABLE,
    Column,
    ranking_columns,
    scenario_columns,
    seed_text,
)
from optimizers.benchmark.leaderboard.jobs import canonical_json
from optimizers.benchmark.leaderboard.ompl_db import export_ompl_db
from optimizers.benchmark.leaderboard.provenance import (
    board_header,
    header_lines,
    limit_of,
    stopped_by_limit,
)
from optimizers.benchmark.leaderboard.robust_report import FIGURE as ROBUST_FIGURE
from optimizers.benchmark.leaderboard.robust_report import (
    is_robust_board,
    robust_markdown,
    robust_summary,
)
from optimizers.benchmark.leaderboard.robust_report import write_figure as write_robust_figure
from optimizers.benchmark.leaderboard.stats import (
    ROBUST_KEYS,
    aggregate,
    entry_labels,
    rank,
    suite_rows,
)
from optimizers.benchmark.leaderboard.sweep_report import (
    SWEEP_KEYS,
    add_sweep_fields,
    figure_labels,
    is_sweep_board,
    sweep_markdown,
    sweep_ranking,
    write_sweep_track_figures,
)
from optimizers.benchmark.palette import board_palette
from optimizers.benchmark.rliable_stats import DEFAULT_REPS as DEFAULT_STATS_REPS
from optimizers.benchmark.suite import Suite
from optimizers.common.run_files import markdown_text, write_csv, write_json
from ua_env.io.atomic import atomic_write, atomic_write_text
from ua_env.viz.figure_common import literal_text, plain_unparsable_math

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure


_cell = markdown_text


def _markdown_table(columns: Sequence[Column], rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """A Markdown table of ``rows`` in ``columns``: numbers right-aligned."""
    lines = [
        "| " + " | ".join(c.title for c in columns) + " |",
        "|" + "".join("---:|" if c.numeric else "---|" for c in columns),
    ]
    lines += ["| " + " | ".join(_cell(c.text(row)) for c in columns) + " |" for row in rows]
    return lines


def _metadata(
    rows: Sequence[Mapping[str, Any]], suite: Suite, run: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    runs = [r for r in rows if r["kind"] == "run"]
    made = board_header(rows, run)
    return {
        "made": made,
        "suite": {"name": suite.name, "version": suite.version, "scenarios": suite.ids()},
        "budgets": sorted({r["budget"] for r in runs}),
        "seeds": sorted({r["seed"] for r in runs}),
        "backends": sorted({r.get("backend") or "?" for r in runs}),
        "submissions": sorted({r["solver"] for r in rows if r["kind"] == "submission"}),
        "wall_time_caps": _wall_time_caps(runs),
        "virtual_force": True,
        "versions": made["versions"],
    }


def _wall_time_caps(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per solver run with a wall-time limit (every solver's ``--time-limit``, or an OMPL
    planner's ``time_limit`` setting): the limits, its jobs and how many of them the limit
    stopped before their budget was spent, by the rules of
    :func:`~optimizers.benchmark.leaderboard.provenance.limit_of` and
    :func:`~optimizers.benchmark.leaderboard.provenance.stopped_by_limit` (the board's
    header counts by the same)."""
    caps: dict[str, dict[str, Any]] = {}
    for r in runs:
        limit = limit_of(r)
        if limit is None:
            continue
        entry = caps.setdefault(r["solver"], {"solver": r["solver"], "time_limits": set(),
                                              "jobs": 0, "capped": 0})  # fmt: skip
        entry["time_limits"].add(limit)
        entry["jobs"] += 1
        entry["capped"] += stopped_by_limit(r)
    return [{**e, "time_limits": sorted(e["time_limits"])} for _, e in sorted(caps.items())]


def render_markdown(
    aggregates: Sequence[Mapping[str, Any]],
    ranking: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
) -> str:
    """``leaderboard.md``: the board's facts, the overall ranking and one table per scenario
    (the columns of :mod:`~optimizers.benchmark.leaderboard.columns`)."""
    suite = meta["suite"]
    ranked = [s for s in suite["scenarios"] if any(a["scenario"] == s for a in aggregates)]
    sweep = is_sweep_board(aggregates)
    lines = [
        f"# Leaderboard: {_cell(suite['name'])} (version {suite['version']})",
        "",
    ]
    if meta.get("summary"):
        lines += [f"**{_cell(meta['summary'])}**", ""]
    if meta.get("made"):
        lines += ["## How this board was made", "",
                  *(f"- {_cell(label)}: {_cell(text)}"
                    for label, text in header_lines(meta["made"])),
                  "", "## The board", ""]  # fmt: skip
    if meta.get("links"):
        lines += ["Data: " + ", ".join(f"[{label}]({href})"
                                       for label, href in meta["links"].items()), ""]  # fmt: skip
    lines += [
        f"- budget: {', '.join(str(b) for b in meta['budgets']) or '-'} evaluations "
        "(distinct rollouts) per job",
        f"- seeds: {seed_text(meta['seeds'])}",
        f"- backend: {', '.join(meta['backends']) or '-'}",
        f"- scenarios with results: {len(ranked)} of {len(suite['scenarios'])}",
    ]
    if meta["submissions"]:
        lines.append(f"- submissions: {_cell(', '.join(meta['submissions']))}")
    caps = meta.get("wall_time_caps", ())
    if caps:
        limits = sorted({t for cap in caps for t in cap["time_limits"]})
        lines.append(
            f"- wall-time limit: {' s, '.join(f'{t:g}' for t in limits)} s per job; "
            f"{sum(c['capped'] for c in caps)} of the {sum(c['jobs'] for c in caps)} jobs "
            "with a limit stopped by it before their budget was spent"
        )
    for cap in caps:
        limits = " s, ".join(f"{t:g}" for t in cap["time_limits"])
        lines.append(
            f"- wall-time limit of {_cell(cap['solver'])}: {limits} s per job; {cap['capped']} of "
            f"its {cap['jobs']} jobs stopped by it before their budget was spent"
        )
    lines += [
        "- score: the penalised score of `ua_env.physics.outcome` (lower is better): the energy E "
        "of a completed rollout; any failure scores above every completed rollout, an "
        "earlier failure above a later one",
        "",
        "## Overall ranking",
        "",
        *_markdown_table(ranking_columns(is_robust_board(aggregates), sweep), ranking),
        "",
        RANKING_NOTE,
        f"Mean rank over the {len(ranked)} scenarios with results: on each, entries are "
        f"ranked by {'sweep score (highest first)' if sweep else 'mean score'} over the "
        "seeds (ties share the mean of their places); an "
        "entry without a result on a scenario takes the last places there. Solved: "
        "scenarios with a success rate above 0. Total wall time: the sum over the entry's "
        "jobs (solver time; the run itself took less, the jobs ran in parallel)."
        + (f" Pooling: {meta['pooling']}." if meta.get("pooling") else ""),
        "",
        "## Scenarios",
        "",
        SCENARIO_NOTE,
    ]
    robust = is_robust_board(aggregates)
    if robust:
        lines.append(
            "Robust success: rollouts of the seeds' plans on the held-out true plants that "
            "reached the goal, with the 95 % Wilson interval; robust E: their mean E; CVaR-90: the "
            "mean over the seeds of each plan's CVaR-90 of the penalised score."
        )
    columns = scenario_columns(robust, sweep)
    for scenario_id in ranked:
        rows = [a for a in aggregates if a["scenario"] == scenario_id]
        lines += ["", f"### {_cell(scenario_id)}", "", *_markdown_table(columns, rows)]
    versions = meta["versions"]
    lines += ["", "## Versions", "", ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    return "\n".join(lines)




def _csv_rows(aggregates: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    robust, sweep = is_robust_board(aggregates), is_sweep_board(aggregates)
    rows = []
    for a in aggregates:
        rows.append(
            {
                "scenario": a["scenario"],
                "rank": a["rank"],
                "solver": a["solver"],
                "kind": a["kind"],
                "runs": a["runs"],
                "seeds": a["seeds"]
                if isinstance(a["seeds"], str)
                else " ".join(str(s) for s in a["seeds"]),
                "budget": "-" if a["budget"] is None else a["budget"],
                "settings": canonical_json(a["settings"]),
                **{k: "" if a[k] is None else a[k] for k in CSV_NUMBERS},
                **{k: "" if a.get(k) is None else a[k] for k in ROBUST_KEYS if robust},
                **{k: "" if a.get(k) is None else a[k] for k in SWEEP_KEYS if sweep},
            }
        )
    return rows


def write_plot(
    aggregates: Sequence[Mapping[str, Any]],
    scenario_ids: Sequence[str],
    path: Path,
    palette: Mapping[str, str] | None = None,
) -> Path | None:
    """``leaderboard.png``: mean score / best mean score per scenario, a dot per entry.

    Returns None (and writes nothing) without matplotlib, which is an optional dependency.
    """
    fig = leaderboard_figure(aggregates, scenario_ids, palette)
    if fig is None:
        return None
    plain_unparsable_math(fig)
    atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=120))
    return path


def leaderboard_figure(
    aggregates: Sequence[Mapping[str, Any]],
    scenario_ids: Sequence[str],
    palette: Mapping[str, str] | None = None,
) -> Figure | None:
    """The figure :func:`write_plot` writes (None without matplotlib)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    scenarios = [s for s in scenario_ids if any(a["scenario"] == s for a in aggregates)]
    entries = sorted({a["solver"] for a in aggregates})
    palette = dict(palette) if palette else board_palette(entries)
    best = {s: min(a["score_mean"] for a in aggregates if a["scenario"] == s) for s in scenarios}
    # Legend names with their settings' objects shortened (a robust entry's name holds a
    # JSON object): at full length the legend outgrew the figure and the layout gave up.
    names = figure_labels(entries)
    fig = Figure(figsize=(max(6.0, 0.55 * len(scenarios) + 3.0), 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.7 / max(len(entries), 1)
    markers = "osD^v<>pPX*h"
    for i, entry in enumerate(entries):
        xs, ys = [], []
        for j, s in enumerate(scenarios):
            a = next((a for a in aggregates if a["scenario"] == s and a["solver"] == entry), None)
            if a is None or best[s] <= 0:
                continue
            xs.append(j + (i - (len(entries) - 1) / 2) * width)
            ys.append(a["score_mean"] / best[s])
        ax.plot(xs, ys, linestyle="none", marker=markers[i % len(markers)],
                label=literal_text(names[entry]), color=palette.get(entry))  # fmt: skip
    ax.axhline(1.0, color="0.6", linewidth=0.8, zorder=0)
    ax.set_yscale("log")
    ax.set_xticks(range(len(scenarios)), [literal_text(s) for s in scenarios], rotation=45,
                  ha="right")  # fmt: skip
    ax.set_ylabel("mean score / best mean score")
    # A figure title (not an axes title, centred over the axes and cut off at the figure's
    # edge when the legend takes the right side): the constrained layout makes room for it.
    fig.suptitle("Leaderboard: score relative to the best solver per scenario\n(lower is better)")
    ax.grid(True, axis="y", which="major", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    return fig


def write_outputs(
    rows: Iterable[Mapping[str, Any]],
    suite: Suite,
    out: Path,
    *,
    stats_reps: int = DEFAULT_STATS_REPS,
    ompl_db: Path | None = None,
    run: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Rewrite leaderboard.md/.csv/.json/.png/.html and the report's figures in ``out``
    from ``rows`` (and the OMPL database at ``ompl_db``, if given); return the JSON.

    ``run``: :func:`~optimizers.benchmark.leaderboard.provenance.start_run` of the command
    (its line, start time and load), for the header of how the board was made."""
    mine = suite_rows(rows, suite)
    aggregates = aggregate(mine, suite)
    add_sweep_fields(aggregates, mine)  # a sweep track ranks by the sweep score
    ranking = rank(aggregates, suite)
    meta = _metadata(mine, suite, run)
    out.mkdir(parents=True, exist_ok=True)
    # The suite statistics, anytime curves, leaderboard.html and the OMPL database.
    labels = entry_labels(mine)
    palette = board_palette(labels)
    links = _links(out, ompl_db)
    sweep = None
    if is_sweep_board(aggregates):
        sweep_ranking(ranking, aggregates)
        sweep = {"figures": write_sweep_track_figures(mine, out, palette)}
    robust = None
    if is_robust_board(aggregates):
        summary = robust_summary(aggregates)
        figure = write_robust_figure(summary, out / ROBUST_FIGURE, palette)
        robust = {"summary": summary, "figure": None if figure is None else figure.name}
        if figure is not None:
            links["robust figure"] = figure.name
    report, section = write_board_report(mine, labels, suite, out, aggregates=aggregates,
                                         ranking=ranking, meta=meta, reps=stats_reps,
                                         robust=robust, sweep=sweep, palette=palette,
                                         links=links)  # fmt: skip
    text = render_markdown(aggregates, ranking, {**meta, "summary": report["summary"],
                                                 "links": links,
                                                 "pooling": report["pooling"]})  # fmt: skip
    if robust is not None:
        text = text.replace("\n## Scenarios\n",
                            f"\n{robust_markdown(robust['summary'])}\n## Scenarios\n")
    if sweep is not None:
        track = sweep_markdown(aggregates, sweep["figures"], out,
                               lambda rows: _markdown_table(SWEEP_TABLE, rows))  # fmt: skip
        text = text.replace("\n## Scenarios\n", f"\n{track}\n## Scenarios\n")
    if section:
        text = text.replace("\n## Versions\n", f"\n{section}\n## Versions\n")
    if ompl_db is not None:
        export_ompl_db(ompl_db, mine, labels, suite, machine=meta["made"]["machine"])
    atomic_write_text(out / "leaderboard.md", text)
    write_csv(out / "leaderboard.csv", _csv_rows(aggregates))
    data = {**meta, "ranking": ranking, "aggregates": aggregates, **report}
    if robust is not None:
        data["robust"] = robust
    if sweep is not None:
        data["sweep"] = {s: [p.relative_to(out).as_posix() for p in paths]
                         for s, paths in sweep["figures"].items()}  # fmt: skip
    write_json(out / "leaderboard.json", data)
    write_plot(aggregates, suite.ids(), out / "leaderboard.png", palette)
    return data


def _links(out: Path, ompl_db: Path | None) -> dict[str, str]:
    """The data files beside the page, by label: relative links (the OMPL database only
    when it is in ``out`` or below it, else its path as given)."""
    names = ("results.jsonl", "leaderboard.csv", "leaderboard.json", "leaderboard.md")
    links = {name: name for name in names}
    if ompl_db is not None:
        try:
            links["OMPL database"] = Path(ompl_db).resolve().relative_to(out.resolve()).as_posix()
        except ValueError:
            links["OMPL database"] = Path(ompl_db).resolve().as_uri()
    return links


def format_ranking(ranking: Sequence[Mapping[str, Any]], n_scenarios: int) -> str:
    """The short ranking printed at the end."""
    width = max([len(r["solver"]) for r in ranking] + [6])
    lines = [f"{'#':>3}  {'solver':<{width}}  mean rank  solved  wall time [s]"]
    for r in ranking:
        wall = "-" if r["wall_time_total"] is None else f"{r['wall_time_total']:.1f}"
        lines.append(
            f"{r['place']:>3}  {r['solver']:<{width}}  {r['mean_rank']:>9.2f}  "
            f"{r['solved']:>3}/{n_scenarios:<2}  {wall:>13}"
        )
    return "\n".join(lines)
