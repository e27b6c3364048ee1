"""Desired trajectories: q_d(t) converted through the chained form, or y_d(t), u_d(t) given.

Every trajectory answers :meth:`Trajectory.at` with a :class:`Desired` sample holding what
the law of eqs. (15)–(19) needs: y_d, the derivatives u_d1, u̇_d1, … and (u_d2, u̇_d2).
"""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import _checks
from .chained import ChainedForm
from .errors import ChartError, TrajectoryError


@dataclass(frozen=True)
class Desired:
    """One sample of a desired trajectory.

    Attributes: ``y`` (n) chained coordinates y_d; ``ud1`` derivatives of u_d1 (index i is
    the i-th derivative); ``ud2`` = (u_d2, u̇_d2); ``q``, ``qdot`` (n) the world-frame
    q_d, q̇_d when the trajectory has them (else ``None``); ``alpha`` [rad] the anchor of
    the chart ``y`` and ``ud1``, ``ud2`` are in (a switched trajectory's,
    :mod:`nhmf.switching`; 0: the chained form's own chart).
    """

    y: np.ndarray
    ud1: np.ndarray
    ud2: np.ndarray
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None
    alpha: float = 0.0


class SampleBlock(NamedTuple):
    """The desired samples at many times, from one vectorised evaluation.

    ``rows`` (len(ts), 2n + 2): y_d (n) | u_d1 and its first n − 1 derivatives (n) |
    u_d2, u̇_d2 (2), what :class:`Desired` holds as ``y``, ``ud1``, ``ud2``; ``q`` and
    ``qdot`` (len(ts), n): q_d, q̇_d when the trajectory gives them directly (a
    :class:`ConfigurationTrajectory`), else ``None`` (q_d is then Ψ⁻¹(y_d), see
    :meth:`nhmf.chained.ChainedForm.psi_inv_rows`).
    """

    rows: np.ndarray
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None


class Trajectory(abc.ABC):
    """A desired motion, sampled at any time t [s]."""

    n: int

    @abc.abstractmethod
    def at(self, t: float) -> Desired:
        """The desired sample at time ``t``."""

    def sample_block(self, ts: np.ndarray) -> SampleBlock | None:
        """The samples at the times ``ts`` (1-D) in one vectorised evaluation, the values
        of :meth:`at` to round-off (non-finite where ``at`` would refuse the sample), or
        ``None`` when this trajectory cannot be evaluated so (callers use :meth:`at`).

        The default is ``None``; :class:`FlatTrajectory`, :class:`SampledFlatTrajectory`
        and a :class:`ConfigurationTrajectory` with vectorised ``jets`` override it.
        """
        return None


class ConfigurationTrajectory(Trajectory):
    """q_d(t) given by its jet: ``jet(t)[k]`` = k-th derivative of q_d (k = 0…3).

    ``jets``, optional, is the same jet for an array of times at once: ``jets(ts)`` of
    shape (len(ts), 4, n); with it :meth:`sample_block` is vectorised.
    """

    def __init__(
        self,
        jet: Callable[[float], np.ndarray],
        chained: ChainedForm,
        *,
        jets: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self._jet = jet
        self._jets = jets
        self.chained = chained
        self.n = chained.n

    def jet(self, t: float) -> np.ndarray:
        """The jet of q_d at ``t``, shape (4, n)."""
        return np.asarray(self._jet(t), dtype=float)

    def at(self, t: float) -> Desired:
        jet = self.jet(t)
        y, ud1, ud2 = self.chained.desired_from_jet(jet)
        return Desired(y=y, ud1=ud1, ud2=ud2, q=jet[0], qdot=jet[1])

    def sample_block(self, ts: np.ndarray) -> SampleBlock | None:
        if self._jets is None:
            return None
        ts = np.asarray(ts, dtype=float)
        jets = np.asarray(self._jets(ts), dtype=float)
        if jets.shape[:1] != ts.shape or jets.ndim != 3:
            raise TrajectoryError(
                f"jets(ts) must have shape ({ts.size}, 4, {self.n}), got {jets.shape}"
            )
        rows = self.chained.desired_from_jets(jets)
        return SampleBlock(rows, np.ascontiguousarray(jets[:, 0]), np.ascontiguousarray(jets[:, 1]))


class ChainedTrajectory(Trajectory):
    """y_d(t) and u_d(t) given directly in chained coordinates (e.g. the paper's eq. (39)).

    ``y(t)`` returns y_d; ``ud1(t)`` returns (u_d1, u̇_d1, ü_d1, …); ``ud2(t)`` returns
    (u_d2, u̇_d2).  With ``chained``, q_d = Ψ⁻¹(y_d) is reported as well.
    """

    def __init__(
        self,
        y: Callable[[float], np.ndarray],
        ud1: Callable[[float], np.ndarray],
        ud2: Callable[[float], np.ndarray],
        *,
        n: int,
        chained: ChainedForm | None = None,
    ) -> None:
        self._y, self._ud1, self._ud2 = y, ud1, ud2
        self.n = n
        self.chained = chained

    def at(self, t: float) -> Desired:
        y = np.asarray(self._y(t), dtype=float)
        q = self.chained.psi_inv(y) if self.chained is not None else None
        return Desired(
            y=y, ud1=np.asarray(self._ud1(t), float), ud2=np.asarray(self._ud2(t), float), q=q
        )


def trolley_circle(
    chained: ChainedForm, *, radius: float = 2.0, omega: float = 1.0
) -> ConfigurationTrajectory:
    r"""The paper's circle for the trolley: q_d = [r cos ωt, r sin ωt, ωt] (Sec. IV).

    Feasible for (34) (forward = body +y), with v_d = (r ω, ω) and, in chained form,
    y_d = (ωt, r, 0), u_d = (ω, 0) (eq. (39) for r = 2, ω = 1).
    """
    r = _checks.positive(radius, "radius")
    w = float(omega)

    def jet(t: float) -> np.ndarray:
        c, s = math.cos(w * t), math.sin(w * t)
        rw, rw2, rw3 = r * w, r * w**2, r * w**3
        flat = [r * c, r * s, w * t, -rw * s, rw * c, w, -rw2 * c, -rw2 * s, 0.0, rw3 * s]
        flat += [-rw3 * c, 0.0]
        return np.array(flat).reshape(4, 3)

    def jets(ts: np.ndarray) -> np.ndarray:  # the same operations on arrays
        wt = w * ts
        c, s = np.cos(wt), np.sin(wt)
        rw, rw2, rw3 = r * w, r * w**2, r * w**3
        zero, one = np.zeros_like(wt), np.ones_like(wt)
        flat = [r * c, r * s, wt, -rw * s, rw * c, w * one, -rw2 * c, -rw2 * s, zero]
        flat += [rw3 * s, -rw3 * c, zero]
        return np.stack(flat, axis=1).reshape(-1, 4, 3)

    return ConfigurationTrajectory(jet, chained, jets=jets)


class FlatTrajectory(Trajectory):
    """A trajectory given by its flat outputs y_d1(t), y_d2(t) (sympy expressions in ``t``).

    The rest of the chain follows from eq. (12): y_{d,j+1} = ẏ_dj / ẏ_d1 (j = 2…n−1),
    u_d1 = ẏ_d1, u_d2 = ẏ_dn; every derivative is exact (symbolic, compiled once).
    With ``chained``, q_d = Ψ⁻¹(y_d) is reported as well.
    """

    def __init__(
        self,
        y1: object,
        y2: object,
        t: object,
        *,
        n: int,
        chained: ChainedForm | None = None,
        name: str = "flat",
    ) -> None:
        import sympy as sp

        if n < 3:
            from .errors import SettingError

            raise SettingError(f"the chained form needs n >= 3, got n = {n}")
        ys = [sp.sympify(y1), sp.sympify(y2)]
        y1dot = sp.diff(ys[0], t)
        for _ in range(n - 2):
            ys.append(sp.simplify(sp.diff(ys[-1], t) / y1dot))
        ud1 = [sp.diff(ys[0], t, i + 1) for i in range(n)]
        ud2 = [sp.diff(ys[-1], t), sp.diff(ys[-1], t, 2)]
        self._fn = sp.lambdify([t], [*ys, *ud1, *ud2], "math", cse=True)
        self.n = n
        self.chained = chained
        self.name = name
        self.expressions = {"y": ys, "ud1": ud1, "ud2": ud2}
        self._block_fn: Any = None  # numpy version for sample_block (compiled on first use)

    def at(self, t: float) -> Desired:
        vals = np.array(self._fn(float(t)), dtype=float)
        n = self.n
        y = vals[:n]
        q = self.chained.psi_inv(y) if self.chained is not None else None
        return Desired(y=y, ud1=vals[n : 2 * n], ud2=vals[2 * n : 2 * n + 2], q=q)

    def sample_block(self, ts: np.ndarray) -> SampleBlock | None:
        """The expressions compiled for numpy (once) and evaluated over ``ts``; ``None``
        when they hold symbols other than t or numpy cannot evaluate them."""
        if self._block_fn is None:
            import sympy as sp

            ex = self.expressions
            exprs = [sp.sympify(e) for e in (*ex["y"], *ex["ud1"], *ex["ud2"])]
            free = set().union(*(e.free_symbols for e in exprs))
            if len(free) > 1:
                self._block_fn = False
                return None
            sym = free.pop() if free else sp.Symbol("t")
            self._block_fn = sp.lambdify([sym], exprs, "numpy", cse=True)
        if self._block_fn is False:
            return None
        ts = np.asarray(ts, dtype=float)
        try:
            with np.errstate(all="ignore"):  # at() reports what is not finite
                vals = self._block_fn(ts)
                rows = np.stack(
                    [np.broadcast_to(np.asarray(v, dtype=float), ts.shape) for v in vals], 1
                )
        except (TypeError, ValueError, ArithmeticError):
            return None
        return SampleBlock(rows)

    @classmethod
    def from_samples(
        cls,
        t: Any,
        x: Any = None,
        y: Any = None,
        theta: Any = None,
        *,
        chained: ChainedForm,
        smoothing: float = 0.0,
        a1_fraction: float = 0.05,
        t_end: float | None = None,
        name: str | None = None,
    ) -> SampledFlatTrajectory:
        """Flat outputs from sampled positions (or a :class:`PathSamples` as ``t``).

        x(t) and y(t) become B-splines (scipy's ``make_splrep``) of degree K + 1, where K is
        the highest derivative the law of eqs. (15)–(19) needs: K = n when (y₁, y₂) = (x, y)
        (the knife edge, car, trailers, a URDF base's ``forward`` chart), K = n + 1 when
        y₁ is the heading (the trolley; y₁ = θ needs the path's curvature and its n − 1
        derivatives).  So y_d, ẏ_d, ÿ_d, y⃛_d and every u_d1^(i), u_d2, u̇_d2 are the
        spline's exact derivatives, all continuous; only the (K + 1)-th derivative of x, y
        jumps at the knots, and the law never uses it.  ``smoothing`` = 0 interpolates the
        samples; > 0 is FITPACK's bound on Σ(residual²) [m²] for noisy recordings.

        Checked before any run, each failure a :class:`TrajectoryError` with the time and the
        place: a path that reverses (its velocity flips), ``theta`` (the coordinate q₃)
        disagreeing with the path's direction, the chart of the chained form, and
        Assumption A1 (|u_d1| ≥ ``a1_fraction`` × its peak, of one sign).  Bad samples
        (non-monotonic t, NaN rows, too few for the degree, theta jumps > π: degrees) are
        refused by :class:`PathSamples`.  The samples' times start at 0; ``t_end`` (default:
        the last sample) may not pass the last sample.
        """
        path = (
            t
            if isinstance(t, PathSamples)
            else PathSamples(t, x, y, theta, source=name or "samples")
        )
        return SampledFlatTrajectory(
            path,
            chained=chained,
            smoothing=smoothing,
            a1_fraction=a1_fraction,
            t_end=t_end,
            name=name,
        )


# ------------------------------------------------------------------ paths from data
#: columns of a trajectory CSV (a header line names them; theta optional)
CSV_COLUMNS = ("t", "x", "y", "theta")


#: the largest |t|, |x|, |y|, |θ| a sampled path may hold [s, m, rad]: beyond, its spline's
#: powers overflow (a CSV of 1e300 m)
MAX_PATH_VALUE = 1e7


@dataclass(frozen=True)
class PathSamples:
    """A sampled path, validated: times ``t`` [s] (strictly increasing, shifted to start at
    0), positions ``x``, ``y`` [m] of the chained form's flat-output point (the trolley's
    and a differential drive's reference point, the car's rear axle, the last trailer's
    axle) and optionally the heading ``theta`` [rad] (the coordinate q₃, unwrapped).

    ``source`` names where the samples came from and ``first_line`` the CSV line of the
    first sample (0: not from a file), so that messages point at the bad line.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray | None = None
    source: str = "samples"
    first_line: int = 0

    def __post_init__(self) -> None:
        cols = {"t": self.t, "x": self.x, "y": self.y}
        if self.theta is not None:
            cols["theta"] = self.theta
        arrays = {}
        for key, value in cols.items():
            try:
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise TrajectoryError(
                    f"{self.source}: column {key} is not numeric: {exc}"
                ) from None
            if arr.ndim != 1:
                raise TrajectoryError(
                    f"{self.source}: column {key} must be one-dimensional, got shape {arr.shape}"
                )
            arrays[key] = arr
        sizes = {k: a.size for k, a in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise TrajectoryError(f"{self.source}: columns of different lengths {sizes}")
        bad = ~np.all(np.isfinite(np.vstack(list(arrays.values()))), axis=0)
        if bad.any():
            i = int(np.argmax(bad))
            row = {k: float(a[i]) for k, a in arrays.items()}
            raise TrajectoryError(
                f"{self.source}: {self.where(i)} is not finite ({row}); remove or fill NaN rows"
            )
        big = np.max(np.abs(np.vstack(list(arrays.values()))), axis=0) > MAX_PATH_VALUE
        if big.any():
            i = int(np.argmax(big))
            raise TrajectoryError(
                f"{self.source}: {self.where(i)} has a value beyond ±{MAX_PATH_VALUE:g} (s, m "
                "or rad): not a path a base drives (a unit slip, or a corrupt file?)"
            )
        t = arrays["t"]
        if t.size < 2:
            raise TrajectoryError(f"{self.source}: need at least 2 samples, got {t.size}")
        dt = np.diff(t)
        if not np.all(dt > 0):
            i = int(np.argmax(~(dt > 0)))
            raise TrajectoryError(
                f"{self.source}: time must increase strictly, but t = {t[i + 1]:g} s at "
                f"{self.where(i + 1)} follows t = {t[i]:g} s"
            )
        if "theta" in arrays:
            jumps = np.abs(np.diff(arrays["theta"]))
            if np.any(jumps > math.pi):
                i = int(np.argmax(jumps > math.pi))
                raise TrajectoryError(
                    f"{self.source}: theta jumps by {jumps[i]:.4g} between {self.where(i)} and "
                    f"{self.where(i + 1)} (t = {t[i]:g} s), more than pi: theta must be in "
                    "radians, unwrapped (degrees given?)"
                )
        for key, arr in arrays.items():
            object.__setattr__(self, key, arr - arr[0] if key == "t" else arr)

    def where(self, i: int) -> str:
        """Sample ``i`` as a message names it: its CSV line, or its index."""
        return f"line {self.first_line + i}" if self.first_line else f"sample {i}"

    @property
    def duration(self) -> float:
        """The last sample's time [s] (the first is 0)."""
        return float(self.t[-1])

    @classmethod
    def from_waypoints(
        cls, x: Any, y: Any, *, speed: float, source: str = "waypoints", first_line: int = 0
    ) -> PathSamples:
        """Waypoints (x, y) [m] passed at ``speed`` [m/s]: t by the chord length / speed."""
        v = _checks.positive(speed, "speed")
        xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if xs.shape != ys.shape or xs.ndim != 1:
            raise TrajectoryError(
                f"{source}: x and y must be one-dimensional and of one length, got "
                f"{xs.shape} and {ys.shape}"
            )
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
            i = int(np.argmax(~(np.isfinite(xs) & np.isfinite(ys))))
            where = f"line {first_line + i}" if first_line else f"sample {i}"
            raise TrajectoryError(
                f"{source}: {where} is not finite (x = {xs[i]}, y = {ys[i]}); remove or fill NaN rows"
            )
        t = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))]) / v
        return cls(t, xs, ys, source=source, first_line=first_line)

    @classmethod
    def read_csv(cls, path: str | Any, *, speed: float | None = None) -> PathSamples:
        """A CSV file with a header naming its columns: ``t, x, y[, theta]`` (times in s,
        positions in m, theta in rad), or ``x, y`` waypoints passed at ``speed`` [m/s]."""
        import csv
        from pathlib import Path

        p = Path(path)
        from ._files import read_text_file

        text = read_text_file(p, "trajectory file", MAX_CSV_BYTES, TrajectoryError)
        rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
        if not rows:
            raise TrajectoryError(f"{p}: empty; expected a header t,x,y[,theta] or x,y")
        header = [h.strip().lower() for h in rows[0]]
        has_t = header[:1] == ["t"]
        want = list(CSV_COLUMNS) if has_t else ["x", "y"]
        if header not in (want[: len(header)],) or len(header) < (3 if has_t else 2):
            raise TrajectoryError(
                f"{p}: header {_shown_header(rows[0])}; expected t,x,y or t,x,y,theta (or x,y "
                "waypoints with a speed)"
            )
        body = rows[1:]
        if len(body) > MAX_CSV_ROWS:
            raise TrajectoryError(
                f"{p} has {len(body)} samples, more than the {MAX_CSV_ROWS} nhmf fits a spline "
                "through (its set-up grows with them: ~0.35 s per 1000 on 2 cores): thin the "
                "samples, e.g. to 100 Hz"
            )
        for j, r in enumerate(body):
            if len(r) != len(header):
                raise TrajectoryError(
                    f"{p}: line {j + 2} has {len(r)} fields, the header {len(header)}"
                )
        try:
            data = np.array([[float(v) if v.strip() else math.nan for v in r] for r in body])
        except ValueError as exc:
            raise TrajectoryError(f"{p}: not a number: {exc}") from None
        data = data.reshape(len(body), len(header))
        src = str(p)
        if has_t:
            if speed is not None:
                raise TrajectoryError(
                    f"{p} has a time column; a speed applies to x,y waypoints only: drop it"
                )
            theta = data[:, 3] if len(header) == 4 else None
            return cls(data[:, 0], data[:, 1], data[:, 2], theta, source=src, first_line=2)
        if speed is None:
            raise TrajectoryError(f"{p} holds x,y waypoints without times: give a speed [m/s]")
        return cls.from_waypoints(data[:, 0], data[:, 1], speed=speed, source=src, first_line=2)


#: the largest trajectory file read [bytes] (a sampled path of 10⁵ rows is ~5 MB)
MAX_CSV_BYTES = 64 * 2**20
#: the most samples a trajectory file may hold (10 min at 100 Hz): the spline's set-up
#: and its checks take ~35 s for 10⁵ samples on 2 cores, and a 2·10⁶-row file minutes
#: and GBs
MAX_CSV_ROWS = 60_000


def _shown_header(fields: list[str]) -> str:
    """A header as a message may show it: column names only (short words), else just
    its number of fields; a file that is not a CSV of ours is never echoed."""
    import re

    if len(fields) <= 8 and all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_ ]{0,15}", f) for f in fields):
        return repr(",".join(fields))
    return f"of {len(fields)} field(s) that are not column names"


def _jet_symbols(K: int) -> tuple[list[Any], list[Any], Any]:
    import sympy as sp

    return list(sp.symbols(f"X0:{K + 2}")), list(sp.symbols(f"Y0:{K + 2}")), sp.Symbol("P")


@functools.cache
def _flat_chain_exprs(n: int, mode: str, delta: float) -> tuple[int, list[Any]]:
    """The chain (12) as expressions in the jets of x(t), y(t) (and, heading mode, the
    direction of motion ψ = atan2(ẏ, ẋ)): (K, [y_d, u_d1 and its n−1 derivatives, u_d2,
    u̇_d2]) with K the highest derivative of x, y used (symbols of :func:`_jet_symbols`)."""
    import sympy as sp

    K = n if mode == "position" else n + 1
    X, Y, P = _jet_symbols(K)
    W = (X[1] * Y[2] - Y[1] * X[2]) / (X[1] ** 2 + Y[1] ** 2)  # ψ̇

    def ddt(e: Any) -> Any:
        out = sum(
            (sp.diff(e, X[k]) * X[k + 1] + sp.diff(e, Y[k]) * Y[k + 1] for k in range(K + 1)),
            sp.S(0),
        )
        return out + (sp.diff(e, P) * W if mode == "heading" else 0)

    if mode == "position":
        ys = [X[0], Y[0]]
    else:
        ys = [P - delta, X[0] * sp.sin(P) - Y[0] * sp.cos(P)]
    l1 = ddt(ys[0])
    for _ in range(n - 2):
        ys.append(ddt(ys[-1]) / l1)
    ud1 = [l1]
    for _ in range(n - 1):
        ud1.append(ddt(ud1[-1]))
    ud2 = [ddt(ys[-1])]
    ud2.append(ddt(ud2[0]))
    exprs = [*ys, *ud1, *ud2]
    used = set().union(*(e.free_symbols for e in exprs))
    if X[K + 1] in used or Y[K + 1] in used:  # pragma: no cover - the count above is exact
        raise RuntimeError(f"chain needs derivatives past {K}")
    return K, exprs


@functools.cache
def _flat_chain_from_path(
    n: int, mode: str, delta: float, module: str = "math"
) -> tuple[int, Callable[..., Any]]:
    """(K, f) with f(X₀…X_K, Y₀…Y_K, ψ) = (y_d, u_d1 and its n−1 derivatives, u_d2, u̇_d2),
    the chain of :func:`_flat_chain_exprs` compiled for floats (``module="math"``) or for
    arrays (``"numpy"``: constant entries come back as scalars)."""
    import sympy as sp

    K, exprs = _flat_chain_exprs(n, mode, delta)
    X, Y, P = _jet_symbols(K)
    return K, sp.lambdify([X[: K + 1], Y[: K + 1], P], exprs, module, cse=True)


def flat_kind(chained: ChainedForm) -> tuple[str, float]:
    """How a chained form's flat outputs follow from a path: ``("position", 0)`` when
    (y₁, y₂) = (x, y) of the path's point (knife edge, car, trailers, chains, a URDF base
    in its ``forward`` chart), ``("heading", δ)`` when y₁ = ψ − δ with ψ the direction of
    motion and y₂ = x sin ψ − y cos ψ (the trolley: δ = π/2, its forward is body +y; a
    URDF base in its ``heading`` chart: δ = 0)."""
    from .chained import TrolleyChainedForm

    kind = getattr(chained, "kind", None)
    if kind in ("forward", "heading"):
        return ("position", 0.0) if kind == "forward" else ("heading", 0.0)
    if isinstance(chained, TrolleyChainedForm):
        return "heading", math.pi / 2
    spec = getattr(chained, "spec", None)
    if spec is not None:
        import sympy as sp

        q, psi = spec.q, spec.psi
        if psi[0] == q[0] and psi[1] == q[1]:
            return "position", 0.0
        if len(q) == 3 and psi[0] == q[2]:
            x, y, th = q
            for delta in (sp.S(0), sp.pi / 2):
                P = th + delta
                if sp.simplify(psi[1] - (x * sp.sin(P) - y * sp.cos(P))) == 0:
                    return "heading", float(delta)
    raise TrajectoryError(
        f"a path from samples needs a chained form whose flat outputs are the position (x, y) "
        f"or the heading; {type(chained).__name__} is neither"
    )


class _Spline:
    """A scipy B-spline of degree ``k`` through (or, ``smoothing`` > 0, near) the samples,
    as piecewise polynomials: every derivative at t in one pass."""

    def __init__(self, t: np.ndarray, v: np.ndarray, k: int, smoothing: float) -> None:
        from scipy.interpolate import PPoly, make_splrep

        pp = PPoly.from_spline(make_splrep(t, v, k=k, s=smoothing))
        x = np.asarray(pp.x, dtype=float)
        keep = np.flatnonzero(np.diff(x) > 0)  # drop the repeated end knots' empty pieces
        self._breaks = x[keep]
        self._coef = np.ascontiguousarray(np.asarray(pp.c, dtype=float)[:, keep].T)
        self.breaks = self._breaks.tolist()
        self.coef = self._coef.tolist()  # per piece, highest power first

    def jet(self, t: float, K: int) -> list[float]:
        """[v(t), v̇(t), …, v^(K)(t)] (the end pieces extend past the samples)."""
        import bisect

        i = min(max(bisect.bisect_right(self.breaks, t) - 1, 0), len(self.coef) - 1)
        s = t - self.breaks[i]
        c = list(self.coef[i])
        out = []
        fact = 1.0
        for d in range(K + 1):  # Taylor coefficients at s by repeated synthetic division
            if not c:
                out.append(0.0)
                continue
            acc = 0.0
            for j, cj in enumerate(c):
                acc = acc * s + cj
                c[j] = acc
            out.append(c.pop() * fact)
            fact *= d + 1
        return out

    def jets(self, t: np.ndarray, K: int) -> np.ndarray:
        """:meth:`jet` at every entry of ``t`` (1-D), shape (K + 1, len(t)): the same
        pieces and the same operations, in numpy over the array."""
        i = np.clip(np.searchsorted(self._breaks, t, side="right") - 1, 0, len(self._breaks) - 1)
        s = t - self._breaks[i]
        c = self._coef[i]  # (len(t), degree + 1), a copy: the division below overwrites it
        width = c.shape[1]
        out = np.zeros((K + 1, t.size))
        fact = 1.0
        for d in range(min(K + 1, width)):
            acc = np.zeros(t.size)
            for j in range(width - d):
                acc = acc * s + c[:, j]
                c[:, j] = acc
            out[d] = c[:, width - d - 1] * fact
            fact *= d + 1
        return out


class SampledFlatTrajectory(Trajectory):
    """Flat outputs from a spline through sampled positions (see :meth:`FlatTrajectory.from_samples`)."""

    def __init__(
        self,
        path: PathSamples,
        *,
        chained: ChainedForm,
        smoothing: float = 0.0,
        a1_fraction: float = 0.05,
        t_end: float | None = None,
        name: str | None = None,
    ) -> None:
        n = int(chained.n)
        mode, delta = flat_kind(chained)
        K, fn = _flat_chain_from_path(n, mode, delta)
        self.n, self.chained, self.path = n, chained, path
        self.name = name or path.source
        self.mode = mode
        self.degree = K + 1
        """Spline degree: derivatives up to K = degree − 1 of x(t), y(t) are continuous."""
        s = _checks.positive(smoothing, "smoothing", allow_zero=True)
        frac = _checks.positive(a1_fraction, "a1_fraction", allow_zero=True)
        if path.t.size < self.degree + 1:
            raise TrajectoryError(
                f"{path.source}: {path.t.size} samples are too few for a degree-{self.degree} "
                f"spline (n = {n}, {mode} flat outputs need derivatives up to {K}): give at "
                f"least {self.degree + 1}"
            )
        T = path.duration if t_end is None else _checks.positive(t_end, "t_end")
        if T > path.duration * (1 + 1e-12):
            raise TrajectoryError(
                f"{path.source}: t_end = {T:g} s is past the last sample (t = "
                f"{path.duration:g} s); shorten t_end or extend the samples"
            )
        self.t_end = T
        self._fn, self._K = fn, K
        self._sx = _Spline(path.t, path.x, self.degree, s)
        self._sy = _Spline(path.t, path.y, self.degree, s)
        # dense grid: ψ unwrapped for the heading branch, and the checks below
        grid = np.linspace(0.0, T, max(1001, 10 * path.t.size))
        jets = [(self._sx.jet(float(g), 2), self._sy.jet(float(g), 2)) for g in grid]
        vx = np.array([jx[1] for jx, _ in jets])
        vy = np.array([jy[1] for _, jy in jets])
        self._grid = grid.tolist()
        psi = np.unwrap(np.arctan2(vy, vx))
        if path.theta is not None:  # the branch of q₃ given by the theta column
            th0 = psi[0] - delta
            psi += 2 * math.pi * round((float(path.theta[0]) - th0) / (2 * math.pi))
        self._psi = psi.tolist()
        self._grid_arr, self._psi_arr = grid, psi
        self._delta = delta
        self._check(grid, vx, vy, frac, mode)

    def _where(self, t: float) -> str:
        x, y = self._sx.jet(t, 0)[0], self._sy.jet(t, 0)[0]
        return f"t = {t:.4g} s, (x, y) = ({x:.4g}, {y:.4g}) m"

    def _check(
        self, grid: np.ndarray, vx: np.ndarray, vy: np.ndarray, frac: float, mode: str
    ) -> None:
        """Reversals, the theta column, the chart and Assumption A1, with time and place."""
        src = self.path.source
        speed = np.hypot(vx, vy)
        flip = vx[:-1] * vx[1:] + vy[:-1] * vy[1:] < 0
        if flip.any() or speed.min() == 0:
            i = int(np.argmax(flip)) if flip.any() else int(np.argmin(speed))
            j = i + int(np.argmin(speed[i : i + 2])) if flip.any() else i
            raise TrajectoryError(
                f"{src}: the path reverses at {self._where(float(grid[j]))}: the chained-form "
                "law needs the robot to keep moving one way (u_d1 != 0)"
            )
        if self.path.theta is not None:
            for i, (tt, th) in enumerate(zip(self.path.t, self.path.theta, strict=True)):
                if tt > self.t_end:
                    break
                q = self.chained.psi_inv(self.at(float(tt)).y)
                err = (float(q[2]) - float(th) + math.pi) % (2 * math.pi) - math.pi
                if abs(err) > math.pi / 2:
                    raise TrajectoryError(
                        f"{src}: the path runs backwards at {self.path.where(i)} "
                        f"({self._where(float(tt))}): theta = {th:.4g} rad, the path's "
                        f"direction gives {float(q[2]):.4g} rad"
                    )
                if abs(err) > 0.1:
                    raise TrajectoryError(
                        f"{src}: theta = {th:.4g} rad at {self.path.where(i)} ({self._where(float(tt))}) "
                        f"differs by {err:.3g} rad from the heading the path gives "
                        f"({float(q[2]):.4g} rad): a nonholonomic base moves along its heading"
                    )
        ud1 = np.empty(grid.size)
        for i, tt in enumerate(grid):
            d = self.at(float(tt))
            ud1[i] = d.ud1[0]
            if d.q is not None:
                try:
                    self.chained.check_chart(d.q, t=float(tt))
                except ChartError as exc:
                    raise TrajectoryError(
                        f"{src}: the path leaves the chart ({self.chained.chart}) at "
                        f"{self._where(float(tt))}: {exc}"
                    ) from None
        peak = float(np.max(np.abs(ud1)))
        # the first time A1 fails (too slow, or u_d1 of the other sign), else the slowest
        bad = (np.abs(ud1) < frac * peak) | (np.sign(ud1) != np.sign(ud1[0]))
        i = int(np.argmax(bad)) if bad.any() else int(np.argmin(np.abs(ud1)))
        what = (
            "u_d1 = d/dt of x: the path must keep moving along +x or -x (|heading| < pi/2)"
            if mode == "position"
            else "u_d1 = the turning rate: the path must keep turning one way (no inflection)"
        )
        if peak == 0 or abs(ud1[i]) < frac * peak or np.any(np.sign(ud1) != np.sign(ud1[0])):
            raise TrajectoryError(
                f"{src}: Assumption A1 fails at {self._where(float(grid[i]))}: |u_d1| = "
                f"{abs(ud1[i]):.3g} (peak {peak:.3g}, needs >= {frac:g} x peak); {what}"
            )
        self.min_ud1, self.peak_ud1 = float(abs(ud1[i])), peak

    def _psi_at(self, t: float, vx: float, vy: float) -> float:
        import bisect

        g = self._grid
        i = min(max(bisect.bisect_right(g, t) - 1, 0), len(g) - 2)
        w = (t - g[i]) / (g[i + 1] - g[i])
        ref = self._psi[i] + w * (self._psi[i + 1] - self._psi[i])
        raw = math.atan2(vy, vx)
        return raw + 2 * math.pi * round((ref - raw) / (2 * math.pi))

    def _psi_rows(self, t: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
        """:meth:`_psi_at` for arrays: the branch of atan2 nearest the unwrapped grid."""
        g, p = self._grid_arr, self._psi_arr
        i = np.clip(np.searchsorted(g, t, side="right") - 1, 0, len(g) - 2)
        w = (t - g[i]) / (g[i + 1] - g[i])
        ref = p[i] + w * (p[i + 1] - p[i])
        raw = np.arctan2(vy, vx)
        return raw + 2 * math.pi * np.round((ref - raw) / (2 * math.pi))

    def sample_block(self, ts: np.ndarray) -> SampleBlock:
        """The two splines' jets over ``ts`` and the chain (12) compiled for numpy."""
        ts = np.asarray(ts, dtype=float)
        K, n = self._K, self.n
        _, fn = _flat_chain_from_path(n, self.mode, self._delta, "numpy")
        jx, jy = self._sx.jets(ts, K), self._sy.jets(ts, K)
        psi = self._psi_rows(ts, jx[1], jy[1]) if self.mode == "heading" else 0.0
        with np.errstate(all="ignore"):  # at() reports what is not finite
            vals = fn(list(jx), list(jy), psi)
        rows = np.stack([np.broadcast_to(np.asarray(v, dtype=float), ts.shape) for v in vals], 1)
        return SampleBlock(rows)

    def at(self, t: float) -> Desired:
        t = float(t)
        K = self._K
        jx, jy = self._sx.jet(t, K), self._sy.jet(t, K)
        psi = self._psi_at(t, jx[1], jy[1]) if self.mode == "heading" else 0.0
        vals = self._fn(jx, jy, psi)
        n = self.n
        y = np.array(vals[:n], dtype=float)
        return Desired(
            y=y,
            ud1=np.array(vals[n : 2 * n], dtype=float),
            ud2=np.array(vals[2 * n : 2 * n + 2], dtype=float),
            q=self.chained.psi_inv(y),
        )
