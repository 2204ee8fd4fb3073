"""Safety costs in Safety-Gymnasium's convention (docs/env.md, "Safety costs"):
``info["cost"]`` is 1.0 for exactly the steps whose clearance fell inside the dangerous zone
d_r, as pymunk's distance queries measure it on the env's own trajectory; the episode cost
is their sum in every env, in the 6-tuple wrapper and in the leaderboard's rows."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ua_env
from optimizers.benchmark.leaderboard import RESULTS_FILE
from optimizers.benchmark.leaderboard.columns import SCENARIO_NOTE
from optimizers.benchmark.leaderboard.report import write_outputs
from optimizers.benchmark.leaderboard.row_checks import forged_rows, row_problem
from optimizers.benchmark.leaderboard.store import ResultsLog
from optimizers.benchmark.suite import SUITE_V1, load_suite
from optimizers.cli.leaderboard import main
from ua_env.envs.registration import ENV_IDS, TORQUE_ENV_ID
from ua_env.envs.safety import continuous_cost, episode_cost, step_cost
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv
from ua_env.envs.torque_env import UnderactuatedAvoidTorqueEnv
from ua_env.scenarios.scene import Scene
from ua_env.wrappers import SafetyStep, SafetyVectorStep

PAPER = ua_env.load_scenario("paper")
D_R = PAPER.vsdm.danger_distance
#: PSC 2 throughout: completes the paper scenario, intervals 3-5 inside d_r (least 0.060 m).
ENTERS = [2] * 20
#: A completed plan that keeps every link at least 0.15 m from the obstacle.
STAYS_OUT = [int(c) for c in "20222102221121222212"]
#: The robust PSC plan of docs/robustness.md (enters d_r on the physical plant).
ROBUST_PLAN = [int(c) for c in "22221202211112112112"]


def play(env, actions):
    """Step ``env`` (reset first) through ``actions``; the infos of every step."""
    env.reset()
    infos = []
    for action in actions:
        *_, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def pymunk_costs(scenario, trajectory, steps_per_step):
    """(cost, continuous cost) of every env step, from pymunk's clearance of every state
    after an integration step; the margin of the nearest one to d_r, so that a cost
    cannot flip on rounding."""
    scene, n, h = Scene(scenario), scenario.n_joints, scenario.time_step
    clear = np.array([scene.min_clearance(x[:n], k * h) for k, x in enumerate(trajectory)])[1:]
    least = [clear[i : i + steps_per_step].min() for i in range(0, len(clear), steps_per_step)]
    least = np.array(least)
    d_r = scenario.vsdm.danger_distance
    costs = (least < d_r).astype(float)
    return costs, np.clip((d_r - least) / d_r, 0.0, 1.0), float(np.abs(least - d_r).min())


# ---------------------------------------------------------------------------------------
# The PSC env: the cost counts the intervals inside d_r
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("plan", "expected"), [(ENTERS, 3.0), (STAYS_OUT, 0.0)],
                         ids=["enters-d_r", "stays-out"])  # fmt: skip
def test_cost_counts_the_intervals_inside_the_dangerous_zone(plan, expected):
    env = gym.make("UnderactuatedAvoid-v0")
    infos = play(env, plan)
    assert infos[-1]["outcome"] == "completed" and len(infos) == 20
    costs, continuous, margin = pymunk_costs(PAPER, env.unwrapped.trajectory,
                                             PAPER.steps_per_interval)  # fmt: skip
    assert margin > 1e-6  # no interval's least clearance sits on d_r itself
    assert [i["cost"] for i in infos] == costs.tolist()
    assert all(isinstance(i["cost"], float) for i in infos)
    np.testing.assert_allclose([i["cost_continuous"] for i in infos], continuous, atol=1e-8)
    assert infos[-1]["episode_cost"] == costs.sum() == expected
    assert "episode_cost" not in infos[0]  # only at the end
    # a cost of 1 is a step with a positive continuous cost, and no other
    assert [i["cost"] == 1.0 for i in infos] == [i["cost_continuous"] > 0 for i in infos]
    # the same count from a recorded rollout (what the leaderboard replays)
    assert episode_cost(ua_env.simulate(PAPER, plan)) == expected
    _, info = env.reset()
    assert info["cost"] == info["cost_continuous"] == 0.0


def test_a_failed_episode_counts_its_collision_step():
    """The collision step is inside d_r by definition; the episode cost counts it."""
    collides = [2, 2, 2, 1, 2, 2, 0, 0, 1, 2, 0, 0, 1, 2, 0, 1, 1, 0, 2, 1]
    env = gym.make("UnderactuatedAvoid-v0")
    infos = play(env, collides)
    assert infos[-1]["outcome"] == "collision"
    assert infos[-1]["cost"] == 1.0 and infos[-1]["cost_continuous"] == 1.0
    costs, _, _ = pymunk_costs(PAPER, env.unwrapped.trajectory, PAPER.steps_per_interval)
    assert infos[-1]["episode_cost"] == costs.sum() == episode_cost(
        ua_env.simulate(PAPER, collides)
    )


def test_the_definitions():
    assert step_cost(0.0999, 0.1) == 1.0 and step_cost(0.1, 0.1) == 0.0
    assert step_cost(np.inf, 0.1) == 0.0 and continuous_cost(np.inf, 0.1) == 0.0
    assert continuous_cost(0.05, 0.1) == pytest.approx(0.5)
    assert continuous_cost(-0.01, 0.1) == 1.0 and continuous_cost(0.3, 0.1) == 0.0
    np.testing.assert_array_equal(step_cost(np.array([0.2, 0.05, -1.0]), 0.1), [0.0, 1.0, 1.0])


# ---------------------------------------------------------------------------------------
# Every registered id: the keys, and Gymnasium's checker still passes
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [*ENV_IDS, TORQUE_ENV_ID])
def test_every_env_reports_costs_and_passes_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert info["cost"] == 0.0 and info["cost_continuous"] == 0.0
    total, info = 0.0, {}
    terminated = False
    while not terminated:
        *_, terminated, _, info = env.step(env.action_space.sample())
        assert info["cost"] in (0.0, 1.0) and 0.0 <= info["cost_continuous"] <= 1.0
        total += info["cost"]
    assert info["episode_cost"] == total


def test_torque_env_costs_are_its_periods_inside_d_r():
    """The torques of the robust PSC plan on the physical plant, one per integration step
    (control_steps=1): the arm enters d_r; each step's cost against pymunk's clearance.
    Played open loop they diverge near the end: that last step's integration step is
    rejected, so it measured no clearance and costs 0."""
    env = UnderactuatedAvoidTorqueEnv(control_steps=1)
    scenario = env.unwrapped.scenario
    torques = ua_env.simulate(scenario, ROBUST_PLAN).torques
    infos = play(env, torques)
    assert infos[-1]["outcome"] == "diverged" and len(infos) == env.trajectory.shape[0]
    costs, continuous, margin = pymunk_costs(scenario, env.trajectory, 1)
    assert margin > 1e-9 and costs.sum() > 0
    assert [i["cost"] for i in infos] == [*costs.tolist(), 0.0]
    np.testing.assert_allclose([i["cost_continuous"] for i in infos[:-1]], continuous, atol=1e-8)
    assert infos[-1]["episode_cost"] == costs.sum()
    assert episode_cost(ua_env.simulate_torques(scenario, torques), steps_per_step=1) == costs.sum()


# ---------------------------------------------------------------------------------------
# The wrappers: Safety-Gymnasium's 6-tuple
# ---------------------------------------------------------------------------------------
def test_safety_step_returns_the_six_tuple():
    env = SafetyStep(gym.make("UnderactuatedAvoid-v0"))
    obs, info = env.reset()
    assert env.observation_space.contains(obs) and info["cost"] == 0.0
    costs = []
    for action in ENTERS:
        obs, reward, cost, terminated, truncated, info = env.step(action)
        assert isinstance(cost, float) and cost == info["cost"]
        assert isinstance(reward, float) and truncated is False
        costs.append(cost)
    assert terminated and sum(costs) == info["episode_cost"] == 3.0
    continuous = SafetyStep(gym.make("UnderactuatedAvoid-v0"), continuous=True)
    continuous.reset()
    *_, cost, _, _, info = continuous.step(2)
    assert cost == info["cost_continuous"]
    plain = SafetyStep(gym.make("CartPole-v1"))
    plain.reset(seed=0)
    with pytest.raises(ValueError, match="no 'cost'"):
        plain.step(0)


# ---------------------------------------------------------------------------------------
# The vector envs: the native one (and its 6-tuple wrapper) and the SB3 VecEnv
# ---------------------------------------------------------------------------------------
def scalar_costs(plan) -> list[float]:
    return [i["cost"] for i in play(gym.make("UnderactuatedAvoid-v0"), plan)]


def test_native_vector_env_infos_carry_the_costs():
    env = SafetyVectorStep(gym.make_vec("UnderactuatedAvoid-v0", num_envs=2))
    _, infos = env.reset(seed=0)
    np.testing.assert_array_equal(infos["cost"], [0.0, 0.0])
    got = []
    for k in range(20):
        _, _, costs, terminated, _, infos = env.step(np.array([ENTERS[k], STAYS_OUT[k]]))
        np.testing.assert_array_equal(costs, infos["cost"])
        assert infos["_cost"].all()
        got.append(costs)
    assert terminated.all()
    assert np.array(got).T.tolist() == [scalar_costs(ENTERS), scalar_costs(STAYS_OUT)]
    np.testing.assert_array_equal(infos["episode_cost"], [3.0, 0.0])
    assert infos["_episode_cost"].all()
    _, _, costs, _, _, infos = env.step(np.array([2, 2]))  # the autoreset step: no step ran
    np.testing.assert_array_equal(costs, [0.0, 0.0])
    assert "episode_cost" not in infos


def test_sb3_vec_env_infos_carry_the_costs():
    venv = UnderactuatedAvoidVecEnv(num_envs=2)
    venv.reset()
    expected = [scalar_costs(ENTERS), scalar_costs(STAYS_OUT)]
    for _episode in range(2):  # the second: the totals restarted at the autoreset
        got = []
        for k in range(20):
            _, _, dones, infos = venv.step(np.array([ENTERS[k], STAYS_OUT[k]]))
            got.append([info["cost"] for info in infos])
            assert dones.all() == (k == 19)
            assert all(("episode_cost" in info) == (k == 19) for info in infos)
        assert np.array(got).T.tolist() == expected
        assert [info["episode_cost"] for info in infos] == [3.0, 0.0]


# ---------------------------------------------------------------------------------------
# The leaderboard's cost column
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def board(tmp_path_factory):
    out = tmp_path_factory.mktemp("cost") / "lb"
    code = main(["--suite", SUITE_V1, "--scenarios", "paper", "--solvers", "constant,random",
                 "--seeds", "0,", "--budget", "60", "--workers", "1", "--stats-reps", "100",
                 "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    return out


def paper_table(markdown: str) -> list[dict[str, str]]:
    """The paper scenario's table in leaderboard.md, one dict per row by column title."""
    section = markdown.split("### paper\n", 1)[1].lstrip("\n").split("\n\n", 1)[0]
    lines = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines()]
    return [dict(zip(lines[0], cells, strict=True)) for cells in lines[2:]]


def _rows(out):
    return [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]


def _paper_scenarios(rows):
    suite = load_suite(SUITE_V1)
    return suite, {"paper": (rows[0]["scenario_digest"], suite["paper"].scenario)}


def test_board_rows_hold_the_replayed_cost_and_the_tables_show_it(board):
    rows = _rows(board)
    assert len(rows) == 2
    for row in rows:
        # the PSC env playing the row's plan counts the same intervals
        infos = play(gym.make("UnderactuatedAvoid-v0"), row["sequence"])
        assert row["cost"] == infos[-1]["episode_cost"]
    markdown = (board / "leaderboard.md").read_text()
    table = {cells["solver"]: cells["cost"] for cells in paper_table(markdown)}
    assert table == {row["solver"]: format(row["cost"], ".3g") for row in rows}
    assert SCENARIO_NOTE in markdown
    with (board / "leaderboard.csv").open() as handle:
        table = {r["solver"]: r for r in csv.DictReader(handle)}
    assert {float(table[r["solver"]]["cost_mean"]) for r in rows} == {r["cost"] for r in rows}
    page = (board / "leaderboard.html").read_text()
    assert "<th" in page and ">cost<" in page and "Safety-Gymnasium" in page


def test_a_forged_cost_is_caught_and_an_old_row_without_it_loads(board, tmp_path):
    rows = _rows(board)
    suite, scenarios = _paper_scenarios(rows)
    assert forged_rows(rows, scenarios) == []
    forged = dict(rows[0], cost=rows[0]["cost"] + 1.0)
    ((_, reason),) = forged_rows([forged], scenarios)
    assert "safety cost" in reason
    assert "cost" in row_problem(dict(rows[0], cost=-1.0))
    assert "cost" in row_problem(dict(rows[0], cost="none"))
    # rows written before the field: read, replayed, ranked, with a dash / an empty cell
    old = tmp_path / "old"
    old.mkdir()
    (old / RESULTS_FILE).write_text(
        "".join(json.dumps({k: v for k, v in r.items() if k != "cost"}) + "\n" for r in rows)
    )
    log = ResultsLog(old / RESULTS_FILE)
    read = list(log.read().values())
    assert log.skipped == [] and len(read) == 2
    assert forged_rows(read, scenarios) == []
    data = write_outputs(read, suite, old, stats_reps=100)
    assert {a["cost_mean"] for a in data["aggregates"]} == {None}
    table = paper_table((old / "leaderboard.md").read_text())
    assert [cells["cost"] for cells in table] == ["—", "—"]
    with (old / "leaderboard.csv").open() as handle:
        assert {r["cost_mean"] for r in csv.DictReader(handle)} == {""}
