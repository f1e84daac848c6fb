"""Rest-to-rest move of the paper arm (horizontal plane) and its residual vibration.

The default call: ``ocp.RestToRest(...).solve()`` optimises on a cheap flexible
model of the arm (shaft angles plus the lowest modes at start and goal), checks
the move on the *full* model (flexible links and joints, 24 states) and
corrects it there until the full model ends at rest.  The comparison with the
smooth move (``solve(method=ocp.SmoothTrajectory())``: a rigid-arm design, refined
on the full model), the unshaped and the ZVD moves is
simulated on the full model.

Run: python -m ocp.examples.rest_to_rest   (under a minute on 2 cores, most of it
in the evaluation simulations at rtol 1e-9)
"""

import dataclasses
import math

import flexmanip as fm
import ocp

p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
model = fm.FlexibleManipulator(p)
start, goal, T = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0

problem = ocp.RestToRest(model, start, goal, T, torque_limit=[20.0, 10.0])
solution = problem.solve()                                  # Collocation, IPOPT, corrected on the full model
print(solution.message)
smooth = problem.solve(method=ocp.SmoothTrajectory())       # the same problem, another method
print(smooth.message)
for name, profile in [("ocp", solution.profile), ("smooth", smooth.profile),
                      ("unshaped", ocp.unshaped_move(model, start, goal, T)),
                      ("zvd", ocp.shaped_move(model, start, goal, T, shaper="zvd"))]:
    print(f"{name:10s}", ocp.residual_vibration(model, profile, T, goal=goal).summary())
