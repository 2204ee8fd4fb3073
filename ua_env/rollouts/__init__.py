"""Whole rollouts: :func:`~ua_env.rollouts.simulate.simulate` plays one switching sequence,
:mod:`~ua_env.rollouts.batch` plays many at once (and many states one interval on)."""
