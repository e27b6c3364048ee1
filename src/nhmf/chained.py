r"""The chained form (9) for p = 2: y = Ψ(q), v = Ω₁(q) u.

.. math::

    \dot y_1 = u_1, \qquad \dot y_j = u_1 y_{j+1}\ (2 \le j \le n-1), \qquad \dot y_n = u_2 ,

and R₂ = R Ω₁ maps the chained inputs u to q̇ = R₂ u (eq. (10)).
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

from .errors import NonFiniteError, ShapeError, TrajectoryError

#: Unicode superscript digits (the powers of :meth:`ChainedForm.units`)
_SUP = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


class ChainedForm(abc.ABC):
    """Ψ, Ψ⁻¹, Ω₁ and Ω̇₁ of a robot whose kinematics (7) convert to eq. (9)."""

    n: int
    #: Human-readable description of the chart on which Ψ is a diffeomorphism.
    chart: str = "all of q-space"
    #: units of y₁ and y₂ (the rest follow from the chain, see :meth:`units`)
    head_units: tuple[str, str] = ("m", "m")

    def units(self) -> list[str]:
        """The unit of each y_i, from those of y₁ and y₂ (:attr:`head_units`) and the
        chain ẏ_j = u₁ y_{j+1} of eq. (9) with u₁ = ẏ₁: [y_{j+1}] = [y_j] / [y₁].

        An angle y₁ [rad] leaves the unit of y₂ to every later y_j; a length y₁ [m] divides
        by a metre each step (y₁, y₂ [m]: y₃ [1], y₄ [1/m], y₅ [1/m²], …).
        """
        first, second = self.head_units
        out = [first, second]
        power = {"m": 1, "1": 0, "rad": 0}.get(second)
        for j in range(3, self.n + 1):
            if first == "rad" or power is None:
                out.append(second)
                continue
            p = power - (j - 2)
            out.append({1: "m", 0: "1", -1: "1/m"}.get(p, f"1/m{str(-p).translate(_SUP)}"))
        return out[: self.n]

    @abc.abstractmethod
    def psi(self, q: np.ndarray) -> np.ndarray:
        """y = Ψ(q)."""

    @abc.abstractmethod
    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        """q = Ψ⁻¹(y)."""

    def psi_inv_near(self, y: np.ndarray, q_near: np.ndarray) -> np.ndarray:
        """Ψ⁻¹(y), knowing a q near the answer (the previous sample of a trajectory).

        The default ignores ``q_near``; forms whose inverse is iterative start there.
        """
        return self.psi_inv(y)

    def psi_inv_rows(self, Y: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """Ψ⁻¹ of every row of ``Y`` (shape (K, n), finite: a trajectory's y_d at
        consecutive steps), shape (K, len(q)), C-contiguous.

        The default is the sequential warm-started loop of a simulation: the first row by
        :meth:`psi_inv` (or, with ``q_start`` — the q of the row before ``Y[0]`` —
        :meth:`psi_inv_near` from it), each further row by :meth:`psi_inv_near` from the
        line through the last two answers.  Forms with a closed-form or vectorised
        inverse override it with the same values to round-off.
        """
        Y = self._check_rows(Y)
        out: list[np.ndarray] = []
        last = [] if q_start is None else [np.asarray(q_start, dtype=float)]
        for y in Y:
            if not last:
                q = self.psi_inv(y)
            else:  # from the last two samples' line (one Newton step, mostly)
                q = self.psi_inv_near(y, 2 * last[-1] - last[0] if len(last) > 1 else last[-1])
            last[:] = [*last[-1:], q]
            out.append(q)
        if not out:
            return np.empty((0, self.n))
        return np.ascontiguousarray(np.array(out, dtype=float))

    def _check_rows(self, Y: np.ndarray) -> np.ndarray:
        """``Y`` as a finite float64 (K, n) array, or :class:`ShapeError` /
        :class:`NonFiniteError`."""
        try:
            arr = np.asarray(Y, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError("Y", (-1, self.n), np.shape(Y)) from exc
        if arr.ndim != 2 or arr.shape[1] != self.n:
            raise ShapeError("Y", (arr.shape[0] if arr.ndim else 0, self.n), arr.shape)
        if not np.all(np.isfinite(arr)):
            bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
            raise NonFiniteError(f"Y[{bad}]", arr[bad])
        return arr

    def desired_from_jets(self, jets: np.ndarray) -> np.ndarray:
        """:meth:`desired_from_jet` for many jets at once: ``jets`` (K, 4…, n) → rows
        (K, 2n + 2) = (y_d | u_d1 and its derivatives | u_d2, u̇_d2).  The default loops."""
        rows = [np.concatenate(self.desired_from_jet(j)) for j in np.asarray(jets, dtype=float)]
        if not rows:
            return np.empty((0, 2 * self.n + 2))
        return np.ascontiguousarray(np.array(rows, dtype=float))

    @abc.abstractmethod
    def omega1(self, q: np.ndarray) -> np.ndarray:
        """Ω₁(q), 2×2 invertible: v = Ω₁ u."""

    @abc.abstractmethod
    def omega1_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """dΩ₁/dt along q̇."""

    def check_chart(self, q: np.ndarray, *, t: float | None = None) -> None:  # noqa: B027
        """Raise :class:`ChartError` if q is outside the chart (default: always inside)."""

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any] | None:
        """Ψ and Ω₁ in the sympy symbols ``q`` (for :mod:`nhmf.fused`), or None.

        Returns ``{"psi": [n expressions], "Omega1": 2×2 Matrix}`` (or ``"M"``: Ω₁⁻¹
        instead of Ω₁) and optionally ``"chart"``: expressions that are > 0 exactly on
        the chart of :meth:`check_chart`.  The default (None) keeps the numeric path.
        """
        return None

    @abc.abstractmethod
    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Chained desired values from a configuration jet.

        ``jet[k]`` is the k-th time derivative of q_d (k = 0…3).  Returns
        ``(y_d, ud1, ud2)`` with ``ud1[i]`` = i-th derivative of u_d1 (i = 0…n−1) and
        ``ud2 = (u_d2, u̇_d2)``, as far as the jet allows.
        """


class TrolleyChainedForm(ChainedForm):
    r"""Eq. (36) of the paper (n = 3):

    .. math::

        y_1 = \theta,\quad y_2 = x\cos\theta + y\sin\theta,\quad
        y_3 = -x\sin\theta + y\cos\theta,\quad u_1 = v_2,\quad u_2 = v_1 - y_2 v_2 ,

    so Ω₁ = [[y₂, 1], [1, 0]] (det = −1: a global diffeomorphism, θ unwrapped).
    """

    n = 3
    head_units = ("rad", "m")

    def psi(self, q: np.ndarray) -> np.ndarray:
        x, y, th = q
        c, s = np.cos(th), np.sin(th)
        return np.array([th, x * c + y * s, -x * s + y * c])

    @staticmethod
    def _inverse(th: Any, a: Any, b: Any) -> list[Any]:
        """Ψ⁻¹'s closed form, written once: (x, y, θ) from y = (θ, a, b), scalars or
        arrays (NumPy)."""
        c, s = np.cos(th), np.sin(th)
        return [a * c - b * s, a * s + b * c, th]

    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        th, a, b = y
        return np.array(self._inverse(th, a, b))

    def psi_inv_rows(self, Y: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """Closed form over the rows (``q_start`` is not needed)."""
        th, a, b = self._check_rows(Y).T
        return np.ascontiguousarray(np.stack(self._inverse(th, a, b), axis=1))

    def omega1(self, q: np.ndarray) -> np.ndarray:
        y2 = q[0] * np.cos(q[2]) + q[1] * np.sin(q[2])
        return np.array([[y2, 1.0], [1.0, 0.0]])

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        import sympy as sp

        x, y, th = q[:3]
        y2 = x * sp.cos(th) + y * sp.sin(th)
        return {
            "psi": [th, y2, -x * sp.sin(th) + y * sp.cos(th)],
            "Omega1": sp.Matrix([[y2, 1], [1, 0]]),
        }

    def omega1_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        x, y, th = q
        c, s = np.cos(th), np.sin(th)
        y2dot = qdot[0] * c + qdot[1] * s + (-x * s + y * c) * qdot[2]
        return np.array([[y2dot, 0.0], [0.0, 0.0]])

    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        jet = np.asarray(jet, dtype=float)
        if jet.shape[0] < 4:
            raise TrajectoryError(
                f"the n = 3 law needs q_d and its first 3 derivatives, got {jet.shape[0] - 1}"
            )
        # plain floats: this runs once per simulator step
        out = np.array(self._from_jet(jet[:4].tolist(), math))
        return out[:3], out[3:6], out[6:]

    @staticmethod
    def _from_jet(jet: Any, f: Any) -> list[Any]:
        """The row (y_d | u_d1, u̇_d1, ü_d1 | u_d2, u̇_d2) of a jet (q, q̇, q̈, q⃛), written
        once: scalars with ``f`` = :mod:`math`, arrays with ``f`` = NumPy."""
        (x, y, th), (xd, yd, thd), (xdd, ydd, thdd), (_, _, thddd) = jet
        c, s = f.cos(th), f.sin(th)
        y2 = x * c + y * s
        y3 = -x * s + y * c
        # u_d2 = ẏ_3 and u̇_d2 = ÿ_3
        y3d = -xd * s + yd * c - thd * y2
        y2d = xd * c + yd * s + thd * y3
        y3dd = -xdd * s + ydd * c - thd * (xd * c + yd * s) - thdd * y2 - thd * y2d
        return [th, y2, y3, thd, thdd, thddd, y3d, y3dd]

    def desired_from_jets(self, jets: np.ndarray) -> np.ndarray:
        """:meth:`desired_from_jet`'s operations over the array of jets."""
        jets = np.asarray(jets, dtype=float)
        if jets.ndim != 3 or jets.shape[1] < 4 or jets.shape[2] != 3:
            raise ShapeError("jets", (jets.shape[0] if jets.ndim else 0, 4, 3), jets.shape)
        row = self._from_jet(jets[:, :4].transpose(1, 2, 0), np)
        return np.ascontiguousarray(np.stack(row, axis=1))
