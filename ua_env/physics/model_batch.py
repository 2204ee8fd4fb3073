"""Many models in one compiled batch: one row per model, each rollout on its own row's model.

A :class:`ModelBatch` stacks B :class:`~ua_env.physics.model.Model` s field by field along
a new leading axis, so that one parallel compiled call (``ua_env.rollouts.batch``) can run
rows that differ in their parameters: arm masses, lengths, centres of mass and inertias,
gains, start and goal, weights and limits, the virtual spring-damper, the obstacles (shape,
position, size, motion) and the true plant (its arm, friction, motor limits, noise, noise
seed and true obstacle offsets). The rows must share their *structure*, the things that
give the batch's arrays their shapes and the PSC indices their meaning: the number of
joints, the passive joints (hence the PSCs) and the time grid (step, horizon, switching
interval).

Rows may hold different numbers of obstacles: the obstacle arrays are padded to a common
*capacity* and ``obstacle_count`` says how many slots of each row are used. Inside the
compiled loop :func:`row_model` rebuilds row b's model from views of the stacked arrays,
its obstacle arrays cut to the row's own count. It is the very ``Model`` type that
:func:`~ua_env.physics.model.compile_model` makes, so the same compiled rollout code runs
and row b equals a rollout of model b alone to the last bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ua_env.physics.jit import compiled_twin
from ua_env.physics.model import PLANT_PHYSICAL, UNROLLED_SHAPES, Model

__all__ = [
    "ModelBatch",
    "StructureError",
    "batch_rows",
    "row_model",
    "set_row",
    "set_row_obstacles",
    "stack_models",
    "take_rows",
]

#: Fields every row of a batch must share, with what they mean (for the error message).
_STRUCTURE = {
    "n": "number of joints",
    "m": "number of actuated joints",
    "passive": "passive joints",
    "active": "actuated joints",
    "nearest_passive": "passive joints",
    "psc_controlled": "PSCs",
    "psc_free": "PSCs",
    "time_step": "time step",
    "n_steps": "number of steps (horizon / time step)",
    "steps_per_interval": "steps per switching interval",
    "n_intervals": "number of switching intervals",
}

#: The obstacle fields, padded to the batch's capacity along their first axis.
_OBSTACLE_FIELDS = (
    "obstacle_shape",
    "obstacle_geometry",
    "obstacle_vertices",
    "obstacle_vertex_count",
    "obstacle_motion",
    "obstacle_motion_params",
    "plant_obstacle_offset",
)
#: Model's tuple fields, choices in the model's type (``Model.unrolled``, the arm shape;
#: ``Model.plant``), with the length of the tuple when it is not empty. A batch holds each
#: as an array, since a parallel loop takes no tuple inside a tuple: (B, length), the tuple
#: in every row, for a non-empty one, (B,) of zeros for ``()``; so the array's ndim carries
#: the type-level choice into the rows :func:`row_model` rebuilds. Equal in every row
#: (:func:`_check_choices` sees to it), so :func:`set_row` leaves them alone.
_TUPLE_FIELDS = {"unrolled": 2, "plant": len(PLANT_PHYSICAL)}
_OTHER_FIELDS = tuple(
    name for name in Model._fields if name not in (*_OBSTACLE_FIELDS, *_TUPLE_FIELDS)
)


class StructureError(ValueError):
    """The models of a batch differ in their structure; the message names what differs."""


#: Every field of Model, stacked along a new first axis (scalars become (B,) arrays; the
#: shared fields once, as they are), and ``obstacle_count`` (B,): how many of the padded
#: obstacle slots each row uses.
ModelBatch = NamedTuple(  # noqa: UP014 - built from Model's fields so the two never drift
    "ModelBatch",
    [(name, np.ndarray) for name in Model._fields] + [("obstacle_count", np.ndarray)],
)
ModelBatch.__doc__ = """B models stacked field by field (see the module docstring): every
field of :class:`~ua_env.physics.model.Model` with a new first axis of length B, scalars as
(B,) arrays, the obstacle fields padded to the capacity, and ``obstacle_count`` (B,)."""


def batch_rows(batch: ModelBatch) -> int:
    """The number of rows B of ``batch``."""
    return int(batch.obstacle_count.shape[0])


def _as_array(value, dtype_of) -> np.ndarray:
    return np.asarray(value, dtype=np.asarray(dtype_of).dtype)


def _check_structure(expected: dict, model, which: str) -> None:
    """Raise :class:`StructureError` if ``model`` differs in structure from ``expected``
    (the structure fields of a Model or of a batch's row 0, by name); ``which`` names the
    two."""
    for name, meaning in _STRUCTURE.items():
        reference = np.asarray(expected[name])
        value = np.asarray(getattr(model, name))
        if value.shape != reference.shape or not np.array_equal(value, reference):
            raise StructureError(
                f"{which} differ in their {meaning} ({name}: {reference.tolist()} vs "
                f"{value.tolist()}); a batch's rows must share joints, passive joints and "
                "time grid"
            )


def _check_choices(expected: Model, model: Model, which: str) -> None:
    """Raise :class:`StructureError` if ``model``'s tuple fields (the choices in its numba
    type) differ from ``expected``'s: one batch compiles for one of them."""
    for name in _TUPLE_FIELDS:
        if tuple(getattr(model, name)) != tuple(getattr(expected, name)):
            raise StructureError(
                f"{which} differ in their {name} ({getattr(expected, name)} vs "
                f"{getattr(model, name)}); a batch's rows must share the plant and arm shape"
            )


def stack_models(models: Sequence[Model], *, capacity: int | None = None) -> ModelBatch:
    """Stack ``models`` (one row each) into a :class:`ModelBatch`.

    ``capacity``: obstacle slots per row (default: the largest count among the models; a
    larger one leaves room for layouts with more obstacles written into the arrays later).
    Raises :class:`StructureError` naming the first field and rows that differ in
    structure, ``ValueError`` for an empty list or a capacity below a model's count.
    """
    models = list(models)
    if not models:
        raise ValueError("stack_models needs at least one model")
    for i, model in enumerate(models):
        if not isinstance(model, Model):
            raise TypeError(f"models[{i}] is a {type(model).__name__}, not a compiled Model")
    first = {name: getattr(models[0], name) for name in _STRUCTURE}
    for b, model in enumerate(models[1:], start=1):
        _check_structure(first, model, f"models 0 and {b}")
        _check_choices(models[0], model, f"models 0 and {b}")
    counts = np.array([m.obstacle_shape.shape[0] for m in models], dtype=np.int64)
    slots = int(counts.max()) if capacity is None else int(capacity)
    if slots < counts.max():
        raise ValueError(f"capacity {slots} is below a model's {counts.max()} obstacles")
    vertices = max(m.obstacle_vertices.shape[1] for m in models)
    fields = {}
    for name in Model._fields:
        values = [getattr(m, name) for m in models]
        if name in _TUPLE_FIELDS:
            rows = np.array(values, dtype=np.int64)  # (B, length); (B, 0) for ()
            fields[name] = rows if values[0] else np.zeros(len(values), dtype=np.int64)
        elif name in _OBSTACLE_FIELDS:
            sample = np.asarray(values[0])
            shape = list(sample.shape)
            shape[0] = slots
            if name == "obstacle_vertices":
                shape[1] = vertices
            out = np.zeros((len(models), *shape), dtype=sample.dtype)
            for b, value in enumerate(values):
                out[(b, slice(0, value.shape[0]), *(slice(0, s) for s in value.shape[1:]))] = value
            fields[name] = out
        else:
            fields[name] = np.ascontiguousarray(np.stack([_as_array(v, values[0]) for v in values]))
    return ModelBatch(**fields, obstacle_count=counts)


def set_row(batch: ModelBatch, b: int, model: Model) -> None:
    """Overwrite row ``b`` of ``batch`` in place with ``model`` (e.g. a new obstacle layout
    at an autoreset), its obstacles in the first slots and the other slots emptied.

    Raises :class:`StructureError` if ``model`` differs from the batch in structure,
    ``ValueError`` if it has more obstacles than the capacity or polygons with more
    vertices than the batch has room for (and then leaves the row as it was).
    """
    row0 = {name: getattr(batch, name)[0] for name in _STRUCTURE}
    _check_structure(row0, model, f"row {b} and the new model")
    _check_choices(row_model(batch, b), model, f"row {b} and the new model")
    obstacles = {name: getattr(model, name) for name in _OBSTACLE_FIELDS}
    _check_obstacle_room(batch, obstacles)
    for name in _OTHER_FIELDS:
        getattr(batch, name)[b] = getattr(model, name)
    _write_obstacles(batch, b, obstacles)


def set_row_obstacles(batch: ModelBatch, b: int, obstacles: dict) -> None:
    """Overwrite only the obstacle fields of row ``b`` with ``obstacles`` (by name, as
    :func:`~ua_env.physics.model.compile_obstacles` gives them), in the first slots, the
    other slots emptied: the row then equals a model of the row's scenario with these
    obstacles. A new layout of a row's scenario needs no more (the randomised vector env
    draws one at every reset). ``ValueError`` as :func:`set_row`."""
    _check_obstacle_room(batch, obstacles)
    _write_obstacles(batch, b, obstacles)


def _write_obstacles(batch: ModelBatch, b: int, obstacles: dict) -> None:
    """The obstacle fields of row ``b``, once :func:`_check_obstacle_room` has passed."""
    count = int(obstacles["obstacle_shape"].shape[0])
    for name in _OBSTACLE_FIELDS:
        target = getattr(batch, name)
        value = np.asarray(obstacles[name])
        target[b] = 0
        target[(b, slice(0, count), *(slice(0, s) for s in value.shape[1:]))] = value
    batch.obstacle_count[b] = count


def _check_obstacle_room(batch: ModelBatch, obstacles: dict) -> None:
    count = int(obstacles["obstacle_shape"].shape[0])
    capacity = int(batch.obstacle_shape.shape[1])
    if count > capacity:
        raise ValueError(f"{count} obstacles do not fit the batch's capacity of {capacity}")
    vertices = obstacles["obstacle_vertices"].shape[1]
    if vertices > batch.obstacle_vertices.shape[2]:
        raise ValueError(
            f"polygons of {vertices} vertices do not fit the batch's "
            f"{batch.obstacle_vertices.shape[2]}"
        )


def take_rows(batch: ModelBatch, rows) -> ModelBatch:
    """A new ModelBatch of the given ``rows`` of ``batch`` (indices, repeats allowed, in
    that order; contiguous copies)."""
    rows = np.asarray(rows, dtype=np.int64)
    return ModelBatch(*(np.ascontiguousarray(field[rows]) for field in batch))


def row_model(batch, b):
    """Row ``b`` of ``batch`` as a :class:`~ua_env.physics.model.Model` of views: every field
    the row's entry, the obstacle fields cut to the row's own count.

    Callable from Python and from compiled code; compiled (:func:`_compiled_row_model`), it
    runs with reference counting on, so that the views keep the batch's arrays alive.
    """
    o = batch.obstacle_count[b]
    return Model(**{name: _row_field(batch, name, b, o) for name in Model._fields})


def _row_field(batch, name: str, b: int, o: int):
    field = getattr(batch, name)
    if name in _TUPLE_FIELDS:
        return tuple(int(v) for v in field[b]) if field.ndim == 2 else ()
    return field[b, :o] if name in _OBSTACLE_FIELDS else field[b]


def _row_model_source(filled: set[str]) -> str:
    """:func:`row_model`'s body with every field written out, which numba can compile (it
    builds no named tuple from a loop), for a batch whose tuple fields named in ``filled``
    hold a tuple and the others ``()``."""
    value = {name: f"batch.{name}[b, :o]" for name in _OBSTACLE_FIELDS}
    for name, length in _TUPLE_FIELDS.items():
        items = "".join(f"batch.{name}[b, {i}], " for i in range(length))
        value[name] = f"({items})" if name in filled else "()"
    rows = [f"        {name}={value.get(name, f'batch.{name}[b]')}," for name in Model._fields]
    return "\n".join(
        ["def row_model(batch, b):", "    o = batch.obstacle_count[b]", "    return Model(",
         *rows, "    )"]
    )  # fmt: skip


@compiled_twin(row_model)
def _compiled_row_model(batch, b):
    namespace = {"Model": Model}
    # the numba types of those arrays
    filled = {name for name in _TUPLE_FIELDS if batch.types[batch.fields.index(name)].ndim == 2}
    assert all(len(s) == _TUPLE_FIELDS["unrolled"] for s in UNROLLED_SHAPES)  # (n, m)
    exec(_row_model_source(filled), namespace)  # noqa: S102 - our own text
    return namespace["row_model"]
