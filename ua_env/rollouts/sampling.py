"""Sampled true plants: :func:`sample_models` and the held-out draws (docs/robustness.md).

The controller keeps the nominal scenario; each draw is a *true plant*, the arm that really
moves (its masses, lengths, centres of mass and inertias off by the scenario's
``[uncertainty]`` ranges) with its friction and its noise stream. The draws come out as a
:class:`~ua_env.physics.model_batch.ModelBatch`, one row per plant, which
:func:`ua_env.simulate_batch` and :func:`ua_env.advance_states` take directly.

Reproducibility. Draw i of a seed is generated from its own
``numpy.random.SeedSequence(entropy=seed, spawn_key=(TRAINING, i))``: it depends on the
seed and on i only, not on n, the machine or the thread count. Each draw takes the same
numbers in the same order whatever the ranges are (4 n uniforms in [-1, 1) for the four
relative factors, n uniforms for the friction, one 63-bit noise seed, 2 O standard normals
for the obstacle offsets), so the draws at two
uncertainty levels are the same plants scaled: common random numbers.

Held-out draws. Every benchmark scenario has a fixed set of :data:`HELDOUT_SIZE` draws,
versioned by :data:`HELDOUT_VERSION`, for final evaluation only: they are made from
``SeedSequence(entropy=HELDOUT_ENTROPY, spawn_key=(HELDOUT, HELDOUT_VERSION, crc32(name),
i))``, an input no user seed can give (user seeds are in [0, 2**63) with the spawn key
``(TRAINING, i)``), so training and search, which draw with a seed, never see them.
``sample_models(..., heldout=True)`` gives them and refuses a seed.
"""

from __future__ import annotations

import dataclasses
import zlib
from pathlib import Path

import numpy as np

from ua_env.io.checks import check_int
from ua_env.io.cost import check_job_cost
from ua_env.physics.model import compile_model
from ua_env.physics.model_batch import ModelBatch, stack_models
from ua_env.scenarios.parts import Arm, ScenarioError
from ua_env.scenarios.plant import Disturbances, draw_disturbances
from ua_env.scenarios.scenario import Scenario, load_scenario
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "HELDOUT",
    "HELDOUT_ENTROPY",
    "HELDOUT_SIZE",
    "HELDOUT_VERSION",
    "TRAINING",
    "PlantDraw",
    "draw_plants",
    "draw_seed_sequence",
    "resolve_uncertainty",
    "sample_models",
]

#: The first spawn-key word of draws made from a user's seed (training, search, tests).
TRAINING = 0
#: The first spawn-key word of the held-out draws.
HELDOUT = 1
#: The version of the held-out set: bump it (and say so in docs/robustness.md) to change it.
HELDOUT_VERSION = 1
#: How many held-out draws each scenario has.
HELDOUT_SIZE = 1000
#: The held-out draws' entropy, a 128-bit constant beyond the range of user seeds.
HELDOUT_ENTROPY = 0x5EED_0F_4E1D_0000_75E7_0000_0000_0001


@dataclasses.dataclass(frozen=True)
class PlantDraw:
    """One sampled true plant: its arm (as a scenario) and its disturbances."""

    plant: Scenario
    disturbances: Disturbances


def draw_seed_sequence(scenario: Scenario, index: int, seed: int | None) -> np.random.SeedSequence:
    """The SeedSequence of draw ``index``: of the user ``seed``, or held out if None."""
    if seed is None:
        key = (HELDOUT, HELDOUT_VERSION, zlib.crc32(scenario.name.encode()), index)
        return np.random.SeedSequence(HELDOUT_ENTROPY, spawn_key=key)
    return np.random.SeedSequence(seed, spawn_key=(TRAINING, index))


def resolve_uncertainty(scenario: Scenario, uncertainty) -> Uncertainty:
    """The uncertainty to sample: ``uncertainty`` (an Uncertainty or a table) if given,
    else the scenario's; a non-zero one needs the physical plant (``ValueError``)."""
    return scenario.plant_spec.replaced(uncertainty=uncertainty).uncertainty


def _draw(scenario: Scenario, u: Uncertainty, sequence: np.random.SeedSequence) -> PlantDraw:
    arm = scenario.arm
    n = arm.n_joints
    rng = np.random.default_rng(sequence)
    unit = rng.uniform(-1.0, 1.0, size=(4, n))  # masses, lengths, com, inertias
    disturbances = draw_disturbances(u, rng, n, len(scenario.obstacles),
                                     base=scenario.disturbances, time_step=scenario.time_step)
    factor = {name: 1.0 + getattr(u, name) * unit[i] for i, name in enumerate(
        ("masses", "lengths", "com", "inertias"))}  # fmt: skip
    lengths = tuple(float(v) for v in np.asarray(arm.lengths) * factor["lengths"])
    com = np.asarray(arm.com) * factor["com"]
    com = tuple(float(min(max(c, 0.0), length)) for c, length in zip(com, lengths, strict=True))
    true_arm = Arm(
        masses=tuple(float(v) for v in np.asarray(arm.masses) * factor["masses"]),
        lengths=lengths,
        com=com,
        passive=arm.passive,
        inertias=tuple(float(v) for v in np.asarray(arm.inertias) * factor["inertias"]),
    )
    return PlantDraw(dataclasses.replace(scenario, arm=true_arm), disturbances)


def _checked_request(n, seed, heldout: bool) -> tuple[int, int | None]:
    if heldout:
        if seed is not None:
            raise ValueError(
                "the held-out draws have no seed: call with heldout=True and seed=None "
                "(they are fixed per scenario, docs/robustness.md)"
            )
        n = check_int("n", n, minimum=1, maximum=HELDOUT_SIZE)
        return n, None
    if seed is None:
        raise ValueError("seed is required (an integer in [0, 2**63)); or ask for heldout=True")
    n = check_int("n", n, minimum=1)
    check_job_cost("sample_models", rows=n, unit="models")  # 10**7 plants: refused at once
    seed = check_int("seed", seed, minimum=0, maximum=2**63 - 1)
    return n, seed


def draw_plants(
    scenario: Scenario | str | Path,
    n: int,
    seed: int | None = None,
    *,
    heldout: bool = False,
    uncertainty=None,
) -> list[PlantDraw]:
    """The first ``n`` true plants of ``seed`` (or of the held-out set), as scenarios and
    disturbances: what :func:`sample_models` compiles. Arguments as there."""
    scenario = load_scenario(scenario)
    n, seed = _checked_request(n, seed, heldout)
    u = resolve_uncertainty(scenario, uncertainty)
    return [_checked_draw(scenario, u, i, seed) for i in range(n)]


def _checked_draw(scenario: Scenario, u: Uncertainty, i: int, seed: int | None) -> PlantDraw:
    """Draw ``i``; a true arm whose geometry the scenario refuses (a longer link that starts
    or ends inside an obstacle) is the range's fault, and the error says so."""
    try:
        return _draw(scenario, u, draw_seed_sequence(scenario, i, seed))
    except ScenarioError as exc:
        which = "the held-out set" if seed is None else f"seed {seed}"
        raise ScenarioError(
            f"[uncertainty] is too wide for this scenario: true arm {i} of {which} is refused "
            f"({exc}); narrow the ranges of lengths and com so that every true arm starts "
            "and ends clear of the obstacles"
        ) from None


def sample_models(
    scenario: Scenario | str | Path,
    n: int,
    seed: int | None = None,
    *,
    heldout: bool = False,
    uncertainty=None,
) -> ModelBatch:
    """``n`` sampled true plants of ``scenario``, one row each, as a ModelBatch.

    Args:
        scenario: the nominal scenario (a name, a path or a Scenario); the controller of
            every row keeps its parameters.
        n: how many plants (at most :data:`HELDOUT_SIZE` held-out ones).
        seed: an integer in [0, 2**63): the training/search draws. Required unless
            ``heldout``.
        heldout: the scenario's fixed held-out draws instead (``seed`` must then be None).
            For final evaluation only; never for training or search.
        uncertainty: an :class:`~ua_env.scenarios.uncertainty.Uncertainty` or an
            ``[uncertainty]`` table overriding the scenario's own.

    Row i is the same plant for every n (and on every machine and thread count); each
    row carries its own noise seed. With zero uncertainty every row is the nominal plant.
    Pass the result to :func:`ua_env.simulate_batch` (one plan on every plant: a single
    row of ``sequences``) or :func:`ua_env.advance_states`.

    >>> import dataclasses, ua_env
    >>> paper = dataclasses.replace(ua_env.load_scenario("paper"), plant="physical")
    >>> models = sample_models(paper, 8, seed=0, uncertainty={"masses": 0.05})
    >>> models.plant_coupling.shape
    (8, 3, 3)
    """
    draws = draw_plants(scenario, n, seed, heldout=heldout, uncertainty=uncertainty)
    nominal = load_scenario(scenario)
    return stack_models(
        [compile_model(nominal, plant=d.plant, disturbances=d.disturbances) for d in draws]
    )
