"""Prescribed motion: rotating beams against the rotating-frame beam equation.

The reference is the linear boundary-value problem of a beam in a frame that
turns at rate Omega with angular acceleration alpha, solved by
``scipy.integrate.solve_bvp`` (independent of the finite elements)::

    EI w'''' - (T(x) w')' - rho Omega^2 w = q(x),   w(0) = w'(0) = 0,  w''(L) = w'''(L) = 0,

with the centrifugal tension ``T(x)`` of the part beyond ``x`` and the
transverse load ``q``: the centrifugal pull across an offset beam, or the
inertial load ``-rho alpha x`` of a spin-up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_bvp

import flexmanip as fm


def rotating_beam_static(EI, rho, L, omega, load, tension):
    """Solve the rotating-frame static beam equation; returns the scipy solution (y = w, w', w'', w''')."""
    def rhs(x, y):
        w, w1, w2, _ = y
        T, dT = tension(x)
        return np.vstack([w1, w2, y[3], (load(x) + dT * w1 + T * w2 + rho * omega**2 * w) / EI])

    def bc(ya, yb):
        return np.array([ya[0], ya[1], yb[2], yb[3]])    # clamped root, free tip (T(L) = 0)

    x = np.linspace(0.0, L, 201)
    sol = solve_bvp(rhs, bc, x, np.zeros((4, x.size)), tol=1e-10, max_nodes=100000)
    assert sol.success
    return sol


def test_constant_spin_settles_to_the_steady_shape_of_an_offset_beam():
    """Link 2 held at 90 deg to a rigid link 1 spinning at Omega: the centrifugal pull bends it.

    Rotating frame, link 1 along X, link 2 along Y with root at (R, 0): a point
    at (R - w, x) carries the centrifugal force rho Omega^2 (R - w, x), i.e.
    tension T = rho Omega^2 (L^2 - x^2)/2 and transverse load
    q = -rho Omega^2 R + rho Omega^2 w.  At steady state the spin needs no torque
    (angular momentum is constant) and motor 2 holds the centrifugal moment
    about joint 2, rho Omega^2 R int (x - delta(x)) dx, exactly (delta is the
    foreshortening of the deformed link).
    """
    R, L, rho, EI, om = 0.5, 1.0, 1.0, 20.0, 3.0
    link1 = fm.LinkParams(R, 1.0, 1.0, n_elements=0)
    link2 = fm.LinkParams(L, rho, EI, n_elements=3, rayleigh_mass=10.0, rayleigh_stiffness=1e-3)
    model = fm.FlexibleManipulator(fm.ManipulatorParams((link1, link2), (fm.JointParams(), fm.JointParams()),
                                                        gravity=0.0))
    t = np.linspace(0.0, 4.0, 81)
    # a plain callable motion (sampled, quintic-Hermite interpolated: exact for a constant rate)
    res = fm.simulate_motion(model, t, lambda s: ([om * s, math.pi / 2], [om, 0.0], [0.0, 0.0]),
                             rtol=1e-8, atol=1e-10)
    assert res.success, res.message
    assert np.allclose(res["theta1"], om * t) and np.allclose(res["theta2"], math.pi / 2)

    sol = rotating_beam_static(EI, rho, L, om, lambda x: -rho * om**2 * R * np.ones_like(x),
                               lambda x: (rho * om**2 * (L**2 - x**2) / 2, -rho * om**2 * x))
    w_tip = sol.sol(L)[0]
    assert w_tip < -0.02                                   # pushed outwards, ~3 % of L
    tip = res.tip_deflection[:, 1]
    assert np.max(np.abs(tip[:10] - w_tip)) > 0.1 * abs(w_tip)   # it did oscillate at first
    assert tip[-1] == pytest.approx(w_tip, rel=2e-4)             # and settled to the steady shape
    assert np.max(np.abs(tip[-5:] - tip[-1])) < 1e-7

    # torques: none for the steady spin, the centrifugal moment at joint 2
    assert np.max(np.abs(res.u[:, 0])) > 1.0
    assert abs(res.u[-1, 0]) < 1e-6
    xs = np.linspace(0.0, L, 2001)
    slope = sol.sol(xs)[1]
    delta = np.concatenate([[0.0], np.cumsum(0.25 * (slope[1:] ** 2 + slope[:-1] ** 2) * np.diff(xs))])
    axial = xs - delta
    moment = rho * om**2 * R * np.sum(0.5 * (axial[1:] + axial[:-1]) * np.diff(xs))
    assert moment < rho * om**2 * R * L**2 / 2 - 5e-4      # foreshortening matters at this accuracy
    assert res.u[-1, 1] == pytest.approx(moment, abs=2e-5)


KRB = dict(L=10.0, rho=1.2, EI=14000.0, omega_s=6.0, T_s=15.0)


def _krb_model(stiffening):
    link = fm.LinkParams(KRB["L"], KRB["rho"], KRB["EI"], n_elements=3)
    return fm.FlexibleManipulator(fm.ManipulatorParams((link,), (fm.JointParams(),), gravity=0.0,
                                                       stiffening=stiffening))


def test_spin_up_past_the_first_frequency_stays_bounded_with_stiffening():
    """Kane, Ryan & Banerjee (1987): Omega_s = 6 rad/s > omega_1 = 3.80 rad/s of the clamped beam.

    The spin-up is slow (T_s = 15 s, first period 1.65 s), so the tip follows the
    quasi-static solution of the rotating-frame equation under the inertial
    load -rho alpha x, with a small superposed vibration.
    """
    L, rho, EI = KRB["L"], KRB["rho"], KRB["EI"]
    assert 1.875104**2 * math.sqrt(EI / (rho * L**4)) < KRB["omega_s"]
    motion = fm.SmoothSpinUp(KRB["omega_s"], KRB["T_s"])
    t = np.linspace(0.0, 20.0, 161)
    res = fm.simulate_motion(_krb_model(True), t, motion, rtol=1e-5, atol=1e-6)
    assert res.success, res.message
    tip = res.tip_deflection[:, 0]
    assert 0.4 < np.max(np.abs(tip)) < 0.7                 # bounded, ~6 % of L at the peak
    assert np.max(np.abs(tip[t > 16.0])) < 0.02            # and back near zero at the final spin
    for tk in (5.0, 7.5, 10.0, 12.5):
        _, om, al = (v[0] for v in motion(tk))
        sol = rotating_beam_static(EI, rho, L, om, lambda x: -rho * al * x,
                                   lambda x: (rho * om**2 * (L**2 - x**2) / 2, -rho * om**2 * x))
        quasi_static = sol.sol(L)[0]
        # the residual vibration is ~0.006 m here; without tension stiffening the quasi-static
        # tip would be > 10 % (t = 5 s) to infinitely (t >= 7.5 s) larger
        assert abs(np.interp(tk, res.t, tip) - quasi_static) < 0.015, (tk, quasi_static)
    # the torque that realises the spin-up: J_total alpha for a rigid beam, within the deflection effect
    J = rho * L**3 / 3
    _, _, al = (v[0] for v in motion(7.5))
    assert np.interp(7.5, res.t, res.u[:, 0]) == pytest.approx(J * al, rel=0.05)


def test_spin_up_diverges_without_stiffening():
    motion = fm.SmoothSpinUp(KRB["omega_s"], KRB["T_s"])
    t = np.linspace(0.0, 20.0, 161)
    res = fm.simulate_motion(_krb_model(False), t, motion, rtol=1e-5, atol=1e-6)
    assert not res.success and res.status in ("blow_up", "step_failure"), res.status
    assert res.t[-1] < 15.0
    assert np.max(np.abs(res.tip_deflection[:, 0])) > 10 * 0.6      # > 10x the stiffened peak
    # before the rate passes omega_1 (3.80 rad/s at t ~ 8.5 s) both models agree roughly
    stiff = fm.simulate_motion(_krb_model(True), t[t <= 4.0], motion, rtol=1e-5, atol=1e-6)
    k = stiff.t.size
    assert np.allclose(res.tip_deflection[:k, 0], stiff.tip_deflection[:, 0], atol=0.02)


@pytest.mark.parametrize("stiffness", [math.inf, 300.0])
def test_prescribed_torques_reproduce_the_motion_in_forward_simulation(stiffness):
    """Inverse dynamics by simulate_motion, fed back to simulate, gives the motion back."""
    link = fm.LinkParams(0.6, 1.0, 60.0, n_elements=2, hub_radius=0.03, hub_inertia=1e-3,
                         rayleigh_stiffness=2e-3)
    joint = fm.JointParams(stiffness=stiffness, shaft_inertia=2e-3, damping=0.05 if stiffness < math.inf else 0.0)
    model = fm.FlexibleManipulator(fm.ManipulatorParams((link,), (joint,), gravity=9.81))
    motion = fm.QuinticMove(0.0, 1.0, 0.5)
    errors = []
    for n in (301, 601):
        t = np.linspace(0.0, 0.6, n)
        inv = fm.simulate_motion(model, t, motion, rtol=1e-8, atol=1e-10)
        assert inv.success, inv.message
        assert np.allclose(inv["theta1"], [motion(s)[0][0] for s in t])
        assert np.max(np.abs(inv.tip_deflection)) > 5e-3
        if stiffness < math.inf:              # the torsional spring winds up and is free in the DAE
            assert np.max(np.abs(inv["psi1"])) > 1e-4
        fwd = fm.simulate(model, t, inv.u, x0=inv.x[0], rtol=1e-8, atol=1e-10, hold="linear")
        assert fwd.success
        errors.append(np.max(np.abs(fwd["theta1"] - inv["theta1"])))
        assert np.max(np.abs(fwd.tip_deflection - inv.tip_deflection)) < 0.01 * np.max(np.abs(inv.tip_deflection))
    # the only difference is the linear interpolation of the torque: it shrinks with the grid step
    assert errors[1] < errors[0] / 2.5 and errors[1] < 5e-4, errors
