"""A memetic genetic algorithm built from DEAP's parts, and the paper's GA: the solver ``ga``.

A chromosome is a PSC sequence, one gene (a PSC index) per switching interval. Generation 0
is ``population`` sequences: ``seeded_fraction`` of them *structured plans*
(:func:`structured_plan`: 0 to 3 switches, one PSC held between them), the rest drawn gene by
gene. Every later generation:

1. *select* ``population - elites`` parents by tournament;
2. *vary* them as DEAP's ``varAnd`` does: two-point crossover of neighbours with
   probability ``crossover_rate``, then uniform integer mutation (each gene redrawn with
   probability ``gene_mutation_rate``, by default ``mutated_genes / K``) with probability
   ``mutation_rate``; with ``novel_offspring`` a child that repeats a sequence scored
   before, or a sibling, is mutated again until it is new
   (:func:`~optimizers.solvers.ga_operators.make_novel`);
3. *evaluate* every offspring whose genes changed, all in one :func:`ua_env.simulate_batch`
   call; fitness is the penalised score of :mod:`ua_env.physics.outcome` (lower is better). A
   sequence evaluated before is answered from the run's memory
   (:meth:`optimizers.solvers.base.Problem.evaluate`) and costs no evaluation, and so, with
   ``failed_prefixes`` (on by default), is one that starts with the genes of a failed rollout;
4. carry the ``elites`` best of the old population over unchanged (elitism);
5. *memetic step* (``local_search``): a first-improvement descent over ``receding``'s
   neighbourhood (single-gene changes and shifts of up to 3 genes) from each of the
   ``descents`` best offspring and from the best so far; each descent's end, if better than
   its start, replaces the worst individual (Lamarckian: the improved genes are inherited).
   After ``restart_after`` generations without a better best (and every multiple of it),
   the offspring are a fresh generation 0 instead of the varied parents (a restart that
   keeps the elites).

A memetic algorithm is still a GA: the population, selection, crossover and mutation are
the paper's; the descents spend evaluations of the same budget. Why: at the
board's budget of 5 000 evaluations the paper's GA (:data:`PAPER_SETTINGS`) ended short of
the goal on 12 of the 45 ``ua-bench-v3`` runs, all of ``four-segment`` among them. The
memetic settings were first chosen on those runs' seeds (3 descents a generation); on
validation seeds (100 up, never the board's 0-4) that choice reached the goal of
``four-segment`` in 2 of 10 runs, one descent a generation in 10 of 10, which is the default
(docs/solvers.md, "ga"). On more validation seeds (110-139) one descent still missed
``four-segment`` in 17 of 30: a converged population's children were one or two genes from
sequences already scored; 4 genes a mutation and only new children (``mutated_genes=4``,
``novel_offspring=True``) missed in 10, but at the boards' own budgets they cost E (up to
2.4x at 2 000 evaluations) and reached the goal no more often, so they are options, off by
default (docs/solvers.md). ``ua-train-ga`` and
``ua-reproduce`` run :data:`PAPER_SETTINGS`, the paper's GA unchanged.

DEAP supplies the ``creator`` classes, ``Toolbox``, ``HallOfFame``, ``Statistics`` and
``Logbook``. DEAP's own operators draw from the global :mod:`random` generator, so the
operators (:mod:`optimizers.solvers.ga_operators`) are DEAP's, rewritten to take the run's
own ``random.Random`` (they make the same draws in the same order; ``tests/test_ga.py``
checks them against DEAP's). Nothing here touches global state, and a run is a pure
function of its seed.

Checkpoints: every ``checkpoint_every`` generations, and after the last one, the whole
state (population, hall of fame, logbook, generator state, evaluation count) is written to
``checkpoint_path`` as JSON (:mod:`optimizers.solvers.ga_checkpoint`: data only, never a pickle,
every field checked on read), to a temporary file renamed over the old one, so a kill at
any moment leaves a complete checkpoint. ``resume=True`` continues from it and ends exactly
where an uninterrupted run would; a resume with more ``generations`` extends a finished
run.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from deap import base, creator, tools

from optimizers.solvers.base import Problem, Solver
from optimizers.solvers.ga_checkpoint import (
    LOGBOOK_HEADER,
    CheckpointError,
    check_checkpoint,
    read_checkpoint,
    write_checkpoint,
    written_settings,
)
from optimizers.solvers.ga_memetic import MAX_SEEDED_SWITCHES, descend, structured_plan
from optimizers.solvers.ga_operators import (
    make_novel,
    mutate_uniform_int,
    select_tournament,
    two_point_crossover,
)
from optimizers.solvers.registry import register_solver
from ua_env.io.checks import check_bool, check_int, check_number

__all__ = [
    "MAX_SEEDED_SWITCHES",
    "PAPER_SETTINGS",
    "CheckpointError",
    "CheckpointMismatch",
    "GeneticAlgorithm",
    "mutate_uniform_int",
    "select_tournament",
    "structured_plan",
    "two_point_crossover",
]


class CheckpointMismatch(ValueError):
    """``resume=True`` found a checkpoint of another run (settings, scenario, virtual force
    or seed differ, or it is past ``generations``); the message names what differs."""


def _creator_classes() -> tuple[type, type]:
    """DEAP's creator classes, made once per process (creator.create is global)."""
    if not hasattr(creator, "UaFitnessMin"):
        creator.create("UaFitnessMin", base.Fitness, weights=(-1.0,))
    if not hasattr(creator, "UaIndividual"):
        creator.create("UaIndividual", list, fitness=creator.UaFitnessMin)
    return creator.UaFitnessMin, creator.UaIndividual


def _seed_fingerprint(rng: random.Random) -> str:
    """A digest of a generator's state, taken before its first draw: equal for equal seeds.

    Checkpoints carry it so that resuming with another seed is refused: the restored
    generator state would silently continue the old seed's run under the new seed's name.
    """
    return hashlib.sha256(repr(rng.getstate()).encode()).hexdigest()


# -- the solver -------------------------------------------------------------------------


#: The largest population and number of generations the GA accepts: far beyond any useful
#: run (the paper's is 100 x 300), small enough that a typo (``--pop 100000000000``) is
#: refused at once instead of filling the memory or running for days.
MAX_POPULATION = 100_000
MAX_GENERATIONS = 1_000_000
#: Best individuals copied unchanged into the next generation, unless told otherwise.
DEFAULT_ELITES = 2
#: The paper's GA exactly (the defaults before the memetic settings): population 100, 300
#: generations, a random initial population, no memetic step, no restarts. ``ua-train-ga`` and
#: ``ua-reproduce`` run it (with their own population and generations), so that they redo
#: the paper's experiment: ``GeneticAlgorithm(**PAPER_SETTINGS)``. Read-only. ``descents``
#: is unused without the memetic step; it is set to the value its runs have always recorded,
#: so that their result.json and checkpoints read as before. ``failed_prefixes`` is the
#: GA's default (on): it changes no draw and no score of a run, only the rollouts counted.
PAPER_SETTINGS: Mapping[str, Any] = MappingProxyType(
    {"population": 100, "generations": 300, "seeded_fraction": 0.0, "local_search": False,
     "descents": 3, "restart_after": None, "novel_offspring": False, "mutated_genes": 2.0}
)  # fmt: skip
#: The least default budget with the memetic step: the board's budget (and ``receding``'s).
MEMETIC_BUDGET = 5_000


@register_solver
class GeneticAlgorithm(Solver):
    """The GA with DEAP: memetic by default, the paper's with :data:`PAPER_SETTINGS`.

    Args:
        population: individuals per generation (the paper: 100; 20 here gives the memetic
            step more generations of a budget); more than ``elites``, at most
            :data:`MAX_POPULATION`.
        generations: generations to run (the paper: 300), at most :data:`MAX_GENERATIONS`.
            With ``solve(budget=...)`` the run also stops when the budget cannot pay for
            another generation.
        crossover_rate: probability that a pair of neighbours is crossed over.
        mutation_rate: probability that an individual is mutated.
        gene_mutation_rate: per-gene redraw probability of a mutation; None means
            ``mutated_genes / K``.
        mutated_genes: genes a mutation redraws on average when ``gene_mutation_rate`` is
            None (the paper's 2, the default; 4 with ``novel_offspring`` reaches the goal of
            ``four-segment`` more often on validation seeds, at a cost in E:
            docs/solvers.md).
        tournament_size: aspirants per tournament.
        elites: best individuals copied unchanged into the next generation.
        seeded_fraction: share of generation 0 (and of a restart) that is structured plans
            (:func:`structured_plan`); the paper: 0.
        local_search: run the memetic step after every generation (the paper: off).
        descents: best offspring of a generation that the memetic step descends from,
            beside the best so far (1: on validation seeds of ``four-segment`` 3 descents
            left too few evaluations for the generations, and missed the goal 8 times in 10).
        restart_after: generations without a better best before a restart; None: never
            (the paper).
        novel_offspring: mutate a child again (up to
            :data:`~optimizers.solvers.ga_operators.NOVELTY_TRIES` times) while its
            sequence was scored before or is another child's of its generation, so that a
            generation scores about ``population - elites`` new sequences instead of the
            few a converged population offers (off, as in the paper).
        failed_prefixes: score a child that starts with the genes of a failed rollout from
            memory, at no cost (:attr:`optimizers.solvers.base.Solver.failed_prefixes`):
            the same search, which a budget then pays further (on by default since
            2026-12-24, docs/solvers.md, "More distinct early prefixes"; off: as before).
        checkpoint_path: where to write checkpoints (None: no checkpoints).
        checkpoint_every: generations between checkpoints.
        resume: continue from ``checkpoint_path`` if it exists. A checkpoint of another run
            (other settings, scenario, virtual force or seed; ``generations`` may grow, to
            extend a finished run) raises :class:`CheckpointMismatch` naming what differs;
            a corrupt one :class:`~optimizers.solvers.ga_checkpoint.CheckpointError`.
        on_generation: called as ``on_generation(record)`` after each generation with the
            logbook row (a dict: gen, evaluations, best, median, ...), e.g. for a progress bar.
    """

    name = "ga"
    ADDED_SETTINGS: Mapping[str, Any] = {"failed_prefixes": False}  # rows: stale_settings

    def __init__(
        self,
        population: int = 20,
        generations: int = 300,
        *,
        crossover_rate: float = 0.7,
        mutation_rate: float = 0.5,
        gene_mutation_rate: float | None = None,
        mutated_genes: float = 2.0,
        tournament_size: int = 3,
        elites: int = DEFAULT_ELITES,
        seeded_fraction: float = 0.25,
        local_search: bool = True,
        descents: int = 1,
        restart_after: int | None = 10,
        novel_offspring: bool = False,
        failed_prefixes: bool = True,
        checkpoint_path: str | Path | None = None,
        checkpoint_every: int = 10,
        resume: bool = False,
        on_generation=None,
    ):
        for label, value, low, high in (
            ("population", population, 2, MAX_POPULATION),
            ("generations", generations, 1, MAX_GENERATIONS),
            ("tournament_size", tournament_size, 1, None),
            ("checkpoint_every", checkpoint_every, 1, None),
        ):
            check_int(label, value, minimum=low, maximum=high)
        check_int("elites", elites, minimum=0)
        check_int("descents", descents, minimum=0)
        if elites >= population:
            raise ValueError(
                f"population {population} leaves no room beside the {elites} elites: "
                f"it must be at least {elites + 1}"
            )
        if restart_after is not None:
            check_int("restart_after", restart_after, minimum=1)
        self.population = population
        self.generations = generations
        self.crossover_rate = check_number("crossover_rate", crossover_rate, minimum=0, maximum=1)
        self.mutation_rate = check_number("mutation_rate", mutation_rate, minimum=0, maximum=1)
        self.gene_mutation_rate = None if gene_mutation_rate is None else check_number(
            "gene_mutation_rate", gene_mutation_rate, above=0, maximum=1)  # fmt: skip
        self.mutated_genes = check_number("mutated_genes", mutated_genes, above=0)
        self.tournament_size = tournament_size
        self.elites = elites
        self.seeded_fraction = check_number("seeded_fraction", seeded_fraction, minimum=0,
                                            maximum=1)  # fmt: skip
        self.local_search = bool(local_search)
        self.descents = descents
        self.restart_after = restart_after
        self.novel_offspring = bool(novel_offspring)
        self.failed_prefixes = check_bool("failed_prefixes", failed_prefixes, error=ValueError)
        self.checkpoint_path = Path(checkpoint_path) if checkpoint_path is not None else None
        self.checkpoint_every = checkpoint_every
        self.resume = resume
        self.on_generation = on_generation

    def default_budget(self, scenario) -> int:
        """``population (generations + 1)``: every generation of the paper's GA; with the
        memetic step at least :data:`MEMETIC_BUDGET`, since its descents spend evaluations
        too."""
        generations = self.population * (self.generations + 1)
        return max(generations, MEMETIC_BUDGET) if self.local_search else generations

    def settings(self) -> dict[str, Any]:
        """The hyperparameters, as written to result.json."""
        return {
            "population": self.population,
            "generations": self.generations,
            "crossover_rate": self.crossover_rate,
            "mutation_rate": self.mutation_rate,
            "gene_mutation_rate": self.gene_mutation_rate,
            "mutated_genes": self.mutated_genes,
            "tournament_size": self.tournament_size,
            "elites": self.elites,
            "seeded_fraction": self.seeded_fraction,
            "local_search": self.local_search,
            "descents": self.descents,
            "restart_after": self.restart_after,
            "novel_offspring": self.novel_offspring,
            "failed_prefixes": self.failed_prefixes,
        }

    # ---------------------------------------------------------------------------------
    def _toolbox(self, problem: Problem, rng: random.Random) -> base.Toolbox:
        _, individual_cls = _creator_classes()
        top = problem.n_controllers - 1
        indpb = self.gene_mutation_rate or min(1.0, self.mutated_genes / problem.n_intervals)
        toolbox = base.Toolbox()
        toolbox.register("gene", rng.randint, 0, top)
        toolbox.register(
            "individual", tools.initRepeat, individual_cls, toolbox.gene, problem.n_intervals
        )
        toolbox.register("population", tools.initRepeat, list, toolbox.individual)
        toolbox.register("mate", two_point_crossover, rng)
        toolbox.register("mutate", mutate_uniform_int, rng, low=0, up=top, indpb=indpb)
        toolbox.register("select", select_tournament, rng, tournsize=self.tournament_size)
        return toolbox

    @staticmethod
    def _statistics() -> tools.Statistics:
        stats = tools.Statistics(key=lambda ind: ind.fitness.values[0])
        for label, reduce in (("best", np.min), ("median", np.median), ("mean", np.mean),
                              ("worst", np.max)):  # fmt: skip
            stats.register(label, reduce)
        return stats

    def _evaluate(self, problem: Problem, individuals: list) -> int:
        """Score the individuals without a valid fitness, in one batch. Returns how many."""
        todo = [ind for ind in individuals if not ind.fitness.valid]
        if todo:
            scores = problem.evaluate(np.asarray(todo))  # checked there: a float gene is an error
            for ind, score in zip(todo, scores, strict=True):
                ind.fitness.values = (float(score),)
        return len(todo)

    def _vary(self, toolbox: base.Toolbox, rng: random.Random, parents: list) -> list:
        """DEAP's varAnd, with the run's generator."""
        offspring = [toolbox.clone(ind) for ind in parents]
        for i in range(1, len(offspring), 2):
            if rng.random() < self.crossover_rate:
                offspring[i - 1], offspring[i] = toolbox.mate(offspring[i - 1], offspring[i])
                del offspring[i - 1].fitness.values, offspring[i].fitness.values
        for i in range(len(offspring)):
            if rng.random() < self.mutation_rate:
                (offspring[i],) = toolbox.mutate(offspring[i])
                del offspring[i].fitness.values
        return offspring

    def _search(self, problem: Problem) -> dict[str, Any]:
        rng = problem.py_random
        origin = _seed_fingerprint(rng)  # before any draw: identifies the run's seed
        toolbox = self._toolbox(problem, rng)
        stats = self._statistics()
        state = self._load_checkpoint(problem, rng, origin) if self.resume else None
        if state is None:
            if problem.remaining < self.population:
                raise ValueError(f"a budget of {problem.budget} evaluations cannot pay for the "
                                 f"initial population of {self.population}: give a budget of "
                                 f"at least {self.population} or a smaller population")  # fmt: skip
            population = self._fresh(toolbox, problem, rng, self.population)
            hall = tools.HallOfFame(1)
            logbook = tools.Logbook()
            logbook.header = list(LOGBOOK_HEADER)
            self._evaluate(problem, population)
            hall.update(population)
            self._improve(problem, population, hall, rng, [])
            self._record(logbook, stats, population, 0, problem.evaluations)
            first_generation = 1
        else:
            population, hall, logbook, first_generation = state
        children = self.population - self.elites
        for gen in range(first_generation, self.generations + 1):
            if problem.remaining < children:  # cannot pay for a whole generation
                break
            elite = [toolbox.clone(ind) for ind in tools.selBest(population, self.elites)]
            if self._stagnant(logbook):
                offspring = self._fresh(toolbox, problem, rng, children)
            else:
                offspring = self._vary(toolbox, rng, toolbox.select(population, children))
                if self.novel_offspring:
                    make_novel(toolbox.mutate, problem, offspring)
            self._evaluate(problem, offspring)
            population = elite + offspring
            hall.update(population)
            self._improve(problem, population, hall, rng, tools.selBest(offspring, self.descents))
            self._record(logbook, stats, population, gen, problem.evaluations)
            due = gen % self.checkpoint_every == 0 or gen == self.generations
            if self.checkpoint_path is not None and due:
                self._save_checkpoint(problem, population, hall, logbook, gen, rng, origin)
        return {"logbook": [dict(row) for row in logbook], "settings": self.settings()}

    def _fresh(self, toolbox, problem: Problem, rng: random.Random, n: int) -> list:
        """``n`` new individuals: ``seeded_fraction`` of them structured plans
        (:func:`structured_plan`), the rest drawn gene by gene at random."""
        _, individual_cls = _creator_classes()
        seeded = round(self.seeded_fraction * n)
        plans = [structured_plan(rng, problem.n_intervals, problem.n_controllers)
                 for _ in range(seeded)]  # fmt: skip
        return [individual_cls(plan) for plan in plans] + toolbox.population(n=n - seeded)

    def _stagnant(self, logbook) -> bool:
        """Whether to restart: the best has not improved for a whole multiple of
        ``restart_after`` generations (read from the logbook, so a resumed run restarts
        where an uninterrupted one does)."""
        if self.restart_after is None:
            return False
        bests = [row["best"] for row in logbook]
        last = bests.index(min(bests))  # the generation that first reached today's best
        stalled = len(bests) - 1 - last
        return stalled > 0 and stalled % self.restart_after == 0

    def _improve(self, problem: Problem, population: list, hall, rng: random.Random,
                 starts: list) -> None:  # fmt: skip
        """The memetic step: a descent (:func:`~optimizers.solvers.ga_memetic.descend`) from
        each of ``starts``, then from the hall of fame's best; each sequence it ends on, if
        better than where it began, replaces the worst individual."""
        if not self.local_search:
            return
        _, individual_cls = _creator_classes()
        for start in [*starts, hall[0]]:
            genes, score = descend(problem, list(start), start.fitness.values[0], rng)
            if score < start.fitness.values[0]:
                ind = individual_cls(genes)
                ind.fitness.values = (score,)
                worst = max(range(len(population)),
                            key=lambda i: population[i].fitness.values[0])  # fmt: skip
                population[worst] = ind
                hall.update(population)

    def _record(self, logbook, stats, population, gen, evaluations) -> None:
        record = stats.compile(population)
        logbook.record(gen=gen, evaluations=evaluations, **record)
        if self.on_generation is not None:
            self.on_generation(dict(logbook[-1]))

    # -- checkpoints -------------------------------------------------------------------
    def _resume_settings(self) -> dict[str, Any]:
        """The settings a resume must match: all but ``generations``, which may grow."""
        return {k: v for k, v in self.settings().items() if k != "generations"}

    def _save_checkpoint(self, problem, population, hall, logbook, gen, rng, origin) -> None:
        version, words, gauss = rng.getstate()
        payload = {
            "settings": self.settings(),
            "seed_fingerprint": origin,
            "scenario": problem.scenario.to_dict(),
            "virtual_force": problem.virtual_force,
            "generation": gen,
            "population": [[list(ind), list(ind.fitness.values)] for ind in population],
            "hall_of_fame": [[list(ind), list(ind.fitness.values)] for ind in hall],
            "logbook": [dict(row) for row in logbook],
            "rng_state": [version, list(words), gauss],
            **problem.snapshot(),  # evaluations, best_score, best_sequence, history, memo
        }
        self.checkpoint_path.parent.mkdir(parents=True, exist_ok=True)
        write_checkpoint(self.checkpoint_path, payload)

    def _load_checkpoint(self, problem: Problem, rng: random.Random, origin: str):
        path = self.checkpoint_path
        if path is None or not (path.exists() or path.is_symlink()):
            return None
        payload = read_checkpoint(path)
        old, now = written_settings(payload), self._resume_settings()
        differ = sorted(k for k in old.keys() | now.keys() if k != "generations"
                        and old.get(k) != now.get(k))  # fmt: skip
        if differ:
            raise CheckpointMismatch(
                f"checkpoint {path} was written with other GA settings: "
                + ", ".join(f"{k} {old.get(k)!r} (this run: {now.get(k)!r})" for k in differ)
            )
        if payload["scenario"] != json_round_trip(problem.scenario.to_dict()):
            raise CheckpointMismatch(f"checkpoint {path} belongs to another scenario")
        if payload["virtual_force"] != problem.virtual_force:
            raise CheckpointMismatch(f"checkpoint {path} was written with virtual_force = "
                             f"{payload['virtual_force']}")  # fmt: skip
        if payload["seed_fingerprint"] != origin:
            raise CheckpointMismatch(f"checkpoint {path} was written by a run with another seed")
        k, p = problem.n_intervals, problem.n_controllers
        check_checkpoint(
            payload, path, n_intervals=k, n_controllers=p, generations=self.generations
        )
        _, individual_cls = _creator_classes()

        def rebuild(genes, values):
            ind = individual_cls(genes)
            ind.fitness.values = tuple(values) if isinstance(values, list) else (values,)
            return ind

        population = [rebuild(g, v) for g, v in payload["population"]]
        hall = tools.HallOfFame(1)
        hall.update([rebuild(g, v) for g, v in payload["hall_of_fame"]])
        logbook = tools.Logbook()
        logbook.header = list(LOGBOOK_HEADER)
        for row in payload["logbook"]:
            logbook.record(**row)
        problem.restore(payload)
        version, words, gauss = payload["rng_state"]
        rng.setstate((version, tuple(words), gauss))
        return population, hall, logbook, payload["generation"] + 1


def json_round_trip(data: Any) -> Any:
    """``data`` as it reads back from JSON (tuples become lists), to compare with a file."""
    return json.loads(json.dumps(data))
