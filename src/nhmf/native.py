r"""Generated code compiled to C: the control tick without the interpreter in the loop.

:mod:`nhmf.backstepping` and :mod:`nhmf.fused` derive straight-line functions (the
embedded control law, the chained-form part of a tick, the plant's step) once, as sympy
expressions, and print them both as Python and, with sympy's C99 printer, as C
(:mod:`nhmf.codegen`: one ``static void k_f(const double *in, double *out)`` per
function), among them the robust term φ of eq. (16) and the PD baseline's force,
printed from :func:`nhmf.controller.robust_term` and :func:`nhmf.baselines.pd_force`.
This module wraps the C in a small CPython extension together with the products
around them (the regressor products, F = Φ₁θ + … of eq. (15), the adaptive
:math:`\dot{\hat\beta} = -\Gamma w` of Remark 4; ``csrc/tick.c``), compiles it with the machine's C
compiler and loads it.

The tick needs Φ₁ only through two products, :math:`w = \Phi_1^T R_2\tilde u` and
:math:`\Phi_1\theta`.  For a model of one-axis revolute and prismatic joints
(:func:`tree`) the extension computes both by one recursion over the joints, O(n),
without forming Φ (the Slotine–Li form of the Newton–Euler equations, with the
Christoffel C; see the comment at the top of ``csrc/tree.c``): a tick is then a single call into the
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
from typing import Any

import numpy as np

from .codegen import CFunction
from .errors import PerformanceWarning, TranslationError


def _csource(name: str) -> str:
    """The hand-written C file ``name`` of the package's ``csrc/`` folder."""
    return (Path(__file__).with_name("csrc") / name).read_text(encoding="utf-8")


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
    # evaluates each expression as sympy printed it (small integer powers expanded into
    # products by nhmf.codegen, within a few ulps of the Python path's pow())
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


def _build_or_raise(c_source: str, tag: str, includes: tuple[str, ...] = ()) -> ModuleType:
    # includes: further header folders (-I), part of the cache key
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
    flags = _flags() + [f"-I{d}" for d in includes]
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
_TREE = _csource("tree.c")


# ---------------------------------------------------------------------------- the tick
_PRELUDE = _csource("prelude.h")

_TICK = _csource("tick.c")

_LOOP = _csource("loop.c")

_MJLOOP = _csource("mjloop.c")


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
    functions: dict[str, CFunction], segments: dict[str, tuple[tuple[int, ...], ...]] | None = None
) -> str:
    """The C extension source of ``functions`` (see :func:`load_functions`)."""
    segments = segments or {}
    parts = [fn.code for fn in functions.values()]
    parts += [
        _gather(name, fn, segments.get(name, ((0, fn.n_in),))) for name, fn in functions.items()
    ]
    return _module_source(parts, list(functions))


def load_functions(
    functions: dict[str, CFunction], segments: dict[str, tuple[tuple[int, ...], ...]] | None = None
) -> Functions | None:
    """``functions`` (printed by :mod:`nhmf.codegen`), compiled: ``f(buf_1, …, buf_k, out)
    -> status`` (0 done, 1 an argument rejected, 2 a non-finite output) for each name.

    ``segments[name]`` says which part of each buffer feeds the inputs (default: one
    buffer holding all of them).  None when the code cannot be compiled here (see the
    module docstring) or ``NHMF_NATIVE=0``.
    """
    if not enabled() or not functions:
        return None
    module = _build(functions_source(functions, segments), "fn")
    return None if module is None else Functions(module, functions)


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
    passes ``Y1``, ``Y2`` (layout: :class:`nhmf.accel.FastTick`).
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


def _tick_parts(fused_tick: Any) -> list[str] | None:
    """The C of the tick of ``fused_tick`` (its #defines, the generated functions, the
    recursion and the drivers of ``csrc/tick.c``), or None (not translatable)."""
    lay = fused_tick.layout
    fns = getattr(fused_tick, "c_functions", {})
    fn, law_fn = fns.get("tick"), fns.get("law")
    phi_fn, pd_fn = fns.get("phi"), fns.get("pd")
    if fn is None or law_fn is None or phi_fn is None or pd_fn is None:
        return None
    N, n, na = lay.N, lay.n, lay.p - 2
    if fn.n_in != _tick_inputs(lay) or fn.n_out != lay.index("w2") + N:
        return None
    from .model import PHI_ASCALE, PHI_VSCALE

    defs = {
        "NQ": N,
        "NCH": n,
        "PP": lay.p,
        "NA": na,
        "NG": n + 2 + (1 if na else 0),
        "ROWLEN": 2 * n + 2 + 3 * na,
        "NIN": fn.n_in,
        "NOUT": fn.n_out,
        "NCHART": lay.n_chart,
        "CHART0": lay.index("chart") if lay.n_chart else 0,
        "W1_0": lay.index("w1"),
        "A1_0": lay.index("a1"),
        "W2_0": lay.index("w2"),
        "R2UT_0": lay.index("r2ut"),
        "R2_0": lay.index("R2"),
        "Y_0": lay.index("y"),
        "U_0": lay.index("u"),
        "Z_0": lay.index("z"),
        "ZD_0": lay.index("z_dot"),
        "FREST_0": lay.index("frest"),
        "ETAD_0": lay.index("eta_dot"),
        "V1_0": lay.index("V1"),
        "PHI_VSCALE": repr(PHI_VSCALE),
        "PHI_ASCALE": repr(PHI_ASCALE),
    }
    head = "\n".join(f"#define {k} {v}" for k, v in defs.items())
    kernel = _gather("kernel", fn, ((0, fn.n_in),))
    return [head, law_fn.code, fn.code, phi_fn.code, pd_fn.code, _TREE, _TICK, kernel]


_TICK_METHODS = ["pre", "post", "pd", "kernel", "tick", "products"]


def _tick_inputs(lay: Any) -> int:
    """The generated tick's inputs: (q, q̇, y_d, u_d1 …, u_d2, u̇_d2, η, k₀, k, k_e) and,
    with an arm of n_a = p − 2 joints, (k_a, q_a,d, q̇_a,d, q̈_a,d)."""
    na = lay.p - 2
    return 2 * lay.N + 3 * lay.n + 5 + (1 + 3 * na if na else 0)


def tick_source(fused_tick: Any) -> str | None:
    """The C source of the extension for ``fused_tick`` (None: not translatable)."""
    parts = _tick_parts(fused_tick)
    return None if parts is None else _module_source(parts, _TICK_METHODS)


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
        n_in=_tick_inputs(lay),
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
    if fused_plant is None or not enabled() or getattr(fused_plant, "p", 2) != 2:
        return None  # (an arm's plant, p > 2: the compiled loop's alone)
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
    functions = getattr(fused_plant, "c_functions", {})
    if set(functions) - set(segments) - set(_LOOP_ONLY) or not set(segments) <= set(functions):
        return None
    try:
        return load_functions({k: functions[k] for k in segments}, segments)
    except TranslationError:  # the segments do not fit the functions
        return None


#: the plant module's functions that only the compiled loop calls (printed by
#: :func:`nhmf.fused.loop_functions`)
_LOOP_ONLY = ("sensor", "box", "quant", "vel")


def _loop_parts(fused_tick: Any, fused_plant: Any, *, fric: Any = None) -> list[str] | None:
    """The C of the closed loop of ``fused_tick`` on ``fused_plant`` before the module's
    method table, or None (not translatable, or sizes that do not match); ``fric``: with
    the joint friction of :mod:`nhmf.friction` (``NFRIC``, ``k_fric``) in the form of
    this :class:`LoopFriction` (None: without)."""
    parts = _tick_parts(fused_tick)
    functions = getattr(fused_plant, "c_functions", {})
    need = {"kin", "dyn", "advance", *_LOOP_ONLY} | ({"wdyn"} if fused_plant.r else set())
    lay = fused_tick.layout
    if parts is None or not need <= set(functions) or fused_plant.N != lay.N:
        return None
    if getattr(fused_plant, "p", 2) != lay.p:
        return None
    N, m, r, p = fused_plant.N, fused_plant.m, fused_plant.r, lay.p
    defs = f"#define PM {m}\n#define PR {r}\n#define NK {N * (2 + p + m) + N * r}\n"
    defs += f"#define KB_B {N * (2 + p + m)}\n"  # where B starts in k_kin's output
    names = ("kin", "dyn", "wdyn", "advance", *_LOOP_ONLY)
    plant = [functions[name].code for name in names if name in need]
    if fric is not None:
        if not r:
            return None
        from .friction import c_function, damper_c_function

        # the wheels' columns (B's first r - n_a), or an arm's: every column of B
        nfr = r - (p - 2) if fric.columns is None else fric.columns
        if not 0 < nfr <= r:
            return None
        defs += f"#define NFRIC 1\n#define NFR {nfr}\n"
        plant.append(c_function(N, nfr, dry_rate=fric.dry_rate).code)
        if fric.implicit:  # the plant's lagged damper (nhmf.friction, "Stiff joints")
            defs += "#define NFIMP 1\n"
            plant.append(damper_c_function(N, nfr).code)
    return [*parts, defs, *plant, _LOOP]


@dataclass(frozen=True)
class LoopFriction:
    """The form of the compiled loop's joint friction (:mod:`nhmf.friction`): ``columns``,
    how many of B's first columns it acts through (None: the wheels'); ``dry_rate``, the
    law's :data:`nhmf.friction.DRY_RATES`; ``implicit``, the plant steps it as the lagged
    damper (``k_damp``)."""

    columns: int | None = None
    dry_rate: str = "measured"
    implicit: bool = False


def loop_source(
    fused_tick: Any, fused_plant: Any, *, fric: LoopFriction | None = None
) -> str | None:
    """The C source of the closed loop of ``fused_tick`` on ``fused_plant`` (see
    :func:`load_loop`), or None (not translatable, or sizes that do not match)."""
    parts = _loop_parts(fused_tick, fused_plant, fric=fric)
    return None if parts is None else _module_source(parts, ["run", "dh", *_TICK_METHODS])


def load_loop(
    fused_tick: Any, fused_plant: Any, *, fric: LoopFriction | None = None
) -> ModuleType | None:
    """The compiled closed loop of a tick and a plant step, or None.

    ``run(state, rows, rec, k0, count, last, gains, pp, mdl, pmdl, plan[, stages]) -> steps
    done`` runs steps of :func:`nhmf.simulate.simulate` (semi-implicit Euler; classical
    Runge–Kutta with ``stages``, the half-step samples) without returning to Python
    (layouts: the comments of ``csrc/loop.c``); ``dh(q, qdot, pmdl, theta, out)`` is the
    plant's D and h alone, by the recursion (for checking it against Pinocchio).
    The module holds the tick's functions too (``tick``, ``pre``, ...).
    """
    if fused_tick is None or fused_plant is None or not enabled():
        return None
    src = loop_source(fused_tick, fused_plant, fric=fric)
    return None if src is None else _build(src, "loop")


def mujoco_loop_source(fused_tick: Any, fused_plant: Any, headers: str) -> str | None:
    """The C source of :func:`load_mujoco_loop`'s module (None: not translatable);
    ``headers`` names the MuJoCo headers it is compiled with (a line of the source, so
    that other headers give another cached module)."""
    parts = _loop_parts(fused_tick, fused_plant)
    if parts is None or fused_plant.r != fused_tick.layout.p:
        return None  # (csrc/mjloop.c: two wheel motors, then one motor per arm joint)
    mj = [f"/* MuJoCo headers: {' '.join(headers.split())} */", _MJLOOP]
    return _module_source([*parts, *mj], ["mjrun", "mjversion", "run", "dh", *_TICK_METHODS])


def load_mujoco_loop(
    fused_tick: Any, fused_plant: Any, include: str, headers: str
) -> tuple[ModuleType | None, str]:
    """The closed loop of :func:`load_loop` with ``mjrun`` and ``mjversion`` added (the
    loop of :mod:`nhmf.plants.mujoco` stepping MuJoCo from C; layouts: the comments of
    ``csrc/mjloop.c``), compiled with the MuJoCo headers of folder ``include``
    (``headers``: their digest, see :func:`mujoco_loop_source`); (module, "") or
    (None, why not).  No warning here: the caller says what falls back."""
    if fused_tick is None or fused_plant is None or not enabled():
        return None, "NHMF_NATIVE=0" if not enabled() else "no generated code"
    src = mujoco_loop_source(fused_tick, fused_plant, headers)
    if src is None:
        return None, "the law or the plant has no C translation"
    try:
        return _build_or_raise(src, "mjloop", (include,)), ""
    except _Unavailable as exc:
        return None, str(exc)
