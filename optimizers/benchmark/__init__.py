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
