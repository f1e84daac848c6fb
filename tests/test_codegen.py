"""Compiled model functions (flexmanip.codegen): values, Newton Jacobian, cache, fallback, switches.

The compiled right-hand side is checked against an independent solve of
``M(q) qdd = f`` (numpy), the frozen Newton Jacobian against central finite
differences of the compiled right-hand side at the freezing point, and a
compiled simulation against energy conservation.  Models are small (one or
two links, one or two elements) so that compiling takes about a second.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import warnings

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
from flexmanip import codegen

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")


def _params(n_links=2, n_elements=1, gravity=9.81, payload=0.3):
    p = fm.ManipulatorParams.paper(payload=True, n_elements=n_elements)
    if n_links == 1:
        p = fm.ManipulatorParams.uniform(1, p.links[0], p.joints[0], fm.Payload(mass=payload, inertia=1e-3))
    import dataclasses
    return dataclasses.replace(p, gravity=gravity)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    # a private cache, and compilation on even if FLEXMANIP_NO_COMPILE is set: these tests are about it
    d = tmp_path_factory.mktemp("flexmanip_cache")
    old = {k: os.environ.get(k) for k in ("FLEXMANIP_CACHE_DIR", "FLEXMANIP_NO_COMPILE")}
    os.environ["FLEXMANIP_CACHE_DIR"] = str(d)
    os.environ.pop("FLEXMANIP_NO_COMPILE", None)
    yield d
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="module")
def model(cache):
    return fm.FlexibleManipulator(_params(), compile=True)


def _random_states(model, n, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(scale=0.05, size=(n, model.nx))
    X[:, model.theta_indices] = rng.uniform(-np.pi, np.pi, size=(n, model.nu))
    X[:, model.nq:] *= 20
    return X, rng.normal(size=(n, model.nu))


def test_compiled_ode_solves_the_equations_of_motion(model):
    comp = model.compiled
    assert comp is not None and comp.library.is_file() and comp.library.parent == codegen.cache_dir()
    X, U = _random_states(model, 20)
    for x, u in zip(X, U):
        xdot = np.asarray(comp.ode(x, u)).ravel()
        q, qd = x[: model.nq], x[model.nq:]
        M = np.asarray(model.mass_matrix(q))
        f = np.asarray(model.force(x, u)).ravel()
        qdd = np.linalg.solve(M, f)
        np.testing.assert_array_equal(xdot[: model.nq], qd)
        np.testing.assert_allclose(xdot[model.nq:], qdd, rtol=1e-9, atol=1e-9 * np.abs(qdd).max())
        # the VM ode (LDL^T instead of ca.solve's QR) solves the same equations
        np.testing.assert_allclose(np.asarray(model.ode(x, u)).ravel()[model.nq:], qdd,
                                   rtol=1e-9, atol=1e-9 * np.abs(qdd).max())


def test_newton_jacobian_is_exact_at_the_freezing_point(model):
    # K and C are frozen at x = 0, u = 0: there the Newton Jacobian is the true one
    comp = model.compiled
    jac = ca.external("jac_ode_sim", str(comp.library))
    x0, u0 = np.zeros(model.nx), np.zeros(model.nu)
    Jx, Ju = (np.asarray(a) for a in jac(x0, u0, np.zeros(model.nx)))

    def fd(fun, v, h):
        cols = []
        for i in range(v.size):
            e = np.zeros(v.size)
            e[i] = h
            cols.append((np.asarray(fun(v + e)).ravel() - np.asarray(fun(v - e)).ravel()) / (2 * h))
        return np.column_stack(cols)

    Jx_fd = fd(lambda x: comp.ode(x, u0), x0, 1e-6)
    Ju_fd = fd(lambda u: comp.ode(x0, u), u0, 1e-3)
    np.testing.assert_allclose(Jx, Jx_fd, rtol=1e-5, atol=1e-6 * np.abs(Jx_fd).max())
    np.testing.assert_allclose(Ju, Ju_fd, rtol=1e-6, atol=1e-9 * np.abs(Ju_fd).max())
    # away from it, the input Jacobian M(q)^-1 B stays exact (it is linear in u)
    x1 = _random_states(model, 1, seed=3)[0][0]
    Ju1 = np.asarray(jac(x1, u0, np.zeros(model.nx))[1])
    np.testing.assert_allclose(Ju1, fd(lambda u: comp.ode(x1, u), u0, 1e-3), rtol=1e-6,
                               atol=1e-9 * np.abs(Ju1).max())


@pytest.mark.parametrize("compiled", [True, False])
def test_simulation_on_the_newton_jacobian_conserves_energy(cache, compiled):
    # no gravity, no torque, no damping: T + V constant.  CVODES integrates codegen.simulation_ode:
    # the compiled RHS, or the VM one with the Newton Jacobian as its custom Jacobian
    model = fm.FlexibleManipulator(_params(n_links=1, n_elements=2, gravity=0.0), compile=compiled)
    assert (model.compiled is not None) == compiled
    rhs = codegen.simulation_ode(model)
    assert rhs.class_name() == ("External" if compiled else "MXFunction")
    x0 = model.rest_state()
    x0[model.nq:] = 0.0
    x0[model.nq + model.theta_indices[0]] = 3.0            # spinning at 3 rad/s
    x0[model.elastic_indices[0][-2]] = 0.002                # tip bent 2 mm
    # BDF dissipates energy at a rate set by the tolerance: drift must shrink with it
    drift = []
    for rtol in (1e-8, 1e-10):
        res = fm.simulate(model, np.linspace(0, 0.1, 11), None, x0=x0, rtol=rtol, atol=rtol * 1e-2)
        assert res.success, res.message
        E = np.array([float(model.energy(x)) for x in res.x])
        drift.append(np.ptp(E) / abs(E[0]))
    assert drift[1] < 1e-6 and drift[1] < 0.1 * drift[0], drift
    assert np.max(np.abs(res.x[:, model.elastic_indices[0][-2]])) > 1e-3   # it did vibrate


def _run(code: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True,
                          text=True, timeout=300)


_PROBE = """
    import warnings, dataclasses, flexmanip as fm
    p = fm.ManipulatorParams.paper(payload=True, n_elements=1)
    p = dataclasses.replace(p, gravity=9.81)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        m = fm.FlexibleManipulator(p, compile=True)
    c = m.compiled
    print("COMPILED", c is not None, c.from_cache if c else None)
    print("WARNINGS", [type(x.message).__name__ for x in w])
"""


def test_cache_survives_a_second_process(model, cache):
    # the module fixture compiled this very model in this process; a fresh process must load it
    env = dict(os.environ, FLEXMANIP_CACHE_DIR=str(cache))
    mtime = model.compiled.library.stat().st_mtime_ns
    out = _run(_PROBE, env)
    assert out.returncode == 0, out.stderr
    assert "COMPILED True True" in out.stdout, out.stdout + out.stderr
    assert model.compiled.library.stat().st_mtime_ns == mtime


def test_fallback_without_compiler_warns_and_uses_the_vm(tmp_path, cache):
    empty = tmp_path / "bin"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env.update(PATH=str(empty), FLEXMANIP_CACHE_DIR=str(tmp_path / "cache"))
    out = _run(_PROBE + """
    import numpy as np
    r = fm.simulate(m, np.linspace(0, 0.01, 3), None, x0=m.rest_state([-1.5, 0.0]))
    print("SIM", r.success)
    """, env)
    assert out.returncode == 0, out.stderr
    assert "COMPILED False None" in out.stdout, out.stdout
    assert "CompilationWarning" in out.stdout and "SIM True" in out.stdout, out.stdout
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").glob("*.so"))


def test_switches(cache, monkeypatch):
    p = _params(n_links=1, n_elements=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                       # no warning when switched off
        assert fm.FlexibleManipulator(p, compile=False).compiled is None
        monkeypatch.setenv("FLEXMANIP_NO_COMPILE", "1")
        assert fm.FlexibleManipulator(p, compile=True).compiled is None
        assert fm.FlexibleManipulator(p).compiled is None
    monkeypatch.delenv("FLEXMANIP_NO_COMPILE")
    for bad in ("yes", 1, None):
        with pytest.raises(ValueError, match="compile must be True, False or 'auto'"):
            fm.FlexibleManipulator(p, compile=bad)


def test_cache_key_depends_on_the_model(cache):
    a = fm.FlexibleManipulator(_params(n_links=1, payload=0.3), compile=False)
    b = fm.FlexibleManipulator(_params(n_links=1, payload=0.3), compile=False)
    c = fm.FlexibleManipulator(_params(n_links=1, payload=0.4), compile=False)
    key = lambda m: codegen.model_key(m, "/usr/bin/cc", ("-O1",))  # noqa: E731
    assert key(a) == key(b) != key(c)
    assert key(a) != codegen.model_key(a, "/usr/bin/cc", ("-O2",))


def test_auto_compiles_big_models_only_when_cached(tmp_path, monkeypatch, cache):
    monkeypatch.setenv("FLEXMANIP_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "AUTO_MAX_INSTRUCTIONS", 10)      # every model counts as big
    p = _params(n_links=1, n_elements=1, payload=0.123)
    assert fm.FlexibleManipulator(p).compiled is None               # not cached: VM, no compilation
    assert not list(tmp_path.glob("*.so"))
    first = fm.FlexibleManipulator(p, compile=True).compiled        # explicit: compiles
    assert first is not None and not first.from_cache
    again = fm.FlexibleManipulator(p).compiled                      # auto: now found in the cache
    assert again is not None and again.from_cache and again.library == first.library


def test_cli_cache_command_lists_and_clears(tmp_path, monkeypatch, capsys, cache):
    from flexmanip.cli import main
    monkeypatch.setenv("FLEXMANIP_CACHE_DIR", str(tmp_path))
    (tmp_path / "flexmanip_0123.so").write_bytes(b"x" * 1000)
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path) in out and "libraries: 1" in out
    assert main(["cache", "--clear"]) == 0
    assert "removed 1 libraries" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.so"))


@pytest.mark.parametrize("n, k", [(1, 1), (2, 3), (5, 1), (12, 26)])
def test_spd_solve_matches_numpy(n, k):
    from flexmanip._symbolic import spd_solve
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    A = A @ A.T + n * np.eye(n)
    B = rng.normal(size=(n, k))
    Ms, Bs = ca.SX.sym("M", n, n), ca.SX.sym("B", n, k)
    X = np.asarray(ca.Function("f", [Ms, Bs], [spd_solve(Ms, Bs)])(A, B))
    np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-12, atol=1e-12)


def test_auto_compiles_a_big_model_when_the_run_pays_for_it(tmp_path, monkeypatch, cache):
    monkeypatch.setenv("FLEXMANIP_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "AUTO_MAX_INSTRUCTIONS", 10)      # every model counts as big
    p = _params(n_links=1, n_elements=1, payload=0.321)
    model = fm.FlexibleManipulator(p)
    w = codegen.highest_frequency_estimate(model)
    assert w > 0
    monkeypatch.setattr(codegen, "COMPILE_BREAK_EVEN", 0.01 * w)   # break-even after 0.01 s simulated
    assert not codegen.compile_pays(model, 0.005) and codegen.compile_pays(model, 0.02)
    # the SUNDIALS path's policy (the Radau integrator always runs compiled C of its own)
    fm.simulate(model, np.linspace(0.0, 0.005, 5), integrator="cvodes")    # short run: the VM
    assert model.compiled is None and not list(tmp_path.glob("*.so"))
    r = fm.simulate(model, np.linspace(0.0, 0.05, 11), integrator="cvodes")  # long run: compiled first
    assert r.success and r.metadata["compiled"] and model.compiled is not None
    assert list(tmp_path.glob("flexmanip_*.so"))
