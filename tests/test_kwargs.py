"""Every public function that takes ``**kwargs``/``**options`` refuses an unknown keyword.

In the style of python-control's ``control/tests/kwargs_test.py``: the public
callables of :mod:`flexmanip` and :mod:`ocp` (every public module, their
classes' methods) are found by introspection; each one with a ``**`` parameter
must have an entry in :data:`KWARG_TESTS` that calls it with a misspelt
keyword and expects a ``TypeError``/``ValueError`` naming it.  A new function
with ``**kwargs`` and no entry fails :func:`test_every_kwargs_function_is_tested`.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import warnings

import numpy as np
import pytest

import flexmanip as fm
import ocp

BOGUS = "bogus_keyword_xyz"


def _public_kwargs_callables():
    found = {}
    for pkg in (fm, ocp):
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name.startswith("_"):
                continue
            mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
            for name, obj in vars(mod).items():
                if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                    continue
                members = [(name, obj)]
                if inspect.isclass(obj) and getattr(obj, "_is_protocol", False):
                    # a typing.Protocol (ocp.Controller, ocp.Method) is an interface: its methods are stubs and
                    # its __init__ typing's (*args, **kwargs); the classes that implement it are walked instead
                    continue
                if inspect.isclass(obj):
                    members = [(f"{name}.{k}", getattr(v, "__func__", v)) for k, v in vars(obj).items()
                               if (not k.startswith("_") or k == "__init__")
                               and (inspect.isfunction(getattr(v, "__func__", v)))]
                for qual, f in members:
                    try:
                        sig = inspect.signature(f)
                    except (TypeError, ValueError):
                        continue
                    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
                        found[f"{mod.__name__}.{qual}"] = f
    return found


@pytest.fixture(scope="module")
def model():
    link = fm.LinkParams(length=0.5, mass_per_length=1.4, EI=270.0, n_elements=1)
    return fm.FlexibleManipulator(fm.ManipulatorParams.uniform(1, link, fm.JointParams(), fm.Payload()),
                                  compile=False)


T = np.linspace(0.0, 0.01, 3)

def _servo(m):
    """A servo on the small arm (an unshaped move of 0.2 rad in 0.1 s)."""
    import ocp
    return ocp.servo(m, ocp.unshaped_move(m, [0.0], [0.2], 0.1), 1.0, 0.1, start=[0.0], goal=[0.2])


_MPCS: dict = {}


def _mpc(m):
    """An MPC on the small arm (the same unshaped move), built once."""
    if id(m) not in _MPCS:
        _MPCS[id(m)] = ocp.MPC(m, ocp.unshaped_move(m, [0.0], [0.2], 0.1), start=[0.0], goal=[0.2],
                               torque_limit=100.0, duration=0.1)
    return _MPCS[id(m)]


KWARG_TESTS = {
    "ocp.mpc.MPC.simulate": lambda m: _mpc(m).simulate(m, T, **{BOGUS: 1}),
    "ocp.mpc.MPC.residual": lambda m: _mpc(m).residual(m, 0.01, **{BOGUS: 1}),
    "ocp.servo.Servo.simulate": lambda m: _servo(m).simulate(m, T, **{BOGUS: 1}),
    "ocp.servo.Servo.residual": lambda m: _servo(m).residual(m, 0.01, **{BOGUS: 1}),
    "flexmanip.simulate.simulate": lambda m: fm.simulate(m, T, **{BOGUS: 1}),
    "flexmanip.simulate.simulate_motion": lambda m: fm.simulate_motion(m, T, fm.SmoothSpinUp(1.0, 1.0), **{BOGUS: 1}),
    "flexmanip.modal.natural_frequencies": lambda m: fm.natural_frequencies(m, **{BOGUS: 1}),
    "flexmanip.modal.ModalResult.plot": lambda m: fm.modal_analysis(m).plot(1, **{BOGUS: 1}),
    "flexmanip.params.ManipulatorParams.uniform": lambda m: fm.ManipulatorParams.uniform(
        1, m.params.links[0], m.params.joints[0], **{BOGUS: 1}),
    "flexmanip.params.ManipulatorParams.with_links": lambda m: m.params.with_links(**{BOGUS: 1}),
    "flexmanip.params.ManipulatorParams.with_joints": lambda m: m.params.with_joints(**{BOGUS: 1}),
    "ocp.problem.RestToRest.replace": lambda m: ocp.RestToRest(m, [0.0], [0.1], 0.2, intervals=4, degree=2).replace(
        **{BOGUS: 1}),
    "ocp.robust.robust_rest_to_rest": lambda m: ocp.robust_rest_to_rest(
        m, [0.0], [1.0], 1.0, payload_masses=[0.0], **{BOGUS: 1}),
    "ocp.problem.RestToRest.solve": lambda m: ocp.RestToRest(m, [0.0], [0.1], 0.2, intervals=4, degree=2).solve(
        **{BOGUS: 1}),
    "ocp.methods.default_method": lambda m: ocp.methods.default_method(**{BOGUS: 1}),
    "flexmanip.codegen.try_compile": lambda m: _no_warnings(lambda: fm.codegen.try_compile(m, **{BOGUS: 1})),
    "ocp.controller.Controller.simulate": lambda m: _servo(m).simulate(m, T, **{BOGUS: 1}),
    "ocp.controller.Controller.residual": lambda m: _servo(m).residual(m, 0.01, **{BOGUS: 1}),
    "ocp.methods.default_method": lambda m: ocp.methods.default_method(**{BOGUS: 1}),
    "ocp.problem.RestToRest.solve": lambda m: ocp.RestToRest(m, [0.0], [0.1], 0.2, intervals=4, degree=2).solve(
        **{BOGUS: 1}),
}

# public functions whose unknown-keyword check is known to be missing (strict xfail): none
KNOWN_GAPS: dict[str, str] = {}


def _no_warnings(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn()


def test_every_kwargs_function_is_tested():
    missing = sorted(set(_public_kwargs_callables()) - set(KWARG_TESTS))
    assert not missing, f"public functions with **kwargs and no unknown-keyword test: {missing}"


@pytest.mark.parametrize("qualname", sorted(KWARG_TESTS))
def test_unknown_keyword_is_refused(qualname, model):
    if qualname in KNOWN_GAPS:
        pytest.xfail(KNOWN_GAPS[qualname])
    with pytest.raises((TypeError, ValueError), match=BOGUS):
        KWARG_TESTS[qualname](model)
