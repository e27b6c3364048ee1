r"""The accelerator of the law: one door, :func:`fast_tick` (and :func:`closed_loop`).

:mod:`nhmf.controller` and :mod:`nhmf.baselines` state the law (eqs. (14)–(19)) and
evaluate it by its numeric reference path; they import nothing of this module, of
:mod:`nhmf.fused` or of :mod:`nhmf.native`.  The simulator asks here for a fast version of
a law (and of a law on a plant) and gets one or nothing.  Everything here is derived
from the law's one source, never a hand copy of it:

- :func:`law_tick` — the tick the simulator calls: :func:`fast_tick`'s, else the
  controller's own.
- :func:`fast_tick` — the :class:`FastTick` of a controller, or ``None`` (a subclass that
  overrides the law's pieces or its tick, kinematics that do not describe themselves
  symbolically); built once per controller.  Calling it gives the controller's command
  (its own ``tick`` wherever the fast path declines).
- :class:`FastTick` — the tick through the generated function of :mod:`nhmf.fused` (Ψ,
  Ω₁, Ω̇₁, R, Ṙ, the embedded law and the regressor arguments, one scalar function),
  Pinocchio's two regressor passes and the controller's own last step
  (:meth:`RobustMotionForceController._assemble`); compiled by :mod:`nhmf.native` when a
  C compiler is there (the generated function printed as C by sympy, the regressor
  products by the O(n) recursion of ``csrc/tree.c`` for models of one-axis joints).
  ``tick`` returns ``None`` whenever the reference path must decide (an input it does not
  expect, a non-finite value, a point outside the chart): that path gives the documented
  errors.
- :class:`PackedCommand` — the :class:`~nhmf.controller.Command` of a compiled tick: its
  arrays are views of the one output vector.
- :func:`closed_loop` — the whole loop of a law on nhmf's plant in compiled code
  (:class:`ClosedLoop`), or ``None``; :class:`PlantStep` — the plant's generated step on
  the per-step path.

A base with an arm (:mod:`nhmf.arm`: p = 2 + n_a velocities, the arm's kinematic loop) has
a :class:`FastTick` for the compiled loop only (``loop_only``: its desired arm motion
reaches the tick in the loop's rows, :func:`arm_rows`; per step its ticks are the
reference path's), the same generated functions over p inputs and, with a diagonal basis
(:func:`nhmf.arm.relative_basis`), the recursion's products by that diagonal.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pinocchio as pin

from .controller import Command, sensor_rate
from .errors import TrajectoryError
from .trajectory import Desired


@dataclass(frozen=True)
class PackedLayout:
    """Where a :class:`PackedCommand`'s fields sit in its vector (see :class:`FastTick`)."""

    F: slice
    y: slice
    e: slice
    s: slice
    u: slice
    z: slice
    z_dot: slice
    Lambda: slice
    R2: slice
    R2_shape: tuple[int, int]
    eta_dot: int
    V1: int
    phi: slice | None
    """None: no robust term (``extra`` is then empty)."""
    beta_hat_dot: slice | None


class _View:
    """A field of a :class:`PackedCommand` read from its vector on first access, then
    kept in the instance (a non-data descriptor: assignment simply replaces it)."""

    __slots__ = ("get", "name")

    def __init__(self, get: Any) -> None:
        self.get = get
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, objtype: Any = None) -> Any:
        if obj is None:
            return self
        value = self.get(obj._o, obj._lay)
        obj.__dict__[self.name] = value
        return value


class PackedCommand(Command):
    """A :class:`~nhmf.controller.Command` whose arrays are views of one float vector
    (the compiled tick's output, fresh per tick), each made on first access and then an
    ordinary attribute: assignment, in-place changes, ``extra`` entries and
    :func:`dataclasses.replace` behave as for a :class:`Command`."""

    F_motion = _View(lambda o, lay: o[lay.F])
    y = _View(lambda o, lay: o[lay.y])
    e = _View(lambda o, lay: o[lay.e])
    s = _View(lambda o, lay: o[lay.s])
    u = _View(lambda o, lay: o[lay.u])
    z = _View(lambda o, lay: o[lay.z])
    z_dot = _View(lambda o, lay: o[lay.z_dot])
    Lambda = _View(lambda o, lay: o[lay.Lambda])
    R2 = _View(lambda o, lay: o[lay.R2].reshape(lay.R2_shape))
    eta_dot = _View(lambda o, lay: float(o[lay.eta_dot]))
    V1 = _View(lambda o, lay: float(o[lay.V1]))
    extra = _View(lambda o, lay: {} if lay.phi is None else {"phi": o[lay.phi]})
    beta_hat_dot = _View(lambda o, lay: None if lay.beta_hat_dot is None else o[lay.beta_hat_dot])

    def _values(self) -> dict[str, Any]:
        """Every field, made (the same objects the attributes hold)."""
        return {f.name: getattr(self, f.name) for f in fields(Command)}

    def _plain(self) -> Command:
        """This command as a plain :class:`Command`."""
        return Command(**self._values())

    # copies, pickles, reprs and comparisons are those of the plain Command
    def __copy__(self) -> Command:
        return self._plain()

    def __deepcopy__(self, memo: dict[int, Any]) -> Command:
        return copy.deepcopy(self._plain(), memo)

    def __reduce_ex__(self, protocol: Any) -> Any:
        return (_command_from_fields, (self._values(),))

    def __repr__(self) -> str:
        return repr(self._plain())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, PackedCommand):
            other = other._plain()
        return self._plain() == other

    __hash__ = None  # type: ignore[assignment]


def _command_from_fields(kw: dict[str, Any]) -> Command:
    """A plain :class:`Command` (what a pickled :class:`PackedCommand` loads as)."""
    return Command(**kw)


def packed(o: np.ndarray, lay: PackedLayout) -> Command:
    """The :class:`PackedCommand` of vector ``o`` (layout ``lay``)."""
    cmd = object.__new__(PackedCommand)
    d = cmd.__dict__
    d["_o"] = o
    d["_lay"] = lay
    return cmd


#: the force a :class:`FastTick` computes after the kinematic loop
ROBUST, PD = "robust", "pd"


class FastTick:
    """A controller's tick through :mod:`nhmf.fused`'s generated function (module docstring).

    ``force``: :data:`ROBUST` — F of eq. (15) with the robust term φ of eq. (16) (or β₀ + φ,
    or the adaptive β̂), by the controller's :meth:`_assemble` in Python and its compiled
    counterpart in C; :data:`PD` — the kinematic PD baseline's F = K_p R₂(z − u) + K_d R₂ż
    (the controller's ``_force``).

    Compiled output vector (``native``): the generated function's outputs
    (:class:`nhmf.fused.Layout`), then F (N), φ (l), β̂̇ (l), and, on the path through
    Pinocchio's regressor, Pinocchio's q (nq) when it differs from q (continuous joints:
    ``qmap``).  The tick is one call (``tick`` of :mod:`nhmf.native`, constants
    ``pp_tree``) when the model's joints suit the compiled recursion (``tree``, see
    :func:`nhmf.native.model_tree`) and a basis, if any, is no wider than β; else ``pre`` →
    two regressor passes → ``post`` (constants ``pp``).  The recursion's description of the
    model (joint placements, axes, gravity) is read once, here.
    """

    def __init__(
        self, ctrl: Any, fused_tick: Any, *, force: str, compiled: bool, loop_only: bool = False
    ) -> None:
        from .model import PHI_W1, PHI_W2

        self.fused = fused_tick
        self.loop_only = loop_only
        """A model with joint friction, or a base with an arm (:mod:`nhmf.arm`): :meth:`tick`
        always defers to the reference path; only :func:`closed_loop` uses the compiled
        operands (with the friction columns; with the arm's desired motion in its rows)."""
        self.n_arm = fused_tick.layout.p - 2
        jf = getattr(ctrl.model, "joint_friction", None)
        self.n_friction = 0 if jf is None else 2 * jf.r
        self.force = force
        self._law_tick: Callable[..., Any] = ctrl.tick
        self._state: Callable[..., Any] = ctrl._state
        self._check_beta_hat: Callable[..., Any] = ctrl._check_beta_hat
        self._assemble: Callable[..., Any] = ctrl._assemble
        self._pd_force: Callable[..., Any] | None = getattr(ctrl, "_force", None)
        self._check_chart: Callable[..., Any] = ctrl.chained.check_chart
        lay = fused_tick.layout
        self.slices = tuple(
            lay.slice(name)
            for name in ("y", "e", "s", "u", "z", "z_dot", "Lambda", "R2", "r2ut", "frest")
        )
        self.n_chain = lay.n
        self.R2_shape = (lay.N, lay.p)
        self.adaptive = ctrl.adaptation is not None
        self.pin = (ctrl.model.model, ctrl.model.data)
        self.sl_pin = (lay.slice("w1"), lay.slice("a1"), lay.slice("w2"))
        self.i_eta_dot, self.i_V1 = lay.index("eta_dot"), lay.index("V1")
        self.chart = lay.slice("chart") if lay.n_chart else None
        ke_scalar = np.ndim(ctrl.gains.K_e) == 0
        self.ke_matrix = None if ke_scalar else ctrl.K_e
        self.gain_args = (
            ctrl.gains.k0,
            *(float(x) for x in ctrl.k),
            float(ctrl.gains.K_e) if ke_scalar else 0.0,
            *((float(ctrl.gains.k_arm),) if self.n_arm else ()),
        )
        m = ctrl.model
        self.cols = m._cols
        self.q_pin_unchecked = m.q_pin_unchecked
        # Φ₁ = (W1 Y₁ − W2 Y₂)[:, cols] P: the weights folded into the (optional) basis
        if ctrl.basis is None or loop_only:
            self.P1 = self.P2 = None
        else:  # on the full regressor width (no column slice per tick)
            full = np.zeros((10 * (m.model.njoints - 1), ctrl.basis.shape[1]))
            full[m._cols] = ctrl.basis
            self.P1, self.P2 = PHI_W1 * full, PHI_W2 * full
        self.W1, self.W2 = PHI_W1, PHI_W2
        self.zero_n = np.zeros(ctrl.constraints.n)
        self.native: Any = None
        self.tree: np.ndarray | None = None
        self.qmap: np.ndarray | None = None
        if compiled:
            self._setup_native(ctrl)

    def _setup_native(self, ctrl: Any) -> None:
        """The compiled tick of :mod:`nhmf.native` and its constant operands (class doc)."""
        from . import native

        nat = native.load_tick(self.fused)
        if nat is None:
            return
        lay, N, l = self.fused.layout, ctrl.constraints.n, ctrl.n_params
        m = ctrl.model
        ncy = 10 * (m.model.njoints - 1)
        c0 = int(m._cols.start)
        lf = m._cols.stop - c0 + self.n_friction  # the moving bodies' parameters, [b; f]
        basis = self.P1 is not None or (self.loop_only and ctrl.basis is not None)
        if not basis and lf != l:
            return
        robust = self.force == ROBUST
        if not robust:
            K_p, K_d = ctrl.K_p, ctrl.K_d
            self.pd_gains = np.concatenate([K_p.ravel(), K_d.ravel()])
        rho, eps = ctrl.gains.rho, ctrl.gains.eps
        head = [ncy, c0, l, basis, self.adaptive, ctrl.beta0 is not None]
        head += [self.ke_matrix is not None, rho, eps, self.W1, self.W2]
        tail = [] if ctrl.beta0 is None else [ctrl.beta0]
        if self.adaptive:
            tail.append(np.ascontiguousarray(ctrl.Gamma).ravel())
        if self.ke_matrix is not None:
            tail.append(np.ascontiguousarray(self.ke_matrix).ravel())
        if robust and l <= lf:
            self.tree = native.model_tree(m, nat.products)  # (a basis wider than β: not)
        if self.loop_only and self.tree is None and (robust or not self.n_arm):
            return  # (an arm's PD baseline: the loop's pd_core, no recursion)
        if self.tree is not None:  # Φ₁ = Φ P on the moving bodies
            P = [] if ctrl.basis is None else [np.ascontiguousarray(ctrl.basis).ravel()]
            diag = getattr(ctrl, "_basis_diag", None)  # (a diagonal P: the controller's own)
            if self.n_arm and diag is not None and diag.size == lf:
                head[3] = 2.0  # an arm's relative basis (nhmf.arm): its diagonal alone
                P = [np.ascontiguousarray(diag)]
            self.pp_tree = np.concatenate([np.array(head[2:9], dtype=float), *P, *tail])
        else:
            P = [] if self.P1 is None or self.P2 is None else [self.P1.ravel(), self.P2.ravel()]
            self.pp = np.concatenate([np.array(head, dtype=float), *P, *tail])
        self.gains_arr = np.array(self.gain_args, dtype=float)
        no = nat.n_out
        self.o_size = no + N + 2 * l
        self.sl_qpin: slice | None = None
        if not m._q_is_pin and self.tree is None:  # Pinocchio's q (cos/sin), by pre
            nq = m.model.nq
            kind, index = np.zeros(nq), np.zeros(nq)
            index[m._lin_q], index[m._ang_q], index[m._ang_q + 1] = m._lin_w, m._ang_w, m._ang_w
            kind[m._ang_q], kind[m._ang_q + 1] = 1.0, 2.0
            self.qmap = np.concatenate([[nq, self.o_size], np.column_stack([kind, index]).ravel()])
            self.sl_qpin = slice(self.o_size, self.o_size + nq)
            self.o_size += nq
        self.packed = PackedLayout(
            F=slice(no, no + N),
            y=lay.slice("y"),
            e=lay.slice("e"),
            s=lay.slice("s"),
            u=lay.slice("u"),
            z=lay.slice("z"),
            z_dot=lay.slice("z_dot"),
            Lambda=lay.slice("Lambda"),
            R2=lay.slice("R2"),
            R2_shape=self.R2_shape,
            eta_dot=lay.index("eta_dot"),
            V1=lay.index("V1"),
            phi=slice(no + N, no + N + l) if robust else None,
            beta_hat_dot=slice(no + N + l, no + N + 2 * l) if robust and self.adaptive else None,
        )
        self.native = nat

    def __call__(
        self,
        t: float,
        q: Any,
        qdot: Any,
        eta: float,
        des: Desired,
        beta_hat: np.ndarray | None = None,
    ) -> Command:
        """The controller's command at (t, q, q̇, η[, β̂]): :meth:`tick`, or the
        controller's own ``tick`` where it declines (the same command to round-off)."""
        cmd = self.tick(t, q, qdot, eta, des, beta_hat)
        return cmd if cmd is not None else self._law_tick(t, q, qdot, eta, des, beta_hat)

    def tick(
        self,
        t: float,
        q: Any,
        qdot: Any,
        eta: float,
        des: Desired,
        beta_hat: np.ndarray | None,
    ) -> Command | None:
        """The controller's command at (t, q, q̇, η[, β̂]), or None: the reference path
        decides (and raises what it must)."""
        if self.loop_only:
            return None
        nat = self.native
        if nat is not None:
            o = np.empty(self.o_size)
            tree = self.tree
            if tree is not None:
                pp, gains = self.pp_tree, self.gains_arr
                if not nat.tick(
                    q, qdot, des.y, des.ud1, des.ud2, eta, gains, o, pp, beta_hat, tree
                ):
                    return packed(o, self.packed)
            elif self.force == PD:
                if not nat.pre(q, qdot, des.y, des.ud1, des.ud2, eta, self.gains_arr, o, None):
                    if not nat.pd(o, self.pd_gains):
                        return packed(o, self.packed)
            elif not nat.pre(q, qdot, des.y, des.ud1, des.ud2, eta, self.gains_arr, o, self.qmap):
                pm, pd = self.pin
                q_pin = q if self.sl_qpin is None else o[self.sl_qpin]
                Y = pin.computeJointTorqueRegressor
                s1, s2, s3 = self.sl_pin  # views of this tick's own vector
                Y1 = Y(pm, pd, q_pin, o[s1], o[s2])
                Y2 = Y(pm, pd, q_pin, o[s3], self.zero_n)
                if not nat.post(Y1, Y2, o, self.pp, beta_hat):
                    return packed(o, self.packed)
        q, qdot = self._state(q, qdot, des)
        if self.adaptive and self.force == ROBUST:
            self._check_beta_hat(beta_hat)
        fused = self.evaluate(t, q, qdot, eta, des)
        if fused is None:
            return None
        o, out = fused
        sl = self.slices
        if self.force == PD and self._pd_force is not None:
            u, z, z_dot = o[sl[3]], o[sl[4]], o[sl[5]]
            R2 = o[sl[7]].reshape(self.R2_shape)
            return self.command(o, out, self._pd_force(R2, u, z, z_dot))
        pm, pd = self.pin
        q_pin = self.q_pin_unchecked(q)
        s1, s2, s3 = self.sl_pin
        Y = pin.computeJointTorqueRegressor
        P1, P2 = self.P1, self.P2
        if P1 is None or P2 is None:
            cols = self.cols
            Phi1 = Y(pm, pd, q_pin, o[s1], o[s2])[:, cols]
            Phi1 *= self.W1
            Phi1 -= self.W2 * Y(pm, pd, q_pin, o[s3], self.zero_n)[:, cols]
        else:
            Phi1 = np.dot(Y(pm, pd, q_pin, o[s1], o[s2]), P1)
            Phi1 -= np.dot(Y(pm, pd, q_pin, o[s3], self.zero_n), P2)
        r2ut = o[sl[8]]
        rest = o[sl[9]] if self.ke_matrix is None else o[sl[9]] - self.ke_matrix @ r2ut
        F, phi, beta_hat_dot = self._assemble(Phi1, r2ut, rest, beta_hat)
        return self.command(o, out, F, extra={"phi": phi}, beta_hat_dot=beta_hat_dot)

    def evaluate(
        self, t: float, q: np.ndarray, qdot: np.ndarray, eta: float, des: Desired
    ) -> tuple[np.ndarray, tuple[float, ...]] | None:
        """The generated function's outputs (as an array and as the raw tuple; layout
        :class:`nhmf.fused.Layout`), or None where the reference path must be used."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        n = self.n_chain
        if len(des.ud2) < 2:
            return None  # the reference path reports it
        ud1 = np.asarray(des.ud1, dtype=float)
        if len(ud1) < n:
            raise TrajectoryError(
                f"the n = {n} law needs u_d1 and its first {n - 1} derivatives; "
                f"the trajectory gives {len(ud1) - 1}"
            )
        try:
            out = self.fused.fn(
                *q.tolist(),
                *qdot.tolist(),
                *np.asarray(des.y, dtype=float).tolist(),
                *ud1[:n].tolist(),
                *np.asarray(des.ud2, dtype=float)[:2].tolist(),
                float(eta),
                *self.gain_args,
            )
        except (ArithmeticError, ValueError):
            # Python floats raise where NumPy returns inf/nan (u_d1 = 0, a singular Ω₁,
            # an overflow): the reference path gives NumPy's result (and its warnings)
            return None
        if not math.isfinite(sum(out)):  # non-finite input (or overflow): the reference
            return None  # path validates and raises
        o = np.array(out)
        if self.chart is not None and not (o[self.chart] > 0).all():
            self._check_chart(q, t=t)  # raises ChartError with the reference message
        return o, out

    def command(self, o: np.ndarray, out: tuple[float, ...], F: np.ndarray, **kw: Any) -> Command:
        """A :class:`Command` from the generated function's outputs (see :meth:`evaluate`)."""
        sy, se, ss, su, sz, szd, sL, sR2, _, _ = self.slices
        return Command(
            F_motion=F,
            eta_dot=out[self.i_eta_dot],
            y=o[sy],
            e=o[se],
            s=o[ss],
            u=o[su],
            z=o[sz],
            z_dot=o[szd],
            Lambda=o[sL],
            V1=out[self.i_V1],
            R2=o[sR2].reshape(self.R2_shape),
            **kw,
        )


#: the controller methods whose overrides keep a subclass on the reference path
_LAW_PIECES = ("chained_state", "backstepping", "regressor", "kinematic_loop")

#: where :func:`fast_tick` keeps a controller's accelerator (an attribute of the
#: controller that only this module reads or writes)
_CACHE = "_accel_fast_tick"


def fast_tick(ctrl: Any) -> FastTick | None:
    """The accelerator of controller ``ctrl`` (see :class:`FastTick`), or None: then its
    own ``tick`` is the only one.  Built on the first call and kept with the controller
    (whose settings are fixed at construction).

    None when a subclass overrides one of the law's pieces (the reference path calls
    them) or replaces ``tick`` (its tick is its law), or when the kinematics do not
    describe themselves symbolically.  Compiled when :mod:`nhmf.native` can.
    """
    got = getattr(ctrl, "__dict__", {}).get(_CACHE)
    if got is not None:
        return got[0]
    fast = _build_fast_tick(ctrl)
    try:
        object.__setattr__(ctrl, _CACHE, (fast,))
    except (AttributeError, TypeError):  # pragma: no cover - a controller without a __dict__
        pass
    return fast


def law_tick(ctrl: Any) -> Callable[..., Any]:
    """The tick the simulator calls for controller ``ctrl``: its :func:`fast_tick` when
    there is one (the same command to round-off), else ``ctrl.tick`` itself."""
    fast = fast_tick(ctrl)
    return ctrl.tick if fast is None else fast


def _build_fast_tick(ctrl: Any) -> FastTick | None:
    from . import fused
    from .baselines import KinematicPDController
    from .controller import RobustMotionForceController as law

    if not isinstance(ctrl, law):
        return None  # a duck-typed controller: its own tick
    arm = _arm_loop(ctrl)
    if any(
        getattr(type(ctrl), name)
        is not getattr(arm if arm is not None and name == "kinematic_loop" else law, name)
        for name in _LAW_PIECES
    ):
        return None
    owner = KinematicPDController if isinstance(ctrl, KinematicPDController) else law
    if getattr(type(ctrl), "tick", None) is not owner.tick:
        return None
    fz = fused.build(ctrl.constraints, ctrl.chained)
    if fz is None:
        return None
    force = PD if owner is KinematicPDController else ROBUST
    if (arm is None) != (fz.layout.p == 2):
        return None  # (an arm's constraints without the arm's kinematic loop, or back)
    if arm is not None:
        # the arm's desired motion reaches the tick in the compiled loop's rows only: the
        # per-step ticks take the reference path (nhmf.arm.ArmKinematicLoop)
        if getattr(ctrl.model, "joint_friction", None) is not None and force != ROBUST:
            return None
        return FastTick(ctrl, fz, force=force, compiled=True, loop_only=True)
    if getattr(ctrl.model, "joint_friction", None) is not None:
        # Φ has the friction columns (nhmf.friction): the ticks take the reference path,
        # the compiled loop (closed_loop) prints them with k_fric
        if force != ROBUST:
            return None
        return FastTick(ctrl, fz, force=force, compiled=True, loop_only=True)
    return FastTick(ctrl, fz, force=force, compiled=True)


def _arm_loop(ctrl: Any) -> type | None:
    """:class:`nhmf.arm.ArmKinematicLoop` when ``ctrl`` is a law over a base and its arm
    (its kinematic loop is then that class's, every other piece the law's), else None."""
    from .arm import ArmKinematicLoop

    return ArmKinematicLoop if isinstance(ctrl, ArmKinematicLoop) else None


# ------------------------------------------------------------------ the closed loop
def record_widths(N: int, n: int, m: int, n_tau: int, n_beta: int, p: int = 2) -> tuple[int, ...]:
    """The widths of a record row's fields, in :func:`nhmf.simulate._record`'s order: q,
    q_d, q̇ (N each), y, y_d (n), u (p), u_d (2), z (p), η, τ (n_tau), λ (m), V, V₁,
    β̂ (n_beta); p = 2, or 2 + n_a with an arm (:mod:`nhmf.arm`: u = (u_b, q̇_a))."""
    return (N, N, N, n, n, p, 2, p, 1, n_tau, m, 1, 1, n_beta)


def record_columns(widths: tuple[int, ...], rec: np.ndarray) -> list[np.ndarray]:
    """The arrays of a record ``rec`` (rows of :func:`record_widths` ``widths``), in their
    order; η, V and V₁ as 1-D columns."""
    out, i = [], 0
    for j, w in enumerate(widths):
        out.append(rec[:, i] if j in (8, 11, 12) else rec[:, i : i + w])  # η, V, V₁
        i += w
    return out


def loop_tick(controller: Any) -> tuple[FastTick, bool] | None:
    """(the compiled tick a closed loop in C runs for ``controller``, PD mode), or None:
    the law's own compiled tick on the recursion path (the robust law, its adaptive and
    computed-torque variants) or the PD baseline's, under a controller that does not
    replace the projection of β̂ (its own Python runs it)."""
    fast = fast_tick(controller)
    if fast is None or fast.native is None:
        return None
    from .controller import RobustMotionForceController as law

    if any(
        getattr(type(controller), name) is not getattr(law, name)
        for name in ("project", "initial_beta_hat")
    ):
        return None
    pdmode = fast.force == PD
    if not pdmode and fast.tree is None:
        return None
    return fast, pdmode


class ClosedLoop:
    """Steps of :func:`nhmf.simulate.simulate` (semi-implicit Euler, or classical
    Runge–Kutta with the trajectory's half-step samples) in compiled code.

    One call of :meth:`run` advances up to a block of steps without returning to Python:
    the controller's compiled tick, the plant's D and h (the recursion of ``csrc/tree.c``
    with the plant's parameters, checked against Pinocchio's ``crba`` and
    ``nonLinearEffects`` when the loop is built), the generated constrained dynamics and
    update of :func:`nhmf.fused.build_plant`, the joints' friction of :mod:`nhmf.friction`
    when the plant or the law has one (``k_fric``, printed from
    :func:`nhmf.friction.regressor_entries`: the law's columns appended to the recursion's
    in ``tree_core``, the plant's force added to h), and the record row of each step (layout:
    ``csrc/loop.c``; :meth:`columns` splits it into :class:`~nhmf.simulate.Results`'
    arrays).  Whatever a step cannot do there (a non-finite value, the chart's edge) it
    leaves to the simulator's per-step path, from that step on.
    """

    def __init__(
        self,
        module: Any,
        *,
        N: int,
        n: int,
        m: int,
        n_tau: int,
        n_beta: int,
        gains: np.ndarray,
        pp: np.ndarray,
        mdl: np.ndarray,
        pmdl: np.ndarray,
        plan: np.ndarray,
        p: int = 2,
    ) -> None:
        self._run = module.run
        self.N, self.n, self.m, self.n_tau, self.n_beta = N, n, m, n_tau, n_beta
        self.p = p
        """The velocities v (2, or 2 + n_a with an arm: then each row of desired samples
        goes on with the arm's q_a,d, q̇_a,d, q̈_a,d, see :func:`arm_rows`)."""
        self._args = (gains, pp, mdl, pmdl, plan)
        self.widths = record_widths(N, n, m, n_tau, n_beta, p)
        self.width = sum(self.widths)

    def state(self, q: np.ndarray, v: np.ndarray, eta: float, aux: np.ndarray) -> np.ndarray:
        """The state vector ``run`` advances in place: (q, v, η, λ_f, β̂)."""
        return np.concatenate([q, v, [eta], aux])

    def split(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """(q, v, η, aux) of a state vector (copies)."""
        N, p = self.N, self.p
        return (
            state[:N].copy(),
            state[N : N + p].copy(),
            float(state[N + p]),
            state[N + p + 1 :].copy(),
        )

    def run(
        self,
        state: np.ndarray,
        rows: np.ndarray,
        rec: np.ndarray,
        k0: int,
        last: int,
        stages: np.ndarray | None = None,
    ) -> int:
        """Steps k0 … k0 + len(rows) − 1 (``rows``: the desired samples, see
        :class:`nhmf.sampling.StepSamples`) into ``rec[k]``; the number done.  With
        ``stages`` (:meth:`nhmf.sampling.StepSamples.stages` of the same steps) each step
        is classical Runge–Kutta, else semi-implicit Euler."""
        done = int(self._run(state, rows, rec, k0, len(rows), last, *self._args, stages))
        if done < 0:  # pragma: no cover - the arguments are built here
            raise RuntimeError("nhmf.native's loop rejected its arguments")
        return done

    def columns(self, rec: np.ndarray) -> list[np.ndarray]:
        """The record's arrays, in :func:`nhmf.simulate._record`'s order."""
        return record_columns(self.widths, rec)

    def sampled_state(self, slots: int) -> np.ndarray:
        """The sampled loop's memory (``cstate`` of ``csrc/loop.c``), zero: no tick yet."""
        N, n, ntau, l, p = self.N, self.n, self.n_tau, self.n_beta, self.p
        return np.zeros(2 + 2 * N + l + n + 2 * p + 1 + p * N + slots * ntau)

    def run_sampled(
        self,
        state: np.ndarray,
        rows: np.ndarray,
        rec: np.ndarray,
        k0: int,
        last: int,
        plan: np.ndarray,
        memory: np.ndarray,
        draws: Any,
    ) -> int:
        """Steps k0 … k0 + len(rows) − 1 of :mod:`nhmf.conditions`' sampled loop
        (semi-implicit Euler), as :meth:`run`; ``plan`` = (k_c, d, slots, Δ, a, T_c,
        rotational mask), ``memory`` the :meth:`sampled_state` it updates, ``draws`` the
        run's :class:`nhmf.conditions.Draws` (rows 0 … ``last``)."""
        done = int(
            self._run(
                state,
                rows,
                rec,
                k0,
                len(rows),
                last,
                *self._args,
                None,
                plan,
                memory,
                draws.state,
                draws.force,
                draws.disturbance,
            )
        )
        if done < 0:  # pragma: no cover - the arguments are built here
            raise RuntimeError("nhmf.native's sampled loop rejected its arguments")
        return done


def _plant_tree(plant: Any, dh: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(tree description, parameters) of ``plant`` for the compiled D and h, when they
    agree with Pinocchio's ``crba`` and ``nonLinearEffects`` on three seeded random states
    to 1e-9 relative; else None."""
    from . import native
    from .model import _FIRST_BODY_JOINT

    mdl = native.tree(plant.model, _FIRST_BODY_JOINT)
    if mdl is None:
        return None
    jf = getattr(plant, "joint_friction", None)  # (its [b; f] are the plan's, not the tree's)
    beta = plant.beta if jf is None else plant.beta[: plant.beta.size - 2 * jf.r]
    theta = np.ascontiguousarray(beta, dtype=float)
    rng = np.random.default_rng(20032)
    n = plant.n
    data = plant.model.createData()
    out = np.empty(n * n + n)
    for _ in range(3):
        q, qd = rng.normal(size=(2, n))
        q_pin, _ = plant.to_pinocchio(q)
        D = pin.crba(plant.model, data, q_pin)
        D = np.triu(D) + np.triu(D, 1).T
        h = pin.nonLinearEffects(plant.model, data, q_pin, qd)
        if dh(q, qd, mdl, theta, out) != 0:
            return None
        ref = np.concatenate([D.ravel(), h])
        if not np.abs(out - ref).max() <= 1e-9 * (1.0 + np.abs(ref).max()):
            return None
    mdl.flags.writeable = False
    theta.flags.writeable = False
    return mdl, theta


def compiled_friction(plant: Any, *, sampled: bool = False) -> bool:
    """Whether the compiled loop runs the joint friction of ``plant`` (none counts): its
    ``k_fric`` (:func:`nhmf.friction.c_function`, with the law's dry rate) and, for a
    plant that steps it as the lagged damper (an arm's,
    :attr:`nhmf.friction.JointFriction.implicit`), ``k_damp``
    (:func:`nhmf.friction.damper_c_function`) in the loop's implicit step; not on
    nhmf.conditions' ``sampled`` loop, whose compiled plant step is explicit (the
    per-step sampled loop steps it)."""
    jf = getattr(plant, "joint_friction", None)
    return not (sampled and jf is not None and jf.implicit)


def closed_loop(
    plant: Any,
    controller: Any,
    fused_plant: Any,
    *,
    dt: float,
    wheels: bool,
    sensor: bool,
    omega: float,
    tau_max: np.ndarray | None,
    lambda_d: np.ndarray,
    K: np.ndarray,
) -> ClosedLoop | None:
    """The compiled loop of ``plant`` under ``controller`` (see :class:`ClosedLoop`), or
    None: then :func:`nhmf.simulate.simulate` steps in Python.

    Needs the controller's compiled tick on the recursion path (the robust law, its
    adaptive and computed-torque variants) or the PD baseline's, the plant's generated
    step (``fused_plant``; with ``wheels``, its wheel-actuated step), and a plant model
    the recursion describes.
    """
    from . import native

    got = loop_tick(controller)
    if got is None or fused_plant is None:
        return None
    fast, pdmode = got
    tree = fast.tree
    if wheels and (fused_plant.wdyn is None or not fused_plant.r):
        return None
    if plant.n != fused_plant.N or getattr(fused_plant, "p", 2) != fast.fused.layout.p:
        return None
    pj = getattr(plant, "joint_friction", None)
    cj = getattr(controller.model, "joint_friction", None) if not pdmode else None
    friction = pj is not None or cj is not None
    n_fr = fused_plant.r - (fast.fused.layout.p - 2)  # the wheels' (an arm's: the base's)
    fric = None
    if friction:
        # the columns of B the friction acts through: the wheels' (WheelColumns), or
        # every column (an arm's, nhmf.arm.friction_columns); the law's dry rate; the
        # plant's implicit step
        cols = {j.r for j in (pj, cj) if j is not None}
        if len(cols) != 1 or not cols <= {n_fr, fused_plant.r}:
            return None
        (n_cols,) = cols
        implicit = pj is not None and pj.implicit
        dry = "measured" if cj is None else cj.dry_rate
        fric = native.LoopFriction(columns=n_cols, dry_rate=dry, implicit=implicit)
        n_fr = n_cols
    module = native.load_loop(fast.fused, fused_plant, fric=fric)
    if module is None:
        return None
    checked = _plant_tree(plant, module.dh)
    if checked is None:
        return None
    pmdl, theta = checked
    N, m, r = fused_plant.N, fused_plant.m, fused_plant.r
    adaptive = fast.adaptive and not pdmode
    l = controller.n_params if adaptive else 0
    n_tau = r if wheels else N
    IK = np.eye(m) + K
    if wheels:
        consts = np.full(r, np.inf) if tau_max is None else np.asarray(tau_max, dtype=float)
    else:
        consts = np.concatenate([lambda_d, (K @ np.linalg.inv(IK)).ravel()])
    lower = np.full(l, -np.inf)
    upper = np.full(l, np.inf)
    a = controller.adaptation
    if adaptive and a is not None:
        if a.lower is not None:
            lower = np.asarray(a.lower, dtype=float)
        if a.upper is not None:
            upper = np.asarray(a.upper, dtype=float)
    n = fast.n_chain
    p = fast.fused.layout.p
    width = sum(record_widths(N, n, m, n_tau, l, p))  # (run() checks it against its own)
    head = [dt, omega, wheels, sensor, adaptive, l, width, pdmode]
    tail = []
    if friction:  # nhmf.friction: the law's ε, the plant's ε and [b; f]
        law_eps = 0.0 if cj is None else cj.velocity
        plant_c = np.zeros(2 * n_fr) if pj is None else pj.coefficients
        tail = [
            [cj is not None, law_eps, pj is not None, 0.0 if pj is None else pj.velocity],
            plant_c,
        ]
    plan = np.concatenate(
        [
            np.array(head, dtype=float),
            consts,
            IK @ lambda_d,
            K.ravel(),
            lower,
            upper,
            theta,
            *(np.asarray(x, dtype=float) for x in tail),
        ]
    )
    return ClosedLoop(
        module,
        N=N,
        n=n,
        m=m,
        n_tau=n_tau,
        n_beta=l,
        gains=fast.gains_arr,
        pp=fast.pd_gains if pdmode else fast.pp_tree,
        mdl=pmdl if pdmode or tree is None else tree,
        pmdl=pmdl,
        plan=plan,
        p=p,
    )


def arm_rows(motion: Any, ts: np.ndarray) -> np.ndarray:
    """The arm's part of the compiled loop's desired rows at the times ``ts`` [s]:
    (q_a,d | q̇_a,d | q̈_a,d) of ``motion`` (:meth:`nhmf.arm.ArmMotion.jets`), each n_a
    wide, appended to the base's rows (:class:`nhmf.sampling.StepSamples`)."""
    return np.ascontiguousarray(np.hstack(motion.jets(ts)))


# ------------------------------------------------------------ the per-step plant
class PlantStep:
    """One step of :func:`nhmf.simulate.simulate` through :func:`nhmf.fused.build_plant`'s
    generated plant ``fplant`` (``cplant``: compiled by :mod:`nhmf.native`, or None): what the simulator runs
    per step where :class:`ClosedLoop` does not (replaced ticks, a plant the recursion does
    not describe, a step the loop left).

    :meth:`evaluate` has the signature and result of the simulator's numeric
    ``evaluate`` (``reference``): (q̇, v̇, η̇, auẋ, record); whatever the generated code
    rejects (a value its Python floats raise on, a singular Rᵀ B, a non-finite output)
    runs ``reference``.  :meth:`advance` is the semi-implicit update after it.
    """

    def __init__(
        self,
        fplant: Any,
        cplant: Any,
        *,
        plant: Any,
        tick: Callable[..., Any],
        desired: Callable[[float], Any],
        reference: Callable[..., Any],
        record: Callable[..., Any],
        last_R: list[Any],
        wheels: bool,
        sensor: bool,
        adaptive: bool,
        omega: float,
        tau_max: np.ndarray | None,
        lambda_d: np.ndarray,
        K: np.ndarray,
    ) -> None:
        self.fplant, self.N, m = fplant, fplant.N, len(lambda_d)
        self.m = m
        self.plant, self.tick, self.desired = plant, tick, desired
        self.reference, self.record, self.last_R = reference, record, last_R
        self.wheels, self.sensor, self.adaptive, self.omega = wheels, sensor, adaptive, omega
        N = self.N
        self.n_rj = 3 * N + m * N  # kin layout: q̇ (N) | R (2N) | Ṙv (N) | J (mN) | B (N r)
        self.n_k = N + self.n_rj + N * fplant.r
        # what follows v̇ in the generated step's output: τ (r, wheels) or F (N), then λ (m)
        self.i_F = 2 + (fplant.r if wheels else N)
        self.i_lam = self.i_F + m
        self.tmax = tau_max if tau_max is not None else np.full(fplant.r, np.inf)
        IK = np.eye(m) + K
        self.IK_lam_d, self.K = IK @ lambda_d, K
        self.exact_consts = np.concatenate([lambda_d, (K @ np.linalg.inv(IK)).ravel()])
        self.zeros_mm = np.zeros(m * m)
        self.no_aux_dot = np.zeros(m)
        self.pin = (plant.model, plant.data)
        self.friction = getattr(plant, "joint_friction", None)
        self.cplant: Any = cplant  # nhmf.native.load_plant(fplant), or None
        self.dt_arr = np.array([0.0])

    def consts(self, lam_f: np.ndarray) -> np.ndarray:
        """The step's constants: wheels τ_max; generalized (λ_d, K(I+K)⁻¹), or with the
        sensor loop λ_c = (I+K)λ_d − K λ_f itself (then the step's λ_c = λ_d − 0·λ_free)."""
        if self.wheels:
            return self.tmax
        if self.sensor:
            return np.concatenate([self.IK_lam_d - self.K @ lam_f, self.zeros_mm])
        return self.exact_consts

    def _python_dyn(
        self, k: Any, D: np.ndarray, h: np.ndarray, cmd: Any, consts: np.ndarray
    ) -> np.ndarray | None:
        # the generated plant's dyn()/wdyn() for kin output k (None: it raised)
        N, n_rj, fp = self.N, self.n_rj, self.fplant
        head = (
            *k[N : N + n_rj],
            *np.asarray(D, dtype=float).ravel().tolist(),
            *np.asarray(h, dtype=float).tolist(),
            *np.asarray(cmd.F_motion, dtype=float).tolist(),
        )
        tail = (
            *np.asarray(cmd.R2, dtype=float).ravel().tolist(),
            *np.asarray(cmd.u, dtype=float).tolist(),
            *np.asarray(cmd.z, dtype=float).tolist(),
        )
        try:
            if self.wheels and fp.wdyn is not None:
                o = fp.wdyn(*head, *k[N + n_rj : self.n_k], *consts.tolist(), *tail)
            else:
                o = fp.dyn(*head, *consts.tolist(), *tail)
            return np.array(o)
        except (ArithmeticError, ValueError):
            return None

    def _finish(self, q: Any, qdot: Any, eta: float, des: Any, cmd: Any, o: Any, aux: Any) -> Any:
        # the evaluate() result from the plant step's output o = (v̇, τ or F, λ, ½ xᵀDx)
        m = self.m
        lam_f, beta_hat = aux[:m], aux[m:]
        vdot, F, lam = o[:2], o[2 : self.i_F], o[self.i_F : self.i_lam]
        rec = self.record(q, qdot, eta, des, cmd, F, lam, cmd.V1 + float(o[-1]), beta_hat)
        lam_f_dot = sensor_rate(lam, lam_f, self.omega) if self.sensor else self.no_aux_dot
        if self.adaptive:
            return qdot, vdot, cmd.eta_dot, np.concatenate([lam_f_dot, cmd.beta_hat_dot]), rec
        return qdot, vdot, cmd.eta_dot, lam_f_dot, rec

    def _generated(
        self, t: float, q: np.ndarray, v: np.ndarray, eta: float, aux: np.ndarray
    ) -> Any:
        # evaluate() through the generated Python of the plant
        N, m = self.N, self.m
        beta_hat = aux[m:]
        try:
            k = self.fplant.kin(*q.tolist(), *v.tolist())
        except (ArithmeticError, ValueError):  # e.g. sin(inf) inside an RK4 stage
            return self.reference(t, q, v, eta, aux)
        qdot = np.array(k[:N])
        self.last_R[:] = [k]
        des = self.desired(t)
        cmd = self.tick(t, q, qdot, eta, des, beta_hat if self.adaptive else None)
        q_pin = self.plant.q_pin_unchecked(q)
        pm, pd = self.pin
        D, h = pin.crba(pm, pd, q_pin), pin.nonLinearEffects(pm, pd, q_pin, qdot)
        if self.friction is not None:  # the joints' friction F(q, q̇) (nhmf.friction)
            h = h + self.friction.force(q, qdot)
        o = self._python_dyn(k, D, h, cmd, self.consts(aux[:m]))
        if o is None or not np.all(np.isfinite(o)):
            # Python floats raise where NumPy gives inf/nan; a singular Rᵀ B
            return self.reference(t, q, v, eta, aux)
        return self._finish(q, qdot, eta, des, cmd, o, aux)

    def evaluate(self, t: float, q: np.ndarray, v: np.ndarray, eta: float, aux: np.ndarray) -> Any:
        """The simulator's evaluate() at (t, q, v, η, aux) (class docstring)."""
        cp = self.cplant
        if cp is None:
            return self._generated(t, q, v, eta, aux)
        N, m = self.N, self.m
        k = np.empty(self.n_k)
        if cp.kin(q, v, k):  # e.g. a non-finite state
            return self._generated(t, q, v, eta, aux)
        qdot = k[:N]
        self.last_R[:] = [k]
        des = self.desired(t)
        beta_hat = aux[m:]
        cmd = self.tick(t, q, qdot, eta, des, beta_hat if self.adaptive else None)
        q_pin = self.plant.q_pin_unchecked(q)
        pm, pd = self.pin
        D = pin.crba(pm, pd, q_pin)
        h = pin.nonLinearEffects(pm, pd, q_pin, qdot)
        if self.friction is not None:
            h = h + self.friction.force(q, qdot)
        out = np.empty(self.i_lam + 1)
        consts = self.consts(aux[:m])
        status = (
            cp.wdyn(k, D, h, cmd.F_motion, k, consts, cmd.R2, cmd.u, cmd.z, out)
            if self.wheels
            else cp.dyn(k, D, h, cmd.F_motion, consts, cmd.R2, cmd.u, cmd.z, out)
        )
        if status:
            # another dtype/layout of the command's arrays, or a non-finite result
            o = self._python_dyn(k.tolist(), D, h, cmd, consts)
            if o is None or not np.all(np.isfinite(o)):
                return self.reference(t, q, v, eta, aux)
            out = o
        return self._finish(q, qdot, eta, des, cmd, out, aux)

    def advance(
        self, q: np.ndarray, v: np.ndarray, vdot: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The semi-implicit update v⁺ = v + dt v̇, q⁺ = q + dt R(q) v⁺ after
        :meth:`evaluate` (R from its kinematics; the numeric R after ``reference``)."""
        N = self.N
        R = self.last_R[0]
        cadvance = None if self.cplant is None else self.cplant.advance
        if isinstance(R, np.ndarray) and R.ndim == 1 and cadvance is not None:
            out = np.empty(N + 2)  # R is the compiled kin's output
            self.dt_arr[0] = dt
            if not cadvance(q, R, v, vdot, self.dt_arr, out):
                return out[:N], out[N:]
            R = R.tolist()  # e.g. a non-finite step: the generated Python's
        if isinstance(R, np.ndarray):  # the numeric evaluate() ran
            v_new = v + dt * vdot
            return q + dt * (R @ v_new), v_new
        adv = self.fplant.advance(*q.tolist(), *R[N : 3 * N], *v.tolist(), *vdot.tolist(), dt)
        return np.array(adv[:N]), np.array(adv[N:])
