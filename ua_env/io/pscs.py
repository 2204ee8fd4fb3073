"""The one check of PSC indices: sequences, batches of sequences, env actions.

Every entry point that takes PSC indices (:func:`ua_env.simulate`, :func:`ua_env.simulate_batch`,
:func:`ua_env.advance_states`, the scalar env's ``step`` and the vector engine's
``EpisodeBatch``) goes through :func:`check_pscs` or :func:`check_psc`, so they share one
contract:

* an index is an **integer**: a Python int or a numpy integer (an array of an integer
  dtype); bools and floats are refused with a ``TypeError``, even whole-number floats
  (``2.0``), because a float index is almost always a bug upstream (a policy's raw output,
  a mean) that rounding would hide;
* the shape is the one the caller asks for, else a ``ValueError`` that names it;
* each index is in ``0 .. P-1``, else a ``ValueError`` that names the first offending
  position, ``sequences[2, 15] = 5`` or ``actions[1] = 3``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ua_env.io.checks import as_array, is_int

__all__ = ["check_psc", "check_pscs"]


def _shape_text(shape: Sequence[int | str]) -> str:
    inner = ", ".join(str(d) for d in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"


def _position(index: tuple[int, ...]) -> str:
    return ", ".join(str(i) for i in index)


def check_pscs(
    values,
    n_controllers: int,
    *,
    name: str,
    shape: Sequence[int | str],
    meaning: str = "",
) -> np.ndarray:
    """``values`` as a C-contiguous int64 array of PSC indices of the given ``shape``.

    Args:
        values: anything :func:`numpy.asarray` takes.
        n_controllers: P; valid indices are ``0 .. P-1``.
        name: how the error messages call the argument (``"sequences"``).
        shape: the expected shape; a string entry (``"B"``) is a free length >= 1.
        meaning: words the shape error adds after the shape (``": one row per rollout"``).

    Raises:
        TypeError: not an integer dtype (bools and floats included).
        ValueError: a ragged nested list, empty, a wrong shape, or an index out of range
            (naming its position).
    """
    array = as_array(name, values)
    wanted = _shape_text(shape)
    if array.size == 0:  # before the dtype check: np.asarray([]) is float64
        raise ValueError(f"{name} is empty (shape {array.shape}): it must have shape {wanted}")
    if array.dtype.kind not in "iu":
        raise TypeError(
            f"{name} must hold integer controller indices, an integer array (no bools, no "
            f"floats), got dtype {array.dtype}"
        )
    fits = array.ndim == len(shape) and all(
        isinstance(want, str) or have == want for have, want in zip(array.shape, shape, strict=True)
    )
    if not fits:
        raise ValueError(f"{name} must have shape {wanted}, got {array.shape}{meaning}")
    bad = np.argwhere((array < 0) | (array >= n_controllers))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        raise ValueError(
            f"{name}[{_position(index)}] = {array[index]} is not a PSC index: "
            f"valid are 0 .. {n_controllers - 1} (Discrete({n_controllers}))"
        )
    return np.ascontiguousarray(array, dtype=np.int64)


def check_psc(value, n_controllers: int, *, name: str = "action") -> int:
    """One PSC index (an env action) as an ``int``.

    ``value`` is a Python or numpy integer, or an integer array holding one element
    (``np.array(2)``, ``np.array([2])``); the errors are those of :func:`check_pscs`.
    """
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise ValueError(
                f"{name} must be a single PSC index, got an array of shape {value.shape}"
            )
        if value.dtype.kind in "iu":
            value = value.reshape(()).item()
    if not is_int(value):
        raise TypeError(
            f"{name} must be an integer PSC index in 0 .. {n_controllers - 1} (no bools, no "
            f"floats), got {value!r} of type {type(value).__name__}"
        )
    index = int(value)
    if not 0 <= index < n_controllers:
        raise ValueError(f"{name} = {index} is not a PSC index: valid are 0 .. {n_controllers - 1}")
    return index
