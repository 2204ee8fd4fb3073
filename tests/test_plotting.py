"""Figures (ua_env.viz.plotting, ua_env.viz.run_figures) and ua-replay (optimizers.cli.replay).

The figures are checked for what can be checked without looking at them: a PNG is written,
it reads back at the size the figure and the dpi imply, and it is not blank. The replay is
checked end to end: a result.json built here goes in, a GIF with the expected number of
frames comes out, and every kind of bad input ends with exit status 2 and a message that
names the problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ua_env import load_scenario, simulate

pytest.importorskip("matplotlib")
iio = pytest.importorskip("imageio.v3")

from optimizers.cli import replay as replay_module  # noqa: E402
from ua_env.viz import plotting  # noqa: E402
from ua_env.viz import run_figures as figures  # noqa: E402

PAPER_FINAL = {"paper, Fig. 5": (1.042, 1.022, 1.025)}
# A sequence that the CTM (no virtual force) drives into the paper's obstacle at t = 1.82 s.
COLLIDING = [2, 2, 2, 1, 2, 0, 2, 2, 1, 0, 1, 0, 2, 0, 1, 2, 0, 1, 2, 1]


@pytest.fixture(scope="module")
def paper_result():
    return simulate("paper", [2] * 20)


@pytest.fixture(scope="module")
def moving_result():
    return simulate("moving-obstacle", [2] * 20)


@pytest.fixture(scope="module")
def collision_result():
    result = simulate("paper", COLLIDING, virtual_force=False)
    assert result.outcome.label == "collision"
    return result


def read_png(path: Path) -> np.ndarray:
    assert path.is_file() and path.stat().st_size > 0
    image = iio.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    # Not blank: a real figure has lines, text and fills in many colours.
    rgb = image[..., :3].astype(np.uint32)
    packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    assert np.unique(packed).size > 50
    return image


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["paper_result", "moving_result", "collision_result"])
def test_joint_angles_png(which, request, tmp_path):
    result = request.getfixturevalue(which)
    reference = PAPER_FINAL if which == "paper_result" else None
    path = plotting.plot_joint_angles(result, tmp_path / "sub" / "angles.png", reference=reference)
    assert path == tmp_path / "sub" / "angles.png"
    image = read_png(path)
    assert image.shape[:2] == (round(6.8 * plotting.DPI), round(9.5 * plotting.DPI))


def test_joint_angles_title_dpi_and_bad_reference(paper_result, tmp_path):
    path = plotting.plot_joint_angles(paper_result, tmp_path / "a.png", title="custom", dpi=50)
    assert read_png(path).shape[:2] == (340, 475)
    with pytest.raises(ValueError, match="2 angles; the arm has 3 joints"):
        plotting.plot_joint_angles(paper_result, tmp_path / "b.png", reference={"x": (1, 2)})


@pytest.mark.parametrize("which", ["paper_result", "moving_result", "collision_result"])
def test_motion_diagram_png(which, request, tmp_path):
    result = request.getfixturevalue(which)
    path = plotting.plot_motion_diagram(result, tmp_path / "motion.png")
    image = read_png(path)
    # The width is fixed (plot + legend column); the height follows the view's aspect.
    assert image.shape[1] == round((5.9 + 2.9 + 0.4) * plotting.DPI)
    assert (3.8 + 1.6) * plotting.DPI - 1 <= image.shape[0] <= (8.0 + 1.6) * plotting.DPI + 1


def test_motion_diagram_every_and_dpi(paper_result, tmp_path):
    path = plotting.plot_motion_diagram(paper_result, tmp_path / "m.png", every=100, dpi=60)
    assert read_png(path).shape[1] == round(9.2 * 60)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="every"):
            plotting.plot_motion_diagram(paper_result, tmp_path / "m.png", every=bad)


def test_comparison_png(paper_result, collision_result, tmp_path):
    results = {"VSDM": paper_result, "CTM": collision_result}
    image = read_png(plotting.plot_comparison(results, tmp_path / "cmp.png"))
    n = paper_result.scenario.n_joints
    assert image.shape[:2] == (round((1.0 + 2.1 * n) * plotting.DPI), round(9.5 * plotting.DPI))
    with pytest.raises(ValueError, match="at least one"):
        plotting.plot_comparison({}, tmp_path / "none.png")


def test_convergence_accepts_rows_and_pairs(tmp_path):
    evaluations = np.arange(1, 31) * 100
    best = 6.6e6 + 1e7 * np.exp(-evaluations / 800.0)
    rows = [
        {
            "generation": g,
            "evaluations": int(e),
            "best": float(b),
            "mean": float(50 * b),
            "median": float(3 * b),
        }
        for g, (e, b) in enumerate(zip(evaluations, best, strict=True))
    ]
    pairs = list(zip(evaluations.tolist(), best.tolist(), strict=True))
    expected = (round(4.6 * figures.DPI), round(7.5 * figures.DPI))
    for name, history in (("rows", rows), ("pairs", pairs), ("array", np.array(pairs))):
        path = figures.plot_convergence(history, tmp_path / f"{name}.png")
        assert read_png(path).shape[:2] == expected
    # A non-positive score cannot go on a log axis: the plot falls back to a linear one.
    figures.plot_convergence([(1, 0.0), (2, -1.0)], tmp_path / "linear.png", log=True)


@pytest.mark.parametrize(
    "history, message",
    [
        ([], "non-empty"),
        ([{"evaluations": 1}], "lacks the key"),
        ([(1, 2, 3)], "shape"),
        (["abc"], "pairs"),
    ],
)
def test_convergence_rejects_bad_history(history, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        figures.plot_convergence(history, tmp_path / "c.png")


# --------------------------------------------------------------------------------------
# ua-replay
# --------------------------------------------------------------------------------------


def write_result(path: Path, **overrides) -> Path:
    data = {
        "scenario": load_scenario("paper").to_dict(),
        "virtual_force": True,
        "best": {"sequence": [2] * 20},
    }
    data.update(overrides)
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def gif_frames(path: Path) -> np.ndarray:
    assert path.is_file() and path.stat().st_size > 0
    return iio.imread(path, index=None)


def test_replay_round_trip(tmp_path, capsys):
    pytest.importorskip("pygame")
    result_json = write_result(tmp_path / "result.json")
    code = replay_module.main([str(result_json), "--every", "50", "--size", "96"])
    assert code == 0
    gif = tmp_path / "replay.gif"  # the default: next to the JSON
    frames = gif_frames(gif)
    assert frames.shape[:3] == (1000 // 50 + 1, 96, 96)  # rows 0, 50, ..., 1000
    out = capsys.readouterr().out
    assert str(gif) in out and "21 frames" in out and "completed" in out


def test_replay_function_and_out_option(tmp_path, capsys):
    pytest.importorskip("pygame")
    scenario = load_scenario("paper")
    sequence = [2] * 20
    expected = simulate(scenario, sequence)
    result_json = write_result(
        tmp_path / "result.json", best={"sequence": sequence, "score": expected.score}
    )
    path = replay_module.replay(result_json, tmp_path / "a" / "b.gif", fps=10, every=300, size=64)
    assert path == tmp_path / "a" / "b.gif"
    assert gif_frames(path).shape[:3] == (5, 64, 64)  # rows 0, 300, 600, 900 and 1000

    # A recorded score that the re-simulation does not reproduce is reported, not fatal.
    write_result(result_json, best={"sequence": sequence, "score": expected.score * (1 + 1e-6)})
    out_gif = tmp_path / "c.gif"
    assert replay_module.main([str(result_json), "--out", str(out_gif), "--every", "500"]) == 0
    assert "warning: re-simulated score" in capsys.readouterr().err
    assert out_gif.is_file()


BAD_INPUTS = {
    "missing file": (None, "does not exist"),
    "not json": ("{not json", "not valid JSON"),
    "not an object": ("[1, 2, 3]", "must hold a JSON object"),
    "no best": ({"best": None}, "lacks the key(s) 'best'"),
    "no sequence": ({"best": {"score": 1.0}}, "'best.sequence'"),
    "short sequence": ({"best": {"sequence": [2] * 19}}, "shape (20,)"),
    "bad index": ({"best": {"sequence": [2] * 19 + [7]}}, "sequence[19] = 7"),
    "not integers": ({"best": {"sequence": ["a"] * 20}}, "integer PSC indices"),
    "virtual_force": ({"virtual_force": "yes"}, "'virtual_force' must be true or false"),
    "bad scenario": ({"scenario": {"name": "x", "colour": "red"}}, "invalid scenario"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_replay_bad_input_exits_2(case, tmp_path, capsys):
    content, message = BAD_INPUTS[case]
    path = tmp_path / "result.json"
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    elif isinstance(content, dict):
        write_result(path, **content)
        if content.get("best", 0) is None:  # drop the key altogether
            data = json.loads(path.read_text(encoding="utf-8"))
            del data["best"]
            path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(SystemExit) as excinfo:
        replay_module.main([str(path)])
    assert excinfo.value.code == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.startswith("ua-replay: error: ") and err.count("\n") == 1  # one line
    assert not (tmp_path / "replay.gif").exists()


@pytest.mark.parametrize("option", [["--fps", "0"], ["--every", "0"], ["--size", "-5"]])
def test_replay_bad_options_exit_2(option, tmp_path, capsys):
    path = write_result(tmp_path / "result.json")
    with pytest.raises(SystemExit) as excinfo:
        replay_module.main([str(path), *option])
    assert excinfo.value.code == 2
    assert option[0] in capsys.readouterr().err
