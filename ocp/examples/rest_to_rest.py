"""Rest-to-rest move of the paper arm (horizontal plane) and its residual vibration.

Run: python -m ocp.examples.rest_to_rest   (a few minutes on 2 cores: the evaluation
simulations on the full 24-state model at rtol 1e-9 dominate)
"""

import dataclasses
import math

import flexmanip as fm
import ocp

p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
model = fm.FlexibleManipulator(p)
coarse = fm.FlexibleManipulator(dataclasses.replace(p, stiffening=False))   # optimiser's model
start, goal, T = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0

problem = ocp.RestToRest(model, start, goal, T, intervals=50, torque_limit=[20.0, 10.0], optimizer_model=coarse,
                         degree=4)
solution = problem.solve("ipopt")
print(solution)
for name, profile in [("ocp", solution.profile), ("unshaped", ocp.unshaped_move(model, start, goal, T)),
                      ("zvd", ocp.shaped_move(model, start, goal, T, shaper="zvd"))]:
    print(f"{name:9s}", ocp.residual_vibration(model, profile, T, goal=goal).summary())
