"""A policy's figures on a set of random layouts, against the plans the set's feasibility
check stored: the summary that behaviour cloning, SAC and PPO's selection report the same way.

The rows are one per layout, with the keys of
:func:`optimizers.solvers.ppo.policy.evaluate_layouts`' rows (``layout_seed``, ``outcome``,
``energy``, ``reached_goal``); :func:`optimizers.common.torque_layouts.play_torque_layouts`
makes such rows for a torque policy. The reference is the plan stored for each layout in
the set's feasibility file (:func:`~optimizers.benchmark.layout_feasibility.load_feasibility`:
``receding`` at 5 000 rollouts where it reached the goal, else the search that did), so E
is compared where both the policy and the stored plan reach the goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from optimizers.benchmark.layout_feasibility import load_feasibility
from ua_env.rollouts.robustness import wilson_interval

__all__ = ["summarize_layout_rows"]


def summarize_layout_rows(rows: Sequence[dict], set_name: str = "heldout") -> dict[str, Any]:
    """The summary of ``rows`` (one per layout of the set ``set_name``, ``"heldout"`` or
    ``"validation"``):

    * ``layouts``, ``reached_goal`` (count), ``success_rate`` (the goal reached with no
      failure) and ``success_wilson_95`` (its 95 % Wilson interval, ``[low, high]``);
    * ``completion_rate``: no failure, goal or not;
    * ``energy_over_receding``: the sum of E over the layouts the policy brings to the goal
      and whose stored plan reaches it too, over the stored plans' sum there (NaN where
      there is no such layout); ``energy_layouts`` counts them.
    """
    if not rows:
        raise ValueError("no layout rows to summarise")
    records = {r.seed: r for r in load_feasibility(set_name).records}
    reached = [r for r in rows if r["reached_goal"]]
    planned = [r for r in reached
               if r["layout_seed"] in records and records[r["layout_seed"]].reached]  # fmt: skip
    ratio = float("nan")
    if planned:
        ratio = sum(r["energy"] for r in planned) / sum(
            records[r["layout_seed"]].energy for r in planned
        )
    low, high = wilson_interval(len(reached), len(rows))
    return {
        "layouts": len(rows),
        "reached_goal": len(reached),
        "success_rate": len(reached) / len(rows),
        "success_wilson_95": [low, high],
        "completion_rate": sum(r["outcome"] == "completed" for r in rows) / len(rows),
        "energy_over_receding": ratio,
        "energy_layouts": len(planned),
    }
