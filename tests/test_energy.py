"""Energy conservation and work balance along integrated trajectories.

Integrated with CVODES (Adams, tight tolerances) directly through CasADi, so
the check does not depend on the project's simulator.
"""

import math

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
from flexmanip import ManipulatorParams

TIGHT = {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 10**7,
         "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}


def random_state(model, rng):
    x = np.zeros(model.nx)
    x[model.theta_indices] = rng.uniform(-1.0, 1.0, model.nu)
    x[model.psi_indices] = rng.normal(size=len(model.psi_indices)) * 1e-4
    for idx in model.elastic_indices:
        x[idx] = rng.normal(size=len(idx)) * 1e-3
    x[model.nq:] = rng.normal(size=model.nq) * 0.1
    return x


def test_energy_conserved_without_torque():
    """Paper arm with payload, gravity and stiffening on: 2 s, relative drift <= 1e-7."""
    model = fm.FlexibleManipulator(ManipulatorParams.paper(payload=True))
    x0 = random_state(model, np.random.default_rng(1))
    x = ca.SX.sym("x", model.nx)
    grid = np.linspace(0.0, 2.0, 21)
    F = ca.integrator("F", "cvodes", {"x": x, "ode": model.ode(x, ca.DM.zeros(model.nu))}, 0.0, grid, TIGHT)
    X = np.asarray(F(x0=x0)["xf"])
    E0 = float(model.energy(x0))
    E = np.array([float(model.energy(X[:, k])) for k in range(X.shape[1])])
    assert np.max(np.abs(E - E0)) / abs(E0) <= 1e-7
    assert np.ptp(X[model.theta_indices[0]]) > 0.05  # the arm really moved


def test_energy_change_equals_work_of_torques():
    """E(t) - E(0) = int tau . theta_dot dt, with the work integrated as an extra state."""
    params = ManipulatorParams.paper(payload=False)
    model = fm.FlexibleManipulator(params)
    x = ca.SX.sym("x", model.nx)
    work = ca.SX.sym("work")
    t = ca.SX.sym("t")
    tau = ca.vertcat(2.0 * ca.sin(4 * math.pi * t), ca.cos(6 * math.pi * t))
    theta_dot = x[[model.nq + i for i in model.theta_indices]]
    dae = {"x": ca.vertcat(x, work), "t": t,
           "ode": ca.vertcat(model.ode(x, tau), ca.dot(tau, theta_dot))}
    grid = np.linspace(0.0, 0.5, 11)
    opts = dict(TIGHT, abstol=1e-11, reltol=1e-11)
    F = ca.integrator("F", "cvodes", dae, 0.0, grid, opts)
    x0 = fm.static_equilibrium(model, [-math.pi / 2, 0.0]).x
    out = np.asarray(F(x0=np.concatenate([x0, [0.0]]))["xf"])
    E = np.array([float(model.energy(out[:-1, k])) for k in range(out.shape[1])])
    W = out[-1]
    assert np.max(np.abs(W)) > 0.1  # the torques did real work
    np.testing.assert_allclose(E - float(model.energy(x0)), W, rtol=0, atol=1e-7 * np.max(np.abs(W)))
