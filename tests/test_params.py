"""Parameter sets: presets, validation and TOML round trip."""

import dataclasses
import math

import pytest

import flexmanip as fm
from flexmanip import JointParams, LinkParams, ManipulatorParams, Payload


def test_paper_preset_is_table_1():
    p = ManipulatorParams.paper(payload=True)
    assert p.n_links == 2
    for link in p.links:
        assert (link.length, link.mass_per_length, link.EI) == (0.5, 1.4, 270.0)
        assert (link.hub_inertia, link.hub_radius, link.n_elements) == (4e-3, 0.05, 2)
    for joint in p.joints:
        assert (joint.stiffness, joint.shaft_inertia) == (33000.0, 11e-3)
    assert (p.payload.mass, p.payload.inertia) == (0.5, 1.6e-3)
    assert ManipulatorParams.paper().payload == Payload(0.0, 0.0)


def test_toml_round_trip_is_exact(tmp_path):
    p = ManipulatorParams(
        links=(
            LinkParams(0.5, 1.4, 270.0, 2, 0.05, 4e-3, rayleigh_stiffness=1e-5),
            LinkParams(0.1 + 0.2, 1.0 / 3.0, 1e16, 0, 0.0, 0.0, hub_mass=0.123456789012345),
        ),
        joints=(JointParams(33000.0, 11e-3, damping=0.2), JointParams(math.inf, 0.0, motor_mass=1e-300)),
        payload=Payload(0.5, 1.6e-3),
        gravity=-9.80665,
        stiffening=False,
        tip_slope_coupling=False,
    )
    path = tmp_path / "arm.toml"
    p.to_toml(path)
    q = ManipulatorParams.from_toml(path)
    assert q == p
    assert q.links[1].length == 0.1 + 0.2  # bit-exact float
    assert isinstance(q.links[0].n_elements, int)


def test_replace_and_helpers():
    p = ManipulatorParams.paper()
    q = dataclasses.replace(p, gravity=0.0)
    assert q.gravity == 0.0 and p.gravity == 9.81
    assert all(l.n_elements == 8 for l in p.with_links(n_elements=8).links)
    assert all(j.rigid for j in p.with_joints(stiffness=math.inf).joints)
    u = ManipulatorParams.uniform(3, LinkParams(1.0, 1.0, 1.0), JointParams())
    assert u.n_links == 3


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(length=0.0), "length"),
        (dict(length=-1.0), "length"),
        (dict(mass_per_length=0.0), "mass_per_length"),
        (dict(EI=-5.0), "EI"),
        (dict(EI=math.inf), "EI"),
        (dict(length=math.nan), "length"),
        (dict(n_elements=-1), "n_elements"),
        (dict(hub_inertia=-1e-3), "hub_inertia"),
        (dict(hub_radius=math.inf), "hub_radius"),
        (dict(rayleigh_mass=-0.1), "rayleigh_mass"),
    ],
)
def test_link_validation(kwargs, match):
    base = dict(length=0.5, mass_per_length=1.4, EI=270.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        LinkParams(**base)


@pytest.mark.parametrize("bad", [2.5, "2", True])
def test_element_count_must_be_integer(bad):
    with pytest.raises(TypeError, match="n_elements"):
        LinkParams(0.5, 1.4, 270.0, n_elements=bad)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(stiffness=0.0), "stiffness"),
        (dict(stiffness=-1.0), "stiffness"),
        (dict(stiffness=math.nan), "stiffness"),
        (dict(shaft_inertia=-1.0), "shaft_inertia"),
        (dict(damping=-1.0), "damping"),
        (dict(motor_mass=math.inf), "motor_mass"),
    ],
)
def test_joint_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        JointParams(**kwargs)


def test_payload_and_arm_validation():
    with pytest.raises(ValueError, match="mass"):
        Payload(mass=-1.0)
    with pytest.raises(ValueError, match="inertia"):
        Payload(inertia=math.nan)
    link, joint = LinkParams(0.5, 1.4, 270.0), JointParams()
    with pytest.raises(ValueError, match="len\\(joints\\)"):
        ManipulatorParams(links=(link, link), joints=(joint,))
    with pytest.raises(ValueError, match="links"):
        ManipulatorParams(links=(), joints=())
    with pytest.raises(ValueError, match="gravity"):
        ManipulatorParams(links=(link,), joints=(joint,), gravity=math.inf)
    with pytest.raises(TypeError, match="links\\[0\\]"):
        ManipulatorParams(links=({"length": 1.0},), joints=(joint,))
    with pytest.raises(TypeError, match="stiffening"):
        ManipulatorParams(links=(link,), joints=(joint,), stiffening="yes")


def test_paper_preset_arguments_are_checked():
    with pytest.raises(TypeError, match="payload"):
        ManipulatorParams.paper(payload="yes")
    with pytest.raises(TypeError, match="n_elements"):
        ManipulatorParams.paper(n_elements=2.5)


def test_toml_rejects_unknown_keys(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(ManipulatorParams.paper().to_toml().replace("EI =", "E_I ="))
    with pytest.raises(ValueError, match="E_I"):
        ManipulatorParams.from_toml(path)


def test_model_rejects_wrong_type():
    with pytest.raises(TypeError, match="params"):
        fm.FlexibleManipulator({"links": []})
