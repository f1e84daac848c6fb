"""ocp: rest-to-rest torque shaping for flexible arms (companion of ``flexmanip``).

Public names
------------
RestToRest            the rest-to-rest problem (what: start, goal, time, limits, objective);
                      ``.solve(solver, method=..., correction=...)`` hands it to a method
Collocation           the default method: multiple shooting with Gauss-Legendre collocation on a flexible
                      optimiser model, corrected on the full model by re-solving
SmoothTrajectory      the other method: a smooth rigid-arm trajectory, refined on the full model
Method                the interface of methods (a new method implements ``solve``)
Ipopt, Fatrop         the solver choice and its settings (``solve("ipopt")``: the defaults;
                      ``solve(ocp.Ipopt(max_iter=...))``)
FullModelCorrection   the full-model stage every solve ends with: ``rest_tolerance``, ``max_rounds``
OCPSolution           the one result type (``success`` on the full model, ``residual``, ``optimizer_success``,
                      ``t``, ``torque``, ``torque_rate``, ``profile``, ``x`` full-model states, ``x_models``)
residual_vibration    evaluate a torque profile on the full model after the move
unshaped_move         minimum-jerk move by rigid-model inverse dynamics
shaped_move           the same move input-shaped (ZV, ZVD, EI) for the first flexible mode
shaper                the Singer & Seering impulse sequences
robust_rest_to_rest   one torque profile for several payload masses
refine                correct a solution's torque on the full model (terminal Gauss-Newton shooting)
servo, servo_gains    joint PD servo about a move's reference with its torque as feed-forward (closed loop)
Servo, ServoResidual  the servo and its measured residual
MPC, MPCSettings      model-predictive control about a move (LTV or real-time iteration; ``ocp.mpc_qp``, ``ocp.rti``)
Controller            the closed-loop interface (``simulate``, ``residual``); ``ocp.controller`` has the shared helpers
ClosedLoopResidual    the one closed-loop residual type (``ServoResidual``, ``MPCResidual``)

Modules: ``ocp.optimizer_model`` (the default optimiser model and grid), ``ocp.verification``
(the full-model check behind ``success``), ``ocp.correction``, ``ocp.methods``, ``ocp.collocation``,
``ocp.solvers``, ``ocp.transcription``, ``ocp.plotting``.  Layers, bottom up: the problem and
what it is judged by (``solution``, ``solvers``, ``correction``, ``verification``, ``methods``: the
method interface), then the methods (``collocation`` over ``transcription``; ``smooth`` over
``refine``), then what uses problems (``robust``, ``mpc``, ``servo``).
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

from .evaluation import ResidualVibration, residual_vibration
from .robust import robust_rest_to_rest

__all__ = ["RestToRest", "Collocation", "SmoothTrajectory", "OCPSolution", "residual_vibration", "ResidualVibration", "unshaped_move",
           "shaped_move", "shaper", "Shaper", "minimum_jerk", "rigid_inverse_dynamics", "robust_rest_to_rest", "refine",
           "Method", "Ipopt", "Fatrop", "FullModelCorrection"]
__all__ += ["servo", "servo_gains", "Servo", "ServoResidual"]

from .mpc import MPC, MPCResidual, MPCRun, MPCSettings

__all__ += ["MPC", "MPCSettings", "MPCRun", "MPCResidual"]

from .estimator import EstimatorSettings, PlanKalmanFilter

__all__ += ["EstimatorSettings", "PlanKalmanFilter"]

from .controller import ClosedLoopResidual, Controller  # the closed-loop interface servo and MPC implement

__all__ += ["Controller", "ClosedLoopResidual"]
