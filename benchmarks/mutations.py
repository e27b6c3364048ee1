"""A mutation run: plausible bugs planted in a copy of the source, and whether the tests
catch them (issue #28).  Not part of the test suite, nor of ``run_all.py``.

Each mutation replaces one exact snippet (a sign, a dropped term, an index swap) in the
law (``controller.py``, ``backstepping.py``), the kinematics (``chained.py``,
``constraints.py``), the model (``model.py``), the integrator (``simulate.py``) or the
compiled C (``csrc/tick.c``), in a fresh temporary copy of ``src/`` (the real files are
never edited), then runs the relevant tests against that copy (``pytest -x``, a few files
or tests each, ``PYTHONPATH`` pointing at the copy).  A mutation is *caught* when pytest
reports a failing test (exit status 1).  Before any mutation the same selections run on
an unmutated copy, which must pass (else a catch would mean nothing).

All runs share one temporary ``NHMF_CACHE_DIR`` (generated code and compiled modules are
keyed by their sources' content, so a mutant never reuses an unmutated build; a stale
entry could only hide a bug, never invent a catch), removed at the end.

    .venv/bin/python benchmarks/mutations.py            # all (~2.5 min on 2 cores)
    .venv/bin/python benchmarks/mutations.py -k tick.c  # those whose name or file match
    .venv/bin/python benchmarks/mutations.py --list

Prints a table (mutation, file, tests run, caught or not, seconds) and exits 1 when a
mutation is not caught, a snippet is no longer in the source (the code moved: update the
list), or the unmutated baseline fails.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    file: str  # relative to src/nhmf
    old: str  # must occur exactly once in the file
    new: str
    tests: tuple[str, ...]  # pytest arguments (files, node ids, -k expressions)


MUTATIONS = (
    Mutation(
        "drop phi from Phi1 (beta0 + phi)",
        "controller.py",
        "theta = phi if self.beta0 is None else self.beta0 + phi",
        "theta = phi if self.beta0 is None else self.beta0",
        ("tests/test_controller.py",),
    ),
    Mutation(
        "sign of -K_e R2 u~ (eq. 15)",
        "controller.py",
        "rest = -self.K_e @ r2ut - R2 @",
        "rest = self.K_e @ r2ut - R2 @",
        ("tests/test_controller.py",),
    ),
    Mutation(
        "sign of the robust term phi (eq. 16)",
        "controller.py",
        "return w * (-rho / (norm_w + eps))",
        "return w * (rho / (norm_w + eps))",
        ("tests/test_controller.py",),
    ),
    Mutation(
        "Phi1 without R2dot z in the acceleration",
        "controller.py",
        "R2 @ z_dot + R2_dot @ z",
        "R2 @ z_dot",
        ("tests/test_controller.py",),
    ),
    Mutation(
        "k2 and k3 swapped in Gains.k_vector",
        "controller.py",
        "ks = [self.k1, self.k2, self.k3, *self.k_tail]",
        "ks = [self.k1, self.k3, self.k2, *self.k_tail]",
        ("tests/test_reference.py", "-k", "distinct"),
    ),
    Mutation(
        "eta_dot without -k0 eta (eq. 19)",
        "backstepping.py",
        "eta_dot = -k0 * eta - lam1",
        "eta_dot = -lam1",
        ("tests/test_backstepping.py", "-k", "V1 or dynamics or hand"),
    ),
    Mutation(
        "z2 with k_(n-1) in place of k_n (eq. 17)",
        "backstepping.py",
        "- k[n - 1] * s[n]\n",
        "- k[n - 2] * s[n]\n",
        ("tests/test_backstepping.py", "-k", "V1 or dynamics or hand"),
    ),
    Mutation(
        "Omega1dot without the theta-dot term",
        "chained.py",
        "y2dot = qdot[0] * c + qdot[1] * s + (-x * s + y * c) * qdot[2]",
        "y2dot = qdot[0] * c + qdot[1] * s",
        ("tests/test_chained.py", "tests/test_controller.py"),
    ),
    Mutation(
        "sign of one entry of Rdot (trolley)",
        "constraints.py",
        "[[-np.cos(th) * w, 0.0], [-np.sin(th) * w, 0.0]",
        "[[np.cos(th) * w, 0.0], [-np.sin(th) * w, 0.0]",
        ("tests/test_constraints.py",),
    ),
    Mutation(
        "sign of the second pass of the two-pass Phi",
        "model.py",
        "out -= Y(m, d, q_pin, v - vr, self._zero)[:, cols] * PHI_W2",
        "out += Y(m, d, q_pin, v - vr, self._zero)[:, cols] * PHI_W2",
        ("tests/test_model.py", "-k", "property_1 or two_pass"),
    ),
    Mutation(
        "compiled tick: drop phi from beta0 + phi",
        "csrc/tick.c",
        "(hasb0 ? beta0[j] + phi[j] : phi[j])",
        "(hasb0 ? beta0[j] : phi[j])",
        ("tests/test_controller.py", "-k", "nominal"),
    ),
    Mutation(
        "compiled tick: sign of the K_e matrix term",
        "csrc/tick.c",
        "F[i] -= acc;",
        "F[i] += acc;",
        ("tests/test_native.py", "-k", "compiled_tick_is_the_python_tick"),
    ),
    Mutation(
        "RK4 (per-step path): the last stage from k2 instead of k3",
        "simulate.py",
        "k4 = _rk_stage(evaluate, 1.0, dt, t, q, v, eta, lam_f, k3)",
        "k4 = _rk_stage(evaluate, 1.0, dt, t, q, v, eta, lam_f, k2)",
        ("tests/test_accel.py", "-k", "rk4"),
    ),
    Mutation(
        "RK4 (compiled loop): the last stage at t + dt/2",
        "csrc/loop.c",
        "const double cs[3] = {0.5, 0.5, 1.0};",
        "const double cs[3] = {0.5, 0.5, 0.5};",
        ("tests/test_paper.py", "-k", "rk4 or integrated"),
    ),
    Mutation(
        "arm: sign of k_a in z_a = qdot_a,d - k_a e_a",
        "arm.py",
        "z_a = des.qa_dot - ka * e_a",
        "z_a = des.qa_dot + ka * e_a",
        ("tests/test_arm.py", "-k", "V_identity or z_dot"),
    ),
    Mutation(
        "arm: drop the arm's Lambda_a = e_a",
        "arm.py",
        'full["Lambda"] = np.concatenate([b["Lambda"], e_a])',
        'full["Lambda"] = np.concatenate([b["Lambda"], 0.0 * e_a])',
        ("tests/test_arm.py", "-k", "V_identity"),
    ),
    Mutation(
        "arm: the base block of Rdot off by 1 %",
        "arm.py",
        "out[:nb, :pb] = self.base.Rdot(q[:nb], qdot[:nb])",
        "out[:nb, :pb] = self.base.Rdot(q[:nb], qdot[:nb]) * 1.01",
        ("tests/test_arm.py", "-k", "J_R_is_zero"),
    ),
)


def _copy_tree(dest: Path) -> Path:
    """A copy of src/ (the bundled robots linked) under ``dest``; returns its src/."""
    src = dest / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    (dest / "robots").symlink_to(ROOT / "robots")  # bundled_dir(): src/../robots
    return src


def _apply(src: Path, m: Mutation) -> str | None:
    """Plant ``m`` in the copy; None, or why it cannot be planted."""
    path = src / "nhmf" / m.file
    text = path.read_text()
    count = text.count(m.old)
    if count != 1:
        return f"snippet found {count} times (the code moved: update the list)"
    path.write_text(text.replace(m.old, m.new))
    return None


def _pytest(src: Path, cache: Path, tests: tuple[str, ...], timeout: float) -> tuple[int, str]:
    env = dict(os.environ, PYTHONPATH=str(src), NHMF_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    argv = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    try:
        proc = subprocess.run(
            argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return -1, "timeout"
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    return proc.returncode, lines[-1] if lines else proc.stderr.strip()[-200:]


def _check_import(src: Path, cache: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(src), NHMF_CACHE_DIR=str(cache))
    out = subprocess.run(
        [sys.executable, "-c", "import nhmf; print(nhmf.__file__)"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    if not out.startswith(str(src)):
        raise SystemExit(f"the copy is not what runs: nhmf imports from {out}, not {src}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", default="", help="only mutations whose name or file contain this")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run")
    ap.add_argument("--json", type=Path, help="also write the table as JSON here")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if args.k in m.name or args.k in m.file]
    if args.list:
        for m in chosen:
            print(f"{m.file:18} {m.name}")
        return 0
    work = Path(tempfile.mkdtemp(prefix="nhmf-mutations-"))
    cache = work / "cache"
    rows: list[dict[str, object]] = []
    t_all = time.perf_counter()
    try:
        base = _copy_tree(work / "baseline")
        _check_import(base, cache)
        selections = list(dict.fromkeys(m.tests for m in chosen))
        for tests in selections:
            t0 = time.perf_counter()
            code, last = _pytest(base, cache, tests, args.timeout)
            print(f"baseline {' '.join(tests)}: {last} ({time.perf_counter() - t0:.0f} s)")
            if code != 0:
                print(
                    "the unmutated copy fails these tests: no mutation result would mean anything"
                )
                return 1
        shutil.rmtree(work / "baseline")
        for i, m in enumerate(chosen):
            src = _copy_tree(work / f"m{i}")
            why = _apply(src, m)
            t0 = time.perf_counter()
            if why is None:
                code, last = _pytest(src, cache, m.tests, args.timeout)
                result = {1: "caught"}.get(code, "NOT CAUGHT" if code == 0 else f"error ({code})")
            else:
                result, last = "not planted", why
            rows.append(
                {
                    "mutation": m.name,
                    "file": m.file,
                    "tests": " ".join(m.tests),
                    "result": result,
                    "pytest": last,
                    "seconds": round(time.perf_counter() - t0, 1),
                }
            )
            print(f"[{i + 1}/{len(chosen)}] {m.name}: {result} ({last})", flush=True)
            shutil.rmtree(work / f"m{i}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print()
    w = (max(len(str(r["mutation"])) for r in rows), max(len(str(r["file"])) for r in rows))
    wt = max(len(str(r["tests"])) for r in rows)
    print(f"{'mutation':{w[0]}}  {'file':{w[1]}}  {'tests run':{wt}}  result       s")
    for r in rows:
        print(
            f"{r['mutation']!s:{w[0]}}  {r['file']!s:{w[1]}}  {r['tests']!s:{wt}}  "
            f"{r['result']!s:11}  {r['seconds']:5.0f}"
        )
    caught = sum(r["result"] == "caught" for r in rows)
    print(f"\n{caught} of {len(rows)} caught; {time.perf_counter() - t_all:.0f} s in all")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0 if caught == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
