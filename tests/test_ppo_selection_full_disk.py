"""``python -m optimizers.cli.ppo_selection`` on a disk that fills up: a real small tmpfs,
a real (tiny) training run, then the disk filled to the last byte and the finished run
scored again (``--rescore``), which writes ``seeds.csv`` and ``summary.json``. The write
that fails must end the command with one line and exit code 2, and leave every file the
earlier run wrote as it was.

Mounting a tmpfs needs root (CAP_SYS_ADMIN); elsewhere the test is skipped.
"""

from __future__ import annotations

import errno
import shutil
import subprocess

import pytest


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of its own, 64 MiB, unmounted at the end."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(disk)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {mounted.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk) -> None:
    """Write a filler file until the tmpfs refuses a byte more (ENOSPC)."""
    with open(disk / "filler", "wb", buffering=0) as handle:
        chunk = b"\0" * 65536
        while True:
            try:
                handle.write(chunk)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC, exc
                if len(chunk) == 1:
                    return
                chunk = chunk[: len(chunk) // 2]


def _files(folder) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_a_full_disk_ends_the_selection_in_one_line_and_keeps_the_earlier_files(
    small_disk, capsys
):
    from optimizers.cli.ppo_selection import main

    out = small_disk / "selection"
    # a tiny recipe (as test_ppo_selection's overrides test): two validation layouts
    overrides = ["n_envs=3", "n_steps=16", "batch_size=16", "n_epochs=1", "n_eval_episodes=2",
                 "eval_freq=48", "checkpoint_freq=0", "net_arch=[8, 8]"]
    args = ["--seeds", "0", "--heldout", "1", "--numba-threads", "1", "--out", str(out),
            *(a for o in overrides for a in ("--set", o))]  # fmt: skip
    assert main([*args, "--timesteps", "48"]) == 0
    before = _files(out)
    assert {"seeds.csv", "summary.json"} <= {str(p) for p in before}
    capsys.readouterr()

    _fill(small_disk)
    with pytest.raises(SystemExit) as stopped:
        main([*args, "--rescore"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("python -m optimizers.cli.ppo_selection: error: cannot write")
    assert "No space left on device" in err[0]
    # the summary and table of the earlier run, and its seed's files, as they were; no
    # half-written temporary file left beside them
    assert _files(out) == before
