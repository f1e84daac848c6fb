"""Hostile input to every public function: a clear TypeError/ValueError that names the argument.

Each public function of flexmanip and of the ocp modules ``baselines``,
``evaluation`` and ``robust`` is called with a valid baseline in which one
argument is replaced by a bad value of the kind that argument must refuse:

* real numbers: bool, str, complex, NaN, lists, too large for a float (and,
  where the range says so, zero, negatives, infinity);
* integers: bool, floats (even 3.0), str;
* arrays of a documented shape: a column (n, 1) instead of (n,), a wrong
  length, complex, bools, strings, NaN, object arrays, ragged lists;
* times: too few, repeated, decreasing, strings, bools, 2-D, NaN;
* bools, choices, callables and paths: the usual impostors (1 for True, an
  int for a path: ``from_toml(1)`` once closed stdout).

The expected error is a ``TypeError`` or ``ValueError`` (or its documented
subclass, e.g. :class:`flexmanip.ResultFileError`) whose message contains the
argument's name.  A one-link, one-element arm on CasADi's VM keeps the whole
file to seconds; nothing long is integrated.  The last part checks the
"success reported on nonsense" cases and foreign result files.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import sys

import numpy as np
import pytest

import flexmanip as fm
import ocp
from flexmanip import cli, plotting, plotting_modes

# --------------------------------------------------------------------------
# the arm and a few valid objects
# --------------------------------------------------------------------------
LINK = fm.LinkParams(length=0.5, mass_per_length=1.4, EI=270.0, n_elements=1)
PARAMS = fm.ManipulatorParams.uniform(1, LINK, fm.JointParams(), fm.Payload())
MODEL = fm.FlexibleManipulator(PARAMS, compile=False)
NX, NU = MODEL.nx, MODEL.nu            # 8, 1
T = np.linspace(0.0, 0.004, 3)


def _result():
    return fm.simulate(MODEL, T)


RES = _result()
MODAL = fm.modal_analysis(MODEL, lock_motors=True)
CASE = fm.paper_cases()["equal"]
SHAPER = ocp.shaper("zvd", 40.0)
PROFILE = fm.Constant(0.0)

# --------------------------------------------------------------------------
# bad values by kind
# --------------------------------------------------------------------------
NOT_REAL = [True, np.bool_(False), "1.0", 1j, np.complex128(1.0), [1.0], math.nan, 10**400]
NOT_REAL_REQUIRED = NOT_REAL + [None]
NOT_POSITIVE = [0.0, -1.0, math.inf]
NOT_INT = [True, np.bool_(True), 2.5, 3.0, np.float64(3.0), "3", None, [1]]
NOT_BOOL = [1, 0, 1.0, "True", None, np.int64(1)]
NOT_CALLABLE = [3, "f", [1]]
NOT_PATH = [1, True, None, b"file.npz", 3.5]
NOT_CHOICE = ["bogus", 1, True, None]


def not_array(n):
    """Bad values for a real array of shape (n,)."""
    bad = [np.zeros((n, 1)), np.zeros((1, n)) if n > 1 else np.zeros((1, 1, 1)), np.zeros(n + 1),
           np.zeros(n) + 1j, [True] * n, ["a"] * n, np.full(n, np.nan), "abc",
           np.array([None] * n, dtype=object), [[0.0], [0.0, 0.0]], np.full(n, np.inf)]
    if n % 2 == 0:
        bad.append(np.zeros((2, n // 2)))
    return bad


NOT_TIMES = [[0.0], [0.0, 0.0], [1.0, 0.0], ["0", "1"], [False, True], [[0.0, 1.0]], [0.0, math.nan],
             np.array([0.0, 1j]), "01", np.zeros((2, 2)), None]


# --------------------------------------------------------------------------
# the table: (id, call, baseline kwargs, argument, bad values, name in the message)
# --------------------------------------------------------------------------
SPECS: list[tuple] = []


def spec(fid, call, base, arg, bad, name=None):
    SPECS.append((fid, call, base, arg, list(bad), name or arg))


# simulate / simulate_motion
sim = lambda **k: fm.simulate(MODEL, **k)
mot = lambda **k: fm.simulate_motion(MODEL, **k)
for fid, call, base in (("simulate", sim, {"t": T}),
                        ("simulate_motion", mot, {"t": T, "motion": fm.SmoothSpinUp(1.0, 1.0)})):
    spec(fid, call, base, "t", NOT_TIMES)
    spec(fid, call, base, "x0", not_array(NX))
    spec(fid, call, base, "rtol", NOT_REAL + NOT_POSITIVE)
    spec(fid, call, base, "atol", NOT_REAL + NOT_POSITIVE)
    spec(fid, call, base, "max_step", NOT_REAL + [0.0, -1.0])
    spec(fid, call, base, "max_num_steps", NOT_INT[:-2] + [0, -5])
    spec(fid, call, base, "max_state", NOT_REAL + [0.0, -1.0])
    spec(fid, call, base, "max_deflection", NOT_REAL + [0.0, -1.0])
    spec(fid, call, base, "integrator", NOT_CHOICE + ["CVODES"])
    spec(fid, call, base, "chunks", [True, 2.5, "2", 0, -1])
    spec(fid, call, base, "progress", NOT_CALLABLE)
    for opt in ("grid", "t0", "tf", "output_t0", "abstol", "reltol", "max_step_size", "bogus_option"):
        spec(fid, call, {**base, opt: [0.0, 1.0] if opt == "grid" else 1e-6}, opt, [None], opt)
spec("simulate", sim, {"t": T}, "torque", [np.zeros((T.size, 2)), np.zeros((T.size + 1, 1)), "abc", True,
                                           np.zeros((T.size, 1)) + 1j, [[True]] * T.size, 1j,
                                           fm.Sine([1.0, 1.0], 1.0)])
spec("simulate", sim, {"t": T}, "hold", NOT_CHOICE)
spec("simulate_motion", mot, {"t": T}, "motion", [3.0, "spin", fm.Constant(1.0),
                                                  fm.QuinticMove([0.0, 0.0], [1.0, 1.0], 1.0)])

# states and equilibria
spec("rest_state", lambda **k: fm.rest_state(MODEL, **k), {}, "theta", not_array(NU) + [0.0])
spec("model.rest_state", lambda **k: MODEL.rest_state(**k), {}, "theta", not_array(NU) + [0.0])
spec("equilibrium_state", lambda **k: fm.equilibrium_state(MODEL, **k), {}, "theta", not_array(NU))
se = lambda **k: fm.static_equilibrium(MODEL, **k)
spec("static_equilibrium", se, {}, "theta", not_array(NU))
spec("static_equilibrium", se, {}, "tol", NOT_REAL + NOT_POSITIVE)
spec("static_equilibrium", se, {}, "max_iter", NOT_INT[:-2] + [0])
for fid, call in (("rest_state", fm.rest_state), ("static_equilibrium", fm.static_equilibrium),
                  ("linearize", fm.linearize), ("natural_frequencies", fm.natural_frequencies),
                  ("modal_analysis", fm.modal_analysis), ("simulate", lambda m: fm.simulate(m, T))):
    spec(fid, lambda c=call, **k: c(**k), {}, "model", ["arm", PARAMS, None, 3])

# linearisation and modes
lin = lambda **k: fm.linearize(MODEL, **k)
spec("linearize", lin, {}, "x", not_array(NX))
spec("linearize", lin, {"x": np.zeros(NX)}, "u", not_array(NU))
ma = lambda **k: fm.modal_analysis(MODEL, **k)
nf = lambda **k: fm.natural_frequencies(MODEL, **k)
for fid, call in (("modal_analysis", ma), ("natural_frequencies", nf)):
    spec(fid, call, {}, "x", not_array(NX))
    spec(fid, call, {"x": np.zeros(NX)}, "u", not_array(NU))
    spec(fid, call, {}, "lock_motors", NOT_BOOL)
    spec(fid, call, {}, "spin_rate", NOT_REAL)
    spec(fid, call, {}, "zero_tol", NOT_REAL + [-0.1, 1.0, 2.0])
    spec(fid, call, {}, "rigid_tol", NOT_REAL + [-0.1, 1.0])
    spec(fid, call, {}, "tol", NOT_REAL + NOT_POSITIVE)
    spec(fid, call, {}, "max_iter", NOT_INT[:-2] + [0])
    spec(fid, call, {}, "n_modes", NOT_INT[:-2] + [0])
spec("ModalResult.table", lambda **k: MODAL.table(**k), {}, "n_modes", NOT_INT[:-2] + [0, -1])
pms = lambda **k: plotting_modes.plot_mode_shapes(MODAL, **k)
spec("plot_mode_shapes", pms, {}, "modes", ["two", [0.5], [True], 0, [99], 2.5])
spec("plot_mode_shapes", pms, {}, "scale", NOT_REAL + NOT_POSITIVE)
spec("plot_mode_shapes", pms, {}, "ncols", NOT_INT[:-2] + [0])
spec("plot_mode_shapes", pms, {}, "show_shares", NOT_BOOL)
spec("plot_mode_shapes", pms, {}, "axes", ["ax", [1, 2]])
spec("plot_mode_shapes", lambda **k: plotting_modes.plot_mode_shapes(**k), {}, "result", [RES, "modes", None])
spec("mode_displacement", lambda **k: plotting_modes.mode_displacement(MODAL, **k), {}, "mode",
     [True, 0.5, "0", -1, 99])

# parameters
for cls, fields in ((fm.LinkParams, {"length": 0.5, "mass_per_length": 1.4, "EI": 270.0}),
                    (fm.JointParams, {}), (fm.Payload, {})):
    names = [f.name for f in dataclasses.fields(cls)]
    for name in names:
        bad = list(NOT_REAL_REQUIRED)
        if name == "n_elements":
            bad = NOT_INT[:-1] + [-1]
        elif name in ("length", "mass_per_length", "EI"):
            bad += NOT_POSITIVE
        elif name == "stiffness":
            bad += [0.0, -1.0, -math.inf]
        else:
            bad += [-1.0]
        spec(cls.__name__, lambda c=cls, f=fields, **k: c(**{**f, **k}), {}, name, bad, f"{cls.__name__}.{name}")
mp = lambda **k: fm.ManipulatorParams(**{"links": (LINK,), "joints": (fm.JointParams(),), **k})
spec("ManipulatorParams", mp, {}, "gravity", NOT_REAL_REQUIRED + [math.inf], "ManipulatorParams.gravity")
spec("ManipulatorParams", mp, {}, "stiffening", NOT_BOOL, "ManipulatorParams.stiffening")
spec("ManipulatorParams", mp, {}, "tip_slope_coupling", NOT_BOOL, "ManipulatorParams.tip_slope_coupling")
spec("ManipulatorParams", mp, {}, "links", ["link", (), (1.0,), LINK, {"a": 1}], "ManipulatorParams.links")
spec("ManipulatorParams", mp, {}, "joints", ["joint", (1.0,), (), fm.JointParams()], "joints")
spec("ManipulatorParams", mp, {}, "payload", [1.0, None, "p"], "ManipulatorParams.payload")
spec("ManipulatorParams.paper", lambda **k: fm.ManipulatorParams.paper(**k), {}, "payload", NOT_BOOL)
spec("ManipulatorParams.paper", lambda **k: fm.ManipulatorParams.paper(**k), {}, "n_elements", NOT_INT[:-2] + [-1])
uni = lambda **k: fm.ManipulatorParams.uniform(**{"n_links": 1, "link": LINK, "joint": fm.JointParams(), **k})
spec("ManipulatorParams.uniform", uni, {}, "n_links", NOT_INT[:-2] + [0])
spec("ManipulatorParams.uniform", uni, {}, "link", [fm.JointParams(), "link", None])
spec("ManipulatorParams.uniform", uni, {}, "joint", [LINK, "joint", None])
spec("ManipulatorParams.uniform", uni, {}, "payload", [1.0, "p"])
spec("ManipulatorParams.uniform", uni, {}, "gravity", NOT_REAL_REQUIRED)
spec("ManipulatorParams.uniform", uni, {}, "links", [(LINK,)])
spec("with_links", lambda **k: PARAMS.with_links(**k), {}, "EI", NOT_REAL + [-1.0])
spec("with_links", lambda **k: PARAMS.with_links(**k), {}, "stiffness", [1.0])
spec("with_joints", lambda **k: PARAMS.with_joints(**k), {}, "stiffness", NOT_REAL + [0.0])
spec("with_joints", lambda **k: PARAMS.with_joints(**k), {}, "EI", [1.0])
spec("from_toml", lambda **k: fm.ManipulatorParams.from_toml(**k), {}, "path", NOT_PATH + [""])
spec("to_toml", lambda **k: PARAMS.to_toml(**k), {}, "path", NOT_PATH[:2] + [b"x.toml"])
spec("from_dict", lambda **k: fm.ManipulatorParams.from_dict(**k), {}, "data", [1, "links", None, [1]])

# profiles and motions
for cls, args in ((fm.Sine, {"amplitude": 1.0, "frequency": 1.0}), (fm.Step, {"value": 1.0}),
                  (fm.Constant, {"value": 1.0})):
    for name in [f.name for f in dataclasses.fields(cls) if f.init]:
        bad = [b for b in NOT_REAL if not isinstance(b, list)] + [np.zeros((2, 1)), np.zeros(0), [1.0, "a"], np.inf]
        if name == "frequency":
            bad = bad + [-1.0]
        spec(cls.__name__, lambda c=cls, a=args, **k: c(**{**a, **k}), {}, name, bad, f"{cls.__name__}.{name}")
for cls in (fm.PiecewiseConstant, fm.PiecewiseLinear):
    pw = lambda c=cls, **k: c(**{"times": [0.0, 1.0], "values": [0.0, 1.0], **k})
    spec(cls.__name__, pw, {}, "times", [[1.0, 0.0], [0.0, 0.0], ["a", "b"], [True, False], np.zeros((2, 1)),
                                         [0.0, np.nan], "ab"], f"{cls.__name__}.times")
    spec(cls.__name__, pw, {}, "values", [[0.0], [0.0, 1.0, 2.0], [0.0, np.nan], [0.0, 1j], [True, False],
                                          ["a", "b"], np.zeros((2, 1, 1)), np.zeros((3, 1))], f"{cls.__name__}.values")
pwc = lambda **k: fm.PiecewiseCubic(**{"times": [0.0, 1.0], "values": [0.0, 1.0], "slopes": [0.0, 0.0], **k})
spec("PiecewiseCubic", pwc, {}, "times", [[1.0, 0.0], [0.0, 0.0], ["a", "b"], [True, False], np.zeros((2, 1)),
                                         [0.0, np.nan], "ab"], "PiecewiseCubic.times")
for name in ("values", "slopes"):
    spec("PiecewiseCubic", pwc, {}, name, [[0.0], [0.0, 1.0, 2.0], [0.0, np.nan], [0.0, 1j], [True, False],
                                           ["a", "b"], np.zeros((2, 1, 1)), np.zeros((3, 1))], f"PiecewiseCubic.{name}")
spec("PiecewiseCubic", pwc, {"values": np.zeros((2, 2))}, "slopes", [np.zeros((2, 1))], "PiecewiseCubic.slopes")
ssu = lambda **k: fm.SmoothSpinUp(**{"omega_s": 1.0, "T_s": 1.0, **k})
spec("SmoothSpinUp", ssu, {}, "omega_s", NOT_REAL_REQUIRED + [np.inf], "SmoothSpinUp.omega_s")
spec("SmoothSpinUp", ssu, {}, "T_s", NOT_REAL_REQUIRED + NOT_POSITIVE, "SmoothSpinUp.T_s")
spec("SmoothSpinUp", ssu, {}, "n_joints", NOT_INT[:-1] + [0], "SmoothSpinUp.n_joints")
spec("SmoothSpinUp", ssu, {}, "joint", NOT_INT[:-1] + [-1, 1], "SmoothSpinUp.joint")
spec("SmoothSpinUp", ssu, {}, "theta0", NOT_REAL[:5] + [math.nan, np.zeros(3), np.zeros((1, 1))], "SmoothSpinUp.theta0")
qm = lambda **k: fm.QuinticMove(**{"start": 0.0, "end": 1.0, "duration": 1.0, **k})
spec("QuinticMove", qm, {}, "start", NOT_REAL[:5] + [math.nan, np.zeros((1, 1)), [0.0, "a"]], "QuinticMove.start")
spec("QuinticMove", qm, {}, "end", NOT_REAL[:5] + [math.nan, np.zeros((1, 1))], "QuinticMove.end")
spec("QuinticMove", qm, {}, "duration", NOT_REAL_REQUIRED + NOT_POSITIVE, "QuinticMove.duration")
spec("QuinticMove", qm, {}, "t0", NOT_REAL_REQUIRED + [np.inf], "QuinticMove.t0")
for fid, prof in (("Sine()", fm.Sine(1.0, 1.0)), ("Constant()", PROFILE), ("Step()", fm.Step(1.0)),
                  ("PiecewiseLinear()", fm.PiecewiseLinear([0.0, 1.0], [0.0, 1.0])),
                  ("PiecewiseCubic()", fm.PiecewiseCubic([0.0, 1.0], [0.0, 1.0], [0.0, 0.0])),
                  ("SmoothSpinUp()", fm.SmoothSpinUp(1.0, 1.0))):
    spec(fid, lambda p=prof, **k: p(**k), {}, "t", [True, "0.5", 1j, None, [0.5], math.nan])
spec("profile.sample", lambda **k: fm.Sine(1.0, 1.0).sample(**k), {}, "t",
     ["ab", [True, False], np.zeros((2, 2)), [0.0, 1j]])
spec("profile.broadcast", lambda **k: fm.Sine(1.0, 1.0).broadcast(**k), {}, "nu", NOT_INT[:-2] + [0])
ap = lambda **k: fm.as_profile(**{"torque": None, "t": T, "nu": 1, **k})
spec("as_profile", ap, {}, "hold", NOT_CHOICE)
spec("as_profile", ap, {}, "t", [[1.0, 0.0], ["a"], [True], np.zeros((2, 2))])
spec("as_profile", ap, {}, "nu", NOT_INT[:-2] + [0])
spec("as_profile", ap, {}, "torque", [True, 1j, "abc", np.zeros((T.size, 2)), [[1.0], [2.0]], [True] * T.size])

# results
SR = lambda **k: fm.SimulationResult(**{"t": RES.t, "x": RES.x, "u": RES.u, "state_names": RES.state_names, **k})
spec("SimulationResult", SR, {}, "t", [RES.t[::-1], RES.t.reshape(-1, 1), np.zeros(RES.t.size + 1),
                                      RES.t + 1j, ["a"] * RES.t.size, np.full(RES.t.size, np.nan)])
spec("SimulationResult", SR, {}, "x", [RES.x.ravel(), RES.x.T, RES.x[:, :-1], RES.x + 1j, RES.x[:-1]])
spec("SimulationResult", SR, {}, "u", [RES.u.ravel(), RES.u[:-1], RES.u + 1j, RES.u.astype(bool)])
spec("SimulationResult", SR, {}, "state_names", ["theta1", [1, 2], RES.state_names[:-1],
                                                 RES.state_names[:-1] + ["theta1"]], "state_names")
spec("SimulationResult", SR, {}, "success", NOT_BOOL)
spec("SimulationResult", SR, {"x": np.full_like(RES.x, np.nan)}, "success", [True], "success=True")
spec("SimulationResult", SR, {}, "status", [1, None])
spec("SimulationResult", SR, {}, "message", [1, None])
spec("SimulationResult", SR, {}, "stats", [1, "s", [1]])
spec("SimulationResult", SR, {}, "metadata", [1, "s"])
spec("SimulationResult", SR, {}, "params", [1, "p", LINK])
spec("SimulationResult.load", lambda **k: fm.SimulationResult.load(**k), {}, "path", NOT_PATH + ["run.mat"])
spec("SimulationResult.save", lambda **k: RES.save(**k), {}, "path", NOT_PATH + ["run.mat"])
spec("SimulationResult.centerline", lambda **k: RES.centerline(**k), {}, "k", [True, 0.5, "0", None, 99, -99])
spec("SimulationResult[]", lambda **k: RES[k["name"]], {}, "name", [0, 1.5, None, ("t",)], "column")

# sweep
sw = lambda **k: fm.sweep(**{"base": PARAMS, "grid": {"gravity": [0.0]}, "progress": False, **k})
spec("sweep", sw, {}, "base", [LINK, "p", None])
spec("sweep", sw, {}, "grid", [{}, {"gravity": 1.0}, {"gravity": "ab"}, [1]])
spec("sweep", sw, {}, "grid", [{"joint.stiffness": [1.0]}, {"links[3].EI": [1.0]}, {"payload": [1.0]}],
     "sweep key")
spec("sweep", sw, {"grid": None}, "samples", [[], [1], "ab", None], "samples")
spec("sweep", sw, {}, "evaluate", NOT_CALLABLE)
spec("sweep", sw, {}, "t", NOT_TIMES[:-1])
spec("sweep", sw, {}, "x0", ["resting", "eq"])
spec("sweep", sw, {}, "simulate_kwargs", [1, "rtol", {"rtoll": 1e-6}, {"t": [0, 1]}, {"grid": [0, 1]},
                                          {"x0": None}])
spec("sweep", sw, {}, "n_workers", NOT_INT[:-2] + [0])
spec("sweep", sw, {}, "progress", NOT_BOOL)
spec("sweep", sw, {}, "compile", [1, 0, "yes", None])
spec("sweep", sw, {}, "client", [1, "dask"])
cs = lambda **k: fm.Case(**{"index": 0, "values": {}, "params": PARAMS, **k})
spec("Case", cs, {}, "index", [True, 1.5, "0", -1])
spec("Case", cs, {}, "values", [1, "v", [("a", 1)]])
spec("Case", cs, {}, "params", [LINK, None])
spec("Case", cs, {}, "compile", [1, "yes", None])
spec("SweepTable.to_csv", lambda **k: fm.SweepTable([], []).to_csv(**k), {}, "path", NOT_PATH[:2])
spec("SweepTable[]", lambda **k: fm.SweepTable([], [])[k["column"]], {}, "column", [1, None])

# plotting and animation
for fid, fn in (("plot_torques", plotting.plot_torques), ("plot_angles", plotting.plot_angles),
                ("plot_velocities", plotting.plot_velocities),
                ("plot_tip_deflections", plotting.plot_tip_deflections)):
    spec(fid, lambda f=fn, **k: f(**{"res": RES, **k}), {}, "res", [MODAL, "res", None, RES.x])
    spec(fid, lambda f=fn, **k: f(**{"res": RES, **k}), {}, "ax", ["ax", 1, [1]])
    spec(fid, lambda f=fn, **k: f(**{"res": RES, **k}), {}, "title", [1, ["t"]])
spec("plot_angles", lambda **k: plotting.plot_angles(RES, **k), {}, "relative", NOT_BOOL)
spec("plot_torsion", lambda **k: plotting.plot_torsion(RES, **k), {}, "joint", [True, 1.5, "1", 0, 5])
spec("plot_torsion", lambda **k: plotting.plot_torsion(RES, **k), {}, "axes", ["ax", [1, 2], [1]])
pc = lambda **k: plotting.plot_configuration(**{"model": MODEL, "res": RES, **k})
spec("plot_configuration", pc, {}, "model", [PARAMS, "m", None])
spec("plot_configuration", pc, {}, "res", [MODAL, "r", None])
spec("plot_configuration", pc, {}, "times", [True, 0, "ab", [True], [1j], [np.nan], [5.0], np.zeros((2, 2))])
spec("plot_configuration", pc, {}, "exaggeration", NOT_REAL + NOT_POSITIVE)
spec("plot_configuration", pc, {}, "ax", ["ax", 1])
spec("plot_overview", lambda **k: plotting.plot_overview(**{"model": MODEL, "res": RES, **k}), {},
     "exaggeration", NOT_REAL + NOT_POSITIVE)
spec("plot_overview", lambda **k: plotting.plot_overview(**{"model": MODEL, "res": RES, **k}), {}, "title", [1])
spec("exaggerated_state", lambda **k: plotting.exaggerated_state(**{"model": MODEL, "x": RES.x[0],
                                                                   "factor": 2.0, **k}),
     {}, "factor", NOT_REAL + NOT_POSITIVE)
spec("exaggerated_state", lambda **k: plotting.exaggerated_state(**{"model": MODEL, "x": RES.x[0],
                                                                   "factor": 2.0, **k}),
     {}, "x", not_array(NX))
spec("auto_exaggeration", lambda **k: plotting.auto_exaggeration(MODEL, RES, **k), {}, "fraction",
     NOT_REAL + NOT_POSITIVE)
spec("save_figure", lambda **k: plotting.save_figure(**{"fig_or_ax": "fig", "path": "x.png", **k}), {},
     "fig_or_ax", ["fig"])
an = lambda **k: fm.animate(**{"model": MODEL, "res": RES, "path": "never_written.gif", **k})
spec("animate", an, {}, "path", NOT_PATH + ["anim.avi"])
spec("animate", an, {}, "fps", NOT_INT[:-2] + [0, 101])
spec("animate", an, {}, "max_frames", NOT_INT[:-2] + [1])
spec("animate", an, {}, "trace", NOT_BOOL)
spec("animate", an, {}, "dpi", NOT_REAL + NOT_POSITIVE)
spec("animate", an, {}, "exaggeration", NOT_REAL + NOT_POSITIVE)
spec("animate", an, {}, "res", [MODAL, "r"])

spec("animate", an, {}, "ax", ["ax", 1, [1]])
spec("plot_overview", lambda **k: plotting.plot_overview(**{"model": MODEL, "res": RES, **k}), {}, "fig",
     ["fig", 1, [1], RES])
spec("plot_overview", lambda **k: plotting.plot_overview(**{"model": MODEL, "res": RES, **k}), {}, "res",
     [MODAL, "r", None])

# tables (pandas)
spec("SimulationResult.to_pandas", lambda **k: RES.to_pandas(**k), {}, "derived", NOT_BOOL)
stp = lambda **k: fm.SweepTable(**{"rows": [], "keys": [], **k}).to_pandas()
spec("SweepTable.to_pandas", stp, {}, "rows", [1, "rows", None, [1], [{"a": 1}], {"case": 0}])
spec("SweepTable.to_pandas", stp, {}, "keys", ["ab", None, 1, [1], [b"k"]])

# command-line angles (argparse type, also a ValueError for a direct call)
spec("cli.angle", lambda **k: cli.angle(**k), {}, "text",
     [1.5, 0, True, None, b"90deg", ["90deg"], np.float64(1.0), "ninety", "90 degrees", "nan", "infdeg", "",
      "1e400", "deg", "1.5 rad rad", "--1"])

# ocp.plotting: the move comparison
from ocp import plotting as _oplot  # noqa: E402

RV = ocp.residual_vibration(MODEL, PROFILE, 0.01, settle=0.01)
cm = lambda **k: _oplot.compare_moves(**{"results": {"a": RV}, **k})
spec("compare_moves", cm, {}, "results", [{}, [RV], RV, "rv", None, {"a": 1.0}, {1: RV}, {"a": RES}])
spec("compare_moves", cm, {}, "goal", not_array(NU) + [[0.0, 0.0]])
spec("compare_moves", cm, {}, "link", NOT_INT[:-2] + [0, 2, -2])
spec("compare_moves", cm, {}, "reference", ["nope", 1, True])
spec("compare_moves", cm, {}, "fig", ["fig", 1, [1], RES])
spec("compare_moves", cm, {}, "title", [1, ["t"]])
spec("compare_moves", cm, {}, "floor", NOT_REAL + NOT_POSITIVE)
spec("compare_moves", cm, {}, "envelope", NOT_REAL + [-1.0, math.inf])
sd = lambda **k: _oplot.settle_deflection(**{"result": RV, **k})
spec("settle_deflection", sd, {}, "result", [RES, None, "rv", {"a": RV}])
spec("settle_deflection", sd, {}, "goal", not_array(NU))
spec("settle_deflection", sd, {}, "link", NOT_INT[:-2] + [0, 2, -2])

# the paper study's comparison figures
for fid, fn, a, b in (("plot_joint_flexibility", "plot_joint_flexibility", "flexible", "rigid"),
                      ("plot_payload_effect", "plot_payload_effect", "without", "with_payload")):
    call = lambda f=fn, a=a, b=b, **k: getattr(sys.modules["flexmanip.paper"], f)(**{a: RES, b: RES, **k})
    spec(fid, call, {}, a, [MODAL, "r", None, RES.x])
    spec(fid, call, {}, b, [MODAL, "r", None])
    spec(fid, call, {}, "fig", ["fig", 1, RES])
spec("plot_joint_flexibility", lambda **k: sys.modules["flexmanip.paper"].plot_joint_flexibility(
    **{"flexible": RES, "rigid": RES, **k}), {}, "flexible", [dataclasses.replace(RES, params=None)])

# the paper study
spec("paper_cases", lambda **k: fm.paper_cases(**k), {}, "amplitude", NOT_REAL + NOT_POSITIVE)
spec("paper_cases", lambda **k: fm.paper_cases(**k), {}, "payload_factor", NOT_REAL + NOT_POSITIVE)
spec("paper_cases", lambda **k: fm.paper_cases(**k), {}, "frequency", NOT_REAL + NOT_POSITIVE)
rp = lambda **k: fm.run_paper(**{"out": "never_written_dir", **k})
spec("run_paper", rp, {}, "duration", NOT_REAL + [0.0, 0.001, -1.0])
spec("run_paper", rp, {}, "configuration", NOT_CHOICE + ["upright"])
spec("run_paper", rp, {}, "figures", NOT_BOOL)
spec("run_paper", rp, {}, "animate", NOT_BOOL)
spec("run_paper", rp, {}, "log", [3, "print"])
spec("run_paper", rp, {}, "cases", [1, {"a": 1}])
spec("run_paper", rp, {}, "out", NOT_PATH[:2] + [None])
from flexmanip import paper as _paper  # noqa: E402

rc = lambda **k: _paper.run_case(**{"case": CASE, **k})
spec("run_case", rc, {}, "case", ["equal", None, 1])
spec("run_case", rc, {}, "duration", NOT_REAL + NOT_POSITIVE)
spec("run_case", rc, {}, "dt", NOT_REAL + [0.0, -1.0, 10.0])
spec("run_case", rc, {}, "configuration", NOT_CHOICE)
spec("run_case", rc, {}, "model", ["m", PARAMS])
spec("case_params", lambda **k: _paper.case_params(**{"case": CASE, **k}), {}, "configuration", NOT_CHOICE)
spec("case_params", lambda **k: _paper.case_params(**{"case": CASE, **k}), {}, "n_elements", NOT_INT[:-2] + [-1])
spec("case_params", lambda **k: _paper.case_params(**k), {}, "case", ["equal", 1])

spec("initial_state", lambda **k: _paper.initial_state(**{"model": MODEL, **k}), {}, "model", ["m", PARAMS])
spec("initial_state", lambda **k: _paper.initial_state(**{"model": MODEL, **k}), {}, "configuration", NOT_CHOICE)
spec("joint_mode_bracket", lambda **k: _paper.joint_mode_bracket(**{"params": fm.ManipulatorParams.paper(), **k}),
     {}, "joint", [True, 1.5, "1", 0, 3])
spec("joint_mode_bracket", lambda **k: _paper.joint_mode_bracket(**k), {}, "params", [LINK, "p"])
spec("swing_sense", lambda **k: _paper.swing_sense(**{"res": RES, "frequency": 1.0, **k}), {}, "frequency",
     NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("swing_sense", lambda **k: _paper.swing_sense(**{"res": RES, "frequency": 1.0, **k}), {}, "res", ["r", MODAL])
ef = lambda **k: _paper.elastic_frequencies(**{"model": MODEL, "x": np.zeros(NX), "u": np.zeros(NU), **k})
spec("elastic_frequencies", ef, {}, "x", not_array(NX))
spec("elastic_frequencies", ef, {}, "u", not_array(NU))
spec("elastic_frequencies", ef, {}, "f_min", NOT_REAL_REQUIRED + [-1.0])
spec("check_findings", lambda **k: _paper.check_findings(**{"results": {}, **k}), {}, "results", [1, {"a": 1}, ["r"]])
spec("check_findings", lambda **k: _paper.check_findings(**{"results": {}, **k}), {}, "cases", [1, {"a": 1}])
spec("findings_table", lambda **k: _paper.findings_table(**k), {}, "findings", [1, "ab", [1]])
df = lambda **k: _paper.dominant_frequency(**{"t": np.linspace(0, 1, 64), "y": np.zeros(64), "band": (1.0, 5.0), **k})
spec("dominant_frequency", df, {}, "t", [np.linspace(0, 1, 4), np.zeros(64), "ab", np.zeros((64, 1))])
spec("dominant_frequency", df, {}, "y", [np.zeros(63), np.zeros((64, 1)), np.zeros(64) + 1j, np.full(64, np.nan)])
spec("dominant_frequency", df, {}, "band", [(5.0, 1.0), (1.0,), "ab", (np.nan, 1.0), (-1.0, 2.0)])
spec("part_mass_matrices", lambda **k: fm.modal.part_mass_matrices(**{"model": MODEL, **k}), {}, "x", not_array(NX))
ac = lambda **k: sys.modules["flexmanip.sweep"].apply_changes(**{"base": PARAMS, "changes": {}, **k})
spec("apply_changes", ac, {}, "base", [LINK, "p"])
spec("apply_changes", ac, {}, "changes", [1, "gravity", [("gravity", 1.0)], {1: 2}])
spec("apply_changes", ac, {}, "changes", [{"gravity": "abc"}, {"payload.mass": True}, {"links.EI": -1.0},
                                          {"links.bogus": 1.0}, {"links[4].EI": 1.0}], "sweep key")

# command line (main refuses non-lists; argparse/commands exit with a message)
spec("cli.main", lambda **k: cli.main(**k), {}, "argv", ["info", b"info", 3, [1, 2], True])

# ocp: baselines, evaluation, robust
sh = lambda **k: ocp.shaper(**{"kind": "zv", "omega": 10.0, **k})
spec("shaper", sh, {}, "kind", NOT_CHOICE + ["zvdd"])
spec("shaper", sh, {}, "omega", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("shaper", sh, {}, "zeta", NOT_REAL_REQUIRED + [-0.1, 1.0, np.inf])
spec("shaper", sh, {"kind": "ei"}, "tolerance", NOT_REAL_REQUIRED + [0.0, 1.0, -0.5])
spec("Shaper.residual_vibration", lambda **k: SHAPER.residual_vibration(**{"omega": 40.0, **k}), {},
     "omega", [b for b in NOT_REAL if not isinstance(b, list)] + NOT_POSITIVE + [[1.0, -1.0], np.zeros((2, 2))])
spec("Shaper.residual_vibration", lambda **k: SHAPER.residual_vibration(**{"omega": 40.0, **k}), {},
     "zeta", NOT_REAL + [-0.1, 1.0])
shc = lambda **k: ocp.Shaper(**{"kind": "zv", "amplitudes": [0.5, 0.5], "times": [0.0, 0.1], "omega": 10.0,
                                "zeta": 0.0, **k})
spec("Shaper", shc, {}, "kind", NOT_CHOICE)
spec("Shaper", shc, {}, "amplitudes", [[0.5], [0.5, 0.6], [0.5, np.nan], [True, False], "ab", [0.5 + 1j, 0.5]])
spec("Shaper", shc, {}, "times", [[0.1, 0.0], [0.0, 0.0], [-1.0, 0.0], ["a", "b"], [0.0, np.inf]])
spec("Shaper", shc, {}, "omega", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("Shaper", shc, {}, "zeta", NOT_REAL_REQUIRED + [1.0, -0.1])
spec("SweepTable", lambda **k: fm.SweepTable(**{"rows": [], "keys": [], **k}), {}, "rows", [1, [1], [{"a": 1}]])
spec("SweepTable", lambda **k: fm.SweepTable(**{"rows": [], "keys": [], **k}), {}, "keys", ["ab", [1]])
mj = lambda **k: ocp.minimum_jerk(**{"start": [0.0], "goal": [1.0], "duration": 1.0, "t": [0.0, 0.5], **k})
spec("minimum_jerk", mj, {}, "start", ["a", [1j], [True], np.zeros((1, 1))])
spec("minimum_jerk", mj, {}, "goal", not_array(1))
spec("minimum_jerk", mj, {}, "duration", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("minimum_jerk", mj, {}, "t", ["ab", [True], [1j], np.zeros((2, 2)), [np.nan]])
rid = lambda **k: ocp.rigid_inverse_dynamics(**{"model": MODEL, "theta": np.zeros((2, 1)),
                                               "theta_dot": np.zeros((2, 1)), "theta_ddot": np.zeros((2, 1)), **k})
spec("rigid_inverse_dynamics", rid, {}, "model", ["m", PARAMS])
spec("rigid_inverse_dynamics", rid, {}, "theta", [np.zeros(2), np.zeros((2, 2)), np.zeros((2, 1)) + 1j, "ab",
                                                  np.full((2, 1), np.nan)])
spec("rigid_inverse_dynamics", rid, {}, "theta_dot", [np.zeros((3, 1)), np.zeros(2), [[True], [False]]])
spec("rigid_inverse_dynamics", rid, {}, "theta_ddot", [np.zeros((3, 1)), "ab"])
spec("rigid_inverse_dynamics", rid, {}, "rigid", ["m", PARAMS])
um = lambda **k: ocp.unshaped_move(**{"model": MODEL, "start": [0.0], "goal": [1.0], "duration": 1.0, **k})
spec("unshaped_move", um, {}, "model", ["m", PARAMS, None])
spec("unshaped_move", um, {}, "start", not_array(1))
spec("unshaped_move", um, {}, "goal", not_array(1) + [[0.0, 0.0, 0.0]])
spec("unshaped_move", um, {}, "duration", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("unshaped_move", um, {}, "samples", NOT_INT[:-2] + [1])
smv = lambda **k: ocp.shaped_move(**{"model": MODEL, "start": [0.0], "goal": [1.0], "duration": 1.0,
                                     "omega": 60.0, **k})
spec("shaped_move", smv, {}, "start", not_array(1))
spec("shaped_move", smv, {}, "goal", not_array(1))
spec("shaped_move", smv, {}, "duration", NOT_REAL_REQUIRED + NOT_POSITIVE + [0.01])
spec("shaped_move", smv, {}, "shaper", NOT_CHOICE)
spec("shaped_move", smv, {}, "omega", NOT_REAL + NOT_POSITIVE)
spec("shaped_move", smv, {}, "zeta", NOT_REAL_REQUIRED + [-0.1, 1.0])
spec("shaped_move", smv, {}, "samples", NOT_INT[:-2] + [1])
spec("shaped_move", smv, {"shaper": "ei"}, "tolerance", NOT_REAL_REQUIRED + [0.0, 1.0])
spec("first_flexible_mode", lambda **k: ocp.baselines.first_flexible_mode(MODEL, **k), {}, "theta", not_array(1))
spec("rigid_model", lambda **k: ocp.baselines.rigid_model(**k), {}, "model", ["m", PARAMS, None])
rv = lambda **k: ocp.residual_vibration(**{"model": MODEL, "profile": PROFILE, "duration": 0.01,
                                           "settle": 0.01, **k})
spec("residual_vibration", rv, {}, "model", ["m", PARAMS])
spec("residual_vibration", rv, {}, "profile", [3, "p", None])
spec("residual_vibration", rv, {"profile": fm.Constant([0.0, 0.0])}, "profile", [fm.Constant([0.0, 0.0])],
     "profile(duration)")
spec("residual_vibration", rv, {}, "duration", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("residual_vibration", rv, {}, "settle", NOT_REAL_REQUIRED + NOT_POSITIVE)
spec("residual_vibration", rv, {}, "goal", not_array(1) + [[0.0, 0.0, 0.0]])
spec("residual_vibration", rv, {}, "x0", not_array(NX))
spec("residual_vibration", rv, {}, "rtol", NOT_REAL + NOT_POSITIVE)
spec("residual_vibration", rv, {}, "atol", NOT_REAL + NOT_POSITIVE)
spec("residual_vibration", rv, {}, "samples_per_second", NOT_INT[:-2] + [0])
rr = lambda **k: ocp.robust_rest_to_rest(**{"model": MODEL, "start": [0.0], "goal": [1.0], "duration": 1.0,
                                           "payload_masses": [0.0, 0.1], **k})
spec("robust_rest_to_rest", rr, {}, "model", ["m", PARAMS])
spec("robust_rest_to_rest", rr, {}, "payload_masses", [[-1.0], [np.nan], ["a"], [True], [], 1j, np.zeros((2, 1)),
                                                       "ab"])
spec("robust_rest_to_rest", rr, {}, "stiffening", NOT_BOOL[:-2] + [np.int64(1)])
spec("robust_rest_to_rest", rr, {}, "optimizer_model", [MODEL])
spec("robust_rest_to_rest", rr, {}, "torque_limt", [1.0])

CASES = [(f"{fid}-{arg}-{i}", call, base, arg, bad, name)
         for fid, call, base, arg, bads, name in SPECS for i, bad in enumerate(bads)]


@pytest.mark.parametrize("cid, call, base, arg, bad, name", CASES, ids=[c[0] for c in CASES])
def test_bad_argument_is_refused_by_name(cid, call, base, arg, bad, name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                         # nothing may be written where the tests run
    kwargs = dict(base)
    kwargs[arg] = bad
    with pytest.raises((TypeError, ValueError)) as info:
        call(**kwargs)
    assert name in str(info.value), f"{cid}: message does not name {name!r}: {info.value}"
    assert not list(tmp_path.iterdir()), f"{cid}: wrote files before refusing: {list(tmp_path.iterdir())}"


def test_there_are_hundreds_of_cases():
    assert len(CASES) >= 500


# --------------------------------------------------------------------------
# valid numpy scalars are accepted wherever a Python number or bool is
# --------------------------------------------------------------------------
def test_numpy_scalars_are_accepted():
    link = fm.LinkParams(np.float32(0.5), np.float64(1.4), np.int64(270), n_elements=np.int64(1))
    p = fm.ManipulatorParams.uniform(np.int64(1), link, fm.JointParams(stiffness=np.float32(3e4)),
                                     gravity=np.float32(9.81), stiffening=np.bool_(True))
    assert p.links[0].length == pytest.approx(0.5) and p.stiffening is True
    r = fm.simulate(MODEL, T, fm.Sine(np.float32(0.1), np.int64(2)), rtol=np.float32(1e-6), atol=np.float64(1e-8),
                    max_num_steps=np.int64(1000), max_step=np.float32(1e-3))
    assert r.success
    assert fm.modal_analysis(MODEL, lock_motors=np.bool_(True), n_modes=np.int64(1)).n_modes == 1
    assert ocp.shaper("ei", np.float32(10.0), np.float64(0.05), np.float32(0.05)).amplitudes.size == 3
    assert fm.static_equilibrium(MODEL, np.zeros(1, dtype=np.float32), max_iter=np.int64(5)).x.shape == (NX,)
    assert fm.simulate(MODEL, T, integrator=np.str_("idas"), chunks=np.int64(1)).success
    assert RES[np.str_("theta1")].shape == T.shape and RES.centerline(np.int64(-1)).shape[0] == 2
    assert MODAL.table(np.int64(1)).count("\n") == 2
    assert fm.SmoothSpinUp(np.float32(1.0), np.int64(2), n_joints=np.int64(2), joint=np.int64(1)).n == 2
    assert fm.QuinticMove(np.float32(0.0), np.int64(1), np.float32(0.5), t0=np.int64(0)).n == 1
    assert fm.Step(np.float32(1.0), np.int64(0))(np.float32(0.5))[0] == 1.0
    assert fm.paper_cases(np.float32(0.5), np.int64(2), np.float64(1.0))["equal"].amplitude[0] == 0.5
    assert ocp.unshaped_move(MODEL, [0.0], [np.float32(1.0)], np.float32(0.5), samples=np.int64(11)).times.size == 11
    assert fm.ManipulatorParams.paper(payload=np.bool_(True), n_elements=np.int64(1)).payload.mass > 0
    assert fm.JointParams(stiffness=np.float32(np.inf)).rigid
    fig = plotting.plot_angles(RES, relative=np.bool_(False))
    plotting.save_figure(fig, _tmp_png(), dpi=np.int64(50))


def test_valid_calls_of_the_docs_side_functions_still_work():
    """The baselines of the cases above pass, numpy scalars included (fig/ax, to_pandas, angle, compare_moves)."""
    import matplotlib.pyplot as plt

    assert list(RES.to_pandas(derived=np.bool_(False)).columns)[-1] == "tau1"
    assert fm.SweepTable([{"case": 0, "status": "ok", "message": "", "wall_time": 0.0}], ()).to_pandas().shape[0] == 1
    assert cli.angle(np.str_("90deg")) == pytest.approx(math.pi / 2)
    fig = plt.figure()
    assert _oplot.compare_moves({"a": RV}, goal=np.zeros(NU, dtype=np.float32), link=np.int64(1), fig=fig,
                                floor=np.float32(1e-12), envelope=np.int64(0)) is fig
    t, w = _oplot.settle_deflection(RV, link=np.int64(-1))
    assert t.shape == w.shape
    sub = plt.figure().subfigures(1, 2)[0]
    assert plotting.plot_overview(MODEL, RES, fig=sub) is sub
    plt.close("all")


def _tmp_png():
    import tempfile

    return os.path.join(tempfile.mkdtemp(), "f.png")


# --------------------------------------------------------------------------
# success is never reported on nonsense
# --------------------------------------------------------------------------
@pytest.mark.parametrize("gravity", [1e300, 1e150, -1e4])
def test_absurd_gravity_is_an_error_not_a_success(gravity):
    # refused where it is given, with the field's name and its plausible range, before any run
    with pytest.raises(ValueError, match=r"ManipulatorParams\.gravity must be >= -1000 and <= 1000"):
        dataclasses.replace(PARAMS, gravity=gravity)


def test_absurd_torque_is_an_error():
    with pytest.raises(ValueError, match="torque"):
        fm.simulate(MODEL, T, fm.Constant(1e300))


@pytest.mark.parametrize("fn", [fm.linearize, fm.natural_frequencies, fm.modal_analysis])
def test_non_finite_linearisation_is_an_error(fn):
    with pytest.raises(ValueError, match="not finite"):
        fn(MODEL, x=1e300 * np.ones(NX))


# --------------------------------------------------------------------------
# files: malformed, truncated, foreign -> ResultFileError naming the file
# --------------------------------------------------------------------------
def _write_variants(tmp_path):
    good = RES.save(tmp_path / "good.npz")
    raw = good.read_bytes()
    d = dict(np.load(good))
    files = {}

    def npz(name, **change):
        dd = {k: v for k, v in {**d, **change}.items() if v is not None}
        with open(tmp_path / name, "wb") as fh:
            np.savez(fh, **dd)
        files[name] = tmp_path / name

    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "trunc_tail.npz").write_bytes(raw[:-40])
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "text.npz").write_text("not a zip")
    files.update({n: tmp_path / n for n in ("trunc.npz", "trunc_tail.npz", "empty.npz", "text.npz")})
    for key in ("t", "x", "u", "header", "params"):
        npz(f"no_{key}.npz", **{key: None})
    npz("short_t.npz", t=d["t"][:-1])
    npz("long_t.npz", t=np.linspace(0, 1, d["t"].size + 1))
    npz("decreasing_t.npz", t=d["t"][::-1].copy())
    npz("nan_x.npz", x=np.full_like(d["x"], np.nan))
    npz("complex_x.npz", x=d["x"] + 1j)
    npz("string_t.npz", t=np.array(["a"] * d["t"].size))
    npz("x_1d.npz", x=d["x"].ravel())
    header = json.loads(str(d["header"]))
    for k, v in (("format", "other/1"), ("success", "yes"), ("state_names", "theta1"), ("stats", [])):
        npz(f"header_{k}.npz", header=np.array(json.dumps({**header, k: v})))
    npz("header_not_json.npz", header=np.array("{not json"))
    npz("header_array.npz", header=np.array([1, 2]))
    npz("params_bad.npz", params=np.array("gravity = [1"))
    npz("params_invalid.npz", params=np.array("gravity = 'a'\n"))
    np.save(tmp_path / "array.npy", np.zeros(3))
    os.replace(tmp_path / "array.npy", tmp_path / "array.npz")
    files["array.npz"] = tmp_path / "array.npz"
    (tmp_path / "dir.npz").mkdir()
    files["dir.npz"] = tmp_path / "dir.npz"
    lines = RES.save(tmp_path / "good.csv").read_text().splitlines()
    csv = {
        "short_row.csv": lines[:2] + [",".join(lines[2].split(",")[:-2])] + lines[3:],
        "long_row.csv": lines[:2] + [lines[2] + ",1.0"] + lines[3:],
        "decreasing.csv": lines[:2] + lines[2:][::-1],
        "nan_success.csv": lines[:2] + [re.sub(r"^[^,]+", "nan", lines[2])] + lines[3:],
        "word.csv": lines[:2] + [lines[2].replace(lines[2].split(",")[1], "abc", 1)] + lines[3:],
        "no_t.csv": [lines[0], lines[1].replace("t,", "time,", 1)] + lines[2:],
        "repeated.csv": [lines[0], lines[1].replace("w1_1,", "theta1,", 1)] + lines[2:],
        "odd_states.csv": [lines[0], ",".join(lines[1].split(",")[:-2] + ["tau1"])]
                          + [",".join(ln.split(",")[:-2] + [ln.split(",")[-1]]) for ln in lines[2:]],
        "tau_in_middle.csv": [lines[0], lines[1].replace("w1_1,", "tau2,", 1)] + lines[2:],
        "empty.csv": [],
        "comment_only.csv": lines[:1],
    }
    for name, ls in csv.items():
        (tmp_path / name).write_text("\n".join(ls) + ("\n" if ls else ""))
        files[name] = tmp_path / name
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00\x01t,x")
    files["binary.csv"] = tmp_path / "binary.csv"
    return files


BAD_FILES = ["trunc.npz", "trunc_tail.npz", "empty.npz", "text.npz", "no_t.npz", "no_x.npz", "no_u.npz",
             "no_header.npz", "no_params.npz", "short_t.npz", "long_t.npz", "decreasing_t.npz", "nan_x.npz",
             "complex_x.npz", "string_t.npz", "x_1d.npz", "header_format.npz", "header_success.npz",
             "header_state_names.npz", "header_stats.npz", "header_not_json.npz", "header_array.npz",
             "params_bad.npz", "params_invalid.npz", "array.npz", "dir.npz", "short_row.csv", "long_row.csv",
             "decreasing.csv", "nan_success.csv", "word.csv", "no_t.csv", "repeated.csv", "odd_states.csv",
             "tau_in_middle.csv", "empty.csv", "comment_only.csv", "binary.csv"]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    return _write_variants(tmp_path_factory.mktemp("files"))


@pytest.mark.parametrize("name", BAD_FILES)
def test_malformed_result_file_is_a_result_file_error(bad_files, name):
    with pytest.raises(fm.ResultFileError) as info:
        fm.SimulationResult.load(bad_files[name])
    assert isinstance(info.value, ValueError) and name in str(info.value)


def test_good_files_still_load(tmp_path):
    for suffix in (".npz", ".csv"):
        r = fm.SimulationResult.load(RES.save(tmp_path / f"r{suffix}"))
        assert r.success and np.array_equal(r.x, RES.x)
    failed = dataclasses.replace(RES, x=np.full_like(RES.x, np.nan), success=False, status="blow_up")
    r = fm.SimulationResult.load(failed.save(tmp_path / "failed.npz"))
    assert not r.success and np.isnan(r.x).all()
    r = fm.SimulationResult.load(failed.save(tmp_path / "failed.csv"))
    assert not r.success and r.status == "blow_up"


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        fm.SimulationResult.load(tmp_path / "none.npz")


@pytest.mark.parametrize("text", ["gravity = [1", "links = 3\njoints = []\n", "\xff", "gravity = 'a'\n"])
def test_bad_toml_is_a_params_file_error(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(fm.ParamsFileError, match="bad.toml"):
        fm.ManipulatorParams.from_toml(path)


def test_from_toml_never_opens_a_file_descriptor():
    for fd in (True, 1, 2, np.int64(1)):
        with pytest.raises(TypeError, match="path"):
            fm.ManipulatorParams.from_toml(fd)
    print("stdout still open", file=sys.stdout)
    sys.stdout.flush()
    os.fstat(1)                                            # raises if fd 1 was closed


def test_from_toml_reads_a_binary_file_object(tmp_path):
    path = tmp_path / "p.toml"
    PARAMS.to_toml(path)
    with open(path, "rb") as fh:
        assert fm.ManipulatorParams.from_toml(fh) == PARAMS
    with open(path) as fh, pytest.raises(TypeError, match="binary"):
        fm.ManipulatorParams.from_toml(fh)


# --------------------------------------------------------------------------
# every CLI subcommand: a clean exit with a message, never a traceback
# --------------------------------------------------------------------------
CLI_BAD = [
    ["info", "--toml", "{missing}"], ["info", "--preset", "bogus"], ["info", "--toml", "{bad}"],
    ["modes", "--toml", "{arm}", "--n", "0"], ["modes", "--toml", "{arm}", "--n", "x"],
    ["modes", "--toml", "{arm}", "--elements", "-1"], ["modes", "--toml", "{arm}", "--spin", "nan"],
    ["modes", "--toml", "{arm}", "--spin", "1"], ["modes", "--toml", "{arm}", "--theta", "1", "2", "3"],
    ["modes", "--toml", "{arm}", "--theta", "nan"], ["modes", "--toml", "{arm}", "--bogus"],
    ["paper", "--duration", "0"], ["paper", "--duration", "nan"], ["paper", "--configuration", "upright"],
    ["optimize", "--toml", "{arm}"], ["optimize", "--toml", "{arm}", "--goal", "nan"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "2", "3"], ["optimize", "--toml", "{arm}", "--goal", "1",
                                                               "--duration", "-1"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--settle", "0"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--intervals", "0"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--torque-limit", "-1"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--solver", "newton"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--refine-tol", "0"],
    ["optimize", "--toml", "{arm}", "--goal", "ninety"], ["optimize", "--toml", "{arm}", "--goal", "infdeg"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--start", "90 degrees"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--degree", "0"],
    ["optimize", "--toml", "{arm}", "--goal", "1", "--rest-tol", "0"],
    ["modes", "--toml", "{arm}", "--theta", "nandeg"], ["modes", "--toml", "{arm}", "--elements", "1.5"],
    ["cache", "--bogus"], ["bogus"], [],
]


@pytest.mark.parametrize("argv", CLI_BAD, ids=[" ".join(a) or "<none>" for a in CLI_BAD])
def test_cli_bad_arguments_exit_cleanly(argv, tmp_path, capsys):
    arm, bad = tmp_path / "arm.toml", tmp_path / "bad.toml"
    PARAMS.to_toml(arm)
    bad.write_text("gravity = [1\n")
    argv = [a.format(arm=arm, bad=bad, missing=tmp_path / "none.toml") for a in argv]
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code not in (0, None)
    message = str(info.value.code) + capsys.readouterr().err
    assert "Traceback" not in message and message.strip()
