"""The genetic algorithm (``optimizers.solvers.ga``): DEAP-equal operators, no global state, the
exact optimum of a small case, determinism, and checkpoints that survive SIGKILL."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from deap import algorithms, base, tools
from helpers_solvers import (
    paper_k6,
    paper_k6_enumerated,
    read_checkpoint,
    read_logbook,
    read_result,
    run_train_ga,
    train_ga_command,
)

from optimizers.cli.train_ga import main as train_ga_main
from optimizers.solvers.base import Problem
from optimizers.solvers.ga import (
    LOGBOOK_HEADER,
    GeneticAlgorithm,
    _creator_classes,
    mutate_uniform_int,
    select_tournament,
    two_point_crossover,
)
from ua_env import load_scenario

SEEDS = range(300)


# -- the operators are DEAP's ------------------------------------------------------------


def test_two_point_crossover_equals_deap():
    inputs = random.Random(12345)
    for seed in SEEDS:
        size = inputs.randint(2, 30)
        a = [inputs.randint(0, 9) for _ in range(size)]
        b = [inputs.randint(10, 19) for _ in range(size + inputs.randint(0, 3))]
        random.seed(seed)
        theirs = tools.cxTwoPoint(list(a), list(b))
        rng = random.Random(seed)
        ours = two_point_crossover(rng, list(a), list(b))
        assert ours == theirs, f"seed {seed}"
        # Same draws: both generators are left in the same state.
        assert rng.random() == random.random(), f"seed {seed}"


def test_two_point_crossover_works_in_place_and_keeps_genes():
    rng = random.Random(0)
    a, b = list(range(10)), list(range(10, 20))
    out_a, out_b = two_point_crossover(rng, a, b)
    assert out_a is a and out_b is b
    assert sorted(a + b) == list(range(20))
    assert a != list(range(10))  # at least one gene swapped (cut1 < cut2 always)
    for i in range(10):  # position i holds gene i of one parent or the other
        assert {a[i], b[i]} == {i, i + 10}


def test_mutate_uniform_int_equals_deap():
    inputs = random.Random(54321)
    for seed in SEEDS:
        size = inputs.randint(1, 30)
        low = inputs.randint(0, 3)
        up = low + inputs.randint(0, 5)
        indpb = inputs.choice([0.0, 0.05, 0.1, 1 / 3, 0.5, 0.9, 1.0])
        genes = [inputs.randint(low, up) for _ in range(size)]
        random.seed(seed)
        theirs = tools.mutUniformInt(list(genes), low=low, up=up, indpb=indpb)
        rng = random.Random(seed)
        ours = mutate_uniform_int(rng, list(genes), low=low, up=up, indpb=indpb)
        assert ours == theirs, f"seed {seed}"
        assert all(low <= g <= up for g in ours[0])
        assert rng.random() == random.random(), f"seed {seed}"


def test_select_tournament_equals_deap():
    _, individual_cls = _creator_classes()
    inputs = random.Random(999)
    for seed in SEEDS:
        population = []
        for _ in range(inputs.randint(1, 25)):
            ind = individual_cls([inputs.randint(0, 2) for _ in range(5)])
            # Few distinct values, so that ties (first maximum wins) are exercised.
            ind.fitness.values = (float(inputs.randint(0, 6)),)
            population.append(ind)
        k = inputs.randint(1, 30)
        tournsize = inputs.randint(1, 5)
        random.seed(seed)
        theirs = tools.selTournament(population, k, tournsize)
        rng = random.Random(seed)
        ours = select_tournament(rng, population, k, tournsize)
        assert [id(i) for i in ours] == [id(i) for i in theirs], f"seed {seed}"
        assert rng.random() == random.random(), f"seed {seed}"


def test_select_tournament_minimises_the_score():
    """Fitness weights are (-1,): the tournament must pick the *lowest* score."""
    _, individual_cls = _creator_classes()
    population = []
    for score in (5.0, 1.0, 3.0):
        ind = individual_cls([0])
        ind.fitness.values = (score,)
        population.append(ind)
    winners = select_tournament(random.Random(0), population, k=50, tournsize=len(population))
    # With tournsize = 3 out of 3 the best is not always drawn, but nothing beats it.
    assert min(w.fitness.values[0] for w in winners) == 1.0
    many = select_tournament(random.Random(0), population * 30, k=20, tournsize=60)
    assert all(w.fitness.values[0] == 1.0 for w in many)


def test_variation_equals_deap_var_and():
    """The GA's generation step is DEAP's varAnd with its own generator."""
    scenario = paper_k6()
    _, individual_cls = _creator_classes()
    ga = GeneticAlgorithm(population=10, generations=1, crossover_rate=0.6, mutation_rate=0.4)
    indpb = min(1.0, ga.mutated_genes / scenario.n_intervals)
    deap_box = base.Toolbox()
    deap_box.register("mate", tools.cxTwoPoint)
    deap_box.register("mutate", tools.mutUniformInt, low=0, up=2, indpb=indpb)
    inputs = random.Random(7)
    for seed in range(100):
        parents = []
        for _ in range(inputs.randint(1, 12)):
            ind = individual_cls([inputs.randint(0, 2) for _ in range(scenario.n_intervals)])
            ind.fitness.values = (inputs.random(),)
            parents.append(ind)
        random.seed(seed)
        theirs = algorithms.varAnd(parents, deap_box, ga.crossover_rate, ga.mutation_rate)
        rng = random.Random(seed)
        problem = Problem(scenario, 10, True, np.random.default_rng(0), rng)
        ours = ga._vary(ga._toolbox(problem, rng), rng, parents)
        assert [list(i) for i in ours] == [list(i) for i in theirs], f"seed {seed}"
        assert [i.fitness.valid for i in ours] == [i.fitness.valid for i in theirs]
        assert rng.random() == random.random()


def test_ga_leaves_global_random_state_alone():
    random.seed(2024)
    np.random.seed(2024)  # noqa: NPY002 (the legacy global state is the point)
    py_state, np_state = random.getstate(), np.random.get_state()  # noqa: NPY002
    GeneticAlgorithm(population=10, generations=3).solve(paper_k6(), seed=1)
    assert random.getstate() == py_state
    after = np.random.get_state()  # noqa: NPY002
    assert after[0] == np_state[0] and np.array_equal(after[1], np_state[1])
    assert after[2:] == np_state[2:]


# -- search ---------------------------------------------------------------------------


def test_small_case_scenario_is_what_we_think():
    scenario = paper_k6()
    assert scenario.n_intervals == 6 and scenario.n_steps == 300
    paper = load_scenario("paper")
    # Only the horizon changed: still the paper's arm, obstacle, start and goal.
    assert (scenario.arm, scenario.obstacles) == (paper.arm, paper.obstacles)
    assert (scenario.start, scenario.goal) == (paper.start, paper.goal)
    sequences, scores = paper_k6_enumerated()
    assert len(sequences) == 3**6 == len(np.unique(sequences, axis=0))
    # The optimum is unique, so "found the optimum" also means "found this sequence".
    assert np.sum(scores == scores.min()) == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ga_finds_the_exact_optimum_of_a_small_case(seed):
    sequences, scores = paper_k6_enumerated()
    best = int(np.argmin(scores))
    for novel in (True, False):  # the default, and repeats allowed
        ga = GeneticAlgorithm(population=30, generations=40, novel_offspring=novel)
        result = ga.solve(paper_k6(), seed=seed)
        assert result.score == scores[best]
        np.testing.assert_array_equal(result.sequence, sequences[best])
    # With repeats allowed, the memo of seen sequences keeps it well below enumerating all
    # 729 (about 200 here); new children only spend them all (40 x 28 > 729).
    assert result.evaluations < len(sequences)


def _same_run(a, b):
    np.testing.assert_array_equal(a.sequence, b.sequence)
    assert a.score == b.score and a.energy == b.energy
    assert a.evaluations == b.evaluations
    assert a.history == b.history
    assert a.extra["logbook"] == b.extra["logbook"]


def test_same_seed_same_result_different_seed_differs():
    ga = GeneticAlgorithm(population=20, generations=8)
    random.seed(1)  # the global generator must not matter
    first = ga.solve("paper", seed=5)
    random.seed(2)
    second = GeneticAlgorithm(population=20, generations=8).solve("paper", seed=5)
    _same_run(first, second)
    assert [row["gen"] for row in first.extra["logbook"]] == list(range(9))
    assert list(first.extra["logbook"][0]) == LOGBOOK_HEADER
    other = ga.solve("paper", seed=6)
    assert other.extra["logbook"] != first.extra["logbook"]


class _Stop(Exception):
    pass


@pytest.mark.parametrize("failed_prefixes", [False, True])
def test_resume_in_process_continues_exactly(tmp_path, failed_prefixes):
    """Interrupt after generation 8 (last checkpoint: 6); the resumed run redoes only
    generations 7.. and ends where an uninterrupted run ends (with ``failed_prefixes`` too:
    the checkpoint keeps the failed prefixes, so the resumed run answers from memory what
    the uninterrupted one does)."""
    checkpoint = tmp_path / "checkpoint.json"
    settings = dict(population=20, generations=12, checkpoint_path=checkpoint, checkpoint_every=3,
                    failed_prefixes=failed_prefixes)  # fmt: skip

    def stop_at_8(row):
        if row["gen"] == 8:
            raise _Stop

    with pytest.raises(_Stop):
        GeneticAlgorithm(**settings, on_generation=stop_at_8).solve("paper", seed=4)
    assert read_checkpoint(checkpoint)["generation"] == 6

    seen = []
    resumed = GeneticAlgorithm(**settings, resume=True, on_generation=lambda r: seen.append(r))
    result = resumed.solve("paper", seed=4)
    assert [row["gen"] for row in seen] == list(range(7, 13))
    uninterrupted = GeneticAlgorithm(population=20, generations=12, failed_prefixes=failed_prefixes)
    reference = uninterrupted.solve("paper", seed=4)
    _same_run(result, reference)
    assert bool(read_checkpoint(checkpoint)["dead"]) == failed_prefixes


def test_resume_without_checkpoint_is_a_fresh_run(tmp_path):
    ga = GeneticAlgorithm(
        population=10, generations=3, checkpoint_path=tmp_path / "c.json", resume=True
    )
    _same_run(ga.solve("paper", seed=0), GeneticAlgorithm(10, 3).solve("paper", seed=0))


@pytest.fixture()
def written_checkpoint(tmp_path):
    path = tmp_path / "checkpoint.json"
    GeneticAlgorithm(population=10, generations=3, checkpoint_path=path, checkpoint_every=1).solve(
        paper_k6(), seed=3
    )
    assert read_checkpoint(path)["generation"] == 3
    return path


@pytest.mark.parametrize(
    ("change", "solve_kwargs", "message"),
    [
        (dict(population=12), {}, "settings"),
        (dict(generations=2), {}, "generation"),
        (dict(mutation_rate=0.3), {}, "settings"),
        (dict(tournament_size=2), {}, "settings"),
        (dict(failed_prefixes=False), {}, "failed_prefixes True .this run: False"),
        ({}, dict(scenario="paper"), "scenario"),
        ({}, dict(virtual_force=False), "virtual_force"),
        ({}, dict(seed=4), "seed"),
    ],
)
def test_resume_refuses_a_checkpoint_of_another_run(
    written_checkpoint, change, solve_kwargs, message
):
    settings = dict(population=10, generations=3, checkpoint_every=1) | change
    ga = GeneticAlgorithm(**settings, checkpoint_path=written_checkpoint, resume=True)
    kwargs = dict(scenario=paper_k6(), seed=3) | solve_kwargs
    with pytest.raises(ValueError, match=message) as info:
        ga.solve(kwargs.pop("scenario"), **kwargs)
    assert str(written_checkpoint) in str(info.value)


def test_resume_refuses_an_unknown_checkpoint_version(written_checkpoint):
    payload = read_checkpoint(written_checkpoint)
    payload["version"] = 999
    written_checkpoint.write_text(json.dumps(payload))
    ga = GeneticAlgorithm(population=10, generations=3, checkpoint_path=written_checkpoint,
                          resume=True)  # fmt: skip
    with pytest.raises(ValueError, match="version"):
        ga.solve(paper_k6(), seed=3)


def test_same_settings_resume_of_a_finished_run_repeats_it(written_checkpoint):
    finished = GeneticAlgorithm(population=10, generations=3).solve(paper_k6(), seed=3)
    ga = GeneticAlgorithm(population=10, generations=3, checkpoint_path=written_checkpoint,
                          checkpoint_every=1, resume=True)  # fmt: skip
    _same_run(ga.solve(paper_k6(), seed=3), finished)


# -- kill -9 and resume, with real processes -------------------------------------------

GENERATIONS = 60
GA_ARGS = ("--pop", "40", "--gens", str(GENERATIONS), "--seed", "3", "--quiet", "--no-figures",
           "--checkpoint-every", "1")  # fmt: skip
# Fields of result.json that may differ between two runs of the same problem.
RUN_SPECIFIC = ("wall_time_s", "solve_time_s", "command")


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    done = run_train_ga(*GA_ARGS, "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


def _generation(checkpoint: Path) -> int:
    try:
        return read_checkpoint(checkpoint)["generation"]
    except FileNotFoundError:
        return -1


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        train_ga_command(*GA_ARGS, "--out", str(out), *extra),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _wait_past(proc: subprocess.Popen, checkpoint: Path, past: int) -> bool:
    """Wait until ``proc`` has checkpointed a generation after ``past``; False if it ended."""
    deadline = time.monotonic() + 600  # generous: a cold numba cache compiles first
    while _generation(checkpoint) <= past:
        if proc.poll() is not None:
            return False
        assert time.monotonic() < deadline, "no checkpoint progress within 600 s"
        time.sleep(0.005)
    return True


def _kill(proc: subprocess.Popen) -> bool:
    """SIGKILL ``proc``; False if it had already ended."""
    if proc.poll() is not None:
        return False
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    return proc.returncode == -signal.SIGKILL


def _snapshot(out: Path, checkpoint: Path):
    try:
        info = os.stat(checkpoint)
        stat = (info.st_ino, info.st_size, info.st_mtime_ns)
    except FileNotFoundError:
        stat = None
    return frozenset(os.listdir(out)), stat


def _kill_at_next_write(proc: subprocess.Popen, out: Path, checkpoint: Path) -> bool:
    """SIGKILL ``proc`` the moment its folder or checkpoint changes: a temporary file
    appears (an atomic write has begun) or the checkpoint itself is touched (a non-atomic
    write has begun). False if the run ended first."""
    before = _snapshot(out, checkpoint)
    deadline = time.monotonic() + 60
    while _snapshot(out, checkpoint) == before:
        if proc.poll() is not None:
            return False
        assert time.monotonic() < deadline, "no checkpoint write within 60 s"
    return _kill(proc)


def _assert_checkpoint_whole(checkpoint: Path) -> int:
    payload = read_checkpoint(checkpoint)
    gen = payload["generation"]
    assert [row["gen"] for row in payload["logbook"]] == list(range(gen + 1))
    assert len(payload["population"]) == 40
    assert payload["evaluations"] == payload["logbook"][-1]["evaluations"]
    # Every rollout is remembered, and with failed_prefixes (the default) so is every
    # sequence answered from a failed rollout's genes, at no cost.
    assert len(payload["memo"]) >= payload["evaluations"] and payload["dead"]
    return gen


def _assert_same_as_reference(out: Path, reference: Path) -> None:
    ours, theirs = read_result(out), read_result(reference)
    for key in RUN_SPECIFIC:
        ours.pop(key), theirs.pop(key)
    assert ours["best"] == theirs["best"]
    assert ours["evaluations"] == theirs["evaluations"]
    assert ours == theirs
    logbook = read_logbook(out)
    assert logbook == read_logbook(reference)
    # Every generation exactly once: nothing lost, nothing repeated.
    assert [int(row["gen"]) for row in logbook] == list(range(GENERATIONS + 1))
    assert (out / "trajectory.csv").read_bytes() == (reference / "trajectory.csv").read_bytes()


def test_sigkill_then_resume_equals_an_uninterrupted_run(tmp_path, reference_run):
    out = tmp_path / "killed"
    checkpoint = out / "checkpoint.json"
    proc = _start(out)
    try:
        killed = _wait_past(proc, checkpoint, 10) and _kill(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert killed, f"the run finished before generation 10 could be killed: {proc.stderr.read()}"
    assert not (out / "result.json").exists()
    gen = _assert_checkpoint_whole(checkpoint)
    assert 10 < gen < GENERATIONS

    # --resume really reads the checkpoint (an ignored flag would rerun from scratch and
    # still match the reference): mark the checkpoint's generation 0 in a copy, in process.
    marked = tmp_path / "marked"
    marked.mkdir()
    payload = read_checkpoint(checkpoint)
    payload["logbook"][0]["worst"] = 12345.0
    (marked / "checkpoint.json").write_text(json.dumps(payload))
    assert train_ga_main([*GA_ARGS, "--out", str(marked), "--resume"]) == 0
    assert float(read_logbook(marked)[0]["worst"]) == 12345.0

    done = run_train_ga(*GA_ARGS, "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    _assert_same_as_reference(out, reference_run)


@pytest.mark.slow
def test_checkpoint_survives_sigkill_during_writes(tmp_path, reference_run):
    """Kill -9 a run that checkpoints every generation, five times, resuming after each:
    at the moment a checkpoint write begins, or at a random moment. The checkpoint is
    always whole, and the run still ends exactly like an uninterrupted one."""
    out = tmp_path / "run"
    checkpoint = out / "checkpoint.json"
    delays = random.Random(20240607)
    last, kills, in_write = -1, 0, 0
    for attempt in range(5):
        proc = _start(out, *(["--resume"] if attempt else []))
        try:
            # First let this process write a checkpoint of its own (it is past start-up
            # and loading), then strike.
            killed = _wait_past(proc, checkpoint, last)
            if killed and attempt % 2 == 0:
                tmp_before = set(out.glob("*.tmp"))
                killed = _kill_at_next_write(proc, out, checkpoint)
                in_write += bool(set(out.glob("*.tmp")) - tmp_before)
            elif killed:
                time.sleep(delays.uniform(0.0, 0.25))
                killed = _kill(proc)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if not killed:  # ran to the end before the kill: nothing more to interrupt
            assert proc.returncode == 0, proc.stderr.read()
            break
        kills += 1
        gen = _assert_checkpoint_whole(checkpoint)
        assert gen > last
        last = gen
    assert kills >= 3, "too few kills landed before the run ended; raise GENERATIONS"
    # The kill hit a write in progress (it left that write's temporary file behind) at
    # least once, so the file above survived a torn write, not only kills between writes.
    assert in_write >= 1
    # Leftover temporary files of interrupted writes are allowed until the next start;
    # nothing else is.
    expected = {".lock", "checkpoint.json", "logbook.csv", "result.json", "trajectory.csv"}
    assert {p.name for p in out.iterdir() if not p.name.endswith(".tmp")} <= expected
    done = run_train_ga(*GA_ARGS, "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    assert not list(out.glob("*.tmp")), "the resumed run removes the killed writes' leftovers"
    _assert_same_as_reference(out, reference_run)
