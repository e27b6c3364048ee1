"""nhmf: robust motion/force tracking control of nonholonomic mechanical systems.

An implementation of Oya, Su & Katoh, "Robust Adaptive Motion/Force Tracking Control of
Uncertain Nonholonomic Mechanical Systems", IEEE T-RA 19(1), 2003, on Pinocchio models of
URDF mobile bases.  Submodules are imported on demand so ``import nhmf`` stays light:

- :mod:`nhmf.model` — D, C, G, Φ, β of a URDF on a planar base (eqs. (1), (3));
- :mod:`nhmf.constraints` — J, R, B (eqs. (2), (4));
- :mod:`nhmf.chained` — the chained form Ψ, Ω₁ (eq. (9));
- :mod:`nhmf.controller` — the robust motion/force law (eqs. (14)–(19));
- :mod:`nhmf.simulate` — the constrained closed loop;
- :mod:`nhmf.paper` — the Sec. IV experiment.
"""

__version__ = "0.2.0"
