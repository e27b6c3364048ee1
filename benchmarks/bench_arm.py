"""A mobile manipulator's closed loop (issue #27): tiago on the circle with its torso and
seven arm joints on ``sine`` for 30 s (n = 11), the loop's CPU and wall time.

    python benchmarks/bench_arm.py [--quick] [--out benchmarks/arm.json]

The target of issue #27 is a loop CPU ≤ 2 s for the 30 s run.  An arm's constraints
(:class:`nhmf.arm.ArmConstraints`) have no symbolic form yet, so the run takes the
per-step Python path (``meta["arm"]["loop"]``), not the compiled loop; this script
measures where that stands (and the per-step cost).  Timings are never asserted.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from nhmf.robot import read_robot
from nhmf.run import simulate_urdf_base

ARM = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
TARGET_CPU_S = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 3 s run instead of 30 s")
    parser.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = parser.parse_args()
    t_end = 3.0 if args.quick else 30.0
    robot = read_robot("tiago", arm=ARM)
    wall, cpu = time.perf_counter(), time.process_time()
    r = simulate_urdf_base(robot, "circle", t_end=t_end, arm_trajectory="sine")
    total = {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}
    idx = r.meta["arm"]["index"]
    steps = len(r.t)
    out = {
        "robot": "tiago",
        "arm": list(ARM),
        "n": int(r.q.shape[1]),
        "t_end_s": t_end,
        "dt_s": r.meta["dt"],
        "steps": steps,
        "loop_cpu_s": r.meta["cpu_time_s"],
        "loop_wall_s": r.meta["wall_time_s"],
        "per_step_cpu_us": 1e6 * r.meta["cpu_time_s"] / steps,
        "compiled_loop_steps": r.meta["compiled_loop"],
        "target_loop_cpu_s": TARGET_CPU_S if not args.quick else TARGET_CPU_S * t_end / 30.0,
        "whole_call": total,
        "final_base_position_error_m": float(np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2])),
        "final_arm_joint_error": float(np.abs(r.q[-1, idx] - r.q_d[-1, idx]).max()),
        "loop": r.meta["arm"]["loop"],
    }
    print(json.dumps(out, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
