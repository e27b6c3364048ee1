"""Mobile manipulators' closed loops (issue #27): tiago on the circle with its torso and
seven arm joints on ``sine`` for 30 s (n = 11), with its arm's URDF friction (the
default), on the compiled loop and on the per-step path, paired; tiago without that
friction (``ignore``) and Stretch (lift and arm, n = 8) on the compiled loop: the loop's
CPU and wall time and the must-show errors at the end.

    python benchmarks/bench_arm.py [--quick] [--no-per-step] [--out benchmarks/arm.json]

The target of issue #27 is a loop CPU ≤ 2 s for the 30 s tiago run.  The compiled loop
(:func:`nhmf.accel.closed_loop`) is what ``nhmf run`` uses; the per-step path is the same
run with the compiled loop turned off (the reference tick and the numeric plant per step,
what the compiled loop is tested against in tests/test_accel.py).  The runs of a pair are
interleaved on one process: the machine's load reaches both.  Timings are never asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from pathlib import Path
from typing import Any

from _timing import arm_run_numbers, per_step_path
from nhmf.robot import read_robot
from nhmf.run import simulate_urdf_base

TIAGO_ARM = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
STRETCH = "stretch_urdf:stretch_description_SE3_eoa_wrist_dw3_tool_sg3"
STRETCH_ARM = ("joint_lift", "joint_arm_l3", "joint_arm_l2", "joint_arm_l1", "joint_arm_l0")
TARGET_CPU_S = 2.0


def one_run(robot: Any, t_end: float, *, compiled: bool) -> dict[str, Any]:
    """The loop's CPU and wall time and the final errors of one run (``compiled``: the
    compiled loop, else the per-step path)."""
    with contextlib.nullcontext() if compiled else per_step_path():
        wall, cpu = time.perf_counter(), time.process_time()
        r = simulate_urdf_base(robot, "circle", t_end=t_end, arm_trajectory="sine")
        total = {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}
    numbers = arm_run_numbers(r, r.meta["cpu_time_s"], r.meta["wall_time_s"])
    return {**numbers, "whole_call": total, "status": r.meta["status"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s runs instead of 30 s")
    parser.add_argument("--no-per-step", action="store_true", help="the compiled loop only")
    parser.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = parser.parse_args()
    t_end = 3.0 if args.quick else 30.0
    # tiago with its arm's URDF friction (the default, ``model``: the law's friction
    # columns on v_r and the plant's lagged damper, both on the compiled loop), and
    # without it (``ignore``) on the compiled loop for comparison
    tiago = read_robot("tiago", arm=TIAGO_ARM)
    tiago_ignore = read_robot("tiago", arm=TIAGO_ARM, joint_friction="ignore")
    stretch = read_robot(STRETCH, arm=STRETCH_ARM)
    one_run(tiago, 0.01, compiled=True)  # builds (or loads) the compiled modules once
    one_run(tiago_ignore, 0.01, compiled=True)
    one_run(stretch, 0.01, compiled=True)
    compiled = one_run(tiago, t_end, compiled=True)
    per_step = None if args.no_per_step else one_run(tiago, t_end, compiled=False)
    out: dict[str, Any] = {
        "robot": "tiago",
        "arm": list(TIAGO_ARM),
        "joint_friction": "model",
        "n": 3 + len(TIAGO_ARM),
        "t_end_s": t_end,
        "dt_s": 1e-3,
        "target_loop_cpu_s": TARGET_CPU_S * t_end / 30.0,
        "compiled": compiled,
        "per_step": per_step,
        "loop_cpu_ratio": None
        if per_step is None
        else per_step["loop_cpu_s"] / max(compiled["loop_cpu_s"], 1e-12),
        "compiled_without_arm_friction": one_run(tiago_ignore, t_end, compiled=True),
        "stretch": {
            "robot": STRETCH,
            "arm": list(STRETCH_ARM),
            "n": 3 + len(STRETCH_ARM),
            "compiled": one_run(stretch, t_end, compiled=True),
        },
    }
    print(json.dumps(out, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
