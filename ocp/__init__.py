"""ocp: rest-to-rest torque shaping for flexible arms (companion of ``flexmanip``).

Public names
------------
RestToRest            the rest-to-rest problem (what: start, goal, time, limits, objective);
                      ``.solve(solver, method=..., correction=...)`` hands it to a method
Collocation           the default method: multiple shooting with Gauss-Legendre collocation on a flexible
                      optimiser model, corrected on the full model by re-solving
SmoothTrajectory      the other method: a smooth rigid-arm trajectory, refined on the full model
Method                the base class of methods (a new method implements ``solve``)
Ipopt, Fatrop         the solver choice and its settings (``solve("ipopt")`` is ``solve(ocp.Ipopt())``)
FullModelCorrection   the full-model stage every solve ends with: ``rest_tolerance``, ``max_rounds``
OCPSolution           the one result type (``success`` on the full model, ``residual``, ``optimizer_success``,
                      ``t``, ``torque``, ``torque_rate``, ``profile``, ``x`` full-model states, ``x_models``)
residual_vibration    evaluate a torque profile on the full model after the move
unshaped_move         minimum-jerk move by rigid-model inverse dynamics
shaped_move           the same move input-shaped (ZV, ZVD, EI) for the first flexible mode
shaper                the Singer & Seering impulse sequences
robust_rest_to_rest   one torque profile for several payload masses
refine                correct a solution's torque on the full model (terminal Gauss-Newton shooting)
SmoothRestToRest      deprecated: ``RestToRest(...).solve(method=SmoothTrajectory(...))``
servo, servo_gains    joint PD servo about a move's reference with its torque as feed-forward (closed loop)
Servo, ServoResidual  the servo and its measured residual

Modules: ``ocp.optimizer_model`` (the default optimiser model and grid), ``ocp.verification``
(the full-model check behind ``success``), ``ocp.correction``, ``ocp.methods``, ``ocp.collocation``,
``ocp.solvers``, ``ocp.transcription``, ``ocp.plotting``.
"""

from .baselines import minimum_jerk, rigid_inverse_dynamics, shaped_move, shaper, unshaped_move, Shaper
from .correction import FullModelCorrection
from .methods import Collocation, Method, SmoothTrajectory
from .problem import RestToRest
from .solvers import Fatrop, Ipopt
from .refine import refine
from .smooth import SmoothRestToRest
from .solution import OCPSolution

from .servo import Servo, ServoResidual, servo, servo_gains  # closed loop (issue 14)

from .evaluation import ResidualVibration, residual_vibration
from .robust import robust_rest_to_rest

__all__ = ["RestToRest", "Collocation", "SmoothTrajectory", "OCPSolution", "residual_vibration", "ResidualVibration", "unshaped_move",
           "shaped_move", "shaper", "Shaper", "minimum_jerk", "rigid_inverse_dynamics", "robust_rest_to_rest", "refine",
           "SmoothRestToRest", "Method", "Ipopt", "Fatrop", "FullModelCorrection"]
__all__ += ["servo", "servo_gains", "Servo", "ServoResidual"]  # closed loop (issue 14)

from .mpc import MPC, MPCResidual, MPCRun, MPCSettings  # closed loop (issue 14)

__all__ += ["MPC", "MPCSettings", "MPCRun", "MPCResidual"]

from .estimator import EstimatorSettings, PlanKalmanFilter  # the MPC's state estimator (issue 14)

__all__ += ["EstimatorSettings", "PlanKalmanFilter"]

from .identification import IdentificationResult, identify  # parameter identification
from .identification.experiment import FisherInformation, fisher_information, multisine
from .identification.modal_fit import FrequencyFit, ModalEstimate, fit_frequencies, free_response_modes

__all__ += ["identify", "IdentificationResult", "fit_frequencies", "FrequencyFit",
            "free_response_modes", "ModalEstimate", "multisine", "fisher_information", "FisherInformation"]
