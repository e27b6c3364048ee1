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
- ``figure-eight`` — the lemniscate of Gerono x = R sin ωt, y = (R/2) sin 2ωt, half-width
  R, mean path speed v (:func:`nhmf.switching.figure_eight`), tracked in the forward chart
  re-anchored along its heading (:mod:`nhmf.switching`; the trolley's: its forward
  chart, body +y forward).  For every planar base (not the abstract ``chain-n``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import _checks, systems
from .controller import Gains
from .errors import SettingError, TrajectoryError
from .trajectory import FlatTrajectory, PathSamples, Trajectory

TRAJECTORIES = ("circle", "lane-change", "figure-eight")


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
        # the trolley's own chart is the heading one; a path it cannot hold is switched in
        # its forward chart (body +y forward), as its figure-eight is
        forward = trolley_forward_chart() if system.name == "trolley" else None
        return sampled(name, system.chained, system.constraints, t_end, forward=forward)
    if name not in TRAJECTORIES:
        raise SettingError(
            f"unknown trajectory {name!r}; valid trajectories: {', '.join(TRAJECTORIES)}"
        )
    R = _checks.positive(radius, "radius")
    v = _checks.positive(speed, "speed")
    t = sp.Symbol("t", real=True)
    n = system.chained.n
    if system.name == "trolley":
        if name == "figure-eight":  # its forward chart (body +y forward), re-anchored
            return switched_figure_eight(trolley_forward_chart(), system.constraints, R, v, t_end)
        if name != "circle":
            raise SettingError(
                "the trolley's chained chart has y1 = theta, so u_d1 = theta_dot_d must stay away from "
                "0 (Assumption A1): only 'circle' is available for it"
            )
        return FlatTrajectory(v / R * t, sp.Float(R), t, n=n, chained=system.chained, name="circle")
    if name == "figure-eight":
        return switched_figure_eight(system.chained, system.constraints, R, v, t_end)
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


def trolley_forward_chart() -> Any:
    """The trolley's ``forward`` chart: the unicycle at Q = (x, y) with forward = body +y
    (ψ = θ + π/2), y = (x, y, tan ψ) on |ψ| < π/2 (:class:`nhmf.diffdrive.UnicycleChainedForm`)."""
    import math
    from types import SimpleNamespace

    from .diffdrive import UnicycleChainedForm

    geom = SimpleNamespace(heading_offset=math.pi / 2, reference=(0.0, 0.0))
    return UnicycleChainedForm(geom, chart="forward")  # type: ignore[arg-type]


def switched_figure_eight(
    chained: Any, cons: Any, radius: float, speed: float, t_end: float
) -> Any:
    """The ``figure-eight`` (module docstring) on a planar base in the forward chart
    ``chained``, re-anchored along the way (:class:`nhmf.switching.SwitchedTrajectory`)."""
    from . import switching

    switching.require_planar(cons, "a figure-eight")
    K = chained.n
    path = switching.figure_eight(radius, speed, order=K)
    return switching.SwitchedTrajectory(path, chained, t_end=t_end, name="figure-eight")


def sampled(
    path: PathSamples, chained: Any, cons: Any, t_end: float, *, forward: Any = None
) -> Trajectory:
    """A sampled path in ``chained``'s chart when it holds the whole path (as before), else
    (a planar base with position flat outputs) in the forward chart re-anchored along the
    path (:mod:`nhmf.switching`): ``chained`` itself, or ``forward`` when ``chained`` is a
    heading chart (the trolley's); a path that stops or reverses is refused at its first
    such time, with the place."""
    from . import switching
    from .trajectory import flat_kind

    try:
        return FlatTrajectory.from_samples(path, chained=chained, t_end=t_end)
    except TrajectoryError as exc:
        first = exc
    if forward is not None:
        chained = forward
    try:
        mode = flat_kind(chained)[0]
    except TrajectoryError:
        mode = "other"
    if mode != "position" or switching.planar_symmetry_error(cons) > 1e-9:
        raise first
    return switched_samples(path, chained, t_end)


def switched_samples(path: PathSamples, chained: Any, t_end: float | None) -> Any:
    """A sampled path in the re-anchored forward chart ``chained``: the splines of
    :meth:`~nhmf.trajectory.FlatTrajectory.from_samples`, the horizon to ``t_end``
    (default: the last sample), theta (if given) checked against the path's heading."""
    import math

    from . import switching

    T = path.duration if t_end is None else _checks.positive(t_end, "t_end")
    if T > path.duration * (1 + 1e-12):
        raise TrajectoryError(
            f"{path.source}: t_end = {T:g} s is past the last sample (t = {path.duration:g} s); "
            "shorten t_end or extend the samples"
        )
    jets = switching.PathJets.from_samples(path, order=chained.n)
    traj = switching.SwitchedTrajectory(jets, chained, t_end=T, name=path.source)
    if path.theta is not None:
        psi, _, _ = switching.heading(jets, path.t)
        offset = getattr(chained, "_psib", 0.0)
        for i, (tt, th) in enumerate(zip(path.t, path.theta, strict=True)):
            if tt > T:
                break
            err = (float(psi[i]) - offset - float(th) + math.pi) % (2 * math.pi) - math.pi
            if abs(err) > 0.1:
                raise TrajectoryError(
                    f"{path.source}: theta = {th:.4g} rad at {path.where(i)} (t = {tt:.4g} s) "
                    f"differs by {err:.3g} rad from the heading the path gives: a nonholonomic "
                    "base moves along its heading"
                )
    return traj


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
URDF_TRAJECTORIES = {"circle": "heading", "lane-change": "forward", "figure-eight": "forward"}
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


#: the rate c_a [1/s] of the arm's rows of K_e (:func:`arm_gains`): K_e's arm block is
#: c_a·D_aa(q_ref), the base's stays 5·D_bb
URDF_ARM_RATE = 100.0
#: the adaptive law's Γ (× I, Remark 4) on a base with an arm, in the units of
#: :func:`nhmf.arm.relative_basis` (β̂̇ = −Γ w: a relative parameter per W s).  Γ = 1 there
#: lets β̂ ring at √(Γ λ_max(M⁻¹Φ̃Φ̃ᵀ)) ≈ 25 rad/s on tiago, past the base's ũ-rate of
#: 5 s⁻¹: the 0.2 m start sends the estimate (and the run) away; 0.1 learns a 20 %
#: heavier arm within the 30 s circle
ARM_GAMMA = 0.1


def arm_gains(sc: Scenario, model: Any, arm: Any) -> Gains:
    r"""The gains of a URDF base carrying the free joints ``arm`` (:class:`nhmf.arm.ArmJoint`,
    q = (q_b, q_a), :mod:`nhmf.arm`), the one place their defaults are made:

    .. math::

        K_e = \begin{bmatrix} 5\,D_{bb}(\bar q) & 0 \\ 0 & c_a D_{aa}(\bar q)\end{bmatrix},
        \qquad \rho = f\lVert\beta_{P,0}\rVert,\qquad \epsilon = \max(20, \rho),

    and k_a = :attr:`Gains.k_arm`; D (eq. (1)) at q̄ = (0, 0, 0, the arm's reference
    pose), c_a = :data:`URDF_ARM_RATE` [1/s], ρ a relative allowance f = ``sc.rho_fraction`` per parameter in the basis of
    :func:`nhmf.arm.relative_basis` (inertial parameters only).  Why K_e and not ε: the
    bound of the module docstring of :mod:`nhmf.arm`, V̇ ≤ −W₁ − k_a‖e_a‖² −
    λ_min(R₂ᵀK_eR₂)‖ũ‖² + ρε, leaves ‖ũ‖ ≤ min(ρ‖Φ̃‖/λ_min, (ρε/λ_min)^½) (Φ̃ = R₂ᵀΦ₁P): a
    wrong arm model (Δβ in the arm's bodies) drives ũ_a at Φ̃Δβ/K_e, and with K_e = 5·D a
    wrist's λ is 0.19 N m s (tiago) against a gravity error of ~1 N m.  Shrinking ε
    stiffens the robust term, ρ/ε·Φ̃Φ̃ᵀ, in the base's directions first (‖Φ̃‖ ~ 10² there):
    at ρ/ε·λ_max(M⁻¹Φ̃Φ̃ᵀ) ≈ 40 s⁻¹ already (ε = 20), it cannot grow the ~100× the wrists
    need before an explicit 1 ms step goes unstable (2·10³ s⁻¹).  Scaling the arm's block
    of K_e with its own inertia keeps M⁻¹K_e ≈ c_a I on the arm (the ũ_a loop's rate, c_a·h
    = 0.1 at h = 1 ms; a diagonal K_e does not: the arm's inertia couples its joints), the
    base's block and its K_e-rate 5 s⁻¹ as without an arm (the wheels' 6 N m), and the
    arm's error then follows ė_a = −k_a e_a + ũ_a: e_a ~ Φ̃Δβ/(c_a k_a D_aa)."""
    from .arm import relative_basis

    n, nb = model.n, model.n - len(arm)
    q = np.zeros(n)
    for a in arm:
        q[a.index] = a.reference
    D = model.D(q)
    K_e = np.zeros((n, n))
    K_e[:nb, :nb] = 5.0 * D[:nb, :nb]
    K_e[nb:, nb:] = URDF_ARM_RATE * D[nb:, nb:]
    rho = sc.rho_fraction * float(np.linalg.norm(relative_basis(model)[1]))
    return replace(sc.gains, K_e=K_e, rho=rho, eps=max(URDF_EPS, rho))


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
    """q̇₀ = R₂(q₀) u_d(0): start moving with the desired chained velocity (in the chart
    anchored at ``des0.alpha``, :mod:`nhmf.switching`: R₂ = R(q₀) Ω₁(T_α q₀))."""
    alpha = float(getattr(des0, "alpha", 0.0))
    if alpha != 0.0:
        from .switching import rotate

        R2 = cons.R(q0) @ chained.omega1(rotate(q0, alpha))
    else:
        R2 = cons.R(q0) @ chained.omega1(q0)
    return R2 @ np.array([des0.ud1[0], des0.ud2[0]])


def check_start(chained: Any, q0: np.ndarray, des0: Any) -> None:
    """The chart check of a start q₀ (in the chart anchored at ``des0.alpha``)."""
    alpha = float(getattr(des0, "alpha", 0.0))
    if alpha != 0.0:
        from .switching import rotate

        q0 = rotate(q0, alpha)
    chained.check_chart(q0, t=0.0)
