r"""nhmf's law on MuJoCo's contact physics: tyres that can slip.

:class:`MujocoPlant` builds the robot from the same URDF with MuJoCo's own tools
(:class:`mujoco.MjSpec`): the URDF is read with ``<compiler discardvisual="true"
fusestatic="false" strippath="false"/>`` (its meshes resolved by the same rules as nhmf's
model, :meth:`nhmf.urdf.UrdfDescription.with_resolved_meshes`; Collada collision meshes,
which MuJoCo cannot decode, converted to STL with trimesh), then

- every moving joint except the driven wheels (and a robot's free arm joints,
  :mod:`nhmf.arm`) is removed and its child fixed at the value nhmf locks it at
  (``PlanarBaseModel.locked``), so the bodies are those of nhmf's model;
- the root link gets a free joint (``base="free"``), or, for a base with nothing but its
  two wheels on the ground (the paper's trolley), slide x, y, z and a hinge about z
  (``base="upright"``: roll and pitch held, as in the paper's planar model);
- a ground plane is added; the driven wheels touch it with Coulomb friction μ
  (``condim=3``, elliptic cone by default), every other shape that touches it (casters,
  a caster ball) without friction (``condim=1``) — nhmf's model ignores the passive
  wheels' forces and keeps their inertia, and so does this plant; shapes that do not
  touch the ground do not collide at all;
- one motor per driven wheel joint, without MuJoCo's own force limit: the torques are
  saturated at ``<limit effort>`` by the loop, as on nhmf's plant; then one motor per arm
  joint, its force limited at ``<limit effort>`` (the loop clips τ's arm entries there
  too), the arm's joint limits not enforced (as on nhmf's plant), its URDF
  ``<dynamics>`` kept or dropped (``MujocoSettings.arm_dynamics``).

:func:`simulate_mujoco` closes nhmf's loop on it.  At the control rate (``dt``) it reads
q = (x, y, θ of the root frame[, wheel angles][, arm joints]) and q̇ from MuJoCo, ticks the controller,
maps the motion force to wheel torques exactly as :func:`nhmf.simulate.simulate` does
(Rᵀ B τ = Rᵀ F), clips them, and steps MuJoCo ``dt / timestep`` times.  λ is *measured*:
the contact forces of the ground on the driven wheels, summed and projected on the
constraint directions — the lateral axis l (J's no-slip row) and, for the full wheel
model, each wheel's forward axis (its rolling row).  Beside it, ``meta["mujoco"]`` holds
the settings, the lateral slip velocity J_lat q̇ at the reference point Q, each wheel's
longitudinal slip f·ṗ_c − σ r φ̇ and the total normal force; :func:`comparison` and
:func:`overlay_figure` set a run beside the same scenario on nhmf's plant (path, λ, slip).
Where the law has its compiled tick (with an arm: and no joint-friction columns), the
loop runs in C and calls MuJoCo's ``mj_step`` itself (:mod:`.compiled`; Python only
between blocks of steps), with the results of the loop in Python to round-off (a run
with an arm says which loop ran in ``meta["arm"]["loop"]``); without MuJoCo's headers or
entry points it runs in Python (one :class:`~nhmf.errors.PerformanceWarning`).

The package: :mod:`.settings` (what a user varies), :mod:`.build` (the MjSpec from the
URDF, the plant's state, steps and contact forces), :mod:`.loop` (the closed loop, by
name, in sweeps), :mod:`.compiled` (the loop in C, MuJoCo's ``mj_step`` called from it),
:mod:`.compare` (the two plants side by side).
"""

from __future__ import annotations

from .build import (
    TROLLEY_WHEELS,
    Measurement,
    MujocoPlant,
    PlantLayout,
    _mujoco_urdf,
    _repair_inertia,
    plant_for_base,
    plant_for_trolley,
)
from .compare import comparison, format_comparison, overlay_figure
from .loop import close_loop, series, simulate_mujoco, sweep_run
from .settings import (
    ARM_DYNAMICS,
    BASES,
    CONES,
    FRICTION_RANGE,
    FRICTIONLOSS_SOLIMP,
    INTEGRATORS,
    MESH_FORMATS,
    SOLVERS,
    TIMESTEP_RANGE,
    WHEEL_CONTACTS,
    WHEEL_MASS,
    MujocoSettings,
    _import_mujoco,
    frictionloss_solref,
    substeps,
    word,
)

__all__ = [
    "ARM_DYNAMICS",
    "BASES",
    "CONES",
    "FRICTIONLOSS_SOLIMP",
    "FRICTION_RANGE",
    "INTEGRATORS",
    "MESH_FORMATS",
    "SOLVERS",
    "TIMESTEP_RANGE",
    "TROLLEY_WHEELS",
    "WHEEL_CONTACTS",
    "WHEEL_MASS",
    "Measurement",
    "MujocoPlant",
    "MujocoSettings",
    "PlantLayout",
    "_import_mujoco",
    "_mujoco_urdf",
    "_repair_inertia",
    "close_loop",
    "comparison",
    "format_comparison",
    "frictionloss_solref",
    "overlay_figure",
    "plant_for_base",
    "plant_for_trolley",
    "series",
    "simulate_mujoco",
    "substeps",
    "sweep_run",
    "word",
]
