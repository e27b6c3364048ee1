r"""Straight-line functions printed twice from the same sympy expressions.

The generated code of :mod:`nhmf.backstepping` (the embedded control law) and
:mod:`nhmf.fused` (the chained-form part of a tick, the plant's step) is a sequence of
assignments ``name = expression`` and one returned tuple.  A :class:`Function` collects
them once, as sympy expressions, and prints them with sympy's own printers: Python
(:func:`sympy.pycode`, run by the pure-Python path) and C99
(:class:`sympy.printing.c.C99CodePrinter`, compiled by :mod:`nhmf.native`).  Small
integer powers are expanded into products for C
(:func:`sympy.codegen.rewriting.create_expand_pow_optimization`), as Python's ``x**2``
is the correctly rounded ``x*x`` too.

The C form of a function ``f`` with arguments ``a_0 … a_{k-1}`` and outputs
``o_0 … o_{m-1}`` is ``static void k_f(const double *in, double *out)`` with
``in[i] = a_i`` and ``out[j] = o_j`` (:class:`CFunction`).  A generated Python module
carries the C text and sizes of its functions as ``C_FUNCTIONS`` (:func:`module_tail`),
so that a cached file holds both printings of one derivation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

#: the prefix of every C function (``k_law``, ``k_tick``, ``k_kin``, …)
PREFIX = "k_"


@dataclass(frozen=True)
class CFunction:
    """One printed C function: ``static void <name>(const double *in, double *out)``."""

    name: str
    n_in: int
    n_out: int
    code: str


@functools.lru_cache(maxsize=1)
def _printers() -> tuple[Any, Any, Any]:
    import sympy as sp
    from sympy.codegen.rewriting import create_expand_pow_optimization, optimize
    from sympy.printing.c import C99CodePrinter

    expand = create_expand_pow_optimization(16)
    c99 = C99CodePrinter()

    def c(expr: Any) -> str:
        return str(c99.doprint(optimize(sp.sympify(expr), [expand])))

    def py(expr: Any) -> str:
        return str(sp.pycode(expr, fully_qualified_modules=False))

    return py, c, sp


@dataclass
class Function:
    """A straight-line function under construction (see the module docstring).

    ``assign`` adds ``name = expr`` to both printings; ``python_only`` / ``c_only`` add
    text to one of them (an inlined body, a call into another C function); ``returns``
    ends the function.
    """

    name: str
    args: list[str]
    _py: list[str] = field(default_factory=list)
    _c: list[str] = field(default_factory=list)
    _outs: list[Any] | None = None

    def assign(self, name: str, expr: Any) -> None:
        py, c, _ = _printers()
        self._py.append(f"    {name} = {py(expr)}")
        self._c.append(f"    const double {name} = {c(expr)};")

    def assign_cse(self, named: list[tuple[str, Any]], prefix: str) -> dict[str, Any]:
        """Assign each (name, expr) of ``named`` after one common-subexpression
        elimination (temporaries ``prefix0``, ``prefix1``, …); returns name → its symbol,
        or the constant it folds to (then not assigned)."""
        _, _, sp = _printers()
        repl, reduced = sp.cse([e for _, e in named], symbols=sp.numbered_symbols(prefix))
        for sym, e in repl:
            self.assign(str(sym), e)
        out: dict[str, Any] = {}
        for (name, _), e in zip(named, reduced, strict=True):
            if e.is_Number:
                out[name] = e
            else:
                self.assign(name, e)
                out[name] = sp.Symbol(name)
        return out

    def python_only(self, lines: list[str]) -> None:
        self._py.extend(lines)

    def c_only(self, lines: list[str]) -> None:
        self._c.extend(lines)

    def returns(self, outputs: list[Any]) -> None:
        self._outs = list(outputs)

    def python(self) -> str:
        """``def name(args): … return (…,)``."""
        py, _, _ = _printers()
        if self._outs is None:
            raise ValueError(f"{self.name} has no return")  # pragma: no cover
        ret = "    return (" + ", ".join(py(e) for e in self._outs) + ",)"
        return "\n".join([f"def {self.name}({', '.join(self.args)}):", *self._py, ret]) + "\n"

    def c(self) -> CFunction:
        """The C99 function ``k_<name>`` (see the module docstring)."""
        _, c, _ = _printers()
        if self._outs is None:
            raise ValueError(f"{self.name} has no return")  # pragma: no cover
        head = [f"static void {PREFIX}{self.name}(const double *in, double *out)", "{"]
        head += [f"    const double {a} = in[{i}];" for i, a in enumerate(self.args)]
        tail = [f"    out[{j}] = {c(e)};" for j, e in enumerate(self._outs)]
        code = "\n".join([*head, *self._c, *tail, "}"]) + "\n"
        return CFunction(PREFIX + self.name, len(self.args), len(self._outs), code)


def module_tail(functions: list[CFunction]) -> str:
    """The ``C_FUNCTIONS`` assignment ending a generated Python module: name → (inputs,
    outputs, C text) of each function."""
    table = {f.name: (f.n_in, f.n_out, f.code) for f in functions}
    return f"\n\nC_FUNCTIONS = {table!r}\n"


def c_functions(namespace: dict[str, Any]) -> dict[str, CFunction]:
    """The :class:`CFunction` s of an executed generated module, by their Python name."""
    table = namespace.get("C_FUNCTIONS", {})
    return {
        name[len(PREFIX) :]: CFunction(name, n_in, n_out, code)
        for name, (n_in, n_out, code) in table.items()
    }
