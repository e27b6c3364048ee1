"""Benchmark of the Sec. IV loop: one controller tick, one simulator step, the whole run.

    python benchmarks/bench_paper.py [--quick] [--out benchmarks/paper.json]

Prints a table and writes JSON (median and spread over repeats, seconds).  The
"pinocchio floor" is the cost of the Pinocchio calls one tick needs (4 regressor passes
for Φ by polarization, CRBA and RNEA for the plant), measured in the same run.
Timings are never asserted by the tests.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from _timing import time_call
from nhmf import paper


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    number, repeat = (200, 3) if quick else (2000, 7)
    parts = paper.build()
    ctrl, plant, traj = parts["controller"], parts["plant"], parts["trajectory"]
    q = np.array([3.0, 0.1, 0.5])
    qd = ctrl.chained_state(q, np.zeros(3))["R2"] @ np.array([0.2, -0.3])
    des = traj.at(0.3)
    res: dict[str, object] = {}
    res["controller_tick"] = time_call(
        lambda: ctrl.tick(0.3, q, qd, 0.1, des), number=number, repeat=repeat
    )
    model, data = plant.model, plant.data
    qp, v = plant.to_pinocchio(q, qd)
    z = np.zeros(3)

    def floor() -> None:
        for _ in range(4):
            pin.computeJointTorqueRegressor(model, data, qp, v, z)
        pin.crba(model, data, qp)
        pin.rnea(model, data, qp, v, z)

    res["pinocchio_floor"] = time_call(floor, number=number, repeat=repeat)
    t_end = 2.0 if quick else 20.0
    runs = []
    for _ in range(1 if quick else 3):
        t0 = time.perf_counter()
        paper.simulate(t_end=t_end)
        runs.append(time.perf_counter() - t0)
    res["paper_run"] = {
        "t_end_s": t_end,
        "dt_s": 1e-3,
        "median_s": statistics.median(runs),
        "runs": runs,
    }
    res["simulator_step"] = {"median_s": statistics.median(runs) / (t_end / 1e-3)}
    tick, fl = res["controller_tick"]["median_s"], res["pinocchio_floor"]["median_s"]  # type: ignore[index]
    res["tick_over_floor"] = tick / fl
    res["machine"] = {
        "python": platform.python_version(),
        "pin": pin.__version__,
        "machine": platform.machine(),
    }
    res["mode"] = "quick" if quick else "full"
    print(
        f"controller tick   {1e6 * tick:9.1f} us   (pinocchio floor {1e6 * fl:.1f} us, ratio {tick / fl:.1f})"
    )
    print(f"simulator step    {1e6 * res['simulator_step']['median_s']:9.1f} us")  # type: ignore[index]
    print(f"paper run {t_end:g} s   {res['paper_run']['median_s']:9.2f} s")  # type: ignore[index]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few repeats and a 2 s run (for CI)")
    ap.add_argument("--out", default=str(Path(__file__).with_name("paper.json")))
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(run_bench(quick=args.quick), indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
