"""Your own path on tiago: samples -> flat outputs -> a run -> figures and a Meshcat page.

Run from the repository (the test suite runs it too, with a short horizon):

    .venv/bin/python examples/own_path.py --out results/example --t-end 6

1. a hand-made S-curve is written as a CSV (t, x, y), as a recorder or planner would;
2. ``PathSamples.read_csv`` reads it and ``FlatTrajectory.from_samples`` turns it into
   flat outputs with exact derivatives (a spline), checked against Assumption A1;
3. ``run.simulate_urdf_base`` closes the loop on tiago (wheel torques, arm locked),
   starting 5 cm beside the path;
4. the figures (``plots.write_figures``), one self-contained Meshcat page
   (``viz.Playback.write_html``; in a notebook, ``Playback.vis.jupyter_cell()`` shows the
   live viewer instead) and the run's ``config.toml`` (``nhmf run --config`` repeats it).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from nhmf import config, plots, run, viz
from nhmf.trajectory import FlatTrajectory, PathSamples


def s_curve_csv(path: Path, *, duration: float = 20.0, speed: float = 0.3) -> Path:
    """An S-curve: ``speed`` along x, one period of a 0.5 m sway (101 samples)."""
    t = np.linspace(0.0, duration, 101)
    x = speed * t
    y = 0.5 * np.sin(2 * np.pi * x / (speed * duration))
    np.savetxt(path, np.c_[t, x, y], delimiter=",", header="t,x,y", comments="")
    return path


def main(argv: list[str] | None = None) -> dict[str, float]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/example", help="output folder")
    p.add_argument("--t-end", type=float, default=6.0, help="horizon [s]")
    p.add_argument("--fps", type=float, default=10.0, help="animation keyframes per second")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    path = PathSamples.read_csv(s_curve_csv(out / "s_curve.csv"))
    # the same check nhmf run does: the chart chosen for tiago is `forward` (y1 = x)
    traj = run.build_urdf_base("tiago", path, t_end=args.t_end).trajectory
    print(
        f"{path.source}: {path.t.size} samples, spline degree {traj.degree}, "
        f"|u_d1| in [{traj.min_ud1:.3g}, {traj.peak_ud1:.3g}] (A1 holds)"
    )
    same = FlatTrajectory.from_samples(path, chained=traj.chained, t_end=args.t_end)
    print(f"y_d(1 s) = {np.round(same.at(1.0).y, 6).tolist()} (from Python directly: the same)")

    results = run.simulate_urdf_base("tiago", path, offset=(0.0, 0.05, 0.0), t_end=args.t_end)
    err = np.linalg.norm(results.q[:, :2] - results.q_d[:, :2], axis=1)
    print(f"position error: start {err[0]:.3g} m, final {err[-1]:.3g} m")

    written = plots.write_figures(results, out, formats=("png",))
    with viz.Playback(viz.robot_of(results), results) as pb:
        written.append(pb.write_html(out / "own_path.html", fps=args.fps))
    settings = {
        "system": "tiago",
        "trajectory": str(Path(path.source).resolve()),
        "t_end": args.t_end,
    }
    written.append(config.write(out, "run", settings, results.meta["gains"]))
    print("wrote: " + ", ".join(str(w) for w in written))
    return {"start": float(err[0]), "final": float(err[-1])}


if __name__ == "__main__":
    main()
