"""Rest-to-rest torque shaping of a flexible arm: the problem.

:class:`RestToRest` says *what* is solved: the arm, rest at the static
equilibrium with shaft angles ``start`` to rest at the static equilibrium with
shaft angles ``goal`` ("at rest": every torsional and elastic coordinate at its
static value, every velocity zero, torque equal to the static holding torque,
gravity included), the move time (fixed or free), the limits on torque, torque
rate and tip deflection, and the objective weights.  How it is solved is
chosen separately, in the manner of rockit:

* a method (:mod:`ocp.methods`): :class:`ocp.Collocation` (the default:
  multiple shooting with Gauss-Legendre collocation on a flexible optimiser
  model, :mod:`ocp.collocation`) or :class:`ocp.SmoothTrajectory` (a smooth
  rigid-arm move, :mod:`ocp.smooth`);
* a solver (:mod:`ocp.solvers`): :class:`ocp.Ipopt` or :class:`ocp.Fatrop`;
* the full-model stage (:mod:`ocp.correction`): every move is checked on the
  full model (:meth:`RestToRest.check`) and corrected there;

and every combination returns one :class:`ocp.OCPSolution`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from flexmanip._validate import angles as _angles
from .correction import FullModelCorrection
from .methods import Method, default_method
from .objectives import TERMS, default_weights
from .solution import OCPSolution
from .solvers import Ipopt, as_solver
from .verification import FullModelCheck, RestMeasure, check_move

__all__ = ["RestToRest"]

def _vec(name: str, value: Any, n: int, positive: bool = False) -> np.ndarray:
    """A number or ``n`` numbers (one per joint), > 0 when ``positive``; ``inf`` means no limit."""
    return _v.real_array(name, value, (n,), finite=False, broadcast_scalar=True,
                         low=0.0 if positive else None, low_inclusive=not positive,
                         shape_text=f"a number or ({n},) (one per joint; inf for no limit)")


class RestToRest:
    """Rest-to-rest move of a flexible arm: start, goal, move time, limits and objective.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm the move is for (the evaluation model).
    start, goal : array_like (N,)
        Shaft angles at rest [rad].
    duration : float
        Move time [s] (> 0); with ``free_time=True`` the initial guess and
        the upper bound ``max_duration`` default to multiples of it.
    intervals : int, optional
        Number of shooting intervals (>= 2).  Default: the fewest that
        resolve the optimiser model's highest mode at the start and goal
        (:func:`ocp.optimizer_model.resolving_intervals`).
    torque_limit : float or array_like (N,)
        ``|tau_i| <= torque_limit_i`` [N m] (> 0; ``inf`` for none).
    torque_rate_limit : float or array_like (N,), optional
        ``|dtau_i/dt| <=`` this [N m/s].
    tip_deflection_limit : float or array_like (N,), optional
        ``|w_tip,i| <=`` this at every node [m] (links with no elastic
        coordinates are unaffected).
    free_time : bool
        Minimise the move time instead of fixing it.  On a flexible arm
        :meth:`solve` then starts from a fast rigid-arm move under the
        same limits (the rigid arm's free-time problem on a coarse grid),
        and, unless ``intervals`` is given, on the grid that resolves the
        optimiser model over that move time: from the unshaped move IPOPT
        crawled and stopped at a worse local optimum (reference problem:
        0.610 s after 118-194 iterations, against 0.542 s in 13).  If that
        fails, from the unshaped move.
    min_duration, max_duration : float, optional
        Bounds on the move time with ``free_time`` (default ``duration/10`` and
        ``3 duration``).
    optimizer_model : FlexibleManipulator or sequence of them, optional
        Model(s) the optimiser integrates.  Default: the floating-frame
        reduction of ``model`` on its shaft angles and its lowest free-shaft
        modes at the start and goal, one per link
        (:func:`ocp.optimizer_model.default_optimizer_model`), on a grid that
        resolves them; ``model`` itself if it is rigid.  A coarser
        model (fewer elements, rigid joints, ``stiffening=False``) is cheaper;
        several models share one torque profile (robust problem, see
        :func:`ocp.robust_rest_to_rest`): the first one must end exactly at
        the goal, the others at rest (elastic/torsional coordinates static,
        velocities zero) at whatever shaft angle they reach.
    degree : int
        Collocation points per interval (default 6; use an even number, see
        :mod:`ocp.transcription`).
    scheme : {"legendre", "radau"}
        Collocation points (default Gauss–Legendre: no numerical damping).
    method : ocp.Collocation or ocp.SmoothTrajectory, optional
        The method :meth:`solve` uses by default (:mod:`ocp.methods`).  An
        :class:`ocp.Collocation` holds the same four settings
        (``optimizer_model``, ``intervals``, ``degree``, ``scheme``) as one
        object; give either it or them.  Another method can also be handed to
        :meth:`solve`.
    effort, smoothness, curvature, deflection, vibration, time_weight : float, optional
        Objective weights (dimensionless, >= 0; the terms are listed in
        :data:`ocp.objectives.TERMS`).  Defaults: 1, 0.1, 1e-3, 0, 1e-2, 1;
        ``effort``, ``smoothness`` and ``curvature`` a thousand times less
        with ``free_time``.  The terms: mean squared torque / limit, mean
        squared torque rate * duration / limit, mean squared torque second
        derivative * duration^2 / limit, mean squared tip deflection /
        nominal deflection, mean squared scaled torsional and elastic
        coordinates and their rates (vibration; it also gives the NLP's
        reduced Hessian curvature), move time / duration.

    Attributes
    ----------
    model, start, goal, duration, torque_limit, torque_rate_limit, tip_deflection_limit, free_time
        The arguments, validated (angles and limits as arrays).
    min_duration, max_duration : float
        Bounds on the move time with ``free_time``.
    weights : dict
        The objective weights by name (``"time"`` for ``time_weight``).
    u_start, u_goal : numpy.ndarray (N,)
        The full model's holding torques at the start and the goal.
    method : ocp.Collocation or ocp.SmoothTrajectory
        The default method of :meth:`solve`.  The method owns its
        transcription: the settings it resolved to (a Collocation's
        ``intervals``) and the models it planned with are a solution's
        ``method`` and ``models``.

    Examples
    --------
    >>> prob = ocp.RestToRest(model, (0, 0), (np.pi / 2, np.pi / 4), 1.0, torque_limit=[20, 10])  # doctest: +SKIP
    >>> sol = prob.solve()                                  # Collocation, IPOPT, corrected   # doctest: +SKIP
    >>> sol = prob.solve(ocp.Fatrop(), method=ocp.Collocation(degree=4))                     # doctest: +SKIP
    >>> sol = prob.solve(method=ocp.SmoothTrajectory())                                      # doctest: +SKIP
    """


    def __init__(
        self,
        model: fm.FlexibleManipulator,
        start: Any,
        goal: Any,
        duration: float,
        intervals: "int | None" = None,
        torque_limit: Any = math.inf,
        *,
        torque_rate_limit: Any = None,
        tip_deflection_limit: Any = None,
        free_time: bool = False,
        min_duration: float | None = None,
        max_duration: float | None = None,
        optimizer_model: Any = None,
        degree: int = 6,
        scheme: str = "legendre",
        method: "Method | None" = None,
        effort: "float | None" = None,
        smoothness: "float | None" = None,
        curvature: "float | None" = None,
        deflection: "float | None" = None,
        vibration: "float | None" = None,
        time_weight: "float | None" = None,
    ) -> None:
        _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
        collocation_settings = (optimizer_model, intervals, degree, scheme)
        if method is not None:
            _v.instance("method", method, Method, what="an ocp.Collocation or ocp.SmoothTrajectory")
            if collocation_settings != (None, None, 6, "legendre"):
                raise ValueError("give either method= or optimizer_model/intervals/degree/scheme, not both")
        self._spec = dict(model=model, start=start, goal=goal, duration=duration, torque_limit=torque_limit,
                          torque_rate_limit=torque_rate_limit, tip_deflection_limit=tip_deflection_limit,
                          free_time=free_time, min_duration=min_duration, max_duration=max_duration,
                          effort=effort, smoothness=smoothness, curvature=curvature, deflection=deflection,
                          vibration=vibration, time_weight=time_weight)
        self.model = model
        nu = model.nu
        self.start = _angles("start", start, nu)
        self.goal = _angles("goal", goal, nu)
        self.duration = _v.duration("duration", duration)
        self.torque_limit = _vec("torque_limit", torque_limit, nu, positive=True)
        self.torque_rate_limit = (None if torque_rate_limit is None
                                  else _vec("torque_rate_limit", torque_rate_limit, nu, positive=True))
        self.tip_deflection_limit = (None if tip_deflection_limit is None
                                     else _vec("tip_deflection_limit", tip_deflection_limit, nu, positive=True))
        self.free_time = _v.boolean("free_time", free_time)
        self.min_duration = self.duration / 10 if min_duration is None else _v.duration("min_duration", min_duration)
        self.max_duration = 3 * self.duration if max_duration is None else _v.duration("max_duration", max_duration)
        if self.free_time and not (0 < self.min_duration <= self.duration <= self.max_duration):
            raise ValueError(f"need 0 < min_duration <= duration <= max_duration, got {self.min_duration}, "
                             f"{self.duration}, {self.max_duration}")
        # the objective's weights (ocp.objectives.TERMS): with a fixed time the effort terms are the
        # objective; with a free time they only regularise the minimum-time objective (1000 times smaller)
        given = {"effort": effort, "smoothness": smoothness, "curvature": curvature, "deflection": deflection,
                 "vibration": vibration, "time_weight": time_weight}
        self.weights = default_weights(self.free_time)
        for term in TERMS:
            if given.get(term.keyword) is not None:
                self.weights[term.weight] = float(_v.real(term.keyword, given[term.keyword], low=0.0))
        # where the full model rests at the start and goal, under its holding torques
        full0 = fm.static_equilibrium(model, self.start)
        full1 = fm.static_equilibrium(model, self.goal)
        self._full_ends = (full0.x, full0.u, full1.x, full1.u)
        self.u_start, self.u_goal = full0.u, full1.u
        for name, u in (("start", self.u_start), ("goal", self.u_goal)):
            if np.any(np.abs(u) > self.torque_limit):
                raise ValueError(f"the static holding torque at {name} {u} exceeds torque_limit {self.torque_limit}")
        self._measure: RestMeasure | None = None
        if method is None:
            optimizer_model, intervals, degree, scheme = collocation_settings
            method = default_method(optimizer_model=optimizer_model, intervals=intervals, degree=degree,
                                    scheme=scheme)
        self.method = method

    # ------------------------------------------------------------------
    # what the methods share
    # ------------------------------------------------------------------
    def replace(self, **changes: Any) -> "RestToRest":
        """A copy of the problem with some of its constructor arguments changed (its method is the default).

        Parameters
        ----------
        **changes
            Constructor arguments of :class:`RestToRest` except the method's
            (``model``, ``start``, ``goal``, ``duration``, the limits,
            ``free_time``, ``min_duration``, ``max_duration`` and the weights).

        Returns
        -------
        RestToRest
        """
        unknown = sorted(set(changes) - set(self._spec))
        if unknown:
            raise TypeError(f"replace() got unknown problem argument(s) {', '.join(unknown)}; allowed: "
                            f"{', '.join(self._spec)}")
        return RestToRest(**{**self._spec, **changes})

    @property
    def rest_measure(self) -> RestMeasure:
        """The full model's rest measure at the goal (:class:`ocp.verification.RestMeasure`; built once)."""
        if self._measure is None:
            self._measure = RestMeasure(self.model, self.goal)
        return self._measure

    def check(self, solution: OCPSolution) -> FullModelCheck:
        """Simulate a solution's move on the full model and measure its rest at the goal.

        Parameters
        ----------
        solution : OCPSolution
            Any move for this problem (its ``profile`` and ``duration``).

        Returns
        -------
        ocp.verification.FullModelCheck
            ``residual`` and the full model's states at the solution's nodes
            (``x_nodes``).
        """
        _v.instance("solution", solution, OCPSolution, what="an OCPSolution")
        _v.move_like("solution", solution)
        return check_move(self.model, self.rest_measure, self._full_ends[0], solution.profile, solution.duration,
                          nodes=solution.t)

    # ------------------------------------------------------------------
    def solve(self, solver: Any = None, *, method: "Method | None" = None,
              correction: "FullModelCorrection | None" = None, warm_start: OCPSolution | None = None,
              compile: "bool | str" = "auto", **removed: Any) -> OCPSolution:
        """Solve the problem with a method and a solver, check the move on the full model and correct it there.

        The problem hands itself to the method (``method.solve(problem,
        solver, correction)``); every method's move is checked on the full
        model, corrected there (:mod:`ocp.correction`) and judged: a
        solution's ``success`` means the full model ends at rest within
        ``correction.rest_tolerance`` (and the limits hold); the optimiser's
        own convergence is in ``optimizer_success`` / ``optimizer_status``.

        Parameters
        ----------
        solver : {"ipopt", "fatrop"} or ocp.Ipopt or ocp.Fatrop, optional
            IPOPT (sparse MUMPS) or fatrop (structure-exploiting Riccati
            interior point); a name takes the solver's default settings, an
            object its own (``ocp.Ipopt(max_iter=100, tol=1e-8, verbose=True,
            options={...})``).  Default: the method's choice
            (``method.default_solver(problem)``; :class:`~ocp.Collocation`:
            fatrop on large fixed-time problems whose stage functions run
            compiled, else IPOPT), and IPOPT again if that one does not
            converge.
        method : ocp.Collocation or ocp.SmoothTrajectory, optional
            How the problem is solved (:mod:`ocp.methods`); default: the
            problem's ``method``.  :class:`~ocp.Collocation`: multiple
            shooting on an optimiser model, corrected by re-solving with a
            moved terminal target; takes every limit, the tip-deflection bound
            and free time.  :class:`~ocp.SmoothTrajectory`: the smooth
            rigid-arm move within the torque (and rate) limits, corrected by
            :func:`ocp.refine` (fixed time, no tip bound; IPOPT only).
        correction : ocp.FullModelCorrection, optional
            The full-model stage: ``rest_tolerance`` and ``max_rounds``
            (default ``FullModelCorrection()``: 1e-7 m, 5 rounds;
            ``max_rounds=0`` checks and judges the move without correcting it).
        warm_start : OCPSolution, optional
            Start from this solution (Collocation; same problem and method: also
            its multipliers, otherwise interpolated onto the grid).
        compile : {"auto", True, False}
            Collocation: evaluate the NLP's stage functions as compiled C
            (:func:`ocp.transcription.compiled_stage_functions`).  True
            compiles them once per problem (cached on disk); "auto" uses them
            if they are cached, and compiles them for large NLPs
            (:attr:`ocp.collocation.CollocationNLP.COMPILE_FROM`); False never.  Without a C compiler (or
            with ``FLEXMANIP_NO_COMPILE=1``) CasADi's VM is used; the iterates
            are the same either way.

        Returns
        -------
        OCPSolution
            Also when the solver fails: the last iterate, its status and the
            names of the violated constraint groups.

        Raises
        ------
        TypeError
            For a keyword ``solve`` no longer takes (``max_iter``, ``tol``,
            ``verbose``, ``options``: give them to the solver object;
            ``correct``, ``rest_tolerance``, ``max_corrections``: to
            ``correction=``), with the call to use instead.
        """
        if removed:
            raise TypeError(_removed_keywords(removed))
        chosen = solver is None
        if not chosen:
            solver = as_solver(solver)
        if correction is None:
            correction = FullModelCorrection()
        _v.instance("correction", correction, FullModelCorrection, what="an ocp.FullModelCorrection or None")
        if warm_start is not None:
            _v.instance("warm_start", warm_start, OCPSolution, what="an OCPSolution or None")
        if compile not in (True, False, "auto") or (isinstance(compile, (int, float)) and not isinstance(compile, bool)):
            raise ValueError(f"compile must be True, False or 'auto', got {compile!r}")
        if method is None:
            method = self.method
        else:
            _v.instance("method", method, Method, what="an ocp.Collocation or ocp.SmoothTrajectory")
        if chosen:
            pick = getattr(method, "default_solver", None)
            solver = as_solver(pick(self, compile=compile)) if callable(pick) else Ipopt()
        sol = method.solve(self, solver, correction, warm_start=warm_start, compile=compile)
        if chosen and not sol.optimizer_success and not isinstance(solver, Ipopt):
            # the method's first choice did not converge: IPOPT, the general solver, from the same start
            again = method.solve(self, Ipopt(), correction, warm_start=warm_start, compile=compile)
            sol = dataclasses.replace(again, message=f"{again.message} (after {solver.name}: {sol.optimizer_status})",
                                      wall_time=again.wall_time + sol.wall_time)
        return sol


#: keywords ``solve`` no longer takes, and the object that holds each setting now
_SOLVER_KEYWORDS = ("max_iter", "tol", "verbose", "options")
_CORRECTION_KEYWORDS = {"correct": None, "rest_tolerance": "rest_tolerance", "max_corrections": "max_rounds"}


def _removed_keywords(given: dict) -> str:
    """The TypeError message for keywords of ``solve`` that were removed or never existed."""
    names = sorted(given)
    solver = {k: given[k] for k in names if k in _SOLVER_KEYWORDS}
    correction = {k: given[k] for k in names if k in _CORRECTION_KEYWORDS}
    unknown = [k for k in names if k not in solver and k not in correction]
    parts = []
    if solver:
        args = ", ".join(f"{k}={v!r}" for k, v in solver.items())
        parts.append(f"solve() takes {', '.join(solver)} no longer: give them to the solver, "
                     f"solve(solver=ocp.Ipopt({args})) or ocp.Fatrop({args})")
    if correction:
        args = {_CORRECTION_KEYWORDS[k]: v for k, v in correction.items() if k != "correct"}
        note = ""
        if correction.get("correct") is False:
            if "max_rounds" in args:
                note = f" (correct=False and max_corrections={args['max_rounds']!r} contradict each other)"
            args["max_rounds"] = 0
        text = ", ".join(f"{k}={v!r}" for k, v in args.items())
        parts.append(f"solve() takes {', '.join(correction)} no longer: give the full-model stage as "
                     f"solve(correction=ocp.FullModelCorrection({text})){note}")
    if unknown:
        parts.append(f"solve() got unexpected keyword argument(s) {', '.join(unknown)}; it takes solver, method, "
                     f"correction, warm_start and compile")
    return "; ".join(parts)
