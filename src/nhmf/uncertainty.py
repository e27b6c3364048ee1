r"""Parametric uncertainty: identifiable (base) parameters and the bound ρ.

Only some combinations of β act on a robot: the base parameters.  Stacking the
regressor at random states, Y = [Φ(q_k, q̇_k, v_k, a_k)]_k, its right singular vectors with
non-zero singular values span them:

.. math::

    \Phi\,\beta = \Phi\,P P^T \beta \quad\text{for all states},\qquad
    \beta_B = P^T \beta \in \mathbb{R}^{l_B},

so the controller can use Φ₁P and a bound ρ on ‖β_B‖ (or on ‖β_B − β_B0‖) instead of
the full ‖β‖, whose unidentifiable entries (I_xx of a planar base, …) would only inflate
the robust term.

A box of parameters, lower ≤ β ≤ upper, gives the guaranteed bound
ρ = max over the box of ‖Pᵀ(β − β₀)‖ ≤ ‖max(|lower − β₀|, |upper − β₀|)‖ (P has
orthonormal columns, so ‖Pᵀx‖ ≤ ‖x‖); :func:`rho_bound` returns that value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _checks
from .errors import SettingError
from .model import PlanarBaseModel


def base_parameter_basis(
    model: PlanarBaseModel,
    *,
    samples: int = 40,
    seed: int = 0,
    constraints: Any = None,
    rtol: float = 1e-9,
) -> np.ndarray:
    """P (len(β) × l_B) with orthonormal columns spanning the identifiable parameters.

    States are random (seeded); with ``constraints`` the velocities are feasible
    (q̇ = R v, and the regressor is projected on the motion directions Rᵀ), which is what
    matters for a nonholonomic loop.
    """
    if samples < 1:
        raise SettingError(f"samples must be >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(samples):
        q = rng.uniform(-3.0, 3.0, model.n)
        if constraints is not None:
            R = constraints.R(q)
            qd, vr, ar = (R @ rng.normal(size=R.shape[1]) for _ in range(3))
            rows.append(
                R.T
                @ model.Phi(q, qd, vr, ar + constraints.Rdot(q, qd) @ rng.normal(size=R.shape[1]))
            )
        else:
            qd, vr, ar = rng.normal(size=(3, model.n))
            rows.append(model.Phi(q, qd, vr, ar))
    Y = np.vstack(rows)
    _, sv, vt = np.linalg.svd(Y, full_matrices=False)
    rank = int(np.sum(sv > rtol * max(sv[0], 1e-300)))
    return np.ascontiguousarray(vt[:rank].T)


def rho_bound(
    lower: Any, upper: Any, *, basis: np.ndarray | None = None, beta0: Any = None
) -> float:
    """A guaranteed ρ ≥ ‖Pᵀ(β − β₀)‖ for every β in the box [lower, upper] (see module doc)."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise SettingError(
            f"lower and upper must be vectors of one length, got {lo.shape}, {hi.shape}"
        )
    lo = _checks.vector(lo, lo.size, "lower")
    hi = _checks.vector(hi, hi.size, "upper")
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise SettingError(f"lower > upper at entries {bad}")
    b0 = np.zeros(lo.size) if beta0 is None else _checks.vector(beta0, lo.size, "beta0")
    if basis is not None and np.shape(basis)[0] != lo.size:
        raise SettingError(f"basis has {np.shape(basis)[0]} rows, the box {lo.size} entries")
    return float(np.linalg.norm(np.maximum(np.abs(lo - b0), np.abs(hi - b0))))
