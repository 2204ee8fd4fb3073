"""The sweep track: the suite ``ua-robust-v2``, its grids, a real tiny
``ua-leaderboard --suite`` run on a reduced grid whose rows hold what ``robustness_sweep``
gives, forged sweeps refused, and bad suite input refused in one line (exit 2)."""

from __future__ import annotations

import copy
import dataclasses
import json
import shutil
import subprocess
import sys

import pytest
import tomli_w
from helpers_solvers import REPO_ROOT

import ua_env
from optimizers.benchmark.leaderboard.jobs import scenario_digest
from optimizers.benchmark.leaderboard.row_checks import forged_rows, row_problem
from optimizers.benchmark.suite import Suite, SweepSpec, load_suite, write_suite
from optimizers.benchmark.suite_robust_v2 import (
    GRID,
    SUITE_SWEEP,
    V3_ENTRIES,
    build_sweep_suite,
    is_sweep,
    sweep_spec,
)
from ua_env.rollouts.robustness import EVALUATION_SEED
from ua_env.rollouts.robustness_sweep import CRITERIA
from ua_env.scenarios.robust_benchmark import benchmark_scenario

SUITE = load_suite(SUITE_SWEEP)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: A reduced grid for the tiny run: two criteria, 12 + 2 runs per plan.
SMALL = SweepSpec(criteria=("model", "delay"), levels={"model": [1.1], "delay": [0.0, 0.02]},
                  repeats={"model": 1, "delay": 1}, seed=EVALUATION_SEED)  # fmt: skip


def test_the_suite_file_loads_and_every_grid_is_valid():
    assert SUITE.name == SUITE_SWEEP and is_sweep(SUITE)
    assert SUITE.ids() == ["paper-physical", *V3_ENTRIES]
    assert SUITE["paper-physical"].scenario == benchmark_scenario()
    v3 = load_suite("ua-bench-v3")
    for entry_id in V3_ENTRIES:
        assert SUITE[entry_id].scenario == v3[entry_id].scenario
    assert build_sweep_suite() == SUITE  # the stored file is what the builder makes
    assert not is_sweep(load_suite("ua-robust-v1")) and not is_sweep(v3)
    for entry in SUITE.entries:
        spec = entry.sweep
        assert entry.scenario.plant_spec.is_physical
        assert spec == sweep_spec() and spec.seed == EVALUATION_SEED
        assert spec.criteria == CRITERIA
        assert {c: (tuple(spec.levels[c]), spec.repeats[c]) for c in CRITERIA} == GRID
        # The grid runs: robustness_sweep accepts it on the entry (the delays are whole
        # time steps of its scenario) and sweeps every level it names.
        plan = [0] * entry.scenario.n_intervals
        result = ua_env.robustness_sweep(plan, entry.scenario, criteria=list(spec.criteria),
                                         levels=spec.levels, repeats=spec.repeats,
                                         seed=spec.seed)  # fmt: skip
        for c in CRITERIA:
            assert result.criteria[c].levels.tolist() == spec.levels[c]
            assert result.criteria[c].repeats == spec.repeats[c]


@pytest.mark.parametrize(("module", "lines"), [
    ("suite_robust_v2", ["| `paper-physical` | paper | 1 | 57 |",
                         "| `velocity_noise` | 0.1, 0.2, 0.4 | 3 |"]),
    ("suite_robust_v3", ["| `middle-circle-physical` | middle-circle-physical | 1 | 120 |",
                         "| `perturbation` | 0.005, 0.015, 0.03 | 10 |"]),
])  # fmt: skip
def test_table_prints_the_grid(module, lines):
    """Each sweep track's ``--table``: its entries' runs per plan and its grid."""
    done = subprocess.run([sys.executable, "-m", f"optimizers.benchmark.{module}",
                           "--table"], cwd=REPO_ROOT, capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    for line in lines:
        assert line in done.stdout


def _small_suite(tmp_path) -> tuple[Suite, object]:
    """ua-robust-v2's paper entry on the reduced grid, as a suite file."""
    entry = dataclasses.replace(SUITE["paper-physical"], sweep=SMALL)
    suite = Suite(SUITE.name, SUITE.version, (entry,))
    path = write_suite(suite, tmp_path / "small.toml")
    return suite, path


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A real tiny run: one cheap solver, two seeds, a tiny budget, the reduced grid."""
    from test_leaderboard import read_lines, run_leaderboard

    folder = tmp_path_factory.mktemp("sweep")
    suite, path = _small_suite(folder)
    out = folder / "lb"
    done = run_leaderboard("--suite", str(path), "--solvers", "random", "--seeds", "0,1",
                           "--budget", "8", "--workers", "1", "--stats-reps", "20",
                           "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    return suite, out, read_lines(out), done


def test_rows_hold_the_sweep_of_their_plan(tiny_run):
    suite, out, rows, _ = tiny_run
    entry = suite.entries[0]
    assert len(rows) == 2
    for row in rows:
        direct = ua_env.robustness_sweep(row["sequence"], entry.scenario,
                                         criteria=["model", "delay"], levels=SMALL.levels,
                                         repeats=SMALL.repeats)  # the evaluation seed  # fmt: skip
        sweep = row["sweep"]
        assert sweep["mode"] == "open-loop" and sweep["seed"] == EVALUATION_SEED
        assert sweep["score"] == direct.score
        assert sweep["scores"] == direct.scores
        for name, c in direct.criteria.items():
            assert sweep["criteria"][name]["successes"] == c.success.sum(axis=2).tolist()


def test_the_board_ranks_and_reports_the_sweep(tiny_run):
    _, out, rows, done = tiny_run
    data = json.loads((out / "leaderboard.json").read_text())
    (agg,) = data["aggregates"]
    scores = [r["sweep"]["score"] for r in rows]
    assert agg["sweep_score_mean"] == pytest.approx(sum(scores) / 2, abs=1e-12)
    assert agg["sweep_score_low"] is None  # two seeds: no interval
    assert data["ranking"][0]["sweep_score_mean"] == pytest.approx(agg["sweep_score_mean"])
    markdown = (out / "leaderboard.md").read_text()
    assert "## Robustness sweep track" in markdown and "### Sweep: paper-physical" in markdown
    assert "CI undefined" in markdown and "sweep score (95% CI)" in markdown
    # the summary says the sweep's leader first (the board ranks by it), then the nominal one
    sentence = "By the sweep score only random is on the board (mean rank 1.00, sweep score"
    assert sentence in markdown and "On the nominal score:" in markdown
    for name in ("sweep-model.png", "sweep-delay.png", "sweep-summary.png"):
        assert (out / "sweep-paper-physical" / name).read_bytes().startswith(PNG_MAGIC)
        assert f"sweep-paper-physical/{name}" in markdown
    html = (out / "leaderboard.html").read_text()
    assert "id='sweep-section'" in html and 'id="sweep-paper-physical"' in html
    assert "skipped" not in done.stderr  # every row passed the checks on read


def test_a_forged_sweep_is_refused(tiny_run):
    suite, _, rows, _ = tiny_run
    entry = suite.entries[0]
    scenarios = {entry.id: (scenario_digest(entry.scenario), entry.scenario)}
    sweeps = {entry.id: entry.sweep}
    row = rows[0]
    assert row_problem(row) is None and forged_rows([row], scenarios, sweeps) == []
    # A score its own counts do not give: refused by the shape check.
    bad = copy.deepcopy(row)
    bad["sweep"]["score"] = min(1.0, bad["sweep"]["score"] + 0.25)
    bad["sweep"]["scores"]["delay"] = bad["sweep"]["scores"]["delay"] + 0.5
    assert "its successes give" in row_problem(bad)
    # Counts and scores forged together: refused by the replay of the plan's sweep.
    bad = copy.deepcopy(row)
    delay = bad["sweep"]["criteria"]["delay"]
    delay["successes"] = [[1 - k for k in delay["successes"][0]]]
    bad["sweep"]["scores"]["delay"] = sum(delay["successes"][0]) / 2
    bad["sweep"]["score"] = sum(bad["sweep"]["scores"].values()) / 2
    assert row_problem(bad) is None
    ((_, why),) = forged_rows([bad], scenarios, sweeps)
    assert "other successes on delay" in why
    # Another grid, or a plan claiming the closed-loop mode: refused.
    other = copy.deepcopy(row)
    other["sweep"]["seed"] = EVALUATION_SEED + 1
    ((_, why),) = forged_rows([other], scenarios, sweeps)
    assert "seed" in why
    closed = copy.deepcopy(row)
    closed["sweep"]["mode"] = "closed-loop"
    ((_, why),) = forged_rows([closed], scenarios, sweeps)
    assert "random's is open-loop" in why
    missing = {k: v for k, v in row.items() if k != "sweep"}
    ((_, why),) = forged_rows([missing], scenarios, sweeps)
    assert "no sweep" in why


def _suite_file(tmp_path, sweep: dict, plant: str = "physical"):
    scenario = SUITE["paper-physical"].scenario.to_dict()
    scenario["plant"] = plant
    if plant == "paper":  # the paper plant has no true arm to draw
        scenario.pop("uncertainty", None)
    data = {"name": "bad", "version": 1,
            "scenarios": [{"id": "x", "scenario": scenario, "sweep": sweep}]}  # fmt: skip
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


GOOD = {"criteria": ["delay"], "levels": {"delay": [0.0]}, "repeats": {"delay": 1},
        "seed": EVALUATION_SEED}  # fmt: skip


@pytest.mark.parametrize(
    "sweep, plant, message",
    [
        ({**GOOD, "seed": 0}, "physical", "seed must be an evaluation seed"),
        ({**GOOD, "criteria": ["wind"]}, "physical", "unknown ['wind']"),
        ({**GOOD, "levels": {"delay": [-0.01]}}, "physical", "must all be >= 0"),
        ({**GOOD, "repeats": {"delay": 0}}, "physical", "must be a positive integer"),
        ({**GOOD, "levels": {}}, "physical", "levels must be a table with exactly"),
        ({k: v for k, v in GOOD.items() if k != "seed"}, "physical", "missing key(s) ['seed']"),
        (GOOD, "paper", "are not on the physical plant"),
    ],
)
def test_bad_suite_input_is_one_line_and_exit_2(tmp_path, capsys, sweep, plant, message):
    from optimizers.cli.leaderboard import parse_args

    path = _suite_file(tmp_path, sweep, plant)
    with pytest.raises(SystemExit) as info:
        parse_args(["--suite", str(path), "--solvers", "random"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_ppo_needs_a_saved_policy_on_the_track(capsys):
    from optimizers.cli.leaderboard import parse_args

    with pytest.raises(SystemExit) as info:
        parse_args(["--suite", SUITE_SWEEP, "--solvers", "ppo"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "model_path" in err


def test_the_suite_command_refuses_unknown_arguments():
    done = subprocess.run([sys.executable, "-m", "optimizers.benchmark.suite_robust_v2",
                           "--bogus"], cwd=REPO_ROOT, capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1


def test_equal_sweep_scores_share_their_place():
    from optimizers.benchmark.leaderboard.sweep_report import add_sweep_fields

    def row(solver, seed, score):
        return {"solver": solver, "budget": 1, "settings": {}, "scenario": "x", "seed": seed,
                "sweep": {"mode": "open-loop", "score": score, "scores": {"delay": score}}}

    # 37/72 as a mean over seeds and as one seed's score: equal but for the last bit
    rows = [row("a", 0, 0.513888888888889), row("b", 0, 0.5138888888888888),
            row("c", 0, 0.25)]  # fmt: skip
    aggregates = [{"solver": s, "scenario": "x", "rank": 1.0} for s in "abc"]
    add_sweep_fields(aggregates, rows)
    assert [(a["solver"], a["rank"]) for a in aggregates] == [("a", 1.5), ("b", 1.5), ("c", 3.0)]


def test_mpc_enters_closed_loop_with_its_policy():
    """A real mpc job on a one-run grid: its row holds the sweep of its policy (told each
    run's plant), the same as robustness_sweep of that policy run directly."""
    from optimizers.benchmark.leaderboard.jobs import Job, run_job
    from optimizers.solvers.mpc.batch import MPCBatchPolicy
    from optimizers.solvers.mpc.solver import MPCPolicy

    entry = SUITE["paper-physical"]
    one = SweepSpec(criteria=("delay",), levels={"delay": [0.02]}, repeats={"delay": 1},
                    seed=EVALUATION_SEED)  # fmt: skip
    settings = {"replan_budget": 6, "first_budget": 30}
    job = Job(solver="mpc", scenario_id=entry.id, scenario=entry.scenario, seed=3, budget=200,
              settings=settings, suite=SUITE.name, suite_version=SUITE.version, sweep=one)
    row = run_job(job)
    policy = MPCBatchPolicy(entry.scenario, MPCPolicy(seed=3, **settings))
    direct = ua_env.robustness_sweep(policy, entry.scenario, criteria=["delay"],
                                     levels=one.levels, repeats=one.repeats)  # fmt: skip
    assert row["sweep"]["mode"] == "closed-loop" == direct.mode
    assert row["sweep"]["criteria"]["delay"]["successes"] == [[int(direct.criteria["delay"]
                                                                   .success.sum())]]
    assert row["sweep"]["score"] == direct.score
    scenarios = {entry.id: (scenario_digest(entry.scenario), entry.scenario)}
    assert row_problem(row) is None and forged_rows([row], scenarios, {entry.id: one}) == []


def test_a_submission_is_swept_as_a_plan(tmp_path):
    from test_leaderboard import read_lines, run_leaderboard

    _, path = _small_suite(tmp_path)
    plan = [int(c) for c in "21222120202112200201"]  # the paper's goal-rule robust plan
    submission = tmp_path / "mine.json"
    submission.write_text(json.dumps({"name": "my-plan", "sequences": {"paper-physical": plan}}))
    done = run_leaderboard("--suite", str(path), "--submission", str(submission),
                           "--out", str(tmp_path / "lb"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    (row,) = read_lines(tmp_path / "lb")
    direct = ua_env.robustness_sweep(plan, SUITE["paper-physical"].scenario,
                                     criteria=["model", "delay"], levels=SMALL.levels,
                                     repeats=SMALL.repeats)  # fmt: skip
    assert row["sweep"]["mode"] == "open-loop" and row["sweep"]["score"] == direct.score
    assert "skipped" not in done.stderr


def test_an_mpc_entrant_given_no_settings_runs_the_setting_chosen_for_true_plants(tmp_path):
    """On a sweep track a bare ``--solvers mpc`` runs ROBUST_SETTING (written into its jobs,
    so the rows say what ran); given settings are kept; a nominal board's mpc keeps the
    solver's own defaults."""
    from optimizers.cli.leaderboard import board_jobs, parse_args
    from optimizers.solvers.mpc.settings import ROBUST_SETTING

    def jobs(*extra: str):
        args = parse_args([*extra, "--seeds", "1", "--out", str(tmp_path / "lb")])
        return board_jobs(args, args.suite_obj)

    track = jobs("--suite", "ua-robust-v2", "--solvers", "mpc,ga")
    assert {j.solver for j in track} == {"mpc", "ga"}
    assert all(dict(j.settings) == ROBUST_SETTING for j in track if j.solver == "mpc")
    assert all(dict(j.settings) == {} for j in track if j.solver == "ga")
    given = jobs("--suite", "ua-robust-v2", "--solvers", "mpc",
                 "--solver-settings", '{"mpc": {"margin": 0.01}}')  # fmt: skip
    assert [dict(j.settings) for j in given] == [{"margin": 0.01}] * len(given)
    nominal = jobs("--suite", "ua-bench-v3", "--solvers", "mpc")
    assert nominal and all(dict(j.settings) == {} for j in nominal)


def test_a_policy_per_entry_ranks_as_one_entrant(tmp_path, capsys):
    """``{entry}`` in a setting: each job plays the saved policy of its own entry (its row's
    resolved model path names the entry), the rows keep the setting as given and rank as one
    entrant; a template whose file is missing for one entry is refused before any job, in one
    line naming that file (exit 2)."""
    pytest.importorskip("sb3_contrib")
    from test_bad_input_ppo import TINY_PPO
    from test_leaderboard import read_lines, run_leaderboard

    from optimizers.benchmark.leaderboard.jobs import ENTRY, SEED, for_job
    from optimizers.benchmark.leaderboard.stats import entry_labels
    from optimizers.cli.leaderboard import parse_args
    from optimizers.solvers.ppo import load_hyperparams, train

    assert for_job({"model_path": f"a/{ENTRY}/s{SEED}/m.pt", "n": 3}, "x", 2) == {
        "model_path": "a/x/s2/m.pt", "n": 3}
    assert for_job({"model_path": f"a/{ENTRY}/s{SEED}"}, None, 2) == {"model_path": f"a/{ENTRY}/s2"}
    paper = SUITE["paper-physical"]
    twin = dataclasses.replace(paper, id="paper-physical-twin", sweep=SMALL)
    suite = Suite(SUITE.name, SUITE.version, (dataclasses.replace(paper, sweep=SMALL), twin))
    path = write_suite(suite, tmp_path / "two.toml")
    settings = load_hyperparams("UnderactuatedAvoidRobust-v0", **TINY_PPO, eval_freq=0,
                                checkpoint_freq=0)  # fmt: skip
    train(settings=settings, total_timesteps=32, out=tmp_path / "models" / "paper-physical")
    template = str(tmp_path / "models" / ENTRY / "model.pt")
    given = json.dumps({"ppo": {"model_path": template}})

    with pytest.raises(SystemExit) as info:  # no model for the twin yet
        parse_args(["--suite", str(path), "--solvers", "ppo", "--solver-settings", given])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1, err
    assert "paper-physical-twin" in err and "model.pt" in err

    # {seed}: one policy per seed, every seed's file checked before any job
    seeded = json.dumps({"ppo": {"model_path": str(tmp_path / "models" / f"{ENTRY}{SEED}"
                                                   / "model.pt")}})  # fmt: skip
    shutil.copytree(tmp_path / "models" / "paper-physical", tmp_path / "models" / "paper-physical0")
    with pytest.raises(SystemExit) as info:  # seed 1 has no policy
        parse_args(["--suite", str(path), "--scenarios", "paper-physical", "--solvers", "ppo",
                    "--seeds", "0,1", "--solver-settings", seeded])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1, err
    assert "paper-physical1" in err and "paper-physical0" not in err
    parse_args(["--suite", str(path), "--scenarios", "paper-physical", "--solvers", "ppo",
                "--seeds", "0,", "--solver-settings", seeded])  # seed 0's file is there

    shutil.copytree(tmp_path / "models" / "paper-physical",
                    tmp_path / "models" / "paper-physical-twin")  # fmt: skip
    out = tmp_path / "lb"
    done = run_leaderboard("--suite", str(path), "--solvers", "ppo", "--seeds", "0,",
                           "--solver-settings", given, "--workers", "1", "--stats-reps", "20",
                           "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = read_lines(out)
    assert sorted(r["scenario"] for r in rows) == ["paper-physical", "paper-physical-twin"]
    for r in rows:
        assert r["settings"]["model_path"] == template
        assert r["resolved_settings"]["model_path"] == template.replace(ENTRY, r["scenario"])
        assert r["sweep"]["mode"] == "closed-loop"
    assert entry_labels(rows) == ["ppo", "ppo"]
