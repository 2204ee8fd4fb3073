"""The paper plant's sampled arms: :func:`sample_paper_models` (docs/robustness.md).

:func:`ua_env.sample_models` draws true plants for the physical plant, whose controller
keeps the nominal model. The paper's model has no controller apart from the arm, so its
"model error" is the scenario itself with another arm; this module gives those rows, from
the same draws, for the robustness track (:mod:`optimizers.suite_robust`) and the robust
objective on the paper plant (:mod:`optimizers.robust`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import ModelBatch, stack_models
from ua_env.rollouts.sampling import draw_plants
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = ["sample_paper_models"]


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
    twin = dataclasses.replace(nominal, plant="physical", uncertainty=Uncertainty())
    if uncertainty is None:
        uncertainty = nominal.uncertainty
    draws = draw_plants(twin, n, seed, heldout=heldout, uncertainty=uncertainty)
    return stack_models(
        [compile_model(dataclasses.replace(d.plant, plant="paper")) for d in draws]
    )
