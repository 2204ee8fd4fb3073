"""The leaderboard report's parts on hand-made data (docs/leaderboard.md): the palette, the
header of how a board was made, the ranking's details and its summary sentence, intervals
below 3 seeds, the pooling of a scenario's levels, the eval curve with one point and the
conclusions of ua-reproduce. The whole report of a real run: test_board_report.py."""

from __future__ import annotations

import numpy as np
import pytest

from optimizers.benchmark.leaderboard.columns import RANKING, RANKING_ROBUST, scenario_columns
from optimizers.benchmark.leaderboard.provenance import (
    board_header,
    header_lines,
    limit_of,
    start_run,
    stopped_by,
    stopped_by_limit,
)
from optimizers.benchmark.leaderboard.stats import summary_sentence
from optimizers.benchmark.palette import SOLVER_COLOURS, board_palette
from optimizers.benchmark.rliable_stats import pool_columns, render_markdown


def test_palette_is_stable_distinct_and_keyed_by_name():
    a = board_palette(["receding", "ga", "constant", "ompl-est", "ompl-rrt", "ompl-kpiece"])
    b = board_palette(["ompl-kpiece", "receding"])
    assert a["receding"] == b["receding"] == SOLVER_COLOURS["receding"]
    assert a["ompl-kpiece"] == b["ompl-kpiece"]
    assert len(set(SOLVER_COLOURS.values())) == len(SOLVER_COLOURS)
    many = board_palette([f"x{i}" for i in range(12)] + ["ga", "ga[budget=300]"])
    assert len(set(many.values())) == len(many)  # distinct within a board of 14
    assert many["ga"] == SOLVER_COLOURS["ga"] != many["ga[budget=300]"]


def test_rows_are_read_defensively_for_limits_and_stops():
    assert limit_of({"settings": {"time_limit": 5.0}}) == 5.0
    assert limit_of({"time_limit": 2, "settings": {}}) == 2.0
    assert limit_of({"settings": {}}) is None
    assert stopped_by({"capped": True}) == "time_limit" and stopped_by({}) == "budget"
    assert stopped_by({"stopped_by": "time_limit"}) == "time_limit"
    assert stopped_by_limit({"stopped_by": "time_limit"}) and not stopped_by_limit({})


def test_header_states_every_fact():
    rows = [{"kind": "run", "solver": "ompl-rrt", "budget": 100,
             "settings": {"time_limit": 5.0}, "capped": True},
            {"kind": "run", "solver": "ompl-rrt", "budget": 100,
             "settings": {"time_limit": 5.0}, "stopped_by": "budget"},
            {"kind": "run", "solver": "ga", "budget": 100, "settings": {}}]  # fmt: skip
    made = board_header(rows, start_run(["--budget", "100", "--out", "a b"]))
    assert made["command"] == "ua-leaderboard --budget 100 --out 'a b'"
    assert made["wall_time"] is not None and made["machine"]["cpu_count"] >= 1
    labels = dict(header_lines(made))
    assert {"date", "command", "project", "machine", "load average (1, 5, 15 min)",
            "total wall time", "packages"} <= set(labels)  # fmt: skip
    assert "wall-time limit 5 s; 1 of 2 rows stopped by it" in labels["solver ompl-rrt"]
    assert "no wall-time limit" in labels["solver ga"]
    assert "numpy" in labels["packages"]
    unrecorded = dict(header_lines(board_header(rows, None)))
    assert unrecorded["command"].startswith("not recorded")


def _stats(runs: int, x: float = 0.9, y: float = 0.5, width: float = 0.01) -> dict:
    def entry(v):
        return {"IQM": {"value": v, "low": v - width, "high": v + width}, "runs": runs,
                "scenarios": 2}  # fmt: skip

    return {"order": ["a", "b"], "entries": {"a": entry(x), "b": entry(y)},
            "improvement": [{"x": "a", "y": "b", "probability": 0.9, "low": 0.8, "high": 1.0}],
            "metrics": ["IQM"], "reps": 10, "seed": 0}  # fmt: skip


def test_summary_says_who_wins_by_how_much_or_that_the_seeds_cannot_tell():
    ranking = [{"solver": "a", "mean_rank": 1.0}, {"solver": "b", "mean_rank": 2.0}]
    won = summary_sentence(ranking, _stats(5))
    assert won.startswith("a wins") and "0.900" in won and "[0.89, 0.91]" not in won
    assert "[0.890, 0.910]" in won and "P(a > b) = 0.90 [0.80, 1.00]" in won
    few = summary_sentence(ranking, _stats(2))
    assert "cannot tell" in few and "[" not in few
    close = _stats(5, 0.9, 0.89, width=0.05)
    close["improvement"][0].update(low=0.4)
    assert "cannot tell them apart" in summary_sentence(ranking, close)
    assert "no interval" in summary_sentence(ranking, None)


def test_intervals_below_three_seeds_are_undefined_never_x_x():
    stats = _stats(2, width=0.0)
    stats["improvement"].append({"x": "b", "y": "a", "probability": 0.1, "low": 0, "high": 0.2})
    text = render_markdown(stats, {"s": 1.0})
    assert "undefined" in text and "[0.900, 0.900]" not in text
    row = {"solver": "a", "score_iqm": 0.9, "score_low": None, "score_high": None}
    assert "undefined" in RANKING[2].text(row)
    aggregate = {"score_mean": 5.0, "score_ci95": 1.0, "runs": 2, "kind": "run"}
    assert "undefined" in scenario_columns(False)[3].text(aggregate)
    assert "± 1" in scenario_columns(False)[3].text({**aggregate, "runs": 3})


def test_a_scenario_on_several_levels_is_one_column():
    matrices = {"a": np.array([[1.0, 0.5, 0.2], [1.0, 0.7, 0.2]])}
    groups = {"p-1pct": "p/paper", "p-5pct": "p/paper", "q-1pct": "q/paper"}
    pooled, names = pool_columns(matrices, ["p-1pct", "p-5pct", "q-1pct"], groups)
    assert names == ["p/paper", "q/paper"]
    np.testing.assert_allclose(pooled["a"], [[0.75, 0.2], [0.85, 0.2]])
    same, names = pool_columns(matrices, ["x", "y", "z"], {})
    assert names == ["x", "y", "z"] and same["a"] is matrices["a"]
    assert len(RANKING_ROBUST) == len(RANKING) + 2


def test_eval_curve_with_one_point_says_so(tmp_path):
    pytest.importorskip("matplotlib")
    from ua_env.viz.run_figures import eval_curve_figure

    figure = eval_curve_figure([{"timesteps": 100, "mean_score": 3.33269e8,
                                 "best_score": 3.33269e8, "success_rate": 0.0}])  # fmt: skip
    axes = figure.axes[0]
    assert axes.get_yscale() == "linear"
    figure.canvas.draw()
    labels = [t.get_text() for t in axes.get_yticklabels() if t.get_text()]
    assert len(labels) == len(set(labels))  # no label repeated
    assert any("one evaluation" in t.get_text() for t in axes.texts)


def _run(seed, error, energy, outcome="completed"):
    class Result:
        history = [(10, 9.0), (50, energy), (100, energy)]

    return {"seed": seed, "max_error": error, "energy": energy, "clearance": 0.01,
            "outcome": outcome, "evaluations": 100, "result": Result()}  # fmt: skip


def test_reproduce_conclusions_follow_the_data():
    from optimizers.cli.reproduce import conclusions

    one = conclusions([_run(0, 0.05, 1e6)], [_run(0, 0.2, 2e6)], 20, 10)
    text = "\n".join(one)
    assert "too few for conclusions" in text
    assert "Different seeds" not in text and "CTM's spread" not in text
    assert "do not overlap" not in text and "the search had settled" not in text
    assert "0.0500 rad" in text and "0.2000 rad" in text
    vsdm = [_run(s, 0.05, 1e6 * (1 + 0.001 * s)) for s in range(3)]
    ctm = [_run(s, 0.1 + 0.05 * s, 2e6 * (1 + 0.2 * s)) for s in range(3)]
    text = "\n".join(conclusions(vsdm, ctm))
    assert "The ranking agrees" in text and "Different seeds agree for VSDM" in text
    assert "CTM's spread is wider" in text and "too few" not in text
    worse = "\n".join(conclusions(ctm, vsdm))
    assert "does not agree" in worse and "do not agree for VSDM" in worse
