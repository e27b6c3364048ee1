r"""Generated code compiled to C: the control tick without the interpreter in the loop.

:mod:`nhmf.fused` writes straight-line Python (scalar assignments, ``+ - * / **``,
``sin``/``cos``/``tan``/…) for the chained-form part of a tick and for the plant's step.
This module translates that code to C (:func:`to_c`, one ``static void f(const double
*in, double *out)`` per function), wraps it in a small CPython extension together with
the rest of the tick's arithmetic (the regressor's column selection, the robust term
:math:`\varphi = -\rho\, w/(\lVert w\rVert + \varepsilon)` of eq. (16), F of eq. (15),
the adaptive :math:`\dot{\hat\beta}` of Remark 4), compiles it with the machine's C
compiler and loads it.  What stays in Python per tick: the two Pinocchio regressor calls
(the floor) and two calls into the extension (``pre`` before them, ``post`` after).

Everything here is an accelerator.  The compiled functions *return a status* instead of
raising: anything unexpected (an input that is not a 1-D float64 array of the right
length, a non-finite result, a point outside the chart) sends the caller to the Python
path, which gives the documented errors.  Without a compiler, without the Python
headers, or with ``NHMF_NATIVE=0``, :func:`load_tick`, :func:`load_plant` and
:func:`load_functions` return ``None`` and the Python paths run unchanged; a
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
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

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
    from .backstepping import cache_dir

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
                cache_dir() / "native",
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
    import uuid

    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}")
    fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, mode)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _compile_and_load(
    c_text: str,
    modname: str,
    cc: list[str],
    flags: list[str],
    include: str,
    root: Path,
    suffix: str,
) -> ModuleType:
    path = root / f"{modname}{suffix}"
    check = root / f"{modname}.sha256"
    try:
        ok = check.read_text().strip() == hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        ok = False
    if ok:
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
        out = workdir / path.name
        cmd = [*cc, *flags, "-I", include, str(src), "-o", str(out), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise _Unavailable(f"{cc[0]} failed to run: {exc}") from exc
        if proc.returncode != 0:
            raise _Unavailable(
                f"{' '.join(cc)} exited with {proc.returncode}: {proc.stderr[-400:]}"
            )
        try:  # into the cache: the module first, then its checksum (both renamed)
            root.mkdir(parents=True, exist_ok=True)
            data = out.read_bytes()
            _write_new(path, data, 0o755)
            _write_new(check, (hashlib.sha256(data).hexdigest() + "\n").encode(), 0o644)
            where = path
        except OSError:  # a read-only cache: use the private copy
            where = out
        return _load_file(modname, where)
    except (OSError, ImportError) as exc:
        raise _Unavailable(f"building {modname}: {exc}") from exc
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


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
/* pre(q, qdot, y_d, u_d1, u_d2, eta, gains, o, qmap) -> 0 | 1 (inputs) | 2 (result).
   qmap: None, or (nq, offset, (kind, index) * nq): Pinocchio's q written into
   o[offset:offset + nq], entry i = q[index] (kind 0), cos q[index] (1), sin q[index] (2) */
static PyObject *pre(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 9) { PyErr_SetString(PyExc_TypeError, "pre() takes 9 arguments"); return NULL; }
    Py_buffer b[7];
    const Py_ssize_t lo[7] = {NQ, NQ, NCH, NCH, 2, NCH + 2, NOUT};
    const Py_ssize_t hi[7] = {NQ, NQ, NCH, PY_SSIZE_T_MAX, PY_SSIZE_T_MAX, NCH + 2,
                              PY_SSIZE_T_MAX};
    PyObject *objs[7] = {a[0], a[1], a[2], a[3], a[4], a[6], a[7]};
    int k;
    for (k = 0; k < 7; k++) {
        if (!take1(objs[k], &b[k], lo[k], hi[k], k == 6)) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double eta = PyFloat_AsDouble(a[5]);
    if (eta == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
        return PyLong_FromLong(1);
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
    int status = 0;
    for (k = 0; k < NOUT; k++) if (!isfinite(o[k])) status = 2;
    for (k = 0; k < NCHART; k++) if (!(o[CHART0 + k] > 0.0)) status = 2;
    if (a[8] != Py_None) {
        Py_buffer mb;
        const double *q = (const double *)b[0].buf;
        const Py_ssize_t no = b[6].len / 8;
        if (!take1(a[8], &mb, 2, PY_SSIZE_T_MAX, 0)) {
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
    return PyLong_FromLong(status);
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
        double nw = 0.0;
        for (j = 0; j < l; j++) nw += wv[j] * wv[j];
        const double den = sqrt(nw) + eps;
        for (j = 0; j < l; j++) phi[j] = den > 0.0 ? wv[j] * (-rho / den) : 0.0;
        for (j = 0; j < l; j++) th[j] = adaptive ? theta[j] : (hasb0 ? beta0[j] + phi[j] : phi[j]);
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
        double nw = 0.0;
        for (j = 0; j < l; j++) nw += wv[j] * wv[j];
        const double den = sqrt(nw) + eps;
        for (j = 0; j < l; j++) phi[j] = den > 0.0 ? wv[j] * (-rho / den) : 0.0;
        for (j = 0; j < l; j++) th[j] = adaptive ? theta[j] : (hasb0 ? beta0[j] + phi[j] : phi[j]);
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
    for (i = 0; i < NQ; i++) F[i] = Fa[i] + fr[i];
    if (kem)
        for (i = 0; i < NQ; i++) {
            double acc = 0.0;
            for (k = 0; k < NQ; k++) acc += Ke[i * NQ + k] * r[k];
            F[i] -= acc;
        }
    for (j = 0; j < l; j++) {  /* beta_hat_dot = -Gamma w (zeros for the robust law) */
        double acc = 0.0;
        if (adaptive) for (k = 0; k < l; k++) acc += Gam[j * l + k] * wv[k];
        bhd[j] = -acc;
    }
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


@dataclass(frozen=True)
class NativeTick:
    """The compiled tick of one :class:`nhmf.fused.FusedTick`.

    ``pre(q, qdot, y_d, u_d1, u_d2, eta, gains, o, qmap)`` evaluates the generated
    function into ``o[:n_out]`` (the regressor arguments w₁, a₁, w₂ among them: the
    caller passes views of ``o`` to Pinocchio, so each tick owns its memory and threads
    do not collide) and, with a ``qmap``, Pinocchio's q (cos/sin of continuous joints); ``post(Y1, Y2, o, pp, theta)`` writes F, φ and β̂̇ after them (layout:
    :meth:`RobustMotionForceController._setup_native`).  Both return 0 when they
    wrote a result, else nonzero (then the Python path runs).  ``kernel(in, out)`` is
    the translated function alone (a status, as :func:`load_functions`).
    """

    module: ModuleType
    n_in: int
    n_out: int
    pre: Any
    post: Any
    pd: Any
    kernel: Any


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
    }
    head = "\n".join(f"#define {k} {v}" for k, v in defs.items())
    kernel = _gather("kernel", fn, ((0, fn.n_in),))
    return _module_source([head, fn.code, _TICK, kernel], ["pre", "post", "pd", "kernel"])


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
    )


def load_plant(fused_plant: Any) -> Functions | None:
    """The compiled ``kin``, ``dyn`` and ``advance`` of a :class:`nhmf.fused.FusedPlant`.

    Arguments (C-contiguous float64 arrays; the last one is written):

    - ``kin(q (N), v (2), k)`` with k = (q̇ (N), R (2N), Ṙv (N), J (mN));
    - ``dyn(k, D (N×N), h (N), F_m (N), c = (λ_d (m), K(I+K)⁻¹ (m×m)), R₂ (N×2), u (2),
      z (2), out)`` with out = (v̇ (2), F (N), λ (m), ½(R₂ũ)ᵀD(R₂ũ));
    - ``advance(q (N), k, v (2), v̇ (2), (h,), out)`` with out = (q⁺ (N), v⁺ (2)).
    """
    if fused_plant is None or not enabled():
        return None
    N, m = fused_plant.N, fused_plant.m
    segments: dict[str, tuple[tuple[int, ...], ...]] = {
        "kin": ((0, N), (0, 2)),
        "dyn": (
            (N, 3 * N + m * N),
            (0, N * N),
            (0, N),
            (0, N),
            (0, m + m * m),
            (0, 2 * N),
            (0, 2),
            (0, 2),
        ),
        "advance": ((0, N), (N, 2 * N, N * (4 + m)), (0, 2), (0, 2), (0, 1)),
    }
    try:
        return load_functions(fused_plant.source, segments)
    except (TranslationError, SyntaxError):
        return None
