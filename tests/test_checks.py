"""Validation and small-solve helpers of ``nhmf._checks``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from nhmf import _checks, errors


def test_solve2_matches_numpy_and_is_nan_when_singular(rng):
    for _ in range(20):
        A = rng.normal(size=(2, 2)) + 3 * np.eye(2)
        b, B = rng.normal(size=2), rng.normal(size=(2, 3))
        np.testing.assert_allclose(_checks.solve2(A, b), np.linalg.solve(A, b), rtol=1e-12)
        np.testing.assert_allclose(_checks.solve2(A, B), np.linalg.solve(A, B), rtol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NumPy's divide warnings, as np.linalg would raise
        assert np.all(np.isnan(_checks.solve2(np.zeros((2, 2)), np.ones(2))))
        assert np.all(np.isnan(_checks.solve2(np.zeros((2, 2)), np.ones((2, 2)))))


def test_vector_and_matrix_reject_bad_shapes_and_non_finite_values():
    with pytest.raises(errors.ShapeError, match="q"):
        _checks.vector([1.0, 2.0], 3, "q")
    with pytest.raises(errors.NonFiniteError):
        _checks.vector([1.0, np.nan, 2.0], 3, "q")
    with pytest.raises(errors.ShapeError):
        _checks.matrix(np.ones((2, 3)), (3, 2), "R")
    with pytest.raises(errors.SettingError, match="> 0"):
        _checks.positive(0.0, "dt")
