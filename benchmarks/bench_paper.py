"""Benchmark of the Sec. IV loop: controller tick, simulator step, the whole run.

    python benchmarks/bench_paper.py [--quick] [--out benchmarks/paper.json]

Prints a table and writes JSON (median and spread over repeats, seconds).  Floors, the
Pinocchio-only cost of the same evaluations, are measured in the same run:

- tick: the two ``computeJointTorqueRegressor`` passes that give Pinocchio's Φ at the
  tick's arguments (two-pass polarization);
- step: the tick's two passes plus the plant's ``crba`` and ``nonLinearEffects``.

The tick runs compiled (:mod:`nhmf.native`) when a C compiler is there; ``"path"`` in the
JSON says how: ``"recursion"`` (one compiled call that computes Φ₁ᵀR₂ũ and Φ₁θ by the
recursion of :func:`nhmf.native.tree`, no Pinocchio call), ``"pinocchio"`` (compiled
code around the two regressor passes) or ``"python"``.  Timed for comparison: the
compiled tick through Pinocchio's passes (``pinocchio_path_tick``), the Python tick (the
same generated code run by the interpreter, ``NHMF_NATIVE=0``) and the reference tick
(``_tick_reference``: the constraint and chained-form objects' numeric methods, the
backstepping law and ``model.Phi``).  Timings are never asserted by the tests.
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

from _timing import path, pinocchio_regressor, tick_entry, tick_floor, time_call
from nhmf import paper
from nhmf.accel import fast_tick, law_tick


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    number, repeat = (300, 3) if quick else (3000, 9)
    parts = paper.build()
    ctrl, plant, traj = parts["controller"], parts["plant"], parts["trajectory"]
    q = np.array([3.0, 0.1, 0.5])
    qd = ctrl.chained_state(q, np.zeros(3))["R2"] @ np.array([0.2, -0.3])
    des = traj.at(0.3)
    res: dict[str, object] = {}
    entry = tick_entry(ctrl, 0.3, q, qd, 0.1, des, number=number, repeat=repeat)
    res["controller_tick"] = entry["tick"]
    res["pinocchio_floor"] = entry["floor"]
    res["tick_over_floor"] = entry["tick_over_floor"]
    res["floor_calls"] = "2 x computeJointTorqueRegressor"
    res["native"] = fast_tick(ctrl).native is not None
    res["path"] = entry["path"]
    with pinocchio_regressor():
        via_pin = paper.build()["controller"]
        fast_tick(via_pin)
    pin_tick = law_tick(via_pin)
    res["pinocchio_path_tick"] = time_call(
        lambda: pin_tick(0.3, q, qd, 0.1, des), number=number, repeat=repeat
    )
    res["pinocchio_path_tick"]["path"] = path(via_pin)  # type: ignore[index]
    fast = fast_tick(ctrl)
    nat = fast.native
    fast.native = None  # the same controller on its Python path
    res["python_tick"] = time_call(
        lambda: fast(0.3, q, qd, 0.1, des), number=number // 3, repeat=repeat
    )
    fast.native = nat
    res["reference_tick"] = time_call(
        lambda: ctrl._tick_reference(0.3, q, qd, 0.1, des), number=number // 3, repeat=repeat
    )
    tick_pin = tick_floor(ctrl, 0.3, q, qd, 0.1, des)
    model, data = plant.model, plant.data
    qp = plant.q_pin_unchecked(q)

    def step_floor() -> None:
        tick_pin()
        pin.crba(model, data, qp)
        pin.nonLinearEffects(model, data, qp, qd)

    res["step_floor"] = time_call(step_floor, number=number, repeat=repeat)
    res["step_floor_calls"] = "2 x computeJointTorqueRegressor + crba + nonLinearEffects"
    t_end = 2.0 if quick else 20.0
    paper.simulate(t_end=0.05)  # warm (imports, compiled code)
    runs, loops = [], []
    for _ in range(1 if quick else 5):
        t0 = time.perf_counter()
        r = paper.simulate(t_end=t_end)
        runs.append(time.perf_counter() - t0)
        loops.append(float(r.meta["wall_time_s"]))
    steps = t_end / 1e-3
    res["paper_run"] = {
        "t_end_s": t_end,
        "dt_s": 1e-3,
        "median_s": statistics.median(runs),
        "min_s": min(runs),
        "max_s": max(runs),
        "runs": runs,
        "note": "paper.simulate(t_end) end to end: build, trajectory check, loop, arrays",
    }
    res["simulator_step"] = {
        "median_s": statistics.median(loops) / steps,
        "min_s": min(loops) / steps,
        "max_s": max(loops) / steps,
        "note": "the loop's wall time (meta.wall_time_s) per step: tick + plant + integration",
    }
    res["step_over_floor"] = res["simulator_step"]["median_s"] / res["step_floor"]["median_s"]  # type: ignore[index]
    res["machine"] = {
        "python": platform.python_version(),
        "pin": pin.__version__,
        "numpy": np.__version__,
        "machine": platform.machine(),
    }
    res["mode"] = "quick" if quick else "full"
    tick, fl = entry["tick"]["median_s"], entry["floor"]["median_s"]
    print(
        f"controller tick   {1e6 * tick:9.1f} us   (pinocchio floor {1e6 * fl:.2f} us, ratio {tick / fl:.2f}; "
        f"path: {res['path']}; through Pinocchio's passes "
        f"{1e6 * res['pinocchio_path_tick']['median_s']:.1f} us; "  # type: ignore[index]
        f"Python tick {1e6 * res['python_tick']['median_s']:.1f} us; "  # type: ignore[index]
        f"reference path {1e6 * res['reference_tick']['median_s']:.1f} us)"  # type: ignore[index]
    )
    print(
        f"simulator step    {1e6 * res['simulator_step']['median_s']:9.1f} us   "  # type: ignore[index]
        f"(pinocchio floor {1e6 * res['step_floor']['median_s']:.1f} us)"  # type: ignore[index]
    )
    print(f"paper run {t_end:g} s   {res['paper_run']['median_s']:9.3f} s")  # type: ignore[index]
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
