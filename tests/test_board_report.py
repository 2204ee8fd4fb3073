"""The leaderboard's report end to end: a real run (two scenarios of ua-bench-v1, random
and constant, three seeds, a tiny budget), then its histories, anytime curves, rliable
statistics, OMPL database and ``leaderboard.html`` in a real headless Chromium.

The two scenarios are played with ``goal_tolerance = inf`` (a suite file written here under
the name and version of ua-bench-v1): at a budget of 40 no run of these solvers reaches the
0.05 rad goal, and the statistics, which count only goal-reaching runs
(docs/outcomes.md), would all be 0. With every completed run counted, they are not."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import urllib.parse
from pathlib import Path

import numpy as np
import pytest
from helpers_solvers import REPO_ROOT

from optimizers.benchmark.leaderboard import RESULTS_FILE
from optimizers.benchmark.leaderboard.ompl_db import OMPL_SCHEMA
from optimizers.benchmark.leaderboard.provenance import limit_of
from optimizers.benchmark.suite import SUITE_V1, Suite, load_suite, write_suite
from optimizers.cli.leaderboard import main
from optimizers.common.run_files import markdown_text

pytest.importorskip("rliable", reason='the report needs rliable: pip install "ua-env[stats]"')
pytest.importorskip("matplotlib", reason='the report figures need matplotlib: "ua-env[ga]"')

SCENARIOS = ("paper", "random-00")
SOLVERS = ("constant", "random")
SEEDS = (0, 1, 2)
BUDGET = 40
def lenient_suite():
    """The two scenarios of ua-bench-v1, every completed run counted as reaching the goal."""
    suite = load_suite(SUITE_V1).select(list(SCENARIOS))
    entries = tuple(
        dataclasses.replace(e, scenario=dataclasses.replace(e.scenario, goal_tolerance=math.inf))
        for e in suite.entries
    )
    return Suite(suite.name, suite.version, entries)


SUITE_FILE = Path(tempfile.mkdtemp(prefix="board-suite-")) / "ua-bench-v1-lenient.toml"
write_suite(lenient_suite(), SUITE_FILE)
OPTIONS = ("--suite", str(SUITE_FILE),
           "--scenarios", ",".join(SCENARIOS), "--solvers", ",".join(SOLVERS),
           "--seeds", ",".join(map(str, SEEDS)), "--budget", str(BUDGET),
           "--solver-settings", '{"random": {"batch_size": 8}}', "--stats-reps", "200",
           "--workers", "2")  # fmt: skip
FIGURES = ("leaderboard-rliable.png", "leaderboard-profiles.png", "leaderboard-improvement.png",
           "anytime-evaluations.png", "anytime-time.png")  # fmt: skip
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]  # fmt: skip


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board") / "lb"
    db = out.parent / "bench.db"
    done = subprocess.run(
        [sys.executable, "-m", "optimizers.cli.leaderboard", *OPTIONS, "--out", str(out),
         "--export-ompl-db", str(db)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    data = json.loads((out / "leaderboard.json").read_text())
    return out, db, rows, data


def test_rows_store_the_history_with_wall_times(board):
    _, _, rows, _ = board
    assert len(rows) == len(SCENARIOS) * len(SOLVERS) * len(SEEDS)
    for row in rows:
        history = row["history"]
        evaluations = [e for e, _, _ in history]
        best = [b for _, b, _ in history]
        seconds = [t for _, _, t in history]
        assert history[-1][:2] == [row["evaluations"], row["score"]]
        assert evaluations == sorted(set(evaluations))
        assert all(b < a for a, b in zip(best[:-1], best[1:-1], strict=False))  # improvements
        assert best[-1] <= best[-2] if len(best) > 1 else True
        assert seconds == sorted(seconds) and 0 <= seconds[0] and seconds[-1] <= row["wall_time"]
    random_rows = [r for r in rows if r["solver"] == "random"]
    assert {r["history"][0][0] for r in random_rows} == {8}  # the first batch of 8
    assert {r["history"][-1][0] for r in random_rows} == {BUDGET}


def test_every_figure_and_the_report_are_written(board):
    out, _, _, data = board
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == PNG_MAGIC, name
    assert (out / "leaderboard.html").stat().st_size > 0
    markdown = (out / "leaderboard.md").read_text()
    assert "## Suite statistics (rliable)" in markdown
    assert markdown.index("## Suite statistics") < markdown.index("## Versions")
    assert set(data["rliable"]["entries"]) == set(SOLVERS)
    assert set(data["best_known_energy"]) == set(SCENARIOS)


def test_best_known_and_scores_follow_the_rows(board):
    _, _, rows, data = board
    for scenario_id in SCENARIOS:
        energies = [r["energy"] for r in rows
                    if r["scenario"] == scenario_id and r["reached_goal"]]  # fmt: skip
        assert data["best_known_energy"][scenario_id] == min(energies)
    # constant plays the same sequences whatever the seed: its runs agree, so its
    # bootstrap interval has no width
    iqm = data["rliable"]["entries"]["constant"]["IQM"]
    assert iqm["low"] == pytest.approx(iqm["value"]) == pytest.approx(iqm["high"])


def test_anytime_curves_end_at_the_median_of_the_final_scores(board):
    _, _, rows, data = board
    curves = data["anytime"]
    for scenario_id in SCENARIOS:
        for solver in SOLVERS:
            finals = [r["score"] for r in rows
                      if r["scenario"] == scenario_id and r["solver"] == solver]  # fmt: skip
            for axis in ("evaluations", "seconds"):
                curve = curves[axis][scenario_id][solver]
                assert curve["runs"] == len(SEEDS)
                assert curve["median"][-1] == pytest.approx(np.median(finals))
                assert curve["low"][-1] == pytest.approx(np.percentile(finals, 25))
                bands = zip(curve["low"], curve["median"], curve["high"], strict=True)
                assert all(lo <= m <= hi for lo, m, hi in bands)
                assert np.all(np.diff(curve["median"]) <= 0)  # a best so far never worsens
        end = max(r["evaluations"] for r in rows if r["scenario"] == scenario_id)
        assert curves["evaluations"][scenario_id]["random"]["x"][-1] == pytest.approx(end)


def test_rows_without_history_still_load(board, tmp_path):
    out, _, rows, _ = board
    old = tmp_path / "old"
    old.mkdir()
    stripped = [{k: v for k, v in r.items() if k != "history"} for r in rows]
    (old / RESULTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in stripped))
    assert main([*OPTIONS, "--out", str(old), "--quiet"]) == 0  # no job to run
    data = json.loads((old / "leaderboard.json").read_text())
    assert data["anytime"]["evaluations"] == {} and data["anytime"]["seconds"] == {}
    assert set(data["rliable"]["entries"]) == set(SOLVERS)
    assert not (old / "anytime-evaluations.png").exists()


# -- the OMPL benchmark database ----------------------------------------------------------


def columns(connection, table):
    return [(c[1], c[2]) for c in connection.execute(f"PRAGMA table_info({table})")]


def test_ompl_database_holds_every_run_and_its_progress(board):
    _, db, rows, _ = board
    with sqlite3.connect(db) as c:
        experiments = c.execute("SELECT id, name, runcount, budget FROM experiments").fetchall()
        assert [(name, n, b) for _, name, n, b in experiments] == [
            (f"ua-bench-v1 v1: {s}", len(SEEDS), BUDGET) for s in SCENARIOS
        ]
        planners = dict(c.execute("SELECT name, id FROM plannerConfigs").fetchall())
        assert set(planners) == set(SOLVERS)
        names = {i: name.split(": ")[1] for i, name, _, _ in experiments}
        stored = c.execute(
            "SELECT experimentid, plannerid, seed, time, solved, best_cost, evaluations, id "
            "FROM runs"
        ).fetchall()
        assert len(stored) == len(rows)
        by_id = {v: k for k, v in planners.items()}
        for experiment, planner, seed, time, solved, cost, evaluations, run in stored:
            row = next(r for r in rows if r["scenario"] == names[experiment]
                       and r["solver"] == by_id[planner] and r["seed"] == seed)  # fmt: skip
            assert (time, cost, evaluations) == (row["wall_time"], row["score"],
                                                 row["evaluations"])  # fmt: skip
            assert solved == (row["outcome"] == "completed")
            progress = c.execute("SELECT iterations, best_cost, time FROM progress WHERE "
                                 "runid = ? ORDER BY time", (run,)).fetchall()  # fmt: skip
            assert [list(p) for p in progress] == row["history"]
        status = dict(c.execute("SELECT value, description FROM enums WHERE name='status'"))
        assert status[6] == "Exact solution"


def test_ompl_database_has_ompls_schema_and_ompls_views_read_it(board, tmp_path):
    ompl_tools = pytest.importorskip("ompl.tools", reason="OMPL (the planning extra) is needed")
    _, db, _, _ = board
    reference = tmp_path / "ompl.db"
    ompl_tools.readBenchmarkLog(str(reference), [], False)  # OMPL's own CREATE statements
    with sqlite3.connect(reference) as ref, sqlite3.connect(db) as ours:
        for table in ("experiments", "plannerConfigs", "enums", "runs", "progress"):
            theirs = columns(ref, table)
            assert columns(ours, table)[: len(theirs)] == theirs, table
    copy = tmp_path / "copy.db"
    shutil.copy(db, copy)
    ompl_tools.computeViews(str(copy), False)
    with sqlite3.connect(copy) as c:
        best = c.execute("SELECT plannerid, avg_solved FROM bestPlannerConfigs").fetchall()
    assert len(best) == len(SOLVERS)
    assert OMPL_SCHEMA.count("CREATE TABLE") == 5


# -- leaderboard.html in a browser --------------------------------------------------------


def launch_chromium(playwright):
    """Debian's Chromium (or $UA_CHROMIUM), or a skip that says why there is none."""
    executable = os.environ.get("UA_CHROMIUM") or shutil.which("chromium")
    if executable is None:
        pytest.skip("no Chromium to test leaderboard.html: apt-get install -y chromium")
    try:
        return playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
    except Exception as exc:  # the browser exists but cannot start here
        pytest.skip(f"Chromium at {executable} does not start: {str(exc).splitlines()[0]}")


def test_report_in_a_browser_shows_tables_figures_and_sorts(board, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")
    out, _, rows, _ = board
    with sync_api.sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            fetched = []
            page.on("request", lambda request: fetched.append(request.url))
            page.goto((out / "leaderboard.html").as_uri())
            page.wait_for_load_state("load")
            # nothing but the file itself and its data: URIs is ever requested
            assert [u for u in fetched if not u.startswith(("file:", "data:"))] == []

            tables = page.eval_on_selector_all("table.sortable", "ts => ts.map(t => t.id)")
            assert tables == ["ranking", "rliable", *(f"scenario-{s}" for s in SCENARIOS)]
            ranking = page.eval_on_selector_all(
                "#ranking tbody tr td:nth-child(2)", "cells => cells.map(c => c.textContent)"
            )
            assert sorted(ranking) == sorted(SOLVERS)

            widths = page.eval_on_selector_all("img", "imgs => imgs.map(i => i.naturalWidth)")
            assert len(widths) == len(FIGURES) + len(SCENARIOS)  # + a motion per scenario
            assert all(w > 0 for w in widths), widths
            sources = page.eval_on_selector_all("img", "imgs => imgs.map(i => i.src)")
            assert all(s.startswith("data:image/png;base64,") for s in sources)

            # every figure decodes
            decoded = page.evaluate("Promise.all(Array.from(document.images).map("
                                    "i => i.decode().then(() => i.naturalWidth)))")  # fmt: skip
            assert len(decoded) == len(widths) and all(w > 0 for w in decoded)

            check_header(page)
            check_colours(page, out)
            check_links(page, out)

            # sort the paper table by E (column 5, after #, solver, seeds and score):
            # ascending, then descending
            header = page.locator("#scenario-paper th").nth(4)
            assert header.text_content() == "E"
            energies = sorted(
                {r["solver"]: np.mean([x["energy"] for x in rows if x["solver"] == r["solver"]
                                       and x["scenario"] == "paper"]) for r in rows}.items(),
                key=lambda item: item[1],
            )  # fmt: skip
            expected = [solver for solver, _ in energies]

            def solvers_in_order():
                return page.eval_on_selector_all(
                    "#scenario-paper tbody tr td:nth-child(2)",
                    "cells => cells.map(c => c.textContent)",
                )

            header.click()
            assert header.get_attribute("aria-sort") == "ascending"
            assert solvers_in_order() == expected
            header.click()
            assert header.get_attribute("aria-sort") == "descending"
            assert solvers_in_order() == expected[::-1]
            # and by name: a text column sorts alphabetically
            page.locator("#scenario-paper th").nth(1).click()
            assert solvers_in_order() == sorted(SOLVERS)

            shot = tmp_path / "leaderboard.png"
            page.screenshot(path=str(shot), full_page=True)
            assert shot.read_bytes()[:8] == PNG_MAGIC
        finally:
            browser.close()


def check_header(page):
    """How the board was made: each fact on the page, with what it must say."""
    facts = dict(page.eval_on_selector_all(
        "table.facts tr", "rows => rows.map(r => [r.dataset.fact, r.children[1].textContent])"
    ))  # fmt: skip
    assert re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", facts["date"]), facts["date"]
    command = facts["command"]
    assert command.startswith("ua-leaderboard ") and f"--budget {BUDGET}" in command
    assert re.search(r"ua-env \S+, commit [0-9a-f]{40}", facts["project"]), facts["project"]
    assert re.search(r": \d+ CPUs, \S", facts["machine"]), facts["machine"]
    assert re.search(r"start \d+\.\d\d / .*; end \d+\.\d\d", facts["load-average"])
    assert re.match(r"\d+\.\d s", facts["total-wall-time"]), facts["total-wall-time"]
    for package in ("numpy", "numba", "rliable"):
        assert package in facts["packages"]
    for solver in SOLVERS:
        text = facts[f"solver-{solver}"]
        assert f"budget {BUDGET} evaluations" in text and "rows" in text, text
    assert page.locator("#summary").text_content().strip()


def check_colours(page, out):
    """The palette the page records is the JSON's, one distinct colour per solver, and
    every figure of the solvers draws each of its solvers in that solver's colour."""
    palette = json.loads(page.locator("#palette").text_content())
    assert palette == json.loads((out / "leaderboard.json").read_text())["palette"]
    assert set(palette) == set(SOLVERS) and len(set(palette.values())) == len(palette)
    counts = page.evaluate(
        """palette => Array.from(document.querySelectorAll("figure[data-solvers]")).map(f => {
          const img = f.querySelector("img"), c = document.createElement("canvas");
          c.width = img.naturalWidth; c.height = img.naturalHeight;
          const g = c.getContext("2d"); g.drawImage(img, 0, 0);
          const px = g.getImageData(0, 0, c.width, c.height).data, found = {};
          for (const name of JSON.parse(f.dataset.solvers)) {
            const h = palette[name], r = parseInt(h.slice(1, 3), 16),
                  gr = parseInt(h.slice(3, 5), 16), b = parseInt(h.slice(5, 7), 16);
            let n = 0;
            for (let i = 0; i < px.length; i += 4)
              if (Math.abs(px[i] - r) < 4 && Math.abs(px[i + 1] - gr) < 4 &&
                  Math.abs(px[i + 2] - b) < 4) n++;
            found[name] = n;
          }
          return [f.dataset.figure, found];
        })""",
        palette,
    )
    names = [name for name, _ in counts]
    assert {"intervals", "profiles", "evaluations", "seconds"} <= set(names), names
    for name, found in counts:
        assert set(found) == set(SOLVERS), (name, found)
        assert all(n >= 20 for n in found.values()), (name, found)


def check_links(page, out):
    """The data links resolve to files beside the page."""
    hrefs = page.eval_on_selector_all("a.data-link", "links => links.map(a => a.href)")
    names = {Path(urllib.parse.urlparse(h).path).name for h in hrefs}
    assert {"results.jsonl", "leaderboard.csv", "leaderboard.json", "leaderboard.md"} <= names
    for href in hrefs:
        path = Path(urllib.parse.unquote(urllib.parse.urlparse(href).path))
        assert path.is_file(), href
        assert path.parent in (out.resolve(), out) or href.endswith(".db"), href


def test_the_header_json_and_markdown_state_how_the_board_was_made(board):
    out, db, rows, data = board
    made = data["made"]
    assert made["command"].startswith("ua-leaderboard ") and made["wall_time"] > 0
    assert made["machine"]["cpu_count"] >= 1 and made["machine"]["cpu_model"]
    assert len(made["load_start"]) == 3 and len(made["load_end"]) == 3
    assert {s["solver"] for s in made["solvers"]} == set(SOLVERS)
    markdown = (out / "leaderboard.md").read_text()
    assert "## How this board was made" in markdown and made["command"] in markdown
    assert markdown_text(data["summary"]) in markdown  # names escaped as Markdown text
    ranking = {r["solver"]: r for r in data["ranking"]}
    for solver in SOLVERS:
        r = ranking[solver]
        assert r["budget"] == BUDGET and 0 < r["evaluations_share"] <= 1
        assert r["score_low"] <= r["score_iqm"] <= r["score_high"]  # 3 seeds: defined
        assert 0 <= r["success_rate"] <= 1
    with sqlite3.connect(db) as c:
        for name, host, cpu, limit in c.execute(
            "SELECT name, hostname, cpuinfo, timelimit FROM experiments"
        ):
            assert host == made["machine"]["hostname"] and "CPUs" in cpu
            # the planners' wall-time limit (0: none), never the longest run's wall time
            limits = [limit_of(r) for r in rows if r["scenario"] == name.split(": ")[1]]
            assert limit == max([x for x in limits if x is not None], default=0.0)


def test_a_stored_best_known_energy_is_the_numerator(board, tmp_path):
    from optimizers.benchmark.leaderboard import write_outputs
    from optimizers.benchmark.suite import BestKnown

    _, _, rows, data = board
    suite = lenient_suite()
    stored_value = data["best_known_energy"]["paper"] / 2  # a best far below the board's
    record = BestKnown(stored_value, (2,) * 20, "receding", 5000, (0,), "2026-12-16")
    paper = dataclasses.replace(suite["paper"], best_known=record)
    suite = Suite(suite.name, suite.version, (paper, suite["random-00"]))
    again = write_outputs(rows, suite, tmp_path, stats_reps=50)
    assert again["best_known_energy"] == {**data["best_known_energy"], "paper": stored_value}
    # every score on paper halves: no run reaches the stored best any more
    assert again["rliable"]["entries"]["constant"]["mean"]["value"] < (
        data["rliable"]["entries"]["constant"]["mean"]["value"]
    )
