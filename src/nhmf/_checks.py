"""Validation helpers used at the API boundary (``raise``, never ``assert``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import NonFiniteError, SettingError, ShapeError


def vector(value: Any, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float64 vector of length ``size``, or raise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, (size,), np.shape(value) if _has_shape(value) else ()) from exc
    if arr.shape != (size,):
        raise ShapeError(name, (size,), arr.shape)
    # for short vectors a finite sum (cheaper than isfinite) means finite entries; a
    # non-finite sum may also be an overflow, so the exact test decides
    if (size > 64 or not math.isfinite(sum(arr.tolist()))) and not np.all(np.isfinite(arr)):
        raise NonFiniteError(name, arr)
    return arr


def matrix(value: Any, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a finite float64 matrix of the given shape, or raise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ShapeError(name, shape, arr.shape)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(name, arr)
    return arr


def finite(value: Any, name: str) -> float:
    """Return ``value`` as a finite float, or raise."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise SettingError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise NonFiniteError(name, value)
    return x


def positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float that is > 0 (or >= 0), or raise."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise SettingError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(x):
        raise NonFiniteError(name, value)
    if x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise SettingError(f"{name} must be {bound}, got {value!r}")
    return x


def _has_shape(value: Any) -> bool:
    try:
        np.shape(value)
    except Exception:
        return False
    return True


def solve2(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the 2×2 system A x = b (vector or matrix b) by Cramer's rule.

    ``np.linalg.solve`` costs ~15 µs of Python overhead per call at this size, which is
    most of a control tick; A is always well conditioned where this is used (RᵀR, Ω₁).
    """
    (a, bb), (c, d) = A.tolist()
    det = a * d - bb * c
    if b.ndim == 1 and det != 0.0:
        x0, x1 = b.tolist()
        return np.array([(d * x0 - bb * x1) / det, (a * x1 - c * x0) / det])
    inv = np.array([[d, -bb], [-c, a]]) / np.float64(det)  # singular: inf/nan, as NumPy
    return inv @ b


def solve_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve`` without its per-call overhead for the 1×1 and 2×2 systems of a tick."""
    if A.shape == (1, 1):
        return b / A[0, 0]
    if A.shape == (2, 2):
        return solve2(A, b)
    return np.linalg.solve(A, b)
