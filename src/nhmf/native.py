r"""Generated code compiled to C: the control tick without the interpreter in the loop.

:mod:`nhmf.fused` writes straight-line Python (scalar assignments, ``+ - * / **``,
``sin``/``cos``/``tan``/…) for the chained-form part of a tick and for the plant's step.
This module translates that code to C (:func:`to_c`, one ``static void f(const double
*in, double *out)`` per function), wraps it in a small CPython extension together with
the rest of the tick's arithmetic (the regressor products, the robust term
:math:`\varphi = -\rho\, w/(\lVert w\rVert + \varepsilon)` of eq. (16), F of eq. (15),
the adaptive :math:`\dot{\hat\beta}` of Remark 4), compiles it with the machine's C
compiler and loads it.

The tick needs Φ₁ only through two products, :math:`w = \Phi_1^T R_2\tilde u` and
:math:`\Phi_1\theta`.  For a model of one-axis revolute and prismatic joints
(:func:`tree`) the extension computes both by one recursion over the joints, O(n),
without forming Φ (the Slotine–Li form of the Newton–Euler equations, with the
Christoffel C; see the comment of ``_TREE``): a tick is then a single call into the
extension (``tick``).  The recursion is checked against Pinocchio's regressor on every
model before it is used (:func:`model_tree`); Pinocchio stays the reference, used by
the Python path and, for other joints, by the compiled path ``pre`` → two
``computeJointTorqueRegressor`` passes → ``post``.

Everything here is an accelerator.  The compiled functions *return a status* instead of
raising: anything unexpected (an input that is not a 1-D float64 array of the right
length, a non-finite result, a point outside the chart) sends the caller to the Python
path, which gives the documented errors.  Without a compiler, without the Python
headers, or with ``NHMF_NATIVE=0``, :func:`load_tick`, :func:`load_plant`,
:func:`load_tree` and :func:`load_functions` return ``None`` and the Python paths run unchanged; a
:class:`~nhmf.errors.PerformanceWarning` says why (except for ``NHMF_NATIVE=0``), shown
once per process under the default warning filter.

Compiled modules are cached next to the generated sources
(:func:`nhmf.backstepping.cache_dir`), keyed by the SHA-256 of the C source, the
compiler command and the interpreter's extension suffix; a sidecar checksum guards
against a torn or foreign file.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

import numpy as np

from .errors import PerformanceWarning, TranslationError

#: C spellings of the functions the generated code may call
_FUNCS = {
    name: name
    for name in (
        "sin",
        "cos",
        "tan",
        "asin",
        "acos",
        "atan",
        "atan2",
        "sinh",
        "cosh",
        "tanh",
        "exp",
        "log",
        "sqrt",
        "hypot",
        "copysign",
    )
} | {"abs": "fabs", "fabs": "fabs"}
#: argument counts other than one
_ARITY = {"atan2": 2, "hypot": 2, "copysign": 2}


@dataclass(frozen=True)
class CFunction:
    """One translated function: ``static void <name>(const double *in, double *out)``."""

    name: str
    n_in: int
    n_out: int
    code: str


class _Expr(ast.NodeVisitor):
    """An expression of the generated code as a fully parenthesized C expression."""

    _BIN: ClassVar[dict[type, str]] = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
    _CMP: ClassVar[dict[type, str]] = {
        ast.Lt: "<",
        ast.LtE: "<=",
        ast.Gt: ">",
        ast.GtE: ">=",
        ast.Eq: "==",
        ast.NotEq: "!=",
    }

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names

    def generic_visit(self, node: ast.AST) -> str:
        raise TranslationError(f"cannot translate {ast.unparse(node)!r} to C")

    def visit_Constant(self, node: ast.Constant) -> str:
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TranslationError(f"constant {v!r} is not a number")
        try:
            return repr(float(v))  # 1/2 must stay 0.5 in C
        except OverflowError:
            raise TranslationError(f"constant {v!r} does not fit a double") from None

    def visit_Name(self, node: ast.Name) -> str:
        if node.id not in self.names:
            if node.id == "pi":
                return "M_PI"
            raise TranslationError(f"{node.id!r} is used before it is assigned")
        return self.names[node.id]

    def visit_UnaryOp(self, node: ast.UnaryOp) -> str:
        if isinstance(node.op, ast.USub):
            return f"(-{self.visit(node.operand)})"
        if isinstance(node.op, ast.UAdd):
            return self.visit(node.operand)
        raise TranslationError(f"unary {type(node.op).__name__} in {ast.unparse(node)!r}")

    def visit_BinOp(self, node: ast.BinOp) -> str:
        a, b = self.visit(node.left), self.visit(node.right)
        if isinstance(node.op, ast.Pow):
            k = _int_exponent(node.right)
            if k is not None:  # x**k by multiplications (pow() is a library call)
                return f"nh_ipow({a}, {k})" if k >= 0 else f"(1.0 / nh_ipow({a}, {-k}))"
            # C's pow, as Python's float ** uses, except that a negative base with a
            # fractional exponent is NaN here (Python: a complex number, which the
            # generated code never produces); NaN sends the caller to the Python path
            return f"pow({a}, {b})"
        op = self._BIN.get(type(node.op))
        if op is None:
            raise TranslationError(f"operator {type(node.op).__name__} in {ast.unparse(node)!r}")
        return f"({a} {op} {b})"

    def visit_Call(self, node: ast.Call) -> str:
        fn = node.func
        name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", None)
        if name not in _FUNCS or node.keywords or len(node.args) != _ARITY.get(name, 1):
            raise TranslationError(f"call {ast.unparse(node)!r} has no C translation")
        return f"{_FUNCS[name]}({', '.join(self.visit(a) for a in node.args)})"

    def visit_IfExp(self, node: ast.IfExp) -> str:
        return f"(({self.visit(node.test)}) ? {self.visit(node.body)} : {self.visit(node.orelse)})"

    def visit_Compare(self, node: ast.Compare) -> str:
        if len(node.ops) != 1 or type(node.ops[0]) not in self._CMP:
            raise TranslationError(f"comparison {ast.unparse(node)!r}")
        op = self._CMP[type(node.ops[0])]
        return f"({self.visit(node.left)} {op} {self.visit(node.comparators[0])})"


def _int_exponent(node: ast.AST) -> int | None:
    """The small integer exponent ``node`` stands for (``2``, ``-3``), else None."""
    sign = 1
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        sign, node = -1, node.operand
    if isinstance(node, ast.Constant) and type(node.value) is int and 0 <= node.value <= 16:
        return sign * node.value
    return None


def _translate(fn: ast.FunctionDef, prefix: str) -> CFunction:
    args = [a.arg for a in fn.args.args]
    names = {a: f"in[{i}]" for i, a in enumerate(args)}
    tuples: dict[str, list[str]] = {}
    lines: list[str] = []
    counter = 0

    def fresh(py: str) -> str:
        nonlocal counter
        counter += 1
        return f"v{counter}_{py.strip('_')}"[:48]

    n_out = -1
    for stmt in fn.body:
        if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant):
            continue  # a docstring
        if isinstance(stmt, ast.Return):
            value = stmt.value
            if not isinstance(value, ast.Tuple):
                raise TranslationError(f"{fn.name} must return a tuple")
            expr = _Expr(names)
            outs = [expr.visit(e) for e in value.elts]
            lines += [f"    out[{i}] = {e};" for i, e in enumerate(outs)]
            n_out = len(outs)
            break
        if not isinstance(stmt, ast.Assign) or len(stmt.targets) != 1:
            raise TranslationError(f"statement {ast.unparse(stmt)!r} in {fn.name}")
        target, value = stmt.targets[0], stmt.value
        # each branch evaluates the right-hand side first, then (re)binds the name(s)
        if isinstance(target, ast.Name) and isinstance(value, ast.Tuple):
            expr = _Expr(names)
            cvars = []
            for e in [expr.visit(e) for e in value.elts]:  # evaluated once, in order
                c = fresh(target.id)
                lines.append(f"    const double {c} = {e};")
                cvars.append(c)
            names.pop(target.id, None)
            tuples[target.id] = cvars
        elif isinstance(target, ast.Tuple) and isinstance(value, ast.Name):
            elts = tuples.get(value.id)
            if elts is None or len(elts) != len(target.elts):
                raise TranslationError(f"unpacking {ast.unparse(stmt)!r} in {fn.name}")
            for t, c in zip(target.elts, elts, strict=True):
                if not isinstance(t, ast.Name):
                    raise TranslationError(f"unpacking target {ast.unparse(t)!r}")
                tuples.pop(t.id, None)
                names[t.id] = c
        elif isinstance(target, ast.Name):
            c_expr = _Expr(names).visit(value)
            c = fresh(target.id)
            lines.append(f"    const double {c} = {c_expr};")
            tuples.pop(target.id, None)
            names[target.id] = c
        else:
            raise TranslationError(f"statement {ast.unparse(stmt)!r} in {fn.name}")
    if n_out < 0:
        raise TranslationError(f"{fn.name} has no return statement")
    head = f"static void {prefix}{fn.name}(const double *in, double *out)\n{{"
    body = "\n".join(lines)
    return CFunction(
        name=prefix + fn.name, n_in=len(args), n_out=n_out, code=f"{head}\n{body}\n}}\n"
    )


def to_c(src: str, *, prefix: str = "k_") -> dict[str, CFunction]:
    """Every top-level ``def`` of the generated Python ``src`` as a C function.

    The grammar is that of :mod:`nhmf.fused`'s output: positional float arguments,
    assignments of arithmetic expressions (``+ - * / **``, unary minus, calls of
    :data:`_FUNCS`, conditional expressions), a tuple assigned and unpacked, and one
    ``return`` of a tuple.  Integer constants become doubles (``1/2`` stays 0.5).  Raises
    :class:`TranslationError` for anything else.
    """
    tree = ast.parse(src)
    out: dict[str, CFunction] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = _translate(node, prefix)
        else:
            raise TranslationError(f"top-level statement {ast.unparse(node)!r}")
    return out


# ---------------------------------------------------------------------------- compiling
_LOCK = threading.RLock()
#: built modules, and the reasons builds failed, per (source, compiler command, flags)
_BUILT: dict[str, ModuleType] = {}
_FAILED: dict[str, str] = {}


class _Unavailable(Exception):
    """Why no module could be built (the message is shown in the PerformanceWarning)."""


def _warn(reason: str) -> None:
    # attributed to this line: the default filter shows each reason once per process
    warnings.warn(
        f"nhmf could not compile its generated C code ({reason}); the control tick runs "
        "its pure-Python path (same results, several times slower). Set NHMF_NATIVE=0 "
        "to choose that path without this warning.",
        PerformanceWarning,
        stacklevel=1,
    )


def reset() -> None:
    """Forget this process's built modules and failed builds (the disk cache stays)."""
    with _LOCK:
        _BUILT.clear()
        _FAILED.clear()


def enabled() -> bool:
    """False when ``NHMF_NATIVE`` is set to 0/false/no/off (the Python paths run)."""
    return os.environ.get("NHMF_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def compiler() -> list[str] | None:
    """The C compiler command: ``$CC``, else the interpreter's own, else cc/gcc/clang."""
    import shlex

    for cand in (os.environ.get("CC"), sysconfig.get_config_var("CC")):
        if cand:
            cmd = shlex.split(cand)
            if cmd and shutil.which(cmd[0]):
                return cmd
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


def _flags() -> list[str]:
    # -O3 vectorizes the products' loops; no fast-math and no FMA contraction: the C
    # evaluates each expression in the generated Python's order (integer powers by
    # multiplication, within ~10 ulps of pow(); see nh_ipow)
    flags = ["-O3", "-ffp-contract=off", "-fPIC", "-shared"]
    if sys.platform == "darwin":
        flags += ["-undefined", "dynamic_lookup"]
    return flags


def _load_file(modname: str, path: Path) -> ModuleType:
    loader = importlib.machinery.ExtensionFileLoader(modname, str(path))
    spec = importlib.util.spec_from_file_location(modname, str(path), loader=loader)
    if spec is None:  # pragma: no cover - a file path always gives a spec
        raise ImportError(f"no module spec for {path}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def _build(c_source: str, tag: str) -> ModuleType | None:
    """The extension module of ``c_source``: from this process, the disk cache, or
    compiled now; None (after a :class:`~nhmf.errors.PerformanceWarning`) when it cannot
    be built.  A failed compilation is not retried in this process for the same source
    and compiler command (set ``CC`` to try another compiler)."""
    try:
        return _build_or_raise(c_source, tag)
    except _Unavailable as exc:
        _warn(str(exc))
        return None


def _build_or_raise(c_source: str, tag: str) -> ModuleType:
    from .backstepping import cache_root

    if sys.platform == "win32":
        raise _Unavailable("not supported on Windows yet")
    cc = compiler()
    if cc is None:
        raise _Unavailable("no C compiler found: install gcc or clang, or set CC")
    include = sysconfig.get_paths().get("include", "")
    if not (Path(include) / "Python.h").is_file():
        raise _Unavailable(
            f"Python.h not found in {include!r}: install the Python development headers"
        )
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    flags = _flags()
    key = "\0".join([c_source, " ".join(cc + flags), suffix, sys.version])
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    modname = f"_nhmf_{tag}_{digest}"
    with _LOCK:
        if digest in _BUILT:
            return _BUILT[digest]
        if digest in _FAILED:
            raise _Unavailable(_FAILED[digest])
        try:
            module = _compile_and_load(
                c_source.replace("@MODNAME@", modname),
                modname,
                cc,
                flags,
                include,
                cache_root("native"),
                suffix,
            )
        except _Unavailable as exc:
            _FAILED[digest] = str(exc)
            raise
        _BUILT[digest] = module
        return module


def _write_new(path: Path, data: bytes, mode: int) -> None:
    """Write ``path`` atomically through a unique temporary file created with ``mode``
    (the process umask applies, as for any new file; mkstemp's 0600 would hide a shared
    cache from its other users)."""
    from ._files import atomic_write

    atomic_write(path, data, mode=mode)


def _compile_and_load(
    c_text: str,
    modname: str,
    cc: list[str],
    flags: list[str],
    include: str,
    root: Path | None,
    suffix: str,
) -> ModuleType:
    # root None: the cache is bypassed (not the user's own); build and load privately
    from ._files import read_trusted, warn_untrusted

    path = None if root is None else root / f"{modname}{suffix}"
    if root is not None and path is not None:
        check = root / f"{modname}.sha256"
        (data, why), (digest, why_check) = read_trusted(path), read_trusted(check)
        if why or why_check:
            warn_untrusted(path if why else check, why or why_check)
        elif data is not None and digest is not None:
            if digest.strip() == hashlib.sha256(data).hexdigest().encode():
                try:
                    return _load_file(modname, path)
                except ImportError:
                    pass  # rebuilt below
    try:
        workdir = Path(tempfile.mkdtemp(prefix="nhmf-native-"))
    except OSError as exc:
        raise _Unavailable(f"no temporary directory: {exc}") from exc
    try:
        src = workdir / f"{modname}.c"
        src.write_text(c_text)
        out = workdir / f"{modname}{suffix}"
        cmd = [*cc, *flags, "-I", include, str(src), "-o", str(out), "-lm"]
        from .errors import progress

        progress(
            f"compiling {modname.rsplit('_', 1)[0]} with {cc[0]} "
            + ("(first use, cached afterwards)" if root is not None else "(not cached)")
        )
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise _Unavailable(f"{cc[0]} failed to run: {exc}") from exc
        if proc.returncode != 0:
            raise _Unavailable(
                f"{' '.join(cc)} exited with {proc.returncode}: {proc.stderr[-400:]}"
            )
        where = out  # the private copy (a bypassed or read-only cache)
        if root is not None and path is not None:
            try:  # into the cache: the module first, then its checksum (both renamed)
                root.mkdir(parents=True, exist_ok=True)
                built = out.read_bytes()
                _write_new(path, built, 0o755)
                _write_new(check, (hashlib.sha256(built).hexdigest() + "\n").encode(), 0o644)
                where = path
            except OSError:
                pass
        return _load_file(modname, where)
    except (OSError, ImportError) as exc:
        raise _Unavailable(f"building {modname}: {exc}") from exc
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


# ------------------------------------------------------------- the recursive regressor
_TREE = r"""/* ------------------------------------------------------------------ the Slotine-Li regressor
   by recursion (one pass over the joints, O(n)): for the q, qdot, v_r, a_r of eq. (3)
     u_j = X_j u_p + S_j qdot_j,   w_j = X_j w_p + S_j v_r_j,
     a_j = X_j a_p + S_j a_r_j + (u_j x S_j v_r_j + w_j x S_j qdot_j) / 2,   a_0 = -g,
     Y_j beta_j = I_j a_j + (u_j x* I_j w_j + w_j x* I_j u_j) / 2          (6 x 10),
   the symmetric bilinear form of the Newton-Euler velocity terms, i.e. the Christoffel
   C(q, qdot) v_r (its diagonal is Pinocchio's rnea(q, v, 0) - g), so that
     (Phi^T r)_j = Y_j^T z_j,  z_j = X_j z_p + S_j r_j,
     Phi theta = the joint projections of the forces Y_j theta_j summed towards the root.
   Motions and forces are (linear, angular) in each joint's frame, as Pinocchio's; beta_j
   is Pinocchio's [m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (inertia at the origin).
   mdl = [nj, j0, nv, gravity (linear 3, angular 3),
          per joint j = 1..nj: parent, kind (0 revolute, 1 prismatic), coordinate index,
                               axis (3), placement rotation (9, row-major), translation (3)]
   Bodies j >= j0 carry parameters (columns 10 (j - j0) ...). */
#define SL_HEAD 9
#define SL_JOINT 18
#define SL_MAXJ 64  /* nhmf.native.MAX_TREE_JOINTS */
#define SL_MAXLEN (SL_HEAD + SL_MAXJ * SL_JOINT)

/* nj when m (len doubles) describes a tree of nj joints with nv = nj coordinates (nv < 0:
   whatever m says), else -1.  Callers check a private copy (sl_take), so that no output
   buffer can alias the indices read after the check. */
static Py_ssize_t sl_check(const double *m, Py_ssize_t len, Py_ssize_t nv)
{
    if (len < SL_HEAD || len > SL_MAXLEN) return -1;
    Py_ssize_t k;
    for (k = 0; k < len; k++) if (!isfinite(m[k])) return -1;
    const double nj = m[0], j0 = m[1];
    if (nv < 0) nv = (Py_ssize_t)nj;
    if (!(nj >= 1.0 && nj <= SL_MAXJ && nj == floor(nj) && j0 >= 1.0 && j0 <= nj
          && j0 == floor(j0) && m[2] == nj && m[2] == (double)nv))
        return -1;
    const Py_ssize_t n = (Py_ssize_t)nj;
    if (len != SL_HEAD + n * SL_JOINT) return -1;
    for (k = 0; k < n; k++) {
        const double *J = m + SL_HEAD + k * SL_JOINT;
        if (!(J[0] >= 0.0 && J[0] <= (double)k && J[0] == floor(J[0])
              && (J[1] == 0.0 || J[1] == 1.0)
              && J[2] >= 0.0 && J[2] < (double)nv && J[2] == floor(J[2])))
            return -1;
    }
    return n;
}

/* the description in o (a 1-D float64 buffer) copied to mc (SL_MAXLEN doubles) and
   checked there: nj, or -1 */
static Py_ssize_t sl_take(PyObject *o, double *mc, Py_ssize_t nv)
{
    Py_buffer mb;
    if (!take1(o, &mb, SL_HEAD, SL_MAXLEN, 0)) return -1;
    const Py_ssize_t len = mb.len / 8;
    memcpy(mc, mb.buf, len * sizeof(double));
    PyBuffer_Release(&mb);
    return sl_check(mc, len, nv);
}

static inline void sl_cross(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* child motion of a parent motion x (6) through (R, t): (R^T (x_v - t x x_w), R^T x_w) */
static inline void sl_inv(const double *R, const double *t, const double *x, double *y)
{
    double c[3], d[3];
    sl_cross(t, x + 3, c);
    d[0] = x[0] - c[0]; d[1] = x[1] - c[1]; d[2] = x[2] - c[2];
    int i;
    for (i = 0; i < 3; i++) {
        y[i] = R[i] * d[0] + R[3 + i] * d[1] + R[6 + i] * d[2];
        y[3 + i] = R[i] * x[3] + R[3 + i] * x[4] + R[6 + i] * x[5];
    }
}

/* the 6 x 10 matrix (row-major) of beta -> I y, added times s into Y */
static void sl_inertia(const double *y, double s, double *Y)
{
    const double *v = y, *w = y + 3;
    /* m */
    Y[0] += s * v[0]; Y[10] += s * v[1]; Y[20] += s * v[2];
    /* h = m c: linear w x h, angular h x v */
    Y[1] += 0.0;           Y[11] += s * w[2];  Y[21] -= s * w[1];   /* e_x */
    Y[2] -= s * w[2];      Y[12] += 0.0;       Y[22] += s * w[0];   /* e_y */
    Y[3] += s * w[1];      Y[13] -= s * w[0];  Y[23] += 0.0;        /* e_z */
    Y[31] += 0.0;          Y[41] -= s * v[2];  Y[51] += s * v[1];
    Y[32] += s * v[2];     Y[42] += 0.0;       Y[52] -= s * v[0];
    Y[33] -= s * v[1];     Y[43] += s * v[0];  Y[53] += 0.0;
    /* I = (xx, xy, yy, xz, yz, zz): angular I w */
    Y[34] += s * w[0];
    Y[35] += s * w[1]; Y[45] += s * w[0];
    Y[46] += s * w[1];
    Y[37] += s * w[2]; Y[57] += s * w[0];
    Y[48] += s * w[2]; Y[58] += s * w[1];
    Y[59] += s * w[2];
}

/* the 6 x 10 matrix of beta -> x x* (I y), added times s into Y */
static void sl_bias(const double *x, const double *y, double s, double *Y)
{
    double F[60];
    memset(F, 0, sizeof F);
    sl_inertia(y, 1.0, F);
    const double *xv = x, *xw = x + 3;
    int k;
    for (k = 0; k < 10; k++) {
        const double fl[3] = {F[k], F[10 + k], F[20 + k]}, fa[3] = {F[30 + k], F[40 + k], F[50 + k]};
        double a[3], b[3], c[3];
        sl_cross(xw, fl, a);
        sl_cross(xv, fl, b);
        sl_cross(xw, fa, c);
        Y[k] += s * a[0]; Y[10 + k] += s * a[1]; Y[20 + k] += s * a[2];
        Y[30 + k] += s * (b[0] + c[0]); Y[40 + k] += s * (b[1] + c[1]); Y[50 + k] += s * (b[2] + c[2]);
    }
}

/* forward pass: each joint's (R, t) in its parent and, for bodies j >= j0, Y_j (6 x 10) */
static void sl_forward(const double *m, Py_ssize_t nj, const double *q, const double *qd,
                       const double *vr, const double *ar, double *Rs, double *ts, double *Ys)
{
    double u[nj][6], w[nj][6], acc[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i;
    for (j = 0; j < nj; j++) {
        const double *J = m + SL_HEAD + j * SL_JOINT, *ax = J + 3, *P = J + 6, *pt = J + 15;
        const Py_ssize_t par = (Py_ssize_t)J[0], c = (Py_ssize_t)J[2];
        double *R = Rs + 9 * j, *t = ts + 3 * j;
        const double x = q[c];
        if (J[1] == 0.0) {  /* revolute about ax: R = P exp([ax] x), t = pt */
            const double cs = cos(x), sn = sin(x), v = 1.0 - cs;
            const double E[9] = {
                cs + v * ax[0] * ax[0], v * ax[0] * ax[1] - sn * ax[2], v * ax[0] * ax[2] + sn * ax[1],
                v * ax[0] * ax[1] + sn * ax[2], cs + v * ax[1] * ax[1], v * ax[1] * ax[2] - sn * ax[0],
                v * ax[0] * ax[2] - sn * ax[1], v * ax[1] * ax[2] + sn * ax[0], cs + v * ax[2] * ax[2]};
            int r, k;
            for (r = 0; r < 3; r++)
                for (k = 0; k < 3; k++)
                    R[3 * r + k] = P[3 * r] * E[k] + P[3 * r + 1] * E[3 + k] + P[3 * r + 2] * E[6 + k];
            for (r = 0; r < 3; r++) t[r] = pt[r];
        } else {  /* prismatic along ax: R = P, t = pt + P ax x */
            int r;
            for (r = 0; r < 9; r++) R[r] = P[r];
            for (r = 0; r < 3; r++)
                t[r] = pt[r] + (P[3 * r] * ax[0] + P[3 * r + 1] * ax[1] + P[3 * r + 2] * ax[2]) * x;
        }
        double S[6] = {0, 0, 0, 0, 0, 0};
        for (i = 0; i < 3; i++) S[J[1] == 0.0 ? 3 + i : i] = ax[i];
        if (par == 0) {
            for (i = 0; i < 6; i++) u[j][i] = w[j][i] = 0.0;
            const double g[6] = {-m[3], -m[4], -m[5], -m[6], -m[7], -m[8]};
            sl_inv(R, t, g, acc[j]);
        } else {
            sl_inv(R, t, u[par - 1], u[j]);
            sl_inv(R, t, w[par - 1], w[j]);
            sl_inv(R, t, acc[par - 1], acc[j]);
        }
        for (i = 0; i < 6; i++) {
            u[j][i] += S[i] * qd[c];
            w[j][i] += S[i] * vr[c];
            acc[j][i] += S[i] * ar[c];
        }
        /* (u x S vr + w x S qd) / 2: motion cross (a_w x b_v + a_v x b_w, a_w x b_w) */
        double sv[6], sq[6], c1[3], c2[3];
        for (i = 0; i < 6; i++) { sv[i] = S[i] * vr[c]; sq[i] = S[i] * qd[c]; }
        sl_cross(u[j] + 3, sv, c1); sl_cross(u[j], sv + 3, c2);
        for (i = 0; i < 3; i++) acc[j][i] += 0.5 * (c1[i] + c2[i]);
        sl_cross(w[j] + 3, sq, c1); sl_cross(w[j], sq + 3, c2);
        for (i = 0; i < 3; i++) acc[j][i] += 0.5 * (c1[i] + c2[i]);
        sl_cross(u[j] + 3, sv + 3, c1); sl_cross(w[j] + 3, sq + 3, c2);
        for (i = 0; i < 3; i++) acc[j][3 + i] += 0.5 * (c1[i] + c2[i]);
        if (j + 1 >= j0) {
            double *Y = Ys + 60 * (j + 1 - j0);
            memset(Y, 0, 60 * sizeof(double));
            sl_inertia(acc[j], 1.0, Y);
            sl_bias(u[j], w[j], 0.5, Y);
            sl_bias(w[j], u[j], 0.5, Y);
        }
    }
}

/* (Phi^T r) (10 (nj - j0 + 1)) */
static void sl_transpose(const double *m, Py_ssize_t nj, const double *Rs, const double *ts,
                         const double *Ys, const double *r, double *out)
{
    double z[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i, k;
    for (j = 0; j < nj; j++) {
        const double *J = m + SL_HEAD + j * SL_JOINT;
        const Py_ssize_t par = (Py_ssize_t)J[0];
        const double rc = r[(Py_ssize_t)J[2]];
        if (par == 0) for (i = 0; i < 6; i++) z[j][i] = 0.0;
        else sl_inv(Rs + 9 * j, ts + 3 * j, z[par - 1], z[j]);
        for (i = 0; i < 3; i++) z[j][J[1] == 0.0 ? 3 + i : i] += J[3 + i] * rc;
        if (j + 1 >= j0) {
            const double *Y = Ys + 60 * (j + 1 - j0);
            double *o = out + 10 * (j + 1 - j0);
            for (k = 0; k < 10; k++) {
                double s = 0.0;
                for (i = 0; i < 6; i++) s += Y[10 * i + k] * z[j][i];
                o[k] = s;
            }
        }
    }
}

/* Phi theta (nv): theta holds 10 (nj - j0 + 1) parameters */
static void sl_apply(const double *m, Py_ssize_t nj, Py_ssize_t nv, const double *Rs,
                     const double *ts, const double *Ys, const double *theta, double *tau)
{
    double f[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i, k;
    for (j = 0; j < nv; j++) tau[j] = 0.0;
    for (j = 0; j < nj; j++) {
        for (i = 0; i < 6; i++) f[j][i] = 0.0;
        if (j + 1 >= j0) {
            const double *Y = Ys + 60 * (j + 1 - j0), *th = theta + 10 * (j + 1 - j0);
            for (i = 0; i < 6; i++) {
                double s = 0.0;
                for (k = 0; k < 10; k++) s += Y[10 * i + k] * th[k];
                f[j][i] = s;
            }
        }
    }
    for (j = nj - 1; j >= 0; j--) {
        const double *J = m + SL_HEAD + j * SL_JOINT, *ax = J + 3;
        const double *fj = f[j] + (J[1] == 0.0 ? 3 : 0);
        tau[(Py_ssize_t)J[2]] += ax[0] * fj[0] + ax[1] * fj[1] + ax[2] * fj[2];
        const Py_ssize_t par = (Py_ssize_t)J[0];
        if (par > 0) {  /* to the parent's frame: (R f_v, R f_w + t x R f_v) */
            const double *R = Rs + 9 * j, *t = ts + 3 * j;
            double fl[3], fa[3], c[3];
            for (i = 0; i < 3; i++) {
                fl[i] = R[3 * i] * f[j][0] + R[3 * i + 1] * f[j][1] + R[3 * i + 2] * f[j][2];
                fa[i] = R[3 * i] * f[j][3] + R[3 * i + 1] * f[j][4] + R[3 * i + 2] * f[j][5];
            }
            sl_cross(t, fl, c);
            for (i = 0; i < 3; i++) { f[par - 1][i] += fl[i]; f[par - 1][3 + i] += fa[i] + c[i]; }
        }
    }
}

/* products(q, qdot, v_r, a_r, r, theta, mdl, out) -> 0 | 1:
   out = (Phi^T r (10 nb), Phi theta (nv)), q the world coordinates (angles, not cos/sin) */
static PyObject *products(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 8) { PyErr_SetString(PyExc_TypeError, "products() takes 8 arguments"); return NULL; }
    Py_buffer b[7];
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[6], m, -1);
    if (nj < 0) return PyLong_FromLong(1);
    const Py_ssize_t nv = nj, lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    const Py_ssize_t sizes[7] = {nv, nv, nv, nv, nv, lf, lf + nv};
    PyObject *objs[7] = {a[0], a[1], a[2], a[3], a[4], a[5], a[7]};
    int k;
    for (k = 0; k < 7; k++) {
        if (!take1(objs[k], &b[k], sizes[k], sizes[k], k == 6)) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf];
    double *out = (double *)b[6].buf;
    sl_forward(m, nj, b[0].buf, b[1].buf, b[2].buf, b[3].buf, Rs, ts, Ys);
    sl_transpose(m, nj, Rs, ts, Ys, b[4].buf, out);
    sl_apply(m, nj, nv, Rs, ts, Ys, b[5].buf, out + lf);
    for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
    return PyLong_FromLong(0);
}

/* regressor(q, qdot, v_r, a_r, mdl, out) -> 0 | 1: out = Phi (nv x 10 nb, row-major) */
static PyObject *regressor(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 6) { PyErr_SetString(PyExc_TypeError, "regressor() takes 6 arguments"); return NULL; }
    Py_buffer b[5];
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[4], m, -1);
    if (nj < 0) return PyLong_FromLong(1);
    const Py_ssize_t nv = nj, lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    int k;
    for (k = 0; k < 5; k++) {
        const int ok = k < 4 ? take1(a[k], &b[k], nv, nv, 0) : takeN(a[5], &b[k], nv * lf, 1);
        if (!ok) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf], e[nv];
    double *out = (double *)b[4].buf;
    sl_forward(m, nj, b[0].buf, b[1].buf, b[2].buf, b[3].buf, Rs, ts, Ys);
    Py_ssize_t i;
    for (i = 0; i < nv; i++) e[i] = 0.0;
    for (i = 0; i < nv; i++) {  /* row i = (Phi^T e_i)^T */
        e[i] = 1.0;
        sl_transpose(m, nj, Rs, ts, Ys, e, out + i * lf);
        e[i] = 0.0;
    }
    for (k = 0; k < 5; k++) PyBuffer_Release(&b[k]);
    return PyLong_FromLong(0);
}
"""


# ---------------------------------------------------------------------------- the tick
_PRELUDE = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* x**k for a constant 0 <= k <= 16 by squaring (unrolled when inlined): within about
   10 ulps of pow() (x*x, correctly rounded, for k = 2) */
static inline double nh_ipow(double x, int k)
{
    double r = 1.0;
    while (k) {
        if (k & 1) r *= x;
        x *= x;
        k >>= 1;
    }
    return r;
}

/* a 1-D float64 C-contiguous buffer with at least lo and at most hi entries:
   1 on success; 0 (no exception) when o is anything else */
static int take1(PyObject *o, Py_buffer *b, Py_ssize_t lo, Py_ssize_t hi, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) { PyErr_Clear(); return 0; }
    Py_ssize_t n = b->len / 8;
    if (b->ndim != 1 || b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0
        || n < lo || n > hi) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

/* any C-contiguous float64 buffer (of any shape) with exactly n entries */
static int takeN(PyObject *o, Py_buffer *b, Py_ssize_t n, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) { PyErr_Clear(); return 0; }
    if (b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0 || b->len / 8 != n) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

/* a 2-D float64 buffer of shape (rows, cols) with contiguous rows (any row stride) */
static int take2(PyObject *o, Py_buffer *b, Py_ssize_t rows, Py_ssize_t cols)
{
    if (PyObject_GetBuffer(o, b, PyBUF_RECORDS_RO) < 0) { PyErr_Clear(); return 0; }
    if (b->ndim != 2 || b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0
        || b->shape[0] != rows || b->shape[1] != cols || (cols > 1 && b->strides[1] != 8)) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

#define ROW(b, i) ((const double *)((const char *)(b).buf + (i) * (b).strides[0]))
"""

_TICK = r"""
/* the generated function of a[0..7] = (q, qdot, y_d, u_d1, u_d2, eta, gains, o) into o,
   Pinocchio's q by qmap (see pre), q and qdot copied to qc (2 NQ doubles) when not NULL;
   the status of pre */
static int run_pre(PyObject *const *a, PyObject *qmap, double *qc)
{
    Py_buffer b[7];
    const Py_ssize_t lo[7] = {NQ, NQ, NCH, NCH, 2, NCH + 2, NOUT};
    const Py_ssize_t hi[7] = {NQ, NQ, NCH, PY_SSIZE_T_MAX, PY_SSIZE_T_MAX, NCH + 2,
                              PY_SSIZE_T_MAX};
    PyObject *objs[7] = {a[0], a[1], a[2], a[3], a[4], a[6], a[7]};
    int k;
    for (k = 0; k < 7; k++) {
        if (!take1(objs[k], &b[k], lo[k], hi[k], k == 6)) {
            while (k--) PyBuffer_Release(&b[k]);
            return 1;
        }
    }
    double eta = PyFloat_AsDouble(a[5]);
    if (eta == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
        return 1;
    }
    double in[2 * NQ + 3 * NCH + 5];
    double *o = (double *)b[6].buf;
    memcpy(in, b[0].buf, NQ * sizeof(double));
    memcpy(in + NQ, b[1].buf, NQ * sizeof(double));
    memcpy(in + 2 * NQ, b[2].buf, NCH * sizeof(double));
    memcpy(in + 2 * NQ + NCH, b[3].buf, NCH * sizeof(double));
    memcpy(in + 2 * NQ + 2 * NCH, b[4].buf, 2 * sizeof(double));
    in[2 * NQ + 2 * NCH + 2] = eta;
    memcpy(in + 2 * NQ + 2 * NCH + 3, b[5].buf, (NCH + 2) * sizeof(double));
    k_tick(in, o);
    if (qc != NULL) memcpy(qc, in, 2 * NQ * sizeof(double));
    int status = 0;
    for (k = 0; k < NOUT; k++) if (!isfinite(o[k])) status = 2;
    for (k = 0; k < NCHART; k++) if (!(o[CHART0 + k] > 0.0)) status = 2;
    if (qmap != Py_None) {
        Py_buffer mb;
        const double *q = (const double *)b[0].buf;
        const Py_ssize_t no = b[6].len / 8;
        if (!take1(qmap, &mb, 2, PY_SSIZE_T_MAX, 0)) {
            status = 1;
        } else {
            const double *m = (const double *)mb.buf;
            /* checked as doubles first (NaN fails every comparison), then cast */
            if (!(m[0] >= 0.0 && m[0] <= (double)no && m[1] >= (double)NOUT
                  && m[1] <= (double)no - m[0] && m[0] == floor(m[0]) && m[1] == floor(m[1]))) {
                status = 1;
            } else {
                const Py_ssize_t nq = (Py_ssize_t)m[0], off = (Py_ssize_t)m[1];
                if (mb.len / 8 != 2 + 2 * nq) status = 1;
                for (k = 0; status != 1 && k < nq; k++) {
                    const double kd = m[2 + 2 * k], wd = m[3 + 2 * k];
                    if (!((kd == 0.0 || kd == 1.0 || kd == 2.0) && wd >= 0.0 && wd < NQ
                          && wd == floor(wd))) {
                        status = 1;
                        break;
                    }
                    const Py_ssize_t w = (Py_ssize_t)wd;
                    o[off + k] = kd == 0.0 ? q[w] : (kd == 1.0 ? cos(q[w]) : sin(q[w]));
                }
            }
            PyBuffer_Release(&mb);
        }
    }
    for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
    return status;
}

/* pre(q, qdot, y_d, u_d1, u_d2, eta, gains, o, qmap) -> 0 | 1 (inputs) | 2 (result).
   qmap: None, or (nq, offset, (kind, index) * nq): Pinocchio's q written into
   o[offset:offset + nq], entry i = q[index] (kind 0), cos q[index] (1), sin q[index] (2) */
static PyObject *pre(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 9) { PyErr_SetString(PyExc_TypeError, "pre() takes 9 arguments"); return NULL; }
    return PyLong_FromLong(run_pre(a, a[8], NULL));
}

/* phi of (16) from w (l) and the parameters theta the force uses: beta_hat (adaptive),
   beta0 + phi, or phi */
static void law_theta(const double *wv, Py_ssize_t l, double rho, double eps, int adaptive,
                      int hasb0, const double *beta_hat, const double *beta0, double *phi,
                      double *th)
{
    Py_ssize_t j;
    double nw = 0.0;
    for (j = 0; j < l; j++) nw += wv[j] * wv[j];
    const double den = sqrt(nw) + eps;
    for (j = 0; j < l; j++) phi[j] = den > 0.0 ? wv[j] * (-rho / den) : 0.0;
    for (j = 0; j < l; j++) th[j] = adaptive ? beta_hat[j] : (hasb0 ? beta0[j] + phi[j] : phi[j]);
}

/* F = Phi1 theta (Fa) + frest - K_e r (K_e: NULL for a scalar gain, already in frest) and
   beta_hat_dot = -Gamma w (Gamma NULL: zeros, the robust law) */
static void law_finish(const double *Fa, const double *fr, const double *Ke, const double *r,
                       const double *Gam, const double *wv, Py_ssize_t l, double *F, double *bhd)
{
    Py_ssize_t i, j, k;
    for (i = 0; i < NQ; i++) F[i] = Fa[i] + fr[i];
    if (Ke != NULL)
        for (i = 0; i < NQ; i++) {
            double acc = 0.0;
            for (k = 0; k < NQ; k++) acc += Ke[i * NQ + k] * r[k];
            F[i] -= acc;
        }
    for (j = 0; j < l; j++) {
        double acc = 0.0;
        if (Gam != NULL) for (k = 0; k < l; k++) acc += Gam[j * l + k] * wv[k];
        bhd[j] = -acc;
    }
}

/* post(Y1, Y2, o, pp, theta) -> 0 | 1; writes F, phi, beta_hat_dot after the kernel's outputs.
   pp = [ncy, c0, l, basis, adaptive, has_beta0, ke_matrix, rho, eps, W1, W2,
         P1 (ncy x l), P2 (ncy x l) | -, beta0 (l) | -, Gamma (l x l) | -, K_e (NQ x NQ) | -] */
static PyObject *post(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 5) { PyErr_SetString(PyExc_TypeError, "post() takes 5 arguments"); return NULL; }
    Py_buffer pb, y1, y2, ob, tb;
    if (!take1(a[3], &pb, 11, PY_SSIZE_T_MAX, 0)) return PyLong_FromLong(1);
    const double *p = (const double *)pb.buf;
    const Py_ssize_t ncy = (Py_ssize_t)p[0], c0 = (Py_ssize_t)p[1], l = (Py_ssize_t)p[2];
    const int basis = p[3] != 0.0, adaptive = p[4] != 0.0, hasb0 = p[5] != 0.0, kem = p[6] != 0.0;
    const double rho = p[7], eps = p[8], wa = p[9], wb = p[10];
    const double *P1 = p + 11, *P2 = P1 + (basis ? ncy * l : 0);
    const double *beta0 = P2 + (basis ? ncy * l : 0);
    const double *Gam = beta0 + (hasb0 ? l : 0);
    const double *Ke = Gam + (adaptive ? l * l : 0);
    const Py_ssize_t need = (Ke - p) + (kem ? NQ * NQ : 0);
    /* the stack arrays below stay small (≤ 4 ncy + 2 l + NQ l doubles, under 0.5 MB);
       larger models take the Python path */
    if (pb.len / 8 != need || l <= 0 || ncy <= 0 || c0 < 0 || (!basis && c0 + l > ncy)
        || ncy > 4096 || l > 4096 || NQ * l > 32768) {
        PyBuffer_Release(&pb);
        return PyLong_FromLong(1);
    }
    if (!take2(a[0], &y1, NQ, ncy)) { PyBuffer_Release(&pb); return PyLong_FromLong(1); }
    if (!take2(a[1], &y2, NQ, ncy)) {
        PyBuffer_Release(&y1); PyBuffer_Release(&pb); return PyLong_FromLong(1);
    }
    if (!take1(a[2], &ob, NOUT + NQ + 2 * l, PY_SSIZE_T_MAX, 1)) {
        PyBuffer_Release(&y2); PyBuffer_Release(&y1); PyBuffer_Release(&pb);
        return PyLong_FromLong(1);
    }
    const double *theta = NULL;
    if (adaptive) {
        if (!take1(a[4], &tb, l, l, 0)) {
            PyBuffer_Release(&ob); PyBuffer_Release(&y2); PyBuffer_Release(&y1);
            PyBuffer_Release(&pb);
            return PyLong_FromLong(1);
        }
        theta = (const double *)tb.buf;
    }
    double *o = (double *)ob.buf;
    const double *r = o + R2UT_0, *fr = o + FREST_0;
    double *F = o + NOUT, *phi = F + NQ, *bhd = phi + l;
    double wv[l], th[l];
    Py_ssize_t i, j, k;
    /* loops are ordered so that no long chain of dependent additions appears (without
       fast-math the compiler keeps every sum's order): sums over the NQ rows run in
       NQ independent accumulators */
    double Fa[NQ];
    for (i = 0; i < NQ; i++) Fa[i] = 0.0;
    if (!basis) {  /* Phi1 = wa Y1[:, c0:c0+l] - wb Y2[:, c0:c0+l], w = Phi1^T r */
        double PhT[NQ * l];  /* Phi1 transposed: column j at PhT + j NQ */
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i) + c0, *a2 = ROW(y2, i) + c0;
            for (j = 0; j < l; j++) {
                const double v = wa * a1[j] - wb * a2[j];
                PhT[j * NQ + i] = v;
                wv[j] += r[i] * v;
            }
        }
        law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
        for (j = 0; j < l; j++) {
            const double *col = PhT + j * NQ, t = th[j];
            for (i = 0; i < NQ; i++) Fa[i] += col[i] * t;
        }
    } else {  /* Phi1 = Y1 P1 - Y2 P2 (weights folded into P), never formed */
        double ya[ncy], yb[ncy], ca[ncy], cb[ncy];
        for (k = 0; k < ncy; k++) ya[k] = yb[k] = 0.0;
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i), *a2 = ROW(y2, i);
            for (k = 0; k < ncy; k++) { ya[k] += r[i] * a1[k]; yb[k] += r[i] * a2[k]; }
        }
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (k = 0; k < ncy; k++) {
            const double *p1 = P1 + k * l, *p2 = P2 + k * l;
            for (j = 0; j < l; j++) wv[j] += p1[j] * ya[k] - p2[j] * yb[k];
        }
        law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
        for (k = 0; k < ncy; k++) {
            const double *p1 = P1 + k * l, *p2 = P2 + k * l;
            double sa = 0.0, sb = 0.0;
            for (j = 0; j < l; j++) { sa += p1[j] * th[j]; sb += p2[j] * th[j]; }
            ca[k] = sa; cb[k] = sb;
        }
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i), *a2 = ROW(y2, i);
            double acc[4] = {0.0, 0.0, 0.0, 0.0};
            for (k = 0; k + 4 <= ncy; k += 4)
                for (j = 0; j < 4; j++) acc[j] += a1[k + j] * ca[k + j] - a2[k + j] * cb[k + j];
            for (; k < ncy; k++) acc[0] += a1[k] * ca[k] - a2[k] * cb[k];
            Fa[i] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        }
    }
    law_finish(Fa, fr, kem ? Ke : NULL, r, adaptive ? Gam : NULL, wv, l, F, bhd);
    if (adaptive) PyBuffer_Release(&tb);
    PyBuffer_Release(&ob); PyBuffer_Release(&y2); PyBuffer_Release(&y1); PyBuffer_Release(&pb);
    return PyLong_FromLong(0);
}


/* pd(o, K) -> 0 | 1: F = K_p R2 (z - u) + K_d R2 zdot into o after the kernel's outputs
   (the PD baseline); K = (K_p (NQ x NQ), K_d (NQ x NQ)), row-major */
static PyObject *pd(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 2) { PyErr_SetString(PyExc_TypeError, "pd() takes 2 arguments"); return NULL; }
    Py_buffer ob, kb;
    if (!take1(a[0], &ob, NOUT + NQ, PY_SSIZE_T_MAX, 1)) return PyLong_FromLong(1);
    if (!take1(a[1], &kb, 2 * NQ * NQ, 2 * NQ * NQ, 0)) {
        PyBuffer_Release(&ob);
        return PyLong_FromLong(1);
    }
    double *o = (double *)ob.buf;
    const double *Kp = (const double *)kb.buf, *Kd = Kp + NQ * NQ, *R2 = o + R2_0;
    double x[NQ], y[NQ];
    Py_ssize_t i, k;
    for (i = 0; i < NQ; i++) {
        x[i] = R2[2 * i] * (o[Z_0] - o[U_0]) + R2[2 * i + 1] * (o[Z_0 + 1] - o[U_0 + 1]);
        y[i] = R2[2 * i] * o[ZD_0] + R2[2 * i + 1] * o[ZD_0 + 1];
    }
    for (i = 0; i < NQ; i++) {
        double acc = 0.0;
        for (k = 0; k < NQ; k++) acc += Kp[i * NQ + k] * x[k] + Kd[i * NQ + k] * y[k];
        o[NOUT + i] = acc;
    }
    PyBuffer_Release(&kb);
    PyBuffer_Release(&ob);
    return PyLong_FromLong(0);
}

/* F, phi and beta_hat_dot (what post writes) from the regressor products by the recursion
   of _TREE, after run_pre filled o; q, qd: q and qdot.  pp = [l, basis, adaptive,
   has_beta0, ke_matrix, rho, eps, P (lf x l) | -, beta0 (l) | -, Gamma (l x l) | -,
   K_e (NQ x NQ) | -], lf = 10 (bodies) the width of the full regressor, Phi1 = Phi P */
static int tree_post(const double *q, const double *qd, PyObject *oa, PyObject *pa, PyObject *ta,
                     PyObject *ma)
{
    Py_buffer pb, ob, tb;
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(ma, m, NQ);
    if (nj < 0) return 1;
    const Py_ssize_t lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    if (!take1(pa, &pb, 7, PY_SSIZE_T_MAX, 0)) return 1;
    const double *p = (const double *)pb.buf;
    if (!(p[0] >= 1.0 && p[0] <= (double)lf && p[0] == floor(p[0]))) {
        PyBuffer_Release(&pb); return 1;
    }
    const Py_ssize_t l = (Py_ssize_t)p[0];
    const int basis = p[1] != 0.0, adaptive = p[2] != 0.0, hasb0 = p[3] != 0.0, kem = p[4] != 0.0;
    const double rho = p[5], eps = p[6];
    const Py_ssize_t oP = 7, ob0 = oP + (basis ? lf * l : 0), oG = ob0 + (hasb0 ? l : 0);
    const Py_ssize_t oK = oG + (adaptive ? l * l : 0), need = oK + (kem ? NQ * NQ : 0);
    if (pb.len / 8 != need || (!basis && l != lf)) {
        PyBuffer_Release(&pb); return 1;
    }
    const double *P = p + oP, *beta0 = p + ob0, *Gam = p + oG, *Ke = p + oK;
    if (!take1(oa, &ob, NOUT + NQ + 2 * l, PY_SSIZE_T_MAX, 1)) {
        PyBuffer_Release(&pb); return 1;
    }
    const double *theta = NULL;
    if (adaptive) {
        if (!take1(ta, &tb, l, l, 0)) {
            PyBuffer_Release(&ob); PyBuffer_Release(&pb); return 1;
        }
        theta = (const double *)tb.buf;
    }
    double *o = (double *)ob.buf;
    const double *r = o + R2UT_0, *fr = o + FREST_0;
    double *F = o + NOUT, *phi = F + NQ, *bhd = phi + l;
    double vr[NQ], ar[NQ], Fa[NQ];
    Py_ssize_t i, j, k;
    for (i = 0; i < NQ; i++) {  /* v_r and a_r back from the two passes' arguments */
        vr[i] = 0.5 * (o[W1_0 + i] / PHI_VSCALE - o[W2_0 + i]);
        ar[i] = o[A1_0 + i] / PHI_ASCALE;
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf], wf[lf], wv[l], th[l], thf[lf];
    sl_forward(m, nj, q, qd, vr, ar, Rs, ts, Ys);
    sl_transpose(m, nj, Rs, ts, Ys, r, wf);  /* w = Phi1^T r = P^T (Phi^T r) */
    if (basis) {
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (k = 0; k < lf; k++)
            for (j = 0; j < l; j++) wv[j] += P[k * l + j] * wf[k];
    } else {
        for (j = 0; j < l; j++) wv[j] = wf[j];
    }
    law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
    if (basis) {
        for (k = 0; k < lf; k++) {
            double s = 0.0;
            for (j = 0; j < l; j++) s += P[k * l + j] * th[j];
            thf[k] = s;
        }
    } else {
        for (j = 0; j < l; j++) thf[j] = th[j];
    }
    sl_apply(m, nj, NQ, Rs, ts, Ys, thf, Fa);  /* Phi1 theta = Phi (P theta) */
    law_finish(Fa, fr, kem ? Ke : NULL, r, adaptive ? Gam : NULL, wv, l, F, bhd);
    /* a non-finite result (e.g. a NaN in beta_hat) goes to the Python path: there, as a
       matrix product, it reaches every entry of F */
    int status = 0;
    for (i = 0; i < NQ + 2 * l; i++) if (!isfinite(F[i])) status = 2;
    if (adaptive) PyBuffer_Release(&tb);
    PyBuffer_Release(&ob); PyBuffer_Release(&pb);
    return status;
}

/* tick(q, qdot, y_d, u_d1, u_d2, eta, gains, o, pp, theta, mdl) -> 0 | 1 | 2: pre, then
   tree_post: the whole tick in one call, no Pinocchio call */
static PyObject *tick(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 11) { PyErr_SetString(PyExc_TypeError, "tick() takes 11 arguments"); return NULL; }
    double qq[2 * NQ];
    int status = run_pre(a, Py_None, qq);
    if (status == 0) status = tree_post(qq, qq + NQ, a[7], a[8], a[9], a[10]);
    return PyLong_FromLong(status);
}
"""


def _gather(pyname: str, fn: CFunction, segments: tuple[tuple[int, ...], ...]) -> str:
    """C of ``pyname(buf_1, …, buf_k, out) -> status`` calling ``fn``.

    ``fn``'s input is ``buf_i[off_i : off_i + count_i]`` (``segments``: ``(off, count)``
    or ``(off, count, size)``) concatenated; each buffer is any C-contiguous float64
    array of exactly ``size`` (default ``off + count``) entries, ``out`` a writable one
    of exactly ``fn.n_out`` entries.  Status: 0 done; 1 an argument is not such an array (nothing
    written); 2 a non-finite output.
    """
    k = len(segments)
    lines = [
        f"static PyObject *{pyname}(PyObject *self, PyObject *const *a, Py_ssize_t na)",
        "{",
        "    (void)self;",
        f"    if (na != {k + 1}) {{",
        f'        PyErr_SetString(PyExc_TypeError, "{pyname}() takes {k + 1} arguments");',
        "        return NULL;",
        "    }",
        f"    Py_buffer b[{k + 1}];",
        f"    double in[{max(fn.n_in, 1)}];",
        "    int i, status = 0;",
    ]
    pos = 0
    for i, seg in enumerate(segments):
        off, count = seg[0], seg[1]
        size = seg[2] if len(seg) > 2 else off + count  # the buffer's exact length
        if not 0 <= off <= off + count <= size:
            raise TranslationError(f"segment {seg} of {pyname} is not inside its buffer")
        lines += [
            f"    if (!takeN(a[{i}], &b[{i}], {size}, 0)) {{",
            f"        for (i = 0; i < {i}; i++) PyBuffer_Release(&b[i]);",
            "        return PyLong_FromLong(1);",
            "    }",
            f"    memcpy(in + {pos}, (const double *)b[{i}].buf + {off}, {count} * sizeof(double));",
        ]
        pos += count
    lines += [
        f"    if (!take1(a[{k}], &b[{k}], {fn.n_out}, {fn.n_out}, 1)) {{",
        f"        for (i = 0; i < {k}; i++) PyBuffer_Release(&b[i]);",
        "        return PyLong_FromLong(1);",
        "    }",
        f"    double *out = (double *)b[{k}].buf;",
        f"    {fn.name}(in, out);",
        f"    for (i = 0; i < {fn.n_out}; i++) if (!isfinite(out[i])) status = 2;",
        f"    for (i = 0; i <= {k}; i++) PyBuffer_Release(&b[i]);",
        "    return PyLong_FromLong(status);",
        "}",
    ]
    if pos != fn.n_in:
        raise TranslationError(f"{fn.name} takes {fn.n_in} inputs, the segments give {pos}")
    return "\n".join(lines) + "\n"


def _module_source(parts: list[str], methods: list[str]) -> str:
    table = "".join(
        f'    {{"{m}", (PyCFunction)(void (*)(void)){m}, METH_FASTCALL, NULL}},\n' for m in methods
    )
    tail = (
        "static PyMethodDef methods[] = {\n" + table + "    {NULL, NULL, 0, NULL}};\n"
        'static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "@MODNAME@", NULL, -1, methods};\n'
        "PyMODINIT_FUNC PyInit_@MODNAME@(void) { return PyModule_Create(&moddef); }\n"
    )
    return "\n".join([_PRELUDE, *parts, tail])


class Functions:
    """Compiled functions of one generated source, as attributes (see :func:`load_functions`)."""

    def __init__(self, module: ModuleType, functions: dict[str, CFunction]) -> None:
        self.module = module
        self.functions = functions
        for name in functions:
            setattr(self, name, getattr(module, name))


def functions_source(
    src: str, segments: dict[str, tuple[tuple[int, ...], ...]] | None = None
) -> tuple[str, dict[str, CFunction]]:
    """The C extension source of every function of ``src`` (see :func:`load_functions`)."""
    fns = to_c(src)
    segments = segments or {}
    parts = [fn.code for fn in fns.values()]
    parts += [_gather(name, fn, segments.get(name, ((0, fn.n_in),))) for name, fn in fns.items()]
    return _module_source(parts, list(fns)), fns


def load_functions(
    src: str, segments: dict[str, tuple[tuple[int, ...], ...]] | None = None
) -> Functions | None:
    """Every function of the generated Python ``src``, compiled: ``f(buf_1, …, buf_k, out)
    -> status`` (0 done, 1 an argument rejected, 2 a non-finite output).

    ``segments[name]`` says which part of each buffer feeds the inputs (default: one
    buffer holding all of them).  None when the code cannot be compiled here (see the
    module docstring) or ``NHMF_NATIVE=0``.  Raises :class:`~nhmf.errors.
    TranslationError` for code outside :func:`to_c`'s grammar.
    """
    if not enabled():
        return None
    c_src, fns = functions_source(src, segments)
    module = _build(c_src, "fn")
    return None if module is None else Functions(module, fns)


#: Pinocchio joint models the recursive regressor knows: 0 revolute, 1 prismatic (the
#: axis is read from the joint's motion subspace S)
_TREE_JOINTS: dict[str, int] = {
    **dict.fromkeys(
        (
            "RX",
            "RY",
            "RZ",
            "RUBX",
            "RUBY",
            "RUBZ",
            "RevoluteUnaligned",
            "RevoluteUnboundedUnaligned",
        ),
        0,
    ),
    **dict.fromkeys(("PX", "PY", "PZ", "PrismaticUnaligned"), 1),
}
#: the most joints the compiled recursion takes (its arrays live on the C stack)
MAX_TREE_JOINTS = 64


def tree(model: Any, first_body: int) -> np.ndarray | None:
    """The description of a Pinocchio ``model`` that the compiled recursive regressor reads.

    ``[nj, first_body, nv, gravity (linear, angular)]`` then, per joint j = 1…nj, its
    parent, kind (0 revolute, 1 prismatic), coordinate index (``idx_v``), axis (3, in the
    joint's frame), placement in the parent (rotation, row-major, and translation).  Bodies
    ``first_body``… carry the parameters (Pinocchio's ``toDynamicParameters`` order, ten
    each).  None when a joint is not a one-axis revolute or prismatic joint (the tick
    then uses Pinocchio's regressor), or the model has more than
    :data:`MAX_TREE_JOINTS` joints or not one coordinate per joint.
    """
    import pinocchio as pin

    nj = model.njoints - 1
    if not 1 <= first_body <= nj <= MAX_TREE_JOINTS or model.nv != nj:
        return None
    names = [model.joints[j].shortname().removeprefix("JointModel") for j in range(1, nj + 1)]
    kinds = [_TREE_JOINTS.get(name, -1) for name in names]
    if min(kinds) < 0:
        return None
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    g = model.gravity
    rows: list[float] = [nj, first_body, model.nv, *g.linear, *g.angular]
    for j, kind in enumerate(kinds, start=1):
        S = np.asarray(data.joints[j].S, dtype=float).ravel()  # (linear, angular)
        ax, off = (S[3:], S[:3]) if kind == 0 else (S[:3], S[3:])
        if S.shape != (6,) or np.any(off != 0.0):
            return None
        M = model.jointPlacements[j]
        rows += [model.parents[j], kind, model.joints[j].idx_v, *ax]
        rows += [*M.rotation.ravel(), *M.translation]
    arr = np.array(rows, dtype=float)
    return arr if np.isfinite(arr).all() else None


def load_tree() -> ModuleType | None:
    """The compiled recursive regressor alone (what the compiled tick runs), or None.

    - ``products(q, qdot, v_r, a_r, r, theta, mdl, out)``: out = (Φᵀr, Φθ);
    - ``regressor(q, qdot, v_r, a_r, mdl, out)``: out = Φ (n × 10·bodies, row-major);

    Φ = Φ(q, q̇, v_r, a_r) of eq. (3) for the model ``mdl`` (:func:`tree`), q in world
    coordinates (angles, not Pinocchio's cos/sin).  Status: 0 done (values are not
    checked: a NaN reaches the outputs that depend on it, not the structural zeros of Φ);
    1 an argument is not a 1-D float64 array of the right size (Φ:
    any C-contiguous shape with n · 10 · bodies entries) or ``mdl`` is not a valid
    description — nothing written.
    """
    if not enabled():
        return None
    return _build(_module_source([_TREE], ["products", "regressor"]), "tree")


#: per model: its last tree description and whether it passed the check (:func:`model_tree`)
_TREES: weakref.WeakKeyDictionary[Any, tuple[np.ndarray, bool]] = weakref.WeakKeyDictionary()


def _agrees(model: Any, products: Any, mdl: np.ndarray) -> bool:
    """Whether ``products`` with ``mdl`` give Pinocchio's Φᵀr and Φθ (``model._phi``) on
    three seeded random states, to 1e-9 relative."""
    rng = np.random.default_rng(20031)
    n, data = model.n, model.model.createData()  # not the model's: another thread may tick
    for _ in range(3):
        q, qd, vr, ar, r = rng.normal(size=(5, n))
        q_pin, _ = model.to_pinocchio(q)
        Phi = model._phi(q_pin, qd, vr, ar, data)
        theta = rng.normal(size=Phi.shape[1])
        out = np.empty(Phi.shape[1] + n)
        ref = np.concatenate([Phi.T @ r, Phi @ theta])
        scale = 1.0 + np.abs(Phi).max() * (1.0 + np.abs(r).sum() + np.abs(theta).sum())
        if products(q, qd, vr, ar, r, theta, mdl, out) != 0:
            return False
        if not np.abs(out - ref).max() <= 1e-9 * scale:
            return False
    return True


def model_tree(model: Any, products: Any) -> np.ndarray | None:
    """:func:`tree` of a :class:`nhmf.model.PlanarBaseModel`, once it has been checked.

    The check: on three seeded random states, the compiled ``products`` agree with
    Pinocchio's Φ (``model._phi``) to 1e-9 relative; otherwise (a joint convention this
    module gets wrong) a :class:`~nhmf.errors.PerformanceWarning` and None, so the tick
    keeps Pinocchio's regressor.  The description is read from the Pinocchio model at
    every call (a controller's construction) and checked again when it changed (joint
    placements, axes, gravity); a controller keeps the one it was built with.
    """
    from .model import _FIRST_BODY_JOINT

    mdl = tree(model.model, _FIRST_BODY_JOINT)
    if mdl is None:
        return None
    with _LOCK:
        known = _TREES.get(model)
    if known is not None and np.array_equal(known[0], mdl):
        return known[0] if known[1] else None
    ok = _agrees(model, products, mdl)
    mdl.flags.writeable = False  # shared by the model's controllers
    with _LOCK:
        _TREES[model] = (mdl, ok)
    if not ok:  # attributed to this line: shown once per model name and process
        warnings.warn(
            f"nhmf's compiled recursive regressor disagrees with Pinocchio's regressor on "
            f"{model.name!r} (a defect in nhmf.native; please report it): its controllers "
            "run the compiled tick around Pinocchio's two regressor passes instead (same "
            "results, slower)",
            PerformanceWarning,
            stacklevel=1,
        )
        return None
    return mdl


@dataclass(frozen=True)
class NativeTick:
    """The compiled tick of one :class:`nhmf.fused.FusedTick`.

    ``pre(q, qdot, y_d, u_d1, u_d2, eta, gains, o, qmap)`` evaluates the generated
    function into ``o[:n_out]`` (the regressor arguments w₁, a₁, w₂ among them: the
    caller passes views of ``o`` to Pinocchio, so each tick owns its memory and threads
    do not collide) and, with a ``qmap``, Pinocchio's q (cos/sin of continuous joints);
    ``post(Y1, Y2, o, pp, theta)`` writes F, φ and β̂̇ after them from the two regressor
    passes ``Y1``, ``Y2`` (layout: :meth:`RobustMotionForceController._setup_native`).
    ``tick(q, qdot, y_d, u_d1, u_d2, eta, gains, o, pp_tree, theta, mdl)`` is the whole
    tick in one call: ``pre``, then Φ₁ᵀR₂ũ and Φ₁θ by the recursion of :func:`tree`
    instead of the regressor matrices.  All return 0 when they wrote a result, else
    nonzero (then the Python path runs).  ``kernel(in, out)`` is the translated function
    alone, ``products`` the recursion alone (see :func:`load_tree`).
    """

    module: ModuleType
    n_in: int
    n_out: int
    pre: Any
    post: Any
    pd: Any
    kernel: Any
    tick: Any
    products: Any


def tick_source(fused_tick: Any) -> str | None:
    """The C source of the extension for ``fused_tick`` (None: not translatable)."""
    lay = fused_tick.layout
    try:
        fn = to_c(fused_tick.source)["tick"]
    except (TranslationError, KeyError, SyntaxError):
        return None
    N, n = lay.N, lay.n
    if fn.n_in != 2 * N + 3 * n + 5 or fn.n_out != lay.index("w2") + N:
        return None
    from .model import PHI_ASCALE, PHI_VSCALE

    defs = {
        "NQ": N,
        "NCH": n,
        "NIN": fn.n_in,
        "NOUT": fn.n_out,
        "NCHART": lay.n_chart,
        "CHART0": lay.index("chart") if lay.n_chart else 0,
        "W1_0": lay.index("w1"),
        "A1_0": lay.index("a1"),
        "W2_0": lay.index("w2"),
        "R2UT_0": lay.index("r2ut"),
        "R2_0": lay.index("R2"),
        "U_0": lay.index("u"),
        "Z_0": lay.index("z"),
        "ZD_0": lay.index("z_dot"),
        "FREST_0": lay.index("frest"),
        "PHI_VSCALE": repr(PHI_VSCALE),
        "PHI_ASCALE": repr(PHI_ASCALE),
    }
    head = "\n".join(f"#define {k} {v}" for k, v in defs.items())
    kernel = _gather("kernel", fn, ((0, fn.n_in),))
    methods = ["pre", "post", "pd", "kernel", "tick", "products"]
    return _module_source([head, fn.code, _TREE, _TICK, kernel], methods)


def load_tick(fused_tick: Any) -> NativeTick | None:
    """The compiled :class:`NativeTick` of ``fused_tick``, or None (see the module doc)."""
    if fused_tick is None or not enabled():
        return None
    src = tick_source(fused_tick)
    if src is None:
        return None
    module = _build(src, "tick")
    if module is None:
        return None
    lay = fused_tick.layout
    return NativeTick(
        module=module,
        n_in=2 * lay.N + 3 * lay.n + 5,
        n_out=lay.index("w2") + lay.N,
        pre=module.pre,
        post=module.post,
        pd=module.pd,
        kernel=module.kernel,
        tick=module.tick,
        products=module.products,
    )


def load_plant(fused_plant: Any) -> Functions | None:
    """The compiled ``kin``, ``dyn``, ``advance`` (and ``wdyn``) of a :class:`nhmf.fused.FusedPlant`.

    Arguments (C-contiguous float64 arrays; the last one is written), with
    n_k = N (4 + m) + N r:

    - ``kin(q (N), v (2), k)`` with k = (q̇ (N), R (2N), Ṙv (N), J (mN), B (Nr));
    - ``dyn(k, D (N×N), h (N), F_m (N), c = (λ_d (m), K(I+K)⁻¹ (m×m)), R₂ (N×2), u (2),
      z (2), out)`` with out = (v̇ (2), F (N), λ (m), ½(R₂ũ)ᵀD(R₂ũ));
    - ``wdyn(k, D, h, F_m, k, τ_max (r), R₂, u, z, out)`` with out = (v̇ (2), τ (r), λ (m),
      ½(R₂ũ)ᵀD(R₂ũ)), when the plant has a wheel-actuated step;
    - ``advance(q (N), k, v (2), v̇ (2), (h,), out)`` with out = (q⁺ (N), v⁺ (2)).
    """
    if fused_plant is None or not enabled():
        return None
    N, m, r = fused_plant.N, fused_plant.m, fused_plant.r
    n_k = N * (4 + m) + N * r
    segments: dict[str, tuple[tuple[int, ...], ...]] = {
        "kin": ((0, N), (0, 2)),
        "dyn": (
            (N, 3 * N + m * N, n_k),
            (0, N * N),
            (0, N),
            (0, N),
            (0, m + m * m),
            (0, 2 * N),
            (0, 2),
            (0, 2),
        ),
        "advance": ((0, N), (N, 2 * N, n_k), (0, 2), (0, 2), (0, 1)),
    }
    if r:
        segments["wdyn"] = (
            (N, 3 * N + m * N, n_k),
            (0, N * N),
            (0, N),
            (0, N),
            (N * (4 + m), N * r, n_k),
            (0, r),
            (0, 2 * N),
            (0, 2),
            (0, 2),
        )
    try:
        return load_functions(fused_plant.source, segments)
    except (TranslationError, SyntaxError):
        return None
