"""The coupling is real (issue #27): tiago on the circle with its arm and torso held versus
moving on ``sine``; the base's wheel torques and the constraint force λ differ.

    PYTHONPATH=src python experiments/arm_coupling.py --t-end 20 --out /work/pictures/arm27

Writes ``arm_coupling.png`` (wheel torques, λ and the arm's joint errors over t) and
prints the differences.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ARM = [
    "torso_lift_joint", "arm_1_joint", "arm_2_joint", "arm_3_joint", "arm_4_joint",
    "arm_5_joint", "arm_6_joint", "arm_7_joint",
]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=20.0)
    parser.add_argument("--out", default="results/arm-coupling")
    parser.add_argument("--frequency", type=float, default=None, help="the sine's [Hz]")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nhmf.arm import SINE_FREQUENCY, ArmMotion
    from nhmf.robot import read_robot
    from nhmf.run import simulate_urdf_base

    robot = read_robot("tiago", arm=ARM)
    freq = SINE_FREQUENCY if args.frequency is None else args.frequency
    motions = {"hold": "hold", "sine": ArmMotion(robot.arm, "sine", frequency=freq)}
    runs = {
        name: simulate_urdf_base(robot, "circle", t_end=args.t_end, arm_trajectory=motion)
        for name, motion in motions.items()
    }
    hold, sine = runs["hold"], runs["sine"]
    late = hold.t > 2.0
    d_tau = np.abs(hold.tau[late, :2] - sine.tau[late, :2]).max(axis=0)
    d_lam = float(np.abs(hold.lambda_[late, 0] - sine.lambda_[late, 0]).max())
    print(f"max |tau_wheels(hold) - tau_wheels(sine)| for t > 2 s: {d_tau.round(3).tolist()} N m")
    print(f"max |lambda(hold) - lambda(sine)| for t > 2 s: {d_lam:.3f} N")
    for name, r in runs.items():
        idx = r.meta["arm"]["index"]
        base = float(np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]))
        arm = float(np.abs(r.q[-1, idx] - r.q_d[-1, idx]).max())
        print(f"{name}: final base position error {base:.3e} m, arm joint error {arm:.3e}")

    fig, ax = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    for name, r, style in (("arm held", hold, "-"), ("arm on sine", sine, "--")):
        ax[0].plot(r.t, r.tau[:, 0], style, label=f"left wheel, {name}")
        ax[0].plot(r.t, r.tau[:, 1], style, label=f"right wheel, {name}")
        ax[2].plot(r.t, r.lambda_[:, 0], style, label=name)
    for k, side in enumerate(("left", "right")):
        ax[1].plot(hold.t, sine.tau[:, k] - hold.tau[:, k], label=f"{side} wheel")
    idx = sine.meta["arm"]["index"]
    for k, name in zip(idx, sine.meta["arm"]["joints"], strict=True):
        ax[3].semilogy(sine.t, np.abs(sine.q[:, k] - sine.q_d[:, k]) + 1e-12, label=name)
    ax[0].set_ylabel("wheel torque [N m]")
    ax[1].set_ylabel("τ(sine) − τ(held) [N m]")
    ax[2].set_ylabel("constraint force λ [N]")
    ax[3].set_ylabel("|q_a − q_a,d| (sine) [rad, m]")
    ax[3].set_xlabel("t [s]")
    ax[0].set_title(
        f"tiago on the circle: the same base path, arm held vs moving (sine {freq:g} Hz)"
    )
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    name = "arm_coupling.png" if args.frequency is None else f"arm_coupling_{freq:g}Hz.png"
    fig.savefig(out / name, dpi=120)
    print(f"wrote {out / name}")


if __name__ == "__main__":
    main()
