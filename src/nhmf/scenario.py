"""The defaults of a run: each system's scenario (radius, speed, start offset, gains) and
its named trajectories in flat outputs.

Trajectories (speed v [m/s] of the first flat output, radius R [m]):

- ``circle`` — trolley: the full circle q_d = [R cos ωt, R sin ωt, ωt], ω = v/R (the
  paper's for R = 2, v = 2).  Systems whose chart is |θ| < π/2 (knife-edge, car,
  tractor-trailer): an arc of the circle x² + (y − R)² = R², x = −vT/2 + vt, which stays
  in the chart when R > vT/2.  URDF differential drives: the heading chart's
  y_d = (ωt, R, 0), the paper's eq. (39) form.
- ``lane-change`` — x = vt, y = (h/2)(1 + tanh((x − vT/3)/w)), lane width h = 2 m,
  w = 2 m.  Not for the trolley: its chart y₁ = θ needs θ̇_d ≠ 0 (Assumption A1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import _checks, systems
from .controller import Gains
from .errors import SettingError, TrajectoryError
from .trajectory import FlatTrajectory, PathSamples, Trajectory

TRAJECTORIES = ("circle", "lane-change")


@dataclass(frozen=True)
class Scenario:
    """Defaults of one system for ``nhmf run``."""

    radius: float
    speed: float
    offset: tuple[float, ...]
    """Initial-state offset from q_d(0)."""
    lambda_d: float
    gains: Gains
    nominal: bool = True
    """Use the model's β as the nominal β₀ (Φ₁(β₀ + φ)); ρ = rho_fraction·‖β₀‖."""
    rho_fraction: float = 0.2
    start_moving: bool = True
    """Start with the chained velocity u = u_d(0) (q̇₀ = R₂(q₀) u_d(0)) instead of at rest."""
    t_end: float = 30.0
    """The horizon [s] of a named trajectory (a sampled path's: its last sample,
    :func:`horizon`)."""


#: gentle backstepping gains for the n = 3, 4 demos (the paper's 5s whip a car's steering)
SOFT_GAINS = Gains(k0=1.0, k1=1.0, k2=1.0, k3=1.0, k_tail=(1.0,))

SCENARIOS: dict[str, Scenario] = {
    # the paper's setting: no nominal model, rho = 1 bounds |[m, I_o]|, start at rest
    "trolley": Scenario(
        radius=2.0,
        speed=2.0,
        offset=(1.0, 0.0, 0.5),
        lambda_d=10.0,
        gains=Gains(),
        nominal=False,
        start_moving=False,
    ),
    "knife-edge": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1), lambda_d=0.0, gains=SOFT_GAINS
    ),
    "car": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1, 0.0), lambda_d=0.0, gains=SOFT_GAINS
    ),
    "tractor-trailer": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1, 0.0), lambda_d=0.0, gains=SOFT_GAINS
    ),
}


def scenario(name: str, n: int) -> Scenario:
    """The defaults of system ``name``: :data:`SCENARIOS`, else the car's padded to n."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    return Scenario(
        radius=25.0,
        speed=1.0,
        offset=(0.0, 0.3, 0.1) + (0.0,) * (n - 3),
        lambda_d=0.0,
        gains=SOFT_GAINS,
    )


def make_trajectory(
    system: systems.System,
    name: str | PathSamples,
    *,
    radius: float,
    speed: float,
    t_end: float,
) -> Trajectory:
    """The named trajectory for ``system`` (see the module docstring), or a sampled path
    (:class:`~nhmf.trajectory.PathSamples`: flat outputs from its spline,
    :meth:`FlatTrajectory.from_samples`; ``radius`` and ``speed`` do not apply)."""
    import sympy as sp

    if isinstance(name, PathSamples):
        return FlatTrajectory.from_samples(name, chained=system.chained, t_end=t_end)
    if name not in TRAJECTORIES:
        raise SettingError(
            f"unknown trajectory {name!r}; valid trajectories: {', '.join(TRAJECTORIES)}"
        )
    R = _checks.positive(radius, "radius")
    v = _checks.positive(speed, "speed")
    t = sp.Symbol("t", real=True)
    n = system.chained.n
    if system.name == "trolley":
        if name != "circle":
            raise SettingError(
                "the trolley's chained chart has y1 = theta, so u_d1 = theta_dot_d must stay away from "
                "0 (Assumption A1): only 'circle' is available for it"
            )
        return FlatTrajectory(v / R * t, sp.Float(R), t, n=n, chained=system.chained, name="circle")
    if name == "circle":
        if R <= v * t_end / 2:
            raise TrajectoryError(
                f"an arc of radius {R:g} m at {v:g} m/s over {t_end:g} s leaves the chart "
                f"{system.chained.chart}: need radius > speed * t_end / 2 = {v * t_end / 2:g} m"
            )
        x = -v * t_end / 2 + v * t
        return FlatTrajectory(
            x, R - sp.sqrt(R**2 - x**2), t, n=n, chained=system.chained, name="circle"
        )
    x = v * t
    y = sp.Float(1.0) * (1 + sp.tanh((x - v * t_end / 3) / 2))
    return FlatTrajectory(x, y, t, n=n, chained=system.chained, name="lane-change")


#: defaults for URDF differential-drive and skid-steer bases (tiago's: 1 m circle at
#: 0.3 m/s, 0.2 m off)
URDF_SCENARIO = Scenario(
    radius=1.0, speed=0.3, offset=(0.0, 0.2, 0.0), lambda_d=0.0, gains=Gains(), t_end=40.0
)
#: defaults for URDF car-like bases: the built-in car's (25 m arc, 1 m/s, soft gains)
URDF_CAR_SCENARIO = Scenario(
    radius=25.0,
    speed=1.0,
    offset=(0.0, 0.2, 0.0, 0.0),
    lambda_d=0.0,
    gains=SOFT_GAINS,
    t_end=40.0,
)
URDF_TRAJECTORIES = {"circle": "heading", "lane-change": "forward"}
#: boundary layer for URDF bases (at least; :func:`urdf_gains`): the full wheel model's
#: regressor is ~10× larger (the wheel rows of R₂ are 1/r), and the paper's ε = 2 makes
#: its robust term chatter at 1 kHz
URDF_EPS = 20.0


def urdf_gains(sc: Scenario, model: Any) -> Gains:
    """The gains of a URDF base: ``sc.gains`` with K_e = 5·D(0), ρ = ``sc.rho_fraction``·‖β‖
    and the boundary layer ε = max(:data:`URDF_EPS`, ρ), so that the robust term's slope
    ρ/ε stays ≤ 1 however heavy the robot (a 40 t car's ρ is 3·10⁴)."""
    rho = sc.rho_fraction * float(np.linalg.norm(model.beta))
    return replace(sc.gains, K_e=5.0 * model.D(np.zeros(model.n)), rho=rho, eps=max(URDF_EPS, rho))


def horizon(trajectory: str | PathSamples, t_end: float | None, sc: Scenario) -> float:
    """The horizon [s] of a run (the same from Python and the command line): ``t_end``
    when given, else a sampled path's last sample, else the scenario's ``t_end``."""
    if t_end is not None:
        return _checks.positive(t_end, "t_end")
    if isinstance(trajectory, PathSamples):
        return float(trajectory.duration)
    return float(sc.t_end)


def trajectory_label(trajectory: str | PathSamples) -> str:
    """A trajectory's name as results record it (a sampled path: its source)."""
    return trajectory.source if isinstance(trajectory, PathSamples) else trajectory


def moving_start(cons: Any, chained: Any, q0: np.ndarray, des0: Any) -> np.ndarray:
    """q̇₀ = R₂(q₀) u_d(0): start moving with the desired chained velocity."""
    R2 = cons.R(q0) @ chained.omega1(q0)
    return R2 @ np.array([des0.ud1[0], des0.ud2[0]])
