"""One contract for PSC indices (ua_env.io.pscs), the same at every entry point that takes them:
integers only (Python or numpy ints, never bools or floats, not even 2.0), the expected shape,
and the first index out of range named by its position."""

from __future__ import annotations

import numpy as np
import pytest

from ua_env import UnderactuatedAvoidEnv, advance_states, load_scenario, simulate, simulate_batch
from ua_env.envs.episodes import EpisodeBatch
from ua_env.io.pscs import check_psc, check_pscs

SCENARIO = load_scenario("paper")
K = SCENARIO.n_intervals


def test_check_pscs_contract():
    view = np.array([[0, 1], [2, 2]], dtype=np.uint8)[:, ::-1]
    out = check_pscs(view, 3, name="s", shape=("B", 2))
    assert out.dtype == np.int64 and out.flags.c_contiguous and out.tolist() == [[1, 0], [2, 2]]
    for bad in ([2.0, 1.0], [True, False], ["1", "2"], [1.5, 2]):
        with pytest.raises(TypeError, match="integer array"):
            check_pscs(bad, 3, name="s", shape=(2,))
    with pytest.raises(ValueError, match=r"s must have shape \(B, 2\)"):
        check_pscs([1, 2], 3, name="s", shape=("B", 2))
    with pytest.raises(ValueError, match="empty"):
        check_pscs([], 3, name="s", shape=("B",))
    with pytest.raises(ValueError, match=r"s\[1, 0\] = 3 is not a PSC index: valid are 0 \.\. 2"):
        check_pscs([[0, 0], [3, -1]], 3, name="s", shape=("B", 2))


def test_check_psc_contract():
    assert check_psc(np.int16(2), 3) == 2 and check_psc(np.array([1]), 3) == 1
    for bad in (2.0, np.float32(1.0), True, np.bool_(True), np.array([1.0]), "1", None, [1]):
        with pytest.raises(TypeError, match="integer PSC index"):
            check_psc(bad, 3)
    with pytest.raises(ValueError, match=r"action = 3 is not a PSC index: valid are 0 \.\. 2"):
        check_psc(3, 3)
    with pytest.raises(ValueError, match="single PSC index"):
        check_psc(np.array([0, 1]), 3)


def test_every_entry_point_refuses_whole_floats_and_names_the_position():
    with pytest.raises(TypeError, match="integer"):
        simulate(SCENARIO, [2.0] * K)
    with pytest.raises(TypeError, match="integer"):
        simulate_batch(SCENARIO, np.full((2, K), 2.0))
    with pytest.raises(TypeError, match="integer"):
        advance_states(SCENARIO, [SCENARIO.start], 0, [2.0])
    with pytest.raises(ValueError, match=r"sequence\[4\] = 7"):
        simulate(SCENARIO, [2] * 4 + [7] + [2] * (K - 5))
    bad = np.full((3, K), 2)
    bad[1, 6] = -1
    with pytest.raises(ValueError, match=r"sequences\[1, 6\] = -1"):
        simulate_batch(SCENARIO, bad)
    with pytest.raises(ValueError, match=r"pscs\[1\] = 9"):
        advance_states(SCENARIO, np.tile(SCENARIO.start, (2, 1)), 0, [0, 9])
    env = UnderactuatedAvoidEnv(SCENARIO)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="integer PSC index"):
        env.step(2.0)
    episodes = EpisodeBatch.for_scenario(SCENARIO, 3)
    with pytest.raises(TypeError, match="integer"):
        episodes.check_actions(np.array([2.0, 2.0, 2.0]))
    with pytest.raises(ValueError, match=r"actions\[2\] = 3"):
        episodes.check_actions(np.array([0, 1, 3]))
