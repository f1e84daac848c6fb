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
start, goal, T = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0

# optimiser's model: only the low modes (rigid joints, one element per link), EI scaled so that its first
# mode at the goal matches the full model's (the residual is very sensitive to that frequency)
red = p.with_joints(stiffness=math.inf).with_links(n_elements=1)
m_red = fm.FlexibleManipulator(red)
scale = (fm.natural_frequencies(model, fm.static_equilibrium(model, goal).x)[0]
         / fm.natural_frequencies(m_red, fm.static_equilibrium(m_red, goal).x)[0]) ** 2
coarse = fm.FlexibleManipulator(dataclasses.replace(
    red, links=tuple(dataclasses.replace(l, EI=l.EI * scale) for l in red.links)))

problem = ocp.RestToRest(model, start, goal, T, intervals=60, torque_limit=[20.0, 10.0],
                         torque_rate_limit=[100.0, 50.0], optimizer_model=coarse, degree=6)
solution = problem.solve("ipopt")
print(solution)
for name, profile in [("ocp", solution.profile), ("unshaped", ocp.unshaped_move(model, start, goal, T)),
                      ("zvd", ocp.shaped_move(model, start, goal, T, shaper="zvd"))]:
    print(f"{name:9s}", ocp.residual_vibration(model, profile, T, goal=goal).summary())
