"""The benchmark: versioned suites of scenarios (:mod:`~optimizers.benchmark.suite`,
:mod:`~optimizers.benchmark.suite_v2`, :mod:`~optimizers.benchmark.suite_robust`; the TOML
files in ``optimizers/benchmark/suites``), the certified optima of branch and bound
(:mod:`~optimizers.benchmark.branch_and_bound`), the statistics over seeds
(:mod:`~optimizers.benchmark.rliable_stats`), anytime curves
(:mod:`~optimizers.benchmark.anytime`) and the leaderboard that runs every solver on a suite
(:mod:`optimizers.benchmark.leaderboard`).

The benchmark may import ua_env, :mod:`optimizers.common` and :mod:`optimizers.solvers`;
never the commands (docs/architecture.md).
"""

from optimizers.common.entries import register_entry_reader


def _entry_scenario(suite: str, entry_id: str):
    """The scenario of entry ``entry_id`` of ``suite``, for :mod:`optimizers.common.entries`
    (the rooms below this one name an entry as ``"SUITE:ID"`` and cannot import it)."""
    from optimizers.benchmark.suite import load_suite
    from ua_env.scenarios.scenario import ScenarioError

    try:
        return load_suite(suite)[entry_id].scenario
    except (ScenarioError, FileNotFoundError) as exc:
        raise ValueError(str(exc)) from None
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None


register_entry_reader(_entry_scenario)
