"""Crafted and corrupt files for the tests of bad input (test_bad_files, test_bad_ppo_files).

Not a test module: plain helpers, imported as ``from helpers_bad_files import ...``.
"""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import pytest

#: A tiny leaderboard run: one cheap job.
LB_TINY = ["--suite", "ua-bench-v1", "--scenarios", "paper", "--solvers", "constant",
           "--seeds", "1", "--budget", "3", "--workers", "1", "--quiet"]  # fmt: skip


class _Evil:
    """Unpickling this creates the file ``marker`` (``open(marker, "w")``)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def evil_pickle(marker: Path) -> bytes:
    return pickle.dumps(_Evil(marker), protocol=2)


def evil_sb3_zip(path: Path, marker: Path) -> Path:
    """An SB3 model zip whose ``data`` holds a cloudpickled field (as SB3 writes them)."""
    data = {"policy_class": {":type:": "<class 'x'>", ":serialized:": base64.b64encode(
        evil_pickle(marker)).decode()}}  # fmt: skip
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("_stable_baselines3_version", "2.9.2")
    return path


def error_lines(err: str) -> list[str]:
    """The lines of a stderr, less the notice a process prints when it compiles kernels
    (ua_env.physics.compile_notice: information, not part of an error)."""
    from ua_env.physics.compile_notice import NOTICE

    return [line for line in err.strip().splitlines() if line != NOTICE]


def one_line_error(capsys, code: int | None, *words: str) -> str:
    """The captured stderr: one line (the usage line of argparse aside), naming ``words``."""
    err = capsys.readouterr().err
    lines = [line for line in error_lines(err) if not line.startswith(("usage:", " "))]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], err
    return lines[0]


def exits_2(function, argv) -> None:
    with pytest.raises(SystemExit) as info:
        function(argv)
    assert info.value.code == 2
