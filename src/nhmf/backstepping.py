r"""The embedded control of eqs. (14), (17)–(19) for any chain length n ≥ 3 (p = 2).

The recursion (14) for α₃…α_n, the error s = e − α, the embedded control z (17), Λ (18),
η̇ (19), V₁ (25) and ż (for Φ₁(y, ẏ, z, ż)) are derived symbolically once per n with
sympy, simplified by common-subexpression elimination and compiled to one numeric
function (cached in memory per n).  With l = n − 2 and u_d1^{[i]} the i-th derivative
of u_d1:

.. math::

    \alpha_1 = \alpha_2 = 0,\quad \alpha_3 = -k_2 e_2 u_{d1}^{2l-1},\\
    \alpha_j = -s_{j-2} - k_{j-1} s_{j-1} u_{d1}^{2l-1}
       + \frac{1}{u_{d1}}\sum_{i=0}^{j-4} \frac{\partial\alpha_{j-1}}{\partial u_{d1}^{[i]}} u_{d1}^{[i+1]}
       + \sum_{i=2}^{j-2} \frac{\partial\alpha_{j-1}}{\partial e_i} e_{i+1} ,\\
    z_2 = u_{d2} - s_{n-1}u_{d1} - k_n s_n
       + \sum_{i=0}^{n-3}\frac{\partial\alpha_n}{\partial u_{d1}^{[i]}} u_{d1}^{[i+1]}
       + \sum_{i=2}^{n-1}\frac{\partial\alpha_n}{\partial e_i}\, u_{d1} e_{i+1}
       \quad(\text{erratum 2: the } u_{d1}\text{ factor}),

Λ and η̇ as in (18)–(19).  With these V̇₁ = −Σ_{i=2}^{n−1} k_i s_i² u_d1^{2l} − k_n s_n²
− k₀η² + ũᵀΛ holds exactly (eq. (27); tested for n = 3…6).  ż uses the chained
dynamics (9) with the measured u: ė₁ = u₁ − u_d1, ė_i = u₁y_{i+1} − u_d1 y_{d,i+1},
ė_n = u₂ − u_d2, so it needs u_d1^{[0…n−1]} and u̇_d2.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CacheWarning, SettingError, TrajectoryError


@dataclass(frozen=True)
class BacksteppingLaw:
    """The compiled embedded control for one n; call :meth:`evaluate`."""

    n: int
    _fn: Callable[..., Any]

    @property
    def derivatives_needed(self) -> int:
        """How many derivatives of u_d1 the law reads (u_d1^{[0]} … u_d1^{[n−1]})."""
        return self.n

    def evaluate(
        self,
        y: np.ndarray,
        y_d: np.ndarray,
        ud1: np.ndarray,
        ud2: np.ndarray,
        eta: float,
        u: np.ndarray,
        k0: float,
        k: np.ndarray,
    ) -> dict[str, Any]:
        """e, s, z, ż, Λ, η̇, V₁ at one state.

        ``ud1`` holds u_d1^{[0…n−1]}, ``ud2`` = (u_d2, u̇_d2), ``k`` = (k₁, …, k_n).
        """
        n = self.n
        if len(ud1) < n:
            raise TrajectoryError(
                f"the n = {n} law needs u_d1 and its first {n - 1} derivatives; "
                f"the trajectory gives {len(ud1) - 1}"
            )
        e = y - y_d
        out = self._fn(*e, *y, *ud1[:n], ud2[0], ud2[1], eta, u[0], u[1], k0, *k)
        s = np.array(out[:n], dtype=float)
        return {
            "e": e,
            "s": s,
            "z": np.array(out[n : n + 2], dtype=float),
            "z_dot": np.array(out[n + 2 : n + 4], dtype=float),
            "Lambda": np.array(out[n + 4 : n + 6], dtype=float),
            "eta_dot": float(out[n + 6]),
            "V1": float(out[n + 7]),
        }


def derive(n: int) -> dict[str, Any]:
    """The sympy expressions of the law for chain length ``n`` (see the module docstring)."""
    import sympy as sp

    if int(n) != n or n < 3:
        raise SettingError(f"the chained-form law needs n >= 3, got n = {n}")
    n = int(n)
    l = n - 2
    e = sp.symbols(f"e1:{n + 1}")
    y = sp.symbols(f"y1:{n + 1}")
    U = sp.symbols(f"U0:{n}")
    ud2, ud2dot, eta, u1, u2, k0 = sp.symbols("ud2 ud2dot eta u1 u2 k0")
    k = sp.symbols(f"k1:{n + 1}")
    ud1 = U[0]
    # 1-based lists: alpha[j], s[j]
    alpha: list[Any] = [sp.S(0)] * (n + 1)
    alpha[3] = -k[1] * e[1] * ud1 ** (2 * l - 1)
    for j in range(4, n + 1):
        a = alpha[j - 1]
        expr = -(e[j - 3] - alpha[j - 2]) - k[j - 2] * (e[j - 2] - alpha[j - 1]) * ud1 ** (
            2 * l - 1
        )
        expr += sum((sp.diff(a, U[i]) * U[i + 1] for i in range(j - 3)), sp.S(0)) / ud1
        expr += sum((sp.diff(a, e[i - 1]) * e[i] for i in range(2, j - 1)), sp.S(0))
        alpha[j] = expr
    s = [sp.S(0)] + [e[i - 1] - alpha[i] for i in range(1, n + 1)]
    an = alpha[n]
    z2 = (
        ud2
        - s[n - 1] * ud1
        - k[n - 1] * s[n]
        + sum((sp.diff(an, U[i]) * U[i + 1] for i in range(n - 2)), sp.S(0))
        + sum((sp.diff(an, e[i - 1]) * ud1 * e[i] for i in range(2, n)), sp.S(0))
    )
    z1 = ud1 + eta
    lam1 = k[0] * s[1] + sum((s[i] * y[i] for i in range(2, n)), sp.S(0))
    lam1 -= sum(
        (
            s[j] * sum((sp.diff(alpha[j], e[i - 1]) * y[i] for i in range(2, j)), sp.S(0))
            for j in range(3, n + 1)
        ),
        sp.S(0),
    )
    lam2 = s[n]
    eta_dot = -k0 * eta - lam1
    V1 = (sum((s[i] ** 2 for i in range(2, n + 1)), sp.S(0)) + k[0] * s[1] ** 2 + eta**2) / 2
    # time derivatives along (9) with the measured u and the desired (12)
    e_dot = (
        [u1 - ud1]
        + [u1 * y[i + 1] - ud1 * (y[i + 1] - e[i + 1]) for i in range(1, n - 1)]
        + [u2 - ud2]
    )

    def ddt(expr: Any) -> Any:
        out = sum((sp.diff(expr, e[i]) * e_dot[i] for i in range(n)), sp.S(0))
        out += sum((sp.diff(expr, U[i]) * U[i + 1] for i in range(n - 1)), sp.S(0))
        out += sp.diff(expr, ud2) * ud2dot + sp.diff(expr, eta) * eta_dot
        return out

    return {
        "args": [*e, *y, *U, ud2, ud2dot, eta, u1, u2, k0, *k],
        "alpha": alpha[1:],
        "s": s[1:],
        "z": [z1, z2],
        "z_dot": [ddt(z1), ddt(z2)],
        "Lambda": [lam1, lam2],
        "eta_dot": eta_dot,
        "V1": V1,
    }


def generate_source(n: int) -> str:
    """Python source of ``law(<args>) -> tuple`` for chain length ``n`` (CSE-simplified),
    with its C99 printing as ``C_FUNCTIONS`` (see :mod:`nhmf.codegen`)."""
    import sympy as sp

    from .codegen import Function, module_tail

    d = derive(n)
    outputs = [*d["s"], *d["z"], *d["z_dot"], *d["Lambda"], d["eta_dot"], d["V1"]]
    repl, reduced = sp.cse(outputs)
    fn = Function("law", [str(a) for a in d["args"]])
    for sym, expr in repl:
        fn.assign(str(sym), expr)
    fn.returns(list(reduced))
    head = f"# generated by nhmf.backstepping for n = {n} (sympy {sp.__version__}); do not edit\n"
    return head + fn.python() + module_tail([fn.c()])


def cache_dir() -> Path:
    """Where compiled laws are kept: ``$NHMF_CACHE_DIR`` or ``~/.cache/nhmf``."""
    root = os.environ.get("NHMF_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "nhmf"


def _cache_key(n: int) -> str:
    from importlib.metadata import version

    here = Path(__file__)
    text = here.read_bytes() + here.with_name("codegen.py").read_bytes()
    digest = hashlib.sha256(text + version("sympy").encode()).hexdigest()[:16]
    return f"backstepping_n{n}_{digest}.py"


#: first line of every cached file: the SHA-256 of the rest (a torn or edited file is
#: regenerated, never executed)
_CHECK = "# nhmf-sha256 "


def _checked(text: str) -> str | None:
    """The source of a cached file whose checksum line matches, else None."""
    first, _, body = text.partition("\n")
    ok = first == _CHECK + hashlib.sha256(body.encode()).hexdigest()
    return body if ok else None


def cache_root(sub: str = "") -> Path | None:
    """The cache folder ``cache_dir() / sub`` (created if missing), or None when it must
    not be used: it, or :func:`cache_dir`, is owned by another user or writable by its
    group or by others (another user could plant code there).  None comes with a
    :class:`~nhmf.errors.CacheWarning`; the caller then builds in memory or privately.
    A folder that cannot be created is returned as is (its writes fail, and are skipped).
    """
    from ._files import untrusted

    root = cache_dir()
    path = root / sub if sub else root
    try:  # 0o755 whatever the umask (a umask of 002 must not make it group-writable)
        root.parent.mkdir(parents=True, exist_ok=True)
        for folder in dict.fromkeys((root, path)):
            folder.mkdir(mode=0o755, exist_ok=True)
    except OSError:
        return path
    for folder in dict.fromkeys((root, path)):
        try:
            why = untrusted(folder.stat())
        except OSError:
            return path
        if why:
            warnings.warn(
                f"the nhmf cache folder {folder} is {why}: it is not used (generated code is "
                f"rebuilt in memory). Run `chmod go-w {folder}` if it is yours, or set "
                "NHMF_CACHE_DIR to a folder of your own",
                CacheWarning,
                stacklevel=3,
            )
            return None
    return path


def cached_source(name: str, make: Callable[[], str]) -> str:
    """Generated source ``name`` from :func:`cache_dir`, or ``make()`` written there first.

    Each file carries a checksum: a partial, corrupt, undecodable or hand-edited file is
    regenerated and replaced.  The folder and the file must be the user's own and not
    writable by group or others (else a :class:`~nhmf.errors.CacheWarning`: the folder is
    bypassed, the file replaced), since the source is executed.  Writes go to a unique
    temporary file that is then renamed (safe for parallel processes and threads) and
    removed if the write fails.  A read-only cache directory is not an error: the source
    is then kept in memory only.
    """
    from ._files import atomic_write, read_trusted, warn_untrusted
    from .errors import progress

    folder = cache_root()
    if folder is None:
        progress(f"deriving {name.rsplit('_', 1)[0]} (the cache is not used: every time)")
        return make()
    path = folder / name
    data, why = read_trusted(path)
    if why:
        warn_untrusted(path, why)
    try:
        src = None if data is None else _checked(data.decode())
    except UnicodeDecodeError:
        src = None
    if src is not None:
        return src
    progress(f"deriving {name.rsplit('_', 1)[0]} (first use, cached afterwards)")
    src = make()
    try:
        atomic_write(path, _CHECK + hashlib.sha256(src.encode()).hexdigest() + "\n" + src)
    except OSError:  # the temporary file is already removed
        pass
    return src


def law_source(n: int) -> str:
    """The (disk-cached) :func:`generate_source` of chain length ``n``."""
    if int(n) != n or n < 3:
        raise SettingError(f"the chained-form law needs n >= 3, got n = {n}")
    n = int(n)
    return cached_source(_cache_key(n), functools.partial(generate_source, n))


def law_c(n: int) -> Any:
    """The C99 printing of :func:`law_source` (a :class:`nhmf.codegen.CFunction`)."""
    from .codegen import c_functions

    namespace: dict[str, Any] = {}
    exec(
        compile(law_source(n), f"<nhmf backstepping n={n}>", "exec"),
        vars(math) | namespace,
        namespace,
    )
    return c_functions(namespace)["law"]


@functools.lru_cache(maxsize=16)
def law(n: int) -> BacksteppingLaw:
    """The compiled law for chain length ``n``.

    Derived once per n and kept in memory; the generated source is also cached on disk
    (:func:`cache_dir`; the key hashes this module and the sympy version), since the
    derivation takes seconds for n ≥ 7.
    """
    src = law_source(n)
    namespace: dict[str, Any] = {}
    exec(compile(src, f"<nhmf backstepping n={n}>", "exec"), vars(math) | namespace, namespace)
    return BacksteppingLaw(n=int(n), _fn=namespace["law"])


def reference_n3(
    y: np.ndarray,
    y_d: np.ndarray,
    ud1: np.ndarray,
    ud2: np.ndarray,
    eta: float,
    u: np.ndarray,
    k0: float,
    k: np.ndarray,
) -> dict[str, Any]:
    """The n = 3 law written out by hand (Sec. IV with errata 3–4), as a cross-check.

    s = (e₁, e₂, e₃ + k₂e₂u_d1); z = (u_d1 + η, u_d2 − s₂u_d1 − k₃s₃ − k₂u_d1²e₃ − k₂e₂u̇_d1);
    Λ = (k₁s₁ + s₂y₃ + k₂s₃y₃u_d1, s₃); η̇ = −k₀η − Λ₁.  Same outputs as
    :meth:`BacksteppingLaw.evaluate`.
    """
    k1, k2, k3 = k[0], k[1], k[2]
    a, ad, add = ud1[0], ud1[1], ud1[2]
    e = y - y_d
    s = np.array([e[0], e[1], e[2] + k2 * e[1] * a])
    lam = np.array([k1 * s[0] + s[1] * y[2] + k2 * s[2] * y[2] * a, s[2]])
    eta_dot = -k0 * eta - lam[0]
    z = np.array([a + eta, ud2[0] - s[1] * a - k3 * s[2] - k2 * a**2 * e[2] - k2 * e[1] * ad])
    e_dot = np.array([u[0] - a, u[0] * y[2] - a * y_d[2], u[1] - ud2[0]])
    s3_dot = e_dot[2] + k2 * (e_dot[1] * a + e[1] * ad)
    z_dot = np.array(
        [
            ad + eta_dot,
            ud2[1]
            - e_dot[1] * a
            - s[1] * ad
            - k3 * s3_dot
            - k2 * (2 * a * ad * e[2] + a**2 * e_dot[2])
            - k2 * (e_dot[1] * ad + e[1] * add),
        ]
    )
    V1 = 0.5 * (s[1] ** 2 + s[2] ** 2 + k1 * s[0] ** 2 + eta**2)
    return {"e": e, "s": s, "z": z, "z_dot": z_dot, "Lambda": lam, "eta_dot": eta_dot, "V1": V1}
