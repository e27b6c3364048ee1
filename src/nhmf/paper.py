"""The experiment of Sec. IV: the trolley on a circle, λ_d = 10 (Figs. 3–5).

``simulate()`` runs it with the paper's values (Gains defaults, q(0) = [3, 0, 0.5],
q̇(0) = 0, η(0) = 0, 20 s, 1 kHz) and returns :class:`nhmf.simulate.Results`; the CLI
``nhmf paper``, the tests and the benchmarks all call it.

The controller's regressor is the model layer's Φ restricted to the paper's parameters
β = [m, I_o] (β_full = P β with P selecting the base mass and I_zz: a documented
re-parameterisation, see ``tests/test_model.py``), so ρ = 1 bounds ‖[m, I_o]‖ as in the
paper.  The plant may use other (m, I_o): the uncertainty the paper is about.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _checks, report
from .baselines import controller_kind_of, controller_label, make_controller
from .chained import TrolleyChainedForm
from .constraints import TrolleyConstraints
from .controller import Gains, resolve_gains
from .model import PlanarBaseModel, load
from .results import Results, coordinate_units
from .simulate import SimOptions
from .simulate import simulate as run_loop
from .trajectory import trolley_circle

#: indices of m and I_zz of the base body in β
PAPER_PARAMETERS = (0, 9)
#: q(0), q̇(0) of Sec. IV (q(0) = q_d(0) + OFFSET, q_d(0) = (2, 0, 0))
Q0 = (3.0, 0.0, 0.5)
OFFSET = (1.0, 0.0, 0.5)
QDOT0 = (0.0, 0.0, 0.0)
LAMBDA_D = 10.0


@dataclass(frozen=True)
class PaperSetup:
    """Physical values of Sec. IV; ``plant_m``/``plant_I_o`` override the true plant."""

    L: float = 1.0
    P: float = 1.0
    plant_m: float | None = None
    plant_I_o: float | None = None

    def __post_init__(self) -> None:
        _checks.positive(self.L, "L")
        _checks.positive(self.P, "P")
        for name in ("plant_m", "plant_I_o"):
            if getattr(self, name) is not None:
                _checks.positive(getattr(self, name), name)


def paper_basis(model: PlanarBaseModel) -> np.ndarray:
    """P with β_full = P [m, I_o]: the columns of the base mass and I_zz."""
    P = np.zeros((model.beta.size, 2))
    P[PAPER_PARAMETERS[0], 0] = 1.0
    P[PAPER_PARAMETERS[1], 1] = 1.0
    return P


def plant_model(model: PlanarBaseModel, *, m: float | None, I_o: float | None) -> PlanarBaseModel:
    """The trolley with mass ``m`` [kg] and inertia ``I_o`` [kg m²] about Q (None: keep)."""
    beta = model.beta.copy()
    if m is not None:
        beta[PAPER_PARAMETERS[0]] = _checks.positive(m, "m")
    if I_o is not None:
        beta[PAPER_PARAMETERS[1]] = _checks.positive(I_o, "I_o")
    return model.with_parameters(beta)


def build(
    setup: PaperSetup | None = None,
    *,
    gains: Gains | Mapping[str, Any] | None = None,
    controller: str = "robust",
) -> dict[str, Any]:
    """Model, plant, constraints, chained form, controller and trajectory of Sec. IV
    (``gains``: None the paper's, a mapping changes only the gains it names;
    ``controller``: robust, adaptive, computed-torque or pd,
    :func:`nhmf.baselines.make_controller`, the nominal β of the others the trolley's
    [m, I_o])."""
    setup = setup or PaperSetup()
    model = load("trolley")
    cons = TrolleyConstraints(L=setup.L, P=setup.P)
    chained = TrolleyChainedForm()
    ctrl = make_controller(
        controller, model, cons, chained, resolve_gains(Gains(), gains), basis=paper_basis(model)
    )
    plant = plant_model(model, m=setup.plant_m, I_o=setup.plant_I_o)
    return {
        "model": model,
        "plant": plant,
        "constraints": cons,
        "chained": chained,
        "controller": ctrl,
        "trajectory": trolley_circle(chained),
    }


def simulate(
    *,
    actuation: str = "generalized",
    integrator: str = "semi-implicit",
    dt: float = 1e-3,
    t_end: float = 20.0,
    force_feedback: str = "exact",
    sensor_bandwidth: float = 100.0,
    setup: PaperSetup | None = None,
    gains: Gains | Mapping[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
    offset: Any = None,
    controller: str = "robust",
    on_failure: str = "raise",
) -> Results:
    """Run Sec. IV and return the results (see the module docstring): from q(0) =
    q_d(0) + ``offset`` (x [m], y [m], θ [rad]; None: :data:`OFFSET`, the paper's q(0) =
    :data:`Q0`), with ``gains`` (a mapping changes only the gains it names) and
    ``controller`` (:func:`build`); ``on_failure`` as :class:`nhmf.simulate.SimOptions`."""
    parts = build(setup, gains=gains, controller=controller)
    q0: Any = Q0
    if offset is not None:
        q0 = parts["trajectory"].at(0.0).q + _checks.vector(offset, 3, "offset (x, y, theta)")
        parts["chained"].check_chart(q0, t=0.0)
    opts = SimOptions(
        t_end=t_end,
        dt=dt,
        integrator=integrator,
        actuation=actuation,
        force_feedback=force_feedback,
        sensor_bandwidth=sensor_bandwidth,
        on_failure=on_failure,
    )
    plant = parts["plant"]
    meta = {
        "robot": "trolley",
        "controller": controller_label(parts["controller"], "n = 3"),
        "controller_kind": controller_kind_of(parts["controller"]),
        "trajectory": "circle q_d = [2 cos t, 2 sin t, t]",
        "plant_parameters": {"m": float(plant.beta[0]), "I_o": float(plant.beta[9])},
        "coordinates": list(plant.coordinate_names),
        "coordinate_units": coordinate_units(plant),
    }
    return run_loop(
        plant,
        parts["controller"],
        parts["trajectory"],
        q0=q0,
        qdot0=QDOT0,
        lambda_d=LAMBDA_D,
        options=opts,
        progress=progress,
        meta=meta,
    )


REPORT_TIMES = (1.0, 2.0, 5.0, 10.0, 20.0)


def summary(results: Results) -> dict[str, Any]:
    """Errors at REPORT_TIMES, the λ settle value and what the actuation reaches."""
    return report.summary(results, REPORT_TIMES)


def format_summary(results: Results) -> str:
    """The short text table that ``nhmf paper`` prints."""
    return report.format_summary(results, "Sec. IV: trolley on the circle")
