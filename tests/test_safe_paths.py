"""The shared primitives that protect output folders and inputs (docs/training.md, "What an
output folder is protected from"), each with several cases: names that become paths
(ua_env.io.names), files we own opened without following links (ua_env.io.owned),
finished runs and a run's own inputs never overwritten (ua_env.io.outdir), inputs that are
not regular files refused before they are opened and strict JSON (ua_env.io.text_input),
and the cost of a whole job (ua_env.io.cost).

The commands that use them are driven in test_bad_files.py.
"""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import numpy as np
import pytest

from ua_env.io.atomic import atomic_write_text
from ua_env.io.cost import MAX_JOB_ROWS, MAX_JOB_WORK, check_job_cost, job_work
from ua_env.io.memory import ResourceLimitError
from ua_env.io.names import MAX_NAME_BYTES, safe_file_name
from ua_env.io.outdir import (
    OutputError,
    check_not_an_input,
    check_replaceable,
    lock_output_dir,
    prepare_output_dir,
    refuse_finished_run,
    release_output_dir,
)
from ua_env.io.owned import open_owned, refuse_link
from ua_env.io.text_input import (
    MAX_INPUT_BYTES,
    open_input,
    parse_json,
    read_file_bytes,
    read_text_file,
)


def one_line(exc: pytest.ExceptionInfo, *words: str) -> str:
    text = str(exc.value)
    assert "\n" not in text, text
    for word in words:
        assert word in text, text
    return text


# -- 1. names that become paths -----------------------------------------------------------

HOSTILE_NAMES = ["../x", "../../etc/passwd", "/abs/path", "a/b", "a\\b", "a\x00b", "a\nb",
                 "a\rb\x1b[31m", "", ".", "..", ".hidden", "x" * 1000, "é" * 200, "$\\alpha$",
                 "\u202egnp.exe", "\udcff"]  # fmt: skip


@pytest.mark.parametrize("name", HOSTILE_NAMES, ids=range(len(HOSTILE_NAMES)))
def test_a_hostile_name_becomes_one_file_name_inside_the_folder(name, tmp_path):
    safe = safe_file_name(name)
    assert safe and safe not in (".", "..") and not safe.startswith(".")
    assert "/" not in safe and "\\" not in safe and "\x00" not in safe
    assert all(char.isprintable() and not char.isspace() for char in safe)
    assert len(safe.encode("utf-8")) <= MAX_NAME_BYTES
    target = tmp_path / f"ga-{safe}-seed0"
    assert target.resolve().parent == tmp_path.resolve()
    target.mkdir()  # the file system takes it as it is
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


@pytest.mark.parametrize("name", ["paper", "three-obstacles", "arm_v2.1", "Ω-test", "a+b"])
def test_an_ordinary_name_is_kept_as_it_is(name):
    assert safe_file_name(name) == name


def test_names_that_differ_never_share_a_file():
    names = ["a/b", "a_b", "a\nb", "a b", "x" * 500, "x" * 501, ".", "..", "", "_"]
    assert len({safe_file_name(n) for n in names}) == len(names)
    assert safe_file_name("a/b") == safe_file_name("a/b")  # and the same name gives one


def test_a_name_must_be_a_string():
    with pytest.raises(TypeError, match="a name must be a string"):
        safe_file_name(Path("a"))  # type: ignore[arg-type]


# -- 2. files we own: never through a link -------------------------------------------------


def test_open_owned_refuses_a_link_and_leaves_its_target(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    link = tmp_path / "results.jsonl"
    link.symlink_to(victim)
    with pytest.raises(OutputError) as info:
        open_owned(link, "a+b", label="results file")
    one_line(info, "results file", "results.jsonl", "symbolic link")
    assert victim.read_text() == "precious\n"


def test_open_owned_refuses_a_dangling_link_without_making_its_target(tmp_path):
    link = tmp_path / ".lock"
    link.symlink_to(tmp_path / "made-by-us")
    with pytest.raises(OutputError, match="symbolic link"):
        open_owned(link, "r+b")
    assert not (tmp_path / "made-by-us").exists()


@pytest.mark.parametrize("mode", ["a+b", "ab", "r+b"])
def test_open_owned_refuses_a_fifo_without_blocking(tmp_path, mode):
    fifo = tmp_path / "results.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(OutputError) as info:
        open_owned(fifo, mode)
    one_line(info, "FIFO")


def test_open_owned_refuses_a_directory_and_appends_to_a_file(tmp_path):
    (tmp_path / "dir").mkdir()
    with pytest.raises(OutputError, match="cannot be opened|directory"):
        open_owned(tmp_path / "dir", "a+b")
    path = tmp_path / "log"
    for line in (b"one\n", b"two\n"):
        with open_owned(path, "a+b") as handle:
            handle.write(line)
    assert path.read_bytes() == b"one\ntwo\n"


def test_a_lock_that_is_a_link_is_refused_and_its_target_kept(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    with pytest.raises(OutputError) as info:
        lock_output_dir(out)
    one_line(info, ".lock", "symbolic link")
    assert victim.read_text() == "precious\n"


def test_the_lock_still_holds_the_pid(tmp_path):
    lock = lock_output_dir(tmp_path)
    try:
        assert lock.read_text() == f"{os.getpid()}\n"
    finally:
        release_output_dir(tmp_path)


def test_an_atomic_write_refuses_a_target_that_is_a_link(tmp_path):
    victim = tmp_path / "victim.json"
    victim.write_text("precious")
    link = tmp_path / "result.json"
    link.symlink_to(victim)
    with pytest.raises(OutputError) as info:
        atomic_write_text(link, "new")
    one_line(info, "result.json", "symbolic link")
    assert link.is_symlink() and victim.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json", "victim.json"]


def test_refuse_link_passes_a_plain_or_missing_file(tmp_path):
    (tmp_path / "plain").write_text("x")
    assert refuse_link(tmp_path / "plain") == tmp_path / "plain"
    assert refuse_link(tmp_path / "missing") == tmp_path / "missing"


def test_a_default_folder_that_is_a_link_is_refused_a_named_one_is_not(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    link = tmp_path / "ga-paper-seed0"
    link.symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(OutputError) as info:
        prepare_output_dir(link, named=False)
    one_line(info, "default output folder", "symbolic link", "--out")
    assert prepare_output_dir(link) == link  # the user named it: followed
    assert list(elsewhere.iterdir()) == []


# -- 3. finished runs and a run's own inputs -----------------------------------------------


def test_a_finished_run_is_refused_without_resume_or_force(tmp_path):
    (tmp_path / "result.json").write_text("{}")
    with pytest.raises(OutputError) as info:
        refuse_finished_run(tmp_path)
    one_line(info, "finished run", "result.json", "--resume", "--force")
    refuse_finished_run(tmp_path, resume=True)
    refuse_finished_run(tmp_path, force=True)


def test_an_empty_or_unfinished_folder_is_not_a_finished_run(tmp_path):
    refuse_finished_run(tmp_path / "missing")
    refuse_finished_run(tmp_path)
    (tmp_path / "checkpoint.json").write_text("{}")  # interrupted: --resume's business
    refuse_finished_run(tmp_path)


def test_a_result_link_or_directory_also_marks_a_finished_run(tmp_path):
    (tmp_path / "result.json").symlink_to(tmp_path / "nowhere")
    with pytest.raises(OutputError, match="finished run"):
        refuse_finished_run(tmp_path, label="--out")


def test_an_output_that_is_an_input_is_refused_by_inode(tmp_path):
    rows = tmp_path / "board" / "results.jsonl"
    rows.parent.mkdir()
    rows.write_text("{}\n")
    (tmp_path / "hard").hardlink_to(rows)
    for same in (rows, tmp_path / "board" / ".." / "board" / "results.jsonl", tmp_path / "hard"):
        with pytest.raises(OutputError) as info:
            check_not_an_input(same, [None, rows], label="--export-ompl-db")
        one_line(info, "--export-ompl-db", "is the input", "results.jsonl")
    other = tmp_path / "bench.db"
    assert check_not_an_input(other, [rows], label="--export-ompl-db") == other
    other.write_text("")
    assert check_not_an_input(other, [rows, tmp_path / "missing"], label="x") == other
    assert rows.read_text() == "{}\n"


def test_only_a_file_of_the_kind_written_is_replaced(tmp_path):
    checkpoint = tmp_path / "checkpoint.json"
    checkpoint.write_text('{"generation": 3}')
    with pytest.raises(OutputError) as info:
        check_replaceable(checkpoint, magic=b"GIF8", kind="a GIF", label="--out")
    one_line(info, "--out", "checkpoint.json", "is not a GIF")
    gif = tmp_path / "old.gif"
    gif.write_bytes(b"GIF89a...")
    assert check_replaceable(gif, magic=b"GIF8", kind="a GIF", label="--out") == gif
    (tmp_path / "empty").write_bytes(b"")
    check_replaceable(tmp_path / "empty", magic=b"GIF8", kind="a GIF", label="--out")
    check_replaceable(tmp_path / "missing", magic=b"GIF8", kind="a GIF", label="--out")
    check_replaceable(checkpoint, magic=b"GIF8", kind="a GIF", label="--out", force=True)
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(OutputError, match="FIFO"):
        check_replaceable(tmp_path / "fifo", magic=b"GIF8", kind="a GIF", label="--out")
    assert checkpoint.read_text() == '{"generation": 3}'


# -- 4. inputs that are not regular files --------------------------------------------------


def _special_files(folder: Path) -> dict[str, tuple[Path, str]]:
    fifo = folder / "scenario.toml"
    os.mkfifo(fifo)
    directory = folder / "adir"
    directory.mkdir()
    sock_path = folder / "sock"
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(sock_path))  # the socket file stays after the socket is closed
    return {
        "fifo": (fifo, "is a FIFO (named pipe), not a regular file"),
        "dev-zero": (Path("/dev/zero"), "is a character device, not a regular file"),
        "directory": (directory, "is a directory, not a file"),
        "socket": (sock_path, "is a socket, not a regular file"),
    }


@pytest.mark.parametrize("case", ["fifo", "dev-zero", "directory", "socket"])
@pytest.mark.parametrize("reader", [read_text_file, read_file_bytes, open_input])
def test_an_input_that_is_not_a_regular_file_is_refused_at_once(case, reader, tmp_path):
    path, message = _special_files(tmp_path)[case]
    done = threading.Event()
    failure: list[BaseException] = []

    def read():
        try:
            with pytest.raises(ValueError) as info:
                reader(path, what="scenario file")
            one_line(info, "scenario file", str(path), message)
        except BaseException as exc:  # noqa: BLE001 - reported by the main thread
            failure.append(exc)
        done.set()

    threading.Thread(target=read, daemon=True).start()
    assert done.wait(10), "the reader blocked"  # a FIFO would block an open() forever
    if failure:
        raise failure[0]


def test_an_input_over_the_size_cap_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "big.json"
    with open(big, "wb") as handle:
        handle.truncate(MAX_INPUT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ValueError) as info:
        read_text_file(big, what="result file")
    one_line(info, "result file", f"{MAX_INPUT_BYTES + 1:,} bytes", "at most")
    small = tmp_path / "small.toml"
    small.write_text("x" * 100)
    with pytest.raises(ValueError, match="at most 10 are read"):
        read_text_file(small, max_bytes=10)
    assert read_text_file(small) == "x" * 100


def test_open_input_streams_without_a_cap_and_keeps_other_errors(tmp_path):
    path = tmp_path / "rows.jsonl"
    path.write_bytes(b"a\nb\n")
    with open_input(path, max_bytes=None) as handle:
        assert list(handle) == [b"a\n", b"b\n"]
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_text_file(tmp_path / "missing", what="scenario file")
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    with pytest.raises(ValueError, match="symbolic link loop"):
        read_file_bytes(loop)


# -- 5. strict JSON ------------------------------------------------------------------------


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("where", ['{{"energy": {}}}', "[1, {}]", '{{"a": [{{"b": {}}}]}}'])
def test_parse_json_refuses_non_finite_numbers_naming_the_source(constant, where):
    with pytest.raises(ValueError) as info:
        parse_json(where.format(constant), "'runs/x/result.json'")
    one_line(info, "runs/x/result.json", f"{constant} is not a JSON number")


def test_parse_json_keeps_strings_that_spell_the_constants_and_huge_numbers():
    assert parse_json('{"note": "NaN", "x": -1e308}', "x") == {"note": "NaN", "x": -1e308}


# -- 6. the cost of a whole job ------------------------------------------------------------


def test_job_work_is_rows_steps_links_links_and_obstacles():
    assert job_work(rows=1, steps=1000, links=3, obstacles=1) == 12_000
    assert job_work(rows=5, steps=2, links=10_000) == 5 * 2 * 10_000 * 10_000


@pytest.mark.parametrize(
    ("sizes", "words"),
    [
        ({"rows": 1_000, "steps": 10**6, "links": 3, "obstacles": 1_000},
         ["1,000 rows x 1,000,000 steps", "1,000 obstacles", "link-steps", "at most 1.0e+12"]),
        ({"rows": 1_000, "steps": 1_000, "links": 10_000}, ["10,000 links", "link-steps"]),
        ({"rows": MAX_JOB_ROWS + 1, "unit": "models"}, [f"{MAX_JOB_ROWS + 1:,} models"]),
        ({"rows": 10**7, "steps": 1000, "links": 3, "unit": "sub-envs"}, ["sub-envs"]),
    ],
)  # fmt: skip
def test_an_absurd_job_is_refused_in_one_line(sizes, words):
    with pytest.raises(ResourceLimitError) as info:
        check_job_cost("simulate_batch", **sizes)
    one_line(info, "simulate_batch", *words)


def test_the_project_s_own_jobs_are_far_below_the_limit():
    ga = check_job_cost("ga", rows=6_000, steps=1_000, links=3, obstacles=3)
    assert ga * 100 < MAX_JOB_WORK
    assert check_job_cost("x", rows=MAX_JOB_ROWS, steps=1_000, links=3) < MAX_JOB_WORK


@pytest.mark.parametrize(
    "sizes", [{"rows": 0}, {"rows": 2.0}, {"rows": 1, "steps": True}, {"rows": 1, "obstacles": -1}]
)
def test_job_sizes_must_be_integers_in_range(sizes):
    with pytest.raises(ValueError, match="must be an integer"):
        check_job_cost("x", **sizes)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda ua: ua.sample_models(_physical(ua), 10**7, seed=0), ["sample_models", "models"]),
        (lambda ua: ua.evaluate_robustness(_physical(ua), [2] * 20, n_models=10**7),
         ["evaluate_robustness", "10,000,000 models"]),
        (lambda ua: ua.envs.vector_env.UnderactuatedAvoidVectorEnv(num_envs=100_000),
         ["make_vec", "100,000 sub-envs", "65,536"]),
        # 100 000 rollouts of 1 000 000 steps (h = 1e-5 s): 1.2e12 link-steps
        (lambda ua: ua.simulate_batch(_fine(ua), np.zeros((100_000, 20), dtype=np.int64)),
         ["simulate_batch", "100,000 rows", "1,000,000 steps"]),
    ],
    ids=["sample_models", "evaluate_robustness", "make_vec", "simulate_batch"],
)  # fmt: skip
def test_the_library_refuses_an_absurd_job_before_any_work(call, words):
    import ua_env
    import ua_env.envs.vector_env  # noqa: F401 - reached through ua_env.envs below

    with pytest.raises(ResourceLimitError) as info:
        call(ua_env)
    one_line(info, *words)


def _fine(ua_env):
    import dataclasses

    return dataclasses.replace(ua_env.load_scenario("paper"), time_step=1e-5)


def _physical(ua_env):
    import dataclasses

    return dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")


def test_make_vec_still_names_num_envs_in_a_type_error():
    from ua_env.envs.vector_env import UnderactuatedAvoidVectorEnv

    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got True"):
        UnderactuatedAvoidVectorEnv(num_envs=True)
