"""ocp: rest-to-rest torque shaping for flexible arms (companion of ``flexmanip``).

RestToRest              the problem (what: start, goal, time, limits, objective); ``.solve(solver, method=...,
                        correction=...)`` hands it to a method and judges the move on the full model
Collocation, SmoothTrajectory, Method
                        the methods (multiple shooting on an optimiser model, the default; a smooth rigid-arm
                        move refined on the full model) and their interface
Ipopt, Fatrop           the solver and its settings; FullModelCorrection: ``rest_tolerance``, ``max_rounds``
OCPSolution             the one result (``success`` on the full model, ``residual``, ``t``, ``torque``,
                        ``profile``, ``x`` full-model states, ``method``, ``models``)
residual_vibration      a torque profile judged on the full model after the move (open loop, fast accurate integrator)
settle_measure          the one judge of a move: the settle window of any full-model simulation
unshaped_move, shaped_move, shaper
                        the baselines (minimum jerk; ZV/ZVD/EI input shaping)
robust_rest_to_rest, refine
                        one torque for several payloads; terminal correction on the full model
servo, MPC, Controller  closed loop (joint PD servo about a move; model-predictive control, LTV or
                        real-time iteration; the interface both implement, ``ocp.controller``)

Layers, bottom up: the problem and what judges it (``solution``, ``solvers``, ``correction``,
``verification``, ``methods``: the method interface); the methods (``collocation`` over
``transcription``, ``smooth`` over ``refine``); what uses problems (``robust``, ``servo``, ``mpc``).
"""

from .baselines import minimum_jerk, rigid_inverse_dynamics, shaped_move, shaper, unshaped_move, Shaper
from .correction import FullModelCorrection
from .methods import Method
from .problem import RestToRest
from .collocation import Collocation
from .smooth import SmoothTrajectory
from .solvers import Fatrop, Ipopt
from .refine import refine
from .solution import OCPSolution

from .servo import Servo, ServoResidual, servo, servo_gains

from .evaluation import ResidualVibration, residual_vibration, settle_measure
from .robust import robust_rest_to_rest

__all__ = ["RestToRest", "Collocation", "SmoothTrajectory", "OCPSolution", "residual_vibration", "ResidualVibration", "settle_measure", "unshaped_move",
           "shaped_move", "shaper", "Shaper", "minimum_jerk", "rigid_inverse_dynamics", "robust_rest_to_rest", "refine",
           "Method", "Ipopt", "Fatrop", "FullModelCorrection"]
__all__ += ["servo", "servo_gains", "Servo", "ServoResidual"]

from .mpc import MPC, MPCResidual, MPCRun, MPCSettings

__all__ += ["MPC", "MPCSettings", "MPCRun", "MPCResidual"]

from .estimator import EstimatorSettings, PlanKalmanFilter

__all__ += ["EstimatorSettings", "PlanKalmanFilter"]

from .controller import Controller  # the closed-loop interface servo and MPC implement

__all__ += ["Controller"]

from .identification import IdentificationResult, identify  # parameter identification
from .identification.experiment import FisherInformation, fisher_information, multisine
from .identification.modal_fit import FrequencyFit, ModalEstimate, fit_frequencies, free_response_modes

__all__ += ["identify", "IdentificationResult", "fit_frequencies", "FrequencyFit",
            "free_response_modes", "ModalEstimate", "multisine", "fisher_information", "FisherInformation"]
