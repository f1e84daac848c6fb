"""Model-predictive control about a planned move, on the flexible optimiser model.

:class:`MPC` runs a planned move (any move the package makes, by default the
optimised ``RestToRest`` move) in closed loop on the full model.  At every
controller sample ``t_k`` it measures the plant's state, maps it to the
optimiser model's coordinates, and solves a tracking problem over a receding
horizon of ``H`` samples::

    min  sum_j (dx_j' Q dx_j + du_j' R du_j) + dx_H' P dx_H
    s.t. dx_{j+1} = A_{k+j} dx_j + B_{k+j} du_j,   dx_0 = project(x(t_k)) - x_ref(t_k),
         |u_ff(t_{k+j}) + du_j| <= torque_limit,

then applies ``u_ff(t) + du_0`` until the next sample (zero-order hold of the
correction; the feed-forward stays continuous).  ``x_ref`` is the nominal
full model's own response to the move, projected on the optimiser model
(:meth:`flexmanip.ReducedManipulator.project`), and the goal at rest after the
move; ``A_k, B_k`` are the optimiser model's dynamics linearised about the
reference and discretised exactly for the hold (matrix exponential), all
computed once when the controller is built.  So on the nominal arm the
controller sees no error and leaves the planned move alone, and on an
off-nominal arm it corrects the drift *and* the vibration it can see.

Why it is built this way
------------------------
* **Linear time-varying tracking, not a nonlinear re-plan.**  The move is
  already optimal on the nominal arm; what is left is a perturbation, and the
  linearisation about the plan is exact to first order in it.  The QP per
  step is then small (optimiser model: 8 states and 2 torques on the paper
  arm) and has the stage-wise structure of an optimal-control problem, which
  is what fatrop's Riccati recursion is for.  acados' real-time iteration
  makes the same trade (one QP per sample about a trajectory).
* **Energy weights.**  ``Q = h diag(e K + k_theta, e M)`` at the goal
  (stiffness and mass matrices of the optimiser model; ``e`` =
  ``energy_weight``, ``k_theta`` = ``angle_weight`` on the shaft angles, which
  have no stiffness): ``dx' Q dx`` is twice the mechanical energy of the
  deviation plus a virtual servo spring, a scale-free measure of the
  vibration.  ``P`` solves the discrete Riccati equation at the goal, so the
  tail beyond the horizon is costed as by the infinite-horizon regulator.
  Only the ratio of the two weights to ``torque_weight`` matters much; the
  defaults trade vibration against the end-effector error (measured, paper
  arm, optimised move, 1.2x payload, peak tip-2 residual / end-effector
  error after the 1 s window: angle weight 3e4 with energy weight 1e2: 6.7e-6 /
  6e-9 m; 1e3 (default): 2.7e-6 / 8.8e-6 m; 1e4: 1.5e-6 / 2.7e-4 m).
* **Controller rate.**  The first flexible modes of the paper arm are near 50
  Hz.  A zero-order hold samples a mode of frequency ``f`` at ``rate`` as the
  rotation ``2 pi f / rate`` per sample: at 100 Hz the 50 Hz pair rotates by
  almost ``pi`` per sample and is nearly uncontrollable (an undamped pair
  sampled at exactly ``pi`` has the transition matrix ``-I`` and one input
  direction), so the default rate is 250 Hz (1.26 rad per sample).
* **Fall-back.**  A step whose QP fails (not converged, or an error) applies
  the next correction of the last good plan (zero once that plan is used up),
  and it is recorded in :attr:`MPCRun.fallback_steps`.

Known limits (measured)
-----------------------
* **Spillover at rest.**  The paper arm's model is undamped.  Without the
  rate penalty (``rate_weight=0``) the loop linearised at rest at the goal
  grows: spectral radius per sample (250 Hz, state feedback) 1.0005 on the
  nominal arm, 1.012 at 0.8x and 1.0015 at 1.2x payload
  (``benchmarks/mpc_estimator.py --radius``).  The growing eigenvector is the
  full model's 163 Hz mode, which the optimiser model leaves out, folded to
  86 Hz by the sampling: the projection of the measured state sees it
  (observation spillover) and the corrections excite it (control
  spillover); at 0.8x it e-folds in 0.35 s.  Penalising the change of the
  correction from sample to sample keeps the corrections out of that band:
  with the default ``rate_weight`` 0.1 the radius is 1.0002 / 1.0000 /
  1.0000 (0.8x / 1x / 1.2x; the largest, 1.00015, e-folds in 27 s, which any
  structural damping of the real arm outweighs), at the cost of a little
  vibration in the settle window (optimised move, peak tip-2 residual at
  0.8x / 1.2x: 2.9e-6 / 3.9e-6 m, against 2.1e-6 / 2.7e-6 m with 0).
  Projecting out the full model's unmodelled modes at the goal, tried
  too, makes only the nominal loop neutral.  With the estimator the radius
  is 1.0019 / 1.0000 / 1.0099: that loop still grows off-nominal
  (:mod:`ocp.estimator`).
* **Integral action is off by default.**  After the move the QP is
  linearised about the goal's holding torque, while the feed-forward holds
  the move's last torque.  Under gravity, for a move whose last torque is
  not exactly the plant's holding torque (the unshaped move's rigid-arm
  torque; any move on an arm with a payload error), the difference stays as
  an offset.  ``MPCSettings(integral_time=...)`` removes it the standard
  way: the QP's state carries the integral ``xi`` of the shaft-angle error
  (``xi_{j+1} = xi_j + h dtheta_j``, cost ``h angle_weight / integral_time^2
  |xi|^2``, in the Riccati terminal cost too); the controller keeps ``xi``
  from sample to sample and freezes it while the drive saturates
  (conditional integration, no wind-up).  Measured on the one-link test arm
  at g = 9.81, unshaped move, 2 s after it (one-off runs; ``tests/test_mpc.py``
  checks it 1.5 s after): nominal
  payload 7.4e-5 rad / 4.1e-5 m off without it, 2e-7 rad / 2.6e-8 m with
  0.2 s; 1.3x payload 5.0e-3 rad / 2.8e-3 m, and 1.7e-7 rad / 3.3e-8 m.
  It is not on by default because it degrades the filtered loop at rest on
  the paper arm (``benchmarks/mpc_estimator.py --radius "" --integral-time
  T``, spectral radius at 0.8x / 1x / 1.2x: without 1.0019 / 1.0000 /
  1.0099; 0.2 s 1.0021 / 1.0000 / 1.0108; 0.5 s 1.0020 / 1.0000 /
  1.0103); with state feedback the radius is unchanged (1.0002 / 1.0000 /
  1.0000), but on the horizontal reference problem, which has no offset to
  remove, the integral only costs: optimised move, state feedback, 0.2 s
  (``benchmarks/mpc_estimator.py --loops state --payloads 0.8 1.2
  --integral-time 0.2``, load 0.9-1.0), peak tip-2 residual / end-effector
  error at 0.8x 7.2e-6 / 5.5e-5 m and at 1.2x 1.0e-5 / 4.3e-5 m, against
  2.9e-6 / 1.8e-5 and 3.9e-6 / 1.4e-5 m without (a one-off variant that
  integrated only after the move: 4.4e-6 / 2.7e-5 and 5.8e-6 / 2.1e-5 m).

The solve time of every step (the QP alone, and the whole controller call:
projection, data, solve) is recorded in :class:`MPCRun`.  By default the
state is fed back (``outputs=("state",)`` of
:func:`flexmanip.simulate_closed_loop`), optionally with measurement noise.
With ``estimator=ocp.EstimatorSettings()`` the shaft encoders and tip gauges
are measured instead and a Kalman filter about the plan
(:class:`ocp.PlanKalmanFilter`, :mod:`ocp.estimator`) gives the QP its
starting deviation (:meth:`MPC.output_feedback`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

import flexmanip as fm
from flexmanip import _validate as _v
from flexmanip.linearize import _functions as _model_derivatives

from flexmanip._validate import angles as _angles
from .estimator import EstimatorSettings, PlanKalmanFilter
from .optimizer_model import default_optimizer_model
from .servo import ServoResidual, _move_profile, _settle_measure, _end_blend

__all__ = ["MPC", "MPCResidual", "MPCRun", "MPCSettings"]

_QP_SOLVERS = ("fatrop", "ipopt")


@dataclass(frozen=True)
class MPCSettings:
    """Settings of :class:`MPC`.

    Attributes
    ----------
    rate : float
        Controller rate [Hz] (50 to 1e5).  The correction is held between samples;
        keep ``2 * f_mode / rate`` away from 1 for the modes to be steered
        (module docstring).  Default 250 Hz.
    horizon : float
        Prediction horizon [s] (> 0, 1 to 1000 samples).  Default 0.1 s,
        five periods of the paper arm's first modes.
    energy_weight : float
        Weight of the deviation's mechanical energy in ``Q`` (dimensionless,
        >= 0): ``dx' Q dx = h (energy_weight dx' diag(K, M) dx + angle_weight
        |dtheta|^2)`` per sample of length ``h``.
    angle_weight : float
        Weight of the shaft-angle error in ``Q`` [N m/rad], a virtual servo
        stiffness (>= 0).
    torque_weight : float
        Weight ``R`` of the torque correction [J/(N m)^2] per sample (> 0).
    rate_weight : float
        Weight of the change of the correction from one sample to the next
        [J/(N m)^2] (>= 0).  It keeps the corrections from exciting the
        modes the optimiser model leaves out (module docstring: with 0 the
        loop at rest grows by up to 1.2 % per sample off-nominal, with 0.1 by
        0.015 %).
    integral_time : float or None
        Integral action (offset-free tracking): the QP carries the integral
        of the shaft-angle error, weighted ``angle_weight / integral_time^2``
        [s] (> 0, needs ``angle_weight`` > 0); None: no integral action.
    solver : {"fatrop", "ipopt"}
        Solver of the QP (both through CasADi's ``nlpsol``).
    max_iter : int
        Iteration limit of the QP solver (>= 1).
    tol : float
        Tolerance of the QP solver (> 0).
    """

    rate: float = 250.0
    horizon: float = 0.1
    energy_weight: float = 1e3
    angle_weight: float = 3e4
    torque_weight: float = 1e-4
    rate_weight: float = 0.1
    integral_time: float | None = None
    solver: str = "fatrop"
    max_iter: int = 50
    tol: float = 1e-8

    def __post_init__(self) -> None:
        clean = {"rate": _v.real("rate", self.rate, low=50.0, high=1e5),
                 "horizon": _v.positive("horizon", self.horizon),
                 "energy_weight": _v.real("energy_weight", self.energy_weight, low=0.0),
                 "angle_weight": _v.real("angle_weight", self.angle_weight, low=0.0),
                 "torque_weight": _v.positive("torque_weight", self.torque_weight),
                 "rate_weight": _v.real("rate_weight", self.rate_weight, low=0.0),
                 "integral_time": (None if self.integral_time is None
                                   else _v.positive("integral_time", self.integral_time)),
                 "solver": _v.choice("solver", self.solver, _QP_SOLVERS),
                 "max_iter": _v.integer("max_iter", self.max_iter, low=1),
                 "tol": _v.positive("tol", self.tol)}
        for name, value in clean.items():               # frozen: store the checked values (no numpy scalars)
            object.__setattr__(self, name, value)
        samples = self.horizon * self.rate
        if samples < 1.0 - 1e-9 or samples > 1000:
            raise ValueError(f"horizon must hold 1 to 1000 samples of 1/rate = {1 / self.rate:g} s, "
                             f"got {self.horizon!r} s ({samples:.4g} samples)")
        if self.integral_time is not None and self.angle_weight == 0:
            raise ValueError("integral_time: the integral's weight is angle_weight / integral_time^2, and "
                             "angle_weight is 0; give angle_weight > 0 or integral_time=None")
        if self.energy_weight == 0 and self.angle_weight == 0:
            raise ValueError("energy_weight and angle_weight are both 0: the controller would not act; "
                             "give at least one > 0")


@dataclass
class MPCRun:
    """A closed-loop run under :class:`MPC`.

    Attributes
    ----------
    simulation : flexmanip.SimulationResult
        The plant's run (``u``: the applied torque).
    sample_times : numpy.ndarray
        Times of the controller samples [s].
    solve_times : numpy.ndarray
        Wall time of each step's QP solve [s].
    step_times : numpy.ndarray
        Wall time of each whole controller call (projection, data, solve) [s].
    iterations : numpy.ndarray
        QP solver iterations per step.
    fallback_steps : list of int
        Samples whose QP failed (the last good plan was applied instead).
    messages : list of str
        The solver's status at each fall-back step.
    estimates : numpy.ndarray or None
        With an estimator: the estimated deviation from the reference at each
        sample (``(n, nx_r)``, optimiser-model coordinates; the estimated
        state is ``x_ref[k] + estimates[k]``).  None under state feedback.
    """

    simulation: Any = field(repr=False)
    sample_times: np.ndarray
    solve_times: np.ndarray
    step_times: np.ndarray
    iterations: np.ndarray
    fallback_steps: list = field(default_factory=list)
    messages: list = field(default_factory=list)
    estimates: Any = None

    @property
    def success(self) -> bool:
        """The plant's run reached its end (fall-backs are reported, not failures)."""
        return bool(self.simulation.success)

    def timing(self) -> dict:
        """Median, 99th percentile and maximum of the QP solve time [s]."""
        s = self.solve_times
        if s.size == 0:
            return {"median": math.nan, "p99": math.nan, "max": math.nan, "n": 0}
        return {"median": float(np.median(s)), "p99": float(np.percentile(s, 99)), "max": float(s.max()),
                "n": int(s.size)}


@dataclass
class MPCResidual(ServoResidual):
    """What an MPC run leaves in the settle window (fields of :class:`ocp.ServoResidual`), plus the run.

    Attributes
    ----------
    peak_tip_deflection : numpy.ndarray (N,)
        ``max |w_tip,i - w_tip,i(static at goal)|`` over the window [m].
    end_effector_error : float
        Distance of the end effector from its static goal position at the
        end of the window [m].
    peak_torque : numpy.ndarray (N,)
        ``max |u_i|`` over the whole run [N m].
    simulation : flexmanip.SimulationResult
        The closed-loop run.
    success : bool
        The run reached the end of the window.
    run : MPCRun
        The run with the solve times and fall-backs (``simulation`` is ``run.simulation``).
    """

    run: Any = field(default=None, repr=False)


class MPC:
    """Model-predictive control about a planned move on the flexible optimiser model.

    Parameters
    ----------
    model : FlexibleManipulator
        The nominal (full) arm: the plan's reference is its response.
    move : TorqueProfile or OCPSolution
        The planned move (``RestToRest(...).solve()`` with any method,
        ``ocp.shaped_move``, ``ocp.unshaped_move``, any torque profile with
        ``casadi_expr``); its torque is the feed-forward.
    start, goal : array_like (N,)
        Shaft angles at rest before and after the move [rad].
    torque_limit : float or array_like (N,)
        Drive limits ``|u_i| <= torque_limit_i`` [N m] (> 0): the QP keeps
        feed-forward plus correction within them, and the simulator saturates.
    duration : float, optional
        Move time [s]; default the solution's ``duration`` or the profile's
        last knot.
    optimizer_model : FlexibleManipulator, optional
        The prediction model: a reduced model of ``model`` (its ``project``
        maps the measured state).  Default the optimiser model ``RestToRest``
        uses (:func:`ocp.optimizer_model.default_optimizer_model`).
    settings : MPCSettings, optional
        Rate, horizon, weights and QP solver.
    estimator : EstimatorSettings, optional
        Feed back an estimate instead of the state: a
        :class:`ocp.PlanKalmanFilter` on the measured ``estimator.outputs``
        (default shaft encoders and tip gauges).  Default None: the plant's
        state is fed back (``outputs=("state",)``).

    Attributes
    ----------
    estimator : PlanKalmanFilter or None
        The filter (built from ``estimator``), or None for state feedback.
    x_nominal : numpy.ndarray
        The nominal full arm's open-loop response to the move on the
        controller samples during the move, then at its end (full-model
        states; ``x_ref`` is built from it).

    Raises
    ------
    TypeError, ValueError
        Bad input, naming the argument.

    Examples
    --------
    >>> mpc = ocp.MPC(model, ocp.RestToRest(model, start, goal, 1.0, torque_limit=[20, 10]).solve(),
    ...               start=start, goal=goal, torque_limit=[20, 10])        # doctest: +SKIP
    >>> r = mpc.residual(off_nominal_arm)                                   # doctest: +SKIP
    >>> r.peak_tip_deflection, r.end_effector_error, r.run.timing()         # doctest: +SKIP
    """

    def __init__(self, model: fm.FlexibleManipulator, move: Any, *, start: Any, goal: Any, torque_limit: Any,
                 duration: float | None = None, optimizer_model: fm.FlexibleManipulator | None = None,
                 settings: MPCSettings | None = None, estimator: EstimatorSettings | None = None) -> None:
        if not isinstance(model, fm.FlexibleManipulator) or model.is_reduced:
            raise TypeError(f"model must be a full flexmanip.FlexibleManipulator, got {type(model).__name__}")
        n = model.nu
        self.model = model
        self.profile, self.duration = _move_profile(move, duration)
        self.start, self.goal = _angles("start", start, n), _angles("goal", goal, n)
        self.torque_limit = _v.real_array("torque_limit", torque_limit, (n,), low=0.0, low_inclusive=False,
                                          broadcast_scalar=True,
                                          shape_text=f"a number or ({n},) (drive limits [N m], one per joint)")
        self.settings = settings if settings is not None else MPCSettings()
        if not isinstance(self.settings, MPCSettings):
            raise TypeError(f"settings must be an ocp.MPCSettings, got {type(self.settings).__name__}")
        if estimator is not None and not isinstance(estimator, EstimatorSettings):
            raise TypeError(f"estimator must be None or an ocp.EstimatorSettings, got {type(estimator).__name__}")
        if optimizer_model is None:
            optimizer_model = default_optimizer_model(model, self.start, self.goal, duration=self.duration)
        if (not isinstance(optimizer_model, fm.FlexibleManipulator) or not optimizer_model.is_reduced
                or optimizer_model.full_model.nx != model.nx):
            raise TypeError("optimizer_model must be a reduced model of model (flexmanip.reduce_model), got "
                            f"{type(optimizer_model).__name__}")
        _v.same_arm("optimizer_model.full_model", optimizer_model.full_model, model)
        u0 = np.asarray(self.profile(0.0), dtype=float).reshape(-1)
        if u0.shape != (n,):
            raise ValueError(f"move gives {u0.size} torques, the model has nu = {n}")
        self.optimizer_model = optimizer_model
        self.h = 1.0 / self.settings.rate
        self.n_horizon = max(int(round(self.settings.horizon * self.settings.rate)), 1)
        self._ff_samples: dict[int, np.ndarray] = {}
        self._reference()
        self._weights()
        self._build_qp()
        self.estimator = PlanKalmanFilter(self, estimator) if estimator is not None else None
        self._reset()

    # ------------------------------------------------------------------ set-up
    def _reference(self) -> None:
        """Reference states on the samples, and the linearised, discretised dynamics about them."""
        om, model, h = self.optimizer_model, self.model, self.h
        n_move = int(math.ceil(self.duration / h - 1e-9))
        t = np.arange(n_move + 1) * h
        during = t < self.duration - 1e-12
        grid = np.append(t[during], self.duration)
        x0 = fm.static_equilibrium(model, self.start).x
        nom = fm.simulate(model, grid, self.profile, x0=x0, rtol=1e-9, atol=1e-11, max_num_steps=1_000_000)
        if not nom.success:
            raise RuntimeError(f"MPC: the nominal open-loop run of the move failed: {nom.message}")
        self.x_goal = om.project(fm.static_equilibrium(model, self.goal).x)
        self.x_nominal = np.asarray(nom.x)                       # on the samples of the move, then its end
        ref = np.array([om.project(x) for x in nom.x])
        # a move that does not end at rest on the goal (rigid-arm designs end a little off and still
        # turning) is blended into the goal as the servo's reference is (ocp.servo): shaft angles
        # + (goal - theta(T)) S(t/T) - theta_dot(T) T G(t/T), rates the derivative, so they end at rest
        nq, T = om.nq, self.duration
        th = list(om.theta_indices)            # the shaft angles only: the modes' small residual is regulated
        thd = [nq + i for i in th]
        delta, v_end = self.x_goal[th] - ref[-1, th], ref[-1, thd].copy()
        S, Sd, G, Gd = _end_blend(grid / T, T)
        ref[:, th] += np.outer(S, delta) - np.outer(G, v_end) * T
        ref[:, thd] += np.outer(Sd, delta) - np.outer(Gd, v_end)
        self.x_ref = np.vstack([ref[:-1], np.tile(self.x_goal, (n_move + 1 - int(during.sum()), 1))])
        ref = self.x_ref                                         # (n_move + 1, nx_r); the goal after
        # linearisation about the middle of each sample interval, exact zero-order-hold discretisation
        x, u = ca.SX.sym("x", om.nx), ca.SX.sym("u", om.nu)
        f = om.ode(x, u)
        jac = ca.Function("mpc_jac", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])
        nx, nu = om.nx, om.nu
        mid_x, mid_u = [], []                  # the linearisation points: the middle of each sample
        for k in range(n_move + 1):
            mid_x.append(0.5 * (ref[k] + ref[min(k + 1, n_move)]))
            mid_u.append(np.asarray(self.profile(min(k * h + 0.5 * h, self.duration)), float).ravel())
        X = np.array(mid_x).T
        U = np.array(mid_u).T
        Ac, Bc = jac.map(X.shape[1])(X, U)
        Ac, Bc = np.asarray(Ac), np.asarray(Bc)
        self.A, self.B = [], []
        for k in range(X.shape[1]):
            Ak, Bk = self._discretise(Ac[:, k * nx:(k + 1) * nx], Bc[:, k * nu:(k + 1) * nu])
            self.A.append(Ak)
            self.B.append(Bk)
        # at the goal (after the move): the last entry holds
        u_goal = fm.static_equilibrium(model, self.goal).u
        Ag, Bg = jac(self.x_goal, u_goal)
        self.A_goal, self.B_goal = self._discretise(np.asarray(Ag), np.asarray(Bg))
        self.A[-1], self.B[-1] = self.A_goal, self.B_goal
        self.u_goal = np.asarray(u_goal, float).ravel()

    def _discretise(self, Ac: np.ndarray, Bc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nx, nu = Bc.shape
        E = np.zeros((nx + nu, nx + nu))
        E[:nx, :nx], E[:nx, nx:] = Ac, Bc
        Phi = scipy.linalg.expm(E * self.h)
        return Phi[:nx, :nx], Phi[:nx, nx:]

    def _weights(self) -> None:
        om, s = self.optimizer_model, self.settings
        nq = om.nq
        # d2V/dq2 at the goal: the model's own cached derivative (what modal analysis uses)
        K = np.asarray(_model_derivatives(om).V(self.x_goal)[1])
        M = np.asarray(om.mass_matrix(self.x_goal[:nq]))
        K = 0.5 * (K + K.T)
        Kp, M = s.energy_weight * K, s.energy_weight * M
        for i in om.theta_indices:
            Kp[i, i] += s.angle_weight
        Q = scipy.linalg.block_diag(Kp, M) * self.h
        R = s.torque_weight * np.eye(om.nu)
        R_rate = s.rate_weight * np.eye(om.nu)
        # integral action: xi_{j+1} = xi_j + h C dx_j, the shaft-angle errors' integral, cost xi' Q_int xi
        th = list(om.theta_indices)
        ni = len(th) if s.integral_time is not None else 0
        self.C_int = np.zeros((ni, om.nx))
        self.C_int[np.arange(ni), th[:ni]] = 1.0
        self.Q_int = (self.h * s.angle_weight / s.integral_time**2 * np.eye(ni) if ni else np.zeros((0, 0)))
        # the QP's state is z = [dx, u_prev(, xi)] and its control the change of the correction, so the
        # terminal cost solves the Riccati equation of that system (stage cost dx'Q dx + u'R u + du'R_rate du
        # (+ xi'Q_int xi))
        Aa, Ba, Qa, Ra, Na = self.augmented(self.A_goal, self.B_goal, Q, R, R_rate, self.C_int, self.Q_int, self.h)
        try:
            P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
            self.terminal_cost = "riccati"
        except (np.linalg.LinAlgError, ValueError):
            P = Qa / self.h                                      # a regulator-free tail: energy at the end
            self.terminal_cost = "energy"
        self.Q, self.R, self.R_rate, self.P = Q, R, R_rate, 0.5 * (P + P.T)

    @staticmethod
    def augmented(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, R_rate: np.ndarray,
                  C_int: np.ndarray | None = None, Q_int: np.ndarray | None = None,
                  h: float | None = None) -> tuple[np.ndarray, ...]:
        """The QP's system in ``z = [dx, u_prev]`` with the change ``c`` of the correction as control.

        ``u = u_prev + c``; stage cost ``dx'Q dx + u'R u + c'R_rate c = z'Qa z + c'Ra c + 2 z'Na c``.
        With integral action (``C_int`` with at least one row, ``Q_int``, ``h``) the state is
        ``z = [dx, u_prev, xi]`` with ``xi_{j+1} = xi_j + h C_int dx_j`` and the cost has ``xi'Q_int xi``.

        Returns
        -------
        Aa, Ba, Qa, Ra, Na : numpy.ndarray
        """
        nx, nu = B.shape
        ni = 0 if C_int is None else C_int.shape[0]
        if ni and (Q_int is None or h is None):
            raise ValueError("augmented: integral action needs Q_int and h with C_int")
        Aa = np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]])
        Ba = np.vstack([B, np.eye(nu)])
        Qa = scipy.linalg.block_diag(Q, R)
        Na = np.vstack([np.zeros((nx, nu)), R])
        if ni:
            Aa = np.block([[Aa, np.zeros((nx + nu, ni))], [h * C_int, np.zeros((ni, nu)), np.eye(ni)]])
            Ba = np.vstack([Ba, np.zeros((ni, nu))])
            Qa = scipy.linalg.block_diag(Qa, Q_int)
            Na = np.vstack([Na, np.zeros((ni, nu))])
        return Aa, Ba, Qa, R + R_rate, Na

    def _build_qp(self) -> None:
        """The horizon's QP as a structured NLP (fatrop: stage-wise layout, gap rows x_{j+1} - F first).

        Stage ``j`` has the state ``z_j = [dx_j, u_{j-1}]`` (the deviation and the correction applied
        before) and the control ``c_j``, the change of the correction: ``u_j = u_{j-1} + c_j``.  Carrying
        the previous correction in the state keeps the rate penalty inside a stage, as fatrop's
        structure needs.  The drive limits bound ``u_j``, i.e. the second part of ``z_{j+1}``.
        """
        om, H = self.optimizer_model, self.n_horizon
        nx, nu = om.nx, om.nu
        ni = self.C_int.shape[0]
        nz = nx + nu + ni
        z = [ca.SX.sym(f"z{j}", nz) for j in range(H + 1)]
        c = [ca.SX.sym(f"c{j}", nu) for j in range(H)]
        dx0, u_prev, xi0 = ca.SX.sym("dx0", nx), ca.SX.sym("u_prev", nu), ca.SX.sym("xi0", ni)
        Cint, Qint = ca.DM(self.C_int), ca.DM(self.Q_int)
        Ap = [ca.SX.sym(f"A{j}", nx, nx) for j in range(H)]
        Bp = [ca.SX.sym(f"B{j}", nx, nu) for j in range(H)]
        Q, R, Rr, P = ca.DM(self.Q), ca.DM(self.R), ca.DM(self.R_rate), ca.DM(self.P)
        w, g, J = [], [], 0
        for j in range(H):
            w += [z[j], c[j]]
            d, u, xi = z[j][:nx], z[j][nx:nx + nu] + c[j], z[j][nx + nu:]
            nxt = [ca.mtimes(Ap[j], d) + ca.mtimes(Bp[j], u), u]
            if ni:
                nxt.append(xi + self.h * ca.mtimes(Cint, d))
            g.append(z[j + 1] - ca.vertcat(*nxt))
            if j == 0:
                g.append(z[0] - ca.vertcat(dx0, u_prev, xi0))     # stage 0's path rows after its gap rows
            J += ca.bilin(Q, d, d) + ca.bilin(R, u, u) + ca.bilin(Rr, c[j], c[j])
            if ni:
                J += ca.bilin(Qint, xi, xi)
        w.append(z[H])
        J += ca.bilin(P, z[H], z[H])
        p = ca.vertcat(dx0, u_prev, xi0, *[ca.vec(a) for a in Ap], *[ca.vec(b) for b in Bp])
        nlp = {"x": ca.vertcat(*w), "p": p, "f": J, "g": ca.vertcat(*g)}
        s = self.settings
        if s.solver == "fatrop":
            opts = {"structure_detection": "manual", "N": H, "nx": [nz] * (H + 1), "nu": [nu] * H + [0],
                    "ng": [nz] + [0] * H, "equality": [True] * (nz * (H + 1)), "print_time": False,
                    "fatrop": {"print_level": 0, "max_iter": int(s.max_iter), "tol": float(s.tol)}}
        else:
            opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                    "ipopt.max_iter": int(s.max_iter), "ipopt.tol": float(s.tol)}
        self._solver = ca.nlpsol("mpc_qp", s.solver, nlp, opts)
        self._nw = nlp["x"].shape[0]
        self._nz = nz
        # u_j is the second part of z_{j+1}
        self._u_offsets = [(j + 1) * (nz + nu) + nx for j in range(H)]

    # ------------------------------------------------------------------ the law
    def _reset(self) -> None:
        self._plan: np.ndarray | None = None       # (H, nu) corrections of the last good plan
        self._plan_step = 0
        self._w_prev: np.ndarray | None = None
        self._log: dict[str, list] = {"t": [], "solve": [], "step": [], "iter": [], "fallback": [], "msg": [],
                                      "dx": []}
        self._du_applied: np.ndarray | None = None
        self._xi = np.zeros(self.C_int.shape[0])        # integral of the shaft-angle error (integral action)
        if getattr(self, "estimator", None) is not None:
            self.estimator.k = None

    def _window(self, k: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
        n = len(self.A)
        idx = [min(k + j, n - 1) for j in range(self.n_horizon)]
        return [self.A[i] for i in idx], [self.B[i] for i in idx]

    def _ref(self, k: int) -> np.ndarray:
        return self.x_ref[min(k, len(self.x_ref) - 1)]

    def _sample_feedforward(self, k: int) -> np.ndarray:
        """The feed-forward torque at sample ``k``, evaluated once per sample (a profile call costs
        ~30 us, and every step needs the horizon's ``H`` of them: measured 0.86 ms of a 3.2 ms step)."""
        uf = self._ff_samples.get(k)
        if uf is None:
            uf = self._ff_samples[k] = np.asarray(self.profile(k * self.h), float).ravel()
        return uf

    def correction(self, x: Any, t: float) -> np.ndarray:
        """The torque correction ``du_0`` for the measured full state ``x`` at time ``t`` [N m].

        Parameters
        ----------
        x : array_like (nx,)
            The plant's state (full model coordinates).
        t : float
            Time since the start of the move [s].

        Returns
        -------
        numpy.ndarray (N,)
            Added to the feed-forward until the next sample.
        """
        t0 = time.perf_counter()
        t = _v.real("t", t)
        x = _v.real_array("x", x, (self.model.nx,), shape_text=f"({self.model.nx},) (the plant's full state)")
        k = self._sample(t)
        dx0 = self.optimizer_model.project(x) - self._ref(k)
        return self._solve(dx0, k, float(t), t0)

    def output_feedback(self, y: Any, t: float) -> np.ndarray:
        """The torque correction ``du_0`` for the measured outputs ``y`` at time ``t`` (runs the estimator).

        The filter is advanced from the previous sample with the correction
        applied over it (or started at this sample on the first call after
        :meth:`simulate` starts), updated with ``y``, and its estimate of the
        deviation from the reference is what the QP starts from.

        Parameters
        ----------
        y : array_like
            The measured ``estimator.settings.outputs`` (as
            :func:`flexmanip.simulate_closed_loop` gives them).
        t : float
            Time since the start of the move [s], on the controller's samples.

        Returns
        -------
        numpy.ndarray (N,)
            Added to the feed-forward until the next sample.

        Raises
        ------
        RuntimeError
            If the MPC was built without ``estimator``.
        """
        t0 = time.perf_counter()
        if self.estimator is None:
            raise RuntimeError("MPC.output_feedback needs an estimator (MPC(..., estimator=ocp.EstimatorSettings())); "
                               "use correction(x, t) for state feedback")
        t = _v.real("t", t)
        est, k = self.estimator, self._sample(t)
        if est.k is not None and k == est.k + 1 and self._du_applied is not None:
            est.predict(self._du_applied)
        else:
            est.reset(k)                           # the first sample of a run (or a jump): prior on the reference
        est.update(y)
        dx0 = est.deviation()
        self._log["dx"].append(dx0)
        return self._solve(dx0, k, float(t), t0)

    def _sample(self, t: float) -> int:
        return max(int(round(float(t) / self.h)), 0)

    def _solve(self, dx0: np.ndarray, k: int, t: float, t0: float) -> np.ndarray:
        """The QP from the deviation ``dx0`` at sample ``k`` (time ``t``): its first correction, logged.

        ``t0`` is the ``time.perf_counter()`` at the start of the controller call.
        """
        nu = self.optimizer_model.nu
        As, Bs = self._window(k)
        u_prev = np.zeros(nu) if self._du_applied is None else self._du_applied
        p = np.concatenate([dx0, u_prev, self._xi] + [a.ravel(order="F") for a in As]
                           + [b.ravel(order="F") for b in Bs])
        lbw, ubw = np.full(self._nw, -np.inf), np.full(self._nw, np.inf)
        for j, o in enumerate(self._u_offsets):
            uf = self._sample_feedforward(k + j)
            lbw[o:o + nu] = -self.torque_limit - uf
            ubw[o:o + nu] = self.torque_limit - uf
        w0 = np.zeros(self._nw) if self._w_prev is None else self._w_prev
        w0 = np.clip(w0, lbw, ubw)
        ts = time.perf_counter()
        ok, msg, iters = False, "", 0
        try:
            out = self._solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
            st = self._solver.stats()
            ok, msg, iters = bool(st.get("success", False)), str(st.get("return_status", "")), \
                int(st.get("iter_count", 0) or 0)
        except RuntimeError as exc:
            out, msg = None, str(exc).splitlines()[-1][:200]
        solve = time.perf_counter() - ts
        if ok and out is not None:
            wopt = np.asarray(out["x"]).ravel()
            if not np.all(np.isfinite(wopt)):
                ok, msg = False, "non-finite QP solution"
        if ok:
            plan = np.array([wopt[o:o + nu] for o in self._u_offsets])
            self._plan, self._plan_step = plan, k
            # warm start of the next step: the plan shifted by one sample (last stage: no change)
            nz = self._nz
            self._w_prev = np.concatenate([wopt[nz + nu:], np.zeros(nu), wopt[-nz:]])
            du = plan[0]
        else:
            j = k - self._plan_step
            du = self._plan[j] if self._plan is not None and 0 <= j < len(self._plan) else np.zeros(nu)
            self._w_prev = None                       # the last good plan's start is out of date
            self._log["fallback"].append(k)
            self._log["msg"].append(msg or "QP failed")
        du = np.asarray(du, float)
        uf = self._sample_feedforward(k)
        self._du_applied = np.clip(uf + du, -self.torque_limit, self.torque_limit) - uf
        if self._xi.size and np.allclose(self._du_applied, du, rtol=0.0, atol=1e-9 * (1.0 + np.abs(du).max())):
            # the integral of the error over this sample, as the QP predicts it; frozen while the drive
            # saturates (conditional integration: no wind-up)
            self._xi = self._xi + self.h * (self.C_int @ dx0)
        self._log["t"].append(float(t))
        self._log["solve"].append(solve)
        self._log["iter"].append(iters)
        self._log["step"].append(time.perf_counter() - t0)
        return du

    # ------------------------------------------------------------------ runs
    def simulate(self, plant: fm.FlexibleManipulator, t: Any = None, *, settle: float = 1.0, x0: Any = None,
                 **kwargs: Any) -> MPCRun:
        """Run the MPC on ``plant`` (:func:`flexmanip.simulate_closed_loop`).

        Without an estimator the plant's state is fed back
        (``outputs=("state",)``, :meth:`correction`); with one, the plant's
        ``estimator.settings.outputs`` are measured and filtered
        (:meth:`output_feedback`).  Measurement noise is added only when
        ``noise=`` is given (e.g. ``mpc.estimator.settings.simulation_noise()``,
        the noise the filter assumes).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on (same coordinates as ``model``; e.g. another payload).
        t : array_like, optional
            Output times; default ``[0, duration + settle]`` at 1 kHz.
        settle : float
            Settle window after the move [s] (for the default ``t``).
        x0 : array_like (nx,), optional
            Initial state; default rest at ``start`` (``static_equilibrium``).
        **kwargs
            Passed on (``noise``, ``seed``, ``rtol``, ``atol``, ...);
            ``outputs``, ``rate``, ``torque_limit`` and ``feedforward`` are
            the controller's (refused here).

        Returns
        -------
        MPCRun
        """
        if not isinstance(plant, fm.FlexibleManipulator) or plant.is_reduced:
            raise TypeError(f"plant must be a full flexmanip.FlexibleManipulator, got {type(plant).__name__}")
        if plant.nx != self.model.nx or plant.nu != self.model.nu:
            raise ValueError(f"plant has nx = {plant.nx}, nu = {plant.nu}; the controller's model has "
                             f"nx = {self.model.nx}, nu = {self.model.nu}")
        for key in ("outputs", "rate", "torque_limit", "feedforward"):
            if key in kwargs:
                raise TypeError(f"{key} is the controller's own (set it in MPCSettings / MPC); "
                                f"unexpected keyword {key!r}")
        settle = _v.real("settle", settle, low=0.0, high=_v.MAX_TIME)
        if t is None:
            end = self.duration + settle
            _v.sample_count("settle", end * 1000, hint="(duration + settle) at 1 kHz")
            t = np.linspace(0.0, end, max(int(round(end * 1000)), 2) + 1)
        if x0 is None:
            x0 = fm.static_equilibrium(plant, self.start).x
        self._reset()
        if self.estimator is None:
            law, outputs = self.correction, ("state",)
        else:
            law, outputs = self.output_feedback, self.estimator.settings.outputs
        sim = fm.simulate_closed_loop(plant, t, law, x0, feedforward=self.profile, outputs=outputs,
                                      rate=self.settings.rate, torque_limit=self.torque_limit, **kwargs)
        log = self._log
        return MPCRun(sim, np.array(log["t"]), np.array(log["solve"]), np.array(log["step"]),
                      np.array(log["iter"], dtype=int), list(log["fallback"]), list(log["msg"]),
                      np.array(log["dx"]) if self.estimator is not None else None)

    def residual(self, plant: fm.FlexibleManipulator, settle: float = 1.0, *, rtol: float = 1e-9,
                 atol: float = 1e-11, samples_per_second: int = 2000, **kwargs: Any) -> MPCResidual:
        """Run on ``plant`` and measure the settle window (as :meth:`ocp.Servo.residual` does).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on.
        settle : float
            Settle window [s] (> 0).
        rtol, atol : float
            Integrator tolerances (tight by default: this is an evaluation).
        samples_per_second : int
            Output rate; the peaks are taken over the samples (>= 10).
        **kwargs
            Passed to :meth:`simulate`.

        Returns
        -------
        MPCResidual
        """
        settle = _v.duration("settle", settle)
        sps = _v.integer("samples_per_second", samples_per_second, low=10, high=10**6)
        _v.sample_count("samples_per_second", (self.duration + settle) * sps,
                        hint="(duration + settle) * samples_per_second")
        end = self.duration + settle
        t = np.linspace(0.0, end, int(math.ceil(end * sps)) + 1)
        run = self.simulate(plant, t, rtol=rtol, atol=atol, max_num_steps=1_000_000, **kwargs)
        r = _settle_measure(plant, run.simulation, self.goal, self.duration, end)
        return MPCResidual(r.peak_tip_deflection, r.end_effector_error, r.peak_torque, r.simulation, r.success,
                           run=run)

    def __repr__(self) -> str:
        s = self.settings
        fb = "state" if self.estimator is None else "+".join(self.estimator.settings.outputs)
        return (f"MPC(rate={s.rate:g} Hz, horizon={self.n_horizon} samples, solver={s.solver!r}, "
                f"optimizer model nx={self.optimizer_model.nx}, feedback={fb})")
