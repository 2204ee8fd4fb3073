"""The paper arm's unrolled machine code against the general code it is compiled from.

:func:`ua_env.physics.integrator.advance` runs its body with n = 3, m = 2 as compile-time constants
for the paper's arm. Called from Python with n and m as plain integers, the same body
``_advance`` compiles to the general loops; the two must agree to the last bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from ua_env.physics.integrator import _advance, advance
from ua_env.physics.model import make_workspace, model_for
from ua_env.physics.outcome import Outcome


def _run(kernel, model, x0, step, psc, virtual_force, *shape):
    """One ``advance``-style call from x0, recording everything; returns all it produced."""
    x = x0.copy()
    n_steps = model.n_steps
    states = np.zeros((n_steps + 1, 2 * model.n))
    clearances = np.zeros(n_steps + 1)
    torques = np.zeros((n_steps, model.m))
    ws = make_workspace(model)
    args = (model, ws, x, step, psc, model.steps_per_interval, virtual_force, states)
    status, energy, done, clear = kernel(*args, clearances, torques, *shape)
    return (status, energy, done, clear), x, states, clearances, torques


@pytest.mark.parametrize("virtual_force", [True, False])
def test_unrolled_advance_equals_general_code(virtual_force):
    _, model = model_for("paper")
    assert (model.n, model.m) == (3, 2)  # the arm shape advance() unrolls
    rng = np.random.default_rng(7)
    outcomes = set()
    for _ in range(150):
        # Random states around the start-goal path, some near the obstacle or a singularity.
        x0 = np.concatenate([rng.uniform(-0.5, 1.5, 3), rng.normal(0.0, 1.5, 3)])
        psc = int(rng.integers(0, model.psc_controlled.shape[0]))
        step = int(rng.integers(0, model.n_steps - model.steps_per_interval))
        fast = _run(advance, model, x0, step, psc, virtual_force)
        general = _run(_advance, model, x0, step, psc, virtual_force, model.n, model.m)
        assert fast[0] == general[0]
        for a, b in zip(fast[1:], general[1:], strict=True):
            np.testing.assert_array_equal(a, b)
        outcomes.add(Outcome(fast[0][0]))
    # The comparison covered intervals that end in different ways, not just one.
    assert len(outcomes) >= 3, outcomes


def test_the_model_type_chooses_the_one_variant_numba_compiles():
    """advance() reads the arm shape from the model's numba type (Model.unrolled), so a
    paper model compiles only the unrolled _advance and a four-link model only the general
    one; a runtime test would make numba compile both for either."""
    import numba

    from ua_env.physics.integrator import _shaped, _shaped_advance, _unrolled_advance
    from ua_env.physics.model import UNROLLED_SHAPES

    _, paper = model_for("paper")
    _, four = model_for("four-link")
    assert (paper.n, paper.m) in UNROLLED_SHAPES and paper.unrolled == (3, 2)
    assert four.unrolled == ()
    assert numba.typeof(paper) != numba.typeof(four)
    others = [None] * 9  # the other arguments' types: the choice does not read them
    assert _shaped(numba.typeof(paper), *others) is _unrolled_advance
    assert _shaped(numba.typeof(four), *others) is _shaped_advance


def test_the_model_type_chooses_the_plant_variant_numba_compiles():
    """The plant is in the model's numba type too (Model.plant is () or (1,)), and
    advance() runs the variant of its plant: the functions that depend on the plant are
    compiled again from the same source with _PHYSICAL = True, so a paper model's
    rollouts compile none of the physical plant's code."""
    import dataclasses

    import numba

    import ua_env
    from ua_env.physics import integrator
    from ua_env.physics.model import PLANT_PAPER, PLANT_PHYSICAL, compile_model

    paper_scenario = ua_env.load_scenario("paper")
    paper = compile_model(paper_scenario)
    physical = compile_model(dataclasses.replace(paper_scenario, plant="physical"))
    four = compile_model(ua_env.load_scenario("four-link"))
    assert (paper.plant, physical.plant) == (PLANT_PAPER, PLANT_PHYSICAL)
    assert numba.typeof(paper) != numba.typeof(physical)
    variant = integrator._PHYSICAL_VARIANT
    assert variant["_PHYSICAL"] and not integrator._PHYSICAL
    others = [None] * 9
    assert integrator._shaped(numba.typeof(physical), *others) is variant["_unrolled_advance"]
    assert integrator._shaped(numba.typeof(paper), *others) is integrator._unrolled_advance
    for name in integrator._PLANT_DEPENDENT:
        twin = variant[name]
        assert twin is not getattr(integrator, name)
        # each variant calls the other variants, not the paper plant's functions
        assert getattr(twin, "py_func", twin).__globals__ is variant
    physical_four = four._replace(plant=PLANT_PHYSICAL)
    assert integrator._shaped(numba.typeof(physical_four), *others) is variant["_shaped_advance"]
