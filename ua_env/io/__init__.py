"""What every file and argument the project reads or writes goes through: one atomic writer
(:mod:`~ua_env.io.atomic`) and one set of checks for user-given values
(:mod:`~ua_env.io.checks`)."""
