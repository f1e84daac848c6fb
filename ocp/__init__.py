"""ocp: rest-to-rest torque shaping for flexible arms (companion of ``flexmanip``).

Public names
------------
RestToRest            the rest-to-rest problem (``.solve(solver="ipopt"|"fatrop", method=...)``): optimised on a
                      flexible optimiser model, checked and corrected on the full model
Collocation           its default method: multiple shooting with Gauss-Legendre collocation on an optimiser model
SmoothTrajectory      the other method: a smooth rigid-arm trajectory, refined on the full model
OCPSolution           its result (``success`` on the full model, ``residual``, ``optimizer_success``, ``t``,
                      ``torque``, ``torque_rate``, ``profile``, ``iterations``, ``wall_time``)
residual_vibration    evaluate a torque profile on the full model after the move
unshaped_move         minimum-jerk move by rigid-model inverse dynamics
shaped_move           the same move input-shaped (ZV, ZVD, EI) for the first flexible mode
shaper                the Singer & Seering impulse sequences
robust_rest_to_rest   one torque profile for several payload masses
refine                correct a solution's torque on the full model (terminal Gauss-Newton shooting)
SmoothRestToRest      smooth (torque-limited minimum-derivative) rest-to-rest move, little sensitive to the payload
servo, servo_gains    joint PD servo about a move's reference with its torque as feed-forward (closed loop)
Servo, ServoResidual  the servo and its measured residual

Modules: ``ocp.optimizer_model`` (the default optimiser model and grid), ``ocp.verification``
(the full-model check behind ``success``), ``ocp.methods``, ``ocp.transcription``, ``ocp.plotting``.
"""

from .baselines import minimum_jerk, rigid_inverse_dynamics, shaped_move, shaper, unshaped_move, Shaper
from .methods import Collocation, SmoothTrajectory
from .problem import RestToRest
from .refine import refine
from .smooth import SmoothRestToRest
from .solution import OCPSolution

from .servo import Servo, ServoResidual, servo, servo_gains  # closed loop (issue 14)

from .evaluation import ResidualVibration, residual_vibration
from .robust import robust_rest_to_rest

__all__ = ["RestToRest", "Collocation", "SmoothTrajectory", "OCPSolution", "residual_vibration", "ResidualVibration", "unshaped_move",
           "shaped_move", "shaper", "Shaper", "minimum_jerk", "rigid_inverse_dynamics", "robust_rest_to_rest", "refine",
           "SmoothRestToRest"]
__all__ += ["servo", "servo_gains", "Servo", "ServoResidual"]  # closed loop (issue 14)

from .mpc import MPC, MPCResidual, MPCRun, MPCSettings  # closed loop (issue 14)

__all__ += ["MPC", "MPCSettings", "MPCRun", "MPCResidual"]

from .estimator import EstimatorSettings, PlanKalmanFilter  # the MPC's state estimator (issue 14)

__all__ += ["EstimatorSettings", "PlanKalmanFilter"]
