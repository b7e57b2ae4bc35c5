"""Hostile or broken robot descriptions and inputs: refused with ValueError naming the
problem, never a crash, a hang, a NaN or a silently vanished constraint."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import erg
from erg import _core

PANDA = erg.panda()
Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])

LINK = (
    '<link name="{n}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
    '<collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision></link>'
)
ARM = (
    '<robot name="r"><link name="base"/>' + LINK.format(n="a") + LINK.format(n="b")
    + '<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>'
    '<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>'
    '<limit lower="-2" upper="2" effort="10" velocity="2"/></joint>'
    '<joint name="j2" type="revolute"><parent link="a"/><child link="b"/>'
    '<origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>'
    '<limit lower="-2" upper="2" effort="10" velocity="2"/></joint></robot>'
)


def write(tmp_path, text, name="r.urdf"):
    p = tmp_path / name
    p.write_text(text) if isinstance(text, str) else p.write_bytes(text)
    return p


def patched(old, new):
    assert old in ARM
    return ARM.replace(old, new, 1)


def test_the_unpatched_arm_loads(tmp_path):
    assert erg.Robot.from_urdf(write(tmp_path, ARM)).nq == 2


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('<collision><origin xyz="0 0 0.1"/>', '<collision><origin xyz="NaN 0 0.1"/>', ["link 'a'", "collision", "origin xyz"]),
        ('<origin xyz="0 0 0.1" rpy="0 0 0"/><axis', '<origin xyz="0 0 0.1" rpy="0 nan 0"/><axis', ["joint 'j1'", "origin rpy"]),
        ('<mass value="1"/>', '<mass value="1e308"/>', ["link 'a'", "mass value", "magnitude"]),
        ('<mass value="1"/>', '<mass value="-1"/>', ["link 'a'", "mass value", ">= 0"]),
        ('ixx="0.01"', 'ixx="inf"', ["link 'a'", "inertia"]),
        ('effort="10"', 'effort="-1"', ["joint 'j1'", "limit effort", ">= 0"]),
        ('velocity="2"', 'velocity="NaN"', ["joint 'j1'", "limit"]),
        ('upper="2"', 'upper="1e400"', ["joint 'j1'", "limit"]),
        ('name="j2"', 'name="j1"', ["two joints", "'j1'"]),
        ("</robot>", '<link name="a"/></robot>', ["two links", "'a'"]),
        ('izz="0.01"', 'izz="0.03"', ["link 'a'", "triangle inequality"]),
        ('ixx="0.01"', 'ixx="-0.01"', ["link 'a'", "positive semi-definite"]),
        ('<sphere radius="0.05"/>', '<sphere radius="1.797e308"/>', ["link 'a'", "sphere radius"]),
    ],
)
def test_broken_numbers_and_names_are_refused_naming_element_and_attribute(tmp_path, old, new, words):
    with pytest.raises(ValueError) as e:
        erg.Robot.from_urdf(write(tmp_path, patched(old, new)))
    for w in words:
        assert w in str(e.value)


def test_zero_limit_means_unspecified(tmp_path):
    r = erg.Robot.from_urdf(write(tmp_path, patched('effort="10"', 'effort="0"')))
    assert r.tau_max[0] == np.inf and r.tau_max[1] == 10.0


def test_locking_a_fixed_joint_is_refused(tmp_path):
    p = write(tmp_path, ARM.replace("</robot>", '<link name="tip"/><joint name="fix" type="fixed">'
                                    '<parent link="b"/><child link="tip"/></joint></robot>'))
    with pytest.raises(ValueError, match="'fix' is a fixed joint"):
        erg.Robot.from_urdf(p, locked_joints={"fix": 0.0})
    with pytest.raises(ValueError, match="nope"):
        erg.Robot.from_urdf(p, locked_joints={"nope": 0.0})
    assert erg.Robot.from_urdf(p, locked_joints={"j2": 0.1}).nq == 1


def nested(depth):
    return (
        '<robot name="r"><link name="base"/><link name="a"/><joint name="j" type="revolute">'
        '<parent link="base"/><child link="a"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint><gazebo>'
        + "<a>" * depth + "</a>" * depth + "</gazebo></robot>"
    )


@pytest.mark.parametrize("depth", [16_000, 100_000])
def test_deep_xml_nesting_is_refused_quickly(tmp_path, depth):
    p = write(tmp_path, nested(depth))
    start = time.perf_counter()
    with pytest.raises(ValueError, match="nested deeper than"):
        erg.Robot.from_urdf(p)
    assert time.perf_counter() - start < 2.0


def chain(n):
    links = ['<link name="l0"/>']
    for i in range(1, n + 1):
        links.append(
            f'<link name="l{i}"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" '
            f'iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link><joint name="j{i}" type="revolute">'
            f'<parent link="l{i - 1}"/><child link="l{i}"/><origin xyz="0 0 0.01"/><axis xyz="0 1 0"/>'
            f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )
    return '<robot name="chain">' + "".join(links) + "</robot>"


@pytest.mark.parametrize("n", [10_000, 20_000])
def test_long_chains_are_refused_quickly(tmp_path, n):
    p = write(tmp_path, chain(n))
    start = time.perf_counter()
    with pytest.raises(ValueError, match="more than 4096 links or joints"):
        erg.Robot.from_urdf(p)
    assert time.perf_counter() - start < 5.0


def test_the_largest_supported_chain_loads(tmp_path):
    r = erg.Robot.from_urdf(write(tmp_path, chain(256)))
    assert r.nq == 256
    assert np.all(np.isfinite(r.gravity(np.zeros(256))))
    with pytest.raises(ValueError, match="at most 256"):
        erg.Robot.from_urdf(write(tmp_path, chain(257), "c257.urdf"))


def test_a_file_that_is_not_utf8_is_a_value_error(tmp_path):
    p = write(tmp_path, ARM.replace('name="r"', 'name="r\xe9"').encode("latin-1"))
    with pytest.raises(ValueError, match="not UTF-8"):
        erg.Robot.from_urdf(p)
    with pytest.raises(FileNotFoundError):
        erg.Robot.from_urdf(tmp_path / "missing.urdf")


# ---- Finite input, finite output ------------------------------------------------------


def test_overflowing_dynamics_raise():
    with pytest.raises(ValueError, match="overflows"):
        PANDA.nonlinear_effects(Q, np.full(7, 1e300))
    with pytest.raises(ValueError, match="overflows"):
        PANDA.rnea(Q, np.zeros(7), np.full(7, 1e308))
    with pytest.raises(ValueError, match="overflows"):
        PANDA.forward_dynamics(Q, np.zeros(7), np.full(7, 1e308))
    assert np.all(np.isfinite(PANDA.nonlinear_effects(Q, np.ones(7))))
    with pytest.raises(ValueError):
        PANDA.with_payload(1e308, [0.0, 0.0, 0.1])


@given(st.floats(allow_nan=False, allow_infinity=False), st.integers(0, 6))
@settings(max_examples=200, derandomize=True, deadline=None)
def test_finite_speeds_give_finite_effects_or_a_value_error(v, j):
    dq = np.zeros(7)
    dq[j] = v
    try:
        out = PANDA.nonlinear_effects(Q, dq)
    except ValueError as e:
        assert "overflows" in str(e)
    else:
        assert np.all(np.isfinite(out))


def test_huge_shapes_are_refused():
    scene = erg.Scene()
    with pytest.raises(ValueError, match="radius"):
        scene.add_sphere([0.5, 0.0, 0.5], 1.797e308)
    with pytest.raises(ValueError, match="center"):
        scene.add_sphere([1e300, 0.0, 0.5], 0.1)
    with pytest.raises(ValueError, match="speed"):
        scene.add_sphere([0.5, 0.0, 0.5], 0.1, speed=1e300)
    assert len(scene) == 0


def test_walls_normalise_safely():
    scene = erg.Scene()
    scene.add_wall([1e308, 1e308, 0.0], 1.5)
    unit = erg.Scene()
    unit.add_wall([1.0, 1.0, 0.0], 1.5e-308)
    d = PANDA.min_distance(Q, scene)
    assert np.isfinite(d) and d == pytest.approx(PANDA.min_distance(Q, unit), abs=1e-12)
    with pytest.raises(ValueError, match="non-zero"):
        scene.add_wall([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="offset"):
        scene.add_wall([1e-300, 0.0, 0.0], 1e10)


def test_repeated_wall_updates_leave_the_plane_fixed():
    scene = erg.Scene()
    wall = scene.add_wall([0.0, 0.0, 2.0], 3.0)
    first = PANDA.min_distance(Q, scene)
    for _ in range(5):
        scene.update(wall, normal=[0.0, 0.0, 2.0])
        assert PANDA.min_distance(Q, scene) == pytest.approx(first, abs=1e-12)
    (ob,) = scene.obstacles()
    assert np.array_equal(ob["normal"], [0.0, 0.0, 2.0]) and ob["offset"] == 3.0


def test_limb_ids_are_refused_by_update():
    scene = erg.Scene()
    person = scene.add_human(erg.Human.from_benchmark())
    limb = scene.human_shapes(person)[0]
    before = scene.obstacles()[0]["center"].copy()
    with pytest.raises(ValueError, match="update_human"):
        scene.update(limb, radius=0.5)
    assert np.array_equal(scene.obstacles()[0]["center"], before)


finite_coord = st.floats(-1e12, 1e12, allow_nan=False)


@given(
    st.sampled_from(["sphere", "capsule", "wall"]),
    st.lists(finite_coord, min_size=6, max_size=6),
    st.floats(1e-12, 1e12, allow_nan=False),
)
@settings(max_examples=150, derandomize=True, deadline=None)
def test_an_accepted_obstacle_never_vanishes(kind, xs, r):
    """Every obstacle the scene accepts has a finite distance (never NaN, never +inf)."""
    scene = erg.Scene()
    try:
        if kind == "sphere":
            scene.add_sphere(xs[:3], r)
        elif kind == "capsule":
            scene.add_capsule(xs[:3], xs[3:], r)
        else:
            scene.add_wall(xs[:3], xs[3])
    except ValueError:
        return
    d = PANDA.min_distance(Q, scene)
    assert not np.isnan(d) and d < np.inf


def test_an_unknown_exempt_link_exempts_nothing_and_is_refused_where_it_is_given():
    """A typo in exempt= checks the obstacle against every link (distances stay
    conservative); a scene that was given to the robot refuses it in the add_* call (a
    perception thread's error, not a failing step); a scene holding one is refused when
    it meets the robot."""
    typo, plain = erg.Scene(), erg.Scene()
    typo.add_wall([0.0, 0.0, -1.0], 0.0, exempt=["panda_lnk0"])
    plain.add_wall([0.0, 0.0, -1.0], 0.0)
    assert PANDA.min_distance(Q, typo) == PANDA.min_distance(Q, plain)
    for meet in (lambda: _core.Dsm(PANDA, typo, erg.Config().to_dict()), lambda: erg.Governor(PANDA, typo),
                 lambda: typo.bind(PANDA)):
        with pytest.raises(ValueError, match="obstacle 0: exempt link 'panda_lnk0' is not a link of the robot"):
            meet()
    gov = erg.Governor(PANDA, plain)
    gov.reset(Q)
    for add in (lambda ex: plain.add_sphere([0.5, 0.0, 0.5], 0.1, exempt=ex),
                lambda ex: plain.add_human(erg.Human.from_benchmark(), exempt=ex)):
        before = len(plain)
        with pytest.raises(ValueError, match="exempt link 'panda_hnd' is not a link of the robot"):
            add(["panda_hand", "panda_hnd"])
        assert len(plain) == before  # nothing was added
        add(["panda_hand"])
    gov.step(Q, np.zeros(7), 1e-3)
    assert gov.info["ok"] and len(plain) == 2 + len(erg.Human.from_benchmark().limbs)
    assert plain.copy().add_sphere([0.5, 0.0, 0.5], 0.1, exempt=["panda_link7"]) >= 0  # a copy keeps the robot's links
    with pytest.raises(ValueError, match="panda_hnd"):
        plain.copy().add_sphere([0.5, 0.0, 0.5], 0.1, exempt=["panda_hnd"])


# ---- The prediction ---------------------------------------------------------------------


def test_a_diverging_prediction_gives_zero_with_the_diverged_class():
    config = erg.Config()
    settings_ = config.to_dict()
    settings_["gains"]["kd"] = np.array([20.0, 30.0, 20.0, 20.0, 3.0, 3.0, 14.0])
    dsm = _core.Dsm(PANDA, None, settings_)  # below the Python-level gain checks
    info = dsm.evaluate(Q, np.zeros(7), Q + 0.05, True)
    assert info["delta"] == 0.0
    assert info["limiting_class"] == "diverged"
    assert info["classes"]["diverged"] == -np.inf
    k = info["samples"]["diverged"]
    t, q, _, _ = dsm.trajectory()
    assert 0 < k < len(t) and np.all(np.isnan(q[k:])) and np.all(np.isfinite(q[:k]))
    stable = _core.Dsm(PANDA, None, config.to_dict()).evaluate(Q, np.zeros(7), Q + 0.05, False)
    assert stable["limiting_class"] != "diverged" and stable["classes"]["diverged"] == np.inf
