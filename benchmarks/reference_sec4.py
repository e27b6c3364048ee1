"""An independent fixed-step implementation of the Sec. IV closed loop (no nhmf import).

    python benchmarks/reference_sec4.py [--t-end 20] [--out FILE]   # times both loops
    python benchmarks/reference_sec4.py --run [--t-end T]          # the reference loop only

Written from the paper (Oya, Su & Katoh 2003, Sec. IV) and ``docs/paper-notes.md``
(the corrections of its typos), with plain numpy, to check nhmf's transient (``tests/test_reference.
py``) and to time a plain loop against ``nhmf paper`` (``main``; timings are printed as
JSON and never asserted).

- Plant, eq. (33) with generalized-force actuation: D q̈ = F + Jᵀλ, D = diag(m, m, I_o),
  J = [cos θ, sin θ, 0] (eq. (34)), q = (x, y, θ), q̇ = R(q) v with v = (v₁, v₂) of eq. (35).
  q̈ and λ come from the KKT system [[D, −Jᵀ], [J, 0]] [q̈; λ] = [F; −J̇q̇].
- Chained form, eq. (36): y = (θ, x cos θ + y sin θ, −x sin θ + y cos θ),
  u = (v₂, v₁ − y₂ v₂), i.e. v = Ω₁ u with Ω₁ = [[y₂, 1], [1, 0]]; R₂ = RΩ₁,
  Ṙ₂ = ṘΩ₁ + RΩ̇₁.
- Law (15)–(19) for n = 3 with the corrections of the notes (items 1–5):
  s = (e₁, e₂, e₃ + k₂e₂u_d1), z₁ = u_d1 + η,
  z₂ = u_d2 − s₂u_d1 − k₃s₃ − k₂u_d1²e₃ − k₂e₂u̇_d1, Λ = (k₁s₁ + s₂y₃ + k₂s₃y₃u_d1, s₃),
  η̇ = −k₀η − Λ₁; ż along the chained dynamics with the measured u;
  Φ₁(y, ẏ, z, ż) = diag-structured regressor of eq. (38) for β = (m, I_o):
  Φ₁β = D(R₂ż + Ṙ₂z); φ = −ρ w/(‖w‖ + ε), w = Φ₁ᵀR₂ũ (boundary layer of Remark 3);
  F_m = Φ₁φ − K_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ.
- Force term λ_c = λ_d − K_λ(λ − λ_d), F = F_m − Jᵀλ_c.  λ is affine in λ_c; the loop
  is solved exactly each step from two KKT solves (λ at λ_c = 0 and its slope).
- Semi-implicit Euler at h = 1 ms: v⁺ = v + h v̇, q⁺ = q + h R(q) v⁺, η⁺ = η + h η̇.

Settings of ``nhmf paper``: m = I_o = 0.5, L = P = 1 (L, P do not enter generalized
forces), q(0) = (3, 0, 0.5), q̇(0) = 0, η(0) = 0, λ_d = 10, K_e = 5 I, k₀ = k₁ = k₂ =
k₃ = 5, ρ = 1, K_λ = 10, ε = 2, q_d = (2 cos t, 2 sin t, t).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Settings:
    m: float = 0.5
    I_o: float = 0.5
    K_e: float = 5.0
    k0: float = 5.0
    k1: float = 5.0
    k2: float = 5.0
    k3: float = 5.0
    rho: float = 1.0
    K_lambda: float = 10.0
    eps: float = 2.0
    lambda_d: float = 10.0
    q0: tuple[float, float, float] = (3.0, 0.0, 0.5)
    eta0: float = 0.0
    dt: float = 1e-3


def desired(t: float) -> tuple[np.ndarray, np.ndarray, float, float, float, float]:
    """q_d, y_d = Ψ(q_d), u_d1, u̇_d1, u_d2, u̇_d2 of the circle (eq. (39))."""
    q_d = np.array([2.0 * math.cos(t), 2.0 * math.sin(t), t])
    return q_d, psi(q_d), 1.0, 0.0, 0.0, 0.0


def psi(q: np.ndarray) -> np.ndarray:
    """y = Ψ(q), eq. (36)."""
    x, y, th = q
    c, s = math.cos(th), math.sin(th)
    return np.array([th, x * c + y * s, -x * s + y * c])


def R_of(q: np.ndarray) -> np.ndarray:
    th = q[2]
    return np.array([[-math.sin(th), 0.0], [math.cos(th), 0.0], [0.0, 1.0]])


def law(S: Settings, t: float, q: np.ndarray, v: np.ndarray, eta: float):
    """F_m (the motion part of (15)) and η̇ at (t, q, v, η)."""
    q_d, yd, ud1, ud1_dot, ud2, ud2_dot = desired(t)
    th = q[2]
    c, s_ = math.cos(th), math.sin(th)
    y = psi(q)
    _, y2, y3 = y
    u = np.array([v[1], v[0] - y2 * v[1]])  # v = Ω₁ u
    e = y - yd
    k0, k1, k2, k3 = S.k0, S.k1, S.k2, S.k3
    s1, s2, s3 = e[0], e[1], e[2] + k2 * e[1] * ud1
    z = np.array([ud1 + eta, ud2 - s2 * ud1 - k3 * s3 - k2 * ud1**2 * e[2] - k2 * e[1] * ud1_dot])
    Lam = np.array([k1 * s1 + s2 * y3 + k2 * s3 * y3 * ud1, s3])
    eta_dot = -k0 * eta - Lam[0]
    # ż along the chained dynamics (37) with the measured u (u_d1 constant: ü_d1 = 0)
    e2d = u[0] * y3 - ud1 * yd[2]
    e3d = u[1] - ud2
    s2d = e2d
    s3d = e3d + k2 * (e2d * ud1 + e[1] * ud1_dot)
    z_dot = np.array(
        [
            ud1_dot + eta_dot,
            ud2_dot
            - s2d * ud1
            - s2 * ud1_dot
            - k3 * s3d
            - k2 * (2 * ud1 * ud1_dot * e[2] + ud1**2 * e3d)
            - k2 * e2d * ud1_dot,
        ]
    )
    # R₂ = R Ω₁ and Ṙ₂ = Ṙ Ω₁ + R Ω̇₁ (q̇ = R v, ẏ₂ = u₁ y₃ on the constraint)
    R = R_of(q)
    qdot = R @ v
    Rdot = np.array([[-c * qdot[2], 0.0], [-s_ * qdot[2], 0.0], [0.0, 0.0]])
    Om = np.array([[y2, 1.0], [1.0, 0.0]])
    y2dot = qdot[0] * c + qdot[1] * s_ + qdot[2] * y3
    Om_dot = np.array([[y2dot, 0.0], [0.0, 0.0]])
    R2 = R @ Om
    R2_dot = Rdot @ Om + R @ Om_dot
    a_r = R2 @ z_dot + R2_dot @ z
    Phi1 = np.array([[a_r[0], 0.0], [a_r[1], 0.0], [0.0, a_r[2]]])  # β = (m, I_o)
    x = R2 @ (u - z)
    w = Phi1.T @ x
    phi = -S.rho * w / (math.sqrt(float(w @ w)) + S.eps)
    F_m = Phi1 @ phi - S.K_e * x - R2 @ np.linalg.solve(R2.T @ R2, Lam)
    return F_m, eta_dot, q_d


def plant(S: Settings, q: np.ndarray, v: np.ndarray, F_m: np.ndarray):
    """v̇ and λ under F = F_m − Jᵀλ_c with λ_c = λ_d − K_λ(λ − λ_d) solved exactly."""
    th = q[2]
    c, s_ = math.cos(th), math.sin(th)
    D = np.diag([S.m, S.m, S.I_o])
    J = np.array([c, s_, 0.0])
    R = R_of(q)
    qdot = R @ v
    Jdot_qdot = qdot[2] * (-s_ * qdot[0] + c * qdot[1])
    KKT = np.zeros((4, 4))
    KKT[:3, :3] = D
    KKT[:3, 3] = -J
    KKT[3, :3] = J

    def solve(lam_c: float) -> np.ndarray:
        rhs = np.concatenate([F_m - J * lam_c, [-Jdot_qdot]])
        return np.linalg.solve(KKT, rhs)

    x0, x1 = solve(0.0), solve(1.0)
    a, b = x0[3], x1[3] - x0[3]  # λ(λ_c) = a + b λ_c
    K, ld = S.K_lambda, S.lambda_d
    lam_c = (ld * (1.0 + K) - K * a) / (1.0 + K * b)
    sol = solve(lam_c)
    qddot, lam = sol[:3], sol[3]
    Rdot = np.array([[-c * qdot[2], 0.0], [-s_ * qdot[2], 0.0], [0.0, 0.0]])
    vdot = np.linalg.solve(R.T @ R, R.T @ (qddot - Rdot @ v))
    return vdot, lam


def simulate(t_end: float, settings: Settings | None = None) -> dict[str, np.ndarray]:
    """Run the loop to ``t_end`` [s]; t, q, e = q − q_d and λ at every step k·h."""
    S = settings or Settings()
    h = S.dt
    steps = math.ceil(t_end / h - 1e-9)
    q = np.array(S.q0, dtype=float)
    v = np.zeros(2)
    eta = S.eta0
    ts, qs, es, lams = [], [], [], []
    for k in range(steps + 1):
        t = k * h
        F_m, eta_dot, q_d = law(S, t, q, v, eta)
        vdot, lam = plant(S, q, v, F_m)
        ts.append(t)
        qs.append(q)
        es.append(q - q_d)
        lams.append(lam)
        if k == steps:
            break
        v_new = v + h * vdot
        q = q + h * (R_of(q) @ v_new)
        v = v_new
        eta = eta + h * eta_dot
    return {"t": np.array(ts), "q": np.array(qs), "e": np.array(es), "lambda": np.array(lams)}


# ---------------------------------------------------------------- timing (never asserted)
#: the nhmf side, run as its own process (this file imports nothing from nhmf)
NHMF_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from nhmf import paper
t1 = time.perf_counter()
r = paper.simulate(t_end=float(sys.argv[1]))
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "loop_s": t2 - t1,
                  "final_error": float(abs(r.q[-1] - r.q_d[-1]).max())}))
"""


def _run_reference(t_end: float) -> dict[str, float]:
    t0 = time.perf_counter()
    r = simulate(t_end)
    return {"loop_s": time.perf_counter() - t0, "final_error": float(np.abs(r["e"][-1]).max())}


def _whole_process(which: str, t_end: float, env: dict[str, str]) -> dict[str, object]:
    if which == "reference":
        cmd = [sys.executable, __file__, "--run", "--t-end", repr(t_end)]
    else:
        cmd = [sys.executable, "-c", NHMF_CHILD, repr(t_end)]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    wall = time.perf_counter() - t0
    return {"process_wall_s": wall, **json.loads(out.stdout.strip().splitlines()[-1])}


def main(argv: list[str] | None = None) -> dict[str, object]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--run", action="store_true", help="run the reference loop only")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if args.run:
        res = _run_reference(args.t_end)
        print(json.dumps(res))
        return res
    env = dict(os.environ)
    python_env = {**env, "NHMF_NATIVE": "0"}
    res: dict[str, object] = {
        "t_end_s": args.t_end,
        "dt_s": Settings().dt,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "reference": _whole_process("reference", args.t_end, env),
        "nhmf": _whole_process("nhmf", args.t_end, env),
        "nhmf_NHMF_NATIVE_0": _whole_process("nhmf", args.t_end, python_env),
    }
    text = json.dumps(res, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return res


if __name__ == "__main__":
    main()
