r"""A loop like a robot's: controller rate, delay, encoders, noise and disturbance (issue #26).

:class:`Conditions` (frozen, validated, every field keyword-only and off by default) says
how the controller sees and acts on the plant; :func:`nhmf.simulate.simulate` runs them
(``SimOptions(conditions=...)``) on its per-step and on its compiled loop alike.

The sampled loop
----------------
The plant integrates at its step h = ``dt``.  The controller ticks every

.. math::

    k_c = \frac{1}{f_c\,h} \in \mathbb N \qquad (f_c = \text{control\_rate [Hz]};\;
    T_c = k_c h)

plant steps (``control_rate=None``: every step) on the *measured* state, and its command
(the generalized force F [N, N m] of eq. (15), with wheel actuation the torques τ [N m])
is held constant until the next command arrives (a zero-order hold).  A delay of d
plant steps applies the command computed at step k from step k + d on; before the first
command arrives the actuators give zero.  ``control_delay`` counts controller samples
(d = N k_c); ``control_delay_s`` gives seconds instead (d = delay / h, which must be a
whole number of plant steps): a delay shorter than the controller period (1 ms at 100 Hz)
is only expressible in seconds, and means the command of a tick reaches the actuators
d plant steps after the tick, then holds until the next one.

The controller's own states (η of eq. (22), the adaptive β̂) advance at its ticks by
T_c times their rates (explicit Euler at the controller's period); the force loop's λ_c
is computed at the tick (with ``ForceFeedback.EXACT`` from the affine loop at that
instant, λ_c = λ_d − K_λ(I + K_λ)⁻¹(λ_free + n_λ); with the sensor from λ_f) and held
with the motion force.  (λ_c acts along Jᵀ only, which does no work on the motion,
Rᵀ Jᵀ = 0: the tracking error does not depend on it.)

Sensors (pure functions below, one source for both loops)
---------------------------------------------------------
- Encoders, ``encoder_ticks`` = N_e per revolution: every rotational coordinate of q
  (the heading θ and the revolute joints, wheel angles included; rad) is measured as
  :func:`quantise` makes it, :math:`\hat q_i = \Delta\,\mathrm{rint}(q_i / \Delta)`,
  :math:`\Delta = 2\pi / N_e`; prismatic coordinates (x, y [m]) are exact.
- Velocity with encoders: :func:`velocity_estimate`, the difference of the measured
  positions over the controller period, then a first-order low-pass of cutoff f_v
  (``velocity_cutoff`` [Hz]; None: no filter, a = 1):

  .. math::

      \hat{\dot q}_j = \hat{\dot q}_{j-1} + a\left(\frac{\hat q_j - \hat q_{j-1}}{T_c}
      - \hat{\dot q}_{j-1}\right), \qquad a = 1 - e^{-2\pi f_v T_c},

  started at the true q̇(0) (a robot that starts from a known state).  Without encoders
  the measured q̇ is the true one.
- ``state_noise`` = σ: Gaussian noise of standard deviation σ added to the measured q
  (in each coordinate's unit: m for x, y and prismatic joints, rad for θ and revolute
  joints) and, independently, to the measured q̇ (m/s, rad/s), after quantisation.
- ``force_noise`` = σ_λ [N]: Gaussian noise on the measured λ (the force sensor), at every
  plant step (the sensor filter's input) and at the ticks (the exact loop's λ).
- ``disturbance``: a generalized force d(t) added to the plant's F on *every* generalized
  coordinate (N on x, y and prismatic joints, N m on θ and revolute joints), the same
  bound d̄ on each: ``const:B`` d_i = B; ``sine:B@F`` d_i = B sin(2π F t); ``random:B``
  d_i uniform in [−B, B], a fresh draw every plant step.  It is not part of the
  recorded τ (the controller's command).

Random numbers are drawn once before the loop (:func:`draws`) from NumPy's
``default_rng`` seeded by (``seed``, stream), one stream per kind, so both loops see the
same numbers and turning one source on does not change another's.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _checks
from .errors import SettingError

#: ``--disturbance`` grammar (also config.toml's ``disturbance``)
DISTURBANCE_GRAMMAR = "const:B, sine:B@F (bound B, frequency F Hz) or random:B"


@dataclass(frozen=True)
class Disturbance:
    """An external generalized force on every coordinate, bounded by ``bound`` (module doc)."""

    kind: str
    """``"const"``, ``"sine"`` or ``"random"``."""
    bound: float
    """B > 0 [N on linear, N m on rotational coordinates]: |d_i(t)| ≤ B."""
    frequency: float | None = None
    """F [Hz] of ``"sine"`` (only)."""

    def __post_init__(self) -> None:
        if self.kind not in ("const", "sine", "random"):
            raise SettingError(
                f"disturbance kind must be one of const, sine, random; got {self.kind!r}"
            )
        object.__setattr__(self, "bound", _checks.positive(self.bound, "disturbance bound"))
        if self.kind == "sine":
            if self.frequency is None:
                raise SettingError("a sine disturbance needs its frequency: sine:B@F (F in Hz)")
            object.__setattr__(
                self, "frequency", _checks.positive(self.frequency, "disturbance frequency")
            )
        elif self.frequency is not None:
            raise SettingError(f"only a sine disturbance has a frequency; got {self.kind}")

    @classmethod
    def parse(cls, spec: str) -> Disturbance:
        """The disturbance of ``spec`` (:data:`DISTURBANCE_GRAMMAR`), or a one-line
        :class:`SettingError`."""
        text = str(spec).strip()
        m = re.fullmatch(r"(const|sine|random)(?::([^@]*))?(?:@(.*))?", text)
        if m is None:
            raise SettingError(f"disturbance {spec!r} must be {DISTURBANCE_GRAMMAR}")
        kind, bound, freq = m.groups()
        if bound is None or not bound.strip():
            raise SettingError(
                f"disturbance {spec!r} has no bound: write {kind}:B"
                + ("@F" if kind == "sine" else "")
            )
        b = _checks.finite(bound, "disturbance bound")
        f = None if freq is None else _checks.finite(freq, "disturbance frequency")
        return cls(kind, b, f)

    def label(self) -> str:
        """The spec this disturbance parses from."""
        if self.kind == "sine":
            return f"sine:{self.bound:g}@{self.frequency:g}"
        return f"{self.kind}:{self.bound:g}"

    def sequence(self, t: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """d(t_k) for each time of ``t`` [s]: a (len(t), n) array (module doc)."""
        if self.kind == "const":
            return np.full((t.size, n), self.bound)
        if self.kind == "sine":
            assert self.frequency is not None  # (checked in __post_init__)
            col = self.bound * np.sin(2 * math.pi * self.frequency * t)
            return np.repeat(col[:, None], n, axis=1)
        return rng.uniform(-self.bound, self.bound, size=(t.size, n))


def _count(value: Any, name: str, *, least: int) -> int:
    """``value`` as an int ≥ ``least`` (a bool or a fraction is refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise SettingError(f"{name} must be a whole number, got {value!r}") from None
        if not math.isfinite(f) or f != int(f):
            raise SettingError(f"{name} must be a whole number, got {value!r}")
        value = int(f)
    if int(value) < least:
        raise SettingError(f"{name} must be >= {least}, got {value!r}")
    return int(value)


@dataclass(frozen=True, kw_only=True)
class Conditions:
    """How the controller sees and acts on the plant (module docstring); all off by default."""

    control_rate: float | None = None
    """f_c [Hz]; None: the controller ticks every plant step."""
    control_delay: int = 0
    """The delay of the command in controller samples (N ≥ 0)."""
    control_delay_s: float | None = None
    """The delay in seconds instead (a whole number of plant steps; not with control_delay)."""
    encoder_ticks: int | None = None
    """Encoder resolution per revolution of every rotational coordinate; None: exact."""
    velocity_cutoff: float | None = None
    """f_v [Hz] of the velocity estimate's low-pass (encoders only); None: no filter."""
    state_noise: float = 0.0
    """σ of the Gaussian noise on the measured q and q̇ (SI unit of each coordinate)."""
    force_noise: float = 0.0
    """σ_λ [N] of the Gaussian noise on the measured λ."""
    disturbance: Disturbance | str | None = None
    """A :class:`Disturbance` or its spec (:data:`DISTURBANCE_GRAMMAR`); None: none."""
    seed: int = 0
    """The seed of every random draw (noise, the random disturbance)."""

    def __post_init__(self) -> None:
        if self.control_rate is not None:
            object.__setattr__(
                self, "control_rate", _checks.positive(self.control_rate, "control_rate")
            )
        object.__setattr__(
            self, "control_delay", _count(self.control_delay, "control_delay", least=0)
        )
        if self.control_delay_s is not None:
            d = _checks.positive(self.control_delay_s, "control_delay_s", allow_zero=True)
            if self.control_delay:
                raise SettingError(
                    "give the delay in controller samples (control_delay) or in seconds "
                    "(control_delay_s), not both"
                )
            object.__setattr__(self, "control_delay_s", d)
        if self.encoder_ticks is not None:
            object.__setattr__(
                self, "encoder_ticks", _count(self.encoder_ticks, "encoder_ticks", least=1)
            )
        if self.velocity_cutoff is not None:
            object.__setattr__(
                self,
                "velocity_cutoff",
                _checks.positive(self.velocity_cutoff, "velocity_cutoff"),
            )
            if self.encoder_ticks is None:
                raise SettingError(
                    "velocity_cutoff filters the encoders' velocity estimate: it applies only "
                    "with encoder_ticks"
                )
        for name in ("state_noise", "force_noise"):
            object.__setattr__(
                self, name, _checks.positive(getattr(self, name), name, allow_zero=True)
            )
        if isinstance(self.disturbance, str):
            object.__setattr__(self, "disturbance", Disturbance.parse(self.disturbance))
        elif self.disturbance is not None and not isinstance(self.disturbance, Disturbance):
            raise SettingError(
                f"disturbance must be a Disturbance or {DISTURBANCE_GRAMMAR}; "
                f"got {self.disturbance!r}"
            )
        object.__setattr__(self, "seed", _count(self.seed, "seed", least=0))

    def ideal(self, dt: float) -> bool:
        """True when these conditions are today's ideal loop at plant step ``dt``: every
        source off and the controller at every plant step."""
        return (
            (self.control_rate is None or _steps_per_tick(self.control_rate, dt) == 1)
            and self.control_delay == 0
            and not self.control_delay_s
            and self.encoder_ticks is None
            and self.state_noise == 0.0
            and self.force_noise == 0.0
            and self.disturbance is None
        )

    def schedule(self, dt: float, t_end: float) -> Schedule:
        """The :class:`Schedule` of these conditions at plant step ``dt`` over ``t_end``
        [s], or a one-line :class:`SettingError` (a rate that is not a whole number of
        plant steps, a delay that is not, or one longer than the run)."""
        kc = 1 if self.control_rate is None else _steps_per_tick(self.control_rate, dt)
        if kc == 0:
            assert self.control_rate is not None
            raise SettingError(
                f"control_rate = {self.control_rate:g} Hz does not divide into whole plant "
                f"steps of dt = {dt:g} s (1/(rate dt) = {1 / (self.control_rate * dt):.6g}); "
                f"choose 1/(k dt) Hz, e.g. {_rates(dt)}"
            )
        if self.control_delay_s is not None:
            d_f = self.control_delay_s / dt
            d = round(d_f)
            if abs(d_f - d) > 1e-9 * max(1.0, d_f):
                raise SettingError(
                    f"control_delay_s = {self.control_delay_s:g} s is not a whole number of "
                    f"plant steps of dt = {dt:g} s ({d_f:.6g} steps)"
                )
        else:
            d = self.control_delay * kc
        steps = math.ceil(t_end / dt - 1e-9)
        if d > steps:
            raise SettingError(
                f"the control delay ({d} plant steps = {d * dt:g} s) is longer than the run "
                f"(t_end = {t_end:g} s)"
            )
        if kc > steps:
            raise SettingError(
                f"the controller period ({kc * dt:g} s) is longer than the run (t_end = {t_end:g} s)"
            )
        if self.velocity_cutoff is None:
            a = 1.0
        else:
            a = 1.0 - math.exp(-2 * math.pi * self.velocity_cutoff * kc * dt)
        return Schedule(
            every=kc,
            delay=d,
            period=kc * dt,
            tick_size=0.0 if self.encoder_ticks is None else 2 * math.pi / self.encoder_ticks,
            filter_gain=a,
        )

    def as_meta(self) -> dict[str, Any]:
        """``Results.meta["conditions"]``: the settings that are on."""
        out: dict[str, Any] = {}
        if self.control_rate is not None:
            out["control_rate_hz"] = self.control_rate
        if self.control_delay:
            out["control_delay_samples"] = self.control_delay
        if self.control_delay_s:
            out["control_delay_s"] = self.control_delay_s
        if self.encoder_ticks is not None:
            out["encoder_ticks"] = self.encoder_ticks
        if self.velocity_cutoff is not None:
            out["velocity_cutoff_hz"] = self.velocity_cutoff
        if self.state_noise:
            out["state_noise"] = self.state_noise
        if self.force_noise:
            out["force_noise_n"] = self.force_noise
        if isinstance(self.disturbance, Disturbance):
            out["disturbance"] = self.disturbance.label()
            out["disturbance_bound"] = self.disturbance.bound
        if (
            self.state_noise
            or self.force_noise
            or (isinstance(self.disturbance, Disturbance) and self.disturbance.kind == "random")
        ):
            out["seed"] = self.seed
        return out


def _steps_per_tick(rate: float, dt: float) -> int:
    """k_c = 1/(rate dt) when it is a whole number ≥ 1 (to 1e-9), else 0."""
    x = 1.0 / (rate * dt)
    k = round(x)
    return k if k >= 1 and abs(x - k) <= 1e-9 * x else 0


def _rates(dt: float) -> str:
    return ", ".join(f"{1 / (k * dt):g}" for k in (1, 2, 5, 10, 20))


@dataclass(frozen=True)
class Schedule:
    """:meth:`Conditions.schedule`: the sampled loop in plant steps."""

    every: int
    """k_c: plant steps per controller tick."""
    delay: int
    """d: plant steps from a tick to its command's application."""
    period: float
    """T_c = k_c dt [s]."""
    tick_size: float
    """Δ = 2π/N_e [rad] (0: exact angles)."""
    filter_gain: float
    """a of the velocity low-pass (1: none)."""

    @property
    def slots(self) -> int:
        """Commands in flight at most: the size of the hold's ring of commands."""
        return self.delay // self.every + 2


def rotational(model: Any) -> np.ndarray:
    """The mask (n booleans) of ``model``'s rotational world coordinates: θ and every
    revolute body joint (a :class:`~nhmf.model.PlanarBaseModel`)."""
    from .model import _FIRST_BODY_JOINT

    mask = [False, False, True]
    for j in range(_FIRST_BODY_JOINT + 1, model.model.njoints):
        mask.append(
            model.model.joints[j].shortname().startswith(("JointModelR", "JointModelRevolute"))
        )
    return np.array(mask, dtype=bool)


def quantise_angle(x: Any, delta: Any, rint: Any = np.rint) -> Any:
    r"""One encoder's reading of the angle x [rad]: :math:`\Delta\,\mathrm{rint}(x/\Delta)`
    (round half to even), Δ = 2π/N_e.  Written once: :func:`quantise` calls it on arrays,
    :mod:`nhmf.fused` on sympy symbols to print the compiled loop's C (``k_quant``)."""
    return delta * rint(x / delta)


def quantise(q: np.ndarray, tick_size: float, mask: np.ndarray) -> np.ndarray:
    """The encoders' reading of q: :func:`quantise_angle` where ``mask`` (rotational
    coordinates), q_i elsewhere; Δ = ``tick_size`` [rad] (0: exact)."""
    if tick_size == 0.0:
        return q.copy()
    out = q.copy()
    out[mask] = quantise_angle(q[mask], tick_size)
    return out


def velocity_estimate(q_meas: Any, q_prev: Any, v_prev: Any, period: Any, a: Any) -> Any:
    r"""The velocity estimate of the module docstring:
    :math:`\hat{\dot q}_{j-1} + a((\hat q_j - \hat q_{j-1})/T_c - \hat{\dot q}_{j-1})`
    (on arrays here; on sympy symbols by :mod:`nhmf.fused`, printed as ``k_vel``)."""
    return v_prev + a * ((q_meas - q_prev) / period - v_prev)


@dataclass(frozen=True)
class Draws:
    """The random numbers of one run, one row per plant step k = 0 … steps (None: off)."""

    state: np.ndarray | None
    """(steps + 1, 2n): the noise of q (first n) and q̇."""
    force: np.ndarray | None
    """(steps + 1, m) [N]."""
    disturbance: np.ndarray | None
    """(steps + 1, n): d(t_k)."""


def draws(cond: Conditions, *, steps: int, dt: float, n: int, m: int) -> Draws:
    """Every random number (and the disturbance) of a run, drawn before it (module doc)."""

    def rng(stream: int) -> np.random.Generator:
        return np.random.default_rng([cond.seed, stream])

    state = rng(1).normal(0.0, cond.state_noise, (steps + 1, 2 * n)) if cond.state_noise else None
    force = rng(2).normal(0.0, cond.force_noise, (steps + 1, m)) if cond.force_noise else None
    dist = None
    if isinstance(cond.disturbance, Disturbance):
        dist = cond.disturbance.sequence(np.arange(steps + 1) * dt, n, rng(3))
    return Draws(state, force, dist)


def measure(
    q: np.ndarray,
    qdot: np.ndarray,
    k: int,
    sched: Schedule,
    mask: np.ndarray,
    noise: np.ndarray | None,
    prev: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The controller's (q̂, q̂̇) of the true (q, q̇) at plant step ``k`` and the sensor
    memory for the next tick (the quantised q, the velocity estimate); ``prev`` None at the
    first tick (the estimate starts at the true q̇)."""
    qm = quantise(q, sched.tick_size, mask)
    if sched.tick_size == 0.0:
        vm = qdot.copy()
    elif prev is None:
        vm = qdot.copy()
    else:
        vm = velocity_estimate(qm, prev[0], prev[1], sched.period, sched.filter_gain)
    memory = (qm, vm)
    if noise is not None:
        n = q.size
        return qm + noise[k, :n], vm + noise[k, n:], memory
    return qm, vm, memory


def robust_bound(controller: Any, plant: Any, cond: Conditions) -> dict[str, Any] | None:
    r"""What the robust law's proof (eqs. (23)–(31)) still guarantees under ``cond``
    (``Results.meta["robust_bound"]``), or None for a law it is not about (the adaptive
    and baseline laws, a plant whose β has another layout).

    - ρ of eq. (16) against the plant's parameter error ‖β_p − β₀‖ (β_p of the law's
      parameterisation: the basis's least-squares coordinates of the plant's β): the term
      (29) is ≤ 0 only when ρ ≥ ‖β_p − β₀‖.
    - A disturbance d (‖d‖ ≤ √n d̄, n coordinates) adds (R₂ũ)ᵀd to V̇₂ of (28); φ acts
      along Φ₁ᵀR₂ũ only and does not cancel it, so with −ũᵀR₂ᵀK_eR₂ũ ≤ −λ_min(K_e)‖R₂ũ‖²

      .. math:: \dot V \le -k_0\eta^2 - \dots - \lambda_{\min}(K_e)\|R_2\tilde u\|^2
                + \|R_2\tilde u\|\,\|d\| \le (31) + \frac{\|d\|^2}{4\lambda_{\min}(K_e)},

      bounded tracking, not convergence (``V_dot_margin``).
    - The controller rate, the delay, encoders and noise are outside the proof (a
      continuous-time law on the exact state): listed in ``outside_proof``.
    """
    if type(controller).__name__ != "RobustMotionForceController" or controller.adaptation:
        return None
    beta = np.asarray(plant.beta, dtype=float)
    if beta.size != controller.model.beta.size:
        return None
    if controller.basis is None:
        beta_p = beta
    else:  # (what lies outside the basis is what the law's model leaves out: not here)
        beta_p = np.linalg.lstsq(controller.basis, beta, rcond=None)[0]
    beta0 = np.zeros_like(beta_p) if controller.beta0 is None else controller.beta0
    rho = float(controller.gains.rho)
    error = float(np.linalg.norm(beta_p - beta0))
    K_e = np.asarray(controller.K_e, dtype=float)
    lam_min = float(np.linalg.eigvalsh(0.5 * (K_e + K_e.T)).min())
    n = controller.constraints.n
    d = 0.0
    if isinstance(cond.disturbance, Disturbance):
        d = math.sqrt(n) * cond.disturbance.bound
    outside_proof = [
        name
        for name, on in (
            ("control rate", cond.control_rate is not None),
            ("delay", bool(cond.control_delay or cond.control_delay_s)),
            ("encoders", cond.encoder_ticks is not None),
            ("state noise", bool(cond.state_noise)),
            ("force noise", bool(cond.force_noise)),
        )
        if on
    ]
    return {
        "rho": rho,
        "parameter_error": error,
        "rho_covers_parameters": rho >= error * (1 - 1e-12),
        "disturbance_norm": d,
        "K_e_min_eigenvalue": lam_min,
        "V_dot_margin": d * d / (4 * lam_min) if d and lam_min > 0 else 0.0,
        "outside_proof": outside_proof,
    }


def bound_lines(bound: dict[str, Any]) -> list[str]:
    """The run summary's lines on :func:`robust_bound`."""
    covered = "covered" if bound["rho_covers_parameters"] else "NOT covered: (29) may be > 0"
    lines = [
        f"robust law: rho = {bound['rho']:.4g} vs the plant's ||beta_p - beta0|| = "
        f"{bound['parameter_error']:.4g} ({covered})"
    ]
    if bound["disturbance_norm"]:
        lines.append(
            f"disturbance ||d|| <= {bound['disturbance_norm']:.4g} (N, N m) is not a parameter "
            f"error: rho does not cancel it; the proof gives dV/dt <= (31) + ||d||^2/(4 "
            f"lambda_min(K_e)) = {bound['V_dot_margin']:.4g}: bounded tracking, not convergence"
        )
    if bound["outside_proof"]:
        lines.append(
            "outside the proof (a continuous-time law on the exact state): "
            + ", ".join(bound["outside_proof"])
        )
    return lines
