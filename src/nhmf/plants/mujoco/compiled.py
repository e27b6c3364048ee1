r"""The MuJoCo closed loop in C: MuJoCo's ``mj_step`` called from nhmf's compiled loop.

:func:`compiled_loop` gives a :class:`CompiledLoop` for a plant and a law when both
have their compiled pieces: the law's compiled tick (:class:`nhmf.accel.FastTick` on the
recursion path, or the PD baseline's), the generated kinematics of its constraints
(:func:`nhmf.fused.build_plant`'s ``kin``: R(q), B(q)) and nhmf's model D(q) by the
recursion of ``csrc/tree.c`` (checked against ``model.D`` on seeded random states before
use).  Its C (``csrc/mjloop.c``) reads the state from the bindings' own ``mjData``, ticks,
maps F to wheel torques, clips them, steps MuJoCo, measures λ from the contacts and
writes the record rows; with an arm (:mod:`nhmf.arm`, p = 2 + n_a) it reads q_a, q̇_a at
the arm joints' ``qpos`` / ``qvel`` addresses, ticks with the arm's desired rows
(:func:`nhmf.accel.arm_rows`) and drives the arm's motors after the wheels' (a law with
joint-friction columns is declined: they are in nhmf's own loop only) — the per-step loop of :mod:`nhmf.plants.mujoco.loop`, in the same
order, without Python per step: Python runs between blocks (progress reports, the
desired samples of :class:`nhmf.sampling.StepSamples`).

MuJoCo is reached through what its wheel ships: the headers (``mujoco/include``) for
the layout of ``mjModel`` / ``mjData`` (compiled against; the module is cached by the
headers' digest) and the addresses of ``mj_step``, ``mj_contactForce`` and
``mju_quat2Mat`` in the ``libmujoco`` the bindings loaded (nothing is linked; the
version of the headers, of that library and of the bindings must agree).  A MuJoCo
without them falls back to the Python loop with one
:class:`~nhmf.errors.PerformanceWarning`, results unchanged; so does a C compiler that
fails.  A step the C cannot take (a non-finite value, the chart's edge, a singular RᵀB)
is left to the Python loop from that step on.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import warnings
import weakref
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import PerformanceWarning, SimulationDivergedError
from .settings import _import_mujoco

#: the MuJoCo functions the C loop calls
ENTRY_POINTS = ("mj_step", "mj_contactForce", "mju_quat2Mat")
#: the headers it is compiled against
HEADERS = ("mujoco.h", "mjdata.h", "mjmodel.h", "mjtype.h")
#: MujocoPlant's constraint rows at θ = 0 (lateral, then each wheel's rolling row) in
#: q = (x, y, θ, φ₁, φ₂): the shape the C reads
J0_SHAPE = (3, 5)
#: the columns of the MuJoCo side's record (see ``csrc/mjloop.c``): slip (3), normal force,
#: wheel contacts
MREC_WIDTH = 5


@dataclass(frozen=True)
class _Library:
    include: str
    digest: str
    pointers: tuple[int, ...]
    version: int


def _warn(reason: str) -> None:
    # attributed to this line: the default filter shows each reason once per process
    warnings.warn(
        f"nhmf's MuJoCo loop cannot run in C ({reason}); it steps MuJoCo from Python "
        "(the same results to round-off, 20-50x slower)",
        PerformanceWarning,
        stacklevel=1,
    )


@cache
def _library(mj: Any) -> _Library | str:
    """MuJoCo's headers and entry points, or why they are not there."""
    pkg = Path(mj.__file__).resolve().parent
    inc = pkg / "include"
    heads = [inc / "mujoco" / h for h in HEADERS]
    missing = [h.name for h in heads if not h.is_file()]
    if missing:
        return f"this MuJoCo ships no headers {', '.join(missing)} in {inc}"
    libs = sorted(pkg.glob("libmujoco.so*")) + sorted(pkg.glob("libmujoco.*dylib"))
    if not libs:
        return f"no libmujoco in {pkg}"
    mode = getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_LAZY", 1)
    lib = None
    for path in libs:  # the library the bindings loaded (RTLD_NOLOAD: no second copy)
        try:
            lib = ctypes.CDLL(str(path), mode=mode)
            break
        except OSError:
            continue
    if lib is None:
        return f"the bindings' libmujoco is not loaded from {pkg}"
    try:
        pointers = tuple(
            int(ctypes.cast(getattr(lib, n), ctypes.c_void_p).value or 0) for n in ENTRY_POINTS
        )
        lib.mj_version.restype = ctypes.c_int
        version = int(lib.mj_version())
    except AttributeError as exc:
        return f"libmujoco lacks an entry point ({exc})"
    if not all(pointers):
        return "libmujoco gave a null entry point"
    if version != int(mj.mj_version()):
        return f"libmujoco {version} is not the bindings' {mj.mj_version()}"
    digest = hashlib.sha256(b"".join(h.read_bytes() for h in heads)).hexdigest()
    return _Library(str(inc), f"{mj.__version__} sha256 {digest[:20]}", pointers, version)


#: the generated plant step of each constraints object (fused.build_plant digests its
#: sources on every call: ~10 ms, a fifth of a simulated second here)
_PLANTS: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


#: nhmf's model's tree description and parameters for D(q) (checked once per model)
_TREES: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()
#: the loaded modules by (fused tick, fused plant, headers), with the two objects held
_MODULES: dict[tuple[int, int, str], tuple[Any, Any, Any]] = {}


def _fused_plant(cons: Any) -> Any:
    from ... import fused

    try:
        return _PLANTS[cons]
    except (KeyError, TypeError):
        pass
    fplant = fused.build_plant(cons)
    try:
        _PLANTS[cons] = fplant
    except TypeError:  # not weakly referenceable: not cached
        pass
    return fplant


def _law_tick(controller: Any) -> tuple[Any, bool] | None:
    """(the law's :class:`~nhmf.accel.FastTick`, PD mode) for the loop in C, or None: the
    conditions of :func:`nhmf.accel.loop_tick`, and no joint friction in the law (its
    columns are in nhmf's own loop, ``loop.c``'s NFRIC, not in this one).  A base with an
    arm's tick is ``loop_only`` (its desired arm motion comes in the loop's rows): taken
    when it has no friction columns."""
    got = law_tick_or_why(controller)
    return got if not isinstance(got, str) else None


def law_tick_or_why(controller: Any) -> tuple[Any, bool] | str:
    """:func:`_law_tick`'s tick, or why there is none (a phrase for ``meta["arm"]["loop"]``)."""
    from ... import accel

    got = accel.loop_tick(controller)
    if got is None:
        return "the law has no compiled tick on the recursion path"
    fast = got[0]
    if getattr(fast, "n_friction", 0) or (fast.loop_only and not getattr(fast, "n_arm", 0)):
        return "the law models joint friction (its columns are in nhmf's own compiled loop only)"
    return got


def _model_tree(model: Any, dh: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(tree description, parameters) of nhmf's ``model`` for D(q) by the recursion, when
    it agrees with ``model.D`` on three seeded random states to 1e-9 relative."""
    from ... import native
    from ...model import _FIRST_BODY_JOINT

    pm, beta = getattr(model, "model", None), getattr(model, "beta", None)
    if pm is None or beta is None or not callable(getattr(model, "D", None)):
        return None
    mdl = native.tree(pm, _FIRST_BODY_JOINT)
    if mdl is None:
        return None
    theta = np.ascontiguousarray(beta, dtype=float)
    n = int(model.n)
    rng = np.random.default_rng(20030)
    out = np.empty(n * n + n)
    for _ in range(3):
        q, qd = rng.normal(size=(2, n))
        if dh(q, qd, mdl, theta, out) != 0:
            return None
        D = np.asarray(model.D(q), dtype=float)
        if not np.abs(out[: n * n] - D.ravel()).max() <= 1e-9 * (1.0 + np.abs(D).max()):
            return None
    mdl.flags.writeable = False
    theta.flags.writeable = False
    return mdl, theta


class CompiledLoop:
    """Blocks of MuJoCo closed-loop steps in C (module docstring; layouts: ``csrc/mjloop.c``).

    :meth:`run` advances the state ``(η, θ, β̂)`` and MuJoCo's ``mjData`` through steps
    k0 … k0 + len(rows) − 1 and writes their record rows: ``rec`` in the layout of
    :func:`nhmf.accel.record_widths` (q_d left to :meth:`fill_q_d`), ``mrec`` the slip,
    normal force and wheel contacts.
    """

    def __init__(
        self, module: Any, *, N: int, n: int, m: int, n_beta: int, args: tuple, n_arm: int = 0
    ) -> None:
        from ...accel import record_widths

        self._run = module.mjrun
        self.N, self.n, self.m, self.n_beta = N, n, m, n_beta
        self.n_arm = n_arm
        """The arm's joints (:mod:`nhmf.arm`; 0: none): τ has 2 + n_arm entries, u and z
        too, and each desired row goes on with the arm's q_a,d, q̇_a,d, q̈_a,d."""
        self.widths = record_widths(N, n, m, 2 + n_arm, n_beta, 2 + n_arm)
        self.width = sum(self.widths)
        self._args = args
        self._cond: tuple[np.ndarray, ...] | None = None

    def sample(self, sched: Any, mask: np.ndarray, draws: Any, steps: int) -> None:
        """Run the loop conditions (:mod:`nhmf.conditions`: the tick every ``sched.every``
        steps on the measured state, the ring of commands in flight, ``draws``' noise and
        disturbance rows 0 … ``steps``) from step 0 on (layouts: ``csrc/mjloop.c``)."""
        N, m = self.N, self.m
        o_cap = 8192 + 2 * int(np.asarray(self._args[1]).size)  # ≥ the tick's outputs
        on = [x is not None for x in (draws.state, draws.disturbance, draws.force)]
        splan = np.array(
            [
                sched.every, sched.delay, sched.slots, sched.tick_size, sched.filter_gain,
                sched.period, o_cap, *on, *np.asarray(mask, dtype=float),
            ],
            dtype=float,
        )  # fmt: skip
        sstate = np.zeros(1 + 2 * N + (2 + self.n_arm) * sched.slots + o_cap)
        rows = []
        for x, width in zip(
            (draws.state, draws.disturbance, draws.force), (2 * N, N, m), strict=True
        ):
            if x is None:
                rows.append(np.zeros(1))
            else:
                arr = np.ascontiguousarray(x, dtype=float)
                if arr.shape != (steps + 1, width):  # pragma: no cover - drawn for this loop
                    raise ValueError(f"loop-condition draws of shape {arr.shape}")
                rows.append(arr.ravel())
        self._cond = (splan, sstate, *rows)

    def run(
        self,
        state: np.ndarray,
        rows: np.ndarray,
        rec: np.ndarray,
        mrec: np.ndarray,
        k0: int,
        last: int,
    ) -> int:
        """Steps k0 … into ``rec[k]``, ``mrec[k]``; the number done.  Raises
        :class:`~nhmf.errors.SimulationDivergedError` where the Python loop does (MuJoCo's
        BADQACC warning)."""
        done, status, t = self._run(
            state, rows, rec, mrec, k0, len(rows), last, *self._args, self._cond
        )
        if done < 0:  # pragma: no cover - the arguments are built here
            raise RuntimeError("nhmf.native's MuJoCo loop rejected its arguments")
        if status == 1:
            raise SimulationDivergedError(
                t,
                {"t": t},
                "MuJoCo's accelerations became non-finite or huge (its BADQACC warning)",
            )
        return int(done)

    def fill_q_d(
        self, rec: np.ndarray, q_d: np.ndarray | None, i0: int, k0: int, count: int
    ) -> None:
        """q_d of record rows k0 … k0 + count − 1 from the block's ``q_d`` (rows i0 …),
        padded as :func:`nhmf.simulate.desired_q` pads it (the actual cyclic coordinates)."""
        if count <= 0:
            return
        N = self.N
        target = rec[k0 : k0 + count, N : 2 * N]
        if q_d is None:
            target[:] = np.nan
            return
        w = min(q_d.shape[1], N)
        target[:, :w] = q_d[i0 : i0 + count, :w]
        target[:, w:] = rec[k0 : k0 + count, w:N]

    def columns(self, rec: np.ndarray) -> list[np.ndarray]:
        """The record's arrays, in the order of :func:`nhmf.accel.record_widths`."""
        from ... import accel

        return accel.record_columns(self.widths, rec)


def compiled_loop(
    plant: Any, controller: Any, model: Any, *, dt: float, sub: int, limits: np.ndarray | None
) -> CompiledLoop | None:
    """The C loop of ``controller`` on MuJoCo ``plant`` (see the module docstring), or
    None: then the loop steps in Python (with one :class:`~nhmf.errors.PerformanceWarning`
    when MuJoCo's headers or entry points, or the compiler, are what is missing)."""
    from ... import native
    from ...accel import record_widths

    if not native.enabled():
        return None
    law = _law_tick(controller)
    if law is None:
        return None
    fast, pdmode = law
    cons = controller.constraints
    lay = plant.layout()
    J0 = np.ascontiguousarray(lay.J0, dtype=float)
    na = int(getattr(plant, "n_arm", 0))
    if (
        plant.n_wheels != 2
        or cons.r != 2 + na
        or int(getattr(cons, "n_arm", 0)) != na
        or fast.n_arm != na
        or J0.shape != J0_SHAPE
        or cons.m != plant.constraints_m_used
    ):
        return None
    fplant = _fused_plant(cons)
    if fplant is None or fplant.r != 2 + na or fplant.N != cons.n or fplant.m != cons.m:
        return None
    lib = _library(_import_mujoco())
    if isinstance(lib, str):
        _warn(lib)
        return None
    key = (id(fast.fused), id(fplant), lib.digest)
    got = _MODULES.get(key)
    if got is None:  # (the held objects keep their ids from being reused)
        module, why = native.load_mujoco_loop(fast.fused, fplant, lib.include, lib.digest)
        if module is None:
            _warn(why)
            return None
        if len(_MODULES) >= 32:
            _MODULES.clear()
        _MODULES[key] = got = (fast.fused, fplant, module)
    module = got[2]
    if int(module.mjversion()) != lib.version:
        _warn(f"headers of MuJoCo {module.mjversion()}, library {lib.version}")
        return None
    try:
        vt = _TREES[model]
    except (KeyError, TypeError):
        vt = _model_tree(model, module.dh)
        try:
            _TREES[model] = vt
        except TypeError:
            pass
    if vt is None:
        return None
    vmdl, vtheta = vt
    m = plant.model
    N, n = cons.n, fast.n_chain
    adaptive = fast.adaptive and not pdmode
    l = controller.n_params if adaptive else 0
    lower, upper = np.full(l, -np.inf), np.full(l, np.inf)
    a = controller.adaptation
    if adaptive and a is not None:
        if a.lower is not None:
            lower = np.asarray(a.lower, dtype=float).ravel()
        if a.upper is not None:
            upper = np.asarray(a.upper, dtype=float).ravel()
    if lower.size != l or upper.size != l:
        return None
    coords = [plant.wheel_joints.index(w) for w in plant.wheel_coordinates]
    if len(coords) != N - 3 - na or (na and plant.arm_start != 3 + len(coords)):
        return None
    arm_adr = [*plant._arm_qadr, *plant._arm_dadr] if na else []
    geom_wheel = np.array(lay.geom_wheel, dtype=float)
    width = sum(record_widths(N, n, cons.m, 2 + na, l, 2 + na))
    head = [
        dt, sub, adaptive, l, width, lay.free_base, lay.elliptic, cons.m,
        plant.lateral_sign, pdmode, m.ngeom, lay.ground_geom, len(coords), limits is not None,
        m.nu, na,
    ]  # fmt: skip
    tau_max = np.full(2 + na, np.inf) if limits is None else np.asarray(limits, dtype=float)
    if tau_max.shape != (2 + na,):
        return None
    plan = np.concatenate(
        [
            np.array(head, dtype=float),
            J0.ravel(),
            tau_max,
            lower,
            upper,
            np.array([*lay.qpos_wheels, *lay.qvel_wheels, *coords], dtype=float),
            geom_wheel,
            np.array(arm_adr, dtype=float),
        ]
    )
    pointers = (int(m._address), int(plant.data._address), *lib.pointers)
    args = (
        fast.gains_arr,
        fast.pd_gains if pdmode else fast.pp_tree,
        vmdl if pdmode else fast.tree,
        vmdl,
        vtheta,
        plan,
        pointers,
    )
    if not all(math.isfinite(float(x)) for x in head):
        return None
    return CompiledLoop(module, N=N, n=n, m=cons.m, n_beta=l, args=args, n_arm=na)
