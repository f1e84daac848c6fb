"""flexmanip: flexible-link, flexible-joint robot manipulators built on CasADi.

The model of Nahvi & Ahmadi (planar arm, Euler-Bernoulli finite-element links,
torsionally flexible joints, hubs and a payload with rotary inertia),
generalised to N links.  One CasADi Lagrangian drives simulation, modal
analysis, linearisation and model reduction.  The companion package ``ocp``
(trajectory optimisation and control) is built on this one and is never
imported by it; only the command line (:mod:`flexmanip.cli`) stands on both.
"""

from .errors import FileFormatError, ParamsFileError, ResultFileError
from .params import JointParams, LinkParams, ManipulatorParams, Payload
from .interface import DerivedCache, ManipulatorModel
from .model import FlexibleManipulator
from .equilibrium import EquilibriumResult, static_equilibrium
from .profiles import (Constant, PiecewiseConstant, PiecewiseCubic, PiecewiseLinear, QuinticMove, Sine,
                       SmoothSpinUp, Step, as_profile)
from .results import SimulationResult
from .simulate import equilibrium_state, rest_state, simulate, simulate_motion
from .closed_loop import measurement, simulate_closed_loop
from .sweep import Case, SweepTable, sweep
from .linearize import LinearModel, linearize
from .modal import ModalResult, modal_analysis, natural_frequencies
from .reduction import ReducedManipulator, ReductionRecipe, reduce_model
from .paper import paper_cases, run_paper
from .animation import animate
from .plotting_modes import plot_mode_shapes

__version__ = "0.1.0"

__all__ = [
    "LinkParams",
    "JointParams",
    "Payload",
    "ManipulatorParams",
    "FlexibleManipulator",
    "ManipulatorModel",
    "DerivedCache",
    "static_equilibrium",
    "EquilibriumResult",
    "linearize",
    "LinearModel",
    "natural_frequencies",
    "modal_analysis",
    "ModalResult",
    "reduce_model",
    "ReducedManipulator",
    "ReductionRecipe",
    "plot_mode_shapes",
    "simulate",
    "sweep",
    "SweepTable",
    "Case",
    "simulate_motion",
    "simulate_closed_loop",
    "measurement",
    "rest_state",
    "equilibrium_state",
    "SimulationResult",
    "FileFormatError",
    "ResultFileError",
    "ParamsFileError",
    "Sine",
    "Step",
    "Constant",
    "PiecewiseConstant",
    "PiecewiseLinear",
    "PiecewiseCubic",
    "as_profile",
    "SmoothSpinUp",
    "QuinticMove",
    "paper_cases",
    "run_paper",
    "animate",
]
