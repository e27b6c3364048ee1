"""Run every benchmark and write one JSON.

    python benchmarks/run_all.py [--quick] --out FILE.json

``--quick`` (a few seconds per benchmark, plus a one-off symbolic derivation for n = 7, 8
when the cache is cold) is what CI runs so the suite cannot rot; the full mode is the
documented measurement (see benchmarks/README.md).  Timings are printed and written,
never asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import bench_paper
import bench_tick_vs_n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, few repeats")
    ap.add_argument("--out", required=True, help="the JSON file to write")
    args = ap.parse_args()
    t0 = time.perf_counter()
    results = {
        "paper": bench_paper.run_bench(quick=args.quick),
        "tick_vs_n": bench_tick_vs_n.run_bench(quick=args.quick),
        "mode": "quick" if args.quick else "full",
        "python": platform.python_version(),
    }
    results["wall_s"] = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f"wrote {out} ({results['wall_s']:.1f} s)")


if __name__ == "__main__":
    main()
