"""The fused tick (nhmf.fused) against the controller's reference path at random states."""

from __future__ import annotations

import numpy as np
import pytest

from nhmf import errors, fused, paper, run, systems
from nhmf.accel import fast_tick, law_tick
from nhmf.chained import ChainedForm
from nhmf.controller import Adaptation, Gains, RobustMotionForceController
from nhmf.model import load
from nhmf.trajectory import Desired

FIELDS = ("F_motion", "y", "e", "s", "u", "z", "z_dot", "Lambda", "R2")
GAINS = Gains(k0=1.3, k1=2.1, k2=0.7, k3=3.2, k_tail=(1.7,), eps=0.5, rho=2.0)


def _compare(ctrl, q, qd, eta, des, beta_hat=None):
    fast = law_tick(ctrl)(0.7, q, qd, eta, des, beta_hat)
    ref = ctrl._tick_reference(0.7, q, qd, eta, des, beta_hat)
    scale = 1.0 + float(np.abs(ref.F_motion).max())
    for name in FIELDS:
        np.testing.assert_allclose(
            getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-9 * scale, err_msg=name
        )
    for name in ("eta_dot", "V1"):
        assert getattr(fast, name) == pytest.approx(getattr(ref, name), rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(fast.extra["phi"], ref.extra["phi"], rtol=1e-9, atol=1e-9)
    if ref.beta_hat_dot is not None:
        np.testing.assert_allclose(fast.beta_hat_dot, ref.beta_hat_dot, rtol=1e-9, atol=1e-9)


def _desired(rng, n):
    ud1 = rng.normal(size=n)
    ud1[0] += 1.5 * np.sign(ud1[0])
    return Desired(y=rng.normal(size=n) * 0.3, ud1=ud1, ud2=rng.normal(size=2))


@pytest.mark.parametrize(
    "name", ["trolley", "knife-edge", "car", "tractor-trailer", "chain-3", "chain-4", "chain-5"]
)
def test_fused_tick_is_the_reference_tick_for_builtin_systems(name, rng):
    sysm = systems.get(name)
    model = load(sysm.spec.robot)
    n = sysm.constraints.n
    ctrl = RobustMotionForceController(
        model, sysm.constraints, sysm.chained, GAINS, beta0=0.5 * model.beta
    )
    assert fast_tick(ctrl) is not None
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, n)
        qd = rng.normal(size=n)  # also infeasible q̇: both paths use least squares
        _compare(ctrl, q, qd, float(rng.normal()), _desired(rng, sysm.chained.n))


def test_fused_tick_paper_basis_and_K_e_matrix(trolley, rng):
    parts = paper.build()
    ctrl = parts["controller"]
    K = rng.normal(size=(3, 3))
    ctrl_k = RobustMotionForceController(
        trolley,
        parts["constraints"],
        parts["chained"],
        Gains(K_e=K @ K.T + np.eye(3)),
        basis=paper.paper_basis(trolley),
    )
    for c in (ctrl, ctrl_k):
        for _ in range(5):
            q = rng.normal(size=3)
            qd = c.chained_state(q, np.zeros(3))["R2"] @ rng.normal(size=2)
            _compare(c, q, qd, float(rng.normal()), _desired(rng, 3))


def test_fused_tick_adaptive(trolley, rng):
    parts = paper.build()
    ctrl = RobustMotionForceController(
        trolley,
        parts["constraints"],
        parts["chained"],
        Gains(),
        basis=paper.paper_basis(trolley),
        adaptation=Adaptation(gamma=[[2.0, 0.1], [0.1, 1.0]]),
    )
    q, qd = rng.normal(size=3), rng.normal(size=3)
    _compare(ctrl, q, qd, 0.2, _desired(rng, 3), np.array([1.0, 2.0]))
    with pytest.raises(errors.ShapeError):
        law_tick(ctrl)(0.0, q, qd, 0.2, _desired(rng, 3), None)


@pytest.mark.parametrize("trajectory", ["circle", "lane-change"])
@pytest.mark.parametrize("wheel_model", ["massless", "full"])
def test_fused_tick_urdf_diff_drive(trajectory, wheel_model, rng):
    parts = run.build_urdf_base("offset_drive", trajectory, wheel_model=wheel_model)
    ctrl = parts.controller
    assert fast_tick(ctrl) is not None
    n = ctrl.constraints.n
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, n)
        q[2] -= ctrl.chained._psib  # inside the forward chart |ψ| < π/2
        feasible = ctrl.constraints.R(q) @ rng.normal(size=2)
        for qd in (feasible, rng.normal(size=n)):  # infeasible q̇ too: Ω̇₁ exact off R v
            _compare(ctrl, q, qd, float(rng.normal()), _desired(rng, 3))


def test_fused_tick_raises_the_chart_error(rng):
    parts = run.build_urdf_base("diffdrive", "lane-change")
    ctrl = parts.controller
    q = np.array([0.0, 0.0, np.pi - ctrl.chained._psib])  # |ψ| ≥ π/2: outside the chart
    with pytest.raises(errors.ChartError):
        law_tick(ctrl)(0.0, q, np.zeros(3), 0.0, _desired(rng, 3))
    with pytest.raises(errors.TrajectoryError):
        law_tick(ctrl)(
            0.0, np.zeros(3), np.zeros(3), 0.0, Desired(np.zeros(3), np.ones(2), np.ones(2))
        )


class _NumericOnly(ChainedForm):
    """A chained form without a symbolic description: the controller keeps the reference path."""

    def __init__(self, inner):
        self.inner, self.n = inner, inner.n

    def psi(self, q):
        return self.inner.psi(q)

    def psi_inv(self, y):
        return self.inner.psi_inv(y)

    def omega1(self, q):
        return self.inner.omega1(q)

    def omega1_dot(self, q, qdot):
        return self.inner.omega1_dot(q, qdot)

    def desired_from_jet(self, jet):
        return self.inner.desired_from_jet(jet)


def test_no_symbolic_hook_means_the_reference_path(trolley, rng):
    parts = paper.build()
    ch = _NumericOnly(parts["chained"])
    assert fused.build(parts["constraints"], ch) is None
    ctrl = RobustMotionForceController(trolley, parts["constraints"], ch, Gains())
    assert fast_tick(ctrl) is None
    q, qd = rng.normal(size=3), rng.normal(size=3)
    des = _desired(rng, 3)
    a = law_tick(ctrl)(0.1, q, qd, 0.3, des)
    b = parts["controller"]._tick_reference(0.1, q, qd, 0.3, des)
    assert a.V1 == pytest.approx(b.V1)


def test_fused_source_is_cached_on_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    parts = paper.build()
    cons, ch = parts["constraints"], parts["chained"]
    first = fused.build(cons, ch)
    plant = fused.build_plant(cons)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert any(nm.startswith("fused_N3_n3_") for nm in names)
    assert any(nm.startswith("fused_plant_N3_m1_") for nm in names)
    (path,) = [p for p in tmp_path.iterdir() if p.name.startswith("fused_N3_n3_")]
    assert path.read_text().split("\n", 1)[1] == first.source  # after the checksum line
    assert fused.build(cons, ch).source == first.source
    assert plant is not None and "def advance(" in plant.source


def test_fused_tick_falls_back_where_python_floats_raise(rng):
    """An overflow (u_d1³ at u_d1 = 1e150) raises for Python floats: the reference decides.

    NumPy makes it inf/nan, which the regressor's input check rejects, on both paths.
    """
    sysm = systems.get("chain-4")
    model = load(sysm.spec.robot)
    ctrl = RobustMotionForceController(model, sysm.constraints, sysm.chained, GAINS)
    des = Desired(y=np.zeros(4), ud1=np.array([1e150, 0.0, 0.0, 0.0]), ud2=np.zeros(2))
    q, qd = rng.uniform(-0.3, 0.3, 4), rng.normal(size=4)
    with np.errstate(all="ignore"):
        for tick in (ctrl.tick, ctrl._tick_reference):
            with pytest.raises(errors.NonFiniteError, match="v_r"):
                tick(0.0, q, qd, 0.1, des)


def test_fused_tick_non_finite_state_is_the_reference_error(rng):
    ctrl = paper.build()["controller"]
    des = _desired(rng, 3)
    q = np.array([1.0, np.nan, 0.2])
    for tick in (ctrl.tick, ctrl._tick_reference):
        with pytest.raises(errors.NonFiniteError):
            tick(0.0, q, np.zeros(3), 0.0, des)


def test_a_subclass_with_an_inherited_symbolic_hook_keeps_the_numeric_path(rng):
    """Overriding R (or the law's pieces) without a matching symbolic() disables the fast path."""
    from nhmf.constraints import TrolleyConstraints
    from nhmf.controller import RobustMotionForceController

    class Rotated(TrolleyConstraints):
        def R(self, q):  # not what the inherited symbolic() describes
            return super().R(q) * 2.0

    parts = paper.build()
    args = (parts["model"], Rotated(), parts["chained"], Gains())
    ctrl = RobustMotionForceController(*args, basis=paper.paper_basis(parts["model"]))
    assert fast_tick(ctrl) is None and fused.build_plant(Rotated()) is None

    class ZeroZ(RobustMotionForceController):
        def backstepping(self, y, u, eta, des):
            b = super().backstepping(y, u, eta, des)
            return {**b, "z": 0.0 * b["z"]}

    z = ZeroZ(parts["model"], parts["constraints"], parts["chained"], Gains())
    assert fast_tick(z) is None
    q = np.array([3.0, 0.1, 0.5])
    cmd = law_tick(z)(0.3, q, np.zeros(3), 0.1, parts["trajectory"].at(0.3))
    np.testing.assert_array_equal(cmd.z, 0.0)


def test_the_configuration_is_fixed_and_list_states_work(rng):
    parts = paper.build()
    ctrl, traj = parts["controller"], parts["trajectory"]
    with pytest.raises(AttributeError, match="fixed at construction"):
        ctrl.gains = Gains(rho=50.0)
    with pytest.raises(ValueError, match="read-only"):
        ctrl.K_e[0, 0] = 9.0
    basis = paper.paper_basis(parts["model"])
    RobustMotionForceController(
        parts["model"], parts["constraints"], parts["chained"], Gains(), basis=basis
    )
    basis[0, 0] = 1.0  # the caller's array stays writeable
    des = traj.at(0.3)
    a = law_tick(ctrl)(0.3, [3.0, 0.1, 0.5], (0.1, 0.2, 0.0), 0.1, des)
    b = law_tick(ctrl)(0.3, np.array([3.0, 0.1, 0.5]), np.array([0.1, 0.2, 0.0]), 0.1, des)
    # lists take the Python path, float arrays the compiled one: equal to round-off
    np.testing.assert_allclose(a.F_motion, b.F_motion, rtol=1e-13, atol=1e-12)
    with pytest.raises(errors.ShapeError, match="q"):
        law_tick(ctrl)(0.3, [3.0, 0.1], np.zeros(3), 0.1, des)
    with pytest.raises(errors.ShapeError, match="qdot"):
        law_tick(ctrl)(0.3, np.zeros(3), np.zeros(4), 0.1, des)


def test_fingerprints_tell_kinematics_apart():
    from nhmf.constraints import TrolleyConstraints

    a, b = TrolleyConstraints(L=1.0, P=0.2), TrolleyConstraints(L=1.5, P=0.2)
    assert fused._fingerprint(a) == fused._fingerprint(TrolleyConstraints(L=1.0, P=0.2))
    assert fused._fingerprint(a) != fused._fingerprint(b)
    a.extra = lambda q: q  # a value that has no stable text: keyed by its expressions
    assert fused._fingerprint(a) is None
    fa, fb = fused.build_plant(TrolleyConstraints(L=1.0, P=0.2)), fused.build_plant(b)
    assert fa is not None and fb is not None and fa.source != fb.source


def test_a_warm_cache_needs_no_sympy(tmp_path):
    """The paper's run reads its generated code from the cache without importing sympy."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NHMF_CACHE_DIR": str(tmp_path)}
    code = (
        "import sys; from nhmf import paper; paper.simulate(t_end=0.05); "
        "print('sympy' in sys.modules)"
    )
    runs = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout.split()[-1]
        for _ in range(2)
    ]
    assert runs == ["True", "False"]  # derived once, then read


def test_the_arms_generated_tick_is_its_kinematic_loop(rng):
    """tiago with its torso and arm (nhmf.arm, p = 10): the generated function's u, z, ż,
    Λ, R₂, V₁ and the regressor arguments v_r, a_r, R₂ũ and −K_eR₂ũ − R₂(R₂ᵀR₂)⁻¹Λ are the
    reference kinematic loop's (ArmKinematicLoop.kinematic_loop) at random states and
    desired samples off the trajectory."""
    from nhmf.model import PHI_ASCALE, PHI_VSCALE

    arm = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
    parts = run.build_urdf_base("tiago", "circle", t_end=1.0, arm=arm, arm_trajectory="sine")
    ctrl = parts.controller
    fz = fused.build(ctrl.constraints, ctrl.chained)
    assert fz is not None and fz.layout.p == 2 + len(arm)
    lay, ke, ka = fz.layout, 0.7, ctrl.gains.k_arm
    q0, _ = parts.start()
    for t in (0.3, 4.1, 7.7):
        q = q0 + 0.1 * rng.normal(size=q0.size)
        qd = rng.normal(size=q0.size)
        des = parts.trajectory.at(t)
        jet = [x + 0.05 * rng.normal(size=x.size) for x in (des.qa, des.qa_dot, des.qa_ddot)]
        des = type(des)(**{**des.__dict__, "qa": jet[0], "qa_dot": jet[1], "qa_ddot": jet[2]})
        args = [*q, *qd, *des.y, *des.ud1[:3], *des.ud2[:2], 0.2, ctrl.gains.k0, *ctrl.k, ke]
        o = np.array(fz.fn(*args, ka, *des.qa, *des.qa_dot, *des.qa_ddot))
        cs, full = ctrl.kinematic_loop(t, q, qd, 0.2, des)
        R2, R2d, z, zd = cs["R2"], cs["R2_dot"], full["z"], full["z_dot"]
        vr, ar, ru = R2 @ z, R2 @ zd + R2d @ z, R2 @ (cs["u"] - z)
        ref = {
            "u": cs["u"], "z": z, "z_dot": zd, "Lambda": full["Lambda"], "R2": R2.ravel(),
            "w1": (qd + vr) * PHI_VSCALE, "a1": ar * PHI_ASCALE, "w2": qd - vr, "r2ut": ru,
            "frest": -ke * ru - R2 @ np.linalg.solve(R2.T @ R2, full["Lambda"]),
        }  # fmt: skip
        for name, value in ref.items():
            np.testing.assert_allclose(o[lay.slice(name)], value, rtol=0, atol=1e-12, err_msg=name)
        assert o[lay.index("V1")] == pytest.approx(full["V1"], rel=1e-13)


def test_an_arm_on_a_base_with_an_inherited_symbolic_hook_keeps_the_numeric_path():
    """An arm's constraints describe themselves through their base's hook: a base that
    overrides R without a matching symbolic() gives the arm no generated code either."""
    from nhmf.arm import ArmConstraints
    from nhmf.constraints import TrolleyConstraints

    class Rotated(TrolleyConstraints):
        def R(self, q):  # not what the inherited symbolic() describes
            return super().R(q) * 2.0

    parts = paper.build()
    assert fused.build_plant(ArmConstraints(TrolleyConstraints(), 2)) is not None
    assert fused.build_plant(ArmConstraints(Rotated(), 2)) is None
    assert fused.build(ArmConstraints(Rotated(), 2), parts["chained"]) is None


def test_a_source_edited_while_the_process_runs_keeps_the_key_of_the_loaded_code(tmp_path):
    """The cache key is the digest of a module as the process loaded it: an edit after
    that must not file the loaded (old) code's output under the edited file's key."""
    from nhmf import fused

    src = tmp_path / "mod.py"
    src.write_text("x = 1\n")
    first = fused._digest(str(src))
    src.write_text("x = 2\n")
    assert fused._digest(str(src)) == first
    other = tmp_path / "other.py"
    other.write_text("x = 2\n")
    assert fused._digest(str(other)) != first  # the digest does see the contents
    assert fused._digest.cache_info().currsize >= len(fused._SOURCES) + 2  # read at import
