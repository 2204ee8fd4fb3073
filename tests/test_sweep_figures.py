"""ua_env.viz.sweep_figures: the robustness sweep's figures are written, and their legend,
however many entrants and however long their labels, covers neither the bars and lines
nor the title (docs/robustness.md, "The robustness track: ``ua-robust-v2``")."""

from __future__ import annotations

import pytest

import ua_env
from ua_env.viz.sweep_figures import _criterion_figure, _summary_figure, write_sweep_figures

pytest.importorskip("matplotlib")

PHYSICAL = ua_env.load_scenario("paper").with_plant("physical")
GOAL_PLAN = [int(c) for c in "21222120202112200201"]  # reaches the goal at small delays


@pytest.fixture(scope="module")
def board():
    """A board's eight entrants with settings-long labels, swept on the delays only (five
    runs each); most score near 1, where a legend inside the axes used to sit on the bars."""
    sweep = ua_env.robustness_sweep(GOAL_PLAN, PHYSICAL, criteria=["delay"])
    labels = ["ga[population=20,robust={...}]", "receding[robust={...}]", "ga[population=20]",
              "mpc", "ppo[model_path=runs/ppo-robust-paper-seed0/best_model.pt]", "random",
              "receding[defaults]", "constant"]  # fmt: skip
    return {label: sweep for label in labels}


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


BUILDERS = {"delay": lambda r: _criterion_figure(r, "delay", None),
            "summary": lambda r: _summary_figure(r, None)}  # fmt: skip


@pytest.mark.parametrize("build", BUILDERS.values(), ids=BUILDERS.keys())
def test_the_legend_lies_beside_the_axes_and_below_the_title(board, build):
    figure = build(board)
    figure.draw_without_rendering()  # runs the constrained layout
    renderer = figure.canvas.get_renderer()
    (legend,) = figure.legends
    box = legend.get_window_extent(renderer)
    (ax,) = figure.axes
    assert len(legend.get_texts()) == len(board)
    assert not _overlap(box, ax.get_window_extent(renderer))
    assert not _overlap(box, figure._suptitle.get_window_extent(renderer))
    assert box.x1 <= figure.bbox.x1 and box.y0 >= figure.bbox.y0  # and inside the figure


def test_every_criterion_run_and_the_summary_are_written(board, tmp_path):
    paths = write_sweep_figures(board, tmp_path)
    assert [p.name for p in paths] == ["sweep-delay.png", "sweep-summary.png"]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_board_figure_fits_entries_named_by_their_settings(tmp_path):
    """``leaderboard.png`` of a board whose entries carry a robust objective's settings (a
    JSON object in the name): the legend names them shortened, and the figure is laid out
    (at full length the legend outgrew it and the layout gave up, cutting names and ticks)."""
    import io
    import warnings

    from optimizers.benchmark.leaderboard.report import leaderboard_figure

    robust = ('{"clearance_margin":0.005,"models":4,"uncertainty":{"com":0.05,"inertias":0.05,'
              '"lengths":0.05,"masses":0.05,"q_noise":0.001,"qd_noise":0.01}}')  # fmt: skip
    entries = ["constant", f"ga[population=20,robust={robust}]", "ga[population=20]",
               f"receding[robust={robust}]", "receding[defaults]"]  # fmt: skip
    scenarios = ["paper-physical", "first-circle-physical", "middle-circle-physical"]
    aggregates = [{"solver": e, "scenario": s, "score_mean": 1.0 + i + j}
                  for i, e in enumerate(entries) for j, s in enumerate(scenarios)]  # fmt: skip
    figure = leaderboard_figure(aggregates, scenarios)
    names = [t.get_text() for t in figure.axes[0].get_legend().get_texts()]
    assert names == sorted(["constant", "ga[population=20,robust={…}]", "ga[population=20]",
                            "receding[robust={…}]", "receding[defaults]"])  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "constrained_layout not applied" is a UserWarning
        figure.savefig(io.BytesIO(), format="png", dpi=120)


def test_the_suite_statistics_figures_fit_entries_named_by_their_settings(tmp_path):
    """The rliable and anytime figures of such a board name the entries as the board's
    figure does: at full length the interval figure's tick labels and the profiles' legend
    squeezed the axes to nothing and matplotlib gave up the layout."""
    import warnings

    import numpy as np

    from optimizers.benchmark import anytime, rliable_stats
    from optimizers.benchmark.leaderboard.sweep_report import figure_labels

    pytest.importorskip("rliable")
    robust = ('{"clearance_margin":0.005,"models":4,"uncertainty":{"com":0.05,"inertias":0.05,'
              '"lengths":0.05,"masses":0.05,"q_noise":0.001,"qd_noise":0.01}}')  # fmt: skip
    entries = ["constant", f"ga[population=20,robust={robust}]", "ga[population=20]",
               f"receding[robust={robust}]"]  # fmt: skip
    rng = np.random.default_rng(0)
    stats = rliable_stats.suite_statistics(
        {e: rng.uniform(0.3 + 0.1 * i, 0.9, (3, 3)) for i, e in enumerate(entries)},
        reps=200, seed=0)  # fmt: skip
    curve = {"x": [1, 10, 100], "median": [3.0, 2.0, 1.5], "low": [3.0, 2.0, 1.4],
             "high": [3.1, 2.2, 1.6], "runs": 3}  # fmt: skip
    curves = {axis: {"paper-physical": dict.fromkeys(entries, curve)} for axis in anytime.AXES}
    names = figure_labels(entries)
    assert names[entries[1]] == "ga[population=20,robust={…}]"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "constrained_layout not applied" is a UserWarning
        rliable_stats.write_figures(stats, tmp_path, None, names)
        anytime.write_figures(curves, tmp_path, names=names)
    with pytest.warns(UserWarning, match="constrained_layout not applied"):
        rliable_stats.write_figures(stats, tmp_path, None)  # what the names prevent
