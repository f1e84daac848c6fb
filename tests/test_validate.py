"""The validation layer (flexmanip._validate): what it accepts, what it refuses and what it says."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from flexmanip import _validate as v


@pytest.mark.parametrize("good", [1, 1.5, np.float32(1.5), np.int64(3), np.float64(2.0), np.array(2.0),
                                  np.uint8(4)])
def test_real_accepts_numbers_and_numpy_scalars(good):
    out = v.real("x", good)
    assert type(out) is float and out == float(good)


@pytest.mark.parametrize("bad, exc", [
    (True, TypeError), (np.bool_(False), TypeError), ("1", TypeError), (1j, TypeError),
    (np.complex128(1), TypeError), (None, TypeError), ([1.0], TypeError), (np.ones(1), TypeError),
    (math.nan, ValueError), (math.inf, ValueError), (-math.inf, ValueError), (10 ** 400, ValueError),
])
def test_real_refuses(bad, exc):
    with pytest.raises(exc, match="^rtol must be a real number"):
        v.real("rtol", bad)


def test_real_range_and_inf():
    assert v.real("m", 0.0, low=0.0) == 0.0
    with pytest.raises(ValueError, match=r"m must be a real number > 0 .*got 0\.0"):
        v.real("m", 0.0, low=0.0, low_inclusive=False)
    with pytest.raises(ValueError, match=r"<= 1"):
        v.real("zeta", 1.5, high=1.0)
    assert v.real("k", math.inf, low=0.0, allow_inf=True) == math.inf
    assert v.positive("k", np.float32(2)) == 2.0
    with pytest.raises(ValueError, match="k must be a real number > 0"):
        v.positive("k", -1)


def test_integer_and_boolean():
    assert v.integer("n", np.int64(3), low=1) == 3
    for bad in (True, 3.0, "3", None, np.float64(3)):
        with pytest.raises(TypeError, match="n must be an integer"):
            v.integer("n", bad)
    with pytest.raises(ValueError, match="n must be an integer >= 1 and <= 1e\\+09, got 0"):
        v.integer("n", 0, low=1)
    # every count has an upper bound unless the caller says otherwise: no OverflowError in C later
    with pytest.raises(ValueError, match="max_num_steps must be an integer >= 1 and <= 1e\\+09"):
        v.integer("max_num_steps", 2**70, low=1)
    assert v.integer("seed", 2**70, low=0, high=None) == 2**70
    assert v.boolean("b", np.bool_(True)) is True
    for bad in (1, 0, "True", None):
        with pytest.raises(TypeError, match="b must be True or False"):
            v.boolean("b", bad)


def test_choice():
    assert v.choice("integrator", "idas", ("cvodes", "idas")) == "idas"
    with pytest.raises(ValueError, match="integrator must be one of 'cvodes', 'idas', got 'ida'"):
        v.choice("integrator", "ida", ("cvodes", "idas"))
    with pytest.raises(ValueError, match="k must be one of"):
        v.choice("k", True, (1, 2))


@pytest.mark.parametrize("bad, exc, words", [
    (np.zeros((4, 1)), ValueError, r"shape \(4,\), got shape \(4, 1\)"),
    (np.zeros((2, 2)), ValueError, "shape"),
    (np.zeros(4) + 1j, TypeError, "complex"),
    ([True] * 4, TypeError, "bool"),
    (np.ones(4, dtype=bool), TypeError, "bool"),
    (["a"] * 4, TypeError, "str"),
    ("abcd", TypeError, "real array"),
    (np.array([1, 2, 3, None], dtype=object), TypeError, "dtype object"),
    ([[1, 2], [3]], TypeError, "real array"),
    (np.full(4, np.nan), ValueError, "finite"),
    (np.array([0, 0, np.inf, 0]), ValueError, "finite"),
    (3.0, ValueError, "shape"),
    (None, TypeError, "real array"),
])
def test_real_array_refuses(bad, exc, words):
    with pytest.raises(exc, match=words) as info:
        v.real_array("x0", bad, (4,))
    assert str(info.value).startswith("x0")


def test_real_array_shapes_bounds_broadcast():
    out = v.real_array("x0", [1, 2, 3], (3,))
    assert out.dtype == float and out.shape == (3,)
    src = np.ones(3)
    assert v.real_array("x0", src, (3,)) is not src
    assert v.real_array("u", np.zeros((5, 2)), [(None, 2), (2,)]).shape == (5, 2)
    assert v.real_array("u", np.zeros(2), [(None, 2), (2,)]).shape == (2,)
    np.testing.assert_array_equal(v.real_array("a", 2.0, (3,), broadcast_scalar=True), [2.0] * 3)
    with pytest.raises(ValueError, match=r"a must be > 0 element-wise, got -1\.0 at index 1"):
        v.real_array("a", [1, -1, 2], (3,), low=0.0, low_inclusive=False)
    assert np.isinf(v.real_array("k", [1, math.inf], (2,), finite=False)).any()
    with pytest.raises(ValueError, match=r"\(model.nx,\)"):
        v.real_array("x0", np.zeros(3), (4,), shape_text="(model.nx,)")


def test_times():
    np.testing.assert_array_equal(v.times("t", [0, 1, 2]), [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r"t must be strictly increasing, got t\[1\] = 1\.0 and t\[2\] = 1\.0"):
        v.times("t", [0, 1, 1])
    with pytest.raises(TypeError, match="t must contain real numbers"):
        v.times("t", [0, "1"])
    with pytest.raises(TypeError, match="t must contain real numbers"):
        v.times("t", [False, True])
    with pytest.raises(ValueError, match="at least 2"):
        v.times("t", [0.0])
    with pytest.raises(ValueError, match="shape"):
        v.times("t", np.zeros((2, 2)))


def test_callable_instance_path():
    assert v.callable_("f", len) is len
    assert v.callable_("f", None, allow_none=True) is None
    with pytest.raises(TypeError, match="progress must be None or a callable progress"):
        v.callable_("progress", 3, signature="progress(t, t_end)", allow_none=True)
    assert v.instance("n", 3, int) == 3
    with pytest.raises(TypeError, match="n must be a int"):
        v.instance("n", True, int)
    assert v.path_like("path", pathlib.Path("a.toml")) == pathlib.Path("a.toml")
    for bad in (1, True, b"a.toml", None):
        with pytest.raises(TypeError, match="path must be a file path"):
            v.path_like("path", bad)
    with pytest.raises(ValueError, match="non-empty"):
        v.path_like("path", "")


def test_check_options():
    assert v.check_options("options", None, ["max_order"]) == {}
    assert v.check_options("options", {"max_order": 3}, ["max_order"]) == {"max_order": 3}
    with pytest.raises(ValueError, match="'grid' conflicts with flexmanip's own argument; use t instead"):
        v.check_options("options", {"grid": [0, 1]}, ["max_order"], {"grid": "t"})
    with pytest.raises(ValueError, match="unknown option 'foo'; allowed: a, max_order"):
        v.check_options("options", {"foo": 1}, ["max_order", "a"])
    with pytest.raises(TypeError, match="options must be a dict"):
        v.check_options("options", [("a", 1)], ["a"])
    with pytest.raises(TypeError, match="option names must be strings"):
        v.check_options("options", {1: 2}, ["a"])


# --------------------------------------------------------------------------
# per-joint values, bounds, objects handed in
# --------------------------------------------------------------------------
def test_per_joint_broadcasts_scalars_and_never_flattens():
    assert v.per_joint("kp", np.float32(2.0), 2).tolist() == [2.0, 2.0]
    assert v.per_joint("kp", np.array(3.0), 2).tolist() == [3.0, 3.0]
    for bad, exc in (([[50, 20]], ValueError), (np.ones((2, 1)), ValueError), (True, TypeError),
                     ("50", TypeError), (1 + 2j, TypeError), ([1.0, "2"], TypeError), (-1.0, ValueError),
                     (math.inf, ValueError), (math.nan, ValueError)):
        with pytest.raises(exc, match="^kp must"):
            v.per_joint("kp", bad, 2)
    assert v.per_joint("limit", math.inf, 1, low_inclusive=False, allow_inf=True)[0] == math.inf
    with pytest.raises(ValueError, match="kp must be .*<= 10"):
        v.per_joint("kp", 11.0, 2, high=10.0)


def test_times_and_durations_have_upper_bounds():
    with pytest.raises(ValueError, match=r"t must be <= 1e\+09"):
        v.times("t", [0.0, 1e300])
    assert v.duration("T", np.array(2.0)) == 2.0
    assert v.duration("T", None, allow_none=True) is None
    for bad in (1e300, 0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="^T must be"):
            v.duration("T", bad)
    with pytest.raises(ValueError, match="rate implies 1e\\+15 samples"):
        v.sample_count("rate", 1e15)
    assert v.sample_count("rate", 10.2) == 11


def test_angles():
    assert v.angles("goal", [0.1, np.float32(0.2)], 2).shape == (2,)
    for bad in ([0.1], [[0.1, 0.2]], [1e300, 0.0], [math.nan, 0.0], "ab"):
        with pytest.raises((TypeError, ValueError), match="^goal must"):
            v.angles("goal", bad, 2)


def test_casadi_function_shapes():
    import casadi as ca
    y, t = ca.MX.sym("y", 4), ca.MX.sym("t")
    good = ca.Function("k", [y, t], [y[:2]])
    assert v.casadi_function("law", good, inputs=[(4,), (4, 1)], outputs=[2]) is good
    with pytest.raises(ValueError, match="law: its output u must be 3x1, got 2x1"):
        v.casadi_function("law", good, inputs=[(4, 1)], outputs=[3], labels_out=("u",))
    row = ca.Function("k", [y, t], [ca.horzcat(y[0], y[1])])
    with pytest.raises(ValueError, match="output 0 must be 2x1, got 1x2"):
        v.casadi_function("law", row, outputs=[2])
    with pytest.raises(ValueError, match="with 1 or 3 inputs is needed, got 2"):
        v.casadi_function("law", good, inputs=[(4,), (4, 1, None)])
    with pytest.raises(TypeError, match="law must be a casadi.Function"):
        v.casadi_function("law", lambda y: y)


def test_instances_not_classes_and_callables():
    class Base:
        pass

    class Child(Base):
        pass

    assert v.instance_not_class("method", Child(), Base)
    with pytest.raises(TypeError, match=r"the class Child itself; create one: Child\(\)"):
        v.instance_not_class("method", Child, Base)
    with pytest.raises(TypeError, match="the class Child itself"):
        v.instance("method", Child, Base)
    with pytest.raises(TypeError, match="controller must be a callable.*the class Child itself"):
        v.callable_("controller", Child)
    assert v.callable_("f", len) is len


def test_move_like_and_provides():
    import types
    good = types.SimpleNamespace(profile=lambda t: [0.0], duration=np.float64(1.5))
    assert v.move_like("move", good) == 1.5
    for d, exc in ((math.nan, ValueError), (-1.0, ValueError), (math.inf, ValueError), ("1", TypeError),
                   (True, TypeError)):
        with pytest.raises(exc, match=r"move\.duration must be"):
            v.move_like("move", types.SimpleNamespace(profile=good.profile, duration=d))
    with pytest.raises(TypeError, match=r"move must have a \.profile"):
        v.move_like("move", types.SimpleNamespace(duration=1.0))
    with pytest.raises(TypeError, match="mpc must be an MPC.*it has no x_ref"):
        v.provides("mpc", "not an MPC", ("x_ref",), what="an MPC")


def test_same_arm():
    import types
    arm = types.SimpleNamespace(nx=4, nu=1, state_names=["a", "b", "a_dot", "b_dot"], params=1)
    assert v.same_arm("m", types.SimpleNamespace(**vars(arm)), arm)
    for change, word in (({"nu": 2}, "nu = 2"), ({"nx": 6}, "nx = 6"), ({"params": 2}, "another arm"),
                         ({"state_names": ["a", "c", "a_dot", "c_dot"]}, "another arm")):
        with pytest.raises(ValueError, match=word):
            v.same_arm("m", types.SimpleNamespace(**{**vars(arm), **change}), arm)
    with pytest.raises(TypeError, match="m must be a model"):
        v.same_arm("m", "arm", arm)
