"""The cost of a whole job, checked before it starts: each size can be within its own
limit (``docs/scenario_format.md``, "Limits") while their product is not, and a job of
1,000 obstacles x 10^6 steps x a GA's thousands of rollouts would run for weeks with
nothing said. :func:`check_job_cost` refuses such a job at once, with one line naming the
sizes and their product.

The unit is the **link-step**: one link's share of one RK4 step. A step of an n-link arm
among m obstacles costs n x (n + m) of them (the mass matrix and bias forces grow as n^2,
the link-obstacle distances as n m), so a job of R rollouts (rows, drawn plants,
sub-envs' episodes) of N steps is R x N x n x (n + m) link-steps. The paper scenario's
rollout (N = 1,000, n = 3, m = 1) is 12,000; a GA's default run about 7 x 10^7.

The limits, each a :class:`~ua_env.io.memory.ResourceLimitError`:

* :data:`MAX_JOB_ROWS`, the rollouts or drawn plants of one call (10^6);
* :data:`MAX_SUB_ENVS`, the sub-envs of one vector env (65,536): each steps every call;
* :data:`MAX_JOB_WORK`, the link-steps of one call: 10^12, about 10 hours of both cores of
  a 2-core machine (one RK4 step of the paper arm, 12 link-steps, takes about 0.85 us on
  one core: ``docs/performance.md``), a hundred times any call of the project's own
  commands.
"""

from __future__ import annotations

from ua_env.io.checks import check_int
from ua_env.io.memory import ResourceLimitError

__all__ = ["MAX_JOB_ROWS", "MAX_JOB_WORK", "MAX_SUB_ENVS", "check_job_cost", "job_work"]

#: The most rollouts or drawn plants in one call.
MAX_JOB_ROWS = 1_000_000
#: The most sub-envs of one vector env (``make_vec`` ``num_envs``).
MAX_SUB_ENVS = 65_536
#: The most link-steps (rows x steps x links x (links + obstacles)) in one call.
MAX_JOB_WORK = 10**12
# 12 link-steps in 0.85 us: the paper arm's RK4 step on one core (docs/performance.md).
_LINK_STEPS_PER_CORE_SECOND = 1.4e7


def job_work(*, rows: int, steps: int, links: int, obstacles: int = 0) -> int:
    """rows x steps x links x (links + obstacles): a job's link-steps (exact, an ``int``)."""
    return rows * steps * links * (links + obstacles)


def check_job_cost(
    what: str,
    *,
    rows: int,
    steps: int = 1,
    links: int = 1,
    obstacles: int = 0,
    scenario: object | None = None,
    unit: str = "rows",
    name: str | None = None,
    max_rows: int = MAX_JOB_ROWS,
    max_work: int = MAX_JOB_WORK,
) -> int:
    """Refuse, before any work, a job ``what`` (``"simulate_batch"``) of ``rows`` rollouts
    of ``steps`` RK4 steps each on an arm of ``links`` links among ``obstacles`` obstacles
    whose rows or link-steps pass the limits. A ``scenario`` (a
    :class:`~ua_env.Scenario`) gives its ``n_steps``, ``n_joints`` and obstacle count in
    place of ``steps``, ``links`` and ``obstacles``. ``unit`` is what a row is called in the
    message (``"models"``, ``"sub-envs"``), ``name`` the argument that gave ``rows``
    (``"num_envs"``; default ``unit``) in a type error. Returns the link-steps.

    Raises ``ValueError`` for a size that is not an integer or is below its minimum, and
    :class:`~ua_env.io.memory.ResourceLimitError` (a ``ValueError``) for a job past a limit::

        simulate_batch: 1,000 rows x 1,000,000 steps x 3 links x (3 links + 1,000
        obstacles) = 3.0e+12 link-steps; at most 1.0e+12 in one call (about 10 hours on
        two cores): lower one of the sizes or split the job
    """
    if scenario is not None:  # read, not imported: io imports nothing of ua_env
        steps, links = scenario.n_steps, scenario.n_joints  # type: ignore[attr-defined]
        obstacles = len(scenario.obstacles)  # type: ignore[attr-defined]
    rows = check_int(name or unit, rows, minimum=1, error=ValueError)
    steps = check_int("steps", steps, minimum=1, error=ValueError)
    links = check_int("links", links, minimum=1, error=ValueError)
    obstacles = check_int("obstacles", obstacles, minimum=0, error=ValueError)
    if rows > max_rows:
        raise ResourceLimitError(
            f"{what}: {rows:,} {unit}; at most {max_rows:,} in one call: split the job"
        )
    work = job_work(rows=rows, steps=steps, links=links, obstacles=obstacles)
    if work > max_work:
        hours = max_work / (2 * _LINK_STEPS_PER_CORE_SECOND) / 3600
        raise ResourceLimitError(
            f"{what}: {rows:,} {unit} x {steps:,} steps x {links:,} links x ({links:,} links "
            f"+ {obstacles:,} obstacles) = {float(work):.1e} link-steps; at most "
            f"{float(max_work):.1e} in one call (about {hours:.0f} hours on two cores): lower "
            "one of the sizes or split the job"
        )
    return work
