"""The MuJoCo plant's settings (:class:`MujocoSettings`), their names on each surface,
and the control period's substeps."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from ... import _checks
from ...errors import MissingExtraError, SettingError

#: MuJoCo's solvers, integrators and friction cones, by the names its XML uses
SOLVERS = ("Newton", "CG", "PGS")
INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")
CONES = ("elliptic", "pyramidal")
BASES = ("auto", "free", "upright")
WHEEL_CONTACTS = ("point", "urdf")
#: what a free arm joint's URDF ``<dynamics damping friction>`` becomes in MuJoCo
ARM_DYNAMICS = ("urdf", "none")


#: the soft-constraint parameters of a wheel joint's ``frictionloss`` (the URDF's
#: ``<dynamics friction>``): MuJoCo's defaults (solref 0.02 s, solimp 0.9–0.95) let the
#: constraint act as a weak damper scaled by the joint's own inertia, so a light wheel
#: (Stretch's: 5.1e-5 kg m², damping 21.75 N m s/rad) at 5 rad/s feels 0.28 N m of its
#: 10.48 N m; with a time constant of two steps and solimp 0.99–0.999 it feels 10.48 N m
#: once it slides (checked on a single hinge, and the default kept where f = 0)
def frictionloss_solref(timestep: float) -> tuple[float, float]:
    """(time constant [s], damping ratio) of a wheel's frictionloss for a MuJoCo step."""
    return (2.0 * timestep, 1.0)


FRICTIONLOSS_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
#: the friction coefficients a plant accepts (μ of rubber on concrete is about 1)
FRICTION_RANGE = (1e-3, 10.0)
#: the MuJoCo timesteps a plant accepts [s]
TIMESTEP_RANGE = (1e-5, 1e-2)
#: mesh formats MuJoCo decodes itself; others (Collada) are converted with trimesh
MESH_FORMATS = (".stl", ".obj", ".msh")
#: mass [kg] and inertia [kg m²] given to a wheel link that has none (the trolley's
#: wheels are massless fixed links in nhmf's model; MuJoCo's need a body to spin)
WHEEL_MASS = 1e-3


#: the settings' names where they are read: (command line, Python)
_WORDS = {
    "friction": ("--friction", "friction"),
    "timestep": ("--mj-timestep", "timestep"),
    "solver": ("--mj-solver", "solver"),
    "integrator": ("--mj-integrator", "integrator"),
    "cone": ("--mj-cone", "cone"),
    "solref": ("--mj-solref", "solref"),
    "solimp": ("--mj-solimp", "solimp"),
    "base": ("--mj-base", "base"),
    "settle": ("--mj-settle", "settle"),
    "wheel_contact": ("--wheel-contact", "wheel_contact"),
    "arm_dynamics": ("--mj-arm-dynamics", "arm_dynamics"),
}


def word(name: str) -> str:
    """Setting ``name`` as the reader knows it: its option on the command line, its
    keyword in Python (see :data:`nhmf.errors.SURFACE`)."""
    from ...errors import SURFACE

    cli, python = _WORDS[name]
    return cli if SURFACE.get() == "cli" else python


def _import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:
        raise MissingExtraError("mujoco", "mujoco") from exc
    return mujoco


@dataclass(frozen=True)
class MujocoSettings:
    """What a user varies on the MuJoCo plant (keyword-only, validated).

    ``friction``: μ of the wheel–ground contacts (sliding; no torsional or rolling
    friction); ``timestep`` [s]: MuJoCo's step (the control period must be a whole
    number of them); ``solver``, ``integrator``, ``cone``: MuJoCo's options of those
    names; ``solref`` (time constant [s], damping ratio) and ``solimp`` (d₀, d_width,
    width [m], midpoint, power): the contacts' softness, MuJoCo's defaults; ``base``:
    ``free`` (a free joint), ``upright`` (x, y, z and yaw only) or ``auto`` (free when
    something besides the driven wheels touches the ground, else upright);
    ``settle``: seconds the robot rests on the ground before the run (its sinking into
    the soft contacts is then not part of the run); ``wheel_contact``: ``point`` (each
    driven wheel touches the ground through a sphere of its radius at its centre: one
    contact point, the thin rolling disc nhmf's model assumes) or ``urdf`` (the wheel
    links' own collision shapes, e.g. a cylinder: MuJoCo touches it at the ends of its
    contact line, which scrub when the base turns — a yaw torque nhmf's model has not);
    ``arm_dynamics``: ``urdf`` (a free arm joint keeps the damping and dry friction
    MuJoCo imports from its ``<dynamics>``, as the wheels do) or ``none`` (left out: the
    arm's joints as nhmf's model has them, without friction; a what-if that shows what
    the URDF's arm friction costs the law, which does not model it).
    """

    friction: float = 1.0
    timestep: float = 1e-3
    solver: str = "Newton"
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    base: str = "auto"
    settle: float = 0.3
    wheel_contact: str = "point"
    arm_dynamics: str = "urdf"

    def __post_init__(self) -> None:
        mu = _checks.positive(self.friction, word("friction"))
        lo, hi = FRICTION_RANGE
        if not lo <= mu <= hi:
            raise SettingError(
                f"{word('friction')} must be in [{lo:g}, {hi:g}], got {self.friction!r}"
            )
        object.__setattr__(self, "friction", mu)
        h = _checks.positive(self.timestep, word("timestep"))
        lo, hi = TIMESTEP_RANGE
        if not lo <= h <= hi:
            raise SettingError(
                f"{word('timestep')} (MuJoCo's step) must be in [{lo:g}, {hi:g}] s, "
                f"got {self.timestep!r}"
            )
        object.__setattr__(self, "timestep", h)
        for name, valid in (
            ("solver", SOLVERS),
            ("integrator", INTEGRATORS),
            ("cone", CONES),
            ("base", BASES),
            ("wheel_contact", WHEEL_CONTACTS),
            ("arm_dynamics", ARM_DYNAMICS),
        ):
            value = getattr(self, name)
            if value not in valid:
                raise SettingError(f"{word(name)} must be one of {', '.join(valid)}; got {value!r}")
        ref = _checks.vector(self.solref, 2, word("solref"))
        if ref[0] <= 0 or ref[1] <= 0:
            raise SettingError(
                f"{word('solref')} = (time constant, damping ratio) must both be > 0, "
                f"got {ref.tolist()}"
            )
        if ref[0] < 2 * h:
            raise SettingError(
                f"{word('solref')} time constant {ref[0]:g} s must be at least 2 x "
                f"{word('timestep')} = {2 * h:g} s (MuJoCo's contacts are unstable below)"
            )
        object.__setattr__(self, "solref", (float(ref[0]), float(ref[1])))
        imp = _checks.vector(self.solimp, 5, word("solimp"))
        d0, dw, width, mid, power = imp.tolist()
        if not (0 < d0 < 1 and 0 < dw < 1 and width > 0 and 0 < mid < 1 and power >= 1):
            raise SettingError(
                f"{word('solimp')} = (d0, d_width, width, midpoint, power) needs 0 < d0, "
                f"d_width < 1, width > 0, 0 < midpoint < 1, power >= 1; got {imp.tolist()}"
            )
        object.__setattr__(self, "solimp", tuple(imp.tolist()))
        object.__setattr__(
            self, "settle", _checks.positive(self.settle, word("settle"), allow_zero=True)
        )

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON-ready values (written into a run's ``meta``)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def substeps(dt: float, settings: MujocoSettings) -> int:
    """MuJoCo steps per control period ``dt``, or a :class:`SettingError` unless dt is a
    whole number (≥ 1) of ``settings.timestep``."""
    dt = _checks.positive(dt, "dt")
    h = settings.timestep
    sub = round(dt / h)
    if sub < 1 or abs(sub * h - dt) > 1e-9 * dt:
        raise SettingError(
            f"the control period dt = {dt:g} s must be a whole number of MuJoCo timesteps "
            f"({word('timestep')} = {h:g} s)"
        )
    return sub
