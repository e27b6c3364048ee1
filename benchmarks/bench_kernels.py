"""The pieces of a tick: regressor and chained-form evaluations, against their floors.

    python benchmarks/bench_kernels.py [--quick] [--out benchmarks/kernels.json]

For the paper's trolley (Sec. IV), at one state:

- regressor: ``model.Phi`` (validated public call, two passes), ``model._phi`` (the
  unchecked two-pass kernel), the textbook four-pass polarization
  (``model._phi_reference``), and the floor: two bare ``computeJointTorqueRegressor``
  calls with the same arguments; the compiled recursion of :func:`nhmf.native.tree`
  (``recursion_products``: Φᵀr and Φθ in one call, what the tick needs;
  ``recursion_regressor``: the whole Φ);
- chained form: the generated function of :mod:`nhmf.fused` (Ψ, Ω₁, Ω̇₁, R, Ṙ, the law
  and the regressor arguments in one call) as Python and compiled to C by
  :mod:`nhmf.native` (``kernel``: one call with an input and an output vector), against
  the numeric route (``chained_state`` + the backstepping law).

Timings are printed and written, never asserted.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from _timing import time_call
from nhmf import native, paper
from nhmf.accel import fast_tick


def run_bench(*, quick: bool) -> dict[str, object]:
    """The measurements, as a JSON-ready dict (also printed)."""
    number, repeat = (500, 3) if quick else (5000, 9)
    parts = paper.build()
    ctrl, traj = parts["controller"], parts["trajectory"]
    model = ctrl.model
    q = np.array([3.0, 0.1, 0.5])
    qd = ctrl.chained_state(q, np.zeros(3))["R2"] @ np.array([0.2, -0.3])
    rng = np.random.default_rng(3)
    vr, ar = rng.normal(size=3), rng.normal(size=3)
    q_pin, v = model.to_pinocchio(q, qd)
    w1, a1, w2 = (v + vr) / np.sqrt(5.0), 0.8 * ar, v - vr
    zero = np.zeros(3)
    m, d = model.model, model.data
    Y = pin.computeJointTorqueRegressor

    def floor() -> None:
        Y(m, d, q_pin, w1, a1)
        Y(m, d, q_pin, w2, zero)

    reg = {
        "Phi_public": time_call(lambda: model.Phi(q, qd, vr, ar), number=number, repeat=repeat),
        "phi_kernel": time_call(lambda: model._phi(q_pin, v, vr, ar), number=number, repeat=repeat),
        "phi_four_pass_reference": time_call(
            lambda: model._phi_reference(q_pin, v, vr, ar), number=number, repeat=repeat
        ),
        "floor_two_passes": time_call(floor, number=number, repeat=repeat),
    }
    reg["kernel_over_floor"] = reg["phi_kernel"]["median_s"] / reg["floor_two_passes"]["median_s"]
    tree = native.load_tree()
    mdl = None if tree is None else native.model_tree(model, tree.products)
    reg["recursion_products"] = reg["recursion_regressor"] = None
    if tree is not None and mdl is not None:
        r, theta = rng.normal(size=3), rng.normal(size=model.beta.size)
        prod, full = np.empty(model.beta.size + 3), np.empty((3, model.beta.size))
        reg["recursion_products"] = time_call(
            lambda: tree.products(q, qd, vr, ar, r, theta, mdl, prod), number=number, repeat=repeat
        )
        reg["recursion_regressor"] = time_call(
            lambda: tree.regressor(q, qd, vr, ar, mdl, full), number=number, repeat=repeat
        )
    des = traj.at(0.3)
    fz = fast_tick(ctrl).fused
    gains = fast_tick(ctrl).gain_args

    def fused_once() -> object:
        return fz.fn(
            *q.tolist(),
            *qd.tolist(),
            *des.y.tolist(),
            *des.ud1[:3].tolist(),
            *des.ud2[:2].tolist(),
            0.1,
            *gains,
        )

    def numeric_once() -> object:
        cs = ctrl.chained_state(q, qd)
        return ctrl.backstepping(cs["y"], cs["u"], 0.1, des)

    nat = fast_tick(ctrl).native
    kin = np.array([*q, *qd, *des.y, *des.ud1[:3], *des.ud2[:2], 0.1, *gains], dtype=float)
    kout = np.empty(nat.n_out) if nat is not None else None
    chained = {
        "fused_function": time_call(fused_once, number=number, repeat=repeat),
        "compiled_kernel": (
            time_call(lambda: nat.kernel(kin, kout), number=number, repeat=repeat)
            if nat is not None
            else None
        ),
        "numeric_chained_state_and_law": time_call(numeric_once, number=number // 5, repeat=repeat),
        "law_alone": time_call(
            lambda: ctrl.law.evaluate(
                q, des.y, des.ud1, des.ud2, 0.1, np.array([0.2, -0.3]), 5.0, ctrl.k
            ),
            number=number,
            repeat=repeat,
        ),
    }
    print(
        "regressor: Phi {:.2f} us, kernel {:.2f} us, four-pass {:.2f} us, floor {:.2f} us".format(
            *(
                1e6 * reg[k]["median_s"]
                for k in ("Phi_public", "phi_kernel", "phi_four_pass_reference", "floor_two_passes")
            )  # type: ignore[index]
        )
        + "; recursion: "
        + (
            "n/a"
            if reg["recursion_products"] is None
            else "products {:.2f} us, whole Phi {:.2f} us".format(
                1e6 * reg["recursion_products"]["median_s"],  # type: ignore[index]
                1e6 * reg["recursion_regressor"]["median_s"],  # type: ignore[index]
            )
        )
    )
    ck = chained["compiled_kernel"]
    print(
        "chained form: fused {:.2f} us, compiled {}, numeric {:.2f} us, law alone {:.2f} us".format(
            1e6 * chained["fused_function"]["median_s"],  # type: ignore[index]
            "n/a" if ck is None else f"{1e6 * ck['median_s']:.2f} us",
            1e6 * chained["numeric_chained_state_and_law"]["median_s"],  # type: ignore[index]
            1e6 * chained["law_alone"]["median_s"],  # type: ignore[index]
        )
    )
    return {"mode": "quick" if quick else "full", "regressor": reg, "chained": chained}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).with_name("kernels.json")))
    args = ap.parse_args()
    Path(args.out).write_text(json.dumps(run_bench(quick=args.quick), indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
