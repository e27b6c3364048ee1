"""The cost of a loop like a robot's (issue #26): the 40 s tiago circle run with its ideal
loop and with nhmf.conditions (100 Hz controller, 4096-tick encoders, a 1 ms delay; and
everything: noise, a disturbance), in alternating pairs on the same set-up (so that load
on a shared machine hits both alike); CPU and wall time of ``simulate`` and the ratio to
the ideal run (the issue's target: at most 2).

    python benchmarks/bench_conditions.py [--pairs 3] [--t-end 40] [--per-step] [--out FILE.json]

``--per-step`` also times the sampled loop's per-step Python path once (the compiled loop
switched off), for scale.  Prints a table; with --out, writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
import warnings

import numpy as np

from _timing import per_step_path
from nhmf import run
from nhmf.conditions import Conditions
from nhmf.simulate import SimOptions, simulate

VARIANTS = {
    "ideal": None,
    "100Hz+4096+1ms": Conditions(control_rate=100.0, encoder_ticks=4096, control_delay_s=1e-3),
    "everything": Conditions(
        control_rate=100.0,
        encoder_ticks=4096,
        control_delay_s=1e-3,
        velocity_cutoff=20.0,
        state_noise=1e-4,
        force_noise=0.1,
        disturbance="random:0.2",
        seed=1,
    ),
}


def one(parts, cond, t_end: float) -> dict[str, float]:
    q0, qdot0 = parts.start()
    opts = SimOptions(
        t_end=t_end,
        actuation="wheels",
        torque_limits=parts.robot.torque_limits(),
        conditions=cond,
    )
    cpu, wall = time.process_time(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate(
            parts.model, parts.controller, parts.trajectory, q0=q0, qdot0=qdot0, options=opts
        )
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    final = float(np.linalg.norm(res.q[-1, :2] - res.q_d[-1, :2]))
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "final_position_error_m": final,
        "compiled_steps": int(res.meta["compiled_loop"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=40.0)
    ap.add_argument("--per-step", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    parts = run.build_urdf_base("tiago", "circle", t_end=args.t_end)
    for cond in VARIANTS.values():  # warm: compiled once, cached
        one(parts, cond, 1.0)
    rows: dict[str, list[dict[str, float]]] = {k: [] for k in VARIANTS}
    for _ in range(args.pairs):
        for name, cond in VARIANTS.items():
            rows[name].append(one(parts, cond, args.t_end))
    out: dict[str, object] = {
        "t_end_s": args.t_end,
        "pairs": args.pairs,
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
    }
    ideal_cpu = statistics.median(r["cpu_s"] for r in rows["ideal"])
    table = {}
    print(f"tiago circle, {args.t_end:g} s at dt = 1 ms, median of {args.pairs} alternating runs")
    print(f"{'loop':>16} {'CPU [s]':>9} {'wall [s]':>9} {'CPU ratio':>9} {'final |e_xy| [m]':>17}")
    for name, rs in rows.items():
        cpu = statistics.median(r["cpu_s"] for r in rs)
        wall = statistics.median(r["wall_s"] for r in rs)
        table[name] = {
            "cpu_s": cpu,
            "wall_s": wall,
            "cpu_ratio": cpu / ideal_cpu,
            "final_position_error_m": rs[0]["final_position_error_m"],
            "compiled_steps": rs[0]["compiled_steps"],
        }
        print(
            f"{name:>16} {cpu:9.3f} {wall:9.3f} {cpu / ideal_cpu:9.2f} "
            f"{rs[0]['final_position_error_m']:17.3e}"
        )
    out["runs"] = table
    if args.per_step:
        with per_step_path():  # the sampled loop's per-step path
            r = one(parts, VARIANTS["100Hz+4096+1ms"], args.t_end)
        out["per_step_100Hz"] = r
        print(f"{'per-step path':>16} {r['cpu_s']:9.3f} {r['wall_s']:9.3f} "
              f"{r['cpu_s'] / ideal_cpu:9.2f} {r['final_position_error_m']:17.3e}")  # fmt: skip
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
