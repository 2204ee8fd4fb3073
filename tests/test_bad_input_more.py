"""Bad input, the classes after those of tests/test_bad_input.py: each case is refused where
the value is defined, in one line naming the field, before any kernel sees it."""

from __future__ import annotations

import copy
import importlib

import pytest
import tomli_w

from ua_env.io.names import check_label
from ua_env.scenarios.scenario import Scenario, ScenarioError, load_scenario

PAPER = load_scenario("paper").to_dict()


def scenario_with(**changes) -> dict:
    """The paper scenario's table with ``changes``: ``controller__kv=...`` sets a nested key."""
    data = copy.deepcopy(PAPER)
    for key, value in changes.items():
        table, _, name = key.rpartition("__")
        (data.setdefault(table, {}) if table else data)[name] = value
    return data


def refused(data: dict, *words: str) -> str:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message
    return message


# -- tiny time steps and quintic durations: refused before any kernel divides by them -----


@pytest.mark.parametrize("time_step", [1e-12, 1e-300, 1e-310, 5e-324])
def test_a_tiny_time_step_is_too_many_steps(time_step):
    message = refused(scenario_with(time_step=time_step), "horizon / time_step", "1,000,000")
    assert len(message) < 200  # the ratio in three digits, not a 300-digit integer


@pytest.mark.parametrize("duration", [1e-9, 1e-300, 5e-324])
def test_a_quintic_shorter_than_one_step_is_refused(duration):
    data = scenario_with(controller__nominal="quintic", controller__nominal_duration=duration)
    refused(data, "controller.nominal_duration", "time_step")


def test_a_quintic_of_one_step_or_the_whole_horizon_is_kept():
    for duration in (0.0, 0.01, 10.0):
        data = scenario_with(controller__nominal="quintic", controller__nominal_duration=duration)
        assert Scenario.from_dict(data).controller.nominal_duration == duration


# -- an obstacle offset past any workspace ------------------------------------------------


@pytest.mark.parametrize("offset", [1e7, 1e15, 1e30, 1e100])
def test_an_absurd_obstacle_position_spread_is_refused(offset):
    data = scenario_with(plant="physical", uncertainty={"obstacle_position": offset})
    refused(data, "uncertainty.obstacle_position", "1e+06")


def test_the_largest_obstacle_position_spread_runs():
    from ua_env.rollouts.robustness import evaluate_robustness

    data = scenario_with(plant="physical", uncertainty={"obstacle_position": 1e6})
    report = evaluate_robustness(Scenario.from_dict(data), [2] * 20, n_models=3)
    assert report.n_models == 3


# -- obstacles faster than a step can see ---------------------------------------------------


def _moving(shape: dict, motion: dict) -> dict:
    return scenario_with(obstacles=[{**shape, "motion": motion}])


CIRCLE = {"shape": "circle", "center": [0.5, 0.55], "radius": 0.06}
SEGMENT = {"shape": "segment", "a": [0.5, 0.5], "b": [0.6, 0.5], "radius": 0.01}
SQUARE = {"shape": "polygon", "vertices": [[0.5, 0.5], [0.6, 0.5], [0.6, 0.6], [0.5, 0.6]]}


@pytest.mark.parametrize(
    ("shape", "motion"),
    [
        (CIRCLE, {"kind": "linear", "velocity": [1e99, 0.0]}),
        (CIRCLE, {"kind": "linear", "velocity": [13.0, 0.0]}),  # 0.13 m a step, 0.12 m wide
        (CIRCLE, {"kind": "periodic", "amplitude": [1.0, 0.0], "frequency": 5.0}),
        (SEGMENT, {"kind": "linear", "velocity": [0.0, 3.0]}),  # across: 0.02 m thick
        (SQUARE, {"kind": "linear", "velocity": [20.0, 0.0]}),
    ],
)
def test_an_obstacle_faster_than_a_step_is_refused(shape, motion):
    refused(_moving(shape, motion), "obstacles[0]", "in one time_step", "along its motion")


@pytest.mark.parametrize(
    ("shape", "motion"),
    [
        (CIRCLE, {"kind": "linear", "velocity": [11.0, 0.0]}),
        (SEGMENT, {"kind": "linear", "velocity": [5.0, 0.0]}),  # along: 0.12 m long
        (SQUARE, {"kind": "periodic", "amplitude": [0.1, 0.1], "frequency": 0.5}),
        # a bare segment has no thickness to outrun: a link that is not parallel to it
        # crosses it for as long as the lines intersect (bounds.check_obstacle_speeds)
        ({**SEGMENT, "radius": 0.0}, {"kind": "linear", "velocity": [0.0, 0.5]}),
    ],
)
def test_an_obstacle_a_step_can_see_is_kept(shape, motion):
    assert len(Scenario.from_dict(_moving(shape, motion)).obstacles) == 1


# -- names with control characters; a gain list of the wrong length ---------------------------


@pytest.mark.parametrize(
    ("name", "char"),
    [("a\nb", "\n"), ("tab\there", "\t"), ("esc\x1b[31mred", "\x1b"), ("bidi\u202eevil", "\u202e"),
     ("nul\x00", "\x00")],
)  # fmt: skip
def test_a_name_with_control_characters_is_refused(name, char):
    message = refused(scenario_with(name=name), "name must not hold control characters")
    assert ascii(char) in message


@pytest.mark.parametrize("name", ["paper", "arm/v2", "Ω-test", "with space", "$x$"])
def test_printable_names_are_labels(name):
    assert check_label("name", name) == name
    assert Scenario.from_dict(scenario_with(name=name)).name == name


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"controller__kv": [2.0, 4.0]}, ["controller.kv has 2 gains", "controller.kp 3"]),
        ({"controller__kp": [6.0]}, ["controller.kv has 3 gains", "controller.kp 1"]),
        (
            {"controller__kv": [2.0, 4.0], "controller__kp": [6.0, 8.0]},
            ["controller.kv has 2 gains for a 3-joint arm"],
        ),
    ],
)
def test_a_gain_list_of_the_wrong_length_is_named(changes, words):
    refused(scenario_with(**changes), *words)


# -- command-line limits: threads, frame rate, bootstrap replications, empty paths ----------


def _commands():
    from optimizers.cli import (
        leaderboard,
        plan_demonstrations,
        ppo_selection,
        replay,
        reproduce,
        train_ga,
        train_ppo,
    )
    from optimizers.datasets import plant_demonstrations

    return {
        "ua-train-ga": train_ga.main,
        "ua-train-ppo": train_ppo.main,
        "ua-replay": replay.main,
        "ua-leaderboard": leaderboard.main,
        "ua-reproduce": reproduce.main,
        "ppo-selection": ppo_selection.main,
        "plan-demonstrations": plan_demonstrations.main,
        "plant-demonstrations": plant_demonstrations.main,
    }


@pytest.mark.parametrize(
    ("command", "argv", "words"),
    [
        ("ua-train-ppo", ["--threads", "100000"], ["--threads", "at most", "CPUs"]),
        ("ua-train-ppo", ["--numba-threads", "100000"], ["--numba-threads", "CPUs"]),
        ("ua-train-ppo", ["--threads", "0"], ["--threads", "positive"]),
        ("ppo-selection", ["--numba-threads", "100000"], ["--numba-threads", "CPUs"]),
        ("ua-replay", ["result.json", "--fps", "1e-6"], ["--fps", "[0.01, 100]"]),
        ("ua-replay", ["result.json", "--fps", "1000"], ["--fps", "[0.01, 100]"]),
        ("ua-replay", ["result.json", "--fps", "nan"], ["--fps", "[0.01, 100]"]),
        ("ua-leaderboard", ["--stats-reps", "1000000000"], ["--stats-reps", "at most 100,000"]),
        ("ua-train-ga", ["--out", ""], ["--out", "expected a path"]),
        ("ua-train-ppo", ["--out", " "], ["--out", "expected a path"]),
        ("ua-replay", ["result.json", "--out", ""], ["--out", "expected a path"]),
        ("ua-leaderboard", ["--out", ""], ["--out", "expected a path"]),
        ("ua-leaderboard", ["--export-ompl-db", ""], ["--export-ompl-db", "expected a path"]),
        ("ua-reproduce", ["--out", ""], ["--out", "expected a path"]),
        ("ppo-selection", ["--out", ""], ["--out", "expected a path"]),
        ("plan-demonstrations", ["--out", ""], ["--out", "expected a path"]),
        ("plant-demonstrations", ["ua-robust-v2:first-circle-physical", "--out", ""],
         ["--out", "expected a path"]),
        ("plant-demonstrations", ["ua-robust-v2:first-circle-physical", "--out", "x.toml",
                                  "--plants", "10001"], ["--plants", "at most 10,000"]),
    ],
)
def test_command_line_limits_are_one_line_errors(command, argv, words, tmp_path, capsys,
                                                 monkeypatch):  # fmt: skip
    from helpers_bad_files import exits_2, one_line_error

    monkeypatch.chdir(tmp_path)  # an empty --out that slipped through would write here
    exits_2(_commands()[command], argv)
    one_line_error(capsys, 2, *words)
    assert list(tmp_path.iterdir()) == []


def test_the_library_checks_the_same_limits():
    from optimizers.benchmark.rliable_stats import MAX_REPS, suite_statistics
    from optimizers.solvers.ppo.models import limited_threads
    from ua_env.io.checks import max_threads
    from ua_env.viz.animation import check_fps

    with pytest.raises(ValueError, match="threads must be at most"):
        with limited_threads(max_threads() + 1):
            pass
    with pytest.raises(ValueError, match="numba_threads must be"):
        with limited_threads(1, 0):
            pass
    with pytest.raises(ValueError, match=f"reps must be an integer in \\[1, {MAX_REPS}\\]"):
        suite_statistics({"x": [[1.0]]}, reps=MAX_REPS + 1)
    for fps in (1e-6, 101.0, float("nan"), "20", True):
        with pytest.raises(ValueError, match="fps must be a number in"):
            check_fps(fps)
    assert check_fps(100) == 100.0


@pytest.mark.parametrize("alpha", ["0.5", None, True, [0.5], 1.0, -0.1, float("nan")])
def test_evaluate_robustness_alpha_of_the_wrong_type_is_named(alpha):
    from ua_env.rollouts.robustness import cvar, evaluate_robustness

    with pytest.raises(ValueError, match=r"alpha must be a number in \[0, 1\)"):
        evaluate_robustness("paper", [2] * 20, n_models=1, alpha=alpha)
    with pytest.raises(ValueError, match=r"alpha must be a number in \[0, 1\)"):
        cvar([1.0, 2.0], alpha)


def test_check_number_above_is_an_exclusive_minimum():
    from ua_env.io.checks import check_number

    assert check_number("rate", 1e-9, above=0) == 1e-9
    assert check_number("gamma", 1, above=0, maximum=1) == 1.0
    for value in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"rate must be a number in \(0, inf\), got "):
            check_number("rate", value, above=0)
    with pytest.raises(ValueError, match=r"gamma must be a number in \(0, 1\], got 0"):
        check_number("gamma", 0, above=0, maximum=1)
    with pytest.raises(TypeError, match=r"rate must be a number in \(0, inf\), got True"):
        check_number("rate", True, above=0, error=TypeError)


def test_settings_keep_their_exclusive_and_inclusive_zeros():
    from optimizers.solvers.mpc.settings import MPCSettings
    from optimizers.solvers.ppo.settings import PPOSettings

    with pytest.raises(ValueError, match=r"identify_noise must be a number in \(0, inf\)"):
        MPCSettings(identify_noise=0.0)
    with pytest.raises(ValueError, match=r"gamma must be a number in \(0, 1\], got 0"):
        PPOSettings(gamma=0)
    assert PPOSettings(gae_lambda=0, ent_coef=0).gae_lambda == 0
    assert MPCSettings(margin=0, hysteresis=0).margin == 0


@pytest.mark.parametrize(
    ("module", "name", "arguments", "message"),
    [
        ("ga", "GeneticAlgorithm", {"mutated_genes": float("inf")},
         r"mutated_genes must be a number in \(0, inf\)"),
        ("annealing", "SimulatedAnnealing", {"initial_acceptance": 1.0},
         r"initial_acceptance must be a number in \(0, 1\)"),
        ("base", "check_time_limit", {"time_limit": 0},
         r"time_limit must be a number in \(0, inf\), got 0"),
        ("robust", "RobustObjective", {"alpha": 1.0}, r"robust.alpha must be a number in \[0, 1\)"),
        ("robust", "RobustObjective", {"clearance_margin": float("nan")},
         r"robust.clearance_margin must be a number in \[0, inf\)"),
    ],
)  # fmt: skip
def test_solver_numbers_are_checked_by_the_one_rule(module, name, arguments, message):
    """Every solver setting that is a number goes through ua_env.io.checks.check_number:
    the same bounds and wording everywhere (an infinite mutated_genes was accepted before)."""
    make = getattr(importlib.import_module(f"optimizers.solvers.{module}"), name)
    with pytest.raises(ValueError, match=message):
        make(**arguments)


# -- results.jsonl rows: forged fields, names that would break the tables and figures ------


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    from helpers_bad_files import LB_TINY

    from optimizers.cli.leaderboard import main

    out = tmp_path_factory.mktemp("board") / "lb"
    assert main([*LB_TINY, "--out", str(out)]) == 0
    return out


def _board_with(board, tmp_path, *rows: str):
    from helpers_bad_files import LB_TINY

    from optimizers.cli.leaderboard import main

    out = tmp_path / "lb"
    out.mkdir()
    good = (board / "results.jsonl").read_text(encoding="utf-8")
    (out / "results.jsonl").write_text(good + "".join(r + "\n" for r in rows), encoding="utf-8")
    assert main([*LB_TINY, "--out", str(out)]) == 0
    return out


def _good_row(board) -> dict:
    import json

    return json.loads((board / "results.jsonl").read_text(encoding="utf-8").splitlines()[0])


@pytest.mark.parametrize(
    ("field", "text", "words"),
    [
        ("history", '"abc"', "'history' must be a list of [evaluations, best score, seconds]"),
        ("history", '[[1, "x", 3]]', "'history' must be a list"),
        ("history", "[[1, 2]]", "'history' must be a list"),
        ("evaluations", "1" + "0" * 400, "'evaluations' must be an integer or null"),
        ("steps", "1" + "0" * 30, "'steps' must be a non-negative integer"),
        ("max_angle_error", "1" + "0" * 400, "'max_angle_error' must be a number"),
        ("capped", '"yes"', "'capped' must be true or false"),
        ("solver", '"a\\nb"', "'solver' must be a non-empty string without control"),
    ],
)
def test_forged_row_fields_are_reported_and_skipped(board, tmp_path, capsys, field, text, words):
    import json

    row = {**_good_row(board), "solver": "forger"}
    line = json.dumps({**row, field: None}).replace(f'"{field}": null', f'"{field}": {text}')
    out = _board_with(board, tmp_path, line)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    warnings = [x for x in err.splitlines() if "bad row" in x]
    assert len(warnings) == 1 and words in warnings[0], err
    assert "forger" not in (out / "leaderboard.md").read_text(encoding="utf-8")


def test_names_are_escaped_in_the_markdown_and_inert_in_the_csv(board, tmp_path, capsys):
    import csv
    import json

    row = _good_row(board)
    names = ["<img src=x onerror=alert(1)>|x", '=HYPERLINK("http://evil","click")', "+1", "@sum",
             r"$\frac$ x^2 $a_"]  # fmt: skip
    out = _board_with(board, tmp_path, *(json.dumps({**row, "solver": n}) for n in names))
    assert "Traceback" not in capsys.readouterr().err
    markdown = (out / "leaderboard.md").read_text(encoding="utf-8")
    import re

    assert re.search(r"(?<!\\)<img", markdown) is None  # raw HTML nowhere, not even in the header
    assert "\\<img src=x onerror=alert(1)\\>\\|x" in markdown
    with open(out / "leaderboard.csv", encoding="utf-8", newline="") as handle:
        solvers = {r["solver"] for r in csv.DictReader(handle)}
    assert {"'=HYPERLINK(\"http://evil\",\"click\")", "'+1", "'@sum"} <= solvers
    assert not any(s.startswith(("=", "+", "@")) for s in solvers)
    assert (out / "leaderboard.png").stat().st_size > 0  # the $...$ name drew


def test_a_csv_keeps_negative_numbers_as_numbers(tmp_path):
    from optimizers.common.run_files import write_csv

    path = write_csv(tmp_path / "t.csv", [{"gap": -0.5, "name": "-x", "ok": "paper"}])
    assert path.read_text(encoding="utf-8").splitlines() == ["gap,name,ok", "-0.5,'-x,paper"]


@pytest.mark.parametrize("name", [r"$\frac$ x^2 $a_", "$", "a $b$ c", r"$\undefined{$"])
def test_figures_draw_names_with_dollars_as_written(name, tmp_path):
    import dataclasses

    from ua_env import simulate
    from ua_env.viz.figure_common import literal_text, new_figure, save_png
    from ua_env.viz.plotting import plot_joint_angles, plot_motion_diagram

    scenario = dataclasses.replace(load_scenario("paper"), name=name)
    result = simulate(scenario, [2] * 20)
    assert plot_joint_angles(result, tmp_path / "angles.png").stat().st_size > 0
    assert plot_motion_diagram(result, tmp_path / "motion.png").stat().st_size > 0
    figure = new_figure((3, 2))
    figure.add_subplot().set_title(name)  # a label that missed literal_text
    assert save_png(figure, tmp_path / "raw.png").stat().st_size > 0
    assert literal_text(name).count("\\$") == name.count("$")



def test_multi_line_texts_are_checked_line_by_line_as_matplotlib_draws_them(tmp_path, caplog):
    """A two-line label with good mathtext keeps it and warns of no glyph for a newline; one
    whose second line does not parse is drawn plain, and saving still works."""
    import logging

    from ua_env.viz.figure_common import new_figure, plain_unparsable_math, save_png

    figure = new_figure((3, 2))
    axes = figure.add_subplot()
    good = axes.set_title("gap $10^{-3}$\nsecond line $\\tau$")
    bad = axes.set_xlabel("fine $a$\nbroken $\\frac$")
    with caplog.at_level(logging.WARNING, logger="matplotlib.mathtext"):
        plain_unparsable_math(figure)
    assert not [r for r in caplog.records if "glyph" in r.getMessage()]
    assert good.get_parse_math() and not bad.get_parse_math()
    assert save_png(figure, tmp_path / "lines.png").stat().st_size > 0

# -- suite files with fields of the wrong type: a one-line error, not a KeyError ----------


def _suite_file(tmp_path, text: str):
    path = tmp_path / "suite.toml"
    path.write_text(text, encoding="utf-8")
    return path


PAPER_TABLE = tomli_w.dumps({"scenario": PAPER})


def _entry(fields: str) -> str:
    """A [[scenarios]] entry with ``fields`` and the paper scenario's table."""
    body = PAPER_TABLE.replace("[scenario", "[scenarios.scenario")
    return f"[[scenarios]]\n{fields}\n{body}"


BAD_SUITES = {
    "version a string": ('name = "s"\nversion = "3"\n', "version must be a positive integer"),
    "version a boolean": ('name = "s"\nversion = true\n', "version must be a positive integer"),
    "version missing": ('name = "s"\n', "missing key(s) ['version']"),
    "name a number": ("name = 3\nversion = 1\n", "name must be a string"),
    "scenarios a table": ('name = "s"\nversion = 1\n[scenarios]\nid = "a"\n', "array of tables"),
    "id a number": ('name = "s"\nversion = 1\n' + _entry("id = 7"), "id must be a string"),
    "id missing": ('name = "s"\nversion = 1\n' + _entry('purpose = "p"'), "['id']"),
    "id with a newline": ('name = "s"\nversion = 1\n' + _entry('id = "a\\nb"'), "control char"),
    "id empty": ('name = "s"\nversion = 1\n' + _entry('id = ""'), "id must not be empty"),
    "layout_seed a string": (
        'name = "s"\nversion = 1\n' + _entry('id = "a"\nlayout_seed = "x"'),
        "layout_seed must be an integer",
    ),
}


@pytest.mark.parametrize("case", BAD_SUITES)
def test_a_suite_file_with_a_field_of_the_wrong_type_is_refused_in_one_line(case, tmp_path):
    from optimizers.benchmark.suite import load_suite

    text, words = BAD_SUITES[case]
    with pytest.raises(ScenarioError) as info:
        load_suite(_suite_file(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message and words in message, message


def test_ua_leaderboard_refuses_such_a_suite_with_exit_2(tmp_path, capsys):
    from optimizers.cli.leaderboard import main

    path = _suite_file(tmp_path, 'name = "s"\nversion = 1\n' + _entry("id = 7"))
    with pytest.raises(SystemExit) as info:
        main(["--suite", str(path), "--out", str(tmp_path / "lb")])
    assert info.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "id must be a string" in lines[0], lines


def test_the_packaged_suites_still_load():
    from optimizers.benchmark.suite import load_suite

    for name in ("ua-bench-v1", "ua-bench-v2", "ua-bench-v3", "ua-heldout-v1",
                 "ua-heldout-v2", "ua-robust-v1"):  # fmt: skip
        assert load_suite(name).entries


# -- PPO hyperparameters whose product has no bound, or that cannot mean what they say ----


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        ({"n_envs": 100_000}, "n_envs must be at most 4,096"),
        ({"n_steps": 10**6}, "n_steps x n_envs = 8,000,000"),
        ({"net_arch": [10**6]}, "at most 4,096 units"),
        ({"net_arch": [8] * 40}, "at most 16 layers"),
    ],
)
def test_ppo_settings_refuse_sizes_before_any_training(overrides, words):
    from optimizers.solvers.ppo.settings import PPOSettings

    with pytest.raises(ValueError) as info:
        PPOSettings.from_mapping(overrides)
    assert "\n" not in str(info.value) and words in str(info.value), str(info.value)


def test_ppo_settings_at_the_limits_are_kept():
    from optimizers.solvers.ppo.settings import PPOSettings

    # batch_size may exceed a rollout: it also sizes the behaviour-cloning mini-batches
    kept = PPOSettings.from_mapping({"n_envs": 4_096, "n_steps": 256, "batch_size": 2_048,
                                     "net_arch": [4_096] * 16})  # fmt: skip
    assert kept.n_envs * kept.n_steps == 2**20 and len(kept.net_arch) == 16


# -- ragged nested lists: one message naming the argument, not numpy's ---------------------

RAGGED = [
    ("simulate", "sequence", lambda f: f("paper", [[1] * 10, [2] * 9])),
    ("simulate", "sequence", lambda f: f("paper", [1] * 19 + [[2]])),
    ("simulate_batch", "sequences", lambda f: f("paper", [[1] * 20, [2] * 19])),
    ("simulate_torques", "torques", lambda f: f("paper", [[0.0, 0.0]] * 999 + [[0.0]])),
    ("evaluate_robustness", "plan", lambda f: f("paper", [[1] * 20, [2]], n_models=2)),
    ("advance_states", "states", lambda f: f("paper", [[0.0] * 6, [0.0] * 5], 0, 1)),
    ("advance_states", "pscs", lambda f: f("paper", [[0.0] * 6], 0, [[1, 2], [0]])),
]


@pytest.mark.parametrize(("function", "name", "call"), RAGGED,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(RAGGED)])  # fmt: skip
def test_a_ragged_list_is_one_error_naming_the_argument(function, name, call):
    import ua_env

    with pytest.raises(ValueError) as info:
        call(getattr(ua_env, function))
    message = str(info.value)
    assert message.startswith(f"{name} is a ragged nested list"), message
    assert "\n" not in message and "inhomogeneous" not in message


def test_a_closed_loop_policy_returning_a_ragged_list_is_named():
    from ua_env import evaluate_robustness

    with pytest.raises(ValueError, match="^the policy's PSCs is a ragged nested list"):
        evaluate_robustness("paper", lambda obs, measured, k: [[0]] + [1] * (len(obs) - 1),
                            n_models=2)  # fmt: skip


# -- an [uncertainty] range whose true arms reach into an obstacle --------------------------


def _physical_with_lengths(entry_id: str, lengths: float) -> Scenario:
    from optimizers.benchmark.suite import load_suite

    (entry,) = [e for e in load_suite("ua-bench-v3").entries if e.id == entry_id]
    data = entry.scenario.to_dict()
    data["plant"] = "physical"
    data["uncertainty"] = {"lengths": lengths}
    return Scenario.from_dict(data)


def test_a_range_whose_true_arm_ends_inside_an_obstacle_is_refused_with_the_reason():
    import ua_env

    # last-passage's goal passes 7 mm from a circle: links 25 % longer reach into it.
    wide = _physical_with_lengths("last-passage", 0.25)
    plan = [2] * wide.n_intervals
    for call in (lambda: ua_env.sample_models(wide, 300, seed=1),
                 lambda: ua_env.sample_models(wide, 300, heldout=True),
                 lambda: ua_env.evaluate_robustness(wide, plan, n_models=300)):  # fmt: skip
        with pytest.raises(ScenarioError) as info:
            call()
        message = str(info.value)
        assert "\n" not in message
        for words in ("[uncertainty] is too wide", "true arm", "overlaps obstacles[", "narrow"):
            assert words in message, message
    # The same scenario with a narrow range draws its plants.
    narrow = _physical_with_lengths("last-passage", 0.01)
    assert ua_env.sample_models(narrow, 300, seed=1) is not None


@pytest.mark.parametrize(
    ("disturbances", "uncertainty", "words"),
    [
        ({"pulse_count": 2}, {"pulse_amplitude": [0.0, 0.1]}, "give the pulses a width"),
        ({"pulse_count": 1}, {"pulse_amplitude": [0.05, 0.05]}, "disturbances.pulse_width is 0"),
        ({}, {"delay": [0.001, 0.004]}, "uncertainty.delay = [0.001, 0.004] s holds no whole"),
        ({}, {"delay": [0.011, 0.019]}, "holds no whole time step"),
    ],
)
def test_a_range_that_some_draw_would_fail_on_is_refused_when_the_scenario_loads(
    disturbances, uncertainty, words
):
    refused(scenario_with(plant="physical", disturbances=disturbances, uncertainty=uncertainty),
            words)  # fmt: skip


@pytest.mark.parametrize(
    ("disturbances", "uncertainty"),
    [
        ({"pulse_count": 2}, {"pulse_amplitude": [0.0, 0.1], "pulse_width": [0.05, 0.1]}),
        ({"pulse_count": 2, "pulse_width": 0.05}, {"pulse_amplitude": [0.0, 0.1]}),
        ({}, {"pulse_amplitude": [0.0, 0.1]}),  # no pulses to scale: nothing is drawn
        ({}, {"delay": [0.0, 0.02]}),
    ],
)
def test_the_same_ranges_made_whole_load_and_draw(disturbances, uncertainty):
    import ua_env

    scenario = Scenario.from_dict(
        scenario_with(plant="physical", disturbances=disturbances, uncertainty=uncertainty)
    )
    assert len(ua_env.rollouts.sampling.draw_plants(scenario, 20, seed=3)) == 20
