"""Rest-to-rest move of the paper arm (horizontal plane) and its residual vibration.

Two steps: IPOPT shapes the torque within the limits on a rigid model of the
arm (a fraction of a second), then ``ocp.refine`` corrects the torque near the
end of the move until the *full* model (flexible links and joints, 24 states)
ends at rest (a few seconds).  The comparison with the unshaped and ZVD moves
is simulated on the full model, with the smooth move (``ocp.SmoothRestToRest``:
a torque-limited polynomial trajectory of the rigid arm, robust to payload
error; given no rate limit, since its order-6 torque needs 200 N m/s).

Run: python -m ocp.examples.rest_to_rest   (about a minute on 2 cores, most of it
in the evaluation simulations at rtol 1e-9)
"""

import dataclasses
import math

import flexmanip as fm
import ocp

p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
model = fm.FlexibleManipulator(p)
start, goal, T = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0

rigid = fm.FlexibleManipulator(p.with_joints(stiffness=math.inf).with_links(n_elements=0))
problem = ocp.RestToRest(model, start, goal, T, intervals=60, torque_limit=[20.0, 10.0],
                         torque_rate_limit=[100.0, 50.0], optimizer_model=rigid, degree=6)
solution = problem.solve("ipopt")
print(solution)
refined = ocp.refine(problem, solution)
print(refined.message)
smooth = ocp.SmoothRestToRest(model, start, goal, T, torque_limit=[20.0, 10.0]).solve()
print(smooth.message)
for name, profile in [("ocp+refine", refined.profile), ("smooth", smooth.profile), ("unshaped", ocp.unshaped_move(model, start, goal, T)),
                      ("zvd", ocp.shaped_move(model, start, goal, T, shaper="zvd"))]:
    print(f"{name:10s}", ocp.residual_vibration(model, profile, T, goal=goal).summary())
