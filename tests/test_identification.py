"""Parameter identification (ocp.identify): recovery on synthetic records, the record checks, paths.

The synthetic records come from flexmanip.simulate (its own integrator at a tight tolerance, not the
identification's fixed-step Radau collocation) with Gaussian noise of known level; the estimates'
errors are judged against the standard errors the fit reports.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest

import flexmanip as fm
import ocp
from ocp.identification import paths as P
from ocp.identification.data import as_record, read_csv

ENCODER, GAUGE = 1e-5, 1e-6


def one_link(payload=True):
    """The paper's first link alone: two elements, rigid joint, payload, horizontal plane (10 states)."""
    p = fm.ManipulatorParams.paper(payload=payload)
    return dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0).with_joints(
        stiffness=math.inf)


@pytest.fixture(scope="module")
def clean_record():
    """0.3 s at 1 kHz of tau = 2 sin(4 pi t) on the one-link arm, noise-free."""
    p = one_link()
    t = np.linspace(0.0, 0.3, 301)
    res = fm.simulate(fm.FlexibleManipulator(p), t, lambda s: np.array([2.0 * np.sin(4 * np.pi * s)]),
                      rtol=1e-10, atol=1e-12)
    assert res.success
    return p, res


def noisy(res, seed):
    rng = np.random.default_rng(seed)
    return {"t": res.t, "tau1": res.u[:, 0],
            "theta1": res["theta1"] + ENCODER * rng.standard_normal(res.t.size),
            "tip_deflection_1": res.tip_deflection[:, 0] + GAUGE * rng.standard_normal(res.t.size)}


EST = ["links[0].EI", "payload.mass"]


@pytest.fixture(scope="module")
def fits(clean_record):
    """Fits of three noisy records from a start 40 % off."""
    p, res = clean_record
    start = P.with_values(p, {"links[0].EI": 1.4 * 270.0, "payload.mass": 0.6 * 0.5})
    return [ocp.identify(start, noisy(res, seed), EST, noise={"theta": ENCODER, "tip_deflection": GAUGE})
            for seed in range(3)]


# --------------------------------------------------------------------------
# recovery
# --------------------------------------------------------------------------
def test_recovers_the_truth_within_its_standard_errors(clean_record, fits):
    p, _ = clean_record
    truth = {e: P.get_value(p, e) for e in EST}
    z = []
    for r in fits:
        assert r.success, r.message
        for e in EST:
            z.append((r.estimates[e] - truth[e]) / r.standard_errors[e])
            assert r.standard_errors[e] < 0.01 * truth[e]
    z = np.array(z)
    assert np.abs(z).max() < 3.5, z
    # the spread over seeds is what the standard errors say (6 draws: mean z^2 ~ 1, < 3 at 99 %)
    assert np.mean(z ** 2) < 3.0, z


def test_known_noise_gives_unit_residual_variance(fits):
    for r in fits:
        assert 0.8 < r.statistics["sigma2"] < 1.25
        assert r.statistics["rms"]["theta1"] == pytest.approx(ENCODER, rel=0.2)
        assert r.statistics["rms"]["tip_deflection_1"] == pytest.approx(GAUGE, rel=0.2)


def test_estimated_noise_levels(clean_record):
    p, res = clean_record
    start = P.with_values(p, {"links[0].EI": 300.0})
    r = ocp.identify(start, noisy(res, 7), ["links[0].EI"])
    assert r.success
    assert r.noise["theta1"] == pytest.approx(ENCODER, rel=0.15)
    assert r.noise["tip_deflection_1"] == pytest.approx(GAUGE, rel=0.15)
    assert abs(r.estimates["links[0].EI"] - 270.0) < 3.5 * r.standard_errors["links[0].EI"]


def test_identified_params_round_trip_through_toml(fits, tmp_path):
    r = fits[0]
    path = tmp_path / "arm.toml"
    r.params.to_toml(path)
    back = fm.ManipulatorParams.from_toml(path)
    assert back == r.params
    for e in EST:
        assert P.get_value(back, e) == r.estimates[e]


def test_result_table_plot_and_frame(fits):
    import matplotlib.pyplot as plt

    r = fits[0]
    df = r.to_pandas()
    assert df.index.name == "t"
    assert {"theta1", "theta1_fit", "theta1_residual", "tip_deflection_1_fit"} <= set(df.columns)
    assert np.allclose(df["theta1_residual"], r.residuals["theta1"])
    assert set(r.parameters().index) == set(EST)
    assert r.correlation.shape == (2, 2) and np.allclose(np.diag(r.correlation), 1.0)
    axes = r.plot()
    assert len(axes) == 2
    fig, ax = plt.subplots()
    assert r.plot(["theta1"], ax=ax) is ax
    plt.close("all")
    assert "links[0].EI" in r.summary()


# --------------------------------------------------------------------------
# record layouts and checks
# --------------------------------------------------------------------------
def test_layouts_give_the_same_record(clean_record, tmp_path):
    p, res = clean_record
    model = fm.FlexibleManipulator(p, compile=False)
    a = as_record(res, model)
    b = as_record(res.to_pandas(), model)
    assert a.names == b.names == ("theta1", "tip_deflection_1")
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
    csv = tmp_path / "lab.csv"
    with open(csv, "w") as fh:
        fh.write("time,motor_torque,encoder,gauge\n")
        for k in range(res.t.size):
            fh.write(f"{float(res.t[k])!r},{float(res.u[k, 0])!r},{float(res['theta1'][k])!r},"
                     f"{float(res.tip_deflection[k, 0])!r}\n")
    cols = read_csv(csv, columns={"time": "t", "motor_torque": "tau1", "encoder": "theta1",
                                  "gauge": "tip_deflection_1"})
    c = as_record(cols, model)
    assert np.array_equal(c.y, a.y)


@pytest.fixture
def record(clean_record):
    return noisy(clean_record[1], 0)


@pytest.mark.parametrize("change, match", [
    (lambda d: d["theta1"].__setitem__(5, np.nan), r"'theta1'.*NaN.*row 5"),
    (lambda d: d["t"].__setitem__(10, d["t"][9]), r"strictly increasing.*t\[9\]"),
    (lambda d: d.pop("tau1"), r"torques tau1 .*missing"),
])
def test_bad_records_name_the_column(clean_record, record, change, match):
    p = clean_record[0]
    d = {k: np.array(v, dtype=float) for k, v in record.items()}
    change(d)
    with pytest.raises(ValueError, match=match):
        ocp.identify(p, d, EST)


def test_too_short_record(clean_record, record):
    d = {k: np.asarray(v)[:5] for k, v in record.items()}
    with pytest.raises(ValueError, match="too short"):
        ocp.identify(clean_record[0], d, EST)


def test_unknown_output_and_noise(clean_record, record):
    p = clean_record[0]
    with pytest.raises(ValueError, match="unknown output 'theta7'"):
        ocp.identify(p, record, EST, outputs=["theta7"])
    with pytest.raises(ValueError, match=r"noise: \['psi'\] match no fitted output"):
        ocp.identify(p, record, EST, noise={"theta": 1e-5, "tip_deflection": 1e-6, "psi": 1.0})


@pytest.mark.parametrize("path, match", [
    ("links[0].stiffness", "unknown parameter path"),
    ("links[3].EI", r"indices 0..0"),
    ("joints[0].stiffness", "rigid"),
    ("links[0].rayleigh_mass", "starts at 0.0"),
    ("payload.colour", "unknown parameter path"),
])
def test_bad_paths(clean_record, record, path, match):
    with pytest.raises(ValueError, match=match):
        ocp.identify(clean_record[0], record, [path])


def test_unidentifiable_parameter_is_refused(clean_record, record):
    d = dict(record)
    d["tau1"] = np.zeros_like(d["t"])          # the arm never moves: nothing depends on EI
    with pytest.raises(ValueError, match=r"\['links\[0\].EI', 'payload.mass'\] cannot be identified"):
        ocp.identify(clean_record[0], d, EST)


def test_unknown_keyword_refused(clean_record, record):
    with pytest.raises(TypeError):
        ocp.identify(clean_record[0], record, EST, tolerance=1e-3)


# --------------------------------------------------------------------------
# paths
# --------------------------------------------------------------------------
def test_paths_get_and_replace():
    p = fm.ManipulatorParams.paper(payload=True)
    q = P.with_values(p, {"links[1].EI": 123.0, "joints[0].damping": 0.5, "payload.inertia": 2e-3,
                          "gravity": 9.0})
    assert q.links[1].EI == 123.0 and q.links[0].EI == 270.0
    assert q.joints[0].damping == 0.5 and q.payload.inertia == 2e-3 and q.gravity == 9.0
    assert P.get_value(q, "links[1].EI") == 123.0
    assert P.check_paths(p, [" links[0].EI", "payload.mass"]) == ["links[0].EI", "payload.mass"]
    with pytest.raises(ValueError, match="listed twice"):
        P.check_paths(p, ["payload.mass", "payload.mass"])
    with pytest.raises(TypeError, match="list of parameter paths"):
        P.check_paths(p, "payload.mass")
