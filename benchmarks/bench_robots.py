"""Controller tick for URDF robots: tiago's base, and tiago with 11 moving bodies.

    python benchmarks/bench_robots.py [--quick] [--out benchmarks/robots.json]

- ``tiago``: :func:`nhmf.run.build_urdf_base` ("tiago", circle): every non-wheel joint
  locked, massless wheels, n = 3, one moving body (the base with the arm folded in).
- ``tiago_11_bodies``: the same base with the torso lift, the seven arm joints and the
  two head joints left free (n = 13, 11 moving bodies: 110 inertial parameters in
  Φ₁).  The law needs p = 2, so the ten joints are *held* by velocity constraints
  q̇_j = 0 (extra rows of J, zero rows of R): the controller's regressor and Pinocchio's
  evaluations run over the whole 14-joint tree.  This is a benchmark set-up (the
  wrapper below), not a physical claim about tiago's arm.

For each: the tick (its ``path``, see ``bench_paper.py``), the Pinocchio-only floor of
the same evaluations (the two regressor passes) and the ratio, and the same tick through
those passes (``pinocchio_path_tick``).  Timings are never asserted.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from _timing import path, pinocchio_regressor, tick_entry, time_call
from nhmf import run
from nhmf.accel import fast_tick, law_tick
from nhmf.constraints import NonholonomicConstraints
from nhmf.controller import Gains, RobustMotionForceController
from nhmf.model import load
from nhmf.trajectory import Desired

HELD = (
    "torso_lift_joint",
    *(f"arm_{i}_joint" for i in range(1, 8)),
    "head_1_joint",
    "head_2_joint",
)


class HeldJoints(NonholonomicConstraints):
    """A base's constraints on q[:3], with the remaining coordinates held (q̇_j = 0)."""

    def __init__(self, base: NonholonomicConstraints, n: int) -> None:
        self.base, self.n = base, n
        self.m = base.m + (n - base.n)
        self.r = base.r

    def J(self, q: np.ndarray) -> np.ndarray:
        b = self.base
        J = np.zeros((self.m, self.n))
        J[: b.m, : b.n] = b.J(q[: b.n])
        J[b.m :, b.n :] = np.eye(self.n - b.n)
        return J

    def R(self, q: np.ndarray) -> np.ndarray:
        R = np.zeros((self.n, 2))
        R[: self.base.n] = self.base.R(q[: self.base.n])
        return R

    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        Rd = np.zeros((self.n, 2))
        b = self.base.n
        Rd[:b] = self.base.Rdot(q[:b], qdot[:b])
        return Rd

    def B(self, q: np.ndarray) -> np.ndarray:
        B = np.zeros((self.n, self.r))
        B[: self.base.n] = self.base.B(q[: self.base.n])
        return B

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any] | None:
        import sympy as sp

        ex = self.base.symbolic(q[: self.base.n])
        if ex is None:
            return None
        R = sp.zeros(self.n, 2)
        R[: self.base.n, :] = ex["R"]
        return {"R": R}


def _case(ctrl: RobustMotionForceController, rng: np.random.Generator) -> dict[str, Any]:
    n = ctrl.constraints.n
    q = np.zeros(n)
    q[:3] = rng.uniform(-0.3, 0.3, 3)
    qd = ctrl.constraints.R(q) @ np.array([0.3, 0.2])
    des = Desired(y=np.array([0.1, 1.0, 0.0]), ud1=np.array([0.3, 0.0, 0.0]), ud2=np.zeros(2))
    return {"t": 0.3, "q": q, "qd": qd, "eta": 0.1, "des": des}


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    number, repeat = (200, 3) if quick else (2000, 7)
    rng = np.random.default_rng(8)
    out: dict[str, object] = {"mode": "quick" if quick else "full"}
    parts = run.build_urdf_base("tiago", "circle")
    base_ctrl = parts.controller
    big = load("tiago", keep=list(HELD))
    cons = HeldJoints(parts.constraints, big.n)

    def big_controller() -> RobustMotionForceController:
        gains = Gains(
            K_e=5.0 * big.D(np.zeros(big.n)), rho=0.2 * float(np.linalg.norm(big.beta)), eps=20.0
        )
        return RobustMotionForceController(big, cons, parts.chained, gains, beta0=big.beta)

    big_ctrl = big_controller()
    with pinocchio_regressor():  # the same ticks through Pinocchio's two regressor passes
        via_pin = {
            "tiago": run.build_urdf_base("tiago", "circle").controller,
            "tiago_11_bodies": big_controller(),
        }
        for other in via_pin.values():
            fast_tick(other)
    for name, ctrl in (("tiago", base_ctrl), ("tiago_11_bodies", big_ctrl)):
        c = _case(ctrl, rng)
        entry = tick_entry(
            ctrl, c["t"], c["q"], c["qd"], c["eta"], c["des"], number=number, repeat=repeat
        )
        entry["n"] = ctrl.model.n
        entry["moving_bodies"] = int(ctrl.model.beta.size // 10)
        entry["pinocchio_joints"] = int(ctrl.model.model.njoints - 1)
        entry["fused"] = fast_tick(ctrl) is not None
        other = law_tick(via_pin[name])
        entry["pinocchio_path_tick"] = time_call(
            lambda o=other, c=c: o(c["t"], c["q"], c["qd"], c["eta"], c["des"]),
            number=number,
            repeat=repeat,
        )
        entry["pinocchio_path_tick"]["path"] = path(via_pin[name])
        out[name] = entry
        print(
            f"{name:16s} n = {entry['n']:2d}, {entry['moving_bodies']:2d} bodies: tick "
            f"{1e6 * entry['tick']['median_s']:7.1f} us, floor {1e6 * entry['floor']['median_s']:6.1f} us, "
            f"ratio {entry['tick_over_floor']:.2f} ({entry['path']}; through Pinocchio's passes "
            f"{1e6 * entry['pinocchio_path_tick']['median_s']:.1f} us)"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).with_name("robots.json")))
    args = ap.parse_args()
    Path(args.out).write_text(json.dumps(run_bench(quick=args.quick), indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
