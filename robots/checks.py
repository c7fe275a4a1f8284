"""Validation of arrays at public boundaries (``raise``, never ``assert``)."""

from __future__ import annotations

import math

import numpy as np

from .errors import NonFiniteError, ShapeError


def as_array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a new float64 array of exactly ``shape``.

    Raises :class:`ShapeError` ("expected shape (7,), got (3,)") or :class:`NonFiniteError`.
    A copy is always made, so the caller's array is never aliased or modified.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: expected a real array of shape {shape}, got {type(value).__name__}") from exc
    if arr.shape != tuple(shape):
        raise ShapeError(f"{name}: expected shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        raise NonFiniteError(f"{name}: expected finite values, got non-finite at flat index {bad.tolist()}")
    return arr


def as_vector(value, n: int, name: str) -> np.ndarray:
    """``as_array`` for a vector of length ``n``, with a fast path for float64 arrays
    (it runs on every control step)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        arr = value.copy()
        if math.isfinite(arr.sum()):  # NaN and inf propagate into the sum
            return arr
    return as_array(value, (n,), name)


def readonly(arr: np.ndarray) -> np.ndarray:
    """Mark an array read-only (in place) and return it."""
    arr.flags.writeable = False
    return arr
