"""flexmanip: flexible-link, flexible-joint robot manipulators built on CasADi.

The model of Nahvi & Ahmadi (planar arm, Euler–Bernoulli finite-element links,
torsionally flexible joints, hubs and a payload with rotary inertia),
generalised to N links.  One CasADi Lagrangian drives simulation, modal
analysis and trajectory optimisation (the companion ``ocp`` package).
"""

from .params import JointParams, LinkParams, ManipulatorParams, Payload
from .model import FlexibleManipulator
from .equilibrium import EquilibriumResult, static_equilibrium

__version__ = "0.1.0"

__all__ = [
    "LinkParams",
    "JointParams",
    "Payload",
    "ManipulatorParams",
    "FlexibleManipulator",
    "static_equilibrium",
    "EquilibriumResult",
]
