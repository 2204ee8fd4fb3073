"""The robustness track: the suite ``ua-robust-v1``, its held-out plants, and a real tiny
``ua-leaderboard --suite ua-robust-v1`` run with its columns and figure."""

from __future__ import annotations

import csv
import dataclasses
import json
import re

import numpy as np
import pytest
import tomli_w
from helpers_solvers import REPO_ROOT

import ua_env
from optimizers.benchmark.suite import RobustSpec, load_suite
from optimizers.benchmark.suite_robust import (
    BASES,
    LEVELS,
    PLANTS,
    SUITE_ROBUST,
    build_robust_suite,
    heldout_models,
    is_robust,
)
from optimizers.cli.leaderboard import parse_args
from optimizers.solvers.paper_draws import sample_paper_models, sample_true_arms
from ua_env.rollouts.sampling import draw_plants
from ua_env.scenarios.scenario import ScenarioError
from ua_env.scenarios.uncertainty import Uncertainty

SUITE = load_suite(SUITE_ROBUST)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_suite_loads_and_every_entry_validates():
    assert SUITE.name == SUITE_ROBUST and SUITE.version == 1 and is_robust(SUITE)
    v1 = load_suite("ua-bench-v1")
    assert len(SUITE.entries) == len(BASES) * len(PLANTS) * len(LEVELS) == 24
    seen = set()
    for entry in SUITE.entries:
        base = entry.scenario.name
        spec = entry.robustness
        seen.add((base, entry.scenario.plant, spec.level))
        # The nominal scenario of ua-bench-v1, on the entry's plant, no uncertainty table.
        assert entry.scenario == dataclasses.replace(v1[base].scenario, plant=entry.scenario.plant)
        assert entry.scenario.uncertainty.is_zero
        u = Uncertainty.from_dict(spec.uncertainty)
        assert (u.masses, u.lengths, u.com, u.inertias) == (spec.level,) * 4
        noisy = entry.scenario.plant == "physical" and spec.level == max(LEVELS)
        assert (u.q_noise, u.qd_noise) == ((1e-3, 1e-2) if noisy else (0.0, 0.0))
        assert entry.id == f"{base}-{entry.scenario.plant}-{round(100 * spec.level)}pct"
    assert seen == {(b, p, lv) for b in BASES for p in PLANTS for lv in LEVELS}
    # The stored file is what the builder makes (data, not code: a TOML file).
    assert build_robust_suite() == SUITE
    assert not is_robust(load_suite("ua-bench-v1"))


@pytest.mark.parametrize(
    "record, message",
    [
        ({"level": -0.1, "uncertainty": {}}, r"level must be a number in \[0, 1\)"),
        ({"level": 0.05, "uncertainty": {"masses": 1.5}}, r"uncertainty\.masses"),
        ({"level": 0.05, "uncertainty": {"mass": 0.1}}, r"mass"),
        ({"level": 0.05}, r"missing key\(s\) \['uncertainty'\]"),
    ],
)
def test_a_bad_robustness_record_is_refused_naming_it(tmp_path, record, message):
    data = {"name": "bad", "version": 1, "scenarios": [
        {"id": "x", "scenario": SUITE.entries[0].scenario.to_dict(), "robustness": record}]}
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    with pytest.raises(ScenarioError, match=message) as info:
        load_suite(path)
    assert "scenarios[0].robustness" in str(info.value)


def test_paper_plant_draws_are_the_perturbed_scenarios_on_the_paper_model():
    entry = SUITE["paper-paper-5pct"]
    models = heldout_models(entry.scenario, entry.robustness, 4)
    twin = dataclasses.replace(entry.scenario, plant="physical")
    draws = draw_plants(twin, 4, heldout=True, uncertainty=entry.robustness.uncertainty)
    sequence = [int(c) for c in "22212022101020120121"]
    batch = ua_env.simulate_batch(models, [sequence])
    for i, draw in enumerate(draws):
        alone = ua_env.simulate(dataclasses.replace(draw.plant, plant="paper"), sequence)
        assert batch.outcome[i] == alone.outcome
        assert batch.energy[i] == pytest.approx(alone.energy, rel=1e-12)
    # Common random numbers: the 1 % arms are the 5 % ones scaled down.
    small = draw_plants(twin, 4, heldout=True, uncertainty=SUITE["paper-paper-1pct"]
                        .robustness.uncertainty)  # fmt: skip
    nominal = np.asarray(entry.scenario.arm.masses)
    for a, b in zip(small, draws, strict=True):
        np.testing.assert_allclose(
            (np.asarray(b.plant.arm.masses) - nominal), 5 * (np.asarray(a.plant.arm.masses)
                                                            - nominal), rtol=1e-9)  # fmt: skip
    # Zero uncertainty: every row is the nominal paper scenario.
    nominal_rows = sample_paper_models(entry.scenario, 2, seed=3)
    same = ua_env.simulate_batch(nominal_rows, [sequence])
    assert same.energy[0] == same.energy[1] == ua_env.simulate(entry.scenario, sequence).energy


def test_true_arms_follow_the_scenarios_plant():
    """sample_true_arms plays the draws on the scenario's own plant: the paper rows are
    sample_paper_models', the physical ones sample_models' (same seed, same draws)."""
    sequence = np.array(SUITE["paper-paper-5pct"].scenario.n_intervals * [2])
    scores = {}
    for sid, draw in (("paper-paper-5pct", sample_paper_models),
                      ("paper-physical-5pct", ua_env.sample_models)):  # fmt: skip
        scenario, spread = SUITE[sid].scenario, SUITE[sid].robustness.uncertainty
        ours = ua_env.simulate_batch(
            sample_true_arms(scenario, 3, seed=4, uncertainty=spread), [sequence]
        )
        theirs = ua_env.simulate_batch(draw(scenario, 3, seed=4, uncertainty=spread), [sequence])
        np.testing.assert_array_equal(ours.score, theirs.score)
        scores[sid] = ours.score
    assert not np.array_equal(*scores.values())  # the two plants move the arms differently


BAD_ROBUST_ARGUMENTS = {
    "no plants": (["--heldout-models", "0"], r"--heldout-models: .*positive integer"),
    "more than the held-out set": (["--heldout-models", "5000"], r"at most 1000"),
    "not a number": (["--heldout-models", "many"], r"--heldout-models"),
    "robust settings, bad": (["--solver-settings", '{"ga": {"robust": {"models": 0}}}'],
                             r"ga: robust\.models must be an integer >= 1"),
    "robust settings, unknown": (["--solver-settings", '{"ga": {"robust": {"model": 3}}}'],
                                 r"unknown robust option"),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_ROBUST_ARGUMENTS)
def test_bad_robust_settings_exit_2_with_one_line(case, capsys):
    argv, message = BAD_ROBUST_ARGUMENTS[case]
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--suite", SUITE_ROBUST, *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert re.search(message, err), err
    assert len(err.splitlines()) <= 2  # the usage line and the one-line message


def test_heldout_models_needs_a_robust_suite(capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--heldout-models", "5"])
    assert exit_info.value.code == 2
    assert "needs a robustness suite" in capsys.readouterr().err


def test_heldout_models_default():
    assert parse_args(["--suite", SUITE_ROBUST]).heldout_models == 100


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    """A real tiny run: 2 entries, 2 solvers (one with its robust objective), 6 plants."""
    from test_leaderboard import run_leaderboard

    out = tmp_path_factory.mktemp("robust") / "lb"
    settings = json.dumps({"random": {"robust": {"models": 2}}})
    done = run_leaderboard(
        "--suite", SUITE_ROBUST, "--scenarios", "paper-paper-5pct,paper-physical-5pct",
        "--solvers", "constant,random", "--seeds", "0,", "--budget", "12",
        "--solver-settings", settings, "--heldout-models", "6", "--workers", "2",
        "--stats-reps", "20", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return out


def test_tiny_robust_run_has_the_columns_in_range(robust_run):
    out = robust_run
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 4
    for row in rows:
        figures = row["robust"]
        assert row["heldout_models"] == figures["n_models"] == 6
        assert 0 <= figures["successes"] <= 6
        low, high = figures["success_low"], figures["success_high"]
        assert 0 <= low <= figures["success_rate"] <= high <= 1
        # The independent truth: the row's plan on the same held-out plants.
        entry = SUITE[row["scenario"]]
        report = ua_env.evaluate_robustness(
            entry.scenario, row["sequence"],
            models=heldout_models(entry.scenario, entry.robustness, 6),
        )  # fmt: skip
        assert figures["successes"] == report.successes
        assert figures["score_cvar"] == pytest.approx(report.score_cvar, rel=1e-12)
        assert figures["score_cvar"] >= figures["score_mean"] - 1e-6 * abs(figures["score_mean"])
        assert figures["plant"] == entry.scenario.plant and figures["level"] == 0.05
    data = json.loads((out / "leaderboard.json").read_text())
    for a in data["aggregates"]:
        assert a["robust_trials"] == 6
        assert 0 <= a["robust_success_low"] <= a["robust_success_rate"] <= a["robust_success_high"]
    assert {(s["solver"], s["plant"]) for s in data["robust"]["summary"]} == {
        ("constant", "paper"), ("constant", "physical"), ("random", "paper"),
        ("random", "physical")}  # fmt: skip
    markdown = (out / "leaderboard.md").read_text()
    assert "## Robustness track" in markdown and "leaderboard-robust.png" in markdown
    assert "robust success (95% CI)" in markdown and "CVaR-90" in markdown
    with open(out / "leaderboard.csv", newline="") as handle:
        header = next(csv.reader(handle))
    assert {"robust_success_rate", "robust_energy_mean", "robust_cvar"} <= set(header)
    assert (out / "leaderboard-robust.png").read_bytes().startswith(PNG_MAGIC)
    html = (out / "leaderboard.html").read_text()
    assert "robust-section" in html and "robust success (95% CI)" in html


def test_robust_objective_trains_on_the_entry(robust_run):
    """random ran with its robust objective: its settings say so, and its nominal row
    replays (the forged-row check of a rerun passes: nothing is skipped)."""
    from test_leaderboard import run_leaderboard

    rows = [json.loads(line) for line in (robust_run / "results.jsonl").read_text().splitlines()]
    assert {json.dumps(r["settings"]) for r in rows if r["solver"] == "random"} == {
        json.dumps({"robust": {"models": 2}})}
    again = run_leaderboard("--suite", SUITE_ROBUST, "--scenarios",
                            "paper-paper-5pct,paper-physical-5pct", "--solvers", "constant",
                            "--seeds", "0,", "--budget", "12", "--heldout-models", "6",
                            "--stats-reps", "20", "--out", str(robust_run))  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert "skipped" not in again.stderr and "0 to run" in again.stderr


def test_repo_has_the_suite_file():
    assert (REPO_ROOT / "optimizers" / "benchmark" / "suites" / f"{SUITE_ROBUST}.toml").is_file()
    assert isinstance(SUITE.entries[0].robustness, RobustSpec)


def test_pooling_over_seeds_and_scenarios_counts_every_rollout():
    from optimizers.benchmark.leaderboard.robust_report import robust_summary
    from optimizers.benchmark.leaderboard.stats import robust_fields
    from ua_env.rollouts.robustness import wilson_interval

    def row(successes, energy, cvar):
        return {"robust": {"level": 0.05, "plant": "physical", "n_models": 10,
                           "successes": successes, "energy_mean": energy, "score_cvar": cvar}}

    pooled = robust_fields([row(10, 7.0e6, 8.0e6), row(4, 8.0e6, 2.0e9)])
    assert (pooled["robust_trials"], pooled["robust_successes"]) == (20, 14)
    assert (pooled["robust_success_low"], pooled["robust_success_high"]) == wilson_interval(14, 20)
    assert pooled["robust_energy_mean"] == pytest.approx((10 * 7.0e6 + 4 * 8.0e6) / 14)
    assert pooled["robust_cvar"] == pytest.approx((8.0e6 + 2.0e9) / 2)
    assert robust_fields([row(0, None, 1e9)])["robust_energy_mean"] is None
    assert robust_fields([{"score": 1.0}]) == {}
    summary = robust_summary([{**pooled, "solver": "ga"}, {**pooled, "solver": "ga"}])
    assert len(summary) == 1 and summary[0]["trials"] == 40 and summary[0]["successes"] == 28
    assert summary[0]["success_low"] == wilson_interval(28, 40)[0]
