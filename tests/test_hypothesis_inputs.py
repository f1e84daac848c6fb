"""Property-based hostile input: every argument of the entry points, drawn from its documented type.

Each entry point (:data:`ENTRY_POINTS`) has a valid baseline call and, for
every argument of its signature, the *kind* the docstring documents (a real
number > 0, per-joint values, joint angles, a time grid, a count, a flag, a
choice, an object of a type ...).  Hypothesis draws hostile values of that
kind (NaN, infinities, zero, negatives, values beyond the documented bound,
bools, strings, bytes, complex numbers, 0-d arrays of the wrong sign, NumPy
scalars, arrays of the wrong shape or dtype, objects of the wrong type, a
class instead of an instance) and the call must raise a ``TypeError`` or
``ValueError`` naming the argument, or return a result with
``success=False`` (a sweep: every case's row says so, naming it): never a crash inside NumPy or CasADi, never a silent
success.  :func:`test_every_argument_has_a_hostile_test` walks the
signatures, so a new argument (or entry point) without a kind fails, as
``tests/test_kwargs.py`` does for ``**kwargs``.  Small arms, few examples,
``deadline=None``: seconds on one core.
"""

from __future__ import annotations

import inspect
import math
import types
import warnings

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import flexmanip as fm
import ocp
from flexmanip.structural import tolerances
from flexmanip.validity import elastica
from ocp.collocation import CollocationNLP

# --------------------------------------------------------------------------
# small arms and valid objects
# --------------------------------------------------------------------------
LINK = fm.LinkParams(length=0.5, mass_per_length=1.4, EI=270.0, n_elements=1)
P1 = fm.ManipulatorParams.uniform(1, LINK, fm.JointParams(), fm.Payload())
M1 = fm.FlexibleManipulator(P1, compile=False)
P2 = fm.ManipulatorParams.uniform(2, LINK, fm.JointParams(), fm.Payload())
M2 = fm.FlexibleManipulator(P2, compile=False)
T = np.linspace(0.0, 0.004, 3)
MOVE = ocp.unshaped_move(M1, [0.0], [0.1], 0.05)
SERVO = ocp.servo(M1, MOVE, 1.0, 0.1, start=[0.0], goal=[0.1])
PROBLEM = ocp.RestToRest(M1, [0.0], [0.1], 0.05, intervals=4, degree=2)
_Y, _TT = ca.MX.sym("y", 2), ca.MX.sym("t")
LAW = ca.Function("k", [_Y, _TT], [-_Y[0] - 0.1 * _Y[1]])

# --------------------------------------------------------------------------
# hostile values by kind
# --------------------------------------------------------------------------
IMPOSTORS = [True, False, np.bool_(True), "1.0", b"1", 1j, np.complex128(1.0), object(), int, {"a": 1}]
NON_FINITE = [math.nan, math.inf, -math.inf, np.float64("nan"), np.array(math.nan)]
HUGE = [1e300, np.float64(1e200), np.array(1e250), 10**400]


def _real_kind(low: str, bounded: bool, none_ok: bool, inf_ok: bool = False) -> st.SearchStrategy:
    bad = IMPOSTORS + [v for v in NON_FINITE if not (inf_ok and v == math.inf)] + [[1.0], np.ones(2), np.ones((1, 1))]
    if not none_ok:
        bad.append(None)
    if bounded:
        bad += HUGE
    strategies = [st.sampled_from(bad)]
    if low == ">0":
        strategies += [st.floats(max_value=0.0, allow_nan=False, allow_infinity=False),
                       st.sampled_from([0, -1, np.float32(-1.0), np.array(-2.0), np.int64(0)])]
    elif low == ">=0":
        strategies += [st.floats(max_value=-1e-300, allow_nan=False, allow_infinity=False),
                       st.sampled_from([-1, np.float32(-1.0), np.array(-2.0)])]
    return st.one_of(*strategies)


def _count_kind(low: int, none_ok: bool) -> st.SearchStrategy:
    bad = IMPOSTORS[:7] + [2.5, 3.0, np.float64(3.0), "3", [1], 2**70, np.int64(2**62)]
    if not none_ok:
        bad.append(None)
    return st.one_of(st.sampled_from(bad), st.integers(max_value=low - 1, min_value=low - 10**6))


def _array_kind(n: int, bounded: bool, negative_bad: bool, none_ok: bool) -> st.SearchStrategy:
    bad = [np.zeros((n, 1)), np.zeros((1, n)), np.zeros(n + 1), np.zeros((2, n)), np.zeros(n) + 1j,
           [True] * n, ["a"] * n, np.full(n, np.nan), np.full(n, np.inf) if bounded else np.full(n, np.nan),
           "abc", b"ab", np.array([None] * n, dtype=object), [[0.0], [0.0, 0.0]], {"a": 1}, object(), 1j, True]
    if not none_ok:
        bad.append(None)
    if bounded:
        bad += [np.full(n, 1e300), [1e300] * n]
    if negative_bad:
        bad += [-np.ones(n), np.array(-1.0)]
    return st.sampled_from(bad)


def _times_kind(none_ok: bool) -> st.SearchStrategy:
    bad = [[0.0], [0.0, 0.0], [1.0, 0.0], ["0", "1"], [False, True], [[0.0, 1.0]], [0.0, math.nan],
           np.array([0.0, 1j]), "01", np.zeros((2, 2)), [0.0, 1e300], [0.0, math.inf], 3.0]
    if not none_ok:
        bad.append(None)
    return st.one_of(st.sampled_from(bad),
                     st.lists(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e3, max_value=1e3),
                              min_size=2, max_size=5).filter(lambda v: not all(b > a for a, b in zip(v, v[1:]))))


def _bool_kind(none_ok: bool) -> st.SearchStrategy:
    bad = [1, 0, 1.0, "True", np.int64(1), b"1", [True]]
    return st.sampled_from(bad if none_ok else bad + [None])


def _compile_kind() -> st.SearchStrategy:
    return st.sampled_from(["bogus", "AUTO", 1, 0, 2.5, None, b"auto", ["auto"]])


def _index_list_kind(none_ok: bool) -> st.SearchStrategy:
    bad = [[0], [-1], [1.5], [True], "1", [], 1, [[1]], [None], b"1", object()]
    return st.sampled_from(bad if none_ok else bad + [None])


def _configs_kind(n: int) -> st.SearchStrategy:
    """Bad shaft-angle configurations: (n,) or (k, n) is valid, anything else is not."""
    return st.sampled_from([np.zeros(n + 1), np.zeros((1, n + 1)), np.zeros((1, 1, n)), np.zeros((0, n)),
                            np.full(n, np.nan), np.full(n, 1e300), np.zeros(n) + 1j, [True] * n, ["a"] * n,
                            "abc", [[0.0], [0.0, 0.0]], object(), 1.0])


def _choice_kind(none_ok: bool) -> st.SearchStrategy:
    bad = ["bogus", 1, True, 2.5, b"ipopt", ["a"], object()]
    return st.sampled_from(bad if none_ok else bad + [None])


def _object_kind(none_ok: bool, extra: tuple = ()) -> st.SearchStrategy:
    bad = ["x", 1, 2.5, True, object(), int, fm.FlexibleManipulator, ocp.Collocation, [1], *extra]
    return st.sampled_from(bad if none_ok else bad + [None])


def _move_kind() -> st.SearchStrategy:
    ns = types.SimpleNamespace
    return st.sampled_from([ns(profile=MOVE, duration=d) for d in (math.nan, -1.0, 0.0, math.inf, "1", True, 1e300)]
                           + [ns(duration=0.05), "move", 3.0, None, ocp.OCPSolution])


def _callable_kind(none_ok: bool) -> st.SearchStrategy:
    bad = [3, "f", [1], b"f"]
    return st.sampled_from(bad if none_ok else bad + [None])


def kind(spec: str) -> st.SearchStrategy:
    """The hostile strategy of a documented kind (``?`` at the end: None is a valid value)."""
    none_ok = spec.endswith("?")
    s = spec.rstrip("?")
    name, _, arg = s.partition(":")
    if name in ("real>0", "real>=0", "real"):
        return _real_kind(name[4:], False, none_ok)
    if name == "real>0i":                               # > 0, math.inf allowed ("none")
        return _real_kind(">0", False, none_ok, inf_ok=True)
    if name in ("real>0b", "real>=0b", "realb"):
        return _real_kind(name[4:-1], True, none_ok)
    if name == "count":
        return _count_kind(int(arg or 1), none_ok)
    if name == "seed":                                  # any integer >= 0, however large (numpy's SeedSequence)
        return st.one_of(st.sampled_from([True, 2.5, "3", np.float64(1.0), b"1", [1], 1j]),
                         st.integers(max_value=-1, min_value=-10**30))
    if name == "compile":
        return _compile_kind()
    if name == "index_list":
        return _index_list_kind(none_ok)
    if name == "configs":
        return _configs_kind(int(arg))
    if name in ("per_joint", "per_joint_b", "values", "angles"):
        return _array_kind(int(arg), name in ("per_joint_b", "angles"), name.startswith("per_joint"), none_ok)
    if name == "times":
        return _times_kind(none_ok)
    if name == "bool":
        return _bool_kind(none_ok)
    if name == "choice":
        return _choice_kind(none_ok)
    if name == "object":
        return _object_kind(none_ok)
    if name == "move":
        return _move_kind()
    if name == "callable":
        return _callable_kind(none_ok)
    raise KeyError(spec)                                            # pragma: no cover - a typo in the table


# --------------------------------------------------------------------------
# entry points: (qualified name, call(**kwargs), valid baseline, {argument: kind}, names in messages)
# --------------------------------------------------------------------------
def _cl(**k):
    return fm.simulate_closed_loop(**{"model": M1, "t": T, "controller": None, **k})


_MPC: list = []


def _mpc() -> "ocp.MPC":
    """One MPC on the small arm, built on first use."""
    if not _MPC:
        _MPC.append(ocp.MPC(M1, MOVE, start=[0.0], goal=[0.1], torque_limit=100.0, duration=0.05))
    return _MPC[0]


_NLP: list = []


def _nlp() -> CollocationNLP:
    """The small problem transcribed by collocation (built on first use)."""
    if not _NLP:
        _NLP.append(CollocationNLP(PROBLEM, ocp.Collocation(intervals=4, degree=2)))
    return _NLP[0]


_FILTER: list = []


def _filter() -> "ocp.PlanKalmanFilter":
    """A reset Kalman filter of that MPC."""
    if not _FILTER:
        _FILTER.append(ocp.PlanKalmanFilter(_mpc()))
    _FILTER[0].reset()
    return _FILTER[0]


ENTRY_POINTS = {
    "flexmanip.simulate.simulate": (
        lambda **k: fm.simulate(**{"model": M1, "t": T, **k}), {},
        {"model": "object", "t": "times", "x0": "values:8?", "integrator": "choice",
         "rtol": "real>0?", "atol": "real>0?", "max_step": "real>0i?", "max_num_steps": "count",
         "accuracy": "real>0b?", "hold": "choice", "max_state": "real>0i", "max_deflection": "real>0i", "chunks": "count?",
         "progress": "callable?"}),
    "flexmanip.simulate.simulate[radau]": (
        lambda **k: fm.simulate(**{"model": M1, "t": T, "integrator": "radau", **k}), {},
        {"t": "times", "max_num_steps": "count", "rtol": "real>0?", "max_step": "real>0i?"}),
    "flexmanip.closed_loop.simulate_closed_loop": (
        _cl, {"controller": LAW, "rate": 1000.0},
        {"model": "object", "t": "times", "controller": "object?", "x0": "values:8?",
         "outputs": "choice", "rate": "real>0b?", "noise": "per_joint_b:2?", "seed": "seed",
         "torque_limit": "per_joint:1?", "rtol": "real>0?", "atol": "real>0?", "max_step": "real>0i?",
         "max_num_steps": "count", "max_state": "real>0i", "max_deflection": "real>0i",
         "controller_x0": "values:1?", "accuracy": "real>0b?"}),
    "ocp.servo.servo": (
        lambda **k: ocp.servo(**{"model": M1, "move": MOVE, "kp": 1.0, "kd": 0.1, "start": [0.0], "goal": [0.1],
                                 **k}), {},
        {"model": "object", "move": "move", "kp": "per_joint_b:1", "kd": "per_joint_b:1", "start": "angles:1",
         "goal": "angles:1", "duration": "real>0b?", "torque_limit": "per_joint:1?", "retime": "real>0b?",
         "samples_per_second": "count:50", "rtol": "real>0?", "atol": "real>0?"}),
    "ocp.servo.servo_gains": (
        lambda **k: ocp.servo_gains(**{"model": M1, "bandwidth_hz": 2.0, **k}), {},
        {"model": "object", "bandwidth_hz": "real>0b", "damping": "real>0b", "at": "angles:1?"}),
    "ocp.servo.Servo.simulate": (
        lambda **k: SERVO.simulate(**{"plant": M1, **k}), {},
        {"plant": "object", "t": "times?", "settle": "real>=0b", "x0": "values:8?"}),
    "ocp.servo.Servo.residual": (
        lambda **k: SERVO.residual(**{"plant": M1, **k}), {},
        {"plant": "object", "settle": "real>0b", "rtol": "real>0?", "atol": "real>0?",
         "samples_per_second": "count:10"}),
    "ocp.mpc.MPC": (
        lambda **k: ocp.MPC(**{"model": M1, "move": MOVE, "start": [0.0], "goal": [0.1], "torque_limit": 100.0,
                               "duration": 0.05, **k}), {},
        {"model": "object", "move": "move", "start": "angles:1", "goal": "angles:1",
         "torque_limit": "per_joint:1", "duration": "real>0b?", "optimizer_model": "object?",
         "settings": "object?", "estimator": "object?"}),
    "ocp.mpc.MPCSettings": (
        lambda **k: ocp.MPCSettings(**k), {},
        {"rate": "real>0b", "horizon": "real>0b", "delay": "count:0", "control_points": "count", "kind": "choice",
         "energy_weight": "real>=0", "angle_weight": "real>=0", "torque_weight": "real>0", "rate_weight": "real>=0",
         "integral_time": "real>0?", "qp_solver": "choice", "solver": "choice?", "max_iter": "count",
         "tol": "real>0"}),
    "ocp.estimator.EstimatorSettings": (
        lambda **k: ocp.EstimatorSettings(**k), {},
        {"outputs": "choice", "noise": "object?", "tip_links": "index_list?", "payload_uncertainty": "real>=0b",
         "torque_noise": "real>0b", "model": "choice"}),
    "ocp.estimator.PlanKalmanFilter": (
        lambda **k: ocp.PlanKalmanFilter(**{"mpc": _mpc(), **k}), {},
        {"mpc": "object", "settings": "object?"}),
    "flexmanip.reduction.reduce_model": (
        lambda **k: fm.reduce_model(**{"model": M2, **k}), {},
        {"model": "object", "n_modes": "count", "at": "configs:2", "shafts": "choice", "compile": "compile",
         "rank_tol": "real>0b", "formulation": "choice"}),
    "flexmanip.structural.tolerances": (
        lambda **k: tolerances(**k), {"accuracy": 1e-3}, {"accuracy": "real>0b"}),
    "flexmanip.sweep.SweepTable": (
        lambda **k: fm.SweepTable(**{"rows": [], "keys": ["gravity"], **k}), {},
        {"rows": "object", "keys": "object"}),
    "flexmanip.params.LinkParams": (
        lambda **k: fm.LinkParams(**{"length": 0.5, "mass_per_length": 1.4, "EI": 270.0, **k}), {},
        {"length": "real>0b", "mass_per_length": "real>0b", "EI": "real>0b", "n_elements": "count:0",
         "hub_radius": "real>=0b", "hub_inertia": "real>=0b", "hub_mass": "real>=0b", "rayleigh_mass": "real>=0b",
         "rayleigh_stiffness": "real>=0b"}),
    "flexmanip.params.JointParams": (
        lambda **k: fm.JointParams(**k), {},
        {"stiffness": "real>0i", "shaft_inertia": "real>=0b", "damping": "real>=0b", "motor_mass": "real>=0b"}),
    "flexmanip.params.Payload": (
        lambda **k: fm.Payload(**k), {}, {"mass": "real>=0b", "inertia": "real>=0b"}),
    "flexmanip.params.ManipulatorParams": (
        lambda **k: fm.ManipulatorParams(**{"links": (LINK,), "joints": (fm.JointParams(),), **k}), {},
        {"links": "object", "joints": "object", "payload": "object", "gravity": "realb", "stiffening": "bool",
         "tip_slope_coupling": "bool"}),
    "ocp.collocation.CollocationNLP.initial_guess": (
        lambda **k: _nlp().initial_guess(**k), {}, {"duration": "real>0b?"}),
    "ocp.problem.RestToRest.check": (
        lambda **k: PROBLEM.check(**k), {"solution": None}, {"solution": "move"}),
    "ocp.problem.RestToRest.solve": (
        lambda **k: PROBLEM.solve(**k), {},
        {"solver": "choice", "method": "object?", "correction": "object?", "warm_start": "object?",
         "compile": "compile"}),
    "ocp.baselines.shaper": (
        lambda **k: ocp.shaper(**{"kind": "zvd", "omega": 40.0, **k}), {},
        {"kind": "choice", "omega": "real>0", "zeta": "real>=0b", "tolerance": "real>0b"}),
    "ocp.baselines.unshaped_move": (
        lambda **k: ocp.unshaped_move(**{"model": M1, "start": [0.0], "goal": [0.1], "duration": 0.05, **k}), {},
        {"model": "object", "start": "angles:1", "goal": "angles:1", "duration": "real>0b", "samples": "count:2"}),
    "ocp.solvers.Ipopt": (
        lambda **k: ocp.Ipopt(**k), {}, {"max_iter": "count", "tol": "real>0", "verbose": "bool", "options": "object?"}),
    "ocp.solvers.Fatrop": (
        lambda **k: ocp.Fatrop(**k), {}, {"max_iter": "count", "tol": "real>0", "verbose": "bool",
                                          "options": "object?"}),
    "ocp.collocation.Collocation": (
        lambda **k: ocp.Collocation(**k), {},
        {"optimizer_model": "object?", "intervals": "count:2?", "degree": "count", "scheme": "choice"}),
    "ocp.smooth.SmoothTrajectory": (
        lambda **k: ocp.SmoothTrajectory(**k), {},
        {"order": "count:2", "n_basis": "count:0", "samples": "count:10", "refine_iterations": "count"}),
    "ocp.correction.FullModelCorrection": (
        lambda **k: ocp.FullModelCorrection(**k), {}, {"rest_tolerance": "real>0", "max_rounds": "count:0"}),
    "ocp.problem.RestToRest": (
        lambda **k: ocp.RestToRest(**{"model": M1, "start": [0.0], "goal": [0.1], "duration": 0.05, "intervals": 4,
                                      "degree": 2, **k}), {},
        {"model": "object", "start": "angles:1", "goal": "angles:1", "duration": "real>0b", "intervals": "count:2?",
         "torque_limit": "per_joint:1", "torque_rate_limit": "per_joint:1?", "tip_deflection_limit": "per_joint:1?",
         "free_time": "bool", "min_duration": "real>0b?", "max_duration": "real>0b?", "optimizer_model": "object?",
         "degree": "count", "scheme": "choice", "method": "object?", "effort": "real>=0?", "smoothness": "real>=0?",
         "curvature": "real>=0?", "deflection": "real>=0?", "vibration": "real>=0?", "time_weight": "real>=0?"}),
    "ocp.evaluation.residual_vibration": (
        lambda **k: ocp.residual_vibration(**{"model": M1, "profile": MOVE, "duration": 0.05, "settle": 0.01, **k}),
        {}, {"model": "object", "duration": "real>0b", "settle": "real>0b", "goal": "angles:1?", "x0": "values:8?",
             "accuracy": "real>0b?", "integrator": "choice",
             "rtol": "real>0?", "atol": "real>0?", "samples_per_second": "count:10"}),
    "ocp.baselines.shaped_move": (
        lambda **k: ocp.shaped_move(**{"model": M1, "start": [0.0], "goal": [0.1], "duration": 0.05, **k}), {},
        {"model": "object", "start": "angles:1", "goal": "angles:1", "duration": "real>0b", "shaper": "choice",
         "omega": "real>0?", "zeta": "real>=0b", "samples": "count:2", "tolerance": "real>0b"}),
    "ocp.estimator.PlanKalmanFilter.update": (
        lambda **k: _filter().update(**k), {}, {"y": "values:3"}),
    "ocp.estimator.PlanKalmanFilter.predict": (
        lambda **k: _filter().predict(**k), {}, {"du": "values:1"}),
    "ocp.estimator.PlanKalmanFilter.reset": (
        lambda **k: _filter().reset(**k), {}, {"k": "count:0", "dx": "values:6?", "covariance": "object?"}),
    "ocp.estimator.PlanKalmanFilter.initial_covariance": (
        lambda **k: _filter().initial_covariance(**k), {}, {"k": "count:0"}),
    "ocp.mpc.MPC.simulate": (
        lambda **k: _mpc().simulate(**{"plant": M1, "t": T, **k}), {},
        {"plant": "object", "t": "times?", "settle": "real>=0b", "x0": "values:6?"}),
    "ocp.mpc.MPC.residual": (
        lambda **k: _mpc().residual(**{"plant": M1, "settle": 0.01, **k}), {},
        {"plant": "object", "settle": "real>0b", "rtol": "real>0?", "atol": "real>0?",
         "samples_per_second": "count:10"}),
    "flexmanip.sweep.sweep": (
        lambda **k: fm.sweep(**{"base": P1, "grid": {"gravity": [0.0]}, "t": T, "n_workers": 1, "compile": False,
                                "progress": False, **k}), {},
        {"base": "object", "grid": "object?", "samples": "object?", "evaluate": "callable?", "t": "times?",
         "x0": "object", "simulate_kwargs": "object?", "n_workers": "count?", "client": "object?",
         "progress": "bool", "compile": "compile"}),
    "flexmanip.validity.elastica": (
        lambda **k: elastica(**{"length": 1.0, "EI": 1.0, "tip_load": 1.0, **k}), {},
        {"length": "real>0", "EI": "real>0", "tip_load": "real>=0b", "distributed_load": "real>=0b"}),
}

#: arguments whose hostile test lives elsewhere or that take any object by design (with the reason)
EXEMPT = {
    "flexmanip.sweep.sweep:torque": "a torque input (or a function of the case): tests/test_hostile_input.py",
    "ocp.evaluation.residual_vibration:profile": "a torque input: tests/test_hostile_input.py",
    "flexmanip.simulate.simulate:torque": "every kind of torque input is its own case in tests/test_hostile_input.py",
    "flexmanip.closed_loop.simulate_closed_loop:feedforward": "a torque input: tests/test_hostile_input.py",
}

#: the entry point's function, for the signature walk
FUNCTIONS = {
    "flexmanip.simulate.simulate": fm.simulate,
    "flexmanip.closed_loop.simulate_closed_loop": fm.simulate_closed_loop,
    "ocp.servo.servo": ocp.servo, "ocp.servo.servo_gains": ocp.servo_gains,
    "ocp.servo.Servo.simulate": ocp.Servo.simulate, "ocp.servo.Servo.residual": ocp.Servo.residual,
    "ocp.mpc.MPC": ocp.MPC.__init__, "ocp.mpc.MPCSettings": ocp.MPCSettings,
    "ocp.estimator.EstimatorSettings": ocp.EstimatorSettings,
    "ocp.estimator.PlanKalmanFilter": ocp.PlanKalmanFilter.__init__,
    "flexmanip.reduction.reduce_model": fm.reduce_model, "flexmanip.structural.tolerances": tolerances,
    "flexmanip.sweep.SweepTable": fm.SweepTable.__init__,
    "flexmanip.params.LinkParams": fm.LinkParams, "flexmanip.params.JointParams": fm.JointParams,
    "flexmanip.params.Payload": fm.Payload, "flexmanip.params.ManipulatorParams": fm.ManipulatorParams,
    "ocp.collocation.CollocationNLP.initial_guess": CollocationNLP.initial_guess,
    "ocp.problem.RestToRest.check": ocp.RestToRest.check, "ocp.problem.RestToRest.solve": ocp.RestToRest.solve,
    "ocp.baselines.shaper": ocp.shaper, "ocp.baselines.unshaped_move": ocp.unshaped_move,
    "flexmanip.validity.elastica": elastica,
    "ocp.solvers.Ipopt": ocp.Ipopt, "ocp.solvers.Fatrop": ocp.Fatrop, "ocp.collocation.Collocation": ocp.Collocation,
    "ocp.smooth.SmoothTrajectory": ocp.SmoothTrajectory, "ocp.correction.FullModelCorrection": ocp.FullModelCorrection,
    "ocp.problem.RestToRest": ocp.RestToRest.__init__, "ocp.evaluation.residual_vibration": ocp.residual_vibration,
    "ocp.baselines.shaped_move": ocp.shaped_move,
    "ocp.estimator.PlanKalmanFilter.update": ocp.PlanKalmanFilter.update,
    "ocp.mpc.MPC.simulate": ocp.MPC.simulate, "ocp.mpc.MPC.residual": ocp.MPC.residual, "flexmanip.sweep.sweep": fm.sweep,
    "ocp.estimator.PlanKalmanFilter.predict": ocp.PlanKalmanFilter.predict,
    "ocp.estimator.PlanKalmanFilter.reset": ocp.PlanKalmanFilter.reset,
    "ocp.estimator.PlanKalmanFilter.initial_covariance": ocp.PlanKalmanFilter.initial_covariance,
}


def _arguments(f) -> list[str]:
    sig = inspect.signature(f)
    return [n for n, p in sig.parameters.items() if n not in ("self", "cls")
            and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and not n.startswith("_")]


CASES = [(q, a) for q, (_, _, kinds, *_) in ENTRY_POINTS.items() for a in kinds]


@pytest.mark.parametrize("qualname", sorted(FUNCTIONS))
def test_every_argument_has_a_hostile_test(qualname):
    covered = set(ENTRY_POINTS[qualname][2]) | {k.split(":")[1] for k in EXEMPT if k.startswith(qualname + ":")}
    missing = [a for a in _arguments(FUNCTIONS[qualname]) if a not in covered]
    assert not missing, f"{qualname}: arguments without a hostile-input kind: {missing}"


def test_every_entry_point_is_walked():
    walked = {q.split("[")[0] for q in ENTRY_POINTS}
    assert walked == set(FUNCTIONS), walked ^ set(FUNCTIONS)


def _named(message: str, arg: str) -> bool:
    return arg in message


@pytest.mark.parametrize("qualname, arg", CASES, ids=[f"{q}:{a}" for q, a in CASES])
@settings(max_examples=20, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_hostile_value_gives_a_clear_error(qualname, arg, data):
    call, base, kinds = ENTRY_POINTS[qualname]
    value = data.draw(kind(kinds[arg]), label=arg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = call(**{**base, arg: value})
        except (TypeError, ValueError) as exc:
            assert _named(str(exc), arg), f"{qualname}({arg}={value!r}): the message does not name {arg}: {exc}"
            return
    if isinstance(out, fm.SweepTable):
        # a sweep records a case's error in its row (the sweep goes on): every case must say so, by name
        assert len(out) and len(out.failed) == len(out), f"sweep({arg}={value!r}) was accepted silently: {out!r}"
        assert all(_named(r["message"], arg) for r in out.failed), [r["message"] for r in out.failed]
        return
    assert getattr(out, "success", True) is False, f"{qualname}({arg}={value!r}) was accepted silently: {out!r}"


# --------------------------------------------------------------------------
# a new public function of these modules must join ENTRY_POINTS (or say here why not)
# --------------------------------------------------------------------------
WALKED_MODULES = ("flexmanip.closed_loop", "flexmanip.validity", "flexmanip.structural", "ocp.servo",
                  "ocp.estimator", "ocp.mpc", "ocp.baselines")

#: public callables of WALKED_MODULES that are not entry points here, with the reason (the list shrinks)
NOT_WALKED = {
    "flexmanip.closed_loop.measurement": "outputs: tests/test_closed_loop.py; model: tests/test_hostile_input.py",
    "flexmanip.validity.assess": "takes a SimulationResult built by the package (tests/test_validity.py)",
    "flexmanip.validity.Validity": "a result record built by assess",
    "ocp.servo.Servo": "built by ocp.servo (walked), not by users",
    "ocp.mpc.MPCRun": "a result record",
    "ocp.mpc.MPCRun.plot": "the ax=/fig= plotting convention: tests/test_result_api.py",
    "ocp.mpc.MPC.export_c": "not yet walked (new: the MPC's C export)",
    "ocp.mpc.MPC.augmented": "a static helper of the MPC's QP, matrices from the MPC itself",
    "ocp.mpc.MPC.correction": "called by the MPC's own loop; not yet walked",
    "ocp.mpc.MPC.output_feedback": "called by the MPC's own loop; not yet walked",
    "ocp.estimator.EstimatorSettings.std": "name: a choice among the outputs, tests/test_estimator.py",
    "ocp.baselines.minimum_jerk": "tests/test_hostile_input.py", "ocp.baselines.rigid_model": "tests/test_hostile_input.py",
    "ocp.baselines.rigid_inverse_dynamics": "tests/test_hostile_input.py",
    "ocp.baselines.Shaper": "tests/test_hostile_input.py", "ocp.baselines.Shaper.residual_vibration": "tests/test_shapers.py",
    "ocp.baselines.first_flexible_mode": "tests/test_hostile_input.py",
}


def _public_callables_with_arguments() -> set[str]:
    import importlib
    found = set()
    for mn in WALKED_MODULES:
        mod = importlib.import_module(mn)
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if getattr(obj, "__module__", None) != mn:
                continue
            members = [(name, obj)]
            if inspect.isclass(obj):
                members += [(f"{name}.{k}", getattr(f, "__func__", f)) for k, f in vars(obj).items()
                            if not k.startswith("_") and inspect.isfunction(getattr(f, "__func__", f))]
            for qual, f in members:
                try:
                    if _arguments(f):
                        found.add(f"{mn}.{qual}")
                except (TypeError, ValueError):
                    continue
    return found


def test_every_public_function_is_walked_or_excused():
    found = _public_callables_with_arguments()
    missing = sorted(found - set(FUNCTIONS) - set(NOT_WALKED))
    assert not missing, f"public functions with arguments and no hostile-input walk: {missing}"
    stale = sorted(set(NOT_WALKED) - found)
    assert not stale, f"NOT_WALKED names functions that no longer exist: {stale}"
