"""The desired trajectory on the simulator's step grid t_k = k·dt, computed ahead in blocks.

A simulation asks its trajectory for a sample at every step.  :class:`StepSamples`
evaluates a block of K steps at once — the rows (y_d | u_d1 and its first n − 1
derivatives | u_d2, u̇_d2) by :meth:`nhmf.trajectory.Trajectory.sample_block` and the
desired configuration q_d = Ψ⁻¹(y_d) by :meth:`nhmf.chained.ChainedForm.psi_inv_rows` —
so that a compiled loop reads arrays and no step runs Python for its sample.  One block
is held at a time (memory ~ K·(3n + 2) floats whatever the horizon).

Vectorised: :class:`~nhmf.trajectory.FlatTrajectory` of sympy expressions in t,
:class:`~nhmf.trajectory.SampledFlatTrajectory` (the splines through a CSV), a
:class:`~nhmf.trajectory.ConfigurationTrajectory` with vectorised ``jets`` (the paper's
circle, :func:`~nhmf.trajectory.trolley_circle`).  Any other trajectory (or a subclass
that overrides ``at`` without ``sample_block``) falls back to ``at(t)`` per step
(:attr:`StepSamples.vectorised` is False).
"""

from __future__ import annotations

import math

import numpy as np

from . import _checks
from .errors import NhmfError, SettingError
from .trajectory import Desired, SampleBlock, Trajectory


def _owner(cls: type, name: str) -> type | None:
    """The class of ``cls``'s MRO that defines attribute ``name``."""
    return next((c for c in cls.__mro__ if name in vars(c)), None)


def _count(value: object, name: str, *, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise SettingError(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


def _row(d: Desired, n: int) -> np.ndarray:
    """The row (y_d | u_d1 … | u_d2, u̇_d2) of sample ``d``; ValueError for a sample of
    other lengths (which the law refuses: no broadcasting of a short u_d)."""
    y = np.asarray(d.y, dtype=float)
    ud1, ud2 = np.asarray(d.ud1, dtype=float), np.asarray(d.ud2, dtype=float)
    if y.shape != (n,) or ud1.ndim != 1 or ud1.size < n or ud2.ndim != 1 or ud2.size < 2:
        raise ValueError("a sample of other lengths")
    return np.concatenate([y, ud1[:n], ud2[:2]])


class StepSamples:
    """The desired sample on the grid t_k = k·dt, k = 0…steps, computed ahead in blocks.

    ``trajectory`` is any :class:`~nhmf.trajectory.Trajectory`; ``dt`` [s] the step;
    ``steps`` the last step index (the grid has ``steps + 1`` points, as
    :func:`nhmf.simulate.simulate` records them); ``block`` the steps per block (K).

    Block b covers k = b·K … min((b + 1)·K, steps + 1) − 1.  :meth:`rows` and :meth:`q_d`
    give its arrays (the block is computed once and kept until another is asked for);
    calling the object gives :class:`~nhmf.trajectory.Desired` samples as
    ``trajectory.at`` does, from the blocks on the grid.
    """

    def __init__(self, trajectory: Trajectory, *, dt: float, steps: int, block: int = 4096) -> None:
        if not callable(getattr(trajectory, "at", None)) or not hasattr(trajectory, "n"):
            raise SettingError(  # (duck-typed trajectories are welcome: at(t) and n)
                f"trajectory must be an nhmf.trajectory.Trajectory, got {type(trajectory).__name__}"
            )
        self.dt = _checks.positive(dt, "dt")
        self.steps = _count(steps, "steps", least=0)
        self.block_size = _count(block, "block", least=1)
        """K, the steps per block."""
        self.n = int(trajectory.n)
        """The chain length of the rows (each row has 2n + 2 entries)."""
        self.blocks = math.ceil((self.steps + 1) / self.block_size)
        """The number of blocks."""
        self.trajectory = trajectory
        self._at = trajectory.at
        self._chained = getattr(trajectory, "chained", None)
        self._tol = 1e-9 * self.dt
        cls = type(trajectory)
        # a subclass that changes at() but not sample_block() would get the parent's rows
        own = _owner(cls, "sample_block")
        self._vec = own is not None and own is not Trajectory and own is _owner(cls, "at")
        self._b = -1
        self._block: SampleBlock | None = None
        self._q: np.ndarray | None = None
        self._q_done = False
        self._q_tail: tuple[int, np.ndarray] | None = None  # (block, its last finite q_d)
        self._slow: tuple[int, np.ndarray, np.ndarray | None] | None = None  # see block()
        self._stages: tuple[int, np.ndarray] | None = None  # see stages()
        self.vectorised: bool = self._vec and self._load(0)
        """False: :meth:`rows` and :meth:`q_d` give None; the samples come from ``at``."""

    def _check_block(self, b: int) -> int:
        if isinstance(b, bool) or not isinstance(b, int | np.integer) or not 0 <= b < self.blocks:
            raise SettingError(f"block must be an integer in [0, {self.blocks - 1}], got {b!r}")
        return int(b)

    def _load(self, b: int) -> bool:
        """Block b into memory (replacing the one held); False if it cannot be vectorised."""
        if b == self._b:
            return self._block is not None
        K = self.block_size
        ts = np.arange(b * K, min((b + 1) * K, self.steps + 1)) * self.dt
        got = self.trajectory.sample_block(ts)
        if got is not None:
            rows = np.ascontiguousarray(got.rows, dtype=float)
            if rows.shape != (ts.size, 2 * self.n + 2):
                raise SettingError(
                    f"{type(self.trajectory).__name__}.sample_block gave rows of shape "
                    f"{rows.shape}, expected ({ts.size}, {2 * self.n + 2})"
                )
            got = got._replace(rows=rows)
        self._b, self._block, self._q, self._q_done = b, got, None, False
        return got is not None

    def rows(self, b: int) -> np.ndarray | None:
        """Block ``b``'s rows, shape (K_b, 2n + 2), float64 C-contiguous: y_d (n) | u_d1
        and its first n − 1 derivatives (n) | u_d2, u̇_d2 (2) for k = b·K … ; ``None``
        when the block cannot be computed vectorised (then use the object per step).

        A row that is not finite stands where ``trajectory.at`` raises its documented
        error; calling the object at that t_k raises it.
        """
        b = self._check_block(b)
        if not self.vectorised or not self._load(b):
            return None
        return self._block.rows if self._block is not None else None

    def q_d(self, b: int) -> np.ndarray | None:
        """Block ``b``'s q_d, shape (K_b, len(q_d)), float64 C-contiguous: Ψ⁻¹ of each
        row's y_d, the values of the per-step ``chained.psi_inv`` / ``psi_inv_near`` to
        round-off (rows that are not finite: NaN); ``None`` when the trajectory reports
        no q_d (no chained form) or the block is not vectorised.

        A y_d outside the chart raises the :class:`~nhmf.errors.ChartError` of
        ``psi_inv`` when its block is computed (before the first step of the block).
        """
        rows = self.rows(b)
        if rows is None or self._block is None:
            return None
        if not self._q_done:
            self._q, self._q_done = self._inverse(b, self._block), True
        return self._q

    def block(self, b: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Block ``b``'s rows and q_d for any trajectory: :meth:`rows` and :meth:`q_d`
        when it is vectorised; else made from ``trajectory.at`` per step, once per block
        (kept until another block is asked for), the same layout, q_d None when no sample
        has a q, and a NaN row where a sample cannot be read (calling the object at that
        t_k reports it)."""
        rows = self.rows(b)
        if rows is not None:
            return rows, self.q_d(b)
        b = self._check_block(b)
        if self._slow is None or self._slow[0] != b:
            self._slow = (b, *self._per_step(b))
        return self._slow[1], self._slow[2]

    def stages(self, b: int) -> np.ndarray:
        """The Runge–Kutta samples of block ``b``'s steps: shape (K_b, 2, 2n + 2), float64
        C-contiguous, ``[i, 0]`` the row at t_k + dt/2 and ``[i, 1]`` the row at t_{k+1}
        (the grid's time (k + 1)·dt), k = b·K + i, in the layout of :meth:`rows`.

        From one vectorised evaluation when the trajectory has one (the values of
        ``trajectory.at`` to round-off), else from the object per sample; a NaN row where
        a sample cannot be read (calling the object at that time reports it).  Kept until
        another block's stages are asked for.
        """
        b = self._check_block(b)
        if self._stages is not None and self._stages[0] == b:
            return self._stages[1]
        K, dt, w = self.block_size, self.dt, 2 * self.n + 2
        ks = np.arange(b * K, min((b + 1) * K, self.steps + 1))
        # the times of the per-step path's stages: t_k + dt/2 off the grid; t_k + dt is the
        # grid's (k + 1)·dt when the samples come from the blocks, else at(t_k + dt) itself
        end = (ks + 1) * dt if self.vectorised else ks * dt + 1.0 * dt
        ts = np.concatenate([ks * dt + 0.5 * dt, end])
        got = self.trajectory.sample_block(ts) if self.vectorised else None
        if got is not None:
            rows = np.asarray(got.rows, dtype=float)
            if rows.shape != (ts.size, w):
                raise SettingError(
                    f"{type(self.trajectory).__name__}.sample_block gave rows of shape "
                    f"{rows.shape}, expected ({ts.size}, {w})"
                )
        else:
            rows = np.full((ts.size, w), np.nan)
            for i, t in enumerate(ts.tolist()):
                try:
                    rows[i] = _row(self._at(t), self.n)
                except (NhmfError, ArithmeticError, ValueError, TypeError, IndexError):
                    rows[i] = np.nan  # the per-step path reports it at t
        out = np.ascontiguousarray(rows.reshape(2, ks.size, w).transpose(1, 0, 2))
        self._stages = (b, out)
        return out

    def _per_step(self, b: int) -> tuple[np.ndarray, np.ndarray | None]:
        n, size = self.n, self.block_size
        ks = range(b * size, min((b + 1) * size, self.steps + 1))
        rows = np.full((len(ks), 2 * n + 2), np.nan)
        qs: list[np.ndarray | None] = []
        for i, k in enumerate(ks):
            d = self(k * self.dt)
            qs.append(d.q)
            try:
                rows[i] = _row(d, n)
            except (ValueError, TypeError, IndexError):
                rows[i] = np.nan
        if all(q is None for q in qs):
            return rows, None
        width = max(np.size(q) for q in qs if q is not None)
        q_d = np.full((len(ks), width), np.nan)
        for i, q in enumerate(qs):
            if q is not None and np.size(q) == width:
                q_d[i] = q
        return rows, q_d

    def _inverse(self, b: int, block: SampleBlock) -> np.ndarray | None:
        if block.q is not None:
            return np.ascontiguousarray(block.q, dtype=float)
        rows = block.rows
        if self._chained is None:
            return None
        ok = np.all(np.isfinite(rows), axis=1)
        start = self._q_tail[1] if self._q_tail and self._q_tail[0] == b - 1 else None
        Y = rows[ok, : self.n]
        Q = self._chained.psi_inv_rows(Y, start)
        if ok.all():
            q = np.ascontiguousarray(Q)
        else:
            q = np.full((rows.shape[0], Q.shape[1] if Q.size else self.n), np.nan)
            q[ok] = Q
        if Q.shape[0]:
            self._q_tail = (b, Q[-1].copy())
        elif start is not None:
            self._q_tail = (b, start)
        return q

    def __call__(self, t: float) -> Desired:
        """The sample at ``t``: on the grid from the blocks (the block of t_k is computed
        if it is not the one held), off the grid — Runge–Kutta's half steps — and where a
        row is not finite, ``trajectory.at(t)`` (with its errors)."""
        if not self.vectorised:
            return self._at(t)
        dt = self.dt
        k = round(t / dt)
        if not (0 <= k <= self.steps and abs(k * dt - t) <= self._tol):
            return self._at(t)
        b, i = divmod(k, self.block_size)
        if (b != self._b or self._block is None) and self.rows(b) is None:
            return self._at(t)  # pragma: no cover - a vectorised trajectory's block
        block = self._block
        if block is None:  # pragma: no cover
            return self._at(t)
        vals = block.rows[i].tolist()  # (plain floats: this runs once per step)
        total = sum(vals)
        if total - total != 0.0:  # a NaN or an infinity in the row (or an overflow)
            return self._at(t)  # the trajectory's own values (and errors) there
        n = self.n
        row = np.array(vals)  # a copy: a sample must not keep the whole block alive
        if not self._q_done:
            self._q, self._q_done = self._inverse(b, block), True
        qs = self._q
        qdot = block.qdot
        return Desired(
            y=row[:n],
            ud1=row[n : 2 * n],
            ud2=row[2 * n : 2 * n + 2],
            q=None if qs is None else qs[i].copy(),
            qdot=None if qdot is None else np.array(qdot[i], dtype=float),
        )
