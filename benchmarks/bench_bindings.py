"""How compiled code is called: nhmf's CPython extension against cffi and numba.

    python benchmarks/bench_bindings.py [--out FILE.json]

One function of three inputs and three outputs (a·b, b·c, a·c) called 200,000 times:
through :mod:`nhmf.native` (the C of :mod:`nhmf.codegen`, four buffers), through cffi in
API mode (one ``ffi.from_buffer`` per array argument, and with pointers cast once) and as
a numba ``@njit`` function of the same Python; plus each one's import and first-use
time.  cffi and numba are not dependencies: ``pip install cffi numba`` to measure them
(else they are reported as missing).  The record of the decision is in
benchmarks/README.md; timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CALLS = 200_000


def _per_call(fn: Any) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(CALLS):
        fn()
    return (time.perf_counter() - t0) / CALLS * 1e6


def bench_native() -> dict[str, Any]:
    import sympy as sp

    from nhmf import codegen, native

    a, b, c = sp.symbols("a b c")
    f = codegen.Function("f3", ["a", "b", "c"])
    f.returns([a * b, b * c, a * c])
    t0 = time.perf_counter()
    fns = native.load_functions({"f3": f.c()}, {"f3": ((0, 1), (1, 1), (2, 1))})
    first = time.perf_counter() - t0
    if fns is None:
        return {"missing": "no C compiler"}
    x, o = np.ones(1), np.empty(3)
    return {"first_use_s": first, "call_us": _per_call(lambda: fns.f3(x, x, x, o))}


def bench_cffi() -> dict[str, Any]:
    if importlib.util.find_spec("cffi") is None:
        return {"missing": "pip install cffi"}
    t0 = time.perf_counter()
    from cffi import FFI

    imported = time.perf_counter() - t0
    ffi = FFI()
    ffi.cdef("int f3(const double *a, const double *b, const double *c, double *o);")
    ffi.set_source(
        "_nhmf_bench_cffi",
        "int f3(const double *a, const double *b, const double *c, double *o)"
        "{ o[0] = a[0]*b[0]; o[1] = b[0]*c[0]; o[2] = a[0]*c[0]; return 0; }",
        extra_compile_args=["-O3"],
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ffi.compile(tmpdir=tmp, verbose=False)
        sys.path.insert(0, tmp)
        try:
            mod = __import__("_nhmf_bench_cffi")
        finally:
            sys.path.remove(tmp)
        first = time.perf_counter() - t0
    lib, fb = mod.lib, mod.ffi.from_buffer
    x, o = np.ones(1), np.empty(3)
    px, po = mod.ffi.cast("double *", x.ctypes.data), mod.ffi.cast("double *", o.ctypes.data)
    return {
        "import_s": imported,
        "first_use_s": first,
        "call_us": _per_call(
            lambda: lib.f3(
                fb("double[]", x),
                fb("double[]", x),
                fb("double[]", x),
                fb("double[]", o, require_writable=True),
            )
        ),
        "call_cast_once_us": _per_call(lambda: lib.f3(px, px, px, po)),
    }


def bench_numba() -> dict[str, Any]:
    if importlib.util.find_spec("numba") is None:
        return {"missing": "pip install numba"}
    t0 = time.perf_counter()
    import numba

    imported = time.perf_counter() - t0

    def f3(a: Any, b: Any, c: Any, o: Any) -> int:
        o[0] = a[0] * b[0]
        o[1] = b[0] * c[0]
        o[2] = a[0] * c[0]
        return 0

    jf = numba.njit(f3)
    x, o = np.ones(1), np.empty(3)
    t0 = time.perf_counter()
    jf(x, x, x, o)
    first = time.perf_counter() - t0
    return {
        "import_s": imported,
        "first_use_s": first,
        "call_us": _per_call(lambda: jf(x, x, x, o)),
    }


def run_bench(*, quick: bool = False) -> dict[str, Any]:
    out = {"calls": CALLS}
    for name, fn in (("native", bench_native), ("cffi", bench_cffi), ("numba", bench_numba)):
        out[name] = fn()
        print(f"{name:7s} {out[name]}", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="JSON file to write")
    args = ap.parse_args()
    res = run_bench()
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
