"""Simulator bad input and warnings (the closed loop itself is exercised in test_paper.py)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import skip_unless_compiled
from nhmf import errors, paper
from nhmf.simulate import SimOptions, simulate
from nhmf.trajectory import ChainedTrajectory, ConfigurationTrajectory


@pytest.fixture
def parts():
    return paper.build()


def test_infeasible_desired_trajectory(parts):
    def sideways(t):  # moves along body x: violates (34)
        return np.array([[t, 0.0, 0.0], [1.0, 0, 0], [0, 0, 0], [0, 0, 0]])

    traj = ConfigurationTrajectory(sideways, parts["chained"])
    with pytest.raises(errors.TrajectoryError, match=r"violates .* at t = 0 s"):
        simulate(
            parts["plant"], parts["controller"], traj, q0=[0, 0, 0], options=SimOptions(t_end=0.1)
        )


def test_assumption_a1_warning_names_the_time(parts):
    traj = ChainedTrajectory(
        lambda t: np.array([np.sin(t), 2.0, 0.0]),
        lambda t: np.array([np.cos(t), -np.sin(t), -np.cos(t)]),
        lambda t: np.zeros(2),
        n=3,
        chained=parts["chained"],
    )
    with pytest.warns(errors.AssumptionWarning, match=r"\|u_d1\| .* at t = 1\.57"):
        simulate(
            parts["plant"],
            parts["controller"],
            traj,
            q0=[2, 0, 0],
            options=SimOptions(t_end=2.0, dt=1e-3),
        )


def test_infeasible_initial_velocity(parts):
    with pytest.raises(errors.TrajectoryError):
        simulate(
            parts["plant"],
            parts["controller"],
            parts["trajectory"],
            q0=[3, 0, 0.5],
            qdot0=[1.0, 0.0, 0.0],
            options=SimOptions(t_end=0.1),
        )


@pytest.mark.parametrize("q0", [[np.nan, 0, 0], [0, 0], [0, 0, 0, 0]])
def test_bad_initial_state(parts, q0):
    with pytest.raises(ValueError, match="q0"):
        simulate(
            parts["plant"],
            parts["controller"],
            parts["trajectory"],
            q0=q0,
            options=SimOptions(t_end=0.1),
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"integrator": "euler"}, "integrator must be one of semi-implicit, rk4"),
        ({"actuation": "jets"}, "actuation must be one of generalized, wheels"),
        ({"dt": 0.0}, "dt must be > 0"),
        ({"dt": 1.0, "t_end": 0.5}, "must not exceed"),
        ({"sensor_bandwidth": -1.0}, "sensor_bandwidth"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        SimOptions(**kwargs)


def test_paper_simulate_rejects_bad_choice():
    with pytest.raises(errors.SettingError, match="integrator must be one of"):
        paper.simulate(integrator="leapfrog", t_end=0.1)


def test_plant_with_other_n_is_rejected(parts):
    from nhmf.model import load

    with pytest.raises(errors.SettingError, match="n = 5"):
        simulate(
            load("diffdrive"),
            parts["controller"],
            parts["trajectory"],
            q0=[3, 0, 0.5],
            options=SimOptions(t_end=0.1),
        )


def test_progress_is_reported(parts):
    seen = []
    simulate(
        parts["plant"],
        parts["controller"],
        parts["trajectory"],
        q0=[3, 0, 0.5],
        lambda_d=10.0,
        options=SimOptions(t_end=0.2),
        progress=seen.append,
    )
    assert seen[0] == 0.0 and seen[-1] == 1.0 and len(seen) > 5


def test_lambda_d_of_the_wrong_size(parts):
    with pytest.raises(errors.ShapeError, match="lambda_d"):
        simulate(
            parts["plant"],
            parts["controller"],
            parts["trajectory"],
            q0=[3, 0, 0.5],
            lambda_d=[1.0, 2.0],
            options=SimOptions(t_end=0.1),
        )


def test_torque_limits_must_be_positive(parts):
    with pytest.raises(errors.SettingError, match="torque_limits"):
        simulate(
            parts["plant"],
            parts["controller"],
            parts["trajectory"],
            q0=[3, 0, 0.5],
            options=SimOptions(t_end=0.1, actuation="wheels", torque_limits=(-1.0, -1.0)),
        )


def _run_both(monkeypatch, run):
    import nhmf.simulate as sim

    built = []
    real = sim._fused_plant
    monkeypatch.setattr(sim, "_fused_plant", lambda cons: built.append(real(cons)) or built[-1])
    fast = run()
    assert built and all(b is not None for b in built)  # the fast run used the generated step
    monkeypatch.setattr(sim, "_fused_plant", lambda cons: None)
    ref = run()
    for name in ("q", "qdot", "y", "u", "z", "eta", "tau", "lambda_", "V", "V1", "beta_hat"):
        a, b = getattr(fast, name), getattr(ref, name)
        scale = 1.0 + float(np.abs(b).max(initial=0.0))
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-9 * scale, err_msg=name)


@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
def test_fused_plant_step_is_the_numeric_step(monkeypatch, integrator):
    """The generated plant code (nhmf.fused) reproduces the numeric evaluate()."""
    setup = paper.PaperSetup(plant_m=12.0, plant_I_o=3.0)
    _run_both(monkeypatch, lambda: paper.simulate(t_end=0.5, integrator=integrator, setup=setup))


def test_fused_plant_step_full_wheel_model(monkeypatch):
    """m = 3 constraints (wheel angles as coordinates), generalized forces."""
    from nhmf import run

    def go():
        return run.simulate_urdf_base(
            "offset_drive", "circle", wheel_model="full", actuation="generalized", t_end=0.3
        )

    _run_both(monkeypatch, go)


@pytest.mark.parametrize(
    "options",
    [
        {"actuation": "wheels"},
        {"actuation": "wheels", "torque_limits": (4.0, 4.0)},
        {"actuation": "wheels", "force_feedback": "sensor"},
        {"actuation": "generalized", "force_feedback": "sensor"},
        {"actuation": "wheels", "integrator": "rk4", "torque_limits": (4.0, 4.0)},
    ],
    ids=["wheels", "saturated", "wheels-sensor", "sensor", "saturated-rk4"],
)
def test_fused_plant_step_wheels_saturation_sensor(monkeypatch, options):
    """Wheel torques (clipped or not) and the sensor loop on the generated step are the
    numeric step's; the saturated case does saturate."""
    parts = paper.build(paper.PaperSetup(plant_m=12.0, plant_I_o=3.0))

    def go():
        return simulate(
            parts["plant"],
            parts["controller"],
            parts["trajectory"],
            q0=paper.Q0,
            lambda_d=5.0 if options["actuation"] == "generalized" else 0.0,
            options=SimOptions(t_end=0.4, **options),
        )

    _run_both(monkeypatch, go)
    if "torque_limits" in options:
        assert max(go().meta["saturated_fraction"]) > 0.05  # the clip is exercised


@pytest.mark.parametrize(("wheel_model", "saturate"), [("massless", True), ("full", False)])
def test_fused_plant_step_urdf_wheels(monkeypatch, wheel_model, saturate):
    """A URDF base (offset axle; its torque limits saturate) with wheel actuation.  (The
    full model saturates 85 % of the time at this start: its round-off grows through the
    clip to 1e-3 by 0.3 s, so that case runs unclipped.)"""
    from nhmf import run

    def go():
        return run.simulate_urdf_base(
            "offset_drive", "circle", wheel_model=wheel_model, t_end=0.3, saturate=saturate
        )

    _run_both(monkeypatch, go)


def test_fused_plant_step_long_chain(monkeypatch):
    """m = 4 constraints (the unrolled Cholesky solve of J Jᵀ) with generalized forces."""
    from nhmf import run

    _run_both(monkeypatch, lambda: run.simulate("chain-6", "circle", t_end=0.2))


def test_fused_plant_step_adaptive(monkeypatch):
    from nhmf.controller import Adaptation, RobustMotionForceController

    parts = paper.build(paper.PaperSetup(plant_m=12.0))
    ctrl = RobustMotionForceController(
        parts["model"],
        parts["constraints"],
        parts["chained"],
        parts["controller"].gains,
        basis=paper.paper_basis(parts["model"]),
        adaptation=Adaptation(gamma=2.0),
    )

    def go():
        return simulate(
            parts["plant"],
            ctrl,
            parts["trajectory"],
            q0=paper.Q0,
            lambda_d=10.0,
            options=SimOptions(t_end=0.3),
        )

    _run_both(monkeypatch, go)


def _counting(fn, calls):
    def wrapped(*args, **kw):
        calls.append(1)
        return fn(*args, **kw)

    return wrapped


@pytest.mark.parametrize("compiled_plant", [False, True], ids=["generated", "compiled"])
def test_fused_plant_falls_back_when_its_floats_raise(monkeypatch, compiled_plant):
    """A ZeroDivisionError/OverflowError in the generated plant code means the numeric step.

    ``generated``: the compiled plant is off, so every step runs the generated ``dyn``
    (replaced by one that raises) and then the numeric step.  ``compiled`` (with a C
    compiler): the compiled ``dyn`` rejects every step, the generated one raises, the
    numeric step runs.  The counts show that each replaced function was called.
    """
    import dataclasses

    import nhmf.simulate as sim
    from nhmf.constraints import TrolleyConstraints

    ref = paper.simulate(t_end=0.2)
    real_fused, real_native = sim._fused_plant, sim._native_plant
    dyn_calls, cdyn_calls, Rdot_calls = [], [], []

    def raising(cons):
        def dyn(*args):
            dyn_calls.append(1)
            raise ZeroDivisionError("float division by zero")

        return dataclasses.replace(real_fused(cons), dyn=dyn)

    def rejecting(fplant):
        cp = real_native(fplant)
        if cp is None:
            return None

        def cdyn(*args):
            cdyn_calls.append(1)
            return 1  # "an argument rejected": the generated Python's turn

        cp = copy.copy(cp)
        cp.dyn = cdyn
        return cp

    if compiled_plant and real_native(real_fused(TrolleyConstraints())) is None:
        skip_unless_compiled("no compiled plant here (no C compiler, or NHMF_NATIVE=0)")
    # the per-step path's fallbacks: the compiled loop (which calls none of these) is off
    monkeypatch.setattr("nhmf.accel.closed_loop", lambda *a, **k: None)
    monkeypatch.setattr(sim, "_fused_plant", raising)
    monkeypatch.setattr(sim, "_native_plant", rejecting if compiled_plant else lambda fp: None)
    # the numeric evaluate() asks the constraints for Ṙ at every step; the fused ones do not
    rdot = _counting(TrolleyConstraints.Rdot, Rdot_calls)
    monkeypatch.setattr(TrolleyConstraints, "Rdot", rdot)
    got = paper.simulate(t_end=0.2)
    steps = len(ref.t)
    assert len(dyn_calls) == steps
    assert len(cdyn_calls) == (steps if compiled_plant else 0)
    assert len(Rdot_calls) == steps
    np.testing.assert_allclose(got.q, ref.q, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got.lambda_, ref.lambda_, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got.tau, ref.tau, rtol=1e-10, atol=1e-10)


def test_wheel_torques_square_shortcut_equals_the_least_squares_route(rng):
    """Two wheels, two motion rows: τ = A⁻¹b, as the null-space construction gives."""
    import nhmf.simulate as sim

    for _ in range(50):
        A = rng.normal(size=(2, 2))
        b, SB, target = rng.normal(size=2), rng.normal(size=(1, 2)), rng.normal(size=1)
        np.testing.assert_allclose(
            sim.wheel_torques(A, b, SB, target), np.linalg.solve(A, b), rtol=1e-9, atol=1e-12
        )
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])  # rank 1: the SVD route picks τ in the null space
    tau = sim.wheel_torques(singular, np.array([1.0, 2.0]), np.array([[1.0, -1.0]]), np.zeros(1))
    np.testing.assert_allclose(singular @ tau, [1.0, 2.0], atol=1e-12)
    assert abs(tau[0] - tau[1]) < 1e-12  # ‖SB τ − 0‖ least along the null space


# -------------------------------------------------- every failure is a documented NhmfError
#: (integrator, options): the compiled/generated path and the numeric one (force sensor)
PATHS = [
    ("semi-implicit", {}),
    ("rk4", {}),
    ("semi-implicit", {"force_feedback": "sensor"}),
    ("rk4", {"force_feedback": "sensor"}),
]


class _Spoiled:
    """The paper's circle with one field of the sample replaced at times t in ``when``."""

    def __init__(self, base, field, value, when):
        self.base, self.field, self.value, self.when = base, field, value, when
        self.n = base.n

    def at(self, t):
        import dataclasses

        des = self.base.at(t)
        return dataclasses.replace(des, **{self.field: self.value}) if self.when(t) else des


def _run(parts, traj=None, ctrl=None, **opts):
    return simulate(
        parts["plant"],
        ctrl or parts["controller"],
        traj or parts["trajectory"],
        q0=paper.Q0,
        lambda_d=10.0,
        options=SimOptions(**{"t_end": 0.2, **opts}),
    )


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NumPy on the way to NaN
@pytest.mark.parametrize(("integrator", "extra"), PATHS)
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("ud1", np.zeros(0)),
        ("ud1", None),
        ("ud2", np.ones(1)),
        ("ud2", "x"),
        ("ud1", [np.nan, 1.0]),
    ],
)
@pytest.mark.parametrize("when", ["always", "between-steps"])
def test_a_malformed_trajectory_sample_is_a_trajectory_error(
    parts, integrator, extra, field, value, when
):
    """Raw IndexError/TypeError before; a sample off the check grid (an RK4 half step, or
    a time between the grid's points) too."""
    at = {"always": lambda t: True, "between-steps": lambda t: 0.1 < t < 0.1015 and t != 0.101}[
        when
    ]
    traj = _Spoiled(parts["trajectory"], field, value, at)
    if when == "between-steps" and integrator == "semi-implicit":
        return  # no evaluation between steps
    with pytest.raises(errors.TrajectoryError, match=rf"des\.{field} at t = |needs u_d1"):
        _run(parts, traj, integrator=integrator, **extra)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NumPy on the way to NaN
@pytest.mark.parametrize(("integrator", "extra"), PATHS)
@pytest.mark.parametrize("gains", [{"k0": 1e300}, {"rho": 1e300}, {"k1": 1e200, "k2": 1e200}])
def test_huge_gains_diverge_as_simulation_diverged_error(parts, integrator, extra, gains):
    """A raw OverflowError or NonFiniteError before."""
    from nhmf.controller import Gains, RobustMotionForceController

    ctrl = RobustMotionForceController(
        parts["model"],
        parts["constraints"],
        parts["chained"],
        Gains(**gains),
        basis=paper.paper_basis(parts["model"]),
    )
    with pytest.raises(errors.SimulationDivergedError, match="diverged at t = ") as info:
        _run(parts, ctrl=ctrl, integrator=integrator, **extra)
    assert np.all(np.isfinite(info.value.last_state["q"]))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NumPy on the way to NaN
@pytest.mark.parametrize(("integrator", "extra"), PATHS)
def test_a_diverging_step_is_simulation_diverged_error(parts, integrator, extra):
    """RK4 raised NonFiniteError (a stage state) where the documented error is this one."""
    with pytest.raises(errors.SimulationDivergedError, match="diverged at t = "):
        _run(parts, integrator=integrator, t_end=5.0, dt=0.2, **extra)


def test_the_memory_budget_is_checked_before_the_run(parts, monkeypatch):
    import nhmf.simulate as sim

    monkeypatch.setattr(sim, "_check_trajectory", lambda *a: pytest.fail("ran before the check"))
    with pytest.raises(errors.MemoryBudgetError, match=r"1000000000000 steps .* 4 GB") as info:
        _run(parts, t_end=1e9)
    assert (
        isinstance(info.value, errors.SettingError) and info.value.budget == sim.DEFAULT_MAX_MEMORY
    )
    with pytest.raises(errors.MemoryBudgetError, match="budget of 0.001 GB"):
        _run(parts, t_end=1.0, max_memory=1e6)
    with sim.memory_budget(1e6), pytest.raises(errors.MemoryBudgetError):
        _run(parts, t_end=1.0)
    with pytest.raises(errors.SettingError, match="max_memory must be > 0"):
        SimOptions(max_memory=0)


def test_the_memory_estimate_bounds_what_a_run_records(parts):
    """The estimate is above the measured peak (3.9 kB per sample for the paper)."""
    import tracemalloc

    import nhmf.simulate as sim

    def peak_of_a_run():
        _run(parts, t_end=0.05)  # warm caches
        tracemalloc.start()
        try:
            res = _run(parts, t_end=0.5)
            return res, tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    estimate = sim.check_memory(SimOptions(t_end=0.5), n=3, m=1)
    res, peak_loop = peak_of_a_run()  # the compiled loop, when there is one: less
    assert res.t.size == 501 and peak_loop < estimate
    with pytest.MonkeyPatch.context() as mp:  # the per-step path: the estimate's basis
        mp.setattr("nhmf.accel.closed_loop", lambda *a, **k: None)
        res, peak = peak_of_a_run()
    assert res.t.size == 501 and peak < estimate < 3 * peak


@pytest.mark.parametrize(
    "go",
    [
        lambda run: run.simulate_urdf_base("tiago", "lane-change", t_end=0.3),
        lambda run: run.simulate("tractor-2-trailers", "circle", t_end=0.2),
    ],
    ids=["tiago-lane-change", "tractor-2-trailers"],
)
def test_trajectory_sampled_ahead_is_the_trajectory(monkeypatch, go):
    """The vectorised samples (and the warm-started Ψ⁻¹ of q_d) give the run of at(t)."""
    import nhmf.simulate as sim
    from nhmf import run

    class AtOnly:  # the same trajectory without its vectorised form: at(t) per step
        def __init__(self, traj):
            self.at, self.n = traj.at, traj.n

    fast = go(run)
    real = sim.StepSamples
    monkeypatch.setattr(sim, "StepSamples", lambda traj, **kw: real(AtOnly(traj), **kw))
    ref = go(run)
    assert fast.meta["compiled_loop"] == ref.meta["compiled_loop"]  # the same path
    for name in ("q", "q_d", "y_d", "u_d", "tau", "lambda_", "V"):
        a, b = getattr(fast, name), getattr(ref, name)
        scale = 1.0 + float(np.abs(b).max(initial=0.0))
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-10 * scale, err_msg=name)
