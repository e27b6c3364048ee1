"""The desired trajectory on the step grid: vectorised blocks against per-step Python.

    python benchmarks/bench_sampling.py [--quick] [--out benchmarks/sampling.json]

For each trajectory, CPU per step of the desired sample on the grid t_k = k·dt (1 kHz):

- ``blocks``: :class:`nhmf.sampling.StepSamples` built and every block's ``rows(b)`` and
  ``q_d(b)`` computed (K = 4096; what a compiled loop reads), ``steps + 1`` points;
- ``sampler``: the per-step samples a Python path reads, ``StepSamples(...)(t_k)`` (a
  :class:`~nhmf.trajectory.Desired` per step from the blocks; ``at(t)`` for a trajectory
  without a vectorised form), over the first ``per_step`` points (its first block
  excluded);
- ``at``: ``trajectory.at(t_k)`` per step, over the same points.

Cases (``--quick``: the first two): the paper's circle (a ConfigurationTrajectory, Sec. IV), a CSV S-curve for the knife
edge (a SampledFlatTrajectory, position flat outputs), a CSV ellipse for the trolley
(heading flat outputs), the trolley's named circle (sympy
FlatTrajectory), the tractor with two trailers (Ψ⁻¹ by Newton), tiago's named circle and
a CSV S-curve for it (forward chart), chain-5.  Timings are printed and written, never asserted;
the machine is shared, so compare runs made side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from nhmf import run, systems
from nhmf.chained import TrolleyChainedForm
from nhmf.sampling import StepSamples
from nhmf.trajectory import FlatTrajectory, PathSamples, trolley_circle

DT = 1e-3


def _cases(quick: bool) -> dict[str, Callable[[], Any]]:
    t = np.linspace(0.0, 30.0, 301)
    ellipse = PathSamples(t, 2.5 * np.cos(0.2 * t), 1.5 * np.sin(0.2 * t), source="ellipse")
    s_curve = PathSamples(t, 0.3 * t, 0.5 * np.sin(0.18 * t), source="s-curve")
    cases: dict[str, Callable[[], Any]] = {
        "paper circle (configuration)": lambda: trolley_circle(TrolleyChainedForm()),
        "knife-edge CSV S-curve (spline, position)": lambda: FlatTrajectory.from_samples(
            s_curve, chained=systems.get("knife-edge").chained
        ),
    }
    if not quick:
        cases |= {
            "trolley CSV ellipse (spline, heading)": lambda: FlatTrajectory.from_samples(
                ellipse, chained=systems.get("trolley").chained
            ),
            "trolley circle (flat)": lambda: run.make_trajectory(
                systems.get("trolley"), "circle", radius=2.0, speed=2.0, t_end=30.0
            ),
            "tractor-2-trailers circle (flat, Newton)": lambda: run.make_trajectory(
                systems.get("tractor-2-trailers"), "circle", radius=25.0, speed=1.0, t_end=30.0
            ),
            "tiago circle (flat)": lambda: run.build_urdf_base("tiago", "circle").trajectory,
            "tiago CSV S-curve (spline, forward)": lambda: (
                run.build_urdf_base("tiago", s_curve, t_end=30.0).trajectory
            ),
            "chain-5 circle (flat)": lambda: run.make_trajectory(
                systems.get("chain-5"), "circle", radius=25.0, speed=1.0, t_end=30.0
            ),
        }
    return cases


def _cpu(fn: Callable[[], object], repeat: int) -> float:
    """The smallest CPU time [s] of ``repeat`` calls of ``fn``."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    steps, per_step, repeat = (4095, 200, 2) if quick else (30000, 2000, 5)
    out: dict[str, object] = {"dt": DT, "steps": steps, "block": 4096, "per_step_points": per_step}
    rows: dict[str, dict[str, Any]] = {}
    print(f"desired samples per step, µs of CPU ({steps + 1} grid points, blocks of 4096)")
    print(f"{'case':44s} {'blocks':>9s} {'sampler':>9s} {'at':>9s}  vectorised")
    for name, make in _cases(quick).items():
        traj = make()

        def blocks(traj: Any = traj) -> None:
            s = StepSamples(traj, dt=DT, steps=steps)
            for b in range(s.blocks):
                s.rows(b)
                s.q_d(b)

        desired = StepSamples(traj, dt=DT, steps=steps)
        desired(0.0)  # its first block computed

        def sampler(desired: Any = desired) -> None:
            for k in range(per_step):
                desired(k * DT)

        def at(traj: Any = traj) -> None:
            for k in range(per_step):
                traj.at(k * DT)

        vec = StepSamples(traj, dt=DT, steps=steps).vectorised
        blocks()  # warm-up: numpy code compiled once per trajectory
        row = {
            "vectorised": vec,
            "blocks_us": 1e6 * _cpu(blocks, repeat) / (steps + 1),
            "sampler_us": 1e6 * _cpu(sampler, repeat) / per_step,
            "at_us": 1e6 * _cpu(at, repeat) / per_step,
        }
        row["sampler_over_blocks"] = row["sampler_us"] / row["blocks_us"]
        rows[name] = row
        print(
            f"{name:44s} {row['blocks_us']:9.2f} {row['sampler_us']:9.2f} {row['at_us']:9.2f}  {vec}"
        )
    out["cases"] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one block per case, two cases")
    ap.add_argument("--out", default=None, help="JSON file to write")
    args = ap.parse_args()
    res = run_bench(quick=args.quick)
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
