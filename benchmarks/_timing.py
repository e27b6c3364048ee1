"""Timing helpers shared by the benchmark scripts (not a test: nothing is asserted)."""

from __future__ import annotations

import contextlib
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pinocchio as pin

from nhmf import native
from nhmf.accel import fast_tick, law_tick
from nhmf.arm import final_error


def time_call(fn: Callable[[], object], *, number: int, repeat: int) -> dict[str, float]:
    """Seconds per call of ``fn``: median, min and max over ``repeat`` runs of ``number`` calls."""
    fn()  # warm-up
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return {
        "median_s": statistics.median(samples),
        "min_s": min(samples),
        "max_s": max(samples),
        "repeat": repeat,
        "number": number,
    }


def tick_floor(ctrl: Any, t: float, q: np.ndarray, qd: np.ndarray, eta: float, des: Any):
    """The Pinocchio-only cost of the tick's regressor evaluation, as a closure.

    Two ``computeJointTorqueRegressor`` passes (Φ by two-pass polarization, see
    :mod:`nhmf.model`) with the tick's arguments, on the controller's own model and data:
    the calls the tick makes on its ``"pinocchio"`` path, and what Pinocchio needs for
    the Φ products the ``"recursion"`` path computes without calling it.
    """
    fast = fast_tick(ctrl)
    if fast is None:
        raise RuntimeError("the controller has no fused tick")
    fz = fast.fused
    n = fz.layout.n
    out = np.array(
        fz.fn(
            *q.tolist(),
            *qd.tolist(),
            *des.y.tolist(),
            *des.ud1[:n].tolist(),
            *des.ud2[:2].tolist(),
            float(eta),
            *fast.gain_args,
        )
    )
    s1, s2, s3 = fast.sl_pin
    w1, a1, w2 = out[s1].copy(), out[s2].copy(), out[s3].copy()
    model, data = ctrl.model.model, ctrl.model.data
    q_pin = ctrl.model.q_pin_unchecked(q).copy()
    zero = np.zeros(model.nv)
    Y = pin.computeJointTorqueRegressor

    def floor() -> None:
        Y(model, data, q_pin, w1, a1)
        Y(model, data, q_pin, w2, zero)

    return floor


def path(ctrl: Any) -> str:
    """How the simulator's tick of ``ctrl`` (:func:`nhmf.accel.law_tick`) runs: ``"recursion"`` (one compiled call, no Pinocchio call),
    ``"pinocchio"`` (compiled, around two Pinocchio regressor passes), ``"python"``."""
    fast = fast_tick(ctrl)
    if fast is None or fast.native is None:
        return "python"
    return "recursion" if fast.tree is not None else "pinocchio"


@contextlib.contextmanager
def per_step_path() -> Iterator[None]:
    """Runs inside the block take the per-step path (:func:`nhmf.simulate.simulate` in
    Python): no compiled closed loop (:func:`nhmf.accel.closed_loop` declines)."""
    from nhmf import accel

    real = accel.closed_loop
    accel.closed_loop = lambda *a, **k: None  # type: ignore[assignment]
    try:
        yield
    finally:
        accel.closed_loop = real  # type: ignore[assignment]


@contextlib.contextmanager
def pinocchio_regressor() -> Iterator[None]:
    """Controllers whose accelerator (:func:`nhmf.accel.fast_tick`) is built inside keep
    Pinocchio's regressor passes (no compiled recursion), for comparison with the default
    path."""
    real = native.model_tree
    native.model_tree = lambda model, products: None  # type: ignore[assignment]
    try:
        yield
    finally:
        native.model_tree = real  # type: ignore[assignment]


def time_pair(
    a: Callable[[], object], b: Callable[[], object], *, number: int, repeat: int
) -> tuple[dict[str, float], dict[str, float]]:
    """:func:`time_call` of ``a`` and ``b`` with their repeats interleaved (a, b, a, b, …).

    Both see the same machine conditions (this machine is shared), so their ratio is
    steadier than that of two separate measurements.
    """
    a()
    b()
    sa: list[float] = []
    sb: list[float] = []
    for _ in range(repeat):
        for fn, samples in ((a, sa), (b, sb)):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            samples.append((time.perf_counter() - t0) / number)

    def stats(samples: list[float]) -> dict[str, float]:
        return {
            "median_s": statistics.median(samples),
            "min_s": min(samples),
            "max_s": max(samples),
            "repeat": repeat,
            "number": number,
        }

    return stats(sa), stats(sb)


def tick_entry(
    ctrl: Any,
    t: float,
    q: np.ndarray,
    qd: np.ndarray,
    eta: float,
    des: Any,
    *,
    number: int,
    repeat: int,
) -> dict[str, Any]:
    """Tick, its Pinocchio floor and their ratio (medians), repeats interleaved, and the
    tick's :func:`path`."""
    tick = law_tick(ctrl)
    tick, floor = time_pair(
        lambda: tick(t, q, qd, eta, des),
        tick_floor(ctrl, t, q, qd, eta, des),
        number=number,
        repeat=repeat,
    )
    return {
        "tick": tick,
        "floor": floor,
        "tick_over_floor": tick["median_s"] / floor["median_s"],
        "path": path(ctrl),
    }


def arm_run_numbers(r: Any, cpu_s: float, wall_s: float) -> dict[str, Any]:
    """What the arm benchmarks report of a run ``r`` with an arm whose loop took
    ``cpu_s`` / ``wall_s``: steps, loop times, which loop ran and the final errors (base
    position [m], the arm's largest joint error [rad or m])."""
    steps = len(r.t)
    return {
        "steps": steps,
        "loop_cpu_s": cpu_s,
        "loop_wall_s": wall_s,
        "per_step_cpu_us": 1e6 * cpu_s / steps,
        "compiled_loop_steps": r.meta["compiled_loop"],
        "loop": r.meta["arm"]["loop"],
        "final_base_position_error_m": float(np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2])),
        "final_arm_joint_error": final_error(r),
    }
