r"""One generated scalar function for the chained-form part of a control tick.

For constraints and a chained form that describe themselves symbolically (their
``symbolic(q)`` hooks: R(q); Ψ(q) with Ω₁(q) or M(q) = Ω₁⁻¹, and the chart), this module
writes Python source that evaluates, from the scalars of (q, q̇, y_d, u_d1^{[·]}, u_d2,
u̇_d2, η) and the gains,

- Ψ, R, Ṙ, Ω₁, Ω̇₁ (sympy, common-subexpression eliminated), v = (RᵀR)⁻¹Rᵀq̇,
  u = Ω₁⁻¹ v, R₂ = RΩ₁ and Ṙ₂ = ṘΩ₁ + RΩ̇₁;
- the embedded control law of :mod:`nhmf.backstepping` (its generated source, inlined):
  e, s, z, ż, Λ, η̇, V₁;
- what the tick needs next: R₂ũ (ũ = u − z), −k_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ and the velocity
  and acceleration arguments of the two regressor passes of
  :meth:`nhmf.model.PlanarBaseModel._phi` for v_r = R₂z, a_r = R₂ż + Ṙ₂z,

and returns them as one flat tuple (layout: :class:`Layout`).  The source is cached on
disk next to the backstepping laws (key: this module, the law's source and the
expressions).  The controller's reference path (``RobustMotionForceController.
_tick_reference``) computes the same quantities with the objects' numeric methods.
"""

from __future__ import annotations

import functools
import hashlib
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._files import source_digest as _digest
from .backstepping import cached_source, law_c, law_source
from .codegen import CFunction, Function, c_functions, module_tail
from .model import PHI_ASCALE, PHI_VSCALE


@dataclass(frozen=True)
class Layout:
    """Where each output of the generated function sits in its flat tuple (slices)."""

    N: int
    """Number of world coordinates (rows of R)."""
    n: int
    """Chain length."""
    n_chart: int
    p: int = 2
    """Inputs of the law (columns of R₂): 2, plus a mobile manipulator's n_a arm joints."""

    def _offsets(self) -> dict[str, tuple[int, int]]:
        p = self.p
        sizes = [
            ("y", self.n),
            ("e", self.n),
            ("s", self.n),
            ("u", p),
            ("z", p),
            ("z_dot", p),
            ("Lambda", p),
            ("eta_dot", 1),
            ("V1", 1),
            ("R2", p * self.N),
            ("chart", self.n_chart),
            ("r2ut", self.N),
            ("frest", self.N),
            ("w1", self.N),
            ("a1", self.N),
            ("w2", self.N),
        ]
        out, i = {}, 0
        for name, size in sizes:
            out[name] = (i, i + size)
            i += size
        return out

    def slice(self, name: str) -> slice:
        """The slice of output ``name``."""
        a, b = self._offsets()[name]
        return slice(a, b)

    def index(self, name: str) -> int:
        """The index of the scalar output ``name``."""
        return self._offsets()[name][0]


@dataclass(frozen=True)
class FusedTick:
    """The compiled function and its :class:`Layout`.

    ``fn(q_1..q_N, qdot_1..qdot_N, yd_1..yd_n, ud1^{[0..n-1]}, ud2, ud2dot, eta, k0,
    k_1..k_n, k_e)`` → tuple; with an arm of n_a joints (``layout.p = 2 + n_a``) the
    arguments go on with ``k_a, q_a,d (n_a), q̇_a,d (n_a), q̈_a,d (n_a)``.
    """

    fn: Callable[..., tuple[float, ...]]
    layout: Layout
    source: str
    c_functions: dict[str, CFunction] = field(default_factory=dict)
    """The C99 printing of ``fn`` (``"tick"``) and of the law it calls (``"law"``)."""


#: kinematics larger than this (sympy operation count of Ψ and Ω₁ or M) keep the numeric
#: path: their generated code would take long to derive.  The tractor with 3 trailers
#: (20 210) is inside: deriving its tick takes ~3 s of CPU once (Ω̇₁ through Ω₁'s common
#: subexpressions: 16 s as whole expressions), 78 kB of Python and 83 kB of C (~4 s to
#: compile), its closed loop 130 kB of C (~4 s); cached afterwards
MAX_KINEMATICS_OPS = 25_000


def describes_itself(obj: Any, methods: tuple[str, ...]) -> bool:
    """True when ``obj``'s ``symbolic()`` comes from a class at least as derived as every
    class defining ``methods``: a subclass that overrides R, Ψ, … but inherits its
    parent's ``symbolic()`` would otherwise get the parent's kinematics."""
    mro = type(obj).__mro__

    def owner(name: str) -> type | None:
        return next((k for k in mro if name in vars(k)), None)

    hook = owner("symbolic")
    if hook is None:
        return False
    return all((k := owner(m)) is None or issubclass(hook, k) for m in methods)


def _constraints_describe_themselves(constraints: Any) -> bool:
    """:func:`describes_itself` for constraints, and for the base's constraints that a
    base with an arm is built on (:class:`nhmf.arm.ArmConstraints`' ``base``)."""
    methods = ("R", "J", "Rdot", "velocities")
    inner = getattr(constraints, "base", None)
    if inner is not None and not describes_itself(inner, methods):
        return False
    return describes_itself(constraints, methods)


#: the cached source of kinematics without generated code (too large, or no hooks)
_NO_CODE = "# nhmf.fused: these kinematics keep the numeric path\nNO_CODE = True\n"


def _plain(x: Any) -> str | None:
    """A stable text of ``x``'s value (numbers, strings, arrays, tuples, dataclasses and
    plain objects of these), or None for anything else (a function, a sympy object)."""
    import dataclasses

    import numpy as np

    if x is None or isinstance(x, (bool, int, float, str)):
        return repr(x)
    if isinstance(x, np.ndarray):
        return f"nd{x.dtype}{x.shape}:{np.ascontiguousarray(x).tobytes().hex()}"
    if isinstance(x, (tuple, list)):
        parts = [_plain(v) for v in x]
        return None if None in parts else "(" + ",".join(p for p in parts if p) + ")"
    if callable(x) or not (dataclasses.is_dataclass(x) or hasattr(x, "__dict__")):
        return None  # functions, classes, modules: no value to print
    items = vars(x) if hasattr(x, "__dict__") else {}
    if dataclasses.is_dataclass(x):
        items = {f.name: getattr(x, f.name) for f in dataclasses.fields(x)}
    texts = {k: _plain(v) for k, v in sorted(items.items())}
    if None in texts.values():
        return None
    code = []
    for cls in type(x).__mro__:  # the code of every class it is made of
        mod = sys.modules.get(cls.__module__)
        path = getattr(mod, "__file__", None)
        if cls.__module__ != "builtins" and path and not path.endswith(".so"):
            code.append(_digest(path))
    return f"{type(x).__module__}.{type(x).__qualname__}[{','.join(code)}]{texts}"


#: the modules whose code the generated functions are printed from (the cache keys)
_SOURCES = ("fused.py", "codegen.py", "controller.py", "baselines.py", "conditions.py")


def _prime_digests() -> None:
    """Read the digests of the loaded nhmf modules now (at import, nearest their loading)."""
    for name, mod in list(sys.modules.items()):
        path = getattr(mod, "__file__", None)
        if name.startswith("nhmf") and path and path.endswith(".py"):
            _digest(path)
    here = Path(__file__)
    for f in _SOURCES:
        if here.with_name(f).is_file():
            _digest(str(here.with_name(f)))


def _fingerprint(*objs: Any) -> str | None:
    """A digest of the objects' classes (their modules' code) and values, with this
    module's, :mod:`nhmf.codegen`'s and sympy's versions: the cache key of code generated
    from them, found without deriving (or importing sympy) when every value is plain."""
    from importlib.metadata import version

    texts = [_plain(o) for o in objs]
    if None in texts:
        return None
    here = Path(__file__)
    parts = [_digest(str(here.with_name(f))).encode() for f in _SOURCES]
    parts += [version("sympy").encode(), *(t.encode() for t in texts if t)]
    return hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]


def expressions(constraints: Any, chained: Any) -> dict[str, Any] | None:
    """The symbolic kinematics of (constraints, chained), or None.

    None when either has no ``symbolic()`` description, or when Ψ and Ω₁ (or M) exceed
    :data:`MAX_KINEMATICS_OPS` operations.
    """
    import sympy as sp

    N, n = int(constraints.n), int(chained.n)
    q = sp.symbols(f"Q_0:{N}", real=True)
    if not (
        _constraints_describe_themselves(constraints)
        and describes_itself(chained, ("psi", "omega1", "omega1_dot", "check_chart"))
    ):
        return None
    cs = getattr(constraints, "symbolic", None)
    ch = getattr(chained, "symbolic", None)
    kc = cs(q) if cs is not None else None
    kk = ch(q) if ch is not None else None
    if kc is None or kk is None:
        return None
    R = sp.Matrix(kc["R"])
    if R.shape != (N, int(constraints.p)) or len(kk["psi"]) != n:
        return None
    arm = kc.get("arm")
    if (arm is None) != (R.shape[1] == 2) or (arm is not None and not _arm_block(R, arm)):
        return None
    om = kk["Omega1"] if "Omega1" in kk else kk["M"]
    size = sp.count_ops(sp.Matrix(om)) + sum(sp.count_ops(e) for e in kk["psi"])
    if size > MAX_KINEMATICS_OPS:
        return None
    return {"q": q, "R": R, **kk, **({} if arm is None else {"arm": tuple(arm)})}


def _arm_block(R: Any, arm: tuple[int, int]) -> bool:
    """True when R = [[R_b, 0], [0, I]] with R_b of the first n_b rows and 2 columns
    (structural zeros and ones): then v = (RᵀR)⁻¹Rᵀq̇ = (v_b, q̇_a) with v_b the base's
    own, what :func:`generate_source` prints for the arm's columns."""
    import sympy as sp

    nb, na = (int(x) for x in arm)
    N, p = R.shape
    if nb + na != N or p != 2 + na:
        return False
    return (
        R[nb:, :2] == sp.zeros(na, 2)
        and R[:nb, 2:] == sp.zeros(nb, na)
        and R[nb:, 2:] == sp.eye(na)
    )


def _key(N: int, n: int, ex: dict[str, Any], law_src: str) -> str:
    import sympy as sp

    from .model import PHI_W1, PHI_W2

    consts = repr((PHI_VSCALE, PHI_ASCALE, PHI_W1, PHI_W2)).encode()  # baked into the code
    here = Path(__file__)
    parts = [_digest(str(here.with_name(f))).encode() for f in _SOURCES]
    parts.append(law_src.encode())
    parts += [sp.__version__.encode(), consts]
    for name in ("R", "psi", "Omega1", "M", "chart"):
        if name in ex:
            parts.append(f"{name}:{sp.srepr(ex[name])}".encode())
    digest = hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]
    return f"fused_N{N}_n{n}_{digest}.py"


def _simplify_small(e: Any) -> Any:
    """trigsimp for small expressions (RᵀR of a rotation is 1), else as is."""
    import sympy as sp

    return sp.trigsimp(e) if sp.count_ops(e) <= 40 else e


#: Ω₁ (or M) larger than this (sympy operations) is differentiated through its common
#: subexpressions (:func:`_rate_through_cse`) rather than as whole expressions
_DIFF_WHOLE_OPS = 5000


def _rate_through_cse(fn: Any, Om: Any, q: Any, qd: Any) -> tuple[Any, Any]:
    """(Ω₁, Ω̇₁ = Σ_j ∂Ω₁/∂q_j q̇_j) in terms of Ω₁'s common subexpressions s_k = e_k
    and their rates ṡ_k = Σ_j ∂e_k/∂q_j q̇_j + Σ_i ∂e_k/∂s_i ṡ_i, which are assigned
    in ``fn`` first (the chain rule on the small pieces, not on the whole expressions)."""
    import sympy as sp

    repl, reduced = sp.cse(list(Om), symbols=sp.numbered_symbols("_om"))
    rates: dict[Any, Any] = {}

    def rate(e: Any) -> Any:
        d = sum((e.diff(x) * xd for x, xd in zip(q, qd, strict=True)), sp.Integer(0))
        return d + sum((e.diff(s) * rates[s] for s in e.free_symbols if s in rates), sp.Integer(0))

    for sym, e in repl:
        fn.assign(str(sym), e)
        d = rate(e)
        if d != 0:
            rates[sym] = sp.Symbol(f"_d{sym}")
            fn.assign(str(rates[sym]), d)
    Om_r = sp.Matrix(2, 2, reduced)
    return Om_r, Om_r.applyfunc(rate)


def generate_source(N: int, n: int, ex: dict[str, Any], law_src: str) -> str:
    """Python source of ``tick(...)`` (see :class:`FusedTick`) from :func:`expressions`,
    with its C99 printing and the law's (:func:`nhmf.backstepping.law_c`) as
    ``C_FUNCTIONS``.

    Four straight-line blocks, each common-subexpression eliminated by sympy, with
    structural zeros and ones of R, Ω₁ folded away: (A) the kinematics Ψ, R, Ṙ, Ω₁, Ω̇₁
    and the chart; (B) v, u; (C) the inlined embedded control law; (D) R₂, Ṙ₂ and the
    regressor arguments.
    """
    import sympy as sp

    q = ex["q"]
    qd = sp.symbols(f"QD_0:{N}", real=True)
    R = ex["R"][:, :2]  # the base's columns (a mobile manipulator's arm: see (E))
    arm = ex.get("arm")
    na = 0 if arm is None else int(arm[1])
    Rd = sp.zeros(N, 2)
    for j in range(N):
        Rd += R.diff(q[j]) * qd[j]
    kind = "Omega1" if "Omega1" in ex else "M"
    Om = sp.Matrix(ex[kind])
    chart = list(ex.get("chart", []))

    args = [
        *(str(s) for s in q),
        *(str(s) for s in qd),
        *(f"yd{i + 1}" for i in range(n)),
        *(f"U{i}" for i in range(n)),
        "ud2",
        "ud2dot",
        "eta",
        "k0",
        *(f"k{i + 1}" for i in range(n)),
        "ke",
    ]
    if na:  # the arm's gain and desired motion (the tick's last arguments)
        args += ["ka", *(f"{x}{j}" for x in ("qad", "qadd", "qaddd") for j in range(na))]
    fn = Function("tick", args)
    if sp.count_ops(Om) <= _DIFF_WHOLE_OPS:
        Omd = sp.zeros(2, 2)
        for j in range(N):
            Omd += Om.diff(q[j]) * qd[j]
    else:  # large kinematics: Ω̇₁ through Ω₁'s common subexpressions (forward mode)
        Om, Omd = _rate_through_cse(fn, Om, q, qd)

    # (A) kinematics
    named: list[tuple[str, Any]] = [(f"y{i + 1}", ex["psi"][i]) for i in range(n)]
    named += [(f"_R{i}_{c}", R[i, c]) for i in range(N) for c in range(2)]
    named += [(f"_Rd{i}_{c}", Rd[i, c]) for i in range(N) for c in range(2)]
    named += [(f"_O{a}{b}", Om[a, b]) for a in range(2) for b in range(2)]
    named += [(f"_Od{a}{b}", Omd[a, b]) for a in range(2) for b in range(2)]
    named += [(f"_chart{i}", c) for i, c in enumerate(chart)]
    A = fn.assign_cse(named, "_a")
    Rs = sp.Matrix(N, 2, lambda i, c: A[f"_R{i}_{c}"])
    Rds = sp.Matrix(N, 2, lambda i, c: A[f"_Rd{i}_{c}"])
    Os = sp.Matrix(2, 2, lambda a, b: A[f"_O{a}{b}"])
    Ods = sp.Matrix(2, 2, lambda a, b: A[f"_Od{a}{b}"])
    for i in range(n):  # y_i may have folded to a constant
        if not isinstance(A[f"y{i + 1}"], sp.Symbol):
            fn.assign(f"y{i + 1}", A[f"y{i + 1}"])
    # (B) v = (RᵀR)⁻¹ Rᵀ q̇ (least squares, as NonholonomicConstraints.velocities), u
    G = (R.T * R).applyfunc(_simplify_small)  # simplified in q, then in block-A symbols
    Gs = Rs.T * Rs
    for a in range(2):
        for b in range(2):
            if G[a, b].is_Number:  # e.g. sin²θ + cos²θ = 1 for the trolley
                Gs[a, b] = G[a, b]
    vv = Gs.inv() * (Rs.T * sp.Matrix(qd))
    if kind == "M":
        uu = Os * vv
        Om_s = Os.inv()
        Omd_s = -Om_s * Ods * Om_s
    else:
        uu = Os.inv() * vv
        Om_s, Omd_s = Os, Ods
    B = fn.assign_cse([("u1", uu[0]), ("u2", uu[1])], "_b")
    for nm in ("u1", "u2"):
        if not isinstance(B[nm], sp.Symbol):
            fn.assign(nm, B[nm])
    for i in range(n):
        fn.assign(f"e{i + 1}", sp.Symbol(f"y{i + 1}") - sp.Symbol(f"yd{i + 1}"))
    # (C) the embedded control law of nhmf.backstepping: its Python body inlined, its C
    # function called (the same derivation, printed twice)
    law_lines = law_src.splitlines()
    body = [ln for ln in law_lines if ln.startswith("    ")]
    head = next((ln for ln in law_lines if ln.startswith("def law(")), "")
    if not body or not body[-1].startswith("    return (") or not head:
        raise RuntimeError("unexpected backstepping source layout")  # pragma: no cover
    law_args = [a.strip() for a in head[len("def law(") : head.rindex(")")].split(",")]
    outs = [f"_s{i}" for i in range(n)] + ["z1", "z2", "zd1", "zd2", "_L1", "_L2"]
    outs += ["_etad", "_V1"]
    fn.python_only(
        [
            *body[:-1],
            "    _law = " + body[-1][len("    return ") :],
            f"    {', '.join(outs)}, = _law",
        ]
    )
    fn.c_only(
        [
            f"    const double _law_in[{len(law_args)}] = {{{', '.join(law_args)}}};",
            f"    double _law_out[{len(outs)}];",
            "    k_law(_law_in, _law_out);",
            *(f"    const double {o} = _law_out[{j}];" for j, o in enumerate(outs)),
        ]
    )
    # (D) R₂, Ṙ₂, R₂ũ, −k_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ and the regressor arguments
    z1, z2, zd1, zd2, L1, L2, u1, u2, ke = sp.symbols("z1 z2 zd1 zd2 _L1 _L2 u1 u2 ke")
    R2 = Rs * Om_s
    R2d = Rds * Om_s + Rs * Omd_s
    zv, zdv = sp.Matrix([z1, z2]), sp.Matrix([zd1, zd2])
    vr = R2 * zv
    ar = R2 * zdv + R2d * zv
    ru = R2 * sp.Matrix([u1 - z1, u2 - z2])
    H = R2.T * R2
    Hd = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
    xs = sp.Matrix([H[1, 1] * L1 - H[0, 1] * L2, H[0, 0] * L2 - H[1, 0] * L1]) / Hd
    lt = R2 * xs
    vs, asc = sp.Float(PHI_VSCALE, 17), sp.Float(PHI_ASCALE, 17)
    named = [(f"_S{i}_{c}", R2[i, c]) for i in range(N) for c in range(2)]
    named += [(f"_ru{i}", ru[i]) for i in range(N)]
    named += [(f"_fr{i}", -ke * ru[i] - lt[i]) for i in range(N)]
    named += [(f"_w1_{i}", (qd[i] + vr[i]) * vs) for i in range(N)]
    named += [(f"_a1_{i}", ar[i] * asc) for i in range(N)]
    named += [(f"_w2_{i}", qd[i] - vr[i]) for i in range(N)]
    D = fn.assign_cse(named, "_d")

    names = [f"y{i + 1}" for i in range(n)] + [f"e{i + 1}" for i in range(n)] + outs[:n]
    names += ["u1", "u2", "z1", "z2", "zd1", "zd2", "_L1", "_L2", "_etad", "_V1"]
    ret: list[Any] = [sp.Symbol(x) for x in names]
    if not na:
        ret += [D[f"_S{i}_{c}"] for i in range(N) for c in range(2)]
        ret += [A[f"_chart{i}"] for i in range(len(chart))]
        for part in ("_ru", "_fr", "_w1_", "_a1_", "_w2_"):
            ret += [D[f"{part}{i}"] for i in range(N)]
    else:
        ret = _arm_outputs(fn, ex, N, n, na, qd, D, A, chart, names, outs)
    fn.returns(ret)
    top = f"# generated by nhmf.fused for N = {N}, n = {n}; do not edit\n"
    top += f"N_CHART = {len(chart)}\n"
    top += f"P_INPUTS = {2 + na}\n" if na else ""
    top += "\n\n"
    return top + fn.python() + module_tail([law_c(n), fn.c(), *force_functions(N, 2 + na)])


def _arm_outputs(
    fn: Any, ex: dict[str, Any], N: int, n: int, na: int, qd: Any, D: dict[str, Any],
    A: dict[str, Any], chart: list[Any], names: list[str], outs: list[str],
) -> list[Any]:  # fmt: skip
    r"""(E) a mobile manipulator's tick (:mod:`nhmf.arm`): the outputs of
    :func:`generate_source` over p = 2 + n_a inputs, the base's from blocks (A)–(D) and the
    arm's added.  With R = [[R_b, 0], [0, I]] (:func:`_arm_block`): v_a = q̇_a, u_a = v_a,
    e_a = q_a − q_a,d, (z_a, ż_a, V_a) of :func:`nhmf.arm.arm_law`, Λ_a = e_a,
    R₂ = [[R_bΩ₁, 0], [0, I]], Ṙ₂ = [[Ṙ₂_b, 0], [0, 0]], so (R₂ᵀR₂)⁻¹ is block diagonal
    with an identity arm block, and

    .. math:: v_r = R_2z,\quad a_r = R_2\dot z + \dot R_2z,\quad R_2\tilde u,\quad
              -k_eR_2\tilde u - R_2(R_2^TR_2)^{-1}\Lambda

    are the base's plus the arm rows' z_a, ż_a, ũ_a, −k_e ũ_a − e_a."""
    import sympy as sp

    from .arm import arm_law

    nb = int(ex["arm"][0])
    q = ex["q"]
    qa, qa_dot = sp.Matrix(q[nb:]), sp.Matrix(qd[nb:])
    qad, qadd, qaddd = (sp.Matrix(sp.symbols(f"{x}0:{na}")) for x in ("qad", "qadd", "qaddd"))
    ka, ke = sp.symbols("ka ke")
    e_a = qa - qad
    z_a, zd_a, V_a = arm_law(e_a, qa_dot, qadd, qaddd, ka)
    named = [(f"_ea{j}", e_a[j]) for j in range(na)]
    named += [(f"_za{j}", z_a[j]) for j in range(na)]
    named += [(f"_zda{j}", zd_a[j]) for j in range(na)]
    named += [("_Va", V_a)]
    E = fn.assign_cse(named, "_e")
    ea = [E[f"_ea{j}"] for j in range(na)]
    za = [E[f"_za{j}"] for j in range(na)]
    zda = [E[f"_zda{j}"] for j in range(na)]
    sym = {x: sp.Symbol(x) for x in names}
    ret: list[Any] = [sym[x] for x in names[: 3 * n]]
    ret += [sym["u1"], sym["u2"], *qa_dot]  # u = (u_b, q̇_a)
    ret += [sym["z1"], sym["z2"], *za]
    ret += [sym["zd1"], sym["zd2"], *zda]
    ret += [sym["_L1"], sym["_L2"], *ea]  # Λ = (Λ_b, e_a)
    ret += [sym["_etad"], sym["_V1"] + E["_Va"]]  # V₁ of the base and the arm
    for i in range(N):  # R₂ row-major, N × (2 + n_a)
        row = [D[f"_S{i}_{c}"] for c in range(2)]
        row += [sp.Integer(1 if i == nb + j else 0) for j in range(na)]
        ret += row
    ret += [A[f"_chart{i}"] for i in range(len(chart))]
    ua = [qa_dot[j] - za[j] for j in range(na)]
    vs, asc = sp.Float(PHI_VSCALE, 17), sp.Float(PHI_ASCALE, 17)
    base = {
        part: [D[f"{part}{i}"] for i in range(N)] for part in ("_ru", "_fr", "_w1_", "_a1_", "_w2_")
    }
    for j in range(na):  # the arm's rows (the base's R₂ columns are zero there)
        i = nb + j
        if any(base[part][i] != 0 for part in ("_ru", "_fr", "_a1_")):
            raise RuntimeError("the base's columns reach an arm row")  # pragma: no cover
        base["_ru"][i] = ua[j]
        base["_fr"][i] = -ke * ua[j] - ea[j]
        base["_w1_"][i] = (qd[i] + za[j]) * vs
        base["_a1_"][i] = zda[j] * asc
        base["_w2_"][i] = qd[i] - za[j]
    for part in ("_ru", "_fr", "_w1_", "_a1_", "_w2_"):
        ret += base[part]
    return ret


def force_functions(N: int, p: int = 2) -> list[Any]:
    """The C of the forces after the kinematic loop, printed from their one Python
    source: ``k_phi(w, ‖w‖, ρ, ε)`` of :func:`nhmf.controller.robust_term` (eq. (16), one
    entry) and ``k_pd(R₂ (N×p), u, z, ż (p each), K_p (N×N), K_d (N×N))`` of
    :func:`nhmf.baselines.pd_force` (N entries)."""
    import sympy as sp

    from .baselines import pd_force
    from .controller import robust_term

    w, nw, rho, eps = sp.symbols("w nw rho eps")
    phi = Function("phi", ["w", "nw", "rho", "eps"])
    phi.returns([robust_term(w, nw, rho, eps)])
    R2 = sp.Matrix(N, p, lambda i, c: sp.Symbol(f"R2_{i}_{c}"))
    u, z, zd = (sp.Matrix(sp.symbols(f"{x}1:{p + 1}")) for x in ("u", "z", "zd"))
    Kp = sp.Matrix(N, N, lambda i, c: sp.Symbol(f"Kp_{i}_{c}"))
    Kd = sp.Matrix(N, N, lambda i, c: sp.Symbol(f"Kd_{i}_{c}"))
    args = [str(x) for M in (R2, u, z, zd, Kp, Kd) for x in M]  # row-major
    pd = Function("pd", args)
    pd.returns(list(pd_force(Kp, Kd, R2, u, z, zd)))
    return [phi.c(), pd.c()]


@functools.lru_cache(maxsize=64)
def _compile(src: str, N: int, n: int) -> FusedTick | None:
    namespace: dict[str, Any] = {}
    exec(compile(src, f"<nhmf fused N={N} n={n}>", "exec"), vars(math) | namespace, namespace)
    if namespace.get("NO_CODE"):
        return None
    n_chart = int(namespace["N_CHART"])
    return FusedTick(
        fn=namespace["tick"],
        layout=Layout(N=N, n=n, n_chart=n_chart, p=int(namespace.get("P_INPUTS", 2))),
        source=src,
        c_functions=c_functions(namespace),
    )


def build(constraints: Any, chained: Any) -> FusedTick | None:
    """The fused tick function of (constraints, chained), or None without symbolic hooks.

    Kinematics whose objects hold plain values (:func:`_fingerprint`) are looked up in the
    cache without sympy; the others are keyed by their symbolic expressions."""
    N, n = int(constraints.n), int(chained.n)
    law_src = law_source(n)
    fp = _fingerprint(constraints, chained)
    if fp is not None:
        key = hashlib.sha256(f"{fp}:{law_src}".encode()).hexdigest()[:16]

        def make() -> str:
            ex = expressions(constraints, chained)
            return _NO_CODE if ex is None else generate_source(N, n, ex, law_src)

        src = cached_source(f"fused_N{N}_n{n}_{key}.py", make)
    else:
        ex = expressions(constraints, chained)
        if ex is None:
            return None
        src = cached_source(
            _key(N, n, ex, law_src), functools.partial(generate_source, N, n, ex, law_src)
        )
    return _compile(src, N, n)


#: the plant's fused step is generated for at most this many coordinates / constraints
PLANT_MAX_N, PLANT_MAX_M = 12, 10


@dataclass(frozen=True)
class FusedPlant:
    """Generated scalar code of the simulator's constrained dynamics (force loop exact).

    ``kin(q_1..q_N, v_1, v_2)`` → (q̇ (N), R (N×2, row-major), Ṙv (N), J (m×N)[, B (N×r)]) and
    ``dyn(R, Ṙv, J, D (N×N), h (N), F_m (N), λ_d (m), K(I+K)⁻¹ (m×m), R₂ (N×2), u, z)``
    → (v̇ (2), F (N), λ (m), ½ (R₂ũ)ᵀ D (R₂ũ)); see :func:`generate_plant_source`.
    """

    kin: Callable[..., tuple[float, ...]]
    dyn: Callable[..., tuple[float, ...]]
    advance: Callable[..., tuple[float, ...]]
    """``advance(q (N), R (N×2), v (2), v̇ (2), h)`` → (q⁺ (N), v⁺ (2)), semi-implicit Euler."""
    N: int
    m: int
    source: str
    r: int = 0
    """Actuators of ``wdyn`` (0: no wheel-actuated step)."""
    c_functions: dict[str, CFunction] = field(default_factory=dict)
    """The C99 printing of kin, dyn, wdyn and advance (:mod:`nhmf.codegen`)."""
    wdyn: Callable[..., tuple[float, ...]] | None = None
    """``wdyn(R, Ṙv, J, D, h, F_m, B (N×r), τ_max (r), R₂, u, z)`` → (v̇ (2), τ (r), λ (m),
    ½ (R₂ũ)ᵀ D (R₂ũ)): the wheel-actuated step (see :func:`generate_plant_source`)."""
    p: int = 2
    """The velocities v (columns of R): 2, or 2 + n_a with a mobile manipulator's arm
    (then v, v̇, u, z have p entries and R, R₂ p columns wherever 2 is written above)."""


def generate_plant_source(N: int, m: int, q: tuple[Any, ...], R: Any, J: Any, B: Any = None) -> str:
    r"""Source of ``kin``, ``dyn``, ``advance`` (and, with B, ``wdyn``) of :class:`FusedPlant`
    (straight-line, CSE'd).

    ``dyn`` evaluates, with the constant zeros of R and J folded away,

    .. math::

        R^T D R\,\dot v = R^T (F_m - h - D\dot R v), \quad
        \lambda_{free} = (J J^T)^{-1} J (D\ddot q + h - F_m), \quad
        \lambda_c = \lambda_d - K(I+K)^{-1}\lambda_{free},\\
        F = F_m - J^T\lambda_c, \quad \lambda = \lambda_{free} + \lambda_c ,

    exactly the algebra of :func:`nhmf.simulate.simulate` for ``ForceFeedback.EXACT``
    and ``Actuation.GENERALIZED`` (the sensor loop passes λ_c itself as λ_d with K = 0).
    ``wdyn`` is the wheel-actuated step of two wheels (B is N×2, Rᵀ B invertible): the
    torques τ = (Rᵀ B)⁻¹ Rᵀ F_m that produce the law's motion, clipped at ±τ_max, and the
    motion and λ of F = B τ.  J Jᵀ is solved by an unrolled Cholesky factorization for
    m > 2 (the adjugate's size grows as m!).
    """
    import sympy as sp

    P = R.shape[1]  # 2, or 2 + n_a for a mobile manipulator (nhmf.arm)
    v = sp.symbols(f"V_0:{P}", real=True)
    qdot = R * sp.Matrix(v)
    Rd = sp.zeros(N, P)
    for j in range(N):
        Rd += R.diff(q[j]) * qdot[j]
    Rdv = Rd * sp.Matrix(v)
    r = 0 if B is None else B.shape[1]
    kin_out = [*qdot, *R, *Rdv, *J, *([] if B is None else B)]
    repl, reduced = sp.cse(kin_out, symbols=sp.numbered_symbols("_k"))
    kin = Function("kin", [str(s) for s in (*q, *v)])
    for sym, e in repl:
        kin.assign(str(sym), e)
    kin.returns(list(reduced))

    def sym_or_const(name: str, e: Any) -> Any:
        return e if e.is_Number else sp.Symbol(name)

    Rs = sp.Matrix(N, P, lambda i, c: sym_or_const(f"r{i}_{c}", R[i, c]))
    Js = sp.Matrix(m, N, lambda i, c: sym_or_const(f"j{i}_{c}", J[i, c]))
    Rdvs = sp.Matrix([sym_or_const(f"rdv{i}", Rdv[i]) for i in range(N)])
    Dr = sp.Matrix(N, N, lambda i, c: sp.Symbol(f"d{i}_{c}"))
    h = sp.Matrix(sp.symbols(f"h0:{N}"))
    Fm = sp.Matrix(sp.symbols(f"fm0:{N}"))
    lam_d = sp.Matrix(sp.symbols(f"ld0:{m}"))
    KI = sp.Matrix(m, m, lambda i, c: sp.Symbol(f"ki{i}_{c}"))
    R2 = sp.Matrix(N, P, lambda i, c: sp.Symbol(f"s{i}_{c}"))
    uu, zz = sp.Matrix(sp.symbols(f"u0:{P}")), sp.Matrix(sp.symbols(f"z0:{P}"))
    ut = uu - zz
    Bw = (
        sp.zeros(N, r)
        if B is None
        else sp.Matrix(N, r, lambda i, c: sym_or_const(f"b{i}_{c}", B[i, c]))
    )
    tmax = sp.Matrix(sp.symbols(f"tm0:{r}"))
    args = [f"r{i}_{c}" for i in range(N) for c in range(P)]
    args += [f"rdv{i}" for i in range(N)]
    args += [f"j{i}_{c}" for i in range(m) for c in range(N)]
    args += [f"d{i}_{c}" for i in range(N) for c in range(N)]
    args += [f"h{i}" for i in range(N)] + [f"fm{i}" for i in range(N)]
    tail = [f"s{i}_{c}" for i in range(N) for c in range(P)]
    tail += [f"u{i}" for i in range(P)] + [f"z{i}" for i in range(P)]
    count = iter(range(10**6))

    def body(fn: Function, wheels: bool) -> Function:

        def stage(named: list[tuple[str, Any]]) -> dict[str, Any]:
            """One CSE'd block with fresh temporaries (see Function.assign_cse)."""
            return fn.assign_cse(named, f"_y{next(count)}_")

        def mat(table: dict[str, Any], prefix: str, rows: int, cols: int) -> Any:
            return sp.Matrix(rows, cols, lambda i, c: table[f"{prefix}{i}_{c}"])

        def solve(G: Any, rhs: Any, name: str) -> Any:
            """G x = rhs for a symmetric positive definite G (staged symbols)."""
            k = G.shape[0]
            if k <= 2:
                x = G.adjugate() * rhs / G.det()
                return mat(stage([(f"_{name}{i}_0", x[i]) for i in range(k)]), f"_{name}", k, 1)
            Lc: dict[tuple[int, int], Any] = {}
            for j in range(k):  # L Lᵀ = G, column by column
                d = G[j, j] - sum((Lc[j, p] ** 2 for p in range(j)), sp.S(0))
                Lc[j, j] = stage([(f"_{name}L{j}_{j}", sp.sqrt(d))])[f"_{name}L{j}_{j}"]
                col = [
                    (
                        f"_{name}L{i}_{j}",
                        (G[i, j] - sum((Lc[i, p] * Lc[j, p] for p in range(j)), sp.S(0)))
                        / Lc[j, j],
                    )
                    for i in range(j + 1, k)
                ]
                if col:
                    t = stage(col)
                    for i in range(j + 1, k):
                        Lc[i, j] = t[f"_{name}L{i}_{j}"]
            yv: list[Any] = []
            for i in range(k):  # L y = rhs
                e = (rhs[i] - sum((Lc[i, p] * yv[p] for p in range(i)), sp.S(0))) / Lc[i, i]
                yv.append(stage([(f"_{name}y{i}_0", e)])[f"_{name}y{i}_0"])
            xv: list[Any] = [sp.S(0)] * k
            for i in reversed(range(k)):  # Lᵀ x = y
                e = (yv[i] - sum((Lc[p, i] * xv[p] for p in range(i + 1, k)), sp.S(0))) / Lc[i, i]
                xv[i] = stage([(f"_{name}{i}_0", e)])[f"_{name}{i}_0"]
            return sp.Matrix(xv)

        # (0) D = (M + Mᵀ)/2 of the CRBA output, as PlanarBaseModel.D
        t0 = stage(
            [(f"_D{i}_{c}", (Dr[i, c] + Dr[c, i]) / 2) for i in range(N) for c in range(i + 1, N)]
        )
        D = sp.Matrix(N, N, lambda i, c: Dr[i, i] if i == c else t0[f"_D{min(i, c)}_{max(i, c)}"])
        A = Rs.T * D * Rs
        t1 = stage([(f"_A{i}_{c}", A[i, c]) for i in range(P) for c in range(P)])
        As = mat(t1, "_A", P, P)
        if wheels:
            # τ of the law's motion rows, Rᵀ B τ = Rᵀ F_m, clipped at ±τ_max; F = B τ
            RB = Rs.T * Bw
            tw = stage(
                [(f"_W{i}_{c}", RB[i, c]) for i in range(P) for c in range(P)]
                + [(f"_w{i}_0", (Rs.T * Fm)[i]) for i in range(P)]
            )
            Ws, ws = mat(tw, "_W", P, P), mat(tw, "_w", P, 1)
            tau0 = _block_solve(Ws, ws)
            t_tau = stage([(f"_tu{i}_0", tau0[i]) for i in range(r)])
            # clipped by comparisons (a NaN stays NaN: the caller falls back and reports it)
            tau = sp.Matrix(
                [
                    sp.Piecewise(
                        (-tmax[i], t_tau[f"_tu{i}_0"] < -tmax[i]),
                        (tmax[i], t_tau[f"_tu{i}_0"] > tmax[i]),
                        (t_tau[f"_tu{i}_0"], True),
                    )
                    for i in range(r)
                ]
            )
            tau = mat(stage([(f"_ta{i}_0", tau[i]) for i in range(r)]), "_ta", r, 1)
            F = Bw * tau
        else:
            F = Fm
        # (1) the reduced system Rᵀ D R v̇ = Rᵀ (F − h − D Ṙ v)
        bvec = Rs.T * (F - h - D * Rdvs)
        bs = mat(stage([(f"_b{i}_0", bvec[i]) for i in range(P)]), "_b", P, 1)
        if P == 2:
            vdot = As.adjugate() * bs / As.det()
            vds = mat(stage([(f"_vd{i}_0", vdot[i]) for i in range(2)]), "_vd", 2, 1)
        else:  # Rᵀ D R is symmetric positive definite: its Cholesky factorization
            vds = solve(As, bs, "vd")
        # (2) λ of F: (J Jᵀ)⁻¹ J (D q̈ + h − F)
        qdd = Rs * vds + Rdvs
        JJ = Js * Js.T
        rr = Js * (D * qdd + h - F)
        t3 = stage(
            [(f"_G{i}_{c}", JJ[i, c]) for i in range(m) for c in range(m)]
            + [(f"_r{i}_0", rr[i]) for i in range(m)]
        )
        lfs = solve(mat(t3, "_G", m, m), mat(t3, "_r", m, 1), "lf")
        x = R2 * ut
        V = (x.T * D * x)[0, 0] / 2
        if wheels:
            outs = [*vds, *tau, *lfs, V]
        else:  # (3) λ_c, F, λ and the kinetic term of V
            lam_c = lam_d - KI * lfs
            outs = [*vds, *(Fm - Js.T * lam_c), *(lfs + lam_c), V]
        repl, reduced = sp.cse(outs, symbols=sp.numbered_symbols("_z"))
        for sym, e in repl:
            fn.assign(str(sym), e)
        fn.returns(list(reduced))
        return fn

    dyn_args = [*args, *(f"ld{i}" for i in range(m))]
    dyn_args += [f"ki{i}_{c}" for i in range(m) for c in range(m)]
    fns = [kin, body(Function("dyn", [*dyn_args, *tail]), False)]
    if B is not None:
        w_args = [*args, *(f"b{i}_{c}" for i in range(N) for c in range(r))]
        w_args += [f"tm{i}" for i in range(r)]
        fns.append(body(Function("wdyn", [*w_args, *tail]), True))
    # the semi-implicit Euler step v⁺ = v + h v̇, q⁺ = q + h R(q) v⁺
    qa = sp.symbols(f"q0:{N}")
    ra = sp.Matrix(N, P, lambda i, c: sp.Symbol(f"r{i}_{c}"))
    vs, vds_, ws_ = (sp.symbols(f"{x}0:{P}") for x in ("v", "vd", "w"))
    dt = sp.Symbol("dt")
    adv = Function(
        "advance",
        [*(str(x) for x in qa), *(str(x) for x in ra), *map(str, vs), *map(str, vds_), "dt"],
    )
    for c in range(P):
        adv.assign(f"w{c}", vs[c] + dt * vds_[c])
    adv.returns(
        [
            qa[i] + dt * sum((ra[i, c] * ws_[c] for c in range(1, P)), ra[i, 0] * ws_[0])
            for i in range(N)
        ]
        + list(ws_)
    )
    fns.append(adv)
    top = f"# generated by nhmf.fused (plant) for N = {N}, m = {m}, r = {r}; do not edit\n"
    top += f"P_INPUTS = {P}\n" if P != 2 else ""
    c_fns = [f.c() for f in fns] + loop_functions()
    return top + "\n\n".join(f.python() for f in fns) + module_tail(c_fns)


def _block_solve(W: Any, w: Any) -> Any:
    """W x = w for the wheel step's Rᵀ B (p × p): its adjugate for p = 2; for a mobile
    manipulator's [[W_b, 0], [0, I]] (structural zeros and ones, :mod:`nhmf.arm`) the
    base block's adjugate and x_a = w_a."""
    import sympy as sp

    p = W.shape[0]
    if p == 2:
        return W.adjugate() * w / W.det()
    if not (
        W[2:, :2] == sp.zeros(p - 2, 2) and W[:2, 2:] == sp.zeros(2, p - 2)
        and W[2:, 2:] == sp.eye(p - 2)
    ):  # fmt: skip
        raise _NoPlant("Rᵀ B is not [[W_b, 0], [0, I]]")
    Wb = W[:2, :2]
    xb = Wb.adjugate() * w[:2, 0] / Wb.det()
    return sp.Matrix([*xb, *w[2:, 0]])


class _NoPlant(Exception):
    """The constraints' plant step is not generated (its source is then NO_CODE)."""


def loop_functions() -> list[Any]:
    """The C of the compiled loop's updates after a plant step, printed from their one
    Python source: ``k_sensor(λ, λ_f, ω)`` of :func:`nhmf.controller.sensor_rate` (the
    force sensor's filter, one entry) and ``k_box(β̂, lower, upper)`` of
    :func:`nhmf.controller.box` (the adaptation box, one entry)."""
    import sympy as sp

    from .conditions import quantise_angle, velocity_estimate
    from .controller import box, sensor_rate

    lam, lam_f, omega, b, lo, hi = sp.symbols("lam lam_f omega b lo hi")
    sensor = Function("sensor", ["lam", "lam_f", "omega"])
    sensor.returns([sensor_rate(lam, lam_f, omega)])
    clip = Function("box", ["b", "lo", "hi"])
    clip.returns([box(b, lo, hi, minimum=sp.Min, maximum=sp.Max)])
    # nhmf.conditions' encoders and velocity estimate (one entry each)
    x, delta, qm, qp, vp, period, a = sp.symbols("x delta qm qp vp period a")
    quant = Function("quant", ["x", "delta"])
    quant.returns([quantise_angle(x, delta, rint=_Rint)])
    vel = Function("vel", ["qm", "qp", "vp", "period", "a"])
    vel.returns([velocity_estimate(qm, qp, vp, period, a)])
    return [sensor.c(), clip.c(), quant.c(), vel.c()]


class _CRint:
    """sympy's round-half-to-even, printed as C99's ``rint`` (NumPy's ``np.rint``)."""

    def __call__(self, x: Any) -> Any:
        import sympy as sp

        class rint(sp.Function):  # printed as C99 rint
            def _ccode(self, printer: Any) -> str:
                return f"rint({printer._print(self.args[0])})"

        return rint(x)


_Rint = _CRint()


def build_plant(constraints: Any) -> FusedPlant | None:
    """The fused plant step of ``constraints`` (None: no symbolic R and J, or too large).

    Looked up in the cache without sympy when the constraints hold plain values (see
    :func:`build`)."""
    N, m = int(constraints.n), int(constraints.m)
    hook = getattr(constraints, "symbolic", None)
    if N > PLANT_MAX_N or m > PLANT_MAX_M or constraints.p < 2 or hook is None:
        return None
    if not _constraints_describe_themselves(constraints):
        return None
    fp = _fingerprint(constraints)
    if fp is not None:
        src = cached_source(
            f"fused_plant_N{N}_m{m}_{fp}.py", lambda: _plant_source(constraints) or _NO_CODE
        )
    else:
        src = _plant_source(constraints, cached=True) or _NO_CODE
    return _compile_plant(src, N, m)


def _plant_source(constraints: Any, *, cached: bool = False) -> str | None:
    """The generated plant source of ``constraints`` (None: its hook gives no R and J of
    the right shapes); ``cached``: through the cache, keyed by the expressions."""
    import sympy as sp

    N, m = int(constraints.n), int(constraints.m)
    q = sp.symbols(f"Q_0:{N}", real=True)
    ex = constraints.symbolic(q)
    if ex is None or "J" not in ex:
        return None
    R, J = sp.Matrix(ex["R"]), sp.Matrix(ex["J"])
    P = int(constraints.p)
    if R.shape != (N, P) or J.shape != (m, N):
        return None
    # the wheel-actuated step for two actuators (square Rᵀ B); else wheels stay numeric
    B = sp.Matrix(ex["B"]) if "B" in ex else None
    if B is not None and B.shape != (N, P):
        B = None

    def make() -> str:
        try:
            return generate_plant_source(N, m, q, R, J, B)
        except _NoPlant:  # no wheel-actuated step: the generalized one alone
            return generate_plant_source(N, m, q, R, J, None)

    if not cached:
        return make()
    here = Path(__file__)
    parts = [
        _digest(str(here.with_name(f))).encode()
        for f in ("fused.py", "codegen.py", "controller.py")
    ]
    parts.append(sp.__version__.encode())
    parts += [sp.srepr(R).encode(), sp.srepr(J).encode(), sp.srepr(B).encode()]
    digest = hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]
    return cached_source(f"fused_plant_N{N}_m{m}_{digest}.py", make)


@functools.lru_cache(maxsize=64)
def _compile_plant(src: str, N: int, m: int) -> FusedPlant | None:
    namespace: dict[str, Any] = {}
    exec(compile(src, f"<nhmf fused plant N={N}>", "exec"), vars(math) | namespace, namespace)
    if namespace.get("NO_CODE"):
        return None
    p = int(namespace.get("P_INPUTS", 2))
    r = p if "wdyn" in namespace else 0
    return FusedPlant(
        c_functions=c_functions(namespace),
        kin=namespace["kin"],
        dyn=namespace["dyn"],
        advance=namespace["advance"],
        N=N,
        m=m,
        source=src,
        r=r,
        wdyn=namespace.get("wdyn"),
        p=p,
    )


_prime_digests()
