"""Sampled true arms for either plant: :func:`sample_true_arms` (docs/robustness.md).

:func:`ua_env.sample_models` draws true plants for the physical plant, whose controller
keeps the nominal model. The paper's model has no controller apart from the arm, so its
"model error" is the scenario itself with another arm; :func:`sample_paper_models` gives
those rows, from the same draws. :func:`sample_true_arms` picks the one of the two that
fits the scenario's plant, for the robustness track (:mod:`optimizers.benchmark.suite_robust`) and
the robust objective (:mod:`optimizers.solvers.robust`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import ModelBatch, stack_models
from ua_env.rollouts.sampling import draw_plants, sample_models
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["sample_paper_models", "sample_true_arms"]


def sample_paper_models(
    scenario: Scenario | str | Path,
    n: int,
    seed: int | None = None,
    *,
    heldout: bool = False,
    uncertainty=None,
) -> ModelBatch:
    """The draws of :func:`sample_models` played on the **paper** plant, one row each.

    The paper's model has no controller apart from the arm (eq. (16): the PSC law and
    the passive rows with the virtual force *are* the motion), so "the paper's model with
    its parameters off" can only mean the scenario with the draw's arm, simulated on
    that model: row i is ``scenario`` with draw i's masses, lengths, centres of mass and
    inertias, ``plant = "paper"``. Friction and noise have no place there and are
    dropped; so are obstacle offsets. The draws are those of the physical twin of
    ``scenario`` with the same name, seed and index (the same held-out set too), so the
    two plants are compared on the same arms (docs/robustness.md). Arguments as for
    :func:`sample_models`.
    """
    nominal = load_scenario(scenario)
    twin = nominal.with_plant("physical", Uncertainty())
    if uncertainty is None:
        uncertainty = nominal.uncertainty
    draws = draw_plants(twin, n, seed, heldout=heldout, uncertainty=uncertainty)
    return stack_models(
        [compile_model(dataclasses.replace(d.plant, plant="paper")) for d in draws]
    )


def sample_true_arms(
    scenario: Scenario,
    n: int,
    seed: int | None = None,
    *,
    heldout: bool = False,
    uncertainty=None,
) -> ModelBatch:
    """``n`` true arms of ``scenario``'s own plant, one row each: :func:`sample_paper_models`
    on the paper plant, :func:`ua_env.sample_models` on the physical one (the same draws
    for both). Arguments as for :func:`ua_env.sample_models`."""
    draw = sample_paper_models if scenario.plant == "paper" else sample_models
    return draw(scenario, n, seed, heldout=heldout, uncertainty=uncertainty)
