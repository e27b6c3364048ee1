"""One simulator step, where users are: CPU per step against the Pinocchio floor.

    python benchmarks/bench_step.py [--quick] [--out benchmarks/step.json]

For each case the closed loop of :func:`nhmf.simulate.simulate` runs ``t_end`` seconds
at 1 kHz (semi-implicit Euler) and the loop's CPU time is divided by its steps.  The
*floor* is what Pinocchio alone needs for one such step, timed on the same models and
state: CRBA and nonLinearEffects on the plant, and the two
``computeJointTorqueRegressor`` passes of Φ₁ on the controller's model.  (The compiled
tick replaces those two passes by an O(n) recursion where it can, so the floor is an
upper bound of what the step must spend in Pinocchio.)  ``ratio`` = step / floor; the
performance issue asks for ≤ 3.

Cases: the paper's trolley (generalized forces, and wheel torques with saturation),
tiago's base (massless and full wheel models, wheel torques clipped at the URDF's
``<limit effort>``), chain-8 and the tractor with two trailers (generalized forces).
Timings are printed and written, never asserted; the machine is shared, so compare
runs made side by side.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from nhmf import paper, run
from nhmf.simulate import SimOptions, simulate


def _urdf_case(wheel_model: str, t_end: float) -> dict[str, Any]:
    parts = run.build_urdf_base("tiago", "circle", wheel_model=wheel_model, t_end=t_end)
    q0, qdot0 = parts.start()
    limits = parts.robot.torque_limits()
    return {
        "plant": parts.model,
        "controller": parts.controller,
        "trajectory": parts.trajectory,
        "q0": q0,
        "qdot0": qdot0,
        "options": {"actuation": "wheels", "torque_limits": limits},
    }


def _system_case(name: str, t_end: float) -> dict[str, Any]:
    parts = run.build(name, "circle", t_end=t_end)
    sysm, traj = parts["system"], parts["trajectory"]
    des0 = traj.at(0.0)
    q0 = des0.q + np.asarray(parts["scenario"].offset)
    qdot0 = run.moving_start(sysm.constraints, sysm.chained, q0, des0)
    return {
        "plant": parts["model"],
        "controller": parts["controller"],
        "trajectory": traj,
        "q0": q0,
        "qdot0": qdot0,
        "options": {},
    }


def _paper_case(wheels: bool, t_end: float) -> dict[str, Any]:
    parts = paper.build()
    opts: dict[str, Any] = {}
    if wheels:
        opts = {"actuation": "wheels", "torque_limits": (60.0, 60.0)}
    return {
        "plant": parts["plant"],
        "controller": parts["controller"],
        "trajectory": parts["trajectory"],
        "q0": paper.Q0,
        "qdot0": None,
        "options": opts,
    }


CASES = {
    "trolley": lambda t: _paper_case(False, t),
    "trolley-wheels-saturated": lambda t: _paper_case(True, t),
    "tiago-massless-wheels": lambda t: _urdf_case("massless", t),
    "tiago-full-wheels": lambda t: _urdf_case("full", t),
    "chain-8": lambda t: _system_case("chain-8", t),
    "tractor-2-trailers": lambda t: _system_case("tractor-2-trailers", t),
}


def floor_s(case: dict[str, Any], number: int) -> float:
    """CPU seconds of CRBA + nonLinearEffects (plant) + two regressor passes (controller)."""
    plant, ctrl = case["plant"], case["controller"]
    pm, pdata = plant.model, plant.data
    cm, cd = ctrl.model.model, ctrl.model.data
    rng = np.random.default_rng(0)
    q = np.asarray(case["q0"], dtype=float)
    qp, qc = plant.q_pin_unchecked(q).copy(), ctrl.model.q_pin_unchecked(q).copy()
    v, a, z = rng.normal(size=pm.nv), rng.normal(size=cm.nv), np.zeros(cm.nv)
    Y = pin.computeJointTorqueRegressor
    t0 = time.process_time()
    for _ in range(number):
        pin.crba(pm, pdata, qp)
        pin.nonLinearEffects(pm, pdata, qp, v)
        Y(cm, cd, qc, a, a)
        Y(cm, cd, qc, a, z)
    return (time.process_time() - t0) / number


def step_s(case: dict[str, Any], t_end: float) -> tuple[float, float, int, bool]:
    """(CPU s per step, wall s per step, steps, whether every step ran in
    :class:`nhmf.accel.ClosedLoop`) of the closed loop (the whole :func:`simulate`
    call: set-up, trajectory check, loop, result arrays)."""
    opts = SimOptions(t_end=t_end, dt=1e-3, **case["options"])
    kw = {"q0": case["q0"], "qdot0": case["qdot0"], "options": opts}
    simulate(
        case["plant"],
        case["controller"],
        case["trajectory"],
        **{**kw, "options": SimOptions(t_end=0.05, **case["options"])},
    )
    t0, w0 = time.process_time(), time.perf_counter()
    res = simulate(case["plant"], case["controller"], case["trajectory"], **kw)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    steps = len(res.t)
    return cpu / steps, wall / steps, steps, res.meta.get("compiled_loop", 0) == steps


def run_bench(*, quick: bool = False) -> dict[str, Any]:
    t_end = 1.0 if quick else 10.0
    out: dict[str, Any] = {"t_end_s": t_end, "cases": {}}
    for name, make in CASES.items():
        case = make(t_end)
        cpu, wall, steps, loop = step_s(case, t_end)
        fl = floor_s(case, 500 if quick else 5000)
        row = {
            "step_cpu_us": cpu * 1e6,
            "step_wall_us": wall * 1e6,
            "floor_cpu_us": fl * 1e6,
            "ratio": cpu / fl,
            "steps": steps,
            "compiled_loop": loop,
        }
        out["cases"][name] = row
        print(
            f"{name:26s} step {row['step_cpu_us']:8.1f} us CPU ({row['step_wall_us']:8.1f} wall)"
            f"  floor {row['floor_cpu_us']:6.1f} us  ratio {row['ratio']:6.1f}"
            f"  ({'compiled loop' if loop else 'per-step path'})",
            flush=True,
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 s of motion per case")
    ap.add_argument("--out", default=None, help="JSON file to write")
    args = ap.parse_args()
    res = run_bench(quick=args.quick)
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
