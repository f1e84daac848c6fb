"""Prototype: fewer full-model correction rounds by an Anderson (secant) update of the terminal target.

:meth:`ocp.RestToRest.solve` corrects a move on the full model by a fixed-point
iteration: after each solve it simulates the full model (:mod:`ocp.verification`)
and moves the optimiser's terminal target by the full model's terminal error
mapped into the optimiser model's coordinates,
``target_{k+1} = target_k - F_k`` with ``F_k = project(x_full(T)) - x_goal``.
Each round is a warm NLP re-solve and a check.

The package now uses ``anderson2-W`` (:func:`ocp.correction.anderson_target`).
This script runs that loop (``ocp.collocation.CollocationNLP.solve``) outside
the package, through the transcription's ``solve_nlp``, the problem's ``check``
and ``ocp.correction.at_rest``, with the target update as a pluggable function
``next_target(history) -> target`` over the history of ``(target, F)`` pairs, on
several problems, and prints the residual after each round and the rounds
needed to reach the default ``rest_tolerance`` (1e-7 m), at most
``max_corrections`` (5) rounds, with the loop's "no progress" stop.

Schemes:

* ``fixed``: the fixed-point step (the package's loop before Anderson mixing).
* ``anderson2``: Anderson mixing (type II, mixing parameter 1) over the last two
  differences, least squares in the optimiser model's raw coordinates.
* ``anderson2-W``: the same with the least squares in the metric of the full
  model's rest measure (:func:`ocp.correction.rest_metric`): the raw coordinates of the
  floating-frame optimiser model are nearly redundant (its free-shaft modes
  contain shaft motion), so raw ``F`` is dominated by velocity combinations
  the full model barely shows (reference problem: ``|F|`` 8e-5 rad/s at a
  residual of 1e-7 m).

Measured (this script, load 2.2-2.4, the minimum time 2.0; corrections to 1e-7 m, None: not within 5):

============================  =====  =========  ===========
problem                       fixed  anderson2  anderson2-W
============================  =====  =========  ===========
reference                     3      3          3
reference in 0.8 s            3      4          3
(0,0) -> (pi/4,-pi/4)         1      1          1
g = 9.81, (-pi/2,0) -> (0,0)  None   5          4
tip bound 0.9 x own peak      3      None       3
minimum time                  None   None       None
one-link 0 -> 1 in 0.5 s      0      0          0
one-link hanging              1      1          1
============================  =====  =========  ===========

``anderson2-W`` is never worse than the fixed point here and turns the
hanging-to-horizontal move under gravity, which the fixed point leaves at
8.3e-6 m after 5 corrections (its contraction is ~0.7 per round there), into a
success after 4 (8.98e-8 m).  Unweighted, Anderson is worse than the fixed
point on two problems (on the tip bound its step raises the residual, 1.26e-7
-> 3.27e-7 m, and the loop stops).  The minimum-time problem (free time; the
rigid-arm guess, then 50 intervals; run separately at load 2.0) stalls at a
floor of 7.7e-7 m with every scheme (1.70e-3, 4.42e-6, 1.30e-6, 8.5e-7,
7.7e-7 m with the fixed point; rounds 4 and 5 gain 10 % and nothing):
presumably what is left there lies outside the optimiser model.  On the
reference problem no scheme saves a round: the first correction takes the residual from 1.93e-4 to 3.66e-7 m,
then each round contracts the part the optimiser model can correct by 0.2-0.3
towards a floor of ~3.7e-8 m that it cannot (modes it leaves out), and round
2 ends at 1.08e-7 m, 8 % above the tolerance, for every scheme: with two
solves the secant knows only the first, large direction (along which the full
model follows the target almost exactly), not the second.  A scalar step
(0.7 or 1.3 times the fixed point's from round 2) and tighter NLP
tolerances in the re-solves (1e-8, 1e-10) did not change round 2 either;
Broyden (J0 = I) needed 4 rounds on the reference problem; filtering ``F`` to
the full model's lowest modes or projecting it in the rest measure's metric
instead of the mass metric changed nothing (the error lies in the modes the
optimiser model has).

Run:  python benchmarks/correction_acceleration.py [problem names...]
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from typing import Callable

import numpy as np

import flexmanip as fm
import ocp
from ocp.correction import anderson_target, at_rest, rest_metric
from ocp.solvers import as_solver

History = list  # [(target (nx_opt,), F (nx_opt,)), ...], the first with target = x_goal
SOLVER = as_solver("ipopt")


# ----------------------------------------------------------------------------- target updates
def fixed_point(history: History) -> np.ndarray:
    """Today's update: ``target - F``.

    Parameters
    ----------
    history : list of (numpy.ndarray, numpy.ndarray)
        ``(target, F)`` of every solve so far.

    Returns
    -------
    numpy.ndarray
        The next terminal target.
    """
    target, F = history[-1]
    return target - F


# the two ported into the package (ocp.correction), used here under their prototype names
measure_metric = rest_metric
anderson = anderson_target


# ----------------------------------------------------------------------------- the loop
def correction_loop(prob: ocp.RestToRest, nlp: "ocp.collocation.CollocationNLP", sol0: ocp.OCPSolution, check0,
                    next_target: Callable[[History], np.ndarray], tol: float = 1e-7,
                    max_corrections: int = 5) -> dict:
    """The correction loop of :meth:`ocp.collocation.CollocationNLP.solve` from its first solve, with ``next_target``.

    Returns the residual after each solve and the number of corrections after
    which the full model was at rest within ``tol`` (None if not).
    """
    mapping = nlp._to_optimizer_coordinates
    x_goal = nlp._ends[0][2]
    nlp._goal_target, nlp._tip_scale = None, np.ones(prob.model.nu)
    history: History = [(x_goal.copy(), mapping(check0.x_end) - x_goal)]
    residuals, sol, check, iterations = [check0.residual], sol0, check0, []
    rounds = 0
    while rounds < max_corrections and not at_rest(prob, check, tol):
        nlp._goal_target = next_target(history)
        if prob.tip_deflection_limit is not None:
            over = check.peak_tip_deflection / prob.tip_deflection_limit
            nlp._tip_scale = nlp._tip_scale / np.maximum(over, 1.0)
        new = nlp.solve_nlp(SOLVER, warm_start=sol)
        rounds += 1
        iterations.append(new.iterations)
        if not new.optimizer_success:
            break
        new_check = prob.check(new)
        history.append((nlp._goal_target.copy(), mapping(new_check.x_end) - x_goal))
        residuals.append(new_check.residual)
        if new_check.residual >= check.residual and at_rest(prob, check, math.inf):
            break                                  # no progress: the loop keeps the better move
        sol, check = new, new_check
    return {"residuals": residuals, "rounds": rounds if at_rest(prob, check, tol) else None,
            "iterations": iterations}


# ----------------------------------------------------------------------------- problems
def problems():
    """(name, constructor) of the problems; the constructors build the RestToRest."""
    p0 = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    paper = fm.FlexibleManipulator(p0)
    paper.compiled
    S, G, lim = (0.0, 0.0), (math.pi / 2, math.pi / 4), [20.0, 10.0]
    yield "reference", lambda: ocp.RestToRest(paper, S, G, 1.0, torque_limit=lim)
    yield "reference in 0.8 s", lambda: ocp.RestToRest(paper, S, G, 0.8, torque_limit=lim)
    yield "(0,0)->(pi/4,-pi/4)", lambda: ocp.RestToRest(paper, S, (math.pi / 4, -math.pi / 4), 1.0, torque_limit=lim)
    grav = fm.FlexibleManipulator(dataclasses.replace(p0, gravity=9.81))
    grav.compiled
    # under gravity, (0,0) -> (pi/2,pi/4) gets a 400-interval grid (minutes per solve): hanging -> horizontal
    yield "g=9.81 (-pi/2,0)->(0,0)", lambda: ocp.RestToRest(grav, (-math.pi / 2, 0.0), (0.0, 0.0), 1.0,
                                                           torque_limit=lim)

    def tip_bound():
        # 80 % of the unshaped move's peak does not bind the default move; 90 % of its own peak does
        own = ocp.RestToRest(paper, S, G, 1.0, torque_limit=lim).solve().check.peak_tip_deflection
        return ocp.RestToRest(paper, S, G, 1.0, torque_limit=lim, tip_deflection_limit=0.9 * own)

    yield "tip bound 0.9 x own peak", tip_bound
    yield "minimum time", lambda: ocp.RestToRest(paper, S, G, 1.0, torque_limit=lim, free_time=True)
    pl = fm.ManipulatorParams.paper(payload=True)
    pl = dataclasses.replace(pl, links=pl.links[:1], joints=pl.joints[:1], gravity=0.0).with_joints(
        stiffness=math.inf)
    one = fm.FlexibleManipulator(pl)                     # tests/conftest.py's one_link_arm
    yield "one-link 0->1 in 0.5 s", lambda: ocp.RestToRest(one, [0.0], [1.0], 0.5, torque_limit=20.0)
    hang = fm.FlexibleManipulator(dataclasses.replace(pl, gravity=9.81))
    yield "one-link hanging", lambda: ocp.RestToRest(hang, [-math.pi / 2], [-math.pi / 2 + 1.0], 0.5,
                                                     torque_limit=20.0)


def main() -> None:
    only = sys.argv[1:]
    table = []
    for name, make in problems():
        if only and name not in only:
            continue
        prob = make()
        nlp = prob.method.transcribe(prob)
        warm = None
        if prob.free_time:
            # as CollocationNLP.solve: a rigid-arm minimum-time move, then the problem on the grid for its time
            warm = nlp._rigid_minimum_time(SOLVER, "auto")
            T = float(np.clip(warm.duration, prob.min_duration, prob.max_duration))
            if nlp._grid_from_duration and abs(T - prob.duration) > 0.05 * prob.duration:
                method = dataclasses.replace(nlp.method, intervals=None)
                prob = prob.replace(duration=T, min_duration=prob.min_duration, max_duration=prob.max_duration)
                nlp = method.transcribe(prob)
        nlp._goal_target, nlp._tip_scale = None, np.ones(prob.model.nu)
        sol0 = nlp.solve_nlp(SOLVER, warm_start=warm)
        check0 = prob.check(sol0)
        W = measure_metric(prob.rest_measure, nlp.models[0])
        schemes = {"fixed": fixed_point, "anderson2": lambda h: anderson(h),
                   "anderson2-W": lambda h, W=W: anderson(h, W)}
        print(f"== {name}: {nlp.intervals} intervals, optimiser nq {nlp.models[0].nq}, first residual "
              f"{check0.residual:.3e} m (load {os.getloadavg()[0]:.2f})", flush=True)
        row = [name]
        for s, f in schemes.items():
            r = correction_loop(prob, nlp, sol0, check0, f)
            row.append(r["rounds"])
            print(f"  {s:12s} corrections to 1e-7 m: {r['rounds']}; residual per solve "
                  f"{np.array2string(np.array(r['residuals']), precision=2)} m; re-solve iterations "
                  f"{r['iterations']}", flush=True)
        table.append(row)
    print("\ncorrections to 1e-7 m (None: not within 5)")
    print(f"{'problem':28s} {'fixed':>6s} {'anderson2':>10s} {'anderson2-W':>12s}")
    for name, *rounds in table:
        print(f"{name:28s} " + " ".join(f"{str(r):>{w}s}" for r, w in zip(rounds, (6, 10, 12))))


if __name__ == "__main__":
    main()
