"""The GA's checkpoint file: plain JSON, a format version, every field checked on read.

A checkpoint is a file a user can be handed, so it is data, never code: JSON only (no
pickle, which runs whatever a crafted file asks for). :func:`write_checkpoint` writes it
atomically (:mod:`ua_env.io.atomic`); :func:`read_checkpoint` refuses, with a
:class:`CheckpointError` naming the problem, anything that is not a whole checkpoint of
this format: an empty, truncated or binary file, a pickle checkpoint of an older ua-env
(recognised by its first byte and never loaded), JSON of the wrong shape, a missing key,
a generation outside ``[0, generations]``, a non-finite fitness, a gene outside
``[0, n_controllers)``, a random-generator state ``random.Random`` does not take.

The fields (``docs/solvers.md``, "Checkpoints"):

``format``, ``version``
    ``"ua-env GA checkpoint"`` and :data:`CHECKPOINT_VERSION`.
``settings``, ``seed_fingerprint``, ``scenario``, ``virtual_force``
    what a resume must match (:class:`optimizers.solvers.ga.GeneticAlgorithm` compares them;
    :func:`written_settings` fills in the settings an older ua-env did not record).
``generation``
    the last generation done.
``population``, ``hall_of_fame``
    ``[[genes...], fitness]`` pairs.
``logbook``
    the logbook rows so far (``gen, evaluations, best, median, mean, worst``).
``rng_state``
    ``random.Random.getstate()`` as lists.
``evaluations``, ``best_score``, ``best_sequence``, ``history``, ``memo``, ``dead``
    :meth:`optimizers.solvers.base.Problem.snapshot` (``dead``, the failed prefixes of
    ``failed_prefixes`` as ``[[genes...], score]`` pairs of 1 to K genes, is absent from a
    checkpoint written before it was kept and then read as none).
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ua_env.io.atomic import atomic_write_text
from ua_env.io.text_input import read_file_bytes

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "CheckpointError",
    "check_checkpoint",
    "checkpoint_settings",
    "read_checkpoint",
    "write_checkpoint",
    "written_settings",
]

CHECKPOINT_FORMAT = "ua-env GA checkpoint"
#: 3: JSON (2: a pickle of the same fields, refused since it could run code).
CHECKPOINT_VERSION = 3
LOGBOOK_HEADER = ["gen", "evaluations", "best", "median", "mean", "worst"]
# A Mersenne Twister state: 624 words and the position in them (random.Random.getstate).
_MT_WORDS = 625
#: The memetic settings of a checkpoint of an older ua-env, whose GA was the paper's.
SETTINGS_BEFORE_MEMETIC: Mapping[str, Any] = MappingProxyType(
    {"seeded_fraction": 0.0, "local_search": False, "descents": 3, "restart_after": None}
)
#: What a checkpoint from before ``novel_offspring``, ``mutated_genes``, ``failed_prefixes`` ran.
SETTINGS_BEFORE_NOVELTY: Mapping[str, Any] = MappingProxyType(
    {"novel_offspring": False, "mutated_genes": 2.0, "failed_prefixes": False}
)


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used: unreadable, corrupt, of another format, or
    with a field out of range. The message names the file and the problem."""


def write_checkpoint(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """``payload`` (the fields above, without format and version) to ``path`` as JSON,
    atomically: a kill mid-write leaves the old checkpoint."""
    document = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **payload}
    return atomic_write_text(path, json.dumps(document, allow_nan=False) + "\n")


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint at ``path``, parsed, with its format, version and the fields that
    identify its run checked (``settings``, ``scenario``, ``virtual_force``,
    ``seed_fingerprint``): what the caller compares with the run's before
    :func:`check_checkpoint` checks the rest. Raises :class:`CheckpointError`."""
    path = Path(path)
    try:  # a FIFO, a device or a huge file in its place is refused, not read
        # 2 GiB: a 100,000-strong population of long sequences takes a few hundred MB
        raw = read_file_bytes(path, what="checkpoint", error=CheckpointError, max_bytes=2**31)
    except FileNotFoundError as exc:
        raise CheckpointError(str(exc)) from None
    if raw[:1] == b"\x80":
        raise CheckpointError(
            f"checkpoint {path} is a pickle checkpoint of an older ua-env: it is not loaded "
            "(a pickle can run code); start the run afresh without --resume"
        )
    try:
        document = json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant)
    except _NotFinite as exc:
        raise CheckpointError(f"checkpoint {path} holds {exc}: no field may") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        reason = "empty" if not raw.strip() else f"not JSON ({type(exc).__name__})"
        raise CheckpointError(f"checkpoint {path} is {reason}: not a whole checkpoint") from None
    _Checker(path, 0, 0).header(document)
    return document


def written_settings(document: Mapping[str, Any]) -> dict[str, Any]:
    """The GA settings a checkpoint's run had: its ``settings``, with those it lacks (it was
    written before they existed) as its ua-env ran them (:data:`SETTINGS_BEFORE_MEMETIC`,
    :data:`SETTINGS_BEFORE_NOVELTY`)."""
    return {**SETTINGS_BEFORE_MEMETIC, **SETTINGS_BEFORE_NOVELTY, **document["settings"]}


def checkpoint_settings(path: str | Path) -> dict[str, Any]:
    """:func:`written_settings` of the checkpoint at ``path`` (read and its header checked
    by :func:`read_checkpoint`): what a command that resumes it runs with, where the user
    did not choose (``ua-train-ga --resume`` and ``failed_prefixes``). Raises
    :class:`CheckpointError`."""
    return written_settings(read_checkpoint(path))


def check_checkpoint(
    document: Mapping[str, Any], path: str | Path, *, n_intervals: int, n_controllers: int,
    generations: int,
) -> None:  # fmt: skip
    """Check the content of a checkpoint that :func:`read_checkpoint` returned.

    ``n_intervals`` and ``n_controllers`` are the run's K and P (genes must lie in
    ``[0, P)``, sequences have K of them) and ``generations`` the most it runs (the
    checkpoint's generation must lie in ``[0, generations]``); the population must have
    the size its settings give. Raises :class:`CheckpointError` naming the field.
    """
    _Checker(Path(path), n_intervals, n_controllers).content(document, generations)


class _NotFinite(ValueError):
    pass


def _refuse_constant(name: str):
    raise _NotFinite(name)  # NaN, Infinity or -Infinity


class _Checker:
    """The field checks of one file, each failing with a message naming the field."""

    def __init__(self, path: Path, n_intervals: int, n_controllers: int):
        self.path = path
        self.k = n_intervals
        self.p = n_controllers

    def fail(self, message: str):
        raise CheckpointError(f"checkpoint {self.path}: {message}")

    def field(self, document: Mapping, key: str, kind: type | tuple[type, ...]):
        if key not in document:
            self.fail(f"the field {key!r} is missing")
        value = document[key]
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            self.fail(f"{key!r} has the wrong type ({type(value).__name__})")
        return value

    def integer(self, value, what: str, low: int, high: int | None = None) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            self.fail(f"{what} must be an integer, got {value!r:.40}")
        if value < low or (high is not None and value > high):
            self.fail(f"{what} must be in [{low}, {high if high is not None else 'inf'}], "
                      f"got {value}")  # fmt: skip
        return value

    def finite(self, value, what: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"{what} must be a number, got {value!r:.40}")
        if not math.isfinite(value):
            self.fail(f"{what} must be finite, got {value}")
        return float(value)

    def sequence(self, genes, what: str, shortest: int | None = None) -> None:
        """A list of K genes in [0, P), or of ``shortest`` to K genes if given (a prefix)."""
        low = self.k if shortest is None else shortest
        if not isinstance(genes, list) or not low <= len(genes) <= self.k:
            count = self.k if shortest is None else f"{shortest} to {self.k}"
            self.fail(f"{what} must be a list of {count} genes")
        for gene in genes:
            self.integer(gene, f"a gene of {what}", 0, self.p - 1)

    def scored(self, pairs, what: str, count: int | None) -> None:
        if not isinstance(pairs, list) or (count is not None and len(pairs) != count):
            self.fail(f"{what!r} must be a list of {count if count is not None else ''} "
                      "[genes, fitness] pairs")  # fmt: skip
        for pair in pairs:
            if not isinstance(pair, list) or len(pair) != 2:
                self.fail(f"{what!r} must hold [genes, fitness] pairs")
            self.sequence(pair[0], what)
            fitness = pair[1]
            if isinstance(fitness, list):  # DEAP's fitness values: a 1-tuple
                if len(fitness) != 1:
                    self.fail(f"a fitness in {what!r} must have one value")
                fitness = fitness[0]
            self.finite(fitness, f"a fitness in {what!r}")

    def header(self, doc) -> None:
        if not isinstance(doc, dict):
            self.fail(f"a checkpoint is a JSON object, got {type(doc).__name__}")
        if doc.get("format") != CHECKPOINT_FORMAT:
            self.fail("not a GA checkpoint (no 'format': 'ua-env GA checkpoint')")
        if doc.get("version") != CHECKPOINT_VERSION:
            self.fail(f"format version {str(doc.get('version'))[:20]}, this ua-env reads "
                      f"version {CHECKPOINT_VERSION}")  # fmt: skip
        settings = self.field(doc, "settings", dict)
        self.integer(settings.get("population"), "the settings' population", 2)
        # ua-train-ga --resume runs with it (absent: a checkpoint of before, off)
        if not isinstance(settings.get("failed_prefixes", False), bool):
            self.fail("the settings' failed_prefixes must be true or false")
        self.field(doc, "scenario", dict)
        self.field(doc, "virtual_force", bool)
        self.field(doc, "seed_fingerprint", str)

    def content(self, doc, generations: int) -> None:
        population = doc["settings"]["population"]
        gen = self.integer(self.field(doc, "generation", int), "'generation'", 0, generations)
        self.scored(self.field(doc, "population", list), "population", population)
        self.scored(self.field(doc, "hall_of_fame", list), "hall_of_fame", None)
        logbook = self.field(doc, "logbook", list)
        if len(logbook) != gen + 1:
            self.fail(f"'logbook' must have {gen + 1} rows (generations 0..{gen})")
        for number, row in enumerate(logbook):
            if not isinstance(row, dict) or list(row) != LOGBOOK_HEADER:
                self.fail(f"logbook row {number} must have the keys {', '.join(LOGBOOK_HEADER)}")
            if row["gen"] != number:
                self.fail(f"logbook row {number} is of generation {row['gen']!r:.20}")
            self.integer(row["evaluations"], f"logbook row {number}'s evaluations", 0)
            for key in LOGBOOK_HEADER[2:]:
                self.finite(row[key], f"logbook row {number}'s {key}")
        self.rng_state(self.field(doc, "rng_state", list))
        self.problem(doc)

    def rng_state(self, state: list) -> None:
        words = state[1] if len(state) == 3 else None
        if (
            not isinstance(words, list)
            or len(words) != _MT_WORDS
            or not all(isinstance(w, int) and not isinstance(w, bool) for w in words)
            or not (state[2] is None or isinstance(state[2], float))
        ):
            self.fail("'rng_state' is not a random.Random state")
        try:
            random.Random().setstate((state[0], tuple(words), state[2]))
        except (TypeError, ValueError, OverflowError):
            self.fail("'rng_state' is not a random.Random state")

    def problem(self, doc) -> None:
        evaluations = self.integer(self.field(doc, "evaluations", int), "'evaluations'", 0)
        self.finite(self.field(doc, "best_score", (int, float)), "'best_score'")
        self.sequence(self.field(doc, "best_sequence", list), "'best_sequence'")
        for entry in self.field(doc, "history", list):
            if not isinstance(entry, list) or len(entry) != 2:
                self.fail("'history' must hold [evaluations, score] pairs")
            self.integer(entry[0], "an evaluation count in 'history'", 0, evaluations)
            self.finite(entry[1], "a score in 'history'")
        dead = doc.get("dead", [])  # absent from a checkpoint of before: none kept
        if not isinstance(dead, list) or len(dead) > evaluations:
            self.fail(f"'dead' must be a list of at most {evaluations} [genes, score] pairs")
        for pair in dead:
            if not isinstance(pair, list) or len(pair) != 2:
                self.fail("'dead' must hold [genes, score] pairs")
            self.sequence(pair[0], "'dead'", shortest=1)
            self.finite(pair[1], "a score in 'dead'")
        memo = self.field(doc, "memo", list)
        # A sequence answered from a failed prefix is remembered at no cost, so only a
        # search without them holds at most one sequence per evaluation.
        if len(memo) > evaluations and not dead:
            self.fail(f"'memo' holds more sequences than the {evaluations} evaluations")
        self.scored(memo, "memo", None)
