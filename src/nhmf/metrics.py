r"""Metrics of one closed-loop run, the same for every controller.

With the tracking error e(t) = ‖q(t) − q_d(t)‖∞ over the coordinates that have a desired
value (cyclic coordinates, e.g. wheel angles, are not tracked), τ the applied generalized
force or wheel torques and T the run's length:

.. math::

    t_s &= \min\{t : e(t') \le e_{tol}\ \forall t' \ge t\}\quad\text{(settling time, s)} \\
    e_{RMS} &= \sqrt{\tfrac1N \textstyle\sum_k e_k^2},\qquad
    \lambda_{RMS} = \sqrt{\tfrac1N \textstyle\sum_k \lVert\lambda_k - \lambda_{d,k}\rVert^2} \\
    \tau_{peak} &= \max_{k,i} |\tau_{k,i}|,\qquad
    \tau_{RMS} = \sqrt{\tfrac1N \textstyle\sum_k \lVert\tau_k\rVert^2},\qquad
    TV = \tfrac1T \textstyle\sum_k \lVert\tau_{k+1} - \tau_k\rVert_1

TV (total variation of τ per second) measures chattering: a smooth τ has TV of the order
of its own rate of change; a switching robust term makes it grow like 1/h.  A run
``converged`` when its final error is at most ``converged_tol`` and everything stayed
finite.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from . import _checks
from .simulate import Results

#: default settling band e_tol and convergence threshold (units of q: m and rad)
SETTLE_TOL = 1e-2
CONVERGED_TOL = 1e-2


@dataclass(frozen=True)
class Metrics:
    """The metrics of one run (see the module docstring); NaN where undefined."""

    settling_time: float
    final_error: float
    rms_error: float
    rms_force_error: float
    peak_tau: float
    rms_tau: float
    chattering: float
    wall_time: float
    converged: bool

    def as_dict(self) -> dict[str, Any]:
        """Column name → value (the ``sweep.csv`` metric columns)."""
        return asdict(self)

    @classmethod
    def failed(cls, wall_time: float = float("nan")) -> Metrics:
        """The metrics of a run that diverged (not converged, NaN elsewhere)."""
        nan = float("nan")
        return cls(nan, nan, nan, nan, nan, nan, nan, wall_time, False)


#: the metric columns, in order
COLUMNS = tuple(Metrics.__dataclass_fields__)


def tracking_error(results: Results) -> np.ndarray:
    """e(t) = ‖q − q_d‖∞ over the coordinates with a desired value (N)."""
    diff = np.abs(results.q - results.q_d)
    diff = np.where(np.isnan(results.q_d), 0.0, diff)
    return diff.max(axis=1)


def compute(
    results: Results,
    *,
    settle_tol: float = SETTLE_TOL,
    converged_tol: float = CONVERGED_TOL,
) -> Metrics:
    """The :class:`Metrics` of ``results``."""
    settle_tol = _checks.positive(settle_tol, "settle_tol")
    converged_tol = _checks.positive(converged_tol, "converged_tol")
    e = tracking_error(results)
    t = results.t
    outside = np.flatnonzero(e > settle_tol)
    if outside.size == 0:
        ts = float(t[0])
    elif outside[-1] == e.size - 1:
        ts = float("nan")
    else:
        ts = float(t[outside[-1] + 1])
    tau = results.tau
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    lam_err = results.lambda_ - results.lambda_d
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(tau)))
    return Metrics(
        settling_time=ts,
        final_error=float(e[-1]),
        rms_error=float(np.sqrt(np.mean(e**2))),
        rms_force_error=float(np.sqrt(np.mean(np.sum(lam_err**2, axis=1)))),
        peak_tau=float(np.max(np.abs(tau))),
        rms_tau=float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))),
        chattering=float(np.sum(np.abs(np.diff(tau, axis=0))) / span),
        wall_time=float(results.meta.get("wall_time_s", float("nan"))),
        converged=finite and float(e[-1]) <= converged_tol,
    )
