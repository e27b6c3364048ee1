"""MuJoCo's plant next to nhmf's: wall time per simulated second (printed and JSON).

    python benchmarks/bench_mujoco.py [--quick] [--out FILE.json]

For each base (diffdrive, tiago; ``--quick``: diffdrive, 1 s) and the 1 m circle at 1 kHz
control: the closed loop on nhmf's plant (:func:`nhmf.simulate.simulate`, wheel torques,
saturated), the same controller on MuJoCo (:func:`nhmf.plants.mujoco.close_loop`: its
loop in C, ``mujoco_plant_loop``, and with ``compiled=False`` the Python loop,
``mujoco_plant_loop_python``), and MuJoCo's ``mj_step`` alone in a Python loop (the
plant without the controller and the contact read-out: coasting from the start,
``mujoco_mj_step_only``, and replaying the C loop's torques,
``mujoco_mj_step_replay``).  The MuJoCo loops and
``mj_step`` alone are timed paired (interleaved in each repeat, wall and CPU):
``loop_over_mj_step`` is the median of the per-repeat ratios of the C loop's time to
``mj_step``'s (the issue's target: at most 1.5), ``python_loop_over_mj_step`` the same
for the Python loop, ``loop_over_mj_step_replay`` the C loop against the replay (what
nhmf adds to MuJoCo's own work on the same motion).  Building the model and the controller is not timed.  Skips
cleanly (a note in the JSON) when ``mujoco`` is not installed.  Nothing is asserted.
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


def _mj_steps(plant: Any, q0: Any, qdot0: Any, t_end: float, tau: Any = None) -> None:
    """MuJoCo's ``mj_step`` alone for ``t_end`` seconds from (q0, q̇0): the plant without
    a controller or the contact read-out; with ``tau`` (a run's wheel torques, one row
    per 1 ms control step) those torques replayed, MuJoCo then doing the physics of the
    closed loop (a driven robot costs MuJoCo more than a coasting one)."""
    import mujoco

    plant.reset(q0, qdot0)
    m, d = plant.model, plant.data
    steps = round(t_end / plant.settings.timestep)
    if tau is None:
        for _ in range(steps):
            mujoco.mj_step(m, d)
        return
    sub = max(1, round(steps / (len(tau) - 1)))
    for k in range(steps):
        if k % sub == 0:
            d.ctrl[:] = tau[k // sub]
        mujoco.mj_step(m, d)


def bench_base(robot: str, t_end: float, repeat: int) -> dict[str, Any]:

    from nhmf import run
    from nhmf.plants.mujoco import close_loop, plant_for_base
    from nhmf.simulate import SimOptions, simulate

    parts = run.build_urdf_base(robot, "circle", t_end=t_end)
    model, ctrl, traj = parts.model, parts.controller, parts.trajectory
    q0, qdot0 = parts.start()
    limits = parts.robot.torque_limits()
    plant = plant_for_base(parts)
    opts = SimOptions(t_end=t_end, actuation="wheels", torque_limits=limits)

    def native() -> Any:
        return simulate(model, ctrl, traj, q0=q0, qdot0=qdot0, options=opts)

    def on_mujoco(compiled: bool = True) -> Any:
        return close_loop(
            plant, ctrl, traj, model=model, q0=q0, qdot0=qdot0, t_end=t_end,
            torque_limits=limits, compiled=compiled,
        )  # fmt: skip

    def mj_only() -> None:
        _mj_steps(plant, q0, qdot0, t_end)

    native()  # warm-up (compiles, caches)
    first = on_mujoco()
    compiled_steps = first.meta["compiled_loop"]

    def mj_replay() -> None:
        _mj_steps(plant, q0, qdot0, t_end, first.tau)

    out = {
        "robot": robot,
        "t_end_s": t_end,
        "mujoco_nv": int(plant.model.nv),
        "mujoco_ngeom": int(plant.model.ngeom),
        "mujoco_compiled_steps": int(compiled_steps),
        "nhmf_plant_loop": _per_sim_second(native, t_end, repeat),
    }
    paired = _paired(
        {
            "mujoco_plant_loop": on_mujoco,
            "mujoco_mj_step_only": mj_only,
            "mujoco_mj_step_replay": mj_replay,
            "mujoco_plant_loop_python": lambda: on_mujoco(False),
        },
        t_end,
        repeat,
    )
    out.update(paired["timings"])
    out["loop_over_mj_step"] = paired["ratio"]["mujoco_plant_loop"]
    out["python_loop_over_mj_step"] = paired["ratio"]["mujoco_plant_loop_python"]
    out["loop_over_mj_step_replay"] = (
        paired["ratio"]["mujoco_plant_loop"] / (paired["ratio"]["mujoco_mj_step_replay"])
    )
    out["mujoco_over_nhmf"] = (
        out["mujoco_plant_loop"]["median_s"] / out["nhmf_plant_loop"]["median_s"]
    )
    return out


def _paired(fns: dict[str, Any], sim_s: float, repeat: int) -> dict[str, Any]:
    """Each of ``fns`` once per repeat, interleaved; per simulated second, wall and CPU
    (medians), and each one's median per-repeat wall ratio to ``mujoco_mj_step_only``."""
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall[name].append((time.perf_counter() - w0) / sim_s)
            cpu[name].append((time.process_time() - c0) / sim_s)
    base = wall["mujoco_mj_step_only"]

    def median(xs: list[float]) -> float:
        return sorted(xs)[len(xs) // 2]

    timings = {
        k: {
            "median_s": median(wall[k]),
            "min_s": min(wall[k]),
            "median_cpu_s": median(cpu[k]),
            "repeat": repeat,
        }
        for k in fns
    }
    ratio = {k: median([a / b for a, b in zip(wall[k], base, strict=True)]) for k in fns}
    return {"timings": timings, "ratio": ratio}


def bench_paper_vs_mj_step(t_end: float, repeat: int) -> dict[str, Any]:
    """The paper's closed loop (:func:`nhmf.simulate.simulate` of Sec. IV: trajectory,
    tick, plant, record, with its set-up and result arrays) against MuJoCo's Python ``mj_step`` loop alone on the two-wheel diff drive (four
    ground contacts, 1 kHz), per simulated second, repeats interleaved (wall and CPU)."""

    from nhmf import paper, run
    from nhmf.plants.mujoco import plant_for_base

    parts = run.build_urdf_base("diffdrive", "circle", t_end=t_end)
    q0, qdot0 = parts.start()
    plant = plant_for_base(parts)

    def mj_loop() -> None:
        _mj_steps(plant, q0, qdot0, t_end)

    from nhmf.simulate import SimOptions, simulate

    pp = paper.build()
    opts = SimOptions(t_end=t_end)

    def paper_loop() -> None:  # the whole simulate() call, its parts built beforehand
        simulate(
            pp["plant"],
            pp["controller"],
            pp["trajectory"],
            q0=paper.Q0,
            qdot0=paper.QDOT0,
            lambda_d=paper.LAMBDA_D,
            options=opts,
        )

    paper_loop()  # warm-up (compiles, caches)
    out: dict[str, list[tuple[float, float]]] = {"paper": [], "mj_step": []}
    for _ in range(repeat):
        for name, fn in (("paper", paper_loop), ("mj_step", mj_loop)):
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            out[name].append(
                ((time.perf_counter() - w0) / t_end, (time.process_time() - c0) / t_end)
            )
    res: dict[str, Any] = {"t_end_s": t_end, "mujoco_timestep_s": plant.settings.timestep}
    for name, samples in out.items():
        walls, cpus = sorted(w for w, _ in samples), sorted(c for _, c in samples)
        res[name] = {"median_wall_s": walls[len(walls) // 2], "median_cpu_s": cpus[len(cpus) // 2]}
    res["paper_over_mj_step_cpu"] = res["paper"]["median_cpu_s"] / res["mj_step"]["median_cpu_s"]
    return res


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
            f"{r['nhmf_plant_loop']['median_s'] * 1e3:.1f} ms, MuJoCo plant (loop in C) "
            f"{r['mujoco_plant_loop']['median_s'] * 1e3:.1f} ms "
            f"({r['mujoco_over_nhmf']:.2f}x nhmf's), mj_step alone "
            f"{r['mujoco_mj_step_only']['median_s'] * 1e3:.1f} ms: loop / mj_step "
            f"{r['loop_over_mj_step']:.2f} (paired); the Python loop "
            f"{r['mujoco_plant_loop_python']['median_s'] * 1e3:.0f} ms "
            f"({r['python_loop_over_mj_step']:.1f}x mj_step); loop / mj_step replaying its "
            f"torques {r['loop_over_mj_step_replay']:.2f} "
            f"(nv = {r['mujoco_nv']}, 1 kHz control, {t_end:g} s runs, median of {repeat})"
        )
    pv = bench_paper_vs_mj_step(2.0 if quick else 10.0, 1 if quick else 3)
    res["paper_vs_mj_step"] = pv
    print(
        f"per simulated second, CPU: nhmf paper loop {pv['paper']['median_cpu_s'] * 1e3:.1f} ms, "
        f"MuJoCo mj_step loop (diffdrive, 4 contacts, {pv['mujoco_timestep_s'] * 1e3:g} ms step) "
        f"{pv['mj_step']['median_cpu_s'] * 1e3:.1f} ms: ratio {pv['paper_over_mj_step_cpu']:.2f}"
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
