"""The model interface (``flexmanip.ManipulatorModel``), its derived-function cache, and results
that remember which kind of model made them."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
import zipfile

import numpy as np
import pytest

import flexmanip as fm
from flexmanip.errors import ResultFileError

START, GOAL = (0.0, 0.0), (np.pi / 2, np.pi / 4)
FORMULATIONS = ("galerkin", "floating_frame")


@pytest.fixture(scope="module")
def full():
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    return fm.FlexibleManipulator(p, compile=False)


@pytest.fixture(scope="module")
def reduced(full):
    return {f: fm.reduce_model(full, n_modes=2, at=[START, GOAL], formulation=f, compile=False)
            for f in FORMULATIONS}


@pytest.fixture(scope="module")
def models(full, reduced):
    return [full, reduced["galerkin"], reduced["floating_frame"]]


def random_state(model, rng):
    n, nm = model.nu, model.nq - model.nu
    return np.concatenate([rng.uniform(-np.pi, np.pi, n), 1e-2 * rng.standard_normal(nm),
                           rng.standard_normal(n), 0.3 * rng.standard_normal(nm)])


# ----------------------------------------------------------------------
# the protocol
# ----------------------------------------------------------------------
def test_every_model_satisfies_the_protocol(models):
    for m in models:
        assert isinstance(m, fm.ManipulatorModel), type(m).__name__
    assert not isinstance(object(), fm.ManipulatorModel)


def test_what_kind_of_model(full, reduced):
    assert not full.is_reduced and full.full_model is full and full.reduction is None
    for f, red in reduced.items():
        assert red.is_reduced and red.full_model is full
        assert red.reduction == fm.ReductionRecipe(2, (START, GOAL), "free", 1e-8, f)
        assert red.formulation == f


def test_the_interface_means_the_same_on_every_model(models):
    """ode = [qdot, M^-1 f], B holds the torque on each shaft, names and indices agree, rest is at rest."""
    rng = np.random.default_rng(4)
    for m in models:
        assert m.nx == 2 * m.nq == len(m.state_names) and m.nu == m.params.n_links
        assert m.state_names[: m.nq] == m.coordinate_names
        assert [m.index(f"theta{i + 1}") for i in range(m.nu)] == m.theta_indices
        np.testing.assert_array_equal(m.input_matrix[m.theta_indices], np.eye(m.nu))
        x, u = random_state(m, rng), rng.standard_normal(m.nu)
        xdot = np.asarray(m.ode(x, u)).ravel()
        M = np.asarray(m.mass_matrix(x[: m.nq]))
        f = np.asarray(m.force(x, u)).ravel()
        np.testing.assert_allclose(xdot[: m.nq], x[m.nq:], rtol=0, atol=0)
        np.testing.assert_allclose(M @ xdot[m.nq:], f, rtol=1e-9, atol=1e-9 * np.abs(f).max())
        assert np.all(np.linalg.eigvalsh(M) > 0)
        E = float(m.energy(x))
        assert E == pytest.approx(float(m.kinetic_energy(x)) + float(m.potential_energy(x)), rel=1e-12)
        x0 = m.rest_state(GOAL)
        np.testing.assert_allclose(np.asarray(m.ode(x0, np.zeros(m.nu))).ravel(), 0.0, atol=1e-12)  # g = 0
        assert np.asarray(m.tip_deflection(x0)).shape == (m.nu, 1)
        assert np.asarray(m.centerline(x0)).shape[1] == m.centerline_link.size


def test_a_reduction_is_built_by_the_base_constructor(full, reduced):
    for red in reduced.values():
        assert isinstance(red, fm.FlexibleManipulator)
        assert not hasattr(red, "_layout")                    # no faked per-link layout
        assert red.theta_indices == list(range(red.nu)) and red.psi_indices == []
        assert isinstance(red.cache, fm.DerivedCache) and red.cache is not full.cache
        assert red.build_time > 0 and red.params is full.params


def test_reduced_energy_is_the_full_energy_of_the_expanded_state(full, reduced):
    """The Galerkin reduction's energy is the full model's (exactly); the floating frame's to second order."""
    rng = np.random.default_rng(5)
    for f, tol in (("galerkin", 1e-12), ("floating_frame", 1e-4)):
        red = reduced[f]
        x = random_state(red, rng)
        assert float(red.energy(x)) == pytest.approx(float(full.energy(red.expand(x))), rel=tol)


def test_index_names_the_argument_and_what_is_allowed(full, reduced):
    with pytest.raises(TypeError, match=r"name must be a state name \(str.*theta1.*got 3 \(int\)"):
        full.index(3)
    with pytest.raises(TypeError, match="name must be a state name.*eta1"):
        reduced["galerkin"].index(np.int64(0))
    with pytest.raises(KeyError, match="unknown state name 'nope'"):
        full.index("nope")
    assert full.index("w1_2_dot") == full.nq + full.coordinate_names.index("w1_2")


# ----------------------------------------------------------------------
# the cache of derived functions
# ----------------------------------------------------------------------
def test_derived_cache_builds_once_and_not_on_failure():
    cache, calls = fm.DerivedCache(), []
    assert cache.get("t.a", lambda: calls.append(1) or "A") == "A"
    assert cache.get("t.a", lambda: calls.append(1) or "B") == "A" and calls == [1]

    def boom():
        raise RuntimeError("no compiler")

    with pytest.raises(RuntimeError):
        cache.get("t.b", boom)
    assert "t.b" not in cache and cache.get("t.b", lambda: 2) == 2
    cache.set("t.b", 3)
    assert cache["t.b"] == 3 and sorted(cache.keys()) == ["t.a", "t.b"] and len(cache) == 2
    cache.clear()
    assert len(cache) == 0


def test_derived_cache_builds_once_under_threads():
    cache, calls, out = fm.DerivedCache(), [], []
    gate = threading.Barrier(8)

    def slow():
        calls.append(1)
        time.sleep(0.05)
        return object()

    def worker():
        gate.wait()
        out.append(cache.get("t.slow", slow))

    threads = [threading.Thread(target=worker) for _ in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(calls) == 1 and len(out) == 8 and all(o is out[0] for o in out)


def test_derived_functions_live_in_the_model_cache(reduced):
    """linearize, modal analysis, mode plots and simulation keep what they build in model.cache, and reuse it."""
    red = fm.reduce_model(reduced["galerkin"].full_model, n_modes=1, at=[START], compile=False)
    x = red.rest_state(GOAL)
    lin = fm.linearize(red, x)
    names = {"linearize.Mf", "linearize.fx", "linearize.fu", "linearize.out"}
    assert names <= set(red.cache.keys())
    fx = red.cache["linearize.fx"]
    again = fm.linearize(red, x)
    assert red.cache["linearize.fx"] is fx                     # not rebuilt
    np.testing.assert_array_equal(again.A, lin.A)
    full = red.full_model
    fm.modal_analysis(full, full.rest_state(GOAL))
    assert "modal.kinematic_jacobians" in full.cache
    from flexmanip.plotting_modes import mode_displacement
    mode_displacement(fm.modal_analysis(red, x), 0)
    assert "plotting_modes.centerline_jacobian" in red.cache
    fm.simulate(red, np.linspace(0.0, 0.01, 3))
    assert len(red.cache["simulate.integrators"]) == 1
    assert red.cache["codegen.compiled"] is None               # compile=False


# ----------------------------------------------------------------------
# results remember the kind of model
# ----------------------------------------------------------------------
T = np.linspace(0.0, 0.05, 6)


def torque(t):
    return [2.0 * np.sin(20 * t), -1.0]


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_a_reloaded_reduced_result_rebuilds_the_reduced_model(reduced, formulation, tmp_path):
    red = reduced[formulation]
    res = fm.simulate(red, T, torque)
    assert res.success and res.model_kind == "reduced" and res.reduction == red.reduction
    loaded = fm.SimulationResult.load(res.save(tmp_path / "r.npz"))
    assert loaded == res and loaded.model is None
    model = loaded.get_model()
    assert type(model) is type(red) and model.is_reduced and model.reduction == red.reduction
    np.testing.assert_array_equal(model.basis, red.basis)
    rng = np.random.default_rng(6)
    x, u = random_state(red, rng), rng.standard_normal(red.nu)
    np.testing.assert_allclose(np.asarray(model.ode(x, u)), np.asarray(red.ode(x, u)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(loaded.tip_deflection, res.tip_deflection, rtol=0, atol=1e-15)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_csv_records_the_reduced_model(reduced, formulation, tmp_path):
    red = reduced[formulation]
    res = fm.simulate(red, T, torque)
    path = res.save(tmp_path / "r.csv")
    lines = path.read_text().splitlines()
    assert lines[1].startswith("# flexmanip model: ")
    assert json.loads(lines[1][len("# flexmanip model: "):])["reduction"]["formulation"] == formulation
    loaded = fm.SimulationResult.load(path)
    assert loaded.model_kind == "reduced" and loaded.reduction == red.reduction
    np.testing.assert_array_equal(loaded.x, res.x)


def test_full_results_and_old_files_are_full_model_results(full, tmp_path):
    res = fm.simulate(full, T, torque)
    assert res.model_kind == "full" and res.reduction is None
    csv = res.save(tmp_path / "r.csv").read_text().splitlines()
    assert csv[1].startswith("t,")                              # a full model's CSV layout is unchanged
    path = res.save(tmp_path / "r.npz")
    # a file written before the model kind was recorded: the same without the header's "model"
    with np.load(path) as data:
        entries = {k: data[k] for k in data.files}
    header = json.loads(str(entries["header"]))
    del header["model"]
    entries["header"] = np.array(json.dumps(header))
    old = tmp_path / "old.npz"
    with open(old, "wb") as fh:
        np.savez(fh, **entries)
    loaded = fm.SimulationResult.load(old)
    assert loaded.model_kind == "full" and loaded.reduction is None
    model = loaded.get_model()
    assert not model.is_reduced
    np.testing.assert_allclose(loaded.end_effector, res.end_effector, rtol=0, atol=1e-15)


def test_a_reduction_of_a_hand_written_basis_cannot_be_rebuilt(reduced, tmp_path):
    red = reduced["galerkin"]
    hand = fm.ReducedManipulator(red.full_model, red.basis, compile=False)
    assert hand.is_reduced and hand.reduction is None
    res = fm.simulate(hand, T, torque)
    assert res.model_kind == "reduced" and res.reduction is None
    loaded = fm.SimulationResult.load(res.save(tmp_path / "r.npz"))
    with pytest.raises(ValueError, match="reduced model without a ReductionRecipe"):
        loaded.get_model()


def test_model_kind_is_checked(full, reduced):
    args = (T[:2], np.zeros((2, full.nx)), np.zeros((2, full.nu)), full.state_names)
    with pytest.raises(ValueError, match="model_kind must be one of"):
        fm.SimulationResult(*args, model_kind="modal")
    with pytest.raises(ValueError, match="model_kind"):
        fm.SimulationResult(*args, model=full, model_kind="reduced")
    with pytest.raises(ValueError, match="reduction.*'full'"):
        fm.SimulationResult(*args, reduction=reduced["galerkin"].reduction)
    with pytest.raises(TypeError, match="reduction must be a flexmanip.ReductionRecipe"):
        fm.SimulationResult(*args, model_kind="reduced", reduction={"n_modes": 2})


@pytest.mark.parametrize("record, match", [
    ({"kind": "modal", "reduction": None}, "model kind"),
    ({"kind": "full", "reduction": {"n_modes": 2, "at": [[0.0, 0.0]]}}, "kind is 'full'"),
    ({"kind": "reduced", "reduction": {"n_modes": 0, "at": [[0.0, 0.0]]}}, "n_modes"),
    ({"kind": "reduced", "reduction": {"n_modes": 2, "at": [[0.0, 0.0]], "mesh": 3}}, "mesh"),
    ("reduced", "model record"),
])
def test_a_bad_model_record_is_a_result_file_error(full, tmp_path, record, match):
    path = fm.SimulationResult(T[:2], np.zeros((2, full.nx)), np.zeros((2, full.nu)), full.state_names,
                               params=full.params).save(tmp_path / "r.npz")
    with np.load(path) as data:
        entries = {k: data[k] for k in data.files}
    header = json.loads(str(entries["header"]))
    header["model"] = record
    entries["header"] = np.array(json.dumps(header))
    with open(path, "wb") as fh:
        np.savez(fh, **entries)
    with pytest.raises(ResultFileError, match=match):
        fm.SimulationResult.load(path)
    assert zipfile.is_zipfile(path)


# ----------------------------------------------------------------------
# the recipe
# ----------------------------------------------------------------------
def test_recipe_round_trip_and_apply(reduced):
    red = reduced["floating_frame"]
    r = red.reduction
    assert fm.ReductionRecipe.from_dict(json.loads(json.dumps(r.to_dict()))) == r
    again = r.apply(red.full_model, compile=False)
    np.testing.assert_array_equal(again.basis, red.basis)
    np.testing.assert_array_equal(again.frequencies, red.frequencies)
    # reduce_model's default configuration is recorded explicitly
    assert fm.reduce_model(red.full_model, n_modes=1, compile=False).reduction.at == ((0.0, 0.0),)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"n_modes": 2.0, "at": [[0.0]]}, TypeError, "n_modes"),
    ({"n_modes": 0, "at": [[0.0]]}, ValueError, "n_modes"),
    ({"n_modes": 1, "at": [0.0, 0.0]}, ValueError, "at"),
    ({"n_modes": 1, "at": [[np.nan]]}, ValueError, "at"),
    ({"n_modes": 1, "at": np.zeros((0, 2))}, ValueError, "at"),
    ({"n_modes": 1, "at": [[0.0]], "shafts": "held"}, ValueError, "shafts"),
    ({"n_modes": 1, "at": [[0.0]], "rank_tol": 1.0}, ValueError, "rank_tol"),
    ({"n_modes": 1, "at": [[0.0]], "formulation": "modal"}, ValueError, "formulation"),
])
def test_bad_recipes(kwargs, error, match):
    with pytest.raises(error, match=match):
        fm.ReductionRecipe(**kwargs)


def test_bad_recipe_dicts():
    with pytest.raises(TypeError, match="data must be a dict"):
        fm.ReductionRecipe.from_dict([("n_modes", 1)])
    with pytest.raises(ValueError, match="has no at"):
        fm.ReductionRecipe.from_dict({"n_modes": 1})
    with pytest.raises(ValueError, match="unknown reduction recipe key.*'modes'"):
        fm.ReductionRecipe.from_dict({"n_modes": 1, "at": [[0.0]], "modes": 3})
