"""Run every benchmark and write one JSON.

    python benchmarks/run_all.py [--quick] --out FILE.json

``--quick`` (a few seconds in all, plus one-off symbolic derivations — the laws for
n = 7, 8 and the fused code of :mod:`nhmf.fused` — when the cache is cold) is what CI runs so the suite cannot rot; the full mode is the
documented measurement (see benchmarks/README.md).  Timings are printed and written,
never asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import bench_kernels
import bench_mujoco
import bench_paper
import bench_robots
import bench_sampling
import bench_step
import bench_tick_vs_n
import bench_urdf_readers
import published_robots


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, few repeats")
    ap.add_argument("--out", required=True, help="the JSON file to write")
    args = ap.parse_args()
    t0 = time.perf_counter()
    results: dict[str, object] = {}
    section_s: dict[str, float] = {}
    for name, bench in (
        ("paper", bench_paper),
        ("kernels", bench_kernels),
        ("robots", bench_robots),
        ("tick_vs_n", bench_tick_vs_n),
        ("step", bench_step),
        ("sampling", bench_sampling),
        ("published_robots", published_robots),
        ("urdf_readers", bench_urdf_readers),
        ("mujoco", bench_mujoco),
    ):
        t1 = time.perf_counter()
        results[name] = bench.run_bench(quick=args.quick)
        section_s[name] = time.perf_counter() - t1
    results["mode"] = "quick" if args.quick else "full"
    results["python"] = platform.python_version()
    results["section_wall_s"] = section_s
    paper, n = results["paper"], results["tick_vs_n"]
    results["targets"] = {  # the figures the performance issue asks for (never asserted)
        "paper_tick_over_floor": paper["tick_over_floor"],  # type: ignore[index]
        "paper_tick_path": paper["path"],  # type: ignore[index]
        "paper_run_20s_s": paper["paper_run"]["median_s"] if not args.quick else None,  # type: ignore[index]
        "tick8_over_tick3": n["tick8_over_tick3"],  # type: ignore[index]
        # the two regressor passes themselves grow this much from chain-3 to chain-8
        "floor8_over_floor3": n["floor8_over_floor3"],  # type: ignore[index]
        # the same ticks through Pinocchio's two regressor passes instead of the recursion
        "pinocchio_path_tick8_over_tick3": n["pinocchio_path_tick8_over_tick3"],  # type: ignore[index]
        # one simulator step against its Pinocchio floor, per case (issue: <= 3)
        "step_over_floor": {
            name: row["ratio"]
            for name, row in results["step"]["cases"].items()  # type: ignore[index]
        },
        # reading and detecting a URDF of 20,000 fixed links (issue: < 2 s)
        "read_20000_links_s": results["published_robots"]["urdf"][  # type: ignore[index]
            "read_and_detect_20000_links_wall_s"
        ],
        # the MuJoCo closed loop against MuJoCo's bare mj_step loop, paired (issue: <= 1.5)
        "mujoco_loop_over_mj_step": {
            name: row["loop_over_mj_step"]
            for name, row in results["mujoco"].get("bases", {}).items()  # type: ignore[attr-defined]
        },
    }
    results["wall_s"] = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f"wrote {out} ({results['wall_s']:.1f} s)")


if __name__ == "__main__":
    main()
