"""Shared fixtures: every bundled robot and tiago (non-wheel joints locked); the compiled
paths' gate (skipped without a C compiler, but failed on CI)."""

from __future__ import annotations

import functools
import os

import numpy as np
import pytest

from nhmf import model as nm
from nhmf import robots

#: Every robot the model-layer identities must hold for.
ROBOT_CASES = [*sorted(robots.bundled()), "tiago"]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "compiled_paths: needs nhmf.native's compiled C")
    config.addinivalue_line(
        "markers", "compiled_paths_missing(reason): compiled C missing on CI (the test fails)"
    )


def on_ci() -> bool:
    """True when the environment variable CI is set (CI runs with CI=true), not 0/false/no."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no", "off")


def no_compiled_paths_message(reason: str) -> str:
    """Why a compiled-path test fails on CI instead of skipping (one line)."""
    native = os.environ.get("NHMF_NATIVE")
    hint = (
        f"NHMF_NATIVE={native} turns them off: unset it"
        if native is not None and native.strip().lower() in ("0", "false", "no", "off")
        else "install a C compiler ($CC, the interpreter's CC, cc, gcc or clang)"
    )
    ci = os.environ.get("CI")
    return (
        f"{reason}: CI={ci} is set, so the compiled paths must build and their tests fail "
        f"instead of skipping; {hint}"
    )


def skip_unless_compiled(reason: str) -> None:
    """Inside a test whose compiled path is missing: skip it off CI, fail it on CI."""
    if on_ci():
        pytest.fail(no_compiled_paths_message(reason), pytrace=False)
    pytest.skip(reason)


@pytest.fixture
def _no_compiled_paths(request: pytest.FixtureRequest) -> None:
    """Fails the test (see :func:`compiled_paths`)."""
    skip_unless_compiled(request.node.get_closest_marker("compiled_paths_missing").args[0])


def compiled_paths(available: bool, reason: str) -> pytest.MarkDecorator:
    """The mark of tests that need the compiled paths: nothing when ``available``; else a
    skip with ``reason`` off CI, and on CI (``CI`` set) a failure saying why (a machine
    without a C compiler must not pass CI by skipping ~100 tests silently)."""
    if available:
        return pytest.mark.compiled_paths
    if not on_ci():
        return pytest.mark.skip(reason=reason)
    mark = pytest.mark.compiled_paths_missing(reason)
    return _Both(mark, pytest.mark.usefixtures("_no_compiled_paths"))


class _Both:
    """Two marks applied as one decorator."""

    def __init__(self, *marks: pytest.MarkDecorator) -> None:
        self.marks = marks

    def __call__(self, obj: object) -> object:
        for mark in self.marks:
            obj = mark(obj)
        return obj


@functools.cache
def _load(name: str) -> nm.PlanarBaseModel:
    return nm.load(name, base_only=(name == "tiago"))


@pytest.fixture(params=ROBOT_CASES)
def robot(request: pytest.FixtureRequest) -> nm.PlanarBaseModel:
    """Each robot of ROBOT_CASES, loaded once per session (shared read-only)."""
    return _load(request.param)


@pytest.fixture
def trolley() -> nm.PlanarBaseModel:
    return _load("trolley")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20030201)


def random_state(
    model: nm.PlanarBaseModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A random world-frame (q, q̇), θ and joint angles spanning several turns."""
    q = rng.uniform(-3.0, 3.0, model.n)
    q[2:] = rng.uniform(-7.0, 7.0, model.n - 2)
    return q, rng.normal(size=model.n)


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every file opened with ``os.fdopen`` (how nhmf writes) fails to write: ENOSPC."""
    import errno
    import os

    real = os.fdopen

    class Full:
        def __init__(self, fh: object) -> None:
            self._fh = fh

        def write(self, data: object) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name: str) -> object:
            return getattr(self._fh, name)

        def __enter__(self) -> Full:
            return self

        def __exit__(self, *exc: object) -> None:
            self._fh.close()  # type: ignore[attr-defined]

    monkeypatch.setattr(os, "fdopen", lambda *a, **kw: Full(real(*a, **kw)))


# ------------------------------------------------------------------ URDF variants
def link_xml(name: str, mass: float = 1.0, shape: str = "") -> str:
    """A ``<link>`` with a diagonal inertia and an optional collision shape (XML text)."""
    body = (
        f"<inertial><mass value='{mass}'/><inertia ixx='0.01' iyy='0.01' izz='0.01' "
        "ixy='0' ixz='0' iyz='0'/></inertial>"
    )
    return f"<link name='{name}'>{body}{shape}</link>"


def tyre(radius: float = 0.1, rpy: str = "1.5707963267948966 0 0") -> str:
    """A collision cylinder whose axis is the link's y axis (rotated from z)."""
    return (
        f"<collision><origin rpy='{rpy}'/><geometry><cylinder radius='{radius}' "
        "length='0.04'/></geometry></collision>"
    )


def joint_xml(
    name: str,
    parent: str,
    child: str,
    *,
    kind: str = "continuous",
    xyz: str = "0 0 0",
    rpy: str = "0 0 0",
    axis: str = "0 1 0",
    extra: str = "",
) -> str:
    return (
        f"<joint name='{name}' type='{kind}'><parent link='{parent}'/><child link='{child}'/>"
        f"<origin xyz='{xyz}' rpy='{rpy}'/><axis xyz='{axis}'/>{extra}</joint>"
    )


def write_urdf(tmp_path, body: str, name: str = "r.urdf"):
    """Write ``<robot name='r'>body</robot>`` and return its path."""
    p = tmp_path / name
    p.write_text(f"<robot name='r'>{body}</robot>")
    return p


def drive_xml(
    track: float = 0.4,
    radius: float = 0.1,
    *,
    effort: str = "<limit effort='5' velocity='10'/>",
    caster: str = "caster_joint",
) -> str:
    """A two-wheel differential drive (x forward) with a passive rear caster wheel."""
    h = track / 2
    return (
        link_xml("base", 5.0)
        + link_xml("wl", 0.5, tyre(radius))
        + link_xml("wr", 0.5, tyre(radius))
        + link_xml("cw", 0.1, tyre(radius / 2))
        + joint_xml("left_wheel", "base", "wl", xyz=f"0 {h} 0", extra=effort)
        + joint_xml("right_wheel", "base", "wr", xyz=f"0 {-h} 0", extra=effort)
        + joint_xml(caster, "base", "cw", xyz=f"-0.3 0 {-radius / 2}")
    )


def check_V_jumps(r, setup, *, strict_jump: bool = False) -> int:
    """Each chart switch of the run ``r`` (of ``setup``, a URDF robot's setup on a switched
    path): V_after is V of the same state in the new chart, V_before in the old (one step
    later: 2 %), and in the quadratic regime V_after ≤ 1.2·c·V_before with c the chart
    change's local constant (nhmf.switching.jump_constant); ``strict_jump``: every switch
    raises V (a jump, not round-off).  Returns how many switches were in that regime."""
    from nhmf import switching

    traj, ctrl, model = setup.trajectory, setup.controller, setup.model
    sw = r.meta["chart_switches"]
    alphas = [traj.plan(1e-3)[0][1]] + [s["alpha"] for s in sw]
    checked = 0
    for i, s in enumerate(sw):
        k = round(s["t"] / 1e-3)
        state = (r.q[k], r.qdot[k], float(r.eta[k]))
        v_new = switching.lyapunov(ctrl, model, traj, s["alpha"], s["t"], *state)
        v_old = switching.lyapunov(ctrl, model, traj, alphas[i], s["t"], *state)
        assert v_new == pytest.approx(s["V_after"], rel=1e-6)
        assert v_old == pytest.approx(s["V_before"], rel=0.02)
        if strict_jump:
            assert s["V_after"] > s["V_before"]
        c = switching.jump_constant(ctrl, model, traj, alphas[i], s["alpha"], s["t"])
        assert 1.0 < c < 1e4
        if s["V_before"] < 1e-5:
            assert s["V_after"] <= 1.2 * c * s["V_before"]
            checked += 1
    return checked
