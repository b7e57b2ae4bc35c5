"""Collision geometry and distances of erg against coal (Pinocchio's geometry model).

The coal side comes from ``reference_dsm``: the Panda's URDF primitives placed by
``pin.updateGeometryPlacements`` on the finger-locked reduced model, each erg capsule the
union of its coal cylinder and two end spheres, obstacles converted with
``obstacle_to_coal`` (coal's ``Capsule``/``Cylinder`` take the FULL length; a wall whose
forbidden side is n·p > d is ``coal.Halfspace(-n, -d)``; both verified below).
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

import erg
from erg import benchmark
from erg.scenes import benchmark_scene
from reference_dsm import ReferenceDSM, obstacle_to_coal

# The pair class code of self-collision pairs (robot.distances()["kind"]).
SELF = erg._core.PAIR_CLASSES.index("self_collision")

N_CONFIGS = 500
ATOL = 1e-6
# erg against coal's ideal capsule where apart (measured 2026-12-16: 1.9e-11 m at worst on
# the 500 configurations)
CAPSULE_ATOL = 5e-11


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


@pytest.fixture(scope="module")
def ref():
    return ReferenceDSM()


@pytest.fixture(scope="module")
def shape_map(robot, ref):
    """For each erg shape, its reference capsule (same link, same rank on the link)."""
    by_link = {}
    for s in ref.shapes:
        by_link.setdefault(s.link, []).append(s)
    out = []
    for name in robot.shape_names:
        link, rank = name.split("/")
        out.append(by_link[link][int(rank)])
    assert len(out) == len(ref.shapes) == 13
    return out


def coal_or_none(query, *args):
    """A coal distance, or None where coal 3.0.3 fails (it returns -DBL_MAX on a few
    cylinder–cylinder piece queries, apart or not; the reference raises)."""
    try:
        return query(*args)
    except RuntimeError:
        return None


def random_qs(robot, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(n, robot.nq))


def capsule_coal(shape, tfs, ref):
    """The ideal coal.Capsule between the two end-sphere centres placed by Pinocchio."""
    c0, c1 = (tfs[p].getTranslation() for p in shape.pieces[1:])
    return obstacle_to_coal({"kind": "capsule", "p0": c0, "p1": c1, "radius": shape.radius})


# -- conventions and structure ---------------------------------------------------------------

def test_coal_conventions():
    """Capsule length is the full segment length; Halfspace(n, d) is the solid n·x ≤ d."""
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    ball = coal.Sphere(0.1)
    at = lambda z: coal.Transform3s(np.eye(3), np.array([0.0, 0.0, z]))
    assert coal.distance(coal.Capsule(0.1, 1.0), at(0.0), ball, at(1.0), req, res) == pytest.approx(0.3)
    assert coal.distance(coal.Halfspace(np.array([0, 0, 1.0]), 0.5), at(0.0), ball, at(1.0), req,
                         res) == pytest.approx(0.4)


def test_shapes_are_the_urdf_capsules(robot, ref, shape_map):
    """13 capsules whose end points are the end-sphere centres placed by Pinocchio."""
    shapes = robot.shapes
    assert [s["kind"] for s in shapes] == ["capsule"] * 13
    assert robot.shape_links == [s["link"] for s in shapes]
    for q in random_qs(robot, 20, 0):
        tfs = ref.piece_transforms(q)
        for s, r in zip(shapes, shape_map):
            M = robot.frame_placement(q, s["frame"])
            ends = [M[:3, :3] @ s[p] + M[:3, 3] for p in ("p0", "p1")]
            centres = [tfs[p].getTranslation() for p in r.pieces[1:]]
            assert s["radius"] == pytest.approx(r.radius, abs=1e-15)
            assert np.allclose(ends, centres, atol=1e-12)


def test_self_pairs_follow_the_srdf(robot, ref, shape_map):
    names = robot.shape_names
    ref_index = {id(s): i for i, s in enumerate(ref.shapes)}
    mapped = {frozenset((ref_index[id(shape_map[a])], ref_index[id(shape_map[b])]))
              for a, b in robot.self_pairs}
    assert mapped == {frozenset(p) for p in ref.self_pairs}
    assert len(robot.self_pairs) == 28
    assert ("panda_link0/0", "panda_hand/0") in [(names[a], names[b]) for a, b in robot.self_pairs]


# -- distances against coal ------------------------------------------------------------------

def test_obstacle_and_self_distances_against_coal(robot, ref, shape_map):
    """≥ 500 random configurations in the benchmark scene: equal to 5e-11 m where apart to the
    ideal capsule (to 1e-6 m to the union of coal pieces, within the URDF's cylinder
    misalignment too),
    negative where coal says penetrating; witness points and normals consistent."""
    scene, ids = benchmark_scene()
    obstacles = {i: (ob, *obstacle_to_coal(ob)) for i, ob in zip(ids, benchmark.OBSTACLES)}
    worst = {"capsule": 0.0, "union": 0.0, "self": 0.0}
    n_pen = n_apart = n_coal_failed = 0
    for q in random_qs(robot, N_CONFIGS, 1):
        tfs = ref.piece_transforms(q)
        d = robot.distances(q, scene)
        caps = [capsule_coal(s, tfs, ref) for s in shape_map]
        for k in range(len(d["distance"])):
            sa = shape_map[d["shape"][k]]
            got = d["distance"][k]
            if d["kind"][k] != SELF:
                ob, cshape, ctf = obstacles[d["other"][k]]
                assert sa.link not in ob["exempt"]
                union = coal_or_none(ref.shape_obstacle_distance, sa, tfs,
                                        type("O", (), {"shape": cshape, "tf": ctf}))
                ideal = ref.signed_distance(*caps[d["shape"][k]], cshape, ctf)
                tol_union = ATOL + sa.misalignment
                key = "union"
            else:
                sb = shape_map[d["other"][k]]
                union = coal_or_none(ref.shape_shape_distance, sa, sb, tfs)
                ideal = ref.signed_distance(*caps[d["shape"][k]], *caps[d["other"][k]])
                tol_union = ATOL + sa.misalignment + sb.misalignment
                key = "self"
            if union is None:  # judge by the ideal capsule alone (another coal algorithm)
                n_coal_failed += 1
                union, tol_union = ideal, ATOL
            if union > 0.0:
                n_apart += 1
                assert abs(got - ideal) <= CAPSULE_ATOL, (q, k, got, ideal)
                assert abs(got - union) <= tol_union, (q, k, got, union)
                worst["capsule"] = max(worst["capsule"], abs(got - ideal))
                worst[key] = max(worst[key], abs(got - union) - (tol_union - ATOL))
                gap = d["point_robot"][k] - d["point_other"][k]
                assert np.allclose(gap, got * d["normal"][k], atol=1e-9)
            elif union < 0.0:
                n_pen += 1
                assert got < 0.0, (q, k, got, union)
        assert np.allclose(np.linalg.norm(d["normal"], axis=1), 1.0)
    assert n_pen > 100 and n_apart > 50_000 and n_coal_failed < 20
    print(f"max |erg - coal| where apart: {worst}; coal failures: {n_coal_failed}")


def test_boxes_and_capsules_against_coal(robot, ref, shape_map):
    """Boxes (parry-free 1-D search on exact projections) and capsule obstacles."""
    scene = erg.Scene()
    rot = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, (0.45, 0.1, 0.35)
    obs = [
        {"kind": "box", "pose": pose, "half_extents": (0.1, 0.15, 0.05)},
        {"kind": "box", "pose": np.eye(4) + np.pad([[0, 0, 0, -0.3], [0, 0, 0, 0.4], [0, 0, 0, 0.6]],
                                                    ((0, 1), (0, 0))), "half_extents": (0.2, 0.05, 0.1)},
        {"kind": "capsule", "p0": (0.2, -0.5, 0.3), "p1": (0.5, -0.2, 0.9), "radius": 0.07},
    ]
    ids = [scene.add_box(o["pose"], o["half_extents"]) if o["kind"] == "box"
           else scene.add_capsule(o["p0"], o["p1"], o["radius"]) for o in obs]
    coal_obs = {i: obstacle_to_coal(o) for i, o in zip(ids, obs)}
    n_apart = 0
    for q in random_qs(robot, 200, 2):
        tfs = ref.piece_transforms(q)
        d = robot.distances(q, scene)
        for k in np.flatnonzero(d["kind"] != SELF):
            cap = capsule_coal(shape_map[d["shape"][k]], tfs, ref)
            ideal = ref.signed_distance(*cap, *coal_obs[d["other"][k]])
            if ideal > 0.0:
                n_apart += 1
                assert abs(d["distance"][k] - ideal) <= ATOL
            elif ideal < 0.0:
                assert d["distance"][k] < 0.0
    assert n_apart > 1000


def test_capsule_versus_half_space_is_analytic(robot):
    """distance = d − max(n·a, n·b) − r for the capsule a–b of radius r."""
    scene = erg.Scene()
    n = np.array([0.3, -0.5, 0.8])
    wall = scene.add_wall(n, 0.9)
    n_unit, d_unit = n / np.linalg.norm(n), 0.9 / np.linalg.norm(n)
    for q in random_qs(robot, 20, 3):
        d = robot.distances(q, scene)
        for s_index, s in enumerate(robot.shapes):
            M = robot.frame_placement(q, s["frame"])
            a, b = (M[:3, :3] @ s[p] + M[:3, 3] for p in ("p0", "p1"))
            expected = d_unit - max(n_unit @ a, n_unit @ b) - s["radius"]
            k = np.flatnonzero((d["kind"] != SELF) & (d["shape"] == s_index) & (d["other"] == wall))
            assert d["distance"][k[0]] == pytest.approx(expected, abs=1e-12)
            assert np.allclose(d["normal"][k[0]], -n_unit)
            assert n_unit @ d["point_other"][k[0]] == pytest.approx(d_unit, abs=1e-12)


def test_gradients_match_finite_differences(robot):
    scene, _ = benchmark_scene()
    h = 1e-5
    checked = 0
    for q in random_qs(robot, 40, 4):
        d = robot.distances(q, scene)
        fd = np.empty_like(d["gradient"])
        for j in range(robot.nq):
            e = np.zeros(robot.nq)
            e[j] = h
            fd[:, j] = (robot.distances(q + e, scene)["distance"]
                        - robot.distances(q - e, scene)["distance"]) / (2 * h)
        # cores apart (every Panda radius ≥ 0.015 m): the distance is smooth there
        ok = d["distance"] > -0.01
        checked += ok.sum()
        assert np.abs(fd[ok] - d["gradient"][ok]).max() <= 1e-5
    assert checked > 5000


def test_fast_minima_agree(robot):
    scene, _ = benchmark_scene()
    for q in random_qs(robot, 50, 5):
        d = robot.distances(q, scene)
        obstacle = d["distance"][d["kind"] != SELF].min()
        self_ = d["distance"][d["kind"] == SELF].min()
        assert robot.min_distance(q, scene) == obstacle
        assert robot.min_self_distance(q) == self_


# -- the scene -------------------------------------------------------------------------------

def test_exemptions_are_honoured(robot):
    scene = erg.Scene()
    floor = scene.add_wall((0, 0, -1), 0.0, exempt=["panda_link0", "panda_link1"])
    d = robot.distances(benchmark.Q_START, scene)
    links = {d["link"][k] for k in np.flatnonzero((d["kind"] != SELF) & (d["other"] == floor))}
    assert links == set(robot.shape_links) - {"panda_link0", "panda_link1"}
    # without the exemptions, panda_link1's lower end sphere (r = 0.09, centred on the floor
    # for every q) penetrates it by 0.09 m
    full = erg.Scene()
    full.add_wall((0, 0, -1), 0.0)
    assert robot.min_distance(benchmark.Q_START, full) == pytest.approx(-0.09, abs=1e-9)
    assert robot.min_distance(benchmark.Q_START, scene) > 0.0
    # A name the robot does not have exempts nothing (conservative; never an error
    # inside the control loop).
    typo = erg.Scene()
    typo.add_wall((0, 0, -1), 0.0, exempt=["panda_lnk0"])
    assert robot.min_distance(benchmark.Q_START, typo) == robot.min_distance(benchmark.Q_START, full)


def test_update_moves_in_place(robot):
    scene, ids = benchmark_scene()
    q = np.array(benchmark.Q_START)
    sphere = ids[5]
    before = robot.distances(q, scene)
    rows = (before["kind"] != SELF) & (before["other"] == sphere)
    scene.update(sphere, center=(0.40, 0.30, 0.75), radius=0.1)
    after = robot.distances(q, scene)
    assert scene.ids == ids and len(scene) == len(ids)
    fresh = erg.Scene()
    fresh.add_sphere((0.40, 0.30, 0.75), 0.1)
    expect = robot.distances(q, fresh)
    assert np.array_equal(after["distance"][rows], expect["distance"][expect["kind"] != SELF])
    assert np.array_equal(after["distance"][~rows], before["distance"][~rows])
    assert next(o for o in scene.obstacles() if o["id"] == sphere)["radius"] == 0.1
    # moving a wall outwards by 0.1 m adds 0.1 m to each of its pairs
    w = (before["kind"] != SELF) & (before["other"] == ids[0])
    scene.update(ids[0], offset=0.7)
    assert np.allclose(robot.distances(q, scene)["distance"][w], before["distance"][w] + 0.1,
                       atol=1e-12)
    scene.update(ids[7], p0=(0.45, -0.35, 0.1), speed=0.5)
    assert next(o for o in scene.obstacles() if o["id"] == ids[7])["speed"] == 0.5
    scene.remove(ids[1])
    assert scene.ids == ids[:1] + ids[2:]
    assert ids[1] not in scene and ids[2] in scene
    d = robot.distances(q, scene)
    assert set(d["other"][d["kind"] != SELF]) == set(ids[:1] + ids[2:])
    assert scene.add_sphere((0, 0, 2), 0.1) == ids[-1] + 1


BAD_ADDS = [
    ("add_sphere", ((0, 0, 1), 0.0), {}),
    ("add_sphere", ((0, 0, 1), -0.1), {}),
    ("add_sphere", ((0, 0, math.nan), 0.1), {}),
    ("add_sphere", ((0, 0, 1), math.inf), {}),
    ("add_sphere", ((0, 1), 0.1), {}),
    ("add_sphere", ((0, 0, 1), 0.1), {"speed": -1.0}),
    ("add_sphere", ((0, 0, 1), 0.1), {"speed": math.nan}),
    ("add_sphere", ((0, 0, 1), 0.1), {"exempt": "panda_link0"}),
    ("add_capsule", ((0, 0, 1), (0, 0, 1), 0.1), {}),
    ("add_cylinder", ((0, 0, 1), (0, 0, 1), 0.1), {}),
    ("add_cylinder", ((0, 0, 0), (0, 0, 1), 0.0), {}),
    ("add_capsule", ((0, 0, 0), (0, 0, math.inf), 0.1), {}),
    ("add_wall", ((0, 0, 0), 1.0), {}),
    ("add_wall", ((0, 0, 1), math.nan), {}),
    ("add_wall", ((0, 0, 1, 0), 1.0), {}),
    ("add_box", (np.eye(4), (0.1, 0.0, 0.1)), {}),
    ("add_box", (np.eye(3), (0.1, 0.1, 0.1)), {}),
    ("add_box", (2 * np.eye(4), (0.1, 0.1, 0.1)), {}),
    ("add_box", (np.diag([1.0, 2.0, 1.0, 1.0]), (0.1, 0.1, 0.1)), {}),
    ("add_box", (np.diag([1.0, 1.0, -1.0, 1.0]), (0.1, 0.1, 0.1)), {}),
    ("add_box", (np.eye(4), (0.1, 0.1, math.nan)), {}),
]


@pytest.mark.parametrize("method,args,kwargs", BAD_ADDS)
def test_bad_obstacles_raise_value_error(method, args, kwargs):
    scene = erg.Scene()
    with pytest.raises(ValueError):
        getattr(scene, method)(*args, **kwargs)
    assert len(scene) == 0


@pytest.mark.parametrize("kwargs", [
    {"radius": 0.0}, {"center": (0, 0)}, {"center": (0, math.nan, 0)}, {"p0": (0, 0, 0)},
    {"normal": (0, 0, 1)}, {"pose": np.eye(4)}, {"speed": -0.1},
])
def test_bad_updates_raise_value_error_and_change_nothing(kwargs):
    scene = erg.Scene()
    sid = scene.add_sphere((0, 0, 1), 0.1)
    before = scene.obstacles()
    with pytest.raises(ValueError):
        scene.update(sid, **kwargs)
    after = scene.obstacles()
    assert all(np.array_equal(before[0][k], after[0][k]) for k in before[0])


def test_unknown_ids_and_bad_configurations_raise_value_error(robot):
    scene = erg.Scene()
    sid = scene.add_sphere((0, 0, 1), 0.1)
    for bad in (sid + 1, -1):
        with pytest.raises(ValueError):
            scene.update(bad, radius=0.2)
        with pytest.raises(ValueError):
            scene.remove(bad)
    scene.remove(sid)
    with pytest.raises(ValueError):
        scene.remove(sid)
    for q in (np.zeros(6), np.full(7, math.nan), np.zeros((7, 1))):
        with pytest.raises(ValueError):
            robot.distances(q, scene)
        with pytest.raises(ValueError):
            robot.min_distance(q, scene)
        with pytest.raises(ValueError):
            robot.min_self_distance(q)


def test_mesh_collisions_load_for_dynamics_but_refuse_distances():
    root = erg.example_robot_data_dir() / "robots" / "panda_description"
    r = erg.Robot.from_urdf(root / "urdf" / "panda.urdf",
                            locked_joints={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})
    assert r.gravity(np.zeros(7)).shape == (7,)
    with pytest.raises(ValueError, match="panda_link0.*primitive"):
        r.distances(np.zeros(7))
    with pytest.raises(ValueError, match="mesh"):
        r.shape_names
