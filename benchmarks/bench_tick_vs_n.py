"""Controller tick time against the chain length n = 3…8 (the ``chain-<n>`` systems).

    python benchmarks/bench_tick_vs_n.py [--quick] [--out benchmarks/tick_vs_n.json]

For each n: one tick of the law (15)–(19) on ``chain-n`` (q = y, a real robot's
inertia with n coordinates) and its ``path`` (see ``bench_paper.py``), its Pinocchio
floor (the two regressor passes, same arguments), the compiled tick through those
passes instead of the recursion, the fused chained-form function alone
(:mod:`nhmf.fused`) as Python and compiled (:mod:`nhmf.native`), and the
embedded-control law alone (:mod:`nhmf.backstepping`).  Prints a table and the ratio
tick(8)/tick(3); writes JSON.  Timings are never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from _timing import path, pinocchio_regressor, tick_entry, time_call
from nhmf import run, systems
from nhmf.accel import fast_tick, law_tick
from nhmf.backstepping import law
from nhmf.controller import RobustMotionForceController
from nhmf.model import load
from nhmf.trajectory import Desired


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    number, repeat = (100, 3) if quick else (2000, 7)
    rows = []
    for n in systems.CHAIN_LENGTHS:
        t0 = time.perf_counter()
        sysm = systems.get(f"chain-{n}")
        model = load(sysm.spec.robot)
        ctrl = RobustMotionForceController(
            model, sysm.constraints, sysm.chained, run.SOFT_GAINS, beta0=model.beta
        )
        setup_s = time.perf_counter() - t0
        rng = np.random.default_rng(n)
        q = rng.uniform(-0.3, 0.3, n)
        qd = sysm.constraints.R(q) @ rng.normal(size=2)
        # a desired sample near the lane change's (u_d1 ≈ 1 m/s, small chained values);
        # the straight-line code's cost does not depend on the values, and building the
        # flat trajectory symbolically would take seconds per n
        sample = Desired(
            y=rng.uniform(-0.2, 0.2, n),
            ud1=np.concatenate([[1.0], rng.uniform(-0.05, 0.05, n - 1)]),
            ud2=rng.uniform(-0.05, 0.05, 2),
        )

        L, u = law(n), rng.normal(size=2)

        def law_once(L=L, q=q, sample=sample, u=u, k=ctrl.k) -> object:
            return L.evaluate(q, sample.y, sample.ud1, sample.ud2, 0.1, u, 1.0, k)

        entry = tick_entry(ctrl, 3.0, q, qd, 0.1, sample, number=number, repeat=repeat)
        tick, floor = entry["tick"]["median_s"], entry["floor"]["median_s"]
        with pinocchio_regressor():
            via_pin = RobustMotionForceController(
                model, sysm.constraints, sysm.chained, run.SOFT_GAINS, beta0=model.beta
            )
            pin_tick = law_tick(via_pin)  # (its accelerator built here)
        via_pin_s = time_call(
            lambda c=pin_tick, q=q, qd=qd, s=sample: c(3.0, q, qd, 0.1, s),
            number=number,
            repeat=repeat,
        )["median_s"]
        fz, gains = fast_tick(ctrl).fused, fast_tick(ctrl).gain_args

        def fused_once(fz=fz, q=q, qd=qd, sample=sample, gains=gains, n=n) -> object:
            return fz.fn(
                *q.tolist(),
                *qd.tolist(),
                *sample.y.tolist(),
                *sample.ud1[:n].tolist(),
                *sample.ud2[:2].tolist(),
                0.1,
                *gains,
            )

        fused_s = time_call(fused_once, number=number, repeat=repeat)["median_s"]
        nat = fast_tick(ctrl).native
        compiled_s = None
        if nat is not None:
            kin = np.array(
                [*q, *qd, *sample.y, *sample.ud1[:n], *sample.ud2[:2], 0.1, *gains], dtype=float
            )
            kout = np.empty(nat.n_out)
            compiled_s = time_call(
                lambda nat=nat, kin=kin, kout=kout: nat.kernel(kin, kout),
                number=number,
                repeat=repeat,
            )["median_s"]
        only = time_call(law_once, number=number, repeat=repeat)["median_s"]
        rows.append(
            {
                "n": n,
                "tick_s": tick,
                "tick": entry["tick"],
                "floor_s": floor,
                "tick_over_floor": tick / floor,
                "path": entry["path"],
                "pinocchio_path_tick_s": via_pin_s,
                "pinocchio_path": path(via_pin),
                "native": nat is not None,
                "fused_function_s": fused_s,
                "compiled_kernel_s": compiled_s,
                "law_s": only,
                "setup_s": setup_s,
            }
        )
        print(
            f"n = {n}:  tick {1e6 * tick:7.1f} us ({entry['path']})  floor {1e6 * floor:5.1f} us  "
            f"via Pinocchio {1e6 * via_pin_s:5.1f} us  fused fn "
            f"{1e6 * fused_s:6.1f} us  compiled "
            + ("n/a" if compiled_s is None else f"{1e6 * compiled_s:5.2f} us")
            + f"  law alone {1e6 * only:6.1f} us  (setup {setup_s:.2f} s)"
        )
    first, last = rows[0], rows[-1]
    ratio = last["tick_s"] / first["tick_s"]
    floors = last["floor_s"] / first["floor_s"]
    via_pin = last["pinocchio_path_tick_s"] / first["pinocchio_path_tick_s"]
    print(
        f"tick(8)/tick(3) = {ratio:.2f}   (floor(8)/floor(3) = {floors:.2f}; "
        f"through Pinocchio's passes: {via_pin:.2f})"
    )
    return {
        "mode": "quick" if quick else "full",
        "rows": rows,
        "tick8_over_tick3": ratio,
        "floor8_over_floor3": floors,
        "pinocchio_path_tick8_over_tick3": via_pin,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).with_name("tick_vs_n.json")))
    args = ap.parse_args()
    out = Path(args.out)
    out.write_text(json.dumps(run_bench(quick=args.quick), indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
