"""MuJoCo's plant next to nhmf's: wall time per simulated second (printed and JSON).

    python benchmarks/bench_mujoco.py [--quick] [--out FILE.json]

For each base (diffdrive, tiago; ``--quick``: diffdrive, 1 s) and the 1 m circle at 1 kHz
control: the closed loop on nhmf's plant (:func:`nhmf.simulate.simulate`, wheel torques,
saturated), the same controller on MuJoCo (:func:`nhmf.plants.mujoco.close_loop`), and
MuJoCo's ``mj_step`` alone (the plant without the controller and the contact read-out).
Building the model and the controller is not timed.  Skips cleanly (a note in the JSON)
when ``mujoco`` is not installed.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any


def _per_sim_second(fn: Any, sim_s: float, repeat: int) -> dict[str, float]:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) / sim_s)
    samples.sort()
    return {"median_s": samples[len(samples) // 2], "min_s": samples[0], "repeat": repeat}


def bench_base(robot: str, t_end: float, repeat: int) -> dict[str, Any]:
    import mujoco

    from nhmf import run
    from nhmf.plants.mujoco import close_loop, plant_for_base
    from nhmf.simulate import SimOptions, simulate

    parts = run.build_urdf_base(robot, "circle", t_end=t_end)
    model, ctrl, traj = parts["model"], parts["controller"], parts["trajectory"]
    q0, qdot0 = run.urdf_start(parts)
    limits = run.wheel_limits(parts["geometry"])
    plant = plant_for_base(parts)
    opts = SimOptions(t_end=t_end, actuation="wheels", torque_limits=limits)

    def native() -> Any:
        return simulate(model, ctrl, traj, q0=q0, qdot0=qdot0, options=opts)

    def on_mujoco() -> Any:
        return close_loop(
            plant, ctrl, traj, model=model, q0=q0, qdot0=qdot0, t_end=t_end, torque_limits=limits
        )

    steps = round(t_end / plant.settings.timestep)

    def mj_only() -> None:
        plant.reset(q0, qdot0)
        m, d = plant.model, plant.data
        for _ in range(steps):
            mujoco.mj_step(m, d)

    native()  # warm-up (compiles, caches)
    out = {
        "robot": robot,
        "t_end_s": t_end,
        "mujoco_nv": int(plant.model.nv),
        "mujoco_ngeom": int(plant.model.ngeom),
        "nhmf_plant_loop": _per_sim_second(native, t_end, repeat),
        "mujoco_plant_loop": _per_sim_second(on_mujoco, t_end, repeat),
        "mujoco_mj_step_only": _per_sim_second(mj_only, t_end, repeat),
    }
    out["mujoco_over_nhmf"] = (
        out["mujoco_plant_loop"]["median_s"] / out["nhmf_plant_loop"]["median_s"]
    )
    return out


def run_bench(quick: bool = False) -> dict[str, Any]:
    """The measurements as a dict (``{"skipped": reason}`` without mujoco)."""
    try:
        import mujoco
    except ImportError:
        print("bench_mujoco: mujoco is not installed (pip install 'nhmf[mujoco]'): skipped")
        return {"skipped": "mujoco is not installed"}
    robots = ("diffdrive",) if quick else ("diffdrive", "tiago")
    t_end, repeat = (1.0, 1) if quick else (5.0, 3)
    res: dict[str, Any] = {"mujoco": mujoco.__version__, "bases": {}}
    for robot in robots:
        r = bench_base(robot, t_end, repeat)
        res["bases"][robot] = r
        print(
            f"{robot:>10}: wall per simulated second — nhmf plant "
            f"{r['nhmf_plant_loop']['median_s']:.3f} s, MuJoCo plant "
            f"{r['mujoco_plant_loop']['median_s']:.3f} s ({r['mujoco_over_nhmf']:.2f}x), "
            f"mj_step alone {r['mujoco_mj_step_only']['median_s']:.3f} s "
            f"(nv = {r['mujoco_nv']}, 1 kHz control, {t_end:g} s runs, median of {repeat})"
        )
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="diffdrive only, 1 s, one repeat")
    ap.add_argument("--out", default=None, help="the JSON file to write")
    args = ap.parse_args()
    res = run_bench(quick=args.quick)
    res["python"] = platform.python_version()
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=2))
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
