"""``leaderboard.html``: the whole leaderboard as one self-contained web page.

One static file that any browser opens from disk, with nothing to fetch: no server, no
network, no external style sheet, script or font. Its figures are PNGs embedded as
``data:image/png;base64`` URIs, its style sheet and its script are inline. It holds, in
this order:

1. the title, the summary sentence (who wins and by how much, from the data), the links
   to the data files beside the page (``results.jsonl``, ``leaderboard.csv``,
   ``leaderboard.json``, ``leaderboard.md``, the OMPL database and the robust figure when
   there are) and a table of contents;
2. how the board was made (:mod:`optimizers.benchmark.leaderboard.provenance`: date,
   command, commit, machine, load, wall time, package versions, per solver its budget,
   wall-time limit and rows a limit stopped), each fact a row with ``data-fact``;
3. the overall ranking (normalised score with its interval, success, gaps to the best
   known and to the bound, evaluations / budget, on a robust board the track's metrics),
   with a link to each scenario's section and its winner;
4. the suite statistics of :mod:`optimizers.benchmark.rliable_stats` (table and figures);
5. the anytime curves of :mod:`optimizers.benchmark.anytime` (figures);
6. on a robustness suite (``ua-robust-v1``): the robustness track, the success rate per
   solver, plant and uncertainty level with its figure
   (:mod:`optimizers.benchmark.leaderboard.robust_report`); on a sweep track
   (``ua-robust-v2``): per entry the solver x criterion table and the sweep figures
   (:mod:`optimizers.benchmark.leaderboard.sweep_report`);
7. per scenario: its table of aggregates (the columns of ``leaderboard.md``) and a motion
   diagram of the best sequence found there (:func:`ua_env.viz.plotting.
   plot_motion_diagram` of its replay with :func:`ua_env.simulate`).

The board's palette (one colour per entry, :mod:`optimizers.benchmark.palette`) is
recorded as ``<script type="application/json" id="palette">`` and shown as a key; every
figure of the solvers carries ``data-solvers`` (a JSON list of the entries it draws).
Wide tables scroll inside their own box (``div.scroll``).

Every table is sortable: a click on a column header sorts the rows by that column
(numbers as numbers, a dash last), a second click reverses the order; the header carries
``aria-sort`` (``ascending`` / ``descending``). The script is a few lines of plain
JavaScript; a page without it still shows every table in the leaderboard's order.
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from optimizers.benchmark.leaderboard.columns import (
    RANKING_NOTE,
    SCENARIO_NOTE,
    SWEEP_NOTE,
    SWEEP_TABLE,
    Column,
    ranking_columns,
    scenario_columns,
)
from optimizers.benchmark.leaderboard.provenance import header_lines
from optimizers.benchmark.leaderboard.robust_report import is_robust_board
from optimizers.benchmark.leaderboard.sweep_report import is_sweep_board
from optimizers.benchmark.rliable_stats import SCORE_NOTE
from ua_env.io.atomic import atomic_write_text
from ua_env.io.names import safe_file_name

__all__ = ["best_rows", "motion_pictures", "render_html", "write_report"]

REPORT_FILE = "leaderboard.html"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f0f0f0; cursor: pointer; user-select: none; max-width: 11em; }
th[aria-sort="ascending"]::after { content: " \\25B2"; }
th[aria-sort="descending"]::after { content: " \\25BC"; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #555; }
.meta { font-size: 0.9em; color: #444; }
.scroll { overflow-x: auto; max-width: 100%; }
.summary { font-size: 1.1em; background: #f4f8fb; border-left: 4px solid #0072B2;
           padding: 0.6em 0.9em; }
nav#toc { font-size: 0.9em; columns: 2; background: #fafafa; padding: 0.5em 1em;
          border: 1px solid #eee; } nav#toc ul { margin: 0.2em 0; }
table.facts td:first-child { white-space: nowrap; font-weight: 600; }
table.facts td { vertical-align: top; } table.facts code { white-space: pre-wrap; }
.key span { display: inline-block; margin-right: 1em; }
.key i { display: inline-block; width: 1.6em; height: 0.8em; margin-right: 0.3em;
         vertical-align: middle; }
.data a { margin-right: 1em; }
"""

# Sort a table by the clicked column: numbers (data-value) as numbers, a dash last.
_SCRIPT = """
document.querySelectorAll("table.sortable th").forEach(function (th, _) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0];
    var column = Array.prototype.indexOf.call(th.parentNode.children, th);
    var ascending = th.getAttribute("aria-sort") !== "ascending";
    table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", ascending ? "ascending" : "descending");
    function key(row) {
      var cell = row.children[column], v = cell.getAttribute("data-value");
      if (v === null) return cell.textContent.trim();
      return v === "" ? null : parseFloat(v);
    }
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a), y = key(b);
      if (x === null || y === null) return (x === null) - (y === null);
      var c = (typeof x === "number" && typeof y === "number") ? x - y
            : String(x).localeCompare(String(y));
      return ascending ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
"""


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _value_cell(value: float | None, text: str) -> str:
    """A number's cell: ``text`` shown, ``value`` sorted by (None: a dash, sorted last)."""
    data = "" if value is None else repr(float(value))
    return f'<td class="num" data-value="{data}">{_esc(text)}</td>'


def _number_cell(value: Any, spec: str) -> str:
    if value is None or isinstance(value, str):
        return _value_cell(None, "—" if value is None else value)
    return _value_cell(value, format(value, spec))


def _table(table_id: str, header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(cells) + "</tr>" for cells in rows)
    return (f'<div class="scroll"><table class="sortable" id="{_esc(table_id)}"><thead><tr>'
            f"{head}</tr></thead><tbody>\n{body}\n</tbody></table></div>")  # fmt: skip


def _image(png: bytes, alt: str, caption: str, name: str = "",
           solvers: Sequence[str] | None = None) -> str:  # fmt: skip
    data = base64.b64encode(png).decode("ascii")
    attributes = f' data-figure="{_esc(name)}"' if name else ""
    if solvers is not None:
        attributes += f" data-solvers='{_esc(json.dumps(list(solvers)))}'"
    return (f'<figure{attributes}><img src="data:image/png;base64,{data}" alt="{_esc(alt)}">'
            f"<figcaption>{_esc(caption)}</figcaption></figure>")  # fmt: skip


def _column_table(
    table_id: str, columns: Sequence[Column], rows: Sequence[Mapping[str, Any]]
) -> str:
    """A sortable table of ``rows`` in ``columns`` (those of ``leaderboard.md``)."""
    cells = [
        [
            _value_cell(c.value(row), c.text(row))
            if c.numeric
            else f"<td>{_esc(c.text(row))}</td>"
            for c in columns
        ]
        for row in rows
    ]
    return _table(table_id, [c.title for c in columns], cells)


def _stats_table(stats: Mapping[str, Any]) -> str:
    rows = []
    for key in stats["order"]:
        e = stats["entries"][key]
        cells = [f"<td>{_esc(key)}</td>"]
        for name in stats["metrics"]:
            m = e[name]
            interval = (f"[{m['low']:.3f}, {m['high']:.3f}]" if e["runs"] >= 3
                        else "(CI undefined)")  # fmt: skip
            cells.append(
                f'<td class="num" data-value="{m["value"]!r}">{m["value"]:.3f} {interval}</td>'
            )
        rows.append(cells)
    return _table("rliable", ["solver", *stats["metrics"]], rows)


def _robust_table(summary: Sequence[Mapping[str, Any]]) -> str:
    rows = []
    for s in summary:
        success = _number_cell(100 * s["success_rate"], ".1f").replace(
            "</td>", f" ({100 * s['success_low']:.1f} .. {100 * s['success_high']:.1f})</td>"
        )
        rows.append([f"<td>{_esc(s['solver'])}</td>", f"<td>{_esc(s['plant'])}</td>",
                     _number_cell(100 * s["level"], "g"), _number_cell(s["scenarios"], "d"),
                     _number_cell(s["trials"], "d"), success,
                     _number_cell(s["energy_mean"], ".6g"),
                     _number_cell(s["cvar_mean"], ".4g")])  # fmt: skip
    header = ["solver", "plant", "level [%]", "scenarios", "rollouts",
              "success [%] (95% CI)", "E", "CVaR-90"]  # fmt: skip
    return _table("robust", header, rows)


def _sweep_section(aggregates: Sequence[Mapping[str, Any]],
                   figures: Mapping[str, Sequence[tuple[str, bytes]]]) -> list[str]:  # fmt: skip
    """The sweep track's section: per entry the solver x criterion table and the figures."""
    parts = ["<h2 id='sweep-section'>Robustness sweep track</h2>",
             f"<p>{_esc(SWEEP_NOTE)}</p>"]  # fmt: skip
    for scenario_id in dict.fromkeys(a["scenario"] for a in aggregates):
        here = [a for a in aggregates if a["scenario"] == scenario_id and "sweep_score_mean" in a]
        if not here:
            continue
        parts += [f"<h3>Sweep: {_esc(scenario_id)}</h3>",
                  _column_table(f"sweep-{scenario_id}", SWEEP_TABLE, here)]  # fmt: skip
        solvers = [a["solver"] for a in here]
        parts += [_image(png, f"sweep {name} on {scenario_id}",
                         f"{scenario_id}: {name} (the sweep command's figure)", "sweep", solvers)
                  for name, png in figures.get(scenario_id, ())]  # fmt: skip
    return parts


def _made(made: Mapping[str, Any]) -> str:
    """The header: how the board was made, one row per fact."""
    rows = []
    for label, text in header_lines(made):
        key = label.split(" (")[0].replace(" ", "-")
        cell = f"<code>{_esc(text)}</code>" if label == "command" else _esc(text)
        rows.append(f'<tr data-fact="{_esc(key)}"><td>{_esc(label)}</td><td>{cell}</td></tr>')
    return '<div class="scroll"><table class="facts">' + "".join(rows) + "</table></div>"


def _key(palette: Mapping[str, str]) -> str:
    """The palette as JSON (for scripts and tests) and as a visible key."""
    data = json.dumps(dict(palette), sort_keys=True).replace("</", "<\\/")
    swatches = "".join(f'<span><i style="background:{_esc(c)}"></i>{_esc(n)}</span>'
                       for n, c in palette.items())  # fmt: skip
    return (f'<script type="application/json" id="palette">{data}</script>'
            f'<p class="key" id="palette-key">Colours (the same in every figure): {swatches}</p>')


def render_html(
    *,
    meta: Mapping[str, Any],
    ranking: Sequence[Mapping[str, Any]],
    aggregates: Sequence[Mapping[str, Any]],
    stats: Mapping[str, Any] | None,
    figures: Mapping[str, tuple[bytes, str]],
    motions: Mapping[str, tuple[bytes, str]],
    robust: Mapping[str, Any] | None = None,
    sweep: Mapping[str, Sequence[tuple[str, bytes]]] | None = None,
    palette: Mapping[str, str] | None = None,
    summary: str | None = None,
    links: Mapping[str, str] | None = None,
    pooling: str | None = None,
    figure_solvers: Mapping[str, Sequence[str]] | None = None,
) -> str:
    """The page as a string.

    ``figures`` maps a name (``intervals``, ``profiles``, ``improvement``, ``evaluations``,
    ``seconds``) to (PNG bytes, caption); absent names are left out. ``motions`` maps a
    scenario id to (PNG bytes, caption) of its best sequence's motion diagram. ``robust``:
    the robustness track, ``{"summary": [...], "png": bytes or None, "figure": name}``;
    ``sweep``: the sweep track's figures, entry -> [(file name, PNG bytes)] (its table is
    the aggregates' sweep fields).
    ``palette``: entry -> colour; ``summary``: the sentence; ``links``: label -> relative
    href of the data files; ``pooling``: how a robust board pools a scenario's levels;
    ``figure_solvers``: the entries each figure draws (default: every entry).
    """
    suite = meta["suite"]
    title = f"Leaderboard: {suite['name']} (version {suite['version']})"
    scenarios = [s for s in suite["scenarios"] if any(a["scenario"] == s for a in aggregates)]
    robust_board, sweep_board = is_robust_board(aggregates), is_sweep_board(aggregates)
    palette = dict(palette or {})
    everyone = sorted({a["solver"] for a in aggregates})
    figure_solvers = dict(figure_solvers or {})

    def solvers_of(name: str) -> list[str]:
        return list(figure_solvers.get(name, everyone))

    toc = [("made", "How this board was made"), ("ranking-section", "Overall ranking")]
    if stats is not None:
        toc.append(("stats-section", "Suite statistics (rliable)"))
    if any(k in figures for k in ("evaluations", "seconds")):
        toc.append(("anytime-section", "Anytime curves"))
    if robust is not None:
        toc.append(("robust-section", "Robustness track"))
    if sweep_board:
        toc.append(("sweep-section", "Robustness sweep track"))
    toc.append(("scenarios-section", "Scenarios"))
    sub = "".join(f"<li><a href='#{_esc('s-' + s)}'>{_esc(s)}</a></li>" for s in scenarios)
    items = "".join(
        f"<li><a href='#{a}'>{_esc(t)}</a>" + (f"<ul>{sub}</ul>" if a == "scenarios-section"
                                               else "") + "</li>"
        for a, t in toc
    )  # fmt: skip
    data_links = "".join(f'<a class="data-link" href="{_esc(href)}">{_esc(label)}</a>'
                         for label, href in (links or {}).items())  # fmt: skip
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_esc(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_esc(title)}</h1>",
    ]
    if summary:
        parts.append(f'<p class="summary" id="summary">{_esc(summary)}</p>')
    parts += [
        '<p class="meta">'
        f"budget: {_esc(', '.join(str(b) for b in meta['budgets']) or '-')} evaluations per "
        f"job · seeds: {_esc(', '.join(str(s) for s in meta['seeds']) or '-')} · "
        f"scenarios with results: {len(scenarios)} of {len(suite['scenarios'])}</p>",
    ]
    if data_links:
        parts.append(f'<p class="data" id="data-links">Data beside this page: {data_links}</p>')
    parts.append(f'<nav id="toc"><strong>Contents</strong><ul>{items}</ul></nav>')
    if palette:
        parts.append(_key(palette))
    if meta.get("made"):
        parts += ["<h2 id='made'>How this board was made</h2>", _made(meta["made"])]
    winners = []
    for scenario_id in scenarios:
        here = sorted((a for a in aggregates if a["scenario"] == scenario_id),
                      key=lambda a: a["rank"])  # fmt: skip
        winners.append(f"<a href='#{_esc('s-' + scenario_id)}'>{_esc(scenario_id)}</a> "
                       f"({_esc(here[0]['solver'])})")  # fmt: skip
    parts += [
        "<h2 id='ranking-section'>Overall ranking</h2>",
        "<p>Click a column header to sort a table by it; click again to reverse.</p>",
        _column_table("ranking", ranking_columns(robust_board, sweep_board), ranking),
        f"<p>{_esc(RANKING_NOTE)} Mean rank over the scenarios with results "
        f"(by {'sweep score' if sweep_board else 'mean score'}; an entry without a result on "
        "a scenario takes the last places there)."
        + (f" Pooling: {_esc(pooling)}." if pooling else "") + "</p>",
        f"<p id='winners'>Per scenario (its best entry): {' · '.join(winners)}</p>",
    ]
    if stats is not None:
        parts += [
            "<h2 id='stats-section'>Suite statistics (rliable)</h2>",
            f"<p>{_esc(SCORE_NOTE)} Estimates over all runs of all scenarios with 95 % "
            f"stratified bootstrap intervals ({stats['reps']} replications, "
            f"seed {stats['seed']}).</p>",
            _stats_table(stats),
        ]
        parts += [_image(figures[k][0], k, figures[k][1], k,
                         None if k == "improvement" else solvers_of(k))
                  for k in ("intervals", "profiles", "improvement") if k in figures]  # fmt: skip
    curves = [k for k in ("evaluations", "seconds") if k in figures]
    if curves:
        parts.append("<h2 id='anytime-section'>Anytime curves</h2>")
        parts += [_image(figures[k][0], f"anytime {k}", figures[k][1], k, solvers_of(k))
                  for k in curves]  # fmt: skip
    if robust is not None:
        parts += [
            "<h2 id='robust-section'>Robustness track</h2>",
            "<p>Each plan played on held-out true plants of its entry, pooled over the "
            "scenarios of each plant and uncertainty level: success with its 95 % Wilson "
            "interval, mean E of the completed rollouts, mean CVaR-90 of the penalised "
            "score.</p>",
            _robust_table(robust["summary"]),
        ]
        if robust.get("png"):
            parts.append(_image(robust["png"], "success, E and CVaR against uncertainty",
                                f"{robust['figure']}: success rate, robust E and CVaR-90 "
                                "against the uncertainty level, one line per solver and "
                                "plant.", "robust",
                                sorted({r["solver"] for r in robust["summary"]})))  # fmt: skip
    if sweep_board:
        parts += _sweep_section(aggregates, sweep or {})
    parts += ["<h2 id='scenarios-section'>Scenarios</h2>", f"<p>{_esc(SCENARIO_NOTE)}</p>"]
    for scenario_id in scenarios:
        here = [a for a in aggregates if a["scenario"] == scenario_id]
        parts += [
            f"<h3 id='{_esc('s-' + scenario_id)}'>{_esc(scenario_id)}</h3>",
            "<div class='scenario'>",
            _column_table(f"scenario-{scenario_id}", scenario_columns(robust_board, sweep_board),
                          here),
        ]
        if scenario_id in motions:
            png, caption = motions[scenario_id]
            parts.append(_image(png, f"motion on {scenario_id}", caption, "motion"))
        parts.append("<p><a href='#toc'>back to the contents</a></p></div>")
    parts += [f"<script>{_SCRIPT}</script>", "</body></html>", ""]
    return "\n".join(parts)


def best_rows(rows: Sequence[Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """The row with the lowest score on each scenario (the first of equals)."""
    best: dict[str, Mapping[str, Any]] = {}
    for row in rows:
        current = best.get(row["scenario"])
        if current is None or row["score"] < current["score"]:
            best[row["scenario"]] = row
    return best


def motion_pictures(
    rows: Sequence[Mapping[str, Any]], scenarios: Mapping[str, Any]
) -> dict[str, tuple[bytes, str]]:
    """The motion diagram of the best row's sequence on each scenario, as PNG bytes and a
    caption. ``scenarios`` maps a scenario id to its :class:`~ua_env.scenarios.scenario.Scenario`;
    the sequence is replayed with :func:`ua_env.simulate`."""
    from ua_env.rollouts.simulate import simulate
    from ua_env.viz.plotting import plot_motion_diagram

    pictures = {}
    with tempfile.TemporaryDirectory(prefix="ua-report-") as folder:
        for scenario_id, row in best_rows(rows).items():
            if scenario_id not in scenarios:
                continue
            result = simulate(scenarios[scenario_id], row["sequence"])
            seed = "" if row["seed"] is None else f", seed {row['seed']}"
            title = f"{scenario_id}: best of the board ({row['solver']}{seed})"
            name = f"{safe_file_name(scenario_id)}.png"  # an id is a label, never a path
            # 110 dpi: the diagram's text stays legible at the page's width (at 80 it
            # was ~5 px); the page shows it at its natural size, at most the page's width
            path = plot_motion_diagram(result, Path(folder) / name, title=title, dpi=110)
            caption = (f"{scenario_id}: best sequence ({row['solver']}{seed}), "
                       f"{result.outcome.label}, score {result.score:.6g}; sequence "
                       f"{json.dumps(row['sequence'])}")  # fmt: skip
            pictures[scenario_id] = (path.read_bytes(), caption)
    return pictures


def write_report(path: str | Path, **parts: Any) -> Path:
    """Write :func:`render_html` of ``parts`` to ``path`` atomically."""
    return atomic_write_text(path, render_html(**parts))
