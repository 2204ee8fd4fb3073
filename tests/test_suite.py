"""The packaged benchmark suites: stored for good, and the held-out one is the random env's."""

from __future__ import annotations

from importlib import resources

import gymnasium as gym
import pytest

import ua_env  # noqa: F401  (registers the env ids)
from optimizers.benchmark.suite import (
    HELDOUT_SUITE,
    HELDOUT_SUITE_V1,
    SUITE_V1,
    build_heldout_suite,
    build_suite,
    load_suite,
)
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS, HELDOUT_LAYOUT_SEEDS_V2
from ua_env.scenarios.scenario import ScenarioError


@pytest.mark.parametrize(
    ("name", "build"),
    [
        (SUITE_V1, build_suite),
        (HELDOUT_SUITE_V1, lambda: build_heldout_suite(HELDOUT_SUITE_V1)),
        (HELDOUT_SUITE, build_heldout_suite),
    ],
)
def test_packaged_suite_is_what_its_builder_draws(name, build):
    """The files are the draws, so a code change that would move a layout shows up here."""
    assert load_suite(name) == build()


@pytest.mark.parametrize(
    ("name", "version", "seeds"),
    [(HELDOUT_SUITE_V1, 1, HELDOUT_LAYOUT_SEEDS), (HELDOUT_SUITE, 2, HELDOUT_LAYOUT_SEEDS_V2)],
)
def test_heldout_suite_holds_every_heldout_layout_the_random_env_plays(name, version, seeds):
    suite = load_suite(name)
    assert suite.version == version
    assert [e.seed for e in suite.entries] == list(seeds)
    assert suite.ids() == [f"layout-{s}" for s in seeds]
    env = gym.make("UnderactuatedAvoidRandom-v0")
    for entry in suite.entries:
        _, info = env.reset(options={"layout_seed": entry.seed})
        assert info["layout_seed"] == entry.seed
        assert env.unwrapped.scenario == entry.scenario
        assert 1 <= len(entry.scenario.obstacles) <= 3


def test_suite_file_with_an_unknown_key_is_refused(tmp_path):
    packaged = resources.files("optimizers") / "benchmark" / "suites" / f"{SUITE_V1}.toml"
    text = packaged.read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text("colour = 'red'\n" + text, encoding="utf-8")
    with pytest.raises(ScenarioError, match="colour"):
        load_suite(bad)


def test_unknown_suite_name_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match="no-such-suite"):
        load_suite("no-such-suite")


def test_best_known_energy_round_trips_and_a_bad_one_is_refused(tmp_path):
    import dataclasses

    from optimizers.benchmark.suite import BestKnown, Suite, write_suite

    suite = load_suite(SUITE_V1).select(["paper", "random-00"])
    record = BestKnown(6680334.13, (2,) * 20, "receding", 5000, (0,), "2026-12-16")
    paper = dataclasses.replace(suite["paper"], best_known=record)
    stored = Suite(suite.name, suite.version, (paper, suite["random-00"]))
    path = write_suite(stored, tmp_path / "s.toml")
    again = load_suite(path)
    assert again == stored
    assert again["paper"].best_known_energy == 6680334.13
    assert again["random-00"].best_known_energy is None
    for bad in ("-1.0", "0", "'low'", "true", "nan"):
        text = path.read_text().replace("energy = 6680334.13", f"energy = {bad}")
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises(ScenarioError, match="energy must be a positive number"):
            load_suite(tmp_path / "bad.toml")
