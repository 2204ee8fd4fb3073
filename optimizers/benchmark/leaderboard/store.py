"""``results.jsonl``, the record of a leaderboard: rows appended one per line, fsync'ed."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from optimizers.benchmark.leaderboard.jobs import HELDOUT_FIELD, KEY_FIELDS, JobKey, canonical_json
from optimizers.benchmark.leaderboard.row_checks import row_problem
from ua_env.io.owned import OutputError, open_owned
from ua_env.io.text_input import open_input, parse_json

RESULTS_FILE = "results.jsonl"
_ROW = "the row"  # how parse_json names a line; _not_json keeps what follows


def _not_json(exc: ValueError) -> str:
    """Why a line is not a row, from parse_json's message: ``not JSON: NaN is not a JSON
    number``, ``not JSON: nests 100,000 levels deep; ...``."""
    detail = str(exc).removeprefix(f"{_ROW} ").removeprefix("is not valid JSON: ")
    return f"not JSON: {detail}"


def row_key(row: Mapping[str, Any]) -> JobKey:
    """The job key of a row of ``results.jsonl`` (KeyError if a field is missing)."""
    values = [row[name] for name in KEY_FIELDS]
    values[-1] = canonical_json(values[-1])
    values.append(row.get(HELDOUT_FIELD))  # None on suites without a robustness track
    return tuple(values)  # type: ignore[return-value]


class ResultsLog:
    """``results.jsonl``: rows appended one per line, each flushed and fsync'ed at once.

    A crash can cut the last line short; :meth:`read` skips such a line and :meth:`append`
    first ends it with a newline, so the fragment never swallows the next row. Every row
    read is checked (:func:`~optimizers.benchmark.leaderboard.row_checks.row_problem`): a line that
    is not UTF-8, not JSON or not a row of the right shape is skipped and listed in
    :attr:`skipped` with the reason.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.skipped: list[tuple[int, str]] = []  # (line number, why it is not a usable row)

    def read(self) -> dict[JobKey, dict[str, Any]]:
        """The rows by job key, first occurrence first (later duplicates are dropped)."""
        rows: dict[JobKey, dict[str, Any]] = {}
        self.skipped = []
        if not self.path.exists():
            return rows
        # A FIFO or a device in its place is refused, not read; rows are streamed: no cap.
        source = open_input(self.path, what="results file", error=OutputError, max_bytes=None)
        with source as handle:
            for number, raw in enumerate(handle, start=1):
                if not raw.strip():
                    continue
                try:
                    row = parse_json(raw.decode("utf-8"), _ROW)  # strict: no NaN, no key twice
                except UnicodeDecodeError:
                    self.skipped.append((number, "not UTF-8"))
                    continue
                except ValueError as exc:
                    self.skipped.append((number, _not_json(exc)))
                    continue
                problem = row_problem(row)
                if problem is not None:
                    self.skipped.append((number, problem))
                    continue
                rows.setdefault(row_key(row), row)
        return rows

    def append(self, row: Mapping[str, Any]) -> None:
        text = json.dumps(dict(row), allow_nan=False, separators=(",", ":")) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open_owned(self.path, "a+b", label="results file") as handle:  # never via a link
            size = handle.seek(0, os.SEEK_END)
            if size:
                handle.seek(size - 1)
                if handle.read(1) != b"\n":  # a line cut short by a crash
                    text = "\n" + text
            handle.write(text.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())
