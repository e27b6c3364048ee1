"""Desired trajectories: q_d(t) converted through the chained form, or y_d(t), u_d(t) given.

Every trajectory answers :meth:`Trajectory.at` with a :class:`Desired` sample holding what
the law of eqs. (15)–(19) needs: y_d, the derivatives u_d1, u̇_d1, … and (u_d2, u̇_d2).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import _checks
from .chained import ChainedForm


@dataclass(frozen=True)
class Desired:
    """One sample of a desired trajectory.

    Attributes: ``y`` (n) chained coordinates y_d; ``ud1`` derivatives of u_d1 (index i is
    the i-th derivative); ``ud2`` = (u_d2, u̇_d2); ``q``, ``qdot`` (n) the world-frame
    q_d, q̇_d when the trajectory has them (else ``None``).
    """

    y: np.ndarray
    ud1: np.ndarray
    ud2: np.ndarray
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None


class Trajectory(abc.ABC):
    """A desired motion, sampled at any time t [s]."""

    n: int

    @abc.abstractmethod
    def at(self, t: float) -> Desired:
        """The desired sample at time ``t``."""


class ConfigurationTrajectory(Trajectory):
    """q_d(t) given by its jet: ``jet(t)[k]`` = k-th derivative of q_d (k = 0…3)."""

    def __init__(self, jet: Callable[[float], np.ndarray], chained: ChainedForm) -> None:
        self._jet = jet
        self.chained = chained
        self.n = chained.n

    def jet(self, t: float) -> np.ndarray:
        """The jet of q_d at ``t``, shape (4, n)."""
        return np.asarray(self._jet(t), dtype=float)

    def at(self, t: float) -> Desired:
        jet = self.jet(t)
        y, ud1, ud2 = self.chained.desired_from_jet(jet)
        return Desired(y=y, ud1=ud1, ud2=ud2, q=jet[0], qdot=jet[1])


class ChainedTrajectory(Trajectory):
    """y_d(t) and u_d(t) given directly in chained coordinates (e.g. the paper's eq. (39)).

    ``y(t)`` returns y_d; ``ud1(t)`` returns (u_d1, u̇_d1, ü_d1, …); ``ud2(t)`` returns
    (u_d2, u̇_d2).  With ``chained``, q_d = Ψ⁻¹(y_d) is reported as well.
    """

    def __init__(
        self,
        y: Callable[[float], np.ndarray],
        ud1: Callable[[float], np.ndarray],
        ud2: Callable[[float], np.ndarray],
        *,
        n: int,
        chained: ChainedForm | None = None,
    ) -> None:
        self._y, self._ud1, self._ud2 = y, ud1, ud2
        self.n = n
        self.chained = chained

    def at(self, t: float) -> Desired:
        y = np.asarray(self._y(t), dtype=float)
        q = self.chained.psi_inv(y) if self.chained is not None else None
        return Desired(
            y=y, ud1=np.asarray(self._ud1(t), float), ud2=np.asarray(self._ud2(t), float), q=q
        )


def trolley_circle(
    chained: ChainedForm, *, radius: float = 2.0, omega: float = 1.0
) -> ConfigurationTrajectory:
    r"""The paper's circle for the trolley: q_d = [r cos ωt, r sin ωt, ωt] (Sec. IV).

    Feasible for (34) (forward = body +y), with v_d = (r ω, ω) and, in chained form,
    y_d = (ωt, r, 0), u_d = (ω, 0) (eq. (39) for r = 2, ω = 1).
    """
    r = _checks.positive(radius, "radius")
    w = float(omega)

    def jet(t: float) -> np.ndarray:
        c, s = math.cos(w * t), math.sin(w * t)
        rw, rw2, rw3 = r * w, r * w**2, r * w**3
        flat = [r * c, r * s, w * t, -rw * s, rw * c, w, -rw2 * c, -rw2 * s, 0.0, rw3 * s]
        flat += [-rw3 * c, 0.0]
        return np.array(flat).reshape(4, 3)

    return ConfigurationTrajectory(jet, chained)


class FlatTrajectory(Trajectory):
    """A trajectory given by its flat outputs y_d1(t), y_d2(t) (sympy expressions in ``t``).

    The rest of the chain follows from eq. (12): y_{d,j+1} = ẏ_dj / ẏ_d1 (j = 2…n−1),
    u_d1 = ẏ_d1, u_d2 = ẏ_dn; every derivative is exact (symbolic, compiled once).
    With ``chained``, q_d = Ψ⁻¹(y_d) is reported as well.
    """

    def __init__(
        self,
        y1: object,
        y2: object,
        t: object,
        *,
        n: int,
        chained: ChainedForm | None = None,
        name: str = "flat",
    ) -> None:
        import sympy as sp

        if n < 3:
            from .errors import SettingError

            raise SettingError(f"the chained form needs n >= 3, got n = {n}")
        ys = [sp.sympify(y1), sp.sympify(y2)]
        y1dot = sp.diff(ys[0], t)
        for _ in range(n - 2):
            ys.append(sp.simplify(sp.diff(ys[-1], t) / y1dot))
        ud1 = [sp.diff(ys[0], t, i + 1) for i in range(n)]
        ud2 = [sp.diff(ys[-1], t), sp.diff(ys[-1], t, 2)]
        self._fn = sp.lambdify([t], [*ys, *ud1, *ud2], "math", cse=True)
        self.n = n
        self.chained = chained
        self.name = name
        self.expressions = {"y": ys, "ud1": ud1, "ud2": ud2}

    def at(self, t: float) -> Desired:
        vals = np.array(self._fn(float(t)), dtype=float)
        n = self.n
        y = vals[:n]
        q = self.chained.psi_inv(y) if self.chained is not None else None
        return Desired(y=y, ud1=vals[n : 2 * n], ud2=vals[2 * n : 2 * n + 2], q=q)
