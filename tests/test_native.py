"""nhmf.native: the C printing of the generated code against the Python printing.

Every compiled function is checked against the generated Python function (both printed by
:mod:`nhmf.codegen` from the same sympy expressions), the compiled tick against the Python tick, the
compiled plant step against the generated Python step, and every fallback against the
error the Python path raises.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

from conftest import compiled_paths
from nhmf import codegen, errors, fused, native, paper, run, systems
from nhmf.accel import fast_tick, law_tick
from nhmf.baselines import ComputedTorqueController, KinematicPDController
from nhmf.controller import Adaptation, Gains, RobustMotionForceController
from nhmf.model import load
from nhmf.trajectory import Desired


def _functions() -> list[codegen.Function]:
    """Two functions of many kinds of sympy expression (the printers' test bench)."""
    a, b, c, u = sp.symbols("a b c u")
    f = codegen.Function("f", ["a", "b", "c"])
    x0 = a**2 + sp.Rational(1, 2) * b + c**3
    x1 = sp.sin(a) * sp.cos(b) + sp.tan(c / 7) + sp.sqrt(sp.Abs(a) + 1)
    x2 = sp.atan2(b, a) + sp.exp(-(a**2)) + sp.log(1 + b**2) + sp.asin(sp.tanh(c))
    x3 = sp.Piecewise((x0, a > b), (x1, True)) + sp.Piecewise((1, c <= 0), (2, True))
    for name, e in (("x0", x0), ("x1", x1), ("x2", x2), ("x3", x3)):
        f.assign(name, e)
    X0, X1, X2, X3 = sp.symbols("x0 x1 x2 x3")
    f.returns([X0, X1, X2, X3, X3 * 3 - sp.Rational(1, 4) + sp.pi, a / b, -(a**-2), 2**a, a**7])
    g = codegen.Function("g", ["u"])
    g.returns([u, 2 * u])
    return [f, g]


PY_SOURCE = "\n\n".join(f.python() for f in _functions())


def _with_h(k: float) -> dict[str, codegen.CFunction]:
    """The C functions f, g and h(x) = x + k (a fresh module for each k)."""
    x = sp.Symbol("x")
    h = codegen.Function("h", ["x"])
    h.returns([x + sp.Float(k)])
    return {fn.name: fn.c() for fn in [*_functions(), h]}


FUNCTIONS = _with_h(0.5)


def _can_compile() -> bool:
    """True when this machine builds nhmf.native's modules (a compiler that works)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = native.enabled() and native.load_functions(_with_h(0.0)) is not None
    native.reset()
    return ok


#: tests that compile C (the others: the translator's errors, the paths without a compiler)
needs_cc = compiled_paths(_can_compile(), "no working C compiler here")

FIELDS = ("F_motion", "y", "e", "s", "u", "z", "z_dot", "Lambda", "R2")
GAINS = Gains(k0=1.3, k1=2.1, k2=0.7, k3=3.2, k_tail=(1.7,), eps=0.5, rho=2.0)


def _python(src: str) -> dict:
    namespace: dict = {}
    exec(compile(src, "<test>", "exec"), vars(math) | namespace, namespace)
    return namespace


@needs_cc
def test_the_c_printing_computes_what_the_python_printing_computes(rng):
    fns = native.load_functions(FUNCTIONS)
    assert fns is not None
    py = _python(PY_SOURCE)
    for _ in range(200):
        x = rng.normal(size=3) * rng.choice([0.1, 1.0, 10.0])
        out = np.empty(9)
        assert fns.f(x, out) == 0
        np.testing.assert_allclose(out, py["f"](*x), rtol=1e-13, atol=1e-300)
    out = np.empty(2)
    assert fns.g(np.array([3.0]), out) == 0
    np.testing.assert_array_equal(out, [3.0, 6.0])


@needs_cc
def test_compiled_functions_report_what_they_cannot_do():
    fns = native.load_functions(FUNCTIONS)
    assert fns is not None
    out = np.empty(9)
    # Python raises ZeroDivisionError where C gives inf/nan: status 2, the caller's cue
    assert fns.f(np.array([1.0, 0.0, 1.0]), out) == 2
    # not a float64 array of the right size: status 1, nothing raised, nothing written
    for bad in ([1.0, 2.0, 3.0], np.arange(3), np.zeros(2), np.zeros((3, 1), order="F")[:, :0]):
        assert fns.f(bad, out) == 1
    assert fns.f(np.ones(3), np.empty(8)) == 1
    assert fns.f(np.ones(3), np.empty(9)[::-1].copy()[::1]) == 0
    ro = np.empty(9)
    ro.flags.writeable = False
    assert fns.f(np.ones(3), ro) == 1
    with pytest.raises(TypeError, match="takes 2 arguments"):
        fns.f(np.ones(3))


def _inputs(rng, N, n):
    """Kernel inputs near real states: q, q̇, y_d, u_d1^{[·]}, u_d2, u̇_d2, η, gains."""
    ud1 = rng.normal(size=n)
    ud1[0] += 1.5 * np.sign(ud1[0])
    gains = rng.uniform(0.5, 3.0, n + 2)
    q = rng.uniform(-0.5, 0.5, N)
    return np.concatenate(
        [q, rng.normal(size=N), rng.normal(size=n), ud1, rng.normal(size=3), gains]
    )


@pytest.mark.parametrize(
    "name", ["trolley", "knife-edge", "car", "tractor-trailer", "chain-3", "chain-5", "chain-6"]
)
@needs_cc
def test_compiled_kernels_are_the_generated_python(name, rng):
    sysm = systems.get(name)
    fz = fused.build(sysm.constraints, sysm.chained)
    nat = native.load_tick(fz)
    assert nat is not None
    N, n = fz.layout.N, fz.layout.n
    for _ in range(20):
        x = _inputs(rng, N, n)
        out = np.empty(nat.n_out)
        assert nat.kernel(x, out) == 0
        ref = np.array(fz.fn(*x.tolist()))
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * (1 + np.abs(ref).max()))


def _built(ctrl):
    """``ctrl`` with its accelerator built now (under the caller's settings)."""
    fast_tick(ctrl)
    return ctrl


def _tick_pair(make, monkeypatch, *, tree=True):
    """(compiled, Python) controllers from the same recipe; the compiled one through
    Pinocchio's regressor passes instead of the recursion when not ``tree``."""
    with monkeypatch.context() as m:
        if not tree:
            m.setattr(native, "model_tree", lambda model, products: None)
        fast = _built(make())
    with monkeypatch.context() as m:
        m.setenv("NHMF_NATIVE", "0")
        slow = _built(make())
    assert fast_tick(fast).native is not None and fast_tick(slow).native is None
    return fast, slow


def _same(a, b, *, rtol=1e-12):
    scale = 1.0 + float(np.abs(b.F_motion).max())
    for name in FIELDS:
        np.testing.assert_allclose(
            getattr(a, name), getattr(b, name), rtol=rtol, atol=rtol * scale, err_msg=name
        )
    for name in ("eta_dot", "V1"):
        assert type(getattr(a, name)) is float
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=rtol, abs=rtol)
    assert a.extra.keys() == b.extra.keys()
    for key in b.extra:
        np.testing.assert_allclose(a.extra[key], b.extra[key], rtol=rtol, atol=rtol)
    assert (a.beta_hat_dot is None) == (b.beta_hat_dot is None)
    if b.beta_hat_dot is not None:
        np.testing.assert_allclose(a.beta_hat_dot, b.beta_hat_dot, rtol=rtol, atol=rtol * scale)


def _recipes():
    parts = paper.build()
    model, cons, ch = parts["model"], parts["constraints"], parts["chained"]
    basis = paper.paper_basis(model)
    K = np.array([[3.0, 0.2, 0.1], [0.2, 2.0, 0.0], [0.1, 0.0, 1.0]])
    return {
        "paper": lambda: paper.build()["controller"],
        "full beta, beta0": lambda: RobustMotionForceController(
            model, cons, ch, GAINS, beta0=0.5 * model.beta
        ),
        "K_e matrix": lambda: RobustMotionForceController(
            model, cons, ch, Gains(K_e=K), basis=basis
        ),
        "adaptive": lambda: RobustMotionForceController(
            model,
            cons,
            ch,
            Gains(),
            basis=basis,
            adaptation=Adaptation(gamma=[[2.0, 0.1], [0.1, 1.0]]),
        ),
        "computed torque": lambda: ComputedTorqueController(model, cons, ch, Gains()),
        "kinematic PD": lambda: KinematicPDController(model, cons, ch, Gains(), K_p=K, K_d=0.5),
        "offset drive": lambda: run.build_urdf_base("offset_drive", "circle").controller,
        # a continuous trailer joint: Pinocchio's q (cos/sin) is written by the compiled code
        "tractor-trailer": lambda: RobustMotionForceController(
            load("tractor_trailer"),
            systems.get("tractor-trailer").constraints,
            systems.get("tractor-trailer").chained,
            GAINS,
            beta0=0.5 * load("tractor_trailer").beta,
        ),
    }


@needs_cc
@pytest.mark.parametrize("path", ["recursion", "pinocchio"])
@pytest.mark.parametrize("recipe", list(_recipes()))
def test_compiled_tick_is_the_python_tick(recipe, path, monkeypatch, rng):
    fast, slow = _tick_pair(_recipes()[recipe], monkeypatch, tree=path == "recursion")
    pd = isinstance(fast, KinematicPDController)
    assert (fast_tick(fast).tree is not None) == (path == "recursion" and not pd)
    assert (fast_tick(fast).qmap is not None) == (
        fast_tick(fast).tree is None and not fast.model._q_is_pin
    )
    N, n, l = fast.constraints.n, fast.chained.n, fast.n_params
    for _ in range(10):
        q = rng.uniform(-0.6, 0.6, N)
        if hasattr(fast.chained, "_psib"):
            q[2] -= fast.chained._psib  # inside the diff drive's chart
        qd = rng.normal(size=N)
        ud1 = rng.normal(size=n)
        ud1[0] += 1.5 * np.sign(ud1[0])
        des = Desired(y=rng.normal(size=n) * 0.3, ud1=ud1, ud2=rng.normal(size=2))
        beta_hat = rng.normal(size=l) if fast.adaptation is not None else None
        a = law_tick(fast)(0.7, q, qd, 0.3, des, beta_hat)
        b = law_tick(slow)(0.7, q, qd, 0.3, des, beta_hat)
        assert type(a).__name__ == "PackedCommand"
        _same(a, b)
        if not isinstance(fast, KinematicPDController):
            _same(a, fast._tick_reference(0.7, q, qd, 0.3, des, beta_hat), rtol=1e-9)


@needs_cc
def test_packed_commands_do_not_share_memory(rng):
    ctrl = paper.build()["controller"]
    des = paper.build()["trajectory"].at(0.3)
    q = np.array([3.0, 0.1, 0.5])
    a = law_tick(ctrl)(0.3, q, np.zeros(3), 0.1, des)
    kept = {name: np.array(getattr(a, name)) for name in FIELDS}
    b = law_tick(ctrl)(0.3, q + 0.1, rng.normal(size=3), 0.4, des)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), kept[name], err_msg=name)
        assert not np.shares_memory(getattr(a, name), getattr(b, name))
    assert a.R2.shape == (3, 2) and a.beta_hat_dot is None
    assert "F_motion=" in repr(a)


@needs_cc
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_unexpected_inputs_take_the_python_path_and_its_errors(monkeypatch, rng):
    fast, slow = _tick_pair(
        lambda: run.build_urdf_base("diffdrive", "lane-change").controller, monkeypatch
    )
    des = Desired(y=np.zeros(3), ud1=np.array([1.0, 0.0, 0.0]), ud2=np.zeros(2))
    q = np.array([0.0, 0.0, 0.1])
    # lists and integer arrays: converted by the Python path, same command
    _same(
        law_tick(fast)(0.0, q.tolist(), [0, 0, 0], 0, des),
        law_tick(slow)(0.0, q, np.zeros(3), 0.0, des),
    )
    _same(
        law_tick(fast)(0.0, np.zeros(3, int), np.zeros(3), 0.0, des),
        law_tick(slow)(0.0, np.zeros(3), np.zeros(3), 0.0, des),
    )
    cases = [
        ((0.0, np.zeros(2), np.zeros(3), 0.0, des), errors.ShapeError),
        ((0.0, np.zeros(3), np.zeros((3, 1)), 0.0, des), errors.ShapeError),
        (
            (0.0, np.zeros(3), np.zeros(3), 0.0, Desired(np.zeros(2), des.ud1, des.ud2)),
            errors.ShapeError,
        ),
        (
            (0.0, np.zeros(3), np.zeros(3), 0.0, Desired(np.zeros(3), np.ones(2), np.ones(2))),
            errors.TrajectoryError,
        ),
        (
            (0.0, np.array([0.0, 0.0, np.pi - fast.chained._psib]), np.zeros(3), 0.0, des),
            errors.ChartError,
        ),
    ]
    for args, exc in cases:
        for ctrl in (fast, slow):
            with pytest.raises(exc):
                law_tick(ctrl)(*args)
    # non-finite input: whatever the Python path does, the compiled one does too
    for bad in (np.array([np.nan, 0.0, 0.1]), np.array([np.inf, 0.0, 0.1])):
        outcome = []
        for ctrl in (fast, slow):
            try:
                outcome.append(law_tick(ctrl)(0.0, bad, np.zeros(3), 0.0, des).F_motion)
            except Exception as exc:
                outcome.append(type(exc))
        if isinstance(outcome[0], type):
            assert outcome[0] is outcome[1]
        else:
            np.testing.assert_array_equal(outcome[0], outcome[1])


@needs_cc
def test_adaptive_beta_hat_of_the_wrong_shape_is_reported(rng):
    ctrl = _recipes()["adaptive"]()
    assert fast_tick(ctrl).native is not None
    q, qd = rng.normal(size=3), rng.normal(size=3)
    des = Desired(y=np.zeros(3), ud1=np.array([1.0, 0.0, 0.0]), ud2=np.zeros(2))
    for bad in (None, np.zeros(3), np.zeros((2, 1))):
        with pytest.raises(errors.ShapeError, match="beta_hat"):
            law_tick(ctrl)(0.0, q, qd, 0.0, des, bad)
    a = law_tick(ctrl)(0.0, q, qd, 0.0, des, [1.0, 2.0])  # a list: the Python path
    b = law_tick(ctrl)(0.0, q, qd, 0.0, des, np.array([1.0, 2.0]))
    _same(a, b)


@needs_cc
@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
def test_compiled_simulation_is_the_python_simulation(integrator, monkeypatch):
    fast = paper.simulate(t_end=1.0, integrator=integrator)
    with monkeypatch.context() as m:
        m.setenv("NHMF_NATIVE", "0")
        slow = paper.simulate(t_end=1.0, integrator=integrator)
    for name in ("q", "qdot", "y", "u", "z", "eta", "tau", "lambda_", "V", "V1"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * (1 + np.abs(b).max()), err_msg=name)


@needs_cc
@pytest.mark.parametrize("name", ["trolley", "car", "chain-4", "chain-6"])
def test_compiled_plant_is_the_generated_python(name, rng):
    cons = systems.get(name).constraints
    fp = fused.build_plant(cons)
    cp = native.load_plant(fp)
    assert cp is not None
    N, m, r = fp.N, fp.m, fp.r
    n_rj = 3 * N + m * N
    for _ in range(10):
        q, v = rng.normal(size=N), rng.normal(size=2)
        k = np.empty(N + n_rj + N * r)
        assert cp.kin(q, v, k) == 0
        np.testing.assert_allclose(k, fp.kin(*q, *v), rtol=1e-13, atol=1e-13)
        A = rng.normal(size=(N, N))
        D, h, Fm = A @ A.T + np.eye(N), rng.normal(size=N), rng.normal(size=N)
        c = rng.normal(size=m + m * m)
        R2, u, z = rng.normal(size=(N, 2)), rng.normal(size=2), rng.normal(size=2)
        out = np.empty(2 + N + m + 1)
        assert cp.dyn(k, D, h, Fm, c, R2, u, z, out) == 0
        ref = fp.dyn(*k[N : N + n_rj], *D.ravel(), *h, *Fm, *c, *R2.ravel(), *u, *z)
        np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-10)
        if r:
            tmax = np.abs(rng.normal(size=r)) + 0.1
            wout = np.empty(2 + r + m + 1)
            assert cp.wdyn(k, D, h, Fm, k, tmax, R2, u, z, wout) == 0
            B = k[N + n_rj :]
            wref = fp.wdyn(*k[N : N + n_rj], *D.ravel(), *h, *Fm, *B, *tmax, *R2.ravel(), *u, *z)
            np.testing.assert_allclose(wout, wref, rtol=1e-10, atol=1e-10)
        adv = np.empty(N + 2)
        assert cp.advance(q, k, v, out[:2], np.array([1e-3]), adv) == 0
        np.testing.assert_allclose(
            adv, fp.advance(*q, *k[N : 3 * N], *v, *out[:2], 1e-3), rtol=1e-14
        )


def test_disabled_and_unavailable_compilers(monkeypatch):
    monkeypatch.setenv("NHMF_NATIVE", "0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # disabled on purpose: no warning
        assert fast_tick(paper.build()["controller"]).native is None
    monkeypatch.setenv("NHMF_NATIVE", "1")
    native.reset()
    try:
        for fake in (lambda: None, lambda: ["false"]):  # none found; one that fails
            monkeypatch.setattr(native, "compiler", fake)
            native.reset()
            parts = paper.build()
            ctrl = parts["controller"]
            with pytest.warns(errors.PerformanceWarning, match="pure-Python path"):
                assert fast_tick(ctrl).native is None
            cmd = law_tick(ctrl)(
                0.3, np.array([3.0, 0.1, 0.5]), np.zeros(3), 0.1, parts["trajectory"].at(0.3)
            )
            assert np.isfinite(cmd.F_motion).all()
    finally:
        native.reset()


@needs_cc
def test_the_cache_survives_damage_and_read_only_directories(tmp_path, monkeypatch, rng):
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path / "cache"))
    k = float(rng.integers(1 << 30))
    src = _with_h(k)  # a fresh module
    native.reset()
    assert native.load_functions(src) is not None
    built = sorted((tmp_path / "cache" / "native").glob("*.so"))
    assert len(built) == 1
    sums = sorted((tmp_path / "cache" / "native").glob("*.sha256"))
    sums[0].write_text("0" * 64 + "\n")  # a torn or foreign file: rebuilt, not loaded
    native.reset()
    fns = native.load_functions(src)
    assert fns is not None and sums[0].read_text().strip() != "0" * 64
    out = np.empty(1)
    assert fns.h(np.array([1.0]), out) == 0
    # a cache directory that cannot be created: built privately, nothing left behind
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("NHMF_CACHE_DIR", str(blocker / "sub"))
    native.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert native.load_functions(_with_h(k + 1)) is not None
    native.reset()
    assert not [p for p in os.listdir(tmp_path) if p.startswith("nhmf-native-")]


@needs_cc
def test_the_pd_baseline_gains_are_fixed():
    parts = paper.build()
    pd = KinematicPDController(
        *(parts[k] for k in ("model", "constraints", "chained")), Gains(), K_p=3.0
    )
    assert fast_tick(pd).native is not None
    with pytest.raises(AttributeError, match="fixed at construction"):
        pd.K_p = np.eye(3)
    with pytest.raises(ValueError, match="read-only"):
        pd.K_d[0, 0] = 2.0


@needs_cc
def test_a_failed_build_is_retried_with_another_compiler(monkeypatch):
    native.reset()
    src = _with_h(-7.0)
    try:
        monkeypatch.setattr(native, "compiler", lambda: ["false"])
        with pytest.warns(errors.PerformanceWarning, match="exited with"):
            assert native.load_functions(src) is None
        with warnings.catch_warnings():  # not retried with the same compiler …
            warnings.simplefilter("ignore")
            assert native.load_functions(src) is None
        with pytest.warns(errors.PerformanceWarning):  # … and said again, not swallowed
            assert native.load_functions(src) is None
        monkeypatch.undo()
        assert native.load_functions(src) is not None  # another compiler: built
    finally:
        native.reset()


@needs_cc
def test_commands_of_the_compiled_tick_behave_like_commands(rng):
    import dataclasses

    ctrl = paper.build()["controller"]
    des = paper.build()["trajectory"].at(0.3)
    cmd = law_tick(ctrl)(0.3, np.array([3.0, 0.1, 0.5]), rng.normal(size=3), 0.1, des)
    assert isinstance(cmd, type(ctrl._tick_reference(0.3, np.zeros(3), np.zeros(3), 0.0, des)))
    assert cmd.F_motion is cmd.F_motion and cmd.extra is cmd.extra
    cmd.extra["note"] = 1
    assert cmd.extra["note"] == 1
    F = cmd.F_motion.copy()
    cmd.F_motion += 1.0
    np.testing.assert_array_equal(cmd.F_motion, F + 1.0)
    cmd.F_motion = np.zeros(3)
    np.testing.assert_array_equal(cmd.F_motion, 0.0)
    clipped = dataclasses.replace(cmd, F_motion=np.clip(F, -1.0, 1.0))
    np.testing.assert_array_equal(clipped.F_motion, np.clip(F, -1.0, 1.0))
    np.testing.assert_array_equal(clipped.z, cmd.z)
    assert clipped.V1 == cmd.V1 and clipped.extra["note"] == 1


@needs_cc
def test_the_compiled_tick_is_thread_safe(rng):
    import threading

    ctrl = paper.build()["controller"]
    des = paper.build()["trajectory"].at(0.3)
    states = [(rng.normal(size=3), rng.normal(size=3)) for _ in range(50)]
    expected = [law_tick(ctrl)(0.3, q, qd, 0.1, des).F_motion for q, qd in states]
    bad: list[int] = []

    def work() -> None:
        for _ in range(40):
            for i, (q, qd) in enumerate(states):
                if not np.array_equal(law_tick(ctrl)(0.3, q, qd, 0.1, des).F_motion, expected[i]):
                    bad.append(i)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not bad


@needs_cc
def test_a_rejected_command_does_not_tick_twice():
    from nhmf.controller import Command

    parts = paper.build()
    inner = parts["controller"]

    class FortranR2:
        """A user's wrapper: the command's R₂ in Fortran order (the compiled plant step
        wants C order and falls back to the generated Python)."""

        def __init__(self) -> None:
            self.calls = 0

        def __getattr__(self, name):
            return getattr(inner, name)

        def tick(self, *args):
            self.calls += 1
            c = law_tick(inner)(*args)
            kw = {f: getattr(c, f) for f in ("F_motion", "eta_dot", "y", "e", "s", "u", "z")}
            kw.update(z_dot=c.z_dot, Lambda=c.Lambda, V1=c.V1, extra=c.extra)
            return Command(R2=np.asfortranarray(c.R2), beta_hat_dot=c.beta_hat_dot, **kw)

    wrapped = FortranR2()
    from nhmf.simulate import SimOptions, simulate

    res = simulate(
        parts["plant"],
        wrapped,
        parts["trajectory"],
        q0=paper.Q0,
        qdot0=paper.QDOT0,
        lambda_d=paper.LAMBDA_D,
        options=SimOptions(t_end=0.2, dt=1e-3),
    )
    assert wrapped.calls == len(res.t) == 201
    ref = paper.simulate(t_end=0.2)
    np.testing.assert_allclose(res.q, ref.q, rtol=1e-12, atol=1e-12)


@needs_cc
def test_a_checksum_file_that_is_not_text_is_rebuilt(tmp_path, monkeypatch, rng):
    """One non-UTF-8 byte in native/*.sha256 made every later command fail."""
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    src = _with_h(float(rng.integers(1 << 30)))
    native.reset()
    assert native.load_functions(src) is not None
    (check,) = (tmp_path / "native").glob("*.sha256")
    check.write_bytes(b"\xff" + check.read_bytes()[1:])
    native.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fns = native.load_functions(src)
    native.reset()
    assert fns is not None and check.read_bytes().isascii()
    out = np.empty(1)
    assert fns.h(np.array([1.0]), out) == 0


@needs_cc
@pytest.mark.parametrize("who", ["folder-others-writable", "module-group-writable"])
def test_a_planted_module_with_a_matching_checksum_is_not_loaded(tmp_path, monkeypatch, rng, who):
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    src = _with_h(float(rng.integers(1 << 30)))
    native.reset()
    assert native.load_functions(src) is not None  # a good module and its checksum
    folder = tmp_path / "native"
    (module,) = (p for p in folder.iterdir() if not p.name.endswith(".sha256"))
    if who == "folder-others-writable":
        folder.chmod(0o757)
    else:
        module.chmod(0o775)
    loaded, compiled = [], []
    real_load, real_run = native._load_file, native.subprocess.run
    monkeypatch.setattr(
        native, "_load_file", lambda name, path: loaded.append(path) or real_load(name, path)
    )
    monkeypatch.setattr(
        native.subprocess, "run", lambda *a, **kw: compiled.append(a) or real_run(*a, **kw)
    )
    native.reset()
    with pytest.warns(errors.CacheWarning, match="not used"):
        assert native.load_functions(src) is not None
    native.reset()
    assert len(compiled) == 1  # rebuilt, not loaded from the cache
    if who == "folder-others-writable":
        assert [p.parent for p in loaded] != [folder]  # loaded from a private build
    else:
        assert loaded == [module] and not module.stat().st_mode & 0o022  # replaced


@needs_cc
def test_a_full_disk_leaves_no_temporary_file_in_the_cache(tmp_path, monkeypatch, rng, request):
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    src = _with_h(float(rng.integers(1 << 30)))
    native.reset()
    request.getfixturevalue("full_disk")
    try:
        fns = native.load_functions(src)  # loaded from the private build
    finally:
        native.reset()
    assert fns is not None and fns.h(np.array([1.0]), np.empty(1)) == 0
    assert list((tmp_path / "native").iterdir()) == []


@needs_cc
def test_cached_modules_are_readable_by_others(tmp_path, monkeypatch):
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    native.reset()
    try:
        assert native.load_functions(_with_h(3.25))
    finally:
        native.reset()
    umask = os.umask(0o022)  # new files: group and others may read
    os.umask(umask)
    for f in (tmp_path / "native").iterdir():
        assert f.stat().st_mode & 0o777 in (0o755 & ~umask, 0o644 & ~umask), f.name


@needs_cc
def test_packed_commands_copy_pickle_and_compare_as_commands(rng):
    import copy
    import pickle

    from nhmf.controller import Command

    ctrl = paper.build()["controller"]
    des = paper.build()["trajectory"].at(0.3)
    cmd = law_tick(ctrl)(0.3, np.array([3.0, 0.1, 0.5]), rng.normal(size=3), 0.1, des)
    assert type(cmd).__name__ == "PackedCommand"
    for other in (copy.copy(cmd), copy.deepcopy(cmd), pickle.loads(pickle.dumps(cmd))):
        assert type(other) is Command
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(other, name), getattr(cmd, name))
        assert other.V1 == cmd.V1 and other.extra.keys() == cmd.extra.keys()
    assert copy.copy(cmd) == cmd and cmd == copy.copy(cmd)
    assert repr(cmd).startswith("Command(F_motion=")
    shallow = copy.copy(cmd)
    assert shallow.F_motion is cmd.F_motion and shallow.extra is cmd.extra


@needs_cc
def test_pre_rejects_bad_pinocchio_maps_without_writing_outside_o(monkeypatch):
    monkeypatch.setattr(native, "model_tree", lambda model, products: None)
    ctrl = RobustMotionForceController(
        load("tractor_trailer"),
        systems.get("tractor-trailer").constraints,
        systems.get("tractor-trailer").chained,
        GAINS,
    )
    nat, good = fast_tick(ctrl).native, fast_tick(ctrl).qmap
    assert nat is not None and good is not None
    n = ctrl.chained.n
    des = Desired(y=np.zeros(n), ud1=np.r_[1.0, np.zeros(n - 1)], ud2=np.zeros(2))
    args = (np.zeros(4), np.zeros(4), des.y, des.ud1, des.ud2, 0.0, fast_tick(ctrl).gains_arr)
    big = np.full(3 * fast_tick(ctrl).o_size, 7.0)
    o = big[fast_tick(ctrl).o_size : 2 * fast_tick(ctrl).o_size]
    assert nat.pre(*args, o, good) == 0
    bad_maps = []
    for entry, value in ((0, -1.0), (0, 1e300), (0, np.nan), (1, 2.0**63 - 8), (1, -3.0), (1, 0.5)):
        m = good.copy()
        m[entry] = value
        bad_maps.append(m)
    for entry, value in ((2, 3.0), (2, np.nan), (3, 4.0), (3, -1.0), (3, 1.5)):
        m = good.copy()
        m[entry] = value
        bad_maps.append(m)
    bad_maps.append(good[:-1])
    for m in bad_maps:
        big[:] = 7.0
        assert nat.pre(*args, o, m) == 1, m[:4]
        assert (big[: fast_tick(ctrl).o_size] == 7.0).all() and (
            big[2 * fast_tick(ctrl).o_size :] == 7.0
        ).all()


@needs_cc
def test_the_compiled_plant_step_rejects_what_the_python_one_rejects():
    from nhmf.controller import Command
    from nhmf.simulate import SimOptions, simulate

    parts = paper.build()
    inner = parts["controller"]

    class Longer:
        """A user's wrapper returning one F entry too many."""

        def __getattr__(self, name):
            return getattr(inner, name)

        def tick(self, *args):
            c = law_tick(inner)(*args)
            kw = {f: getattr(c, f) for f in FIELDS if f != "F_motion"}
            return Command(F_motion=np.r_[c.F_motion, 0.0], eta_dot=c.eta_dot, V1=c.V1, **kw)

    outcomes = []
    for flag in ("1", "0"):
        os.environ["NHMF_NATIVE"] = flag
        try:
            simulate(
                parts["plant"],
                Longer(),
                parts["trajectory"],
                q0=paper.Q0,
                qdot0=paper.QDOT0,
                lambda_d=paper.LAMBDA_D,
                options=SimOptions(t_end=0.01, dt=1e-3),
            )
            outcomes.append(None)
        except Exception as exc:
            outcomes.append(type(exc))
        finally:
            os.environ.pop("NHMF_NATIVE")
    assert outcomes[0] is outcomes[1] is not None


# ------------------------------------------------------------- the recursive regressor
def _world_to_pin(model, q):
    """Pinocchio's q of world coordinates q (one per joint; cos/sin for nq = 2)."""
    q_pin = np.empty(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        x = q[jm.idx_v]
        if jm.nq == 1:
            q_pin[jm.idx_q] = x
        else:
            q_pin[jm.idx_q : jm.idx_q + 2] = np.cos(x), np.sin(x)
    return q_pin


def _pinocchio_phi(model, q, qd, vr, ar, first_body):
    """Φ by Pinocchio's regressor (the four-pass polarization, no nhmf code involved)."""
    data, z = model.createData(), np.zeros(model.nv)
    q_pin = _world_to_pin(model, q)

    def Y(v, a):
        return pin.computeJointTorqueRegressor(model, data, q_pin, v, a)[:, 10 * (first_body - 1) :]

    return 0.5 * (Y(qd + vr, 2.0 * ar) - Y(qd, z) - Y(vr, z) + 3.0 * Y(z, z))


_ALL_JOINTS = [
    lambda ax: pin.JointModelRX(),
    lambda ax: pin.JointModelRY(),
    lambda ax: pin.JointModelRZ(),
    lambda ax: pin.JointModelRUBX(),
    lambda ax: pin.JointModelRUBY(),
    lambda ax: pin.JointModelRUBZ(),
    lambda ax: pin.JointModelRevoluteUnaligned(*ax),
    lambda ax: pin.JointModelPX(),
    lambda ax: pin.JointModelPY(),
    lambda ax: pin.JointModelPZ(),
    lambda ax: pin.JointModelPrismaticUnaligned(*ax),
]


def _random_tree(rng, n_joints):
    """PX → PY → RZ, then a random tree of every one-axis joint kind with random
    placements, inertias and gravity."""
    pin.seed(int(rng.integers(2**31)))
    model = pin.Model()
    parent = 0
    for jm, name in (
        (pin.JointModelPX(), "x"),
        (pin.JointModelPY(), "y"),
        (pin.JointModelRZ(), "t"),
    ):
        parent = model.addJoint(parent, jm, pin.SE3.Identity(), name)
        model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
    model.appendBodyToJoint(3, pin.Inertia.Random(), pin.SE3.Identity())
    path = [3]  # joints added depth first, as Pinocchio's algorithms expect
    for k in range(n_joints):
        ax = rng.normal(size=3)
        jm = _ALL_JOINTS[k % len(_ALL_JOINTS)](ax / np.linalg.norm(ax))
        del path[len(path) - int(rng.integers(len(path))) :]
        j = model.addJoint(path[-1], jm, pin.SE3.Random(), f"j{k}")
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
        path.append(j)
    model.gravity.linear = rng.normal(size=3) * 5.0
    return model


@needs_cc
@pytest.mark.parametrize("seed", range(4))
def test_the_recursive_regressor_is_pinocchios_on_random_trees(seed):
    rng = np.random.default_rng(seed)
    model = _random_tree(rng, 12 + 3 * seed)  # every joint kind, branching
    mdl = native.tree(model, 3)
    tree = native.load_tree()
    assert mdl is not None and tree is not None
    data = model.createData()
    n = model.nv
    for _ in range(5):
        q, qd, vr, ar, r = rng.normal(size=(5, n))
        ref = _pinocchio_phi(model, q, qd, vr, ar, 3)
        Phi = np.empty_like(ref)
        assert tree.regressor(q, qd, vr, ar, mdl, Phi) == 0
        scale = 1.0 + np.abs(ref).max()
        np.testing.assert_allclose(Phi, ref, rtol=0, atol=1e-12 * scale)
        # Φβ = D a_r + C(q, q̇) v_r + G with Pinocchio's CRBA, Christoffel C and gravity
        beta = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(3, n + 1)])
        q_pin = _world_to_pin(model, q)
        D = pin.crba(model, data, q_pin)
        D = np.triu(D) + np.triu(D, 1).T
        C = pin.computeCoriolisMatrix(model, data, q_pin, qd)
        G = pin.computeGeneralizedGravity(model, data, q_pin)
        np.testing.assert_allclose(Phi @ beta, D @ ar + C @ vr + G, rtol=0, atol=1e-11 * scale)
        theta = rng.normal(size=ref.shape[1])
        out = np.empty(ref.shape[1] + n)
        assert tree.products(q, qd, vr, ar, r, theta, mdl, out) == 0
        np.testing.assert_allclose(out[:-n], ref.T @ r, rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(out[-n:], ref @ theta, rtol=0, atol=1e-11 * scale)


@needs_cc
@pytest.mark.parametrize("name", [*systems.names(), "tiago", "diffdrive", "offset_drive"])
def test_the_recursive_regressor_is_the_models_phi(name, rng):
    model = load(systems.get(name).spec.robot if name in systems.names() else name)
    mdl = native.model_tree(model, native.load_tree().products)
    assert mdl is not None
    _assert_recursion_is(model._phi, model, mdl, rng, states=3)


def _assert_recursion_is(reference, model, mdl, rng, *, states):
    """The compiled Φ of ``mdl`` equals ``reference(q_pin, q̇, v_r, a_r)`` (to 1e-12) on
    ``states`` random states of ``model``."""
    tree = native.load_tree()
    for _ in range(states):
        q, qd, vr, ar = rng.normal(size=(4, model.n))
        q_pin, _ = model.to_pinocchio(q)
        ref = reference(q_pin, qd, vr, ar)
        Phi = np.empty_like(ref)
        assert tree.regressor(q, qd, vr, ar, mdl, Phi) == 0
        np.testing.assert_allclose(Phi, ref, rtol=0, atol=1e-12 * (1.0 + np.abs(ref).max()))


def test_models_the_recursion_does_not_know_keep_pinocchio():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    assert native.tree(model, 1) is not None
    assert native.tree(model, 0) is None and native.tree(model, 2) is None
    for other in (pin.JointModelSpherical(), pin.JointModelPlanar(), pin.JointModelFreeFlyer()):
        m2 = model.copy()
        m2.addJoint(j, other, pin.SE3.Identity(), "other")
        assert native.tree(m2, 1) is None
    for one_dof in (
        pin.JointModelHX(),
        pin.JointModelHelicalUnaligned(np.array([0.0, 0.6, 0.8]), 0.1),
    ):
        m2 = model.copy()
        m2.addJoint(j, one_dof, pin.SE3.Identity(), "screw")  # nv = 1, but not revolute
        assert m2.nv == 2 and native.tree(m2, 1) is None
    long = pin.Model()
    for k in range(native.MAX_TREE_JOINTS + 1):
        long.addJoint(k, pin.JointModelRZ(), pin.SE3.Identity(), f"j{k}")
    assert native.tree(long, 1) is None


@needs_cc
def test_malformed_tree_descriptions_are_rejected_without_writing(rng):
    tree = native.load_tree()
    model = load("tractor_5_trailers")
    good = native.tree(model.model, 3)
    n, lf = model.n, 10 * (model.model.njoints - 3)
    args = rng.normal(size=(5, n))
    theta = rng.normal(size=lf)
    out = np.empty(lf + n)
    assert tree.products(*args, theta, good, out) == 0
    bad = []
    for entry, value in [(0, 0.0), (0, 65.0), (0, 2.5), (0, np.nan), (1, 0.0), (1, 9.0)]:
        bad.append((entry, value))
    for entry, value in [(2, 7.0), (2, 0.0), (2, 1e300), (3, np.inf)]:
        bad.append((entry, value))
    head, size = 9, 18
    for j in (0, 4, 7):
        base = head + j * size
        bad += [(base, float(j + 1)), (base, -1.0), (base, 0.5), (base + 1, 2.0)]
        bad += [(base + 2, float(n)), (base + 2, -1.0), (base + 8, np.nan)]
    for entry, value in bad:
        mdl = good.copy()
        mdl[entry] = value
        out[:] = 7.0
        assert tree.products(*args, theta, mdl, out) == 1, (entry, value)
        assert (out == 7.0).all()
        assert tree.regressor(*args[:4], mdl, np.empty((n, lf))) == 1
    for mdl in (good[:-1], np.append(good, 0.0), good[:5], good.astype(np.float32), list(good)):
        assert tree.products(*args, theta, mdl, out) == 1
    assert tree.products(*args, theta[:-1], good, out) == 1
    assert tree.products(*args, theta, good, out[:-1]) == 1
    assert tree.regressor(*args[:4], good, np.empty((n, lf + 1))) == 1


@needs_cc
def test_a_recursion_that_disagrees_with_pinocchio_is_not_used(monkeypatch, rng):
    model = load("tractor_trailer")
    real = native.tree

    def wrong(pin_model, first):  # one hitch offset moved: plausible, and wrong
        mdl = real(pin_model, first)
        mdl[9 + 3 * 18 + 15] += 0.05
        return mdl

    monkeypatch.setattr(native, "tree", wrong)
    sysm = systems.get("tractor-trailer")
    with pytest.warns(errors.PerformanceWarning, match="disagrees with Pinocchio"):
        ctrl = _built(RobustMotionForceController(model, sysm.constraints, sysm.chained, GAINS))
    assert (
        fast_tick(ctrl).native is not None
        and fast_tick(ctrl).tree is None
        and fast_tick(ctrl).qmap is not None
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # decided once per model
        again = _built(RobustMotionForceController(model, sysm.constraints, sysm.chained, GAINS))
    assert fast_tick(again).tree is None
    monkeypatch.setenv("NHMF_NATIVE", "0")
    slow = _built(RobustMotionForceController(model, sysm.constraints, sysm.chained, GAINS))
    q, qd = rng.uniform(-0.5, 0.5, 4), rng.normal(size=4)
    des = Desired(y=rng.normal(size=4) * 0.3, ud1=np.r_[1.2, rng.normal(size=3)], ud2=np.zeros(2))
    _same(law_tick(ctrl)(0.1, q, qd, 0.2, des), law_tick(slow)(0.1, q, qd, 0.2, des))


_UNALIGNED_URDF = """<robot name="unaligned">
  <link name="base"><inertial><origin xyz="0.1 -0.05 0.2"/><mass value="3"/>
    <inertia ixx="0.3" iyy="0.4" izz="0.5" ixy="0.01" ixz="0.02" iyz="-0.03"/></inertial></link>
  <link name="a"><inertial><origin xyz="0.05 0.1 0"/><mass value="1"/>
    <inertia ixx="0.1" iyy="0.2" izz="0.15" ixy="0" ixz="0.01" iyz="0"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0 0.1"/><mass value="0.5"/>
    <inertia ixx="0.05" iyy="0.04" izz="0.03" ixy="0" ixz="0" iyz="0.005"/></inertial></link>
  <link name="c"><inertial><mass value="0.7"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="base"/><child link="a"/>
    <origin xyz="0.2 0 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.1 0" rpy="0 0.4 0"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="tilt" type="revolute"><parent link="base"/><child link="c"/>
    <origin xyz="-0.2 0 0.1"/><axis xyz="0.48 0.6 0.64"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>
"""


@needs_cc
def test_the_recursion_reads_unaligned_axes_from_a_urdf(tmp_path, rng):
    path = tmp_path / "unaligned.urdf"
    path.write_text(_UNALIGNED_URDF)
    model = load(path)
    kinds = {model.model.joints[j].shortname() for j in range(4, model.model.njoints)}
    assert "JointModelRevoluteUnboundedUnaligned" in kinds
    assert "JointModelPrismaticUnaligned" in kinds and "JointModelRevoluteUnaligned" in kinds
    mdl = native.model_tree(model, native.load_tree().products)
    assert mdl is not None
    _assert_recursion_is(model._phi_reference, model, mdl, rng, states=5)


@needs_cc
def test_the_tree_is_checked_again_when_the_model_changes(rng):
    model = load("tractor_trailer")
    tree = native.load_tree()
    first = native.model_tree(model, tree.products)
    assert first is not None and not first.flags.writeable
    assert native.model_tree(model, tree.products) is first  # checked once
    model.model.gravity.linear = np.array([0.5, -1.0, -9.0])
    second = native.model_tree(model, tree.products)
    assert second is not None and second is not first
    _assert_recursion_is(model._phi, model, second, rng, states=1)


@needs_cc
def test_outputs_that_overlap_the_tree_description_are_safe(rng):
    tree = native.load_tree()
    model = load("tractor_5_trailers")
    mdl = native.model_tree(model, tree.products)
    n, lf, size = model.n, 10 * (model.model.njoints - 3), mdl.size
    args, theta = rng.normal(size=(5, n)), rng.normal(size=lf)
    ref = np.empty(lf + n)
    assert tree.products(*args, theta, mdl, ref) == 0
    full = np.empty((n, lf))
    assert tree.regressor(*args[:4], mdl, full) == 0
    for shift in (0, 9, 40, size - 10):
        buf = np.zeros(size + lf * n + lf + n)
        buf[:size] = mdl
        out = buf[shift : shift + lf + n]  # written over the description it reads
        assert tree.products(*args, theta, buf[:size], out) == 0
        np.testing.assert_array_equal(out, ref)
        buf[:size] = mdl
        out = buf[shift : shift + n * lf]
        assert tree.regressor(*args[:4], buf[:size], out) == 0
        np.testing.assert_array_equal(out, full.ravel())
    ctrl = systems_controller("chain-8")
    des = Desired(y=np.zeros(8), ud1=np.r_[1.0, np.zeros(7)], ud2=np.zeros(2))
    q, qd = rng.uniform(-0.3, 0.3, 8), rng.normal(size=8)
    expect = law_tick(ctrl)(0.0, q, qd, 0.1, des)
    nat = fast_tick(ctrl).native
    o = np.empty(fast_tick(ctrl).o_size + size)
    start = nat.n_out + 3  # the description inside the part of o the tick writes
    o[start : start + size] = fast_tick(ctrl).tree
    gains, pp = fast_tick(ctrl).gains_arr, fast_tick(ctrl).pp_tree
    view = o[start : start + size]
    assert nat.tick(q, qd, des.y, des.ud1, des.ud2, 0.1, gains, o, pp, None, view) == 0
    np.testing.assert_array_equal(o[nat.n_out : nat.n_out + 8], expect.F_motion)


def systems_controller(name):
    """The robust controller (GAINS, β₀ = β) of a built-in system."""
    sysm = systems.get(name)
    model = load(sysm.spec.robot)
    return RobustMotionForceController(
        model, sysm.constraints, sysm.chained, GAINS, beta0=model.beta
    )


@needs_cc
def test_a_basis_wider_than_beta_keeps_pinocchios_passes(monkeypatch, rng):
    parts = paper.build()
    model, cons, ch = parts["model"], parts["constraints"], parts["chained"]
    wide = np.hstack([np.eye(10), 0.5 * np.eye(10)])  # 20 columns for 10 parameters

    def make():
        return RobustMotionForceController(model, cons, ch, Gains(), basis=wide)

    fast, slow = _tick_pair(make, monkeypatch)
    assert fast_tick(fast).tree is None
    for _ in range(5):
        q, qd = rng.uniform(-0.6, 0.6, 3), rng.normal(size=3)
        des = Desired(
            y=rng.normal(size=3) * 0.3, ud1=np.r_[1.5, rng.normal(size=2)], ud2=np.zeros(2)
        )
        a = law_tick(fast)(0.1, q, qd, 0.2, des)
        assert type(a).__name__ == "PackedCommand"
        _same(a, law_tick(slow)(0.1, q, qd, 0.2, des))


@needs_cc
def test_the_compiled_tick_rejects_what_does_not_fit_without_writing_outside_o(rng):
    ctrl = systems_controller("chain-5")
    nat, good, pp = fast_tick(ctrl).native, fast_tick(ctrl).tree, fast_tick(ctrl).pp_tree
    # valid descriptions of other models: 4 joints; 6 joints with parameters from the
    # fourth joint on, which gives chain-5's 30 parameters
    four = fast_tick(systems_controller("chain-4")).tree
    six = fast_tick(systems_controller("chain-6")).tree.copy()
    six[1] = 4.0
    assert pp[0] == 30
    des = Desired(y=np.zeros(5), ud1=np.r_[1.0, np.zeros(4)], ud2=np.zeros(2))
    q, qd = rng.uniform(-0.3, 0.3, 5), rng.normal(size=5)
    size = fast_tick(ctrl).o_size
    big = np.full(3 * size, 7.0)
    o = big[size : 2 * size]
    args = (q, qd, des.y, des.ud1, des.ud2, 0.1, fast_tick(ctrl).gains_arr, o)
    assert nat.tick(*args, pp, None, good) == 0
    bad_pp = []
    for entry, value in ((0, 0.0), (0, 51.0), (0, 2.5), (0, np.nan), (1, 1.0), (2, 1.0)):
        p2 = pp.copy()
        p2[entry] = value
        bad_pp.append(p2)
    bad_pp += [pp[:-1], np.append(pp, 0.0)]
    cases = [(p2, good) for p2 in bad_pp] + [
        (pp, four),
        (pp, six),
        (pp, good[:-1]),
        (pp, list(good)),
    ]
    for p2, mdl in cases:
        big[:] = 7.0
        assert nat.tick(*args, p2, None, mdl) == 1
        assert (big[:size] == 7.0).all() and (big[2 * size :] == 7.0).all()
        assert (o[nat.n_out :] == 7.0).all()  # F, φ and β̂̇ not written


@needs_cc
def test_a_non_finite_beta_hat_gives_the_python_result(monkeypatch, rng):
    sysm = systems.get("tractor-trailer")
    model = load("tractor_trailer")

    def make():
        adaptation = Adaptation(gamma=np.eye(model.beta.size))
        return RobustMotionForceController(
            model, sysm.constraints, sysm.chained, GAINS, adaptation=adaptation
        )

    fast, slow = _tick_pair(make, monkeypatch)
    assert fast_tick(fast).tree is not None
    q, qd = rng.uniform(-0.5, 0.5, 4), rng.normal(size=4)
    des = Desired(y=rng.normal(size=4) * 0.3, ud1=np.r_[1.2, rng.normal(size=3)], ud2=np.zeros(2))
    for bad in (np.nan, np.inf):
        beta_hat = rng.normal(size=model.beta.size)
        beta_hat[0] = bad
        with np.errstate(invalid="ignore"):  # NumPy's own warning on the Python path
            a = law_tick(fast)(0.1, q, qd, 0.2, des, beta_hat)
            b = law_tick(slow)(0.1, q, qd, 0.2, des, beta_hat)
        assert not np.isfinite(b.F_motion).any()
        for name in ("F_motion", "beta_hat_dot"):  # the same code ran: the same values
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(a.extra["phi"], b.extra["phi"])


@pytest.mark.parametrize("ci", ["true", "1", None, "false", "0"])
def test_ci_fails_where_the_compiled_paths_cannot_be_built(monkeypatch, ci):
    """Without a compiler the compiled-path tests skip, except on CI (CI=true): there they
    fail, naming why (the gate of conftest.compiled_paths / skip_unless_compiled)."""
    import conftest

    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    monkeypatch.delenv("NHMF_NATIVE", raising=False)
    strict = ci in ("true", "1")
    assert conftest.on_ci() is strict

    def probe():
        pass

    marked = conftest.compiled_paths(False, "no working C compiler here")(probe)
    names = {m.name: m for m in marked.pytestmark}
    if strict:
        assert names["usefixtures"].args == ("_no_compiled_paths",)
        assert names["compiled_paths_missing"].args == ("no working C compiler here",)
        with pytest.raises(pytest.fail.Exception, match=r"CI=.* install a C compiler"):
            conftest.skip_unless_compiled("no compiled tick here")
        monkeypatch.setenv("NHMF_NATIVE", "0")
        with pytest.raises(pytest.fail.Exception, match="NHMF_NATIVE=0 turns them off"):
            conftest.skip_unless_compiled("no compiled tick here")
    else:
        assert names["skip"].kwargs == {"reason": "no working C compiler here"}
        with pytest.raises(pytest.skip.Exception, match="no compiled tick here"):
            conftest.skip_unless_compiled("no compiled tick here")

    def probe2():
        pass

    available = conftest.compiled_paths(True, "unused")(probe2)
    assert [m.name for m in available.pytestmark] == ["compiled_paths"]
