"""Bad input to the robot model raises a clear error and never crashes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import erg

PANDA = erg.panda()
Q0 = np.zeros(7)

GOOD_URDF = """<robot name="one">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j" type="{type}"><parent link="base"/><child link="arm"/>
    <axis xyz="{axis}"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
</robot>"""


def write(tmp_path, text, name="r.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_minimal_urdf(tmp_path):
    r = erg.Robot.from_urdf(write(tmp_path, GOOD_URDF.format(type="revolute", axis="0 0 1")))
    assert r.nq == 1 and r.joint_names == ["j"] and r.ee_frame == "arm"
    # a 1 kg point 0.5 m from a vertical axis feels no gravity torque
    assert r.gravity([0.3]) == pytest.approx([0.0], abs=1e-12)


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        erg.Robot.from_urdf("/nonexistent/nope.urdf")


@pytest.mark.parametrize(
    "text, match",
    [
        ("<robot name='x'><link name='a'></robot", "malformed"),
        ("not xml at all", "malformed"),
        (GOOD_URDF.format(type="floating", axis="0 0 1"), "unsupported type"),
        (GOOD_URDF.format(type="revolute", axis="0 0 0"), "axis"),
        (GOOD_URDF.format(type="revolute", axis="0 0 1").replace('parent link="base"', 'parent link="ghost"'), "ghost"),
        (GOOD_URDF.format(type="revolute", axis="0 0 1").replace('lower="-1"', 'lower="2"'), "lower limit"),
        (GOOD_URDF.format(type="fixed", axis="0 0 1"), "no actuated joint"),
    ],
)
def test_malformed_urdf(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        erg.Robot.from_urdf(write(tmp_path, text))


def test_unknown_names(tmp_path):
    path = write(tmp_path, GOOD_URDF.format(type="revolute", axis="0 0 1"))
    with pytest.raises(ValueError, match="unknown joint 'nope'"):
        erg.Robot.from_urdf(path, locked_joints={"nope": 0.0})
    with pytest.raises(ValueError, match="unknown frame 'tool'"):
        erg.Robot.from_urdf(path, ee_frame="tool")
    with pytest.raises(ValueError, match="unknown frame 'hand'"):
        PANDA.frame_placement(Q0, "hand")
    with pytest.raises(ValueError, match="unknown frame 'hand'"):
        PANDA.frame_jacobian(Q0, "hand")
    with pytest.raises(FileNotFoundError, match="SRDF"):
        erg.Robot.from_urdf(path, srdf=tmp_path / "missing.srdf")


def test_locked_value_must_be_finite(tmp_path):
    path = write(tmp_path, GOOD_URDF.format(type="revolute", axis="0 0 1"))
    with pytest.raises(ValueError, match="locked joint value"):
        erg.Robot.from_urdf(path, locked_joints={"j": float("nan")})


CALLS = {
    "gravity": lambda r, x: r.gravity(x),
    "rnea_q": lambda r, x: r.rnea(x, Q0, Q0),
    "rnea_dq": lambda r, x: r.rnea(Q0, x, Q0),
    "rnea_ddq": lambda r, x: r.rnea(Q0, Q0, x),
    "nle": lambda r, x: r.nonlinear_effects(Q0, x),
    "mass_matrix": lambda r, x: r.mass_matrix(x),
    "fd_tau": lambda r, x: r.forward_dynamics(Q0, Q0, x),
    "fd_q": lambda r, x: r.forward_dynamics(x, Q0, Q0),
    "placement": lambda r, x: r.frame_placement(x),
    "jacobian": lambda r, x: r.frame_jacobian(x),
}


@pytest.mark.parametrize("call", CALLS.values(), ids=CALLS.keys())
@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros(6), "7 entries"),
        (np.zeros(8), "7 entries"),
        (np.zeros((7, 1)), "1-D"),
        (np.array([0, 0, np.nan, 0, 0, 0, 0.0]), "NaN"),
        (np.array([0, 0, 0, np.inf, 0, 0, 0.0]), "NaN or infinity"),
        ("abcdefg", "array of numbers"),
        ([[1, 2], [3]], "array of numbers"),
    ],
)
def test_bad_arrays(call, bad, match):
    with pytest.raises(ValueError, match=match):
        call(PANDA, bad)


def test_lists_and_other_dtypes_accepted():
    q = [0, -0.785, 0, -2.356, 0, 1.571, 0.785]
    ref = PANDA.gravity(np.array(q, dtype=float))
    assert np.array_equal(PANDA.gravity(q), ref)
    qi = np.array([0, 1, 0, -2, 0, 1, 0], dtype=np.int32)
    assert np.array_equal(PANDA.gravity(qi), PANDA.gravity(qi.astype(float)))
    assert np.array_equal(PANDA.gravity(np.repeat(q, 2)[::2]), ref)  # non-contiguous


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=9),
                  elements=st.one_of(st.floats(-1e3, 1e3), st.sampled_from([np.nan, np.inf, -np.inf]))))
def test_any_array_is_handled(x):
    """Any float array either works (right shape, finite) or raises ValueError."""
    ok = x.shape == (7,) and np.isfinite(x).all()
    for call in CALLS.values():
        if ok:
            assert np.isfinite(call(PANDA, x)).all()
        else:
            with pytest.raises(ValueError):
                call(PANDA, x)


@pytest.mark.parametrize(
    "args, match",
    [
        ((-1.0, [0, 0, 0]), "mass"),
        ((float("nan"), [0, 0, 0]), "mass"),
        ((1.0, [0, 0]), "3 entries"),
        ((1.0, [0, 0, np.nan]), "NaN"),
        ((1.0, [0, 0, 0], np.eye(2)), "shape"),
        ((1.0, [0, 0, 0], [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        ((1.0, [0, 0, 0], -np.eye(3)), "positive semi-definite"),
    ],
)
def test_bad_payload(args, match):
    with pytest.raises(ValueError, match=match):
        PANDA.with_payload(*args)
