"""nhmf's Sec. IV loop against an independent implementation, in the transient.

``benchmarks/reference_sec4.py`` implements eq. (33), the chained form (36), the law
(15)-(19) with the notes' corrections, the force loop and semi-implicit Euler at 1 kHz
from the paper alone (it imports nothing from nhmf).  It is the same discrete scheme as
``nhmf paper``'s default, so the two agree to round-off (~1e-13 here): the tolerances
below are tight enough that a wrong term anywhere in the law or the plant (e.g. R₂'s
derivative without its ṘΩ₁ part, which moves λ by 0.76 N at t = 0.115 s) fails.
"""

from __future__ import annotations

import ast
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import nhmf.simulate as sim
from nhmf import accel, paper
from nhmf.accel import fast_tick
from nhmf.controller import Gains

T_END = 2.0
#: sample times in the transient (the first steps, the λ dip, the large errors)
TIMES = (0.001, 0.05, 0.115, 0.5, 1.0, 2.0)
#: |Δe| [m, rad] and |Δλ| [N]: both loops are the same discrete scheme (round-off ~1e-13)
E_TOL, LAMBDA_TOL = 1e-9, 1e-9


def _no_fast(ctrl) -> None:
    """Keep ``ctrl`` on its own (numeric) tick: no accelerator for it."""
    object.__setattr__(ctrl, accel._CACHE, (None,))


def _load_reference():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "reference_sec4.py"
    spec = importlib.util.spec_from_file_location("reference_sec4", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["reference_sec4"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


reference_sec4 = _load_reference()


@pytest.fixture(scope="module")
def ref():
    return reference_sec4.simulate(T_END)


def test_the_reference_imports_nothing_from_nhmf():
    """Independent: no import statement of the file names nhmf (its timing child process,
    a string run by another interpreter, does)."""
    tree = ast.parse(Path(reference_sec4.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert names and not [x for x in names if x.split(".")[0] == "nhmf"], names


def test_the_reference_matches_the_notes_figures(ref):
    """paper-notes.md: max-norm of q − q_d ≈ 0.2 at 1 s, ≈ 7e-3 at 2 s; λ near 10 − 1/11."""
    e = np.abs(ref["e"]).max(axis=1)
    assert 0.19 < e[1000] < 0.22
    assert 6e-3 < e[2000] < 9e-3
    assert abs(ref["lambda"][2000] - (10 - 1 / 11)) < 0.01


#: gains all different from each other and from the paper's (5, 5, 5, 5, 5, ρ 1, K_λ 10,
#: ε 2), so that a gain read in the wrong place (k₂ for k₃, K_e for k₀, …) changes the loop
DISTINCT = {
    "K_e": 4.0,
    "k0": 1.3,
    "k1": 2.1,
    "k2": 0.7,
    "k3": 3.2,
    "rho": 0.8,
    "K_lambda": 7.0,
    "eps": 1.5,
}


@pytest.fixture(scope="module")
def ref_distinct():
    return reference_sec4.simulate(T_END, reference_sec4.Settings(**DISTINCT))


def _run(path: str, monkeypatch: pytest.MonkeyPatch, gains: Gains | None = None):
    """``nhmf paper``'s loop to T_END on one of its paths (asserting that it is taken)."""
    if path == "default":  # compiled where a C compiler is, else the generated Python
        return paper.simulate(t_end=T_END, gains=gains)
    monkeypatch.setenv("NHMF_NATIVE", "0")
    if path == "generated":
        parts = paper.build(gains=gains)
        assert (
            fast_tick(parts["controller"]).native is None
            and fast_tick(parts["controller"]) is not None
        )
        return paper.simulate(t_end=T_END, gains=gains)
    # "numeric": the controller's and the simulator's numeric methods (no generated code)
    parts = paper.build(gains=gains)
    ctrl = parts["controller"]
    _no_fast(ctrl)
    monkeypatch.setattr(sim, "_fused_plant", lambda cons: None)
    return sim.simulate(
        parts["plant"],
        ctrl,
        parts["trajectory"],
        q0=paper.Q0,
        qdot0=paper.QDOT0,
        lambda_d=paper.LAMBDA_D,
        options=sim.SimOptions(t_end=T_END),
    )


def _same_transient(r, ref):
    """e(t) = q − q_d and λ(t) at sample times in the transient, and over the whole run."""
    assert r.t.shape == ref["t"].shape
    np.testing.assert_allclose(r.t, ref["t"], rtol=0, atol=1e-12)
    e = r.q - r.q_d
    lam = r.lambda_[:, 0]
    for t in TIMES:
        i = round(t / 1e-3)
        assert math.isclose(r.t[i], t, abs_tol=1e-12)
        np.testing.assert_allclose(e[i], ref["e"][i], rtol=0, atol=E_TOL, err_msg=f"e at t={t}")
        assert abs(lam[i] - ref["lambda"][i]) <= LAMBDA_TOL, (t, lam[i], ref["lambda"][i])
    np.testing.assert_allclose(e, ref["e"], rtol=0, atol=E_TOL)
    np.testing.assert_allclose(lam, ref["lambda"], rtol=0, atol=LAMBDA_TOL)


@pytest.mark.parametrize("path", ["default", "generated", "numeric"])
def test_transient_equals_the_independent_reference(path, ref, monkeypatch):
    _same_transient(_run(path, monkeypatch), ref)


@pytest.mark.parametrize("path", ["default", "generated", "numeric"])
def test_distinct_gains_equal_the_independent_reference(path, ref, ref_distinct, monkeypatch):
    """The same comparison with every gain different: equal gains are blind to a gain used
    in another's place.  The two references differ by far more than the tolerances."""
    assert np.abs(ref_distinct["e"] - ref["e"]).max() > 1e3 * E_TOL
    assert np.abs(ref_distinct["lambda"] - ref["lambda"]).max() > 1e3 * LAMBDA_TOL
    r = _run(path, monkeypatch, Gains(**DISTINCT))
    assert r.meta["gains"]["k3"] == DISTINCT["k3"]
    _same_transient(r, ref_distinct)
