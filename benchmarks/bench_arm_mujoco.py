"""tiago's torso and arm on MuJoCo (issue #27): the 30 s run on the circle with the arm
on ``sine`` (``--mj-arm-dynamics none``, 0.2 m off at the start) with the MuJoCo loop in C
(``csrc/mjloop.c``) and in Python, paired on one process: each loop's CPU and wall time,
the final errors, and how far the two runs' arrays are apart.

    python benchmarks/bench_arm_mujoco.py [--quick] [--no-python] [--out benchmarks/arm_mujoco.json]

The C loop is what ``nhmf run --plant mujoco --arm ...`` uses; the Python loop is the
same run with ``close_loop(..., compiled=False)`` (what the C loop is tested against in
tests/test_plants_mujoco.py).  Timings are never asserted.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from _timing import arm_run_numbers

TIAGO_ARM = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
ARRAYS = ("q", "qdot", "u", "z", "tau", "lambda_", "V", "V1")


def _setup(t_end: float) -> tuple[Any, Any]:
    from nhmf import run
    from nhmf.plants.mujoco import MujocoSettings, plant_for_base

    # the arm's <dynamics> in neither the plant nor the law (with them in the law, MuJoCo's
    # loop runs in Python: nhmf.friction's arm columns are not the C loop's)
    setup = run.build_urdf_base(
        "tiago", "circle", t_end=t_end, arm=",".join(TIAGO_ARM), arm_trajectory="sine",
        joint_friction="ignore",
    )  # fmt: skip
    return setup, plant_for_base(setup, MujocoSettings(arm_dynamics="none"))


def one_run(setup: Any, plant: Any, t_end: float, *, compiled: bool) -> tuple[Any, dict]:
    """(results, the loop's CPU and wall time and the final errors) of one run."""
    from nhmf.plants.mujoco import close_loop

    q0, qdot0 = setup.start(None)
    wall, cpu = time.perf_counter(), time.process_time()
    r = close_loop(
        plant, setup.controller, setup.trajectory, model=setup.model, q0=q0, qdot0=qdot0,
        t_end=t_end, torque_limits=setup.robot.torque_limits(), meta=setup.meta(),
        compiled=compiled,
    )  # fmt: skip
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return r, arm_run_numbers(r, cpu, wall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s runs instead of 30 s")
    parser.add_argument("--no-python", action="store_true", help="the C loop only")
    parser.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = parser.parse_args()
    t_end = 3.0 if args.quick else 30.0
    setup, plant = _setup(t_end)
    one_run(setup, plant, 0.01, compiled=True)  # builds (or loads) the compiled module once
    fast, c_loop = one_run(setup, plant, t_end, compiled=True)
    out: dict[str, Any] = {
        "robot": "tiago",
        "arm": list(TIAGO_ARM),
        "mj_arm_dynamics": "none",
        "t_end_s": t_end,
        "dt_s": 1e-3,
        "c_loop": c_loop,
        "python_loop": None,
    }
    if not args.no_python:
        slow, py_loop = one_run(setup, plant, t_end, compiled=False)
        out["python_loop"] = py_loop
        out["loop_cpu_ratio"] = py_loop["loop_cpu_s"] / max(c_loop["loop_cpu_s"], 1e-12)
        out["max_abs_difference"] = {
            n: float(np.max(np.abs(getattr(fast, n) - getattr(slow, n)))) for n in ARRAYS
        }
    print(json.dumps(out, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
