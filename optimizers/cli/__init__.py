"""The commands: ``ua-train-ga`` (:mod:`~optimizers.cli.train_ga`), ``ua-train-ppo``
(:mod:`~optimizers.cli.train_ppo`), ``ua-replay`` (:mod:`~optimizers.cli.replay`),
``ua-reproduce`` (:mod:`~optimizers.cli.reproduce`) and ``ua-leaderboard``
(:mod:`~optimizers.cli.leaderboard`), with PPO's two module commands
``python -m optimizers.cli.ppo_selection`` (:mod:`~optimizers.cli.ppo_selection`) and
``python -m optimizers.cli.plan_demonstrations``; and what they share: argument types
(:mod:`~optimizers.cli.args`), the output-folder options (:mod:`~optimizers.cli.run_options`)
and a run's result files (:mod:`~optimizers.cli.results`).

The commands sit on top: they may import everything else, nothing imports them
(docs/architecture.md).
"""
