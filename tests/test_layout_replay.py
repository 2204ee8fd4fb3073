"""Replay of failed layouts (optimizers.solvers.ppo.layout_replay): the buffer's rule, the wrapper
on the real compiled VecEnv, and PPO training with it."""

from __future__ import annotations

import numpy as np
import pytest

from optimizers.solvers.ppo import load_hyperparams, train
from optimizers.solvers.ppo.layout_replay import FailedLayouts, LayoutReplay
from ua_env.envs.sb3_vec_env import UnderactuatedAvoidVecEnv

RANDOM_ID = "UnderactuatedAvoidRandom-v0"


def test_a_failed_layout_stays_until_it_completes_in_a_row():
    buffer = FailedLayouts(capacity=4, retire_after=2)
    buffer.record(0, "a", failed=False)  # a completion of a layout never failed: nothing
    assert len(buffer) == 0
    buffer.record(1, "b", failed=True)
    buffer.record(1, "b", failed=False)
    buffer.record(1, "b", failed=True)  # the streak starts over
    buffer.record(1, "b", failed=False)
    assert 1 in buffer and buffer.layout(1) == "b"
    buffer.record(1, "b", failed=False)
    assert 1 not in buffer and buffer.retired == 1


def test_the_oldest_failure_leaves_a_full_buffer():
    buffer = FailedLayouts(capacity=3)
    for key in range(5):
        buffer.record(key, f"layout {key}", failed=True)
    assert [k for k in range(5) if k in buffer] == [2, 3, 4]
    picks = {buffer.pick(np.random.default_rng(s)) for s in range(50)}
    assert picks == {2, 3, 4}


def _play(venv, steps: int, action: int) -> list[tuple]:
    """Constant actions for ``steps`` steps; the events in order: ``("start", layout)`` at
    each reset, ``("end", layout, failed)`` at each episode's end."""
    episodes = venv.episodes
    venv.reset()
    events = [("start", s) for s in episodes.scenarios]
    actions = np.full(venv.num_envs, action)
    for _ in range(steps):
        before = list(episodes.scenarios)
        _, _, dones, infos = venv.step(actions)
        for e in np.flatnonzero(dones):
            events.append(("end", before[e], infos[e]["outcome"] != "completed"))
            events.append(("start", episodes.scenarios[e]))
    return events


def test_the_wrapper_replays_only_layouts_that_failed():
    venv = UnderactuatedAvoidVecEnv(4, random_layouts=True)
    venv.seed(5)
    replay = LayoutReplay(venv, fraction=0.5, capacity=64, seed=0)
    # PSC 2 throughout completes on most layouts and hits a circle on some
    events = _play(replay, 1500, action=2)
    outcomes = [event[2] for event in events if event[0] == "end"]
    assert any(outcomes) and not all(outcomes)
    failed, seen, replays, starts = set(), set(), 0, 0
    for event in events:
        key = id(event[1])
        if event[0] == "end":
            if event[2]:
                failed.add(key)
            continue
        starts += 1
        if key in seen:
            replays += 1
            assert key in failed, "a replayed layout had not failed before"
        seen.add(key)
    assert replays == replay.replayed > 20
    # about half the resets are replays once something failed; a constant policy fails a
    # replayed layout again, so nothing retires
    assert 0.3 < replays / starts < 0.55
    assert replay.buffer.retired == 0 and len(replay.buffer) <= 64


def test_fresh_draws_are_the_plain_envs_until_something_fails():
    plain = UnderactuatedAvoidVecEnv(3, random_layouts=True)
    plain.seed(11)
    wrapped = LayoutReplay(UnderactuatedAvoidVecEnv(3, random_layouts=True), 1.0, seed=0)
    wrapped.seed(11)
    plain.reset(), wrapped.reset()
    assert [s.obstacles for s in plain.episodes.scenarios] == [
        s.obstacles for s in wrapped.episodes.scenarios
    ]


def test_it_needs_the_native_random_layout_env():
    with pytest.raises(ValueError, match="random_layouts=True"):
        LayoutReplay(UnderactuatedAvoidVecEnv(2), 0.5)
    with pytest.raises(ValueError, match="replay fraction"):
        LayoutReplay(UnderactuatedAvoidVecEnv(2, random_layouts=True), 0.0)


@pytest.mark.parametrize(
    "env_id, changes, message",
    [
        ("UnderactuatedAvoid-v0", {"layout_replay": 0.3}, "layout_replay needs a random"),
        (RANDOM_ID, {"layout_replay": 0.3, "vec_env": "dummy"}, "on the native VecEnv"),
        (RANDOM_ID, {"layout_replay": 1.5}, r"layout_replay must be a number in \[0, 1\]"),
    ],
)
def test_bad_replay_settings_are_refused_before_training(env_id, changes, message):
    with pytest.raises(ValueError, match=message):
        settings = load_hyperparams(env_id, **changes)
        train(env_id, settings=settings, total_timesteps=64)


def test_ppo_trains_and_evaluates_with_replay(tmp_path):
    settings = load_hyperparams(
        RANDOM_ID, n_envs=4, n_steps=64, batch_size=128, n_epochs=1, layout_replay=0.5,
        eval_freq=512, n_eval_episodes=2, checkpoint_freq=0,
    )  # fmt: skip
    run = train(RANDOM_ID, settings=settings, total_timesteps=1024, seed=2, out=tmp_path)
    assert len(run.eval_curve) >= 2  # the evaluations ran on the replay's stack
    venv = run.model.get_env()
    while not isinstance(venv, LayoutReplay):
        venv = venv.venv
    assert venv.failures_seen > 0 and venv.replayed > 0
