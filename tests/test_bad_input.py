"""Bad input, case by case: every case a one-line error naming the problem (exit 2 from the
commands), or, for valid extremes, a documented limit checked before any work starts.

The cases are those of the project's bad-input audit: unreadable and deeply nested files,
duplicate keys, absurd GA sizes, extreme finite values, resource guards, silent coercions,
help texts, and the figures' layout defects.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from optimizers.cli import leaderboard as leaderboard_cli
from optimizers.cli import replay as replay_module
from optimizers.cli import reproduce, train_ga
from ua_env.io.memory import ResourceLimitError, available_memory, check_allocation
from ua_env.io.text_input import MAX_NESTING, parse_json, parse_toml
from ua_env.scenarios.bounds import MAX_CONTROLLERS, MAX_OBSTACLES, MAX_STEPS
from ua_env.scenarios.parts import MAX_MAGNITUDE
from ua_env.scenarios.scenario import Scenario, ScenarioError, load_scenario, save_scenario

PAPER = load_scenario("paper")
DEEP = 5_000


def paper_dict() -> dict:
    return PAPER.to_dict()


def deep_toml() -> str:
    return 'name = "x"\nvalue = ' + "[" * DEEP + "]" * DEEP + "\n"


def deep_json() -> str:
    return "[" * DEEP + "]" * DEEP


def one_line_error(err: str, prog: str) -> str:
    """The error line of a command's stderr, checked: no traceback, the line names prog."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[-1].startswith(f"{prog}: error: "), err
    return lines[-1]


def exit_2(main, argv, capsys) -> str:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    return capsys.readouterr().err


# -- 1. unreadable files: non-UTF-8, nested 5,000 deep, a directory, a symlink loop ------


def _bad_scenario_files(folder: Path) -> dict[str, tuple[Path, str]]:
    non_utf8 = folder / "latin1.toml"
    non_utf8.write_bytes(b'name = "caf\xe9"\n')
    deep = folder / "deep.toml"
    deep.write_text(deep_toml(), encoding="utf-8")
    directory = folder / "adir.toml"
    directory.mkdir()
    loop = folder / "loop.toml"
    os.symlink(loop, loop)
    return {
        "non-utf8": (non_utf8, "not UTF-8 text: byte 0xe9"),
        "nested": (deep, f"at most {MAX_NESTING} are allowed"),
        "directory": (directory, "is a directory, not a file"),
        "symlink loop": (loop, "symbolic link loop"),
    }


BAD_FILES = ["non-utf8", "nested", "directory", "symlink loop"]


@pytest.mark.parametrize("case", BAD_FILES)
def test_load_scenario_names_why_a_file_cannot_be_read(case, tmp_path):
    path, message = _bad_scenario_files(tmp_path)[case]
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


@pytest.mark.parametrize("case", BAD_FILES)
def test_train_ga_scenario_file_exits_2(case, tmp_path, capsys):
    path, message = _bad_scenario_files(tmp_path)[case]
    err = exit_2(train_ga.main, ["--scenario", str(path)], capsys)
    line = one_line_error(err, "ua-train-ga")
    assert "--scenario" in line and message in line and "does not exist" not in line


@pytest.mark.parametrize("case", ["non-utf8", "nested"])
def test_train_ppo_scenario_file_exits_2(case, tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    from optimizers.cli import train_ppo

    path, message = _bad_scenario_files(tmp_path)[case]
    err = exit_2(train_ppo.parse_args, ["--scenario", str(path)], capsys)
    assert message in one_line_error(err, "ua-train-ppo")


@pytest.mark.parametrize("case", BAD_FILES)
def test_leaderboard_suite_file_exits_2_in_one_line(case, tmp_path, capsys):
    path, message = _bad_scenario_files(tmp_path)[case]
    err = exit_2(leaderboard_cli.main, ["--suite", str(path)], capsys)
    assert err.count("\n") == 1 and "usage" not in err  # the message alone, no usage block
    assert message in one_line_error(err, "ua-leaderboard")


def test_leaderboard_submission_nested_or_not_utf8_exits_2(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text(deep_json(), encoding="utf-8")
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"name": "caf\xe9"}')
    for path, message in ((deep, "levels deep"), (latin, "not UTF-8")):
        argv = ["--submission", str(path), "--out", str(tmp_path)]
        line = one_line_error(exit_2(leaderboard_cli.main, argv, capsys), "ua-leaderboard")
        assert "--submission" in line and message in line


def test_leaderboard_submission_with_a_duplicate_key_exits_2(tmp_path, capsys):
    path = tmp_path / "twice.json"
    path.write_text('{"name": "a", "name": "b", "sequences": {"paper": [2]}}', encoding="utf-8")
    err = exit_2(leaderboard_cli.main, ["--submission", str(path), "--out", str(tmp_path)], capsys)
    assert "gives the key 'name' twice" in one_line_error(err, "ua-leaderboard")


def test_leaderboard_solver_settings_nested_exits_2(tmp_path, capsys):
    settings = '{"ga": ' + "[" * DEEP + "]" * DEEP + "}"
    err = exit_2(
        leaderboard_cli.main,
        ["--solvers", "ga", "--solver-settings", settings, "--out", str(tmp_path)],
        capsys,
    )
    line = one_line_error(err, "ua-leaderboard")
    assert "--solver-settings" in line and "levels deep" in line


def test_replay_nested_or_not_utf8_input_exits_2(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text('{"scenario": ' + deep_json() + "}", encoding="utf-8")
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"scenario": "\xff"}')
    for path, message in ((deep, "levels deep"), (latin, "not UTF-8")):
        err = exit_2(replay_module.main, [str(path)], capsys)
        assert message in one_line_error(err, "ua-replay") and err.count("\n") == 1


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"a": 1, "a": 2}', "gives the key 'a' twice"),
        ('{"a": NaN}', "NaN is not a JSON number"),
        ('{"a": Infinity}', "Infinity is not a JSON number"),
        ("[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1), f"{MAX_NESTING + 1} levels deep"),
    ],
)
def test_parse_json_is_strict(text, message):
    with pytest.raises(ValueError, match=message):
        parse_json(text, "input")


def test_nesting_limit_counts_structure_not_strings():
    """Brackets inside strings (and TOML comments) are text, not nesting."""
    brackets = "[" * 500
    assert parse_json(json.dumps({"note": brackets}), "x") == {"note": brackets}
    text = f'a = "{brackets}"\nb = \'{brackets}\'\n# {brackets}\nc = [[1], [2]]\n'
    assert parse_toml(text, "x") == {"a": brackets, "b": brackets, "c": [[1], [2]]}
    exactly = "[" * MAX_NESTING + "]" * MAX_NESTING
    assert parse_json(exactly, "x") is not None


# -- 2. GA sizes, refused up front ----------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--pop", "2"], ["--pop must be at least 3", "elites", "got 2"]),
        (["--pop", "100000000000"], ["--pop must be at most 100,000"]),
        (["--pop", "1e11"], ["--pop", "'1e11'"]),
        (["--gens", "10000000"], ["--gens must be at most 1,000,000"]),
    ],
)
def test_reproduce_refuses_absurd_sizes_before_any_run(argv, words, tmp_path, capsys):
    out = tmp_path / "page.md"
    err = exit_2(reproduce.main, [*argv, "--out", str(out)], capsys)
    line = one_line_error(err, "ua-reproduce")
    for word in words:
        assert word in line
    assert not out.exists()


def test_ga_constructor_limits():
    from optimizers.solvers.ga import MAX_POPULATION, GeneticAlgorithm

    with pytest.raises(ValueError, match="room beside the 2 elites"):
        GeneticAlgorithm(population=2)
    with pytest.raises(ValueError, match="population must be an integer in"):
        GeneticAlgorithm(population=MAX_POPULATION + 1)
    assert GeneticAlgorithm(population=3).elites == 2


# -- 3. extreme finite values: bounded, the error names the field ---------------------------


def _with(**changes):
    def edit(data):
        for key, value in changes.items():
            table, _, field = key.rpartition(".")
            (data[table] if table else data)[field] = value
        return data

    return edit


EXTREMES = {
    "max_speed 1e308": (_with(**{"limits.max_speed": 1e308}), r"limits\.max_speed = 1e\+308"),
    "weights 1e308": (_with(weights=[1e308] * 6), r"weights\[0\] = 1e\+308"),
    "masses 1e300": (_with(**{"arm.masses": [1e300] * 3}), r"arm\.masses\[0\] = 1e\+300"),
    "inertia": (
        _with(**{"arm.masses": [1e90] * 3, "arm.lengths": [1e10] * 3, "arm.com": [5e9] * 3}),
        r"arm\.masses, arm\.lengths and arm\.inertias give the arm a moment of inertia",
    ),
    "score bound": (
        _with(weights=[1e95] * 6),
        r"weights, limits\.max_speed and limits\.max_angle_error give a failed rollout",
    ),
    "obstacle far away": (
        _with(obstacles=[{"shape": "circle", "center": [1e200, 0.0], "radius": 0.1}]),
        r"circle\.center\[0\] = 1e\+200",
    ),
}


@pytest.mark.parametrize("case", list(EXTREMES))
def test_extreme_values_are_refused_naming_the_field(case):
    edit, message = EXTREMES[case]
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(edit(paper_dict()))


def test_the_magnitude_limit_is_documented_and_reachable():
    """Just inside the limits, a scenario is accepted (and the bound is the one documented)."""
    assert MAX_MAGNITUDE == 1e100
    assert "1e100" in (Path(__file__).parents[1] / "docs" / "scenario_format.md").read_text()
    Scenario.from_dict(_with(weights=[1e90] * 6)(paper_dict()))
    Scenario.from_dict(_with(**{"arm.lengths": [1e10] * 3, "arm.com": [5e9] * 3})(paper_dict()))


# -- 4. resource guards, before the work ---------------------------------------------------


def _arm(joints: int, passive: int) -> dict:
    return {
        "masses": [1.0] * joints,
        "lengths": [0.1] * joints,
        "com": [0.05] * joints,
        "passive": list(range(passive)),
    }


def _many_joints(data):
    data["arm"] = _arm(30, 15)
    data["controller"] = {"kv": [1.0] * 30, "kp": [1.0] * 30}
    data.update(start=[0.0] * 60, goal=[0.0] * 60, weights=[1.0] * 60)
    data["obstacles"] = []
    return data


GUARDS = {
    "steps": (_with(time_step=1e-7), rf"100,000,000 steps per rollout; at most {MAX_STEPS:,}"),
    "controllers": (_many_joints, rf"C\(30, 15\) = 155,117,520 PSCs; at most {MAX_CONTROLLERS:,}"),
    "obstacles": (
        _with(obstacles=[{"shape": "circle", "center": [5.0, 5.0], "radius": 0.1}] * 100_000),
        rf"100,000 obstacles; at most {MAX_OBSTACLES:,}",
    ),
    "polygon vertices": (
        _with(
            obstacles=[
                {
                    "shape": "polygon",
                    "vertices": [
                        [5.0 + 0.1 * math.cos(a), 5.0 + 0.1 * math.sin(a)]
                        for a in np.linspace(0.0, 2.0 * math.pi, 1_500, endpoint=False)
                    ],
                }
            ]
        ),
        r"1,500 vertices; at most 1,000",
    ),
}


@pytest.mark.parametrize("case", list(GUARDS))
def test_resource_guards_refuse_before_work(case):
    edit, message = GUARDS[case]
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(edit(paper_dict()))


def test_simulate_batch_refuses_trajectories_beyond_the_memory():
    from ua_env import simulate_batch

    available = available_memory()
    if available is None:
        pytest.skip("this platform does not report its available memory")
    # A long horizon, so that the rows that fill the memory stay below the job-cost check's
    # cap on rows (10^6, ua_env.io.cost), which would refuse them first.
    long = dataclasses.replace(PAPER, horizon=40.0)
    per_row = 4 * (long.n_steps + 1) * 2 * long.n_joints
    rows = int(available // per_row) + 1  # their trajectories alone: all the memory there is
    assert rows < 10**6
    sequences = np.zeros((rows, long.n_intervals), dtype=np.int64)
    with pytest.raises(ResourceLimitError, match=rf"simulate_batch of {rows:,} rows with traj"):
        simulate_batch(long, sequences, trajectories=True)


def test_check_allocation_names_the_sizes():
    with pytest.raises(ResourceLimitError, match=r"22\.4 GiB, more than half of the 8\.0 GiB"):
        check_allocation("the trajectories", 4 * 10**6 * 1001 * 6, available=8 * 1024**3)
    check_allocation("a little", 1024, available=8 * 1024**3)


def test_replay_refuses_too_many_frames_and_huge_frames(tmp_path, capsys):
    fine = dataclasses.replace(PAPER, time_step=1e-4)  # N = 100,000 steps
    path = tmp_path / "result.json"
    path.write_text(
        json.dumps(
            {"scenario": fine.to_dict(), "virtual_force": True, "best": {"sequence": [2] * 20}}
        ),
        encoding="utf-8",
    )
    err = exit_2(replay_module.main, [str(path), "--out", str(tmp_path / "r.gif")], capsys)
    line = one_line_error(err, "ua-replay")
    assert "20,001 frames, at most 10,000" in line and "--every" in line
    err = exit_2(replay_module.main, [str(path), "--size", "50000"], capsys)
    assert "--size must be at most 4096" in one_line_error(err, "ua-replay")
    assert not (tmp_path / "r.gif").exists()


# -- 5. silent coercions -------------------------------------------------------------------


COERCIONS = {
    "horizon string": (_with(horizon="10"), r"horizon must be a number, got '10'"),
    "horizon bool": (_with(horizon=True), r"horizon must be a number, got True"),
    "string masses": (_with(**{"arm.masses": ["1", "1", "1"]}), r"arm\.masses must hold numbers"),
    "description int": (_with(description=5), r"description must be a string, got 5"),
    "gain string": (_with(**{"controller.kv": ["2", 2, 2]}), r"controller\.kv must hold numbers"),
}


@pytest.mark.parametrize("case", list(COERCIONS))
def test_no_silent_coercion_in_scenarios(case, tmp_path):
    edit, message = COERCIONS[case]
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(edit(paper_dict()))


def test_virtual_force_must_be_a_bool():
    from ua_env import advance_states, simulate, simulate_batch

    for call in (
        lambda: simulate(PAPER, [2] * 20, virtual_force="no"),
        lambda: simulate_batch(PAPER, np.full((2, 20), 2), virtual_force="no"),
        lambda: simulate_batch(PAPER, np.full((2, 20), 2), trajectories="yes"),
        lambda: advance_states(PAPER, [PAPER.start], 0, 2, virtual_force=1),
    ):
        with pytest.raises(TypeError, match=r"must be True or False, got"):
            call()


def test_a_huge_gene_is_reported_as_given():
    """A gene of 1e300 is a float, and said to be one (not cast to -9223372036854775808)."""
    import random

    from optimizers.solvers.base import Problem

    problem = Problem(PAPER, 10, True, np.random.default_rng(0), random.Random(0))
    genes = [[1e300] + [0] * 19]  # the GA hands its individuals over as np.asarray(lists)
    with pytest.raises(TypeError, match="dtype float64") as info:
        problem.evaluate(np.asarray(genes))
    assert "-9223372036854775808" not in str(info.value)


def test_env_reset_options_must_be_a_dict():
    import gymnasium as gym

    import ua_env  # noqa: F401  (registers the ids)

    env = gym.make("UnderactuatedAvoid-v0")
    with pytest.raises(TypeError, match=r"reset options must be a dict .* got 5 of type int"):
        env.reset(options=5)
    env.reset(options={})  # still fine
    env.close()


# -- 6. help texts --------------------------------------------------------------------------


def _help(main, capsys) -> str:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines


def test_train_ga_help_shows_defaults_and_describes_every_option(capsys):
    text = _help(train_ga.main, capsys)
    for words in ("(default: 100)", "(default: 300)", "(default: 10)", "(default: paper)",
                  "random seed", "(default: 0)", "checkpoint.json every GENS generations",
                  "output folder (default: runs/"):  # fmt: skip
        assert words in text, words


def test_reproduce_help_has_no_rst_and_describes_every_option(capsys):
    text = _help(reproduce.main, capsys)
    assert "``" not in text
    for words in ("--pop POP GA population", "--gens GENS GA generations",
                  "--out OUT the Markdown page", "(default: docs/reproduction.md)"):  # fmt: skip
        assert words in text, words


def test_leaderboard_argument_errors_are_one_line(capsys):
    err = exit_2(leaderboard_cli.main, ["--seeds", "x"], capsys)
    assert err.count("\n") == 1 and err.startswith("ua-leaderboard: error: argument --seeds")


# -- 7. figures ----------------------------------------------------------------------------


def _inside(figure, artist) -> bool:
    figure.draw_without_rendering()
    box = artist.get_window_extent()
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= figure.bbox.x1 and box.y1 <= figure.bbox.y1


def test_leaderboard_title_is_inside_the_figure():
    pytest.importorskip("matplotlib")
    from optimizers.benchmark.leaderboard.report import leaderboard_figure

    solvers = ["branch_and_bound", "constant", "ga", "random", "receding"]
    aggregates = [
        {"scenario": s, "solver": v, "score_mean": 100.0 + 37 * i + 11 * j}
        for i, v in enumerate(solvers)
        for j, s in enumerate(["paper", "paper-k50"])
    ]
    figure = leaderboard_figure(aggregates, ["paper", "paper-k50"])
    assert "Leaderboard" in figure._suptitle.get_text()
    assert _inside(figure, figure._suptitle)


def test_eval_curve_legend_names_the_success_rate_and_covers_no_line():
    pytest.importorskip("matplotlib")
    from ua_env.viz.run_figures import eval_curve_figure

    rows = [
        {"timesteps": 1024 * k, "mean_score": 1e9 / k**3, "best_score": 1e9 / k**3,
         "success_rate": min(1.0, k / 5)}
        for k in range(1, 11)
    ]  # fmt: skip
    figure = eval_curve_figure(rows)
    (legend,) = figure.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels == ["evaluation", "best so far", "success rate (right axis)"]
    figure.draw_without_rendering()
    legend_box = legend.get_window_extent()
    for axes in figure.axes:  # the plot and its twin share one box
        assert not legend_box.overlaps(axes.get_window_extent())


def test_joint_angle_legend_draws_the_goal_as_the_plot_does():
    pytest.importorskip("matplotlib")
    from matplotlib.colors import to_rgba
    from matplotlib.lines import Line2D
    from matplotlib.offsetbox import DrawingArea, HPacker, TextArea

    from ua_env import simulate
    from ua_env.viz.joint_angles import joint_angles_figure

    figure = joint_angles_figure(simulate(PAPER, [2] * 20))
    angles = figure.axes[1]
    goal_lines = [line for line in angles.get_lines() if line.get_linestyle() == "--"]
    # The legend's own drawing of the entry: the lines in the box beside its label.
    (entry,) = [
        box
        for box in _boxes(angles.get_legend())
        if isinstance(box, HPacker)
        and any(isinstance(c, TextArea) and c.get_text() == "goal $q_{d,i}$"
                for c in box.get_children())
    ]  # fmt: skip
    (area,) = [c for c in entry.get_children() if isinstance(c, DrawingArea)]
    shown_lines = [a for a in area.get_children() if isinstance(a, Line2D)]

    def styles(lines):
        return sorted((to_rgba(ln.get_color(), ln.get_alpha()), ln.get_linestyle()) for ln in lines)

    assert len(goal_lines) == PAPER.n_joints
    assert styles(shown_lines) == styles(goal_lines)


def _boxes(artist):
    yield artist
    for child in artist.get_children():
        yield from _boxes(child)


def test_replay_frames_show_the_active_psc_and_the_running_energy():
    pytest.importorskip("pygame")
    from ua_env import simulate
    from ua_env.viz.render import render_frames, status_lines

    sequence = [2] * 10 + [1] * 10
    result = simulate(PAPER, sequence)
    lines = status_lines(result)
    energy = result.running_energy()
    assert len(lines) == result.steps + 1 == len(energy)
    assert energy[0] == 0.0 and np.all(np.diff(energy) >= 0.0)
    assert math.isclose(energy[-1], result.energy, rel_tol=1e-12)
    assert lines[0] == "PSC 2   E = 0" and lines[600].startswith("PSC 1   E = ")
    assert lines[-1] == f"{result.outcome.label}   E = {result.energy:.4g}"
    plain = render_frames(PAPER, result.states, every=500, size=(200, 200))
    labelled = render_frames(PAPER, result.states, every=500, size=(200, 200), status=lines)
    top_left = (slice(20, 40), slice(0, 120))
    assert not np.array_equal(plain[1][top_left], labelled[1][top_left])
    assert np.array_equal(plain[1][100:], labelled[1][100:])  # the rest of the frame as before


def test_scenario_round_trip_still_exact(tmp_path):
    """The stricter checks accept every built-in and what save_scenario writes."""
    from ua_env import builtin_scenarios

    for name in builtin_scenarios():
        scenario = load_scenario(name)
        assert load_scenario(save_scenario(scenario, tmp_path / f"{name}.toml")) == scenario


def test_ppo_progress_bar_is_on_stderr_and_ends_at_its_total(capsys):
    pytest.importorskip("sb3_contrib")
    pytest.importorskip("tqdm")
    from sb3_contrib import MaskablePPO

    from optimizers.solvers.ppo import without_log_folder
    from optimizers.solvers.ppo.callbacks import StepProgress
    from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

    venv = UnderactuatedAvoidVecEnv(num_envs=2, reward_scale=1e-9)
    model = MaskablePPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    without_log_folder(model)  # no empty SB3-<date> folder in the temp dir
    steps = StepProgress("bar")  # a bar also off a terminal
    model.learn(total_timesteps=50, callback=steps)  # whole rollouts of 32 steps: 64 run
    captured = capsys.readouterr()
    assert "PPO" not in captured.out
    assert model.num_timesteps == 64 and steps.progress.total == 64
    assert "64/64" in captured.err and "/50" not in captured.err
