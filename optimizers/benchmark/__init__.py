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


def suite_entry(suite: str, entry_id: str):
    """Entry ``entry_id`` of leaderboard suite ``suite`` (a packaged name or a suite file):
    its :class:`~optimizers.benchmark.suite.SuiteEntry`; a one-line ``ValueError`` naming
    an unknown suite or entry. Its scenario is what :mod:`optimizers.common.entries` reads
    for the rooms below this one, which name an entry as ``"SUITE:ID"``."""
    from optimizers.benchmark.suite import load_suite
    from ua_env.scenarios.scenario import ScenarioError

    try:
        return load_suite(suite)[entry_id]
    except (ScenarioError, FileNotFoundError) as exc:
        raise ValueError(str(exc)) from None
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None


register_entry_reader(lambda suite, entry_id: suite_entry(suite, entry_id).scenario)
