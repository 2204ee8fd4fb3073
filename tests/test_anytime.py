"""The anytime curves' building blocks (optimizers.benchmark.anytime) on hand-made histories; the
curves of a real run are checked in test_board_report.py."""

from __future__ import annotations

import numpy as np

from optimizers.benchmark.anytime import improvements, step_values


def test_stored_history_keeps_the_improvements_and_the_end():
    history = [[8, 9.0, 0.1], [16, 9.0, 0.2], [24, 7.0, 0.3], [32, 7.0, 0.4], [40, 7.0, 0.5]]
    kept = improvements(history)
    assert kept == [[8, 9.0, 0.1], [24, 7.0, 0.3], [40, 7.0, 0.5]]
    grid = np.arange(1, 45, dtype=float)
    for column in (0, 2):  # the same step function along either axis
        full = step_values([h[column] for h in history], [h[1] for h in history], grid / 100 if
                           column else grid)  # fmt: skip
        thin = step_values([h[column] for h in kept], [h[1] for h in kept], grid / 100 if
                           column else grid)  # fmt: skip
        np.testing.assert_array_equal(full, thin)
    assert np.isnan(step_values([8], [9.0], np.array([7.0])))[0]
