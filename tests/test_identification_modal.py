"""Identification from natural frequencies (tap tests) and experiment design (Fisher information)."""

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
import ocp
from ocp.identification import paths as P
from ocp.identification.modal_fit import modal_frequencies


def paper_horizontal():
    return dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)


def one_link():
    p = paper_horizontal()
    return dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1]).with_joints(stiffness=math.inf)


@pytest.mark.parametrize("lock", [False, True])
def test_frequencies_are_those_of_modal_analysis(lock):
    p = paper_horizontal()
    ref = np.asarray(fm.natural_frequencies(fm.FlexibleManipulator(p), lock_motors=lock))
    ours = modal_frequencies(p, lock_motors=lock)
    assert ours.size == ref.size
    assert np.allclose(ours, ref, rtol=1e-8)


def test_fit_frequencies_recovers_the_stiffnesses():
    true = paper_horizontal()
    measured = np.asarray(fm.natural_frequencies(fm.FlexibleManipulator(true)))[:3]
    start = P.with_values(true, {"links[0].EI": 350.0, "links[1].EI": 200.0})
    fit = ocp.fit_frequencies(start, measured, ["links[0].EI", "links[1].EI"])
    assert fit.success
    for e in ("links[0].EI", "links[1].EI"):
        assert fit.estimates[e] == pytest.approx(270.0, rel=1e-6)
    assert np.abs(fit.relative_errors).max() < 1e-8
    assert np.allclose(fit.to_pandas()["measured_hz"], measured / (2 * np.pi))
    # and the fitted arm's modal analysis gives the measured frequencies
    again = np.asarray(fm.natural_frequencies(fm.FlexibleManipulator(fit.params)))[:3]
    assert np.allclose(again, measured, rtol=1e-7)


def test_fit_frequencies_refuses_more_parameters_than_frequencies():
    with pytest.raises(ValueError, match="cannot be fitted to 1 frequencies"):
        ocp.fit_frequencies(paper_horizontal(), [300.0], ["links[0].EI", "links[1].EI"])


def test_free_response_modes_of_two_damped_sines():
    t = np.arange(0.0, 1.0, 1e-3)
    w, z = np.array([2 * np.pi * 50.0, 2 * np.pi * 144.0]), np.array([0.01, 0.02])
    y = sum(a * np.exp(-zk * wk * t) * np.cos(wk * np.sqrt(1 - zk ** 2) * t + ph)
            for a, wk, zk, ph in zip([1e-3, 3e-4], w, z, [0.3, 1.1]))
    y = y + 1e-6 * np.random.default_rng(0).standard_normal(t.size)
    m = ocp.free_response_modes(t, y, n_modes=2)
    assert np.allclose(m.frequencies, w, rtol=1e-4)
    assert np.allclose(m.damping_ratios, z, rtol=0.02)
    assert m.rms_residual < 2e-6
    assert list(m.to_pandas().columns) == ["frequency_hz", "damping_ratio", "amplitude"]
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    assert m.plot(ax=ax) is ax
    plt.close("all")


def test_tap_test_on_the_simulated_arm_gives_its_natural_frequencies():
    """A free vibration from a bent link, measured by the tip gauge, has the modal-analysis frequencies."""
    p = one_link()
    model = fm.FlexibleManipulator(p)
    x0 = model.rest_state()
    x0[model.index("w1_2")] = 1e-3                     # bent link, let go
    x0[model.index("w1_1")] = 0.35e-3
    t = np.arange(0.0, 0.5, 2e-4)
    res = fm.simulate(model, t, np.zeros((t.size, 1)), x0=x0, rtol=1e-9, atol=1e-12)
    modes = ocp.free_response_modes(t, res.tip_deflection[:, 0], n_modes=2, f_max=1000.0)
    ref = np.asarray(fm.natural_frequencies(model))[:2]
    assert np.allclose(modes.frequencies, ref, rtol=2e-3)
    assert np.all(modes.damping_ratios < 1e-3)          # undamped arm


def test_multisine_stays_within_the_torque_limits():
    t, u = ocp.multisine(1.0, [2.0, 1.0], sample_rate=1000.0)
    assert u.shape == (t.size, 2)
    assert np.allclose(np.abs(u).max(axis=0), [2.0, 1.0])
    assert np.allclose(u[0], 0.0) and np.allclose(u[-1], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="Nyquist"):
        ocp.multisine(1.0, 1.0, sample_rate=100.0, frequencies=[10.0, 60.0])


def test_fisher_information_sees_stiffness_through_the_gauge():
    p = one_link()
    t = np.linspace(0.0, 0.2, 201)
    u = 2.0 * np.sin(4 * np.pi * t)[:, None]
    est = ["links[0].EI", "payload.mass"]
    both = ocp.fisher_information(p, t, u, est, noise={"theta1": 1e-5, "tip_deflection_1": 1e-6})
    enc = ocp.fisher_information(p, t, u, est, noise={"theta1": 1e-5})
    gauge = ocp.fisher_information(p, t, u, est, noise={"tip_deflection_1": 1e-6})
    assert np.all(np.linalg.eigvalsh(both.matrix) > 0)
    # independent measurements add their information, and an added sensor can only lower the errors
    assert np.allclose(both.matrix, enc.matrix + gauge.matrix, rtol=1e-9)
    for e in est:
        assert both.relative_standard_errors[e] < enc.relative_standard_errors[e]
        assert both.relative_standard_errors[e] < gauge.relative_standard_errors[e]
    assert both.condition_number >= 1.0
    assert set(both.to_pandas().index) == set(est)
    import matplotlib.pyplot as plt

    both.plot()
    plt.close("all")
