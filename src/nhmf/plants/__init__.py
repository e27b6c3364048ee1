"""Plants other than nhmf's own constrained simulator.

:class:`MujocoPlant` (needs the ``mujoco`` extra: ``pip install 'nhmf[mujoco]'``) builds
the robot from the same URDF with MuJoCo's own tools and lets the wheels touch the ground
through contacts with friction, so the tyres can slip; :func:`simulate_mujoco` closes
nhmf's loop on it and returns the usual :class:`~nhmf.simulate.Results`.

Importing this package does not import ``mujoco``: that happens when a plant is built.
"""

from __future__ import annotations

from typing import Any

PLANTS = ("nhmf", "mujoco")

__all__ = ["PLANTS", "MujocoPlant", "MujocoSettings", "simulate_mujoco"]


def __getattr__(name: str) -> Any:
    if name in ("MujocoPlant", "MujocoSettings", "simulate_mujoco"):
        from . import mujoco as _mj

        return getattr(_mj, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
